"""The dashboard's one view of the device: a `DeviceClient` plus what the panels draw from.

Everything the panels show is server-side state held here and in the `CurveDraft`, so several browser tabs see the
same thing. The refresh loop calls `poll()`: it drains telemetry into the ring, cuts strides, notices a device that
went away (the client's 1 s lease, plus no telemetry for STALE_TELEMETRY_S) or came back (resync: config reloaded,
the draft follows it, the ring is cleared after a restart), and returns a `Frame`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..link import DeviceClient, LinkError
from .curve_draft import CurveDraft
from .live_data import StrideTracker, TelemetryRing

log = logging.getLogger(__name__)

STALE_TELEMETRY_S = 0.5
"""No telemetry for this long (the device sends 220 samples/s) means the link is lost, whatever the Zenoh session
says yet: its lease notices a silent peer only after about 1.5 s."""
WINDOW_S = 10.0
"""History the time plots show."""
PING_PERIOD_S = 1.0


@dataclass(frozen=True)
class Reply:
    """The device's answer to a command, or why there was none."""

    ok: bool
    error: str = ""
    fields: dict[str, str] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    """The whole reply (e.g. `version` after set_config)."""

    @classmethod
    def of(cls, reply: dict[str, Any]) -> Reply:
        return cls(bool(reply.get("ok")), str(reply.get("error") or ""), dict(reply.get("fields") or {}), reply)


@dataclass(frozen=True)
class Frame:
    """A snapshot for one refresh of every panel."""

    now: float
    """Wall-clock time of the snapshot (time.time())."""
    connected: bool
    """Device present and its config/status fetched."""
    streaming: bool
    """Telemetry arrived in the last STALE_TELEMETRY_S."""
    telemetry_age_s: float
    """Seconds since the last telemetry arrived (inf before the first)."""
    lost_for_s: float
    """Seconds since the device was last seen (0 while connected)."""
    device_id: str
    status: dict[str, Any] | None
    config: dict[str, Any] | None
    """The device's whole config (`ControllerConfig.to_dict()` form)."""
    config_version: int | None
    latest: dict[str, Any] | None
    """Newest telemetry sample."""
    window: dict[str, np.ndarray]
    """Last WINDOW_S of telemetry, numeric columns."""
    new_samples: list[dict[str, Any]]
    """The telemetry samples (raw dicts, oldest first) that arrived since the previous frame: what a panel that
    needs every sample (e.g. a calibration wizard counting strides) consumes. Never drain the client yourself."""
    strides: StrideTracker
    link_latency_ms: float
    """Round trip of the last ping command (NaN if none answered)."""
    samples_lost: int


class DeviceSession:
    """Owns the `DeviceClient` and the dashboard's copy of device state."""

    def __init__(self, client: DeviceClient) -> None:
        self.client = client
        self.ring = TelemetryRing()
        self.strides = StrideTracker()
        self.draft: CurveDraft | None = None
        """Created from the device's config on first connection; panels wait for it."""
        self._cursor = 0
        self._last_sample_wall = math.nan
        self._last_seen_wall = time.time()
        self._instance: str | None = None
        self._config_version: int | None = None
        self._ping_ms = math.nan
        self._stop = threading.Event()
        self._adopted: dict[str, Any] | None = None
        """The client's config message the draft last followed (the client replaces it on every refresh)."""
        client.on_connection(self._on_connection)
        self._resync_needed = threading.Event()
        if client.connected:
            self._resync_needed.set()
        self._pinger = threading.Thread(target=self._ping_loop, name="dashboard-ping", daemon=True)
        self._pinger.start()

    @property
    def device_id(self) -> str:
        return self.client.device_id

    # ---- commands (called from GUI callbacks on viser's thread pool; they block up to the client's timeout) ----
    def command(self, name: str, payload: dict[str, Any] | None = None) -> Reply:
        try:
            return Reply.of(self.client.command(name, payload))
        except LinkError as exc:
            return Reply(False, f"{exc}. Is the device running and reachable?")

    def push_draft(self) -> Reply:
        """Send the draft's curves with its base version; on success the draft follows the new config."""
        draft = self.draft
        if draft is None:
            return Reply(False, "not connected to a device yet")
        try:
            reply = Reply.of(self.client.set_config(draft.partial_config(), expected_version=draft.base_version))
        except LinkError as exc:
            return Reply(False, f"{exc}. The device kept its config.")
        if reply.ok:
            draft.pushed(int(reply.data.get("version", draft.device_version + 1)))
        return reply

    # ---- the refresh loop's side ----
    def poll(self) -> Frame:
        now = time.time()
        if self._resync_needed.is_set():
            self._resync_needed.clear()
            self._resync()
        samples = self.client.drain_telemetry()
        if samples:
            self.ring.extend(samples)
            self._last_sample_wall = now
            cols, self._cursor = self.ring.since(self._cursor)
            self.strides.update(cols)
        connected = self.client.connected
        if connected:
            self._last_seen_wall = now
        status = self.client.last_status
        self._follow_config(status)
        cfg_msg = self.client.last_config
        return Frame(
            now=now, connected=connected, streaming=now - self._last_sample_wall < STALE_TELEMETRY_S,
            telemetry_age_s=now - self._last_sample_wall if math.isfinite(self._last_sample_wall) else math.inf,
            lost_for_s=0.0 if connected else now - self._last_seen_wall, device_id=self.device_id,
            status=status, config=cfg_msg.get("config") if cfg_msg else None,
            config_version=self._config_version, latest=self.ring.latest, window=self.ring.window(WINDOW_S),
            new_samples=samples,
            strides=self.strides, link_latency_ms=self._ping_ms, samples_lost=self.client.telemetry_stats.missing)

    def _on_connection(self, connected: bool) -> None:
        """Supervisor thread: only flag it; the refresh thread does the work."""
        if connected:
            self._resync_needed.set()

    def _resync(self) -> None:
        status = self.client.last_status or {}
        instance = status.get("instance")
        if instance != self._instance:
            if self._instance is not None:
                log.info("device %s restarted: clearing telemetry", self.device_id)
            self.ring.clear()
            self._cursor = 0
            self.strides.reset()
            self._instance = instance
        self._adopt_config()

    def _follow_config(self, status: dict[str, Any] | None) -> None:
        """Status or a config_applied event says the config changed: adopt the client's refreshed copy."""
        cfg_msg = self.client.last_config
        if cfg_msg is None:
            return
        if cfg_msg is not self._adopted:
            self._adopt_config()
        elif (status and isinstance(status.get("config_version"), int) and self.client.connected
              and status["config_version"] > int(cfg_msg.get("version", 0))):
            try:  # the device runs a newer config but its event was missed: fetch it (rare; one round trip)
                self.client.config()
            except LinkError as exc:
                log.info("config refresh failed: %s", exc)

    def _adopt_config(self) -> None:
        cfg_msg = self.client.last_config
        if cfg_msg is None:
            return
        self._adopted = cfg_msg
        version, config = int(cfg_msg["version"]), cfg_msg["config"]
        self._config_version = version
        if self.draft is None:
            self.draft = CurveDraft(config, version)
        else:
            self.draft.device_changed(config, version)

    def _ping_loop(self) -> None:
        while not self._stop.wait(PING_PERIOD_S):
            if not self.client.connected:
                self._ping_ms = math.nan
                continue
            t0 = time.perf_counter()
            try:
                self.client.ping(timeout=1.0)
                self._ping_ms = (time.perf_counter() - t0) * 1e3
            except LinkError:
                self._ping_ms = math.nan

    def close(self) -> None:
        self._stop.set()
        self._pinger.join(timeout=2.0)
        self.client.close()
