"""Phase (CPC) calibration wizard: walk in passive, count strides at heel strikes, calibrate, review, accept → push.

Heel strikes are counted from the telemetry's heel pressure with the wizard's own threshold (the profile's
`calibration_steps.phase.heel_threshold`), so a patient whose heel sensor reads low can be calibrated by lowering
it; the device's hysteresis and minimum stride time are used. If the threshold differs from the device's, the
push carries it too (`gait.heel_threshold`), so the device then counts the strides the calibration was made on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from contextlib import AbstractContextManager
from typing import Any, Self

import numpy as np
from typing_extensions import override

from ..control.calibration_error import CalibrationError
from ..control.cpc import PhaseCalibration, Strides, calibrate_phase
from ..control.gait import HEEL_HYSTERESIS, MIN_STRIDE_S, HeelStrikeDetector, ground_truth_pct
from ..control.phase import phase_deg_array
from ..profiles import CalibrationSteps
from ..profiles.model import PhaseSteps
from ..result import Result
from .base import NO_LOCK, HistoryNote, Sample, StepView, Wizard, WizardDevice
from .vocabulary import WizardKind

NO_STRIDE_S = 12.0
"""Give up when no heel strike has come for this long: the patient stopped, or the heel sensor misses them."""
METHOD = "fused"
"""Estimator method pushed with the calibration (DESIGN: paper | fused); fused moves the centre when phi runs
backwards (`calibrate_phase(centre="monotone")`), as `pvitune phase calibrate` does."""
FALLBACK_LIMITS = ("Heel-strike timing: gait % = time since the last heel strike over the recent stride period; it "
                   "needs every heel strike and is off by about the stride-time variation times the progress")
"""The fallback's known limits, in the one line the clinician reads before choosing it."""


class PhaseWizard(Wizard):
    kind = "phase"
    title = "Phase calibration (CPC)"

    def __init__(self, device: WizardDevice, steps: PhaseSteps = PhaseSteps(), *, no_stride_s: float = NO_STRIDE_S,
                 method: str = METHOD) -> None:
        super().__init__(device)
        if not 0 < steps.strides_min <= steps.strides_max:
            raise ValueError(f"strides_min ({steps.strides_min}) must be at least 1 and at most strides_max "
                             f"({steps.strides_max})")
        self.steps = steps
        self.no_stride_s = no_stride_s
        self.method = method
        self.calibration: PhaseCalibration | None = None
        self.fallback_offer: PhaseCalibration | None = None
        """After a refused portrait: the heel-strike timing calibration the clinician may choose (never used
        unless `use_fallback` is called)."""
        self._rows: list[tuple[float, float, float, float]] = []
        """(t, theta, thetadot, heel pressure) of the walk."""
        self._strikes: list[int] = []
        self._detector = HeelStrikeDetector()
        self._t0: float | None = None
        self._last_strike_t: float | None = None
        self._since_strike = (np.inf, -np.inf)
        """(lowest, highest) heel pressure since the last heel strike: why none came."""

    @classmethod
    @override
    def create(cls, device: WizardDevice, steps: CalibrationSteps, accepted: Mapping[WizardKind, Wizard]) -> Self:
        return cls(device, steps.phase)

    @override
    def start(self) -> None:
        self._prepare("walk")
        gait = self._device_config().get("gait") or {}
        hysteresis = min(float(gait.get("heel_hysteresis", HEEL_HYSTERESIS)), self.steps.heel_threshold / 2)
        self._detector = HeelStrikeDetector(self.steps.heel_threshold, hysteresis,
                                            float(gait.get("min_stride_s", MIN_STRIDE_S)))
        self._rows, self._strikes, self.calibration, self.error = [], [], None, None
        self.fallback_offer = None
        self._t0 = self._last_strike_t = None
        self._since_strike = (np.inf, -np.inf)
        self.step = "walking"

    @override
    def feed(self, samples: Sequence[Sample]) -> None:
        self._observe_time(samples)
        if self.step != "walking":
            return
        for s in samples:
            theta, vel, heel = (s.get(k) for k in ("tibia_angle_deg", "tibia_velocity_dps", "heel_pressure"))
            if theta is None or vel is None or heel is None:
                continue
            t, heel = float(s["t"]), float(heel)
            if self._t0 is None:
                self._t0 = t
            if self._detector.update(t, heel):
                self._strikes.append(len(self._rows))
                self._last_strike_t = t
                self._since_strike = (np.inf, -np.inf)
            low, high = self._since_strike
            self._since_strike = (min(low, heel), max(high, heel))
            self._rows.append((t, float(theta), float(vel), heel))

    def strides_counted(self) -> int:
        return max(0, len(self._strikes) - 1)

    def seconds_walked(self) -> float:
        return 0.0 if self._t0 is None or self._last_t is None else self._last_t - self._t0

    @override
    def poll(self) -> None:
        if self.step != "walking":
            return
        if self.strides_counted() >= self.steps.strides_max:
            self._compute()
            return
        since = self._last_strike_t if self._last_strike_t is not None else self._t0
        if since is not None and self._last_t is not None and self._last_t - since > self.no_stride_s:
            self.step = "failed"
            self.error = (f"only {self.strides_counted()} strides in {self.seconds_walked():.0f} s: no heel strike "
                          f"for {self.no_stride_s:.0f} s; {self._why_no_strike()}, then redo")

    def _why_no_strike(self) -> str:
        low, high = self._since_strike
        threshold = self.steps.heel_threshold
        if high < threshold:
            return (f"heel pressure stayed below the threshold (peak {high:.2f} < {threshold:g}): check the heel "
                    "sensor or lower the heel threshold")
        if low > threshold - self._detector.hysteresis:
            return (f"the heel stayed loaded (pressure {low:.2f} or more, threshold {threshold:g}): has the patient "
                    "stopped walking?")
        return f"heel pressure went {low:.2f}..{high:.2f} (threshold {threshold:g}): check the heel sensor"

    @override
    def finish(self) -> None:
        """Calibrate now on the strides so far (at least strides_min), without waiting for strides_max."""
        if self.step == "walking" and self.strides_counted() >= self.steps.strides_min:
            self._compute()

    def _compute(self) -> None:
        t, theta, vel, _ = (np.array(c) for c in zip(*self._rows))
        strides = Strides.from_recording(t, theta, vel, np.array(self._strikes), self.steps.strides_max)
        centre = "paper" if self.method == "paper" else "monotone"
        try:
            self.calibration = calibrate_phase(strides, centre)
            self.step, self.error = "review", None
        except CalibrationError as exc:
            self.step, self.error = "failed", f"calibration refused: {exc}"
            if self.method != "paper":
                try:  # the portrait cannot be mapped: offer timing (a degenerate walk is refused here too)
                    self.fallback_offer = calibrate_phase(strides, centre, fallback="timing")
                except CalibrationError:
                    self.fallback_offer = None

    def use_fallback(self) -> None:
        """The clinician chose heel-strike timing after a refusal: review it (Accept pushes method `timing`)."""
        if self.step != "failed" or self.fallback_offer is None:
            raise ValueError("heel-strike timing is offered only after a refused phase portrait")
        self.calibration, self.fallback_offer = self.fallback_offer, None
        self.step, self.error = "review", None

    def partial_config(self) -> dict[str, Any]:
        """What accept pushes: the phase section, and the heel threshold if the device uses another one."""
        if self.calibration is None:
            raise RuntimeError("nothing to accept: the calibration has not succeeded")
        partial: dict[str, Any] = {"phase": self.calibration.to_phase_config(self.method).to_dict()}
        gait = self._device_config().get("gait") or {}
        if gait.get("heel_threshold", self.steps.heel_threshold) != self.steps.heel_threshold:
            partial["gait"] = {"heel_threshold": self.steps.heel_threshold}
        return partial

    @override
    def accept(self, commit: AbstractContextManager[object] = NO_LOCK) -> Result:
        return self.push(self.partial_config(), commit)

    @override
    def history_note(self) -> HistoryNote:
        r = self.view().result
        timing = " (heel-strike timing fallback)" if r.get("method") == "timing" else ""
        fused = (f", fused estimator {r['fused_cv_mean_error_pct']:.2f} % mean, {r['fused_cv_max_error_pct']:.1f} % max"
                 if r.get("method") == "fused" and "fused_cv_max_error_pct" in r else "")
        return HistoryNote(f"phase calibration{timing}: {r.get('strides')} strides, cross-validated error "
                           f"{r.get('cv_mean_error_pct', float('nan')):.2f} %{fused}, reversal "
                           f"{100 * r.get('reversal_fraction', float('nan')):.1f} %")

    def portraits(self) -> dict[str, np.ndarray]:
        """Raw (theta, thetadot) and scaled (Theta, Thetadot) portraits of the walk, each sample's phase phi and
        heel-strike gait % (`truth_pct`, NaN outside complete strides), and the map, for plotting."""
        if not self._rows:
            return {}
        t, theta, vel, _ = (np.array(c) for c in zip(*self._rows))
        out = {"theta": theta, "thetadot": vel, "truth_pct": np.full(t.size, np.nan)}
        if len(self._strikes) >= 2:
            out["truth_pct"] = ground_truth_pct(t, np.array(self._strikes))[0]
        if self.calibration is not None:
            cpc = self.calibration.cpc
            out["Theta"] = theta - cpc.x0_deg
            out["Thetadot"] = cpc.k_s * (vel - cpc.y0_dps)
            phi = np.linspace(0, 360, 361)
            out["map_phi"], out["map_gait"] = phi, self.calibration.phase_map.evaluate(phi)
            out["phi"] = phase_deg_array(theta, vel, cpc)
        return out

    @override
    def view(self) -> StepView:
        n, st = self.strides_counted(), self.steps
        c = self.calibration
        result: dict[str, Any] = {}
        if c is not None:
            result = {**(c.quality.to_dict() if c.quality else {}), "x0_deg": c.cpc.x0_deg, "y0_dps": c.cpc.y0_dps,
                      "k_s": c.cpc.k_s, "stride_s": c.stride_s, "outcome": c.outcome,
                      "method": c.method or self.method}
        elif self.step == "failed" and self.fallback_offer is not None:
            result = {"fallback_offer": f"{FALLBACK_LIMITS} (stride-time variation "
                                        f"{100 * self.fallback_offer.stride_cv:.1f} % on this walk)."}
        instruction = {
            "idle": f"Treadmill at a steady, comfortable speed. Start puts the prosthesis in passive mode; walk "
                    f"{st.strides_min}-{st.strides_max} strides.",
            "walking": "Walk steadily. The prosthesis is in passive mode; a stride is counted at each heel strike.",
            "review": "Check the portraits, the map and the errors. Accept pushes the calibration to the device.",
            "failed": "The calibration was refused. Fix the cause below, then Redo"
                      + (", or choose heel-strike timing instead." if self.fallback_offer is not None else "."),
            "done": f"Phase calibration applied (config version {self.pushed_version}).",
        }[self.step]
        walking = self.step == "walking"
        progress = min(1.0, n / st.strides_max) if walking else float(self.step in ("review", "done"))
        text = f"strides {min(n, st.strides_max)} / {st.strides_max}"
        if walking:
            text += (f" · {self.seconds_walked():.0f} s walked"
                     + ("" if n >= st.strides_min else f" · calibrate from {st.strides_min}"))
        return StepView(self.title, self.step, instruction, progress, text, result, self.error,
                        self.step == "review", self.step in ("review", "failed"),
                        prompt="WALK" if walking else "", can_finish=walking and n >= st.strides_min)
