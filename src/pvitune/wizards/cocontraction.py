"""Co-contraction wizard: 30 s of passive walking -> m_GAS, m_TA and the bisector m0; accept pushes the EMG
calibration (with the MVA and rest baseline from the MVA wizard or the device's current ones)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.calibration_error import CalibrationError
from ..control.volitional import EmgCalibration, cocontraction_slopes, normalise
from .base import StepView, Wizard, WizardDevice
from .mva import MvaResult
from .steps import StepRunner, TimedStep


@dataclass(frozen=True)
class CocontractionSettings:
    walk_s: float = 30.0
    threshold: float = 0.5
    """The paper's 0.5 on u_p and u_d that separates plantarflexion from dorsiflexion samples."""
    min_samples: int = 20


class CocontractionWizard(Wizard):
    title = "Co-contraction (m_GAS, m_TA)"

    def __init__(self, device: WizardDevice, mva_result: MvaResult | None = None,
                 settings: CocontractionSettings = CocontractionSettings()) -> None:
        super().__init__(device)
        self.settings = settings
        self.mva_result = mva_result
        self.calibration: EmgCalibration | None = None
        self.up = self.ud = np.empty(0)
        self._runner = StepRunner()

    def _mva_fields(self) -> dict[str, float]:
        if self.mva_result is not None:
            return self.mva_result.emg_fields()
        emg = ((self.device.last_config or {}).get("config") or {}).get("emg")
        if not emg:
            raise RuntimeError("run the MVA calibration first: co-contraction slopes need MVA_GAS and MVA_TA")
        return {k: emg[k] for k in ("rest_gas", "rest_ta", "mva_gas", "mva_ta")}

    def start(self) -> None:
        self._mva_fields()
        self._prepare("walk")
        self._runner = StepRunner()
        self._runner.queue.append(TimedStep("walk", self.settings.walk_s, "walk", "walk"))
        self._runner.advance(None)
        self.calibration, self.error, self.step = None, None, "walking"

    redo = start

    def feed(self, samples: list[dict]) -> None:
        self._observe_time(samples)
        self._runner.feed(samples)

    def poll(self) -> None:
        walk = self._runner.current
        if walk is None:
            return
        self._runner.advance(self._last_t)
        if self._runner.current is None:
            self._compute(walk)

    def _compute(self, walk: TimedStep) -> None:
        f = self._mva_fields()
        cal = EmgCalibration.from_slopes(f["mva_gas"], f["mva_ta"], 2.0, 0.5, f["rest_gas"], f["rest_ta"])
        g, a = walk.envelopes(0.5)
        norm = np.array([normalise(x, y, cal) for x, y in zip(g, a)]).reshape(-1, 2)
        self.up, self.ud = norm[:, 0], norm[:, 1]
        try:
            m_gas, m_ta = cocontraction_slopes(self.up, self.ud, self.settings.min_samples, self.settings.threshold)
            self.calibration = EmgCalibration.from_slopes(f["mva_gas"], f["mva_ta"], m_gas, m_ta,
                                                          f["rest_gas"], f["rest_ta"])
            self.step, self.error = "review", None
        except CalibrationError as exc:
            self.step, self.error = "failed", f"calibration refused: {exc}"

    def accept(self) -> dict:
        if self.calibration is None:
            raise RuntimeError("nothing to accept: the co-contraction calibration has not succeeded")
        return self.push({"emg": self.calibration.to_dict()})

    def view(self) -> StepView:
        cur = self._runner.current
        left = cur.left(self._last_t) if cur else 0.0
        total = self.settings.walk_s
        c = self.calibration
        result = {"m_gas": c.m_gas, "m_ta": c.m_ta, "m0": c.m0} if c else {}
        instruction = {
            "idle": "Walk on the treadmill for 30 s in passive mode, naturally, without extra effort. Press Start.",
            "walking": "Walk naturally. The prosthesis is in passive mode.",
            "review": "Check the scatter: GAS-dominant samples above the bisector, TA-dominant below. Accept pushes "
                      "the EMG calibration.",
            "failed": "The calibration was refused. Fix the cause below, then Redo.",
            "done": f"EMG calibration applied (config version {self.pushed_version}).",
        }[self.step]
        progress = 1.0 - left / total if self.step == "walking" else float(self.step in ("review", "done"))
        return StepView(self.title, self.step, instruction, progress,
                        f"{left:.0f} s left" if self.step == "walking" else "", result, self.error,
                        self.step == "review", self.step in ("review", "failed"))
