"""Phase (CPC) calibration wizard: walk 10–20 strides in passive, calibrate, review, accept → push."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.calibration_error import CalibrationError
from ..control.cpc import PhaseCalibration, Strides, calibrate_phase
from ..control.gait import strikes_from_flags
from ..control.phase import phase_deg_array
from .base import StepView, Wizard, WizardDevice


@dataclass(frozen=True)
class PhaseSettings:
    strides: int = 15
    """Complete strides to collect (10–20, as in the paper)."""
    max_seconds: float = 120.0
    """Give up (with a reason) if the strides do not come within this long."""
    method: str = "fused"


class PhaseWizard(Wizard):
    title = "Phase calibration (CPC)"

    def __init__(self, device: WizardDevice, settings: PhaseSettings = PhaseSettings()) -> None:
        super().__init__(device)
        if not 10 <= settings.strides <= 20:
            raise ValueError(f"strides: must be between 10 and 20, got {settings.strides}")
        self.settings = settings
        self.calibration: PhaseCalibration | None = None
        self._rows: list[tuple[float, float, float, int]] = []
        self._t0: float | None = None

    def start(self) -> None:
        self._prepare("walk")
        self._rows, self._t0, self.calibration, self.error = [], None, None, None
        self.step = "walking"

    redo = start

    def feed(self, samples: list[dict]) -> None:
        self._observe_time(samples)
        if self.step != "walking":
            return
        for s in samples:
            if s.get("tibia_angle_deg") is None or s.get("tibia_velocity_dps") is None:
                continue
            self._rows.append((float(s["t"]), float(s["tibia_angle_deg"]), float(s["tibia_velocity_dps"]),
                               int(s.get("heel_strike") or 0)))
            if self._t0 is None:
                self._t0 = float(s["t"])

    def strides_counted(self) -> int:
        return max(0, sum(r[3] for r in self._rows) - 1)

    def poll(self) -> None:
        if self.step != "walking":
            return
        if self.strides_counted() >= self.settings.strides:
            self._compute()
        elif self._t0 is not None and self._last_t is not None \
                and self._last_t - self._t0 > self.settings.max_seconds:
            self.step = "failed"
            self.error = (f"only {self.strides_counted()} strides in {self.settings.max_seconds:.0f} s; check the "
                          "heel sensor and its threshold, then redo")

    def _compute(self) -> None:
        t, theta, vel, hs = (np.array(c) for c in zip(*self._rows))
        strikes = strikes_from_flags(hs)
        try:
            self.calibration = calibrate_phase(Strides.from_recording(t, theta, vel, strikes,
                                                                      self.settings.strides))
            self.step, self.error = "review", None
        except CalibrationError as exc:
            self.step, self.error = "failed", f"calibration refused: {exc}"

    def accept(self) -> dict:
        if self.calibration is None:
            raise RuntimeError("nothing to accept: the calibration has not succeeded")
        return self.push({"phase": self.calibration.to_phase_config(self.settings.method).to_dict()})

    def portraits(self) -> dict[str, np.ndarray]:
        """Raw (theta, thetadot) and scaled (Theta, Thetadot) portraits of the walk, and the map, for plotting."""
        if not self._rows:
            return {}
        _, theta, vel, _ = (np.array(c) for c in zip(*self._rows))
        out = {"theta": theta, "thetadot": vel}
        if self.calibration is not None:
            cpc = self.calibration.cpc
            out["Theta"] = theta - cpc.x0_deg
            out["Thetadot"] = cpc.k_s * (vel - cpc.y0_dps)
            phi = np.linspace(0, 360, 361)
            out["map_phi"], out["map_gait"] = phi, self.calibration.phase_map.evaluate(phi)
            out["phi"] = phase_deg_array(theta, vel, cpc)
        return out

    def view(self) -> StepView:
        n, target = self.strides_counted(), self.settings.strides
        q = self.calibration.quality.to_dict() if self.calibration and self.calibration.quality else {}
        instruction = {
            "idle": "Put the patient on the treadmill at a steady, comfortable speed, then press Start.",
            "walking": "Walk steadily. The prosthesis is in passive mode; strides are counted at each heel strike.",
            "review": "Check the portrait and the errors. Accept pushes the calibration to the device.",
            "failed": "The calibration was refused. Fix the cause below, then Redo.",
            "done": f"Phase calibration applied (config version {self.pushed_version}).",
        }[self.step]
        return StepView(self.title, self.step, instruction, min(1.0, n / target) if self.step == "walking" else
                        float(self.step in ("review", "done")), f"strides {min(n, target)} / {target}", q,
                        self.error, self.step == "review", self.step in ("review", "failed"))
