"""Message schemas of the wire contract: what the device publishes and replies, and the command requests it parses.

The device builds its messages from these dataclasses (`encode(asdict(...))`); clients receive plain dicts with the
same keys. Request parsing lives here too so that a refusal names the same fields on every side.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..control.telemetry import MODES
from .codec import ProtocolError

COMMANDS = ("set_config", "set_mode", "estop", "sim", "ping")
"""Commands the device answers (`pvitune/<id>/cmd/<name>`); any other name is refused with ok:false."""

EVENT_KINDS = ("started", "stopping", "config_applied", "mode_changed", "estop", "fault", "fault_cleared",
               "sim_changed", "telemetry_dropped")


@dataclass
class LoopStats:
    """Real-time loop figures; also exactly the object `pvitune device --duration S --stats-json` prints."""

    target_hz: float
    """The rate asked for (`--rate`)."""
    rate_hz: float
    """Ticks per second actually achieved: (ticks - 1) / (last tick start - first tick start)."""
    period_error_ms_p50: float
    """Median of |tick start - previous tick start - 1/target_hz|, ms."""
    period_error_ms_p99: float
    period_error_ms_max: float
    overruns: int
    """Ticks whose work ended after the next deadline (the loop then skips the missed deadlines: no drift, no burst)."""
    ticks: int
    tick_us_median: float
    """Work per tick (backend read, controller tick, backend write, hand-off), microseconds."""
    tick_us_p99: float


@dataclass
class TelemetryCounters:
    """What happened to telemetry samples between the control thread and the network."""

    published: int
    """Samples handed to Zenoh (`put` with CongestionControl.DROP: Zenoh may still drop them under congestion)."""
    dropped: int
    """Samples the control thread's bounded hand-off queue discarded (oldest first) because the publisher lagged."""


@dataclass
class Status:
    """`pvitune/<id>/status`: published at >= 1 Hz and on change, and the reply to a get on that key."""

    t: float
    """Unix time of the message, s."""
    device_id: str
    instance: str
    """Random per process start: a change means the device restarted (sequence numbers and versions restart)."""
    backend: str
    """`sim` or `osl`."""
    can_walk: bool
    """Whether the backend may apply impedance on its own at start (`sim`: yes, so it starts in passive)."""
    mode: str
    """Mode in effect on the last tick (faults can force `passive` while `mode_requested` is `pvic`)."""
    mode_requested: str
    """Mode the last accepted `set_mode` (or start-up, or `estop`) asked for."""
    estopped: bool
    """An estop is latched (cleared by the next accepted `set_mode`)."""
    config_version: int
    """Version of the config in effect on the last tick."""
    faults: list[str]
    """Fault names seen in the last 0.5 s (`pvitune.control.telemetry.fault_names`)."""
    fault_mask: int
    """The same as bits."""
    uptime_s: float
    rate_hz: float
    """Target control rate."""
    loop: LoopStats
    """Loop statistics: counters since start, percentiles over the recent window (`window_s`)."""
    window_s: float
    """Length of history the percentiles in `loop` cover, s."""
    telemetry: TelemetryCounters
    sim: dict[str, Any] | None = None
    """`{"activity", "intent", "speed"}` of the virtual patient; null for hardware backends."""
    software: str = ""
    """`pvitune <version>`."""


@dataclass
class ConfigMessage:
    """`pvitune/<id>/config`: the reply to a get, the whole accepted config and its version."""

    version: int
    """Version of the last accepted config (in effect from the next tick on)."""
    config: dict[str, Any]
    """The complete, normalised controller config (`ControllerConfig.to_dict()`)."""


@dataclass
class Event:
    """`pvitune/<id>/events`: one thing that happened on the device."""

    kind: str
    """One of EVENT_KINDS."""
    t: float
    """Unix time, s."""
    data: dict[str, Any] = field(default_factory=dict)
    """Kind-specific fields, flattened into the message next to `kind` and `t`."""

    def to_message(self) -> dict[str, Any]:
        return {"t": self.t, "kind": self.kind, **self.data}


def ok_reply(**data: Any) -> dict[str, Any]:
    return {"ok": True, **data}


def refusal(error: str, fields: dict[str, str] | None = None) -> dict[str, Any]:
    """A refused command: a sentence and, per offending field path, its problem."""
    return {"ok": False, "error": error, "fields": dict(fields or {})}


def _unknown(message: dict[str, Any], allowed: set[str]) -> dict[str, str]:
    return {k: "is not a known field" for k in message if k not in allowed and k != "v"}


@dataclass(frozen=True)
class SetConfig:
    """`cmd/set_config`: a partial config merged into the current one, validated as a whole, applied atomically."""

    config: dict[str, Any]
    """Partial controller config: nested mappings merge, anything else (lists, null) replaces."""
    expected_version: int | None = None
    """If given, refused unless it equals the device's current config version (two dashboards cannot overwrite
    each other unknowingly)."""

    @classmethod
    def parse(cls, message: dict[str, Any]) -> SetConfig:
        problems = _unknown(message, {"config", "expected_version"})
        partial = message.get("config")
        if not isinstance(partial, dict):
            problems["config"] = "is required" if partial is None else "must be a JSON object (a partial config)"
        expected = message.get("expected_version")
        if expected is not None and (isinstance(expected, bool) or not isinstance(expected, int)):
            problems["expected_version"] = "must be an integer or null"
        if problems:
            raise ProtocolError("set_config request is malformed", problems)
        return cls(partial, expected)


@dataclass(frozen=True)
class SetMode:
    """`cmd/set_mode`: change the requested mode (also clears a latched estop)."""

    mode: str
    """One of `off`, `passive`, `pvic` (needs a phase calibration), `hvc` (also an EMG calibration)."""

    @classmethod
    def parse(cls, message: dict[str, Any]) -> SetMode:
        problems = _unknown(message, {"mode"})
        mode = message.get("mode")
        if mode not in MODES:
            problems["mode"] = "is required" if mode is None else f"must be one of {', '.join(MODES)}"
        if problems:
            raise ProtocolError("set_mode request is malformed", problems)
        return cls(mode)


@dataclass(frozen=True)
class SimRequest:
    """`cmd/sim` (virtual patient only): change what the patient does; omitted fields stay as they are."""

    activity: str | None = None
    """`walk`, `stand`, `mvc_plantarflex`, `mvc_dorsiflex`, `tiptoe`, ... (the backend lists them when refusing)."""
    intent: float | None = None
    """0..1, strength of the volitional effort."""
    speed: str | None = None
    """`Very Slow`, `Slow`, `Free`."""

    @classmethod
    def parse(cls, message: dict[str, Any]) -> SimRequest:
        problems = _unknown(message, {"activity", "intent", "speed"})
        activity, intent, speed = message.get("activity"), message.get("intent"), message.get("speed")
        if activity is not None and not isinstance(activity, str):
            problems["activity"] = "must be a string"
        if intent is not None and (isinstance(intent, bool) or not isinstance(intent, (int, float))):
            problems["intent"] = "must be a number in 0..1"
        if speed is not None and not isinstance(speed, str):
            problems["speed"] = "must be a string"
        if problems:
            raise ProtocolError("sim request is malformed", problems)
        return cls(activity, None if intent is None else float(intent), speed)
