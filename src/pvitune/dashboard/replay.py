"""`pvitune dashboard --replay FILE`: a recording played through the live panels, without a device.

The panels see exactly what they see live: a `DeviceSession` whose client is a `ReplayClient`, a `DeviceClient` with
no network that hands out the recording's samples as telemetry at the pace of the replay clock (`Player`: pause,
0.25x to 4x, scrub), a status and a config made from the recording (the config in force at each sample's
`config_version`). So the ring, the strides, the config adoption and every panel run their live code unchanged.
Commands are answered, at once, with the refusal "replay: no device" (the panels show it where they show a
device's refusal).

A scrub is a device restart to the session: a new status `instance`, so the ring and the strides are cleared, then
the RECORDING_PREROLL_S before the new position are delivered at once (the 10 s plots are full straight away). While
paused, no sample arrives and the frame still counts as streaming: the picture is frozen, not lost.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np
from typing_extensions import override

from ..control.telemetry import fault_names
from ..link import DeviceClient, NoReply, TelemetryStats
from ..link.messages import ConfigMessage, EventMessage, Reply, StatusMessage, TelemetrySample
from ..recording import Recording, RecordingError, config_history, read_recording
from .device_session import WINDOW_S, DeviceSession, Frame

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
PREROLL_S = WINDOW_S
"""Recording seconds delivered at once after a scrub (what the time plots show)."""
NO_DEVICE = "replay: no device"


class Player:
    """The replay clock over the recording's `t` column: which samples are due now. Thread-safe (GUI callbacks
    pause, change the speed and seek; the refresh thread takes what is due)."""

    def __init__(self, t: np.ndarray, clock: Callable[[], float] = time.monotonic) -> None:
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise RecordingError("column 't' must hold at least two finite, non-decreasing times to replay")
        self.t = t
        self._clock = clock
        self._lock = threading.Lock()
        self._speed = 1.0
        self._paused = False
        self._anchor_wall = clock()
        self._anchor_t = float(t[0])
        self._next = 0
        """Index of the next sample to deliver."""
        self._delivered_t: float | None = None
        """Recording time of the newest sample delivered since the last scrub (None: none yet)."""
        self.seeks = 0
        """Scrubs so far (each one restarts the session's picture)."""

    @property
    def start_s(self) -> float:
        return float(self.t[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def paused(self) -> bool:
        return self._paused

    def position(self) -> float:
        """Recording time of the replay now (`t` units), within [t[0], t[-1]]."""
        with self._lock:
            return self._position(self._clock())

    def _position(self, now: float) -> float:
        if self._paused:
            return self._anchor_t
        return min(float(self.t[-1]), self._anchor_t + (now - self._anchor_wall) * self._speed)

    def _anchor(self, t: float) -> None:
        self._anchor_wall, self._anchor_t = self._clock(), t

    def pause(self) -> None:
        """Freeze at the newest sample already delivered, not at the clock: the picture the clinician paused on is
        the one that stays (samples due since the last refresh are never drawn after the pause is shown)."""
        with self._lock:
            if not self._paused:
                at = self._position(self._clock())
                self._anchor(at if self._delivered_t is None else min(at, self._delivered_t))
                self._paused = True

    def play(self) -> None:
        """Play on; from the start again when at the end."""
        with self._lock:
            if not self._paused:
                return
            at_end = self._anchor_t >= float(self.t[-1])
            self._paused = False
            if at_end:
                self._seek(float(self.t[0]))
            else:
                self._anchor(self._anchor_t)

    def set_speed(self, speed: float) -> None:
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(f'{s:g}' for s in SPEEDS)}, not {speed!r}")
        with self._lock:
            self._anchor(self._position(self._clock()))
            self._speed = speed

    def seek(self, t: float) -> None:
        """Jump to recording time `t` (clamped to the recording)."""
        if not math.isfinite(t):
            raise ValueError(f"position must be a finite time, not {t!r}")
        with self._lock:
            self._seek(min(max(t, float(self.t[0])), float(self.t[-1])))

    def _seek(self, t: float) -> None:
        self._anchor(t)
        self._next = int(np.searchsorted(self.t, t - PREROLL_S, side="left"))
        self._delivered_t = None
        self.seeks += 1

    def due(self) -> tuple[int, int]:
        """[start, end) of the samples due since the last call; at the end of the recording the player pauses."""
        with self._lock:
            now = self._clock()
            pos = self._position(now)
            end = int(np.searchsorted(self.t, pos, side="right"))
            start, self._next = self._next, max(self._next, end)
            if end > start:
                self._delivered_t = float(self.t[end - 1])
            if not self._paused and pos >= float(self.t[-1]):
                self._anchor(pos)
                self._paused = True
            return start, max(start, end)


def _config_messages(rec: Recording) -> dict[int, ConfigMessage]:
    """The recording's configs by version (a config without a version: the version of the samples)."""
    versions = rec.column("config_version") if "config_version" in rec.data.columns else np.array([1.0])
    finite = versions[np.isfinite(versions)]
    first = int(finite[0]) if finite.size else 1
    out: dict[int, ConfigMessage] = {}
    for entry in config_history(rec.meta):
        version = entry.get("version")
        v = int(version) if isinstance(version, int) else first
        out[v] = {"v": 1, "version": v, "config": entry["config"]}
    return out


def _as_sample(row: dict[str, Any]) -> dict[str, Any]:
    """A row as live telemetry has it: null (None) where the recording has NaN."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


class ReplayClient(DeviceClient):
    """A `DeviceClient` without a network: the recording's samples are its telemetry, at the `Player`'s pace.

    `DeviceClient.__init__` opens a Zenoh session, which a replay must not: it is not called, and every public
    method the dashboard uses is overridden here (the shorthands `set_config`, `set_mode`, `sim`... go through
    `command`, refused with NO_DEVICE).
    """

    def __init__(self, rec: Recording, player: Player) -> None:
        self.timeout = 0.0
        self.name = None
        self.player = player
        self.data = rec.data.reset_index(drop=True)
        self.meta = rec.meta
        self.device_id = str(rec.meta.get("device_id") or "replay")
        self.telemetry_stats = TelemetryStats()
        self.latest_telemetry: TelemetrySample | None = None
        self.resyncs = 0
        self._configs = _config_messages(rec)
        self._connection_callbacks: list[Callable[[bool], None]] = []
        self._seen_seeks = player.seeks
        self.last_config: ConfigMessage | None = next(iter(self._configs.values()), None)
        self.last_status: StatusMessage | None = self._status(self._row(0))

    # ---- the DeviceClient interface ----
    @property
    @override
    def connected(self) -> bool:
        return True

    @override
    def wait_connected(self, timeout: float) -> bool:
        return True

    @override
    def list_devices(self) -> list[str]:
        return [self.device_id]

    @override
    def on_connection(self, callback: Callable[[bool], None]) -> None:
        self._connection_callbacks.append(callback)

    @override
    def on_status(self, callback: Callable[[StatusMessage], None]) -> None:
        """Never called: the replay's status is read, not published."""

    @override
    def on_event(self, callback: Callable[[EventMessage], None]) -> None:
        """Never called: a replay has no live events."""

    @override
    def on_telemetry(self, callback: Callable[[TelemetrySample], None]) -> None:
        """Never called: the session drains."""

    @override
    def drain_telemetry(self, max_items: int | None = None) -> list[TelemetrySample]:
        """The samples due on the replay clock, the status and config of the newest one."""
        start, end = self.player.due()
        if end <= start:
            return []
        rows = cast(list[TelemetrySample], [_as_sample(r) for r in self.data.iloc[start:end].to_dict("records")])
        self.telemetry_stats.received += len(rows)
        self.latest_telemetry = rows[-1]
        self.last_status = self._status(rows[-1])
        version = self.last_status["config_version"]
        self.last_config = self._configs.get(version, self.last_config)
        return rows

    @override
    def drain_events(self) -> list[EventMessage]:
        return []

    @override
    def status(self, timeout: float | None = None) -> StatusMessage:
        assert self.last_status is not None
        return self.last_status

    @override
    def config(self, timeout: float | None = None) -> ConfigMessage:
        if self.last_config is None:
            raise NoReply(f"{NO_DEVICE}: the recording holds no config")
        return self.last_config

    @override
    def command(self, name: str, payload: Mapping[str, Any] | None = None, timeout: float | None = None,
                request_id: str | None = None) -> Reply:
        return cast(Reply, {"v": 1, "ok": False, "error": NO_DEVICE, "fields": {"command": NO_DEVICE},
                            **({"request_id": request_id} if request_id else {})})

    @override
    def ping(self, timeout: float | None = None) -> Reply:
        raise NoReply(NO_DEVICE)  # no link: no latency to show

    @override
    def close(self, timeout_s: float = 2.0) -> None:
        """Nothing to close."""

    # ---- the replay's side ----
    def restart_if_scrubbed(self) -> None:
        """After a scrub: a new status instance and a resync (the session clears its picture, as after a device
        restart). Called by the refresh thread before it polls."""
        seeks = self.player.seeks
        if seeks == self._seen_seeks:
            return
        self._seen_seeks = seeks
        start = int(np.searchsorted(self.player.t, self.player.position(), side="left"))
        self.last_status = self._status(self._row(min(start, len(self.data) - 1)))
        for callback in self._connection_callbacks:
            callback(True)

    def _row(self, i: int) -> dict[str, Any]:
        return cast(dict[str, Any], self.data.iloc[i].to_dict())

    def _status(self, sample: Mapping[str, Any]) -> StatusMessage:
        meta = self.meta
        mask = sample.get("faults")
        mask = int(mask) if isinstance(mask, (int, float)) and math.isfinite(mask) else 0
        version = sample.get("config_version")
        version = int(version) if isinstance(version, (int, float)) and math.isfinite(version) else \
            next(iter(self._configs), 1)
        mode = str(sample.get("mode") or meta.get("mode") or "passive")
        requested = str(sample.get("mode_requested") or meta.get("mode_requested") or mode)
        sim = ({"activity": meta.get("activity") or "walk", "intent": meta.get("intent"), "speed": meta["band"]}
               if meta.get("band") else None)
        return cast(StatusMessage, {
            "v": 1, "t": time.time(), "device_id": self.device_id, "instance": f"replay-{self.player.seeks}",
            "backend": "replay", "can_walk": False, "mode": mode, "mode_requested": requested,
            "estopped": requested == "off" and mode == "off", "config_version": version,
            "faults": fault_names(mask), "fault_mask": mask, "uptime_s": 0.0,
            "rate_hz": float(meta.get("rate_hz") or 220.0), "loop": {}, "window_s": 0.0, "telemetry": {},
            "sim": sim, "software": str(meta.get("software") or ""), "network": None, "recording": None})


class ReplaySession(DeviceSession):
    """The dashboard's session on a recording instead of a device (see the module docstring)."""

    def __init__(self, rec: Recording, source: str) -> None:
        self.source = source
        """The file played (shown in the header)."""
        self.player = Player(rec.column("t"))
        self.replay_client = ReplayClient(rec, self.player)
        super().__init__(self.replay_client)

    @classmethod
    def open(cls, path: str | Path) -> ReplaySession:
        """The recording at `path` (Parquet, CSV or MCAP), ready to play; a RecordingError names what is wrong."""
        rec = read_recording(path)
        missing = [c for c in ("t", "seq", "stride", "ankle_angle_deg") if c not in rec.data.columns]
        if missing:
            raise RecordingError(f"{path}: missing column{'s' if len(missing) > 1 else ''} "
                                 f"{', '.join(map(repr, missing))}: not a telemetry recording")
        try:
            return cls(rec, Path(path).name)
        except RecordingError as exc:
            raise RecordingError(f"{path}: {exc}") from exc

    @override
    def poll(self) -> Frame:
        self.replay_client.restart_if_scrubbed()
        frame = super().poll()
        if self.player.paused and frame.latest is not None:
            return replace(frame, streaming=True, telemetry_age_s=0.0)  # frozen on purpose, not lost
        return frame
