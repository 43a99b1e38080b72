"""The device's answers to `cmd/<name>`: parse, validate, decide, and post to the controller — never half-apply.

Runs on Zenoh's query threads, serialised by a lock; it only posts requests (`Controller.apply`, `set_mode`,
`estop`), which the control thread picks up at the start of its next tick. Recording commands take a lock of their
own (closing a file must never delay an estop); listing and fetching recordings change nothing and take none.

At most once: a command may carry a `request_id`; the device remembers the reply it gave to each of the last
REMEMBERED_REQUESTS ids for REMEMBER_S, so a dashboard that lost the reply on a stalled link and retries gets the
same reply (`duplicate: true`) and the push is not applied twice.
"""

from __future__ import annotations

import base64
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict
from typing import Any, Protocol

from ..control.config import ConfigError, ControllerConfig, config_from_dict, merge
from ..control.controller import ModeError, mode_problem
from ..control.telemetry import Mode
from ..link.codec import ProtocolError, decode
from ..link.messages import (
    COMMANDS,
    RecordingChunk,
    RecordStart,
    SetConfig,
    SetMode,
    SimRequest,
    ok_reply,
    parse_no_fields,
    refusal,
    request_id_of,
)
from .backend import sim_controls
from .recordings import Recordings, Refused

log = logging.getLogger("pvitune.device")

EmitEvent = Callable[[str, dict[str, Any]], None]
SIM_FIELDS = ("activity", "intent", "speed")
REMEMBERED_REQUESTS = 256
REMEMBER_S = 600.0
"""Long enough for any Wi-Fi outage a clinician waits through; a retry after that is a new request."""
RECORDING_COMMANDS = ("record_start", "record_stop")
READ_ONLY = ("recordings", "recording_chunk")
"""Answered without a lock and never remembered by request_id: they change nothing (asking twice is harmless) and a
chunk is too big to keep."""
CONFIGS_KEPT = 16
"""Versions whose config the handler remembers (a recording looks up each version its ticks ran)."""


class Controls(Protocol):
    """What the handler asks of the controller: `Controller` itself, or `control_link.ControlLink` in front of the
    control process."""

    version: int
    mode: Mode

    def apply(self, config: ControllerConfig, version: int) -> None: ...

    def set_mode(self, mode: Mode) -> None: ...

    def estop(self) -> None: ...


class Named(Protocol):
    @property
    def name(self) -> str: ...


class RequestMemory:
    """The replies given to the last requests that carried an id (oldest forgotten first, and after REMEMBER_S).

    Thread-safe; the caller holds its command's lock around recall, run and remember, so a retry that arrives while
    the first try is still running waits for it and gets its reply."""

    def __init__(self) -> None:
        self._replies: OrderedDict[str, tuple[float, str, dict[str, Any]]] = OrderedDict()
        self._lock = threading.Lock()

    def recall(self, request_id: str, name: str, now: float) -> dict[str, Any] | None:
        with self._lock:
            return self._recall(request_id, name, now)

    def _recall(self, request_id: str, name: str, now: float) -> dict[str, Any] | None:
        while self._replies:
            oldest = next(iter(self._replies.values()))
            if now - oldest[0] <= REMEMBER_S:
                break
            self._replies.popitem(last=False)
        found = self._replies.get(request_id)
        if found is None:
            return None
        if found[1] != name:
            return refusal(f"request_id {request_id!r} was already used for {found[1]}",
                           {"request_id": f"was already used for {found[1]}"})
        return {**found[2], "duplicate": True}

    def remember(self, request_id: str, name: str, reply: dict[str, Any], now: float) -> None:
        with self._lock:
            self._replies[request_id] = (now, name, reply)
            while len(self._replies) > REMEMBERED_REQUESTS:
                self._replies.popitem(last=False)

    def export(self, newest: int) -> list[list[Any]]:
        """The `newest` entries as JSON-able [id, time, name, reply], oldest first (what a restarted network
        process must still know: `time` is CLOCK_MONOTONIC, the same in every process of the device)."""
        with self._lock:
            items = list(self._replies.items())[-newest:] if newest > 0 else []
        return [[rid, t, name, reply] for rid, (t, name, reply) in items]

    def restore(self, entries: list[list[Any]]) -> None:
        """Entries from `export` (a restarted network process), oldest first; malformed ones are skipped."""
        with self._lock:
            for entry in entries:
                if (isinstance(entry, list) and len(entry) == 4 and isinstance(entry[0], str)
                        and isinstance(entry[1], (int, float)) and isinstance(entry[2], str)
                        and isinstance(entry[3], dict)):
                    self._replies[entry[0]] = (float(entry[1]), entry[2], entry[3])
            while len(self._replies) > REMEMBERED_REQUESTS:
                self._replies.popitem(last=False)


class CommandHandler:
    """Owns the accepted config (dict and version) and the requested mode; `handle` answers one command.

    `recordings`: the device's recorder (None: the recording commands are refused, as in-process test devices
    without a folder have it)."""

    def __init__(self, controller: Controls, backend: Named, config: dict[str, Any], emit: EmitEvent,
                 recordings: Recordings | None = None, on_change: Callable[[], None] = lambda: None) -> None:
        self.controller = controller
        self.backend = backend
        self._patient = sim_controls(backend)
        """The backend's virtual patient, if it has one (`cmd/sim`)."""
        self._on_change = on_change
        """Called (under the lock) after the config, the requested mode or the patient changed: the device keeps
        them where a restarted network process finds them."""
        self.config = config
        """The whole accepted config, normalised (`ControllerConfig.to_dict()`)."""
        self.version = controller.version
        self.mode_requested: Mode = controller.mode
        self._emit = emit
        self._lock = threading.Lock()
        self._recording_lock = threading.Lock()
        self.requests = RequestMemory()
        """Replies by request_id (kept with the device's state, so a restarted network process still knows them)."""
        self.recordings = recordings
        self._configs: OrderedDict[int, dict[str, Any]] = OrderedDict([(self.version, config)])
        self._configs_lock = threading.Lock()

    def config_message(self) -> dict[str, Any]:
        with self._lock:
            return {"version": self.version, "config": self.config}

    def config_of(self, version: int) -> dict[str, Any] | None:
        """The accepted config of a recent `version` (any thread; never waits on a command)."""
        with self._configs_lock:
            return self._configs.get(version)

    def handle(self, name: str, payload: bytes | None) -> dict[str, Any]:
        """The reply to `cmd/<name>` with `payload`; never raises (a bug becomes an ok:false reply)."""
        try:
            if name == "estop":
                with self._lock:
                    return self._estop(payload)  # never refused, whatever the payload: safety first
            if name not in COMMANDS:
                return refusal(f"unknown command {name!r}; commands are {', '.join(COMMANDS)}",
                               {"command": "is not known"})
            message = decode(payload, empty_ok=True)
            request_id = request_id_of(message)
            command: Callable[[dict[str, Any]], dict[str, Any]] = getattr(self, f"_{name}")
            if name in READ_ONLY:
                return _echo(command(message), request_id)
            with self._recording_lock if name in RECORDING_COMMANDS else self._lock:
                now = time.monotonic()
                if request_id is not None:
                    earlier = self.requests.recall(request_id, name, now)
                    if earlier is not None:
                        return earlier
                reply = command(message)
                if request_id is not None:
                    reply["request_id"] = request_id
                    self.requests.remember(request_id, name, reply, now)
                if reply.get("ok"):
                    self._on_change()  # after `remember`: the kept state knows this request's reply too
                return reply
        except (ProtocolError, Refused) as exc:
            return refusal(exc.error, exc.fields)
        except Exception as exc:
            log.exception("command %s failed", name)
            return refusal(f"internal error while handling {name}: {exc}")

    def clients_gone(self, policy: str) -> None:
        """The last dashboard disappeared: under `passive`, a walking pvic/hvc patient falls back to passive (the
        impedance of the reference, no phase-driven push-off); under `keep`, nothing changes but the event."""
        with self._lock:
            applied = policy == "passive" and self.mode_requested in ("pvic", "hvc")
            if applied:
                self.controller.set_mode("passive")
                self.mode_requested = "passive"
                self._on_change()
        self._emit("link_loss_policy", {"policy": policy, "applied": applied})

    def _estop(self, payload: bytes | None) -> dict[str, Any]:
        self.controller.estop()
        self.mode_requested = "off"
        self._on_change()
        self._emit("estop", {})
        try:  # echo a well-formed request_id so a retrying dashboard can match its acknowledgement
            request_id = request_id_of(decode(payload, empty_ok=True))
        except ProtocolError:
            request_id = None
        return _echo(ok_reply(mode="off", estopped=True), request_id)

    def _ping(self, message: dict[str, Any]) -> dict[str, Any]:
        parse_no_fields("ping", message)
        return ok_reply(t=time.time())

    def _set_config(self, message: dict[str, Any]) -> dict[str, Any]:
        request = SetConfig.parse(message)
        candidate = merge(self.config, request.config)
        try:
            cfg = config_from_dict(candidate)
        except ConfigError as exc:
            return refusal(f"config refused: {exc}", exc.fields)
        problem = mode_problem(self.mode_requested, cfg)
        if problem:
            field = "phase" if "phase" in problem else "emg"
            return refusal(f"config refused: mode {self.mode_requested} is requested and {problem}; "
                           "set_mode passive first", {field: problem})
        if request.expected_version is not None and request.expected_version != self.version:
            return refusal(f"stale expected_version: the device is at version {self.version}, not "
                           f"{request.expected_version}; fetch the config and retry",
                           {"expected_version": f"is {request.expected_version}, device is at {self.version}"})
        self.controller.apply(cfg, self.version + 1)
        self.version += 1
        self.config = cfg.to_dict()
        with self._configs_lock:
            self._configs[self.version] = self.config
            while len(self._configs) > CONFIGS_KEPT:
                self._configs.popitem(last=False)
        self._emit("config_applied", {"version": self.version, "changed": sorted(request.config)})
        return ok_reply(version=self.version)

    def _set_mode(self, message: dict[str, Any]) -> dict[str, Any]:
        request = SetMode.parse(message)
        try:
            self.controller.set_mode(request.mode)
        except ModeError as exc:
            return refusal(f"mode {request.mode} refused: {exc}", {"mode": str(exc)})
        self.mode_requested = request.mode
        return ok_reply(mode=request.mode)

    def _sim(self, message: dict[str, Any]) -> dict[str, Any]:
        if self._patient is None:
            return refusal(f"the {self.backend.name} backend has no virtual patient; sim needs --backend sim",
                           {"command": f"not available on the {self.backend.name} backend"})
        request = SimRequest.parse(message)
        try:
            state = self._patient.handle_sim(request)
        except ValueError as exc:
            text = str(exc)
            field = next((f for f in SIM_FIELDS if text.startswith(f)), "sim")
            return refusal(f"sim refused: {text}", {field: text.split(": ", 1)[-1]})
        self._emit("sim_changed", state)
        return ok_reply(**state)

    # ---- recordings ----
    def _recorder(self) -> Recordings:
        if self.recordings is None:
            raise Refused("this device keeps no recordings", {"command": "not available on this device"})
        return self.recordings

    def _record_start(self, message: dict[str, Any]) -> dict[str, Any]:
        request = RecordStart.parse(message)
        sim = self._patient.sim_state() if self._patient is not None else None
        entry = self._recorder().start(request, self.mode_requested, sim)
        return ok_reply(recording=entry.id)

    def _record_stop(self, message: dict[str, Any]) -> dict[str, Any]:
        parse_no_fields("record_stop", message)
        stopped = self._recorder().stop()
        return ok_reply(recording=stopped.recording, samples=stopped.samples,
                        **({"warning": stopped.warning} if stopped.warning else {}))

    def _recordings(self, message: dict[str, Any]) -> dict[str, Any]:
        parse_no_fields("recordings", message)
        return ok_reply(recordings=[asdict(e) for e in self._recorder().entries()])

    def _recording_chunk(self, message: dict[str, Any]) -> dict[str, Any]:
        request = RecordingChunk.parse(message)
        data, total = self._recorder().chunk(request)
        return ok_reply(recording=request.recording, offset=request.offset,
                        data=base64.b64encode(data).decode("ascii"), bytes=total)


def _echo(reply: dict[str, Any], request_id: str | None) -> dict[str, Any]:
    """The reply with the request's id, if it had one."""
    return reply if request_id is None else {**reply, "request_id": request_id}
