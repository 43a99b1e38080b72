"""`Delivery`: one command to the device, applied at most once and never left with an unknown outcome.

On the clinic's Wi-Fi a reply can be lost while the device did apply the request (a stall, roaming). A push whose
reply did not come is therefore not "failed" but **not confirmed**: the delivery re-sends the very same request
(same `request_id`) until the device answers, and the device answers a repeated id with its original reply
(`duplicate: true`) instead of applying it twice. The caller sees the state move from `sending` to
`not_confirmed` (the first attempt had no reply) to `answered` (`reply`: applied or refused, and whether the
answer was the device's memory of an earlier attempt).

Each delivery runs on its own thread (GUI callbacks return at once); `Deliveries` owns them so that the session's
`close()` stops and joins every one.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, Literal

from ..link import DeviceClient, LinkError, NoReply, new_request_id
from ..result import Result

log = logging.getLogger(__name__)

DeliveryState = Literal["sending", "not_confirmed", "answered"]


class Delivery:
    """`name` with `payload`, sent with one request id until answered (see the module docstring)."""

    def __init__(self, client: DeviceClient, name: str, payload: Mapping[str, Any], *, timeout_s: float,
                 retry_s: float, on_answer: Callable[[Delivery], None] | None = None) -> None:
        self.name, self.payload = name, dict(payload)
        self.request_id = new_request_id()
        self.state: DeliveryState = "sending"
        self.reply: Result | None = None
        """The device's answer once `state` is `answered`."""
        self.attempts = 0
        self.answered_at = float("nan")
        """Wall-clock time of the answer."""
        self.started = time.time()
        """Wall-clock time of the click (for "sent at 14:02:11")."""
        self._client, self._timeout, self._retry = client, timeout_s, retry_s
        self._on_answer = on_answer
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"dashboard-{name}-delivery", daemon=True)
        self._thread.start()

    @property
    def duplicate(self) -> bool:
        """The answer came from the device's memory of an earlier attempt (the first reply was lost)."""
        return bool(self.reply is not None and self.reply.data.get("duplicate"))

    @property
    def pending(self) -> bool:
        return self.state != "answered"

    def wait(self, timeout: float) -> bool:
        """Until answered (tests); False after `timeout` seconds."""
        self._thread.join(timeout)
        return not self.pending

    def _run(self) -> None:
        while not self._stop.is_set():
            self.attempts += 1
            began = time.monotonic()
            try:
                reply = self._client.command(self.name, self.payload, timeout=self._timeout,
                                             request_id=self.request_id)
            except NoReply:
                self.state = "not_confirmed"
                self._stop.wait(max(0.0, self._retry - (time.monotonic() - began)))  # one attempt per retry_s
                continue
            except LinkError as exc:  # a malformed answer: the device did answer, with nothing we can trust
                self.reply = Result.refused(str(exc))
            except Exception as exc:  # a bug here must not look like a silent link: say it at once
                log.exception("sending %s failed", self.name)
                self.reply = Result.refused(f"internal error while sending {self.name}: {exc}")
            else:
                self.reply = Result.of_reply(reply)
            self.answered_at = time.time()
            self.state = "answered"
            if self._on_answer is not None:
                try:
                    self._on_answer(self)
                except Exception:
                    log.exception("handling the answer to %s failed", self.name)
            return

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._thread.join(timeout)


CONFIG_TIMEOUT_S, CONFIG_RETRY_S, CONFIG_DEADLINE_S = 2.0, 1.0, 10.0
"""A config push a clinician waits for (profile Apply, calibration Accept): one request id, re-sent every second
until answered or for 10 s."""


def deliver_config(client: DeviceClient, partial: Mapping[str, Any], expected_version: int | None,
                   timeout_s: float | None = None) -> Delivery:
    """`set_config` delivered and waited for by the rule above (a worker thread's call, never the GUI's)."""
    return deliver_and_wait(client, "set_config", {"config": dict(partial), "expected_version": expected_version},
                            timeout_s=timeout_s or CONFIG_TIMEOUT_S, retry_s=CONFIG_RETRY_S,
                            deadline_s=CONFIG_DEADLINE_S)


def not_confirmed(what: str, again: str) -> str:
    """The sentence for a config push that got no answer at all: it may have been applied, so never "failed"."""
    return (f"Not confirmed: the device did not answer within {CONFIG_DEADLINE_S:g} s (link lost?). It may have "
            f"applied {what}: check the config version in the header before {again} again.")


def deliver_and_wait(client: DeviceClient, name: str, payload: Mapping[str, Any], *, timeout_s: float,
                     retry_s: float, deadline_s: float) -> Delivery:
    """One delivery, waited for up to `deadline_s` (from a worker thread, never the GUI's): answered, or still
    `not_confirmed` (then stopped; the device may have applied it)."""
    delivery = Delivery(client, name, payload, timeout_s=timeout_s, retry_s=retry_s)
    if not delivery.wait(deadline_s):
        delivery.stop()
    return delivery


class Deliveries:
    """The deliveries of one session, stopped and joined together at `close()`."""

    def __init__(self, client: DeviceClient) -> None:
        self._client = client
        self._lock = threading.Lock()
        self._running: list[Delivery] = []
        self._closed = False

    def send(self, name: str, payload: Mapping[str, Any], *, timeout_s: float, retry_s: float,
             on_answer: Callable[[Delivery], None] | None = None) -> Delivery | None:
        """Start a delivery (None once closed)."""
        with self._lock:
            if self._closed:
                return None
            self._running = [d for d in self._running if d.pending]
            delivery = Delivery(self._client, name, payload, timeout_s=timeout_s, retry_s=retry_s,
                                on_answer=on_answer)
            self._running.append(delivery)
            return delivery

    def close(self) -> None:
        with self._lock:
            self._closed = True
            running, self._running = self._running, []
        for delivery in running:
            delivery.stop()
