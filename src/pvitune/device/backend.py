"""What the real-time loop needs from a source of sensor data and a sink for torque: the Backend protocol."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from ..control.controller import SensorSample


class BackendError(RuntimeError):
    """A backend could not start (missing hardware, bad settings); the message says which and why."""


@runtime_checkable
class Backend(Protocol):
    """One tick = `read()`, the controller, then `write_torque(nm)`; `close()` once at the end.

    Implementations: `SimBackend` (the virtual patient; lockstep, its clock advances one period per
    `write_torque`) and `OslBackend` (the Open-Source Leg through the opensourceleg SDK).
    """

    name: str
    """Reported in status: `sim` or `osl`."""
    can_walk: bool
    """True if the device may start in passive (apply impedance without being told); False starts in off."""
    clock: Callable[[], float] | None
    """The clock `SensorSample.t` is on, for the controller's staleness check; None if samples are always fresh
    (a lockstep simulation)."""

    def read(self) -> SensorSample: ...

    def write_torque(self, torque_nm: float) -> None: ...

    def close(self) -> None:
        """Leave the hardware safe (zero torque, motors off); called once, also after errors."""

    def handle_sim(self, request: Any) -> dict[str, Any]:
        """Apply a `cmd/sim` request (messages.SimRequest) and return the new state for the reply; raise
        ValueError with the field name first (`"activity: ..."`) if refused. Hardware backends raise
        NotImplementedError."""

    def sim_state(self) -> dict[str, Any] | None:
        """`{"activity", "intent", "speed"}` for status, None for hardware."""
