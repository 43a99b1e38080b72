"""Phase calibration: Critical Point Centering (x0, y0, k) and the phi -> gait % map learned from strides.

Choices the paper leaves open (see docs/phase-calibration.md):
- the stance critical point of each stride is the local maximum of tibia velocity between the impact dip after heel
  strike and the push-off minimum; x0 is the mean tibia angle there over strides;
- y0 and k use the mean over strides of each stride's maximum and minimum (one odd stride cannot skew them);
- the map is an isotonic fit of gait % against phase progress, binned into knots, then a periodic PCHIP.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import isotonic_regression

from .calibration_error import CalibrationError
from .config import PhaseConfig
from .estimator import TIMING_ONLY_PHI_NOISE_DEG, FusedEstimator, FusionNoise, replay
from .gait import circular_error
from .phase import CpcParams, PhaseMap, phase_deg_array

MIN_STRIDES = 10
MAP_KNOT_STEP_DEG = 7.5
MAX_REVERSAL_FRACTION = 0.2
"""Refuse when a stride's counter-clockwise (backward) travel of phi exceeds this share of a turn."""
MAX_FIT_ERROR_PCT = 8.0
MAX_KNOT_SPAN_DEG = 359.5
STRIDE_PERIOD_BAND = (0.6, 1.6)
"""Strides whose period lies outside this band around the median (a missed or a double heel strike) are left out."""


@dataclass
class Strides:
    """Calibration data cut at heel strikes: one array per complete stride."""

    t: list[npt.NDArray[np.float64]]
    theta: list[npt.NDArray[np.float64]]
    thetadot: list[npt.NDArray[np.float64]]

    @classmethod
    def from_recording(cls, t: npt.NDArray[np.float64], theta: npt.NDArray[np.float64],
                       thetadot: npt.NDArray[np.float64], strikes: npt.NDArray[np.intp],
                       max_strides: int | None = None) -> Strides:
        cuts = list(zip(strikes[:-1], strikes[1:]))
        if max_strides is not None:
            cuts = cuts[:max_strides]
        return cls([t[a:b] for a, b in cuts], [theta[a:b] for a, b in cuts], [thetadot[a:b] for a, b in cuts])

    def __len__(self) -> int:
        return len(self.t)

    def subset(self, keep: list[int]) -> Strides:
        return Strides([self.t[i] for i in keep], [self.theta[i] for i in keep], [self.thetadot[i] for i in keep])

    def periods(self) -> npt.NDArray[np.float64]:
        """Each stride's period: from its first sample to the next stride's first (one sample step past its last)."""
        return np.array([(t[-1] - t[0]) * t.size / max(t.size - 1, 1) for t in self.t])

    def regular(self) -> tuple[Strides, list[int]]:
        """The strides whose period is within STRIDE_PERIOD_BAND of the median, and the indices of the others."""
        p = self.periods()
        lo, hi = STRIDE_PERIOD_BAND
        med = float(np.median(p)) if p.size else 0.0
        odd = [i for i, x in enumerate(p) if not lo * med <= x <= hi * med]
        return self.subset([i for i in range(len(self)) if i not in odd]), odd

    def gait_pct(self) -> list[npt.NDArray[np.float64]]:
        """Ground truth: time normalised within each stride (the next stride's first sample is 100 %)."""
        return [100.0 * (t - t[0]) / period for t, period in zip(self.t, self.periods())]


@dataclass
class PhaseQuality:
    """Circular gait-% errors of the calibration, on its own strides and in leave-one-stride-out validation."""

    strides: int
    mean_error_pct: float
    max_error_pct: float
    cv_mean_error_pct: float
    cv_max_error_pct: float
    reversal_fraction: float
    """Largest backward (counter-clockwise) excursion of phi in one stride, as a share of a turn; 0 is monotone."""
    excluded_strides: int = 0
    """Strides left out because their period was far from the median (a missed or double heel strike)."""
    fused_cv_mean_error_pct: float | None = None
    """Mean error of the fused estimator (what the device runs by default) cross-validated on the walk: each third
    of the strides, in order, estimated causally by a calibration fitted on the other two. None for the paper's
    method, the timing fallback, or too few strides."""
    fused_cv_max_error_pct: float | None = None
    """Its largest error on any sample of those strides."""

    def to_dict(self) -> dict[str, float | int]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items() if v is not None}


@dataclass
class PhaseCalibration:
    cpc: CpcParams
    phase_map: PhaseMap
    quality: PhaseQuality
    stride_s: float = 1.25
    """Median stride period of the calibration walk (the fused estimator's starting period)."""
    stride_cv: float = 0.025
    phi_noise_deg: float = 2.0
    method: str | None = None
    """"timing" for the heel-strike timing fallback (it overrides the method asked for); None otherwise."""
    centre: str = "paper"
    """"paper" (the published CPC) or "monotone" (moved to minimise phi's backward travel)."""
    fallback: str | None = None
    outcome: str = ""
    """One sentence: what the calibration did and why (shown by the CLI and the Calibrate tab: info.outcome)."""
    velocity_template_dps: tuple[float, ...] = ()
    """Mean tibia velocity over the calibration strides (`velocity_template`): the fused estimator's pace cue."""
    velocity_spread_dps: tuple[float, ...] = ()
    """Its stride-to-stride spread at the same points."""

    def to_phase_config(self, method: str = "fused", info: dict[str, Any] | None = None) -> PhaseConfig:
        extra: dict[str, Any] = {"centre": self.centre}
        if self.fallback:
            extra["fallback"] = self.fallback
        if self.outcome:
            extra["outcome"] = self.outcome
        return PhaseConfig(self.cpc, self.phase_map, self.method or method, self.stride_s, self.stride_cv,
                           self.phi_noise_deg, {"quality": self.quality.to_dict(), **extra, **(info or {})},
                           self.velocity_template_dps, self.velocity_spread_dps)


TEMPLATE_POINTS = 50
"""Points of the velocity template: one every 2 % of the stride."""


def velocity_template(strides: Strides, n: int = TEMPLATE_POINTS) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Mean tibia velocity (deg/s) at 0, 100/n, ... % of the strides, each on its own time base (heel strike to
    heel strike), and its stride-to-stride standard deviation there: how the velocity runs through a stride at the
    calibration's pace, and how far that can be trusted point by point."""
    grid = np.arange(n) * (100.0 / n)
    rows = np.array([np.interp(grid, g, v) for g, v in zip(strides.gait_pct(), strides.thetadot)])
    return (tuple(round(float(x), 2) for x in rows.mean(axis=0)),
            tuple(round(float(x), 2) for x in rows.std(axis=0)))


def cpc_params(strides: Strides) -> CpcParams:
    """x0 at the mean stance critical point; y0 centres and k equalises the portrait (CPC, Posh et al.)."""
    x_cp, th_max, th_min, v_max, v_min = [], [], [], [], []
    for theta, vel in zip(strides.theta, strides.thetadot):
        x_cp.append(theta[_critical_point_index(theta, vel)])
        th_max.append(theta.max())
        th_min.append(theta.min())
        v_max.append(vel.max())
        v_min.append(vel.min())
    th_range = abs(np.mean(th_max) - np.mean(th_min))
    v_range = abs(np.mean(v_max) - np.mean(v_min))
    if th_range < 5.0 or v_range < 20.0:
        raise CalibrationError(
            f"degenerate phase portrait: tibia angle spans {th_range:.1f} deg and velocity {v_range:.0f} deg/s "
            "per stride (need at least 5 deg and 20 deg/s); is the patient walking?")
    return CpcParams(float(np.mean(x_cp)), float((np.mean(v_max) + np.mean(v_min)) / 2.0), float(th_range / v_range))


def _critical_point_index(theta: npt.NDArray[np.float64], vel: npt.NDArray[np.float64]) -> int:
    """The stance maximum of tibia velocity: between the impact dip and the push-off minimum of velocity."""
    end = int(np.argmin(theta))  # tibia most inclined ~ just after toe-off: stance lies before it
    end = max(end, 2)
    i_push = int(np.argmin(vel[:end]))
    i_dip = int(np.argmin(vel[: max(i_push // 2, 1)]))
    if i_push - i_dip < 2:
        return i_push
    return i_dip + int(np.argmax(vel[i_dip:i_push + 1]))


def _progress(phi: npt.NDArray[np.float64], phi_ref: float) -> npt.NDArray[np.float64]:
    """Phase progress psi = (phi_ref - phi) mod 360: rises from 0 at heel strike to 360 at the next."""
    return np.mod(phi_ref - phi, 360.0)


def _circular_mean_deg(a: npt.NDArray[np.float64]) -> float:
    r = np.deg2rad(a)
    return float(np.mod(np.degrees(np.arctan2(np.sin(r).mean(), np.cos(r).mean())), 360.0))


def reversal_fraction(phi: npt.NDArray[np.float64]) -> float:
    """Largest backward (counter-clockwise) excursion of phi in one stride, as a fraction of a full turn.

    Measured as the furthest phi climbs back above its running minimum, so sensor noise that flickers back and
    forth does not add up with the sample rate; only a real backward loop of the portrait counts.
    """
    unwrapped = np.concatenate(([0.0], np.cumsum(np.mod(np.diff(phi) + 180.0, 360.0) - 180.0)))
    return float((unwrapped - np.minimum.accumulate(unwrapped)).max() / 360.0)


def fit_phase_map(phi_strides: list[npt.NDArray[np.float64]], pct_strides: list[npt.NDArray[np.float64]]) -> PhaseMap:
    """Isotonic fit of gait % against phase progress, binned to knots every 7.5 degrees of progress."""
    phi_ref = _circular_mean_deg(np.array([p[0] for p in phi_strides]))
    psi = np.concatenate([_progress(p, phi_ref) for p in phi_strides])
    pct = np.concatenate(pct_strides)
    # Samples whose progress wrapped (just before/after the reference) are unwrapped to the nearer turn.
    lin = psi * (100.0 / 360.0)
    pct = pct + 100.0 * np.round((lin - pct) / 100.0)
    order = np.argsort(psi, kind="stable")
    psi, pct = psi[order], pct[order]
    fit = isotonic_regression(pct).x
    edges = np.arange(0.0, 360.0 + MAP_KNOT_STEP_DEG, MAP_KNOT_STEP_DEG)
    which = np.clip(np.searchsorted(edges, psi, side="right") - 1, 0, edges.size - 2)
    counts = np.bincount(which, minlength=edges.size - 1)
    used = counts > 0
    knot_psi = (np.bincount(which, psi, edges.size - 1)[used] / counts[used])
    knot_g = (np.bincount(which, fit, edges.size - 1)[used] / counts[used])
    if knot_psi[-1] - knot_psi[0] > MAX_KNOT_SPAN_DEG:  # the knots must span less than a turn once written out
        knot_psi, knot_g = knot_psi[:-1], knot_g[:-1]
    # Strictly increasing, and the closing segment (to the first knot + 100) must rise as well.
    knot_g = np.maximum.accumulate(knot_g) + 1e-3 * np.arange(knot_g.size)
    span = knot_g[-1] - knot_g[0]
    if span >= 99.9:
        knot_g = knot_g[0] + (knot_g - knot_g[0]) * (99.9 / span) if span > 0 else knot_g
    return PhaseMap(phi_ref - knot_psi, knot_g)


def _errors(cpc: CpcParams, pmap: PhaseMap, strides: Strides) -> list[npt.NDArray[np.float64]]:
    truth = strides.gait_pct()
    return [circular_error(pmap.evaluate(phase_deg_array(th, v, cpc)), g)
            for th, v, g in zip(strides.theta, strides.thetadot, truth)]


def stride_turns(phi: npt.NDArray[np.float64]) -> float:
    """How many times phi winds around the centre in one stride (-1: once clockwise, as it should)."""
    return float((np.mod(np.diff(phi) + 180.0, 360.0) - 180.0).sum() / 360.0)


def winds_once(turns: float) -> bool:
    """One clockwise turn per stride, give or take a quarter."""
    return -1.25 < turns < -0.75


def _winding_and_reversal(phis: list[npt.NDArray[np.float64]]) -> tuple[int | None, float, float]:
    """(first stride, 0-based, that does not wind once clockwise, or None; its turns; largest reversal)."""
    reversal = 0.0
    for j, phi in enumerate(phis):
        turns = stride_turns(phi)
        if not winds_once(turns):
            return j, float(turns), reversal
        reversal = max(reversal, reversal_fraction(phi))
    return None, -1.0, reversal


def _phis(strides: Strides, cpc: CpcParams) -> list[npt.NDArray[np.float64]]:
    return [phase_deg_array(th, v, cpc) for th, v in zip(strides.theta, strides.thetadot)]


def _fit(strides: Strides, cpc: CpcParams | None = None) -> tuple[CpcParams, PhaseMap, float]:
    cpc = cpc_params(strides) if cpc is None else cpc
    phis = _phis(strides, cpc)
    bad, turns, reversal = _winding_and_reversal(phis)
    if bad is not None:
        raise CalibrationError(
            f"degenerate phase portrait: stride {bad + 1} winds {turns:+.2f} turns around the calibrated centre "
            "instead of -1 (one clockwise turn per stride); check the tibia sensor and the heel strikes")
    if reversal > MAX_REVERSAL_FRACTION:
        raise CalibrationError(
            f"phase portrait too far from monotone: phi runs backwards for {100 * reversal:.0f} % of a turn in one "
            f"stride (at most {100 * MAX_REVERSAL_FRACTION:.0f} % can be mapped); recalibrate on steadier walking")
    return cpc, fit_phase_map(phis, strides.gait_pct()), reversal


MAX_UNWOUND_SHARE = 0.2
"""At most this share of the strides may be left out for not winding once around the chosen centre."""


def _without_unwound(strides: Strides, cpc: CpcParams) -> tuple[Strides, int]:
    """The strides that wind once around the centre, and how many did not, when those are few (at most
    MAX_UNWOUND_SHARE, MIN_STRIDES left): a stride in which phi turns twice (a stumble, a small loop through the
    centre of a small portrait) cannot be mapped, but it says nothing about the others. Otherwise unchanged."""
    keep = [j for j, phi in enumerate(_phis(strides, cpc)) if winds_once(stride_turns(phi))]
    dropped = len(strides) - len(keep)
    if 0 < dropped <= MAX_UNWOUND_SHARE * len(strides) and len(keep) >= MIN_STRIDES:
        return strides.subset(keep), dropped
    return strides, 0


def monotone_cpc(strides: Strides, start: CpcParams) -> CpcParams:
    """The centre (x0, y0) and scale k, from `start` (the paper's CPC), that minimise phi's backward travel.

    Objective: how well an isotonic map of gait % on phase progress fits (mean and 95th percentile of its error, so
    a centre that makes phi monotone by crowding it into one corner does not win), plus the largest backward
    excursion of phi in a stride (`reversal_fraction`) and a penalty for every stride that does not wind once
    clockwise around the centre. Nelder-Mead on (x0, y0, log k), the
    centre kept inside the portrait's mean ranges and k within a factor 3 of the start.
    """
    th_lo = float(np.mean([th.min() for th in strides.theta]))
    th_hi = float(np.mean([th.max() for th in strides.theta]))
    v_lo = float(np.mean([v.min() for v in strides.thetadot]))
    v_hi = float(np.mean([v.max() for v in strides.thetadot]))
    # a subsample is enough to see loops (each stride keeps >= 60 samples)
    step = max(1, min(th.size for th in strides.theta) // 60)
    thetas = [th[::step] for th in strides.theta]
    vels = [v[::step] for v in strides.thetadot]

    truths = [g[::step] for g in strides.gait_pct()]
    pct_all = np.concatenate(truths)

    def cost(p: npt.NDArray[np.float64]) -> float:
        x0, y0, logk = float(p[0]), float(p[1]), float(p[2])
        penalty = 0.0
        penalty += max(0.0, th_lo + 0.1 * (th_hi - th_lo) - x0) + max(0.0, x0 - th_hi + 0.1 * (th_hi - th_lo))
        penalty += (max(0.0, v_lo + 0.1 * (v_hi - v_lo) - y0) + max(0.0, y0 - v_hi + 0.1 * (v_hi - v_lo))) * 0.1
        penalty += max(0.0, abs(logk - np.log(start.k_s)) - np.log(3.0)) * 10.0
        cpc = CpcParams(x0, y0, float(np.exp(logk)))
        revs, phis = [], []
        for th, v in zip(thetas, vels):
            phi = phase_deg_array(th, v, cpc)
            phis.append(phi)
            d = np.mod(np.diff(phi) + 180.0, 360.0) - 180.0
            penalty += 20.0 * max(0.0, abs(d.sum() / 360.0 + 1.0) - 0.1)
            u = np.concatenate(([0.0], np.cumsum(d)))
            revs.append(float((u - np.minimum.accumulate(u)).max() / 360.0))
        # how well an isotonic map of gait % on phase progress fits (the map the estimator will use)
        phi_ref = _circular_mean_deg(np.array([q[0] for q in phis]))
        psi = np.concatenate([_progress(q, phi_ref) for q in phis])
        pct = pct_all + 100.0 * np.round((psi * (100.0 / 360.0) - pct_all) / 100.0)
        order = np.argsort(psi, kind="stable")
        fit = isotonic_regression(pct[order]).x
        err = np.abs(fit - pct[order])
        return float(err.mean() + 0.25 * np.percentile(err, 95) + 10.0 * max(revs) + penalty)

    from scipy.optimize import minimize

    x_start = np.array([start.x0_deg, start.y0_dps, np.log(start.k_s)])
    best = minimize(cost, x_start, method="Nelder-Mead",
                    options={"xatol": 0.05, "fatol": 1e-4, "maxfev": 400,
                             "initial_simplex": x_start + np.array(
                                 [[0, 0, 0], [0.15 * (th_hi - th_lo), 0, 0], [0, 0.15 * (v_hi - v_lo), 0],
                                  [0, 0, 0.3]])})
    x = best.x if best.fun < cost(x_start) else x_start
    return CpcParams(float(x[0]), float(x[1]), float(np.exp(x[2])))


CENTRES = ("paper", "monotone")
FALLBACKS = (None, "timing")
TIMING_PHI_NOISE_DEG = TIMING_ONLY_PHI_NOISE_DEG
"""The heel-strike timing fallback: phi noise pinned at the config's maximum, which the fused estimator reads as
timing only while heel strikes come (the map only fills in when they stop)."""
MONOTONE_TRIGGER = 0.03
"""`centre="monotone"` optimises the centre when the paper's CPC leaves more backward travel than this (or fails)."""


def calibrate_phase(strides: Strides, centre: str = "paper", fallback: str | None = None) -> PhaseCalibration:
    """CPC calibration with the phi -> gait % map and its quality (in-sample and leave-one-stride-out).

    Strides with an odd period (a missed or double heel strike) are left out when at least 10 others remain.
    `centre="paper"` is the published CPC exactly. `centre="monotone"` starts from it and, when phi runs backwards
    (more than MONOTONE_TRIGGER of a turn) or a stride does not wind once, moves x0, y0 and k to minimise the backward
    travel (`monotone_cpc`); leave-one-stride-out then refits only the map. `fallback="timing"`: when no centre
    gives a phase variable that can be mapped, a heel-strike timing calibration (method "timing") instead of a
    refusal — chosen by the clinician, never silently. `PhaseCalibration.outcome` says in one sentence what happened.
    """
    if centre not in CENTRES:
        raise ValueError(f"centre must be one of {CENTRES}")
    if fallback not in FALLBACKS:
        raise ValueError(f"fallback must be one of {FALLBACKS}")
    _check_strides(strides)
    regular, odd = strides.regular()
    excluded = 0
    if odd and len(regular) >= MIN_STRIDES:
        strides, excluded = regular, len(odd)
    paper = cpc_params(strides)
    chosen: CpcParams | None = None
    moved = False
    if centre == "monotone":
        bad, _, reversal = _winding_and_reversal(_phis(strides, paper))
        if bad is not None or reversal > MONOTONE_TRIGGER:
            candidate = monotone_cpc(strides, paper)
            kept, unwound = _without_unwound(strides, candidate)
            if unwound:  # the centre again without the strides it cannot map, which pulled it toward them
                candidate = monotone_cpc(kept, candidate)
            c_bad, _, c_rev = _winding_and_reversal(_phis(kept, candidate))
            if c_bad is None and (bad is not None or c_rev < reversal):
                chosen, moved = candidate, True
                strides, excluded = kept, excluded + unwound
        if not moved:
            strides, unwound = _without_unwound(strides, paper)
            if unwound:
                chosen, excluded = paper, excluded + unwound
    try:
        cpc, pmap, reversal = _fit(strides, chosen)
    except CalibrationError as exc:
        if fallback != "timing":
            if centre == "monotone":
                raise CalibrationError(f"{exc}; or choose the heel-strike timing fallback") from exc
            raise
        return _timing_fallback(strides, chosen or paper, excluded, str(exc))
    err = np.concatenate(_errors(cpc, pmap, strides))
    cv = []
    for j in range(len(strides)):
        others = strides.subset([i for i in range(len(strides)) if i != j])
        c, m, _ = _fit(others, cpc if moved else None)
        cv.append(_errors(c, m, strides.subset([j]))[0])
    cv_err = np.concatenate(cv)
    quality = PhaseQuality(len(strides), float(err.mean()), float(err.max()), float(cv_err.mean()),
                           float(cv_err.max()), reversal, excluded)
    if quality.mean_error_pct > MAX_FIT_ERROR_PCT:
        message = (f"phase map does not fit: mean gait error {quality.mean_error_pct:.1f} % on the calibration strides "
                   f"(at most {MAX_FIT_ERROR_PCT:.0f} %); the portrait is not monotone enough to map")
        if fallback == "timing":
            return _timing_fallback(strides, cpc, excluded, message)
        raise CalibrationError(f"{message}; or choose the heel-strike timing fallback" if centre == "monotone"
                               else message)
    fused = _fused_cross_validation(strides, cpc if moved else None) if centre == "monotone" else None
    if fused:  # after the refusal above: a walk that cannot be mapped is not cross-validated
        quality = replace(quality, fused_cv_mean_error_pct=fused[0], fused_cv_max_error_pct=fused[1])
    expected = (f"the fused estimator cross-validated on this walk: {fused[0]:.1f} % mean, {fused[1]:.1f} % max"
                if fused else f"leave-one-stride-out error {quality.cv_mean_error_pct:.1f} % mean, "
                              f"{quality.cv_max_error_pct:.1f} % max")
    if moved:
        outcome = (f"calibrated with the centre moved from the paper's CPC (x0 {paper.x0_deg:.1f} -> {cpc.x0_deg:.1f}"
                   f" deg, y0 {paper.y0_dps:.0f} -> {cpc.y0_dps:.0f} deg/s, k x{cpc.k_s / paper.k_s:.2f}) so that phi "
                   f"runs backwards at most {100 * reversal:.0f} % of a turn; {expected}")
    else:
        outcome = (f"calibrated with the paper's CPC on {quality.strides} strides (phi runs backwards at most "
                   f"{100 * reversal:.0f} % of a turn); {expected}")
    if excluded:
        outcome += (f"; {excluded} of {excluded + quality.strides} strides left out (an odd period, or phi not "
                    "winding once around the centre)")
    stride_s, stride_cv = _stride_timing(strides)
    template, spread = velocity_template(strides)
    return PhaseCalibration(cpc, pmap, quality, stride_s, stride_cv, _phi_noise(cpc, pmap, strides),
                            centre="monotone" if moved else "paper", outcome=outcome,
                            velocity_template_dps=template, velocity_spread_dps=spread)


def _stride_timing(strides: Strides) -> tuple[float, float]:
    """Median stride period (s) and the stride-time CV (at least 0.5 %) the fused estimator starts from."""
    periods = strides.periods()
    return float(np.median(periods)), float(max(periods.std() / periods.mean(), 0.005))


CV_FOLDS = 3
"""The fused estimator's cross-validation: the strides in this many runs, in walking order."""


def _fused_cross_validation(strides: Strides, cpc: CpcParams | None) -> tuple[float, float] | None:
    """Mean and max error of the fused estimator on each run of strides, in order, from a calibration (the map,
    and the CPC unless `cpc` is the moved centre) fitted on the others; None if a fold cannot be calibrated.

    Why: the leave-one-stride-out figures are map(phi) alone, the paper's estimator. The device runs the fused one,
    whose max error is often a third of the map's, yet on a small, irregular portrait still above 4 %: the
    clinician needs the figure of what runs. A run of strides estimated causally from its first heel strike, like
    a walk begun, is what the patient gets."""
    n = len(strides)
    if n < 2 * CV_FOLDS:
        return None
    errors = []
    bounds = np.linspace(0, n, CV_FOLDS + 1).round().astype(int)
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        fitted_on = strides.subset([i for i in range(n) if not lo <= i < hi])
        held = strides.subset(list(range(lo, hi)))
        try:
            c, m, _ = _fit(fitted_on, cpc)
        except CalibrationError:
            return None
        stride_s, stride_cv = _stride_timing(fitted_on)
        estimator = FusedEstimator(m, stride_s, FusionNoise(_phi_noise(c, m, fitted_on), stride_cv),
                                   *velocity_template(fitted_on), c)
        t, theta, vel = np.concatenate(held.t), np.concatenate(held.theta), np.concatenate(held.thetadot)
        strike = np.zeros(t.size, dtype=bool)
        strike[np.cumsum([0] + [x.size for x in held.t[:-1]])] = True
        phi = phase_deg_array(theta, vel, c)
        estimate = replay(estimator, t.tolist(), phi.tolist(), strike.tolist(), vel.tolist(), theta.tolist())
        errors.append(circular_error(np.array(estimate), np.concatenate(held.gait_pct())))
    err = np.concatenate(errors)
    return float(err.mean()), float(err.max())


def _timing_fallback(strides: Strides, cpc: CpcParams, excluded: int, why: str) -> PhaseCalibration:
    """Heel-strike timing, chosen by the clinician when no phase variable can be mapped (see the docs' limits)."""
    phis = _phis(strides, cpc)
    pmap = fit_phase_map(phis, strides.gait_pct())
    errs = np.concatenate(_errors(cpc, pmap, strides))
    _, _, reversal = _winding_and_reversal(phis)
    median, cv = _stride_timing(strides)
    # what timing alone achieves on these strides (the cv_* figures of a timing calibration)
    timing = np.concatenate([circular_error(np.minimum(100.0 * (t - t[0]) / median, 99.9), g)
                             for t, g in zip(strides.t, strides.gait_pct())])
    quality = PhaseQuality(len(strides), float(errs.mean()), float(errs.max()), float(timing.mean()),
                           float(timing.max()), reversal, excluded)
    first = why.split(":")[0]
    outcome = (f"heel-strike timing fallback (chosen by the clinician) because {first}: gait % is time since heel "
               f"strike over the recent stride period (stride-time CV {100 * cv:.1f} %), so it is wrong by about "
               "that CV times the progress and needs every heel strike")
    template, spread = velocity_template(strides)
    return PhaseCalibration(cpc, pmap, quality, median, cv, TIMING_PHI_NOISE_DEG, method="timing", centre="paper",
                            fallback="timing", outcome=outcome, velocity_template_dps=template,
                            velocity_spread_dps=spread)


def _phi_noise(cpc: CpcParams, pmap: PhaseMap, strides: Strides) -> float:
    """Robust spread of phi about the map, in degrees: gait error divided by the map's local slope."""
    phi = np.concatenate([phase_deg_array(th, v, cpc) for th, v in zip(strides.theta, strides.thetadot)])
    truth = np.concatenate(strides.gait_pct())
    signed = np.mod(pmap.evaluate(phi) - truth + 50.0, 100.0) - 50.0
    slope = np.maximum(pmap.slope_pct_per_deg(phi), 0.05)
    return float(np.clip(1.4826 * np.median(np.abs(signed / slope)), 0.1, 30.0))


def _check_strides(strides: Strides) -> None:
    if len(strides) < MIN_STRIDES:
        raise CalibrationError(f"too few strides: {len(strides)} complete strides, need at least {MIN_STRIDES}")
    for j, (t, th, v) in enumerate(zip(strides.t, strides.theta, strides.thetadot)):
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(th)) and np.all(np.isfinite(v))):
            raise CalibrationError(f"non-finite value in stride {j + 1} (time, tibia angle or velocity)")
        if t.size < 20:
            raise CalibrationError(f"stride {j + 1} has only {t.size} samples; is the sample rate right?")

