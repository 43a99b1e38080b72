"""The virtual patient as a backend. Lockstep: each `write_torque` advances the patient by one period, so the
simulated clock follows the loop's; a late tick delays the patient rather than making its data stale."""

from __future__ import annotations

import threading
from typing import Any

from ..control.controller import SensorSample
from ..link.messages import SimRequest

SIM_REPLY_TIMEOUT_S = 1.0
_Outcome = list[dict[str, Any] | ValueError]
"""Filled by the control thread with the patient's new state, or with why it refused the request."""


class SimBackend:
    """`Backend` and `SimControls` over a `VirtualPatient`."""

    name = "sim"
    can_walk = True
    clock = None

    def __init__(self, rate_hz: float, body_mass_kg: float, seed: int = 0, band: str = "Slow",
                 gait: str = "typical") -> None:
        from ..sim import VirtualPatient  # the simulator is only needed by this backend
        from ..sim.params import GAITS

        self.patient = VirtualPatient(rate_hz=rate_hz, seed=seed, band=band, body_mass_kg=body_mass_kg,
                                      habits=GAITS[gait])
        self._request: tuple[SimRequest, threading.Event, _Outcome] | None = None
        self._lock = threading.Lock()

    def read(self) -> SensorSample:
        request = self._request
        if request is not None:
            self._apply_request(*request)
        return self.patient.read()

    def write_torque(self, torque_nm: float, stiffness_nm_per_deg: float = 0.0,
                     damping_nms_per_deg: float = 0.0) -> None:
        self.patient.write_torque(torque_nm, stiffness_nm_per_deg, damping_nms_per_deg)

    def close(self) -> None:
        self.patient.close()

    def sim_state(self) -> dict[str, Any]:
        p = self.patient
        return {"activity": p.activity, "intent": p.intent, "speed": p.speed}

    def handle_sim(self, request: SimRequest) -> dict[str, Any]:
        """Apply `request` on the control thread between two ticks (the patient is not thread-safe) and wait for
        it; ValueError `"<field>: <problem>"` if the patient refused it (then nothing changed)."""
        with self._lock:  # one request at a time
            done = threading.Event()
            outcome: _Outcome = []
            self._request = (request, done, outcome)
            if not done.wait(SIM_REPLY_TIMEOUT_S):
                self._request = None
                raise TimeoutError("the control loop did not pick up the sim request")
            result = outcome[0]
            if isinstance(result, ValueError):
                raise result
            return result

    def apply_sim(self, request: SimRequest) -> dict[str, Any]:
        """Apply `request` now (the caller is the control loop, between two ticks); the new state, or ValueError
        `"<field>: <problem>"` (then nothing changed)."""
        self.patient.set_activity(request.activity, request.intent, request.speed)
        return self.sim_state()

    def _apply_request(self, request: SimRequest, done: threading.Event, outcome: _Outcome) -> None:
        self._request = None
        try:
            outcome.append(self.apply_sim(request))
        except ValueError as exc:
            outcome.append(exc)
        done.set()
