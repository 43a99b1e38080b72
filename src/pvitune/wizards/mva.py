"""Rest baseline and MVA wizard: rest, then n maximal plantarflexion and n maximal dorsiflexion contractions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.calibration_error import CalibrationError
from ..control.volitional import contraction_peaks, mva, rest_baseline
from .base import StepView, Wizard, WizardDevice
from .steps import StepRunner, TimedStep

SETTLE_S = 0.5
"""Skip the start of a rest step: the 300 ms envelope still holds the previous activity."""
MUSCLES = {"GAS": ("mvc_plantarflex", "plantarflex: push the toes down as hard as you can"),
           "TA": ("mvc_dorsiflex", "dorsiflex: pull the toes up as hard as you can")}


@dataclass(frozen=True)
class MvaSettings:
    contractions: int = 5
    contract_s: float = 3.0
    relax_s: float = 4.0
    rest_s: float = 10.0


@dataclass
class MvaResult:
    rest_gas: float
    rest_ta: float
    mva_gas: float
    mva_ta: float
    peaks_gas: list[float]
    peaks_ta: list[float]

    def emg_fields(self) -> dict[str, float]:
        return {"rest_gas": self.rest_gas, "rest_ta": self.rest_ta, "mva_gas": self.mva_gas, "mva_ta": self.mva_ta}


class MvaWizard(Wizard):
    title = "Rest baseline and MVA"

    def __init__(self, device: WizardDevice, settings: MvaSettings = MvaSettings()) -> None:
        super().__init__(device)
        if not 1 <= settings.contractions <= 10:
            raise ValueError(f"contractions: must be between 1 and 10, got {settings.contractions}")
        self.settings = settings
        self.result: MvaResult | None = None
        self._runner = StepRunner()
        self._contractions: dict[str, list[TimedStep]] = {"GAS": [], "TA": []}
        self._rest: TimedStep | None = None

    def start(self) -> None:
        self._prepare("rest")
        st = self.settings
        self._runner = StepRunner()
        self._runner.queue.append(TimedStep("rest", st.rest_s, "rest", "rest"))
        for muscle in MUSCLES:
            for k in range(st.contractions):
                self._queue_contraction(muscle, k)
        self._contractions = {"GAS": [None] * st.contractions, "TA": [None] * st.contractions}
        self.result, self.error = None, None
        self._enter(self._runner.advance(None))

    redo = start

    def redo_contraction(self, muscle: str, index: int) -> None:
        """Repeat contraction `index` (0-based) of `muscle`, then review again."""
        if muscle not in MUSCLES or not 0 <= index < self.settings.contractions:
            raise ValueError(f"no contraction {muscle} {index + 1}")
        self._queue_contraction(muscle, index)
        self._enter(self._runner.advance(None))

    def _queue_contraction(self, muscle: str, k: int) -> None:
        activity = MUSCLES[muscle][0]
        self._runner.queue += [TimedStep("relax", self.settings.relax_s, "rest", f"{muscle} {k + 1}"),
                               TimedStep("contract", self.settings.contract_s, activity, f"{muscle} {k + 1}")]

    def _enter(self, step: TimedStep | None) -> None:
        if step is None:
            self._compute()
            return
        self.step = step.kind
        self.device.sim(activity=step.activity)

    def feed(self, samples: list[dict]) -> None:
        self._observe_time(samples)
        self._runner.feed(samples)

    def poll(self) -> None:
        if self._runner.current is None:
            return
        done = self._runner.current
        started = self._runner.advance(self._last_t)
        if started is not None or self._runner.current is None:
            self._file(done)
            self._enter(started)

    def _file(self, step: TimedStep) -> None:
        if step.kind == "rest":
            self._rest = step
        elif step.kind == "contract":
            muscle, k = step.label.split()
            self._contractions[muscle][int(k) - 1] = step

    def _compute(self) -> None:
        try:
            if self._rest is None:
                raise CalibrationError("no rest recording")
            g, a = self._rest.envelopes(SETTLE_S)
            rest_g, rest_a = rest_baseline(g), rest_baseline(a)
            gas = [s.envelopes()[0] for s in self._contractions["GAS"]]
            ta = [s.envelopes()[1] for s in self._contractions["TA"]]
            self.result = MvaResult(rest_g, rest_a, mva(gas, rest_g, "GAS"), mva(ta, rest_a, "TA"),
                                    contraction_peaks(gas, rest_g, "GAS"), contraction_peaks(ta, rest_a, "TA"))
            self.step, self.error = "review", None
        except CalibrationError as exc:
            self.step, self.error = "failed", f"calibration refused: {exc}"

    def traces(self) -> dict[str, list[np.ndarray]]:
        """Envelope of every contraction of each muscle (for the per-contraction plot)."""
        return {m: [s.envelopes()[0 if m == "GAS" else 1] if s else np.empty(0) for s in steps]
                for m, steps in self._contractions.items()}

    def accept(self) -> dict | None:
        """Push MVA and rest if the device already has slopes; otherwise keep them for the co-contraction step."""
        if self.result is None:
            raise RuntimeError("nothing to accept: the MVA calibration has not succeeded")
        emg = ((self.device.last_config or {}).get("config") or {}).get("emg")
        if emg is None:
            self.step = "done"
            return None
        return self.push({"emg": {**emg, **self.result.emg_fields()}})

    def view(self) -> StepView:
        st = self.settings
        cur = self._runner.current
        total = 1 + 2 * st.contractions
        left = cur.left(self._last_t) if cur else 0.0
        done = len([s for s in self._runner.finished if s.kind in ("rest", "contract")])
        text, instruction = "", {
            "idle": "Seat the patient with the prosthesis unloaded, electrodes on GAS and TA, then press Start.",
            "review": "Check every contraction; redo a weak one. Accept keeps these MVA values.",
            "failed": "The calibration was refused. Fix the cause below, then Redo.",
            "done": "MVA accepted." + (f" Applied (config version {self.pushed_version})."
                                       if self.pushed_version else " Run the co-contraction step to complete it."),
        }.get(self.step, "")
        if cur is not None:
            muscle = cur.label.split()[0] if cur.kind != "rest" else ""
            if cur.kind == "rest":
                instruction = "Rest: relax completely, leg still."
            elif cur.kind == "relax":
                instruction = f"Relax. Next: {MUSCLES[muscle][1]}."
            else:
                instruction = f"Contract! {MUSCLES[muscle][1].capitalize()}."
            text = f"{cur.label} - {cur.kind} {left:.0f} s" if cur.kind != "rest" else f"rest {left:.0f} s left"
        result = {}
        if self.result:
            r = self.result
            result = {"mva_gas": r.mva_gas, "mva_ta": r.mva_ta, "rest_gas": r.rest_gas, "rest_ta": r.rest_ta,
                      "peaks_gas": r.peaks_gas, "peaks_ta": r.peaks_ta}
        return StepView(self.title, self.step, instruction, min(1.0, done / total), text, result, self.error,
                        self.step == "review", self.step in ("review", "failed"))
