"""Phase calibration from, and evaluation against, recordings; calibration files (YAML).

Shared by `pvitune phase calibrate|evaluate` and anything that replays recordings. The estimators run sample by
sample exactly as on the device (causal), so offline figures are the figures the patient gets.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .control.config import ConfigError, PhaseConfig, config_from_dict
from .control.controller import make_estimator
from .control.cpc import Strides, calibrate_phase, stride_turns, winds_once
from .control.estimator import replay
from .control.filters import moving_average, window_samples
from .control.gait import circular_error, ground_truth_pct, strikes_from_flags, strikes_from_pressure
from .control.phase import phase_deg_array
from .defaults import default_config_dict
from .recording import Recording, RecordingError

CAL_SCHEMA = "pvitune/phase-calibration/v1"


@dataclass
class WalkData:
    """The columns a phase calibration needs, checked, with heel strikes found."""

    t: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    strikes: np.ndarray
    rate_hz: float


def walk_data(rec: Recording, filter_velocity_ms: float | None = None) -> WalkData:
    """Columns t, tibia_angle_deg, tibia_velocity_dps and heel strikes (from `heel_strike` 0/1 or `heel_pressure`)."""
    if rec.data.empty:
        raise RecordingError("the recording has no samples")
    t = rec.finite_column("t")
    theta = rec.finite_column("tibia_angle_deg")
    vel = rec.finite_column("tibia_velocity_dps")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise RecordingError("column 't' must be strictly increasing")
    rate = 1.0 / float(np.median(np.diff(t)))
    if filter_velocity_ms is not None and not filter_velocity_ms >= 0:
        raise RecordingError(f"--filter-velocity-ms: must be >= 0, got {filter_velocity_ms:g}")
    if filter_velocity_ms:
        vel = moving_average(vel, window_samples(filter_velocity_ms, rate))
    strikes = _heel_strikes(rec, t)
    return WalkData(t, theta, vel, strikes, rate)


def _heel_strikes(rec: Recording, t: np.ndarray) -> np.ndarray:
    """Rising edges of `heel_strike`; from `heel_pressure` when there is no such column or it holds no strides."""
    has_flags = "heel_strike" in rec.data.columns
    strikes = strikes_from_flags(rec.finite_column("heel_strike")) if has_flags else np.empty(0, dtype=int)
    if strikes.size < 2 and "heel_pressure" in rec.data.columns:
        p = rec.finite_column("heel_pressure")
        lo, hi = np.percentile(p, [5, 95])
        # Recordings from other tools use other pressure units: threshold at 30 % of the loaded range.
        strikes = strikes_from_pressure(t, p, lo + 0.3 * (hi - lo), 0.1 * (hi - lo))
    elif not has_flags:
        raise RecordingError("missing column 'heel_strike' (0/1) or 'heel_pressure'")
    return strikes


def calibrate_recording(data: WalkData, strides: int | None = None, method: str = "fused",
                        fallback: str | None = None) -> PhaseConfig:
    """CPC calibration on the first `strides` complete strides (all by default).

    `method="paper"` is the published calibration exactly (the paper's CPC); `fused` starts from it and moves the
    centre when phi runs backwards (`calibrate_phase(centre="monotone")`). `fallback="timing"`: the clinician's
    choice of heel-strike timing when no phase variable can be mapped. The outcome sentence is `info.outcome`.
    """
    available = max(data.strikes.size - 1, 0)
    if strides is not None and strides > available:
        raise RecordingError(f"--strides {strides}: the recording has only {available} complete strides")
    s = Strides.from_recording(data.t, data.theta, data.thetadot, data.strikes, strides)
    cal = calibrate_phase(s, centre="paper" if method == "paper" else "monotone", fallback=fallback)
    return cal.to_phase_config(method, {"date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})


def save_calibration(path: Path, phase: PhaseConfig) -> None:
    body = {"schema": CAL_SCHEMA, "phase": phase.to_dict()}
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(yaml.safe_dump(body, sort_keys=False), encoding="utf-8")
    tmp.replace(path)


def load_calibration(path: Path) -> PhaseConfig:
    """A calibration file (or a profile/config with a `phase` section), validated like a device config."""
    try:
        body = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise RecordingError(f"{path}: cannot read calibration ({exc})".replace("\n", " ")) from exc
    section = body.get("phase") if isinstance(body, dict) else None
    if section is None and isinstance(body, dict) and isinstance(body.get("config"), dict):
        section = body["config"].get("phase")
    if not isinstance(section, dict):
        raise RecordingError(f"{path}: no 'phase' calibration section")
    try:
        cfg = config_from_dict({**default_config_dict(), "phase": section})
    except ConfigError as exc:
        raise RecordingError(f"{path}: {exc}") from exc
    assert cfg.phase is not None
    return cfg.phase


@dataclass
class Evaluation:
    strides: int
    mean_abs_error_pct: float
    max_abs_error_pct: float
    per_stride: list[dict]
    method: str

    excluded_strides: list[int]
    """Strides (1-based) not scored: their period was far from the median (a missed or double heel strike)."""

    def to_dict(self) -> dict:
        return {"strides": self.strides, "mean_abs_error_pct": round(self.mean_abs_error_pct, 4),
                "max_abs_error_pct": round(self.max_abs_error_pct, 4), "method": self.method,
                "per_stride": self.per_stride, "excluded_strides": self.excluded_strides}


def estimate(data: WalkData, phase: PhaseConfig) -> np.ndarray:
    """Causal per-sample gait % over the whole recording, as the device computes it."""
    _, est = make_estimator(phase)
    assert est is not None
    phi = phase_deg_array(data.theta, data.thetadot, phase.cpc)
    hs = np.zeros(data.t.size, dtype=bool)
    hs[data.strikes] = True
    return np.array(replay(est, data.t.tolist(), phi.tolist(), hs.tolist(), data.thetadot.tolist(),
                           data.theta.tolist()))


def evaluate(data: WalkData, phase: PhaseConfig) -> Evaluation:
    """Circular error of the estimate against heel-strike ground truth on every complete, regular stride.

    The estimator runs over every sample; strides whose period is far from the median (a missed heel strike
    makes one stride of two) are not scored, since their time-normalised ground truth is wrong.
    """
    if data.strikes.size < 2:
        raise RecordingError(f"too few strides: {max(data.strikes.size - 1, 0)} complete strides, need at least 1")
    _check_fit(data, phase)
    truth, stride = ground_truth_pct(data.t, data.strikes)
    err = circular_error(estimate(data, phase), truth)
    _, odd = Strides.from_recording(data.t, data.theta, data.thetadot, data.strikes).regular()
    per = []
    for j in range(data.strikes.size - 1):
        if j in odd:
            continue
        e = err[stride == j]
        i = int(np.argmax(e))
        per.append({"stride": j + 1, "mean_abs_error_pct": round(float(e.mean()), 4),
                    "max_abs_error_pct": round(float(e[i]), 4),
                    "max_at_gait_pct": round(float(truth[stride == j][i]), 2)})
    if not per:
        raise RecordingError("no regular stride to score: every stride's period is far from the median")
    scored = np.isin(stride, [p["stride"] - 1 for p in per])
    return Evaluation(len(per), float(err[scored].mean()), float(err[scored].max()), per, phase.method,
                      [j + 1 for j in odd])


FIT_HEEL_STRIKE_DEG = 60.0
"""At heel strike phi must lie within this of where the calibration put heel strike."""


def _check_fit(data: WalkData, phase: PhaseConfig) -> None:
    """Refuse a calibration that does not fit: the centred portrait must wind once clockwise per stride, and
    heel strikes must fall where the calibration's map puts 0 % (a sensor mounted the other way round or another
    walker's calibration does not). A heel-strike timing calibration does not depend on the portrait: no check."""
    if phase.method == "timing":
        return
    phi = phase_deg_array(data.theta, data.thetadot, phase.cpc)
    n = data.strikes.size - 1
    bad = 0
    for a, b in zip(data.strikes[:-1], data.strikes[1:]):
        bad += not winds_once(stride_turns(phi[a:b]))
    if bad > n / 2:
        raise RecordingError(f"calibration does not fit the recording: in {bad} of {n} strides the calibrated "
                             "portrait does not wind once clockwise around its centre (another walker or sensor?)")
    r = np.deg2rad(phi[data.strikes])
    at_strike = np.degrees(np.arctan2(np.sin(r).mean(), np.cos(r).mean()))
    expected = float(phase.phase_map.phi_deg[0])
    off = abs((at_strike - expected + 180.0) % 360.0 - 180.0)
    if off > FIT_HEEL_STRIKE_DEG:
        raise RecordingError(f"calibration does not fit the recording: heel strikes fall at phi = {at_strike % 360:.0f}"
                             f" deg, the calibration expects about {expected % 360:.0f} deg (a sensor mounted or "
                             "signed differently, or another walker's calibration?)")
