"""A controller config (a recording's `config` metadata, `ControllerConfig.to_dict()`) in a clinician's words: what
was set, how good the calibrations were, and what changed from one trial's config to the next.

Works on the plain dicts, not on `ControllerConfig`: a report must still describe a config that an older or newer
pvitune wrote, field by field, instead of refusing it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.curves import PeriodicCurve
from ..control.impedance import CURVE_NAMES, CURVE_UNITS

CURVE_LABELS = {"stiffness": "Stiffness", "damping": "Damping", "theta_eq": "Equilibrium angle"}
CURVE_GRID_PCT = np.arange(0.0, 100.0, 0.5)
"""Gait % at which two curves are compared."""
SETTINGS = {
    "body_mass_kg": ("Body mass", "kg"),
    "passive.stiffness": ("Passive mode stiffness", "Nm/deg/kg"),
    "passive.damping": ("Passive mode damping", "Nm s/deg/kg"),
    "passive.theta_eq_deg": ("Passive mode equilibrium angle", "deg"),
    "limits.torque_nm": ("Torque limit", "Nm"),
    "limits.theta_max_deg": ("Range of motion, each way", "deg"),
    "limits.soft_stop_deg": ("Soft stop beyond", "deg"),
    "limits.soft_stop_nm_per_deg": ("Soft stop stiffness", "Nm/deg"),
    "limits.stale_ms": ("Stale sensor data after", "ms"),
    "filters.emg_ms": ("EMG envelope window", "ms"),
    "filters.pressure_ms": ("Heel pressure filter", "ms"),
    "filters.velocity_ms": ("Velocity filter", "ms"),
    "gait.heel_threshold": ("Heel strike threshold", "body weight"),
    "gait.heel_hysteresis": ("Heel strike hysteresis", "body weight"),
    "gait.min_stride_s": ("Shortest stride", "s"),
}
"""Dotted config path -> plain label and unit, for the settings a clinician may change."""
EMG_FIELDS = (("mva_gas", "MVA GAS"), ("mva_ta", "MVA TA"), ("m_gas", "m_GAS"), ("m_ta", "m_TA"),
              ("m0", "bisector m0"), ("rest_gas", "rest GAS"), ("rest_ta", "rest TA"))


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "not set"
    return f"{value:.{digits}g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def _curve(config: dict[str, Any], name: str) -> PeriodicCurve | None:
    try:
        knots = config["impedance"][name]
        return PeriodicCurve(knots["pct"], knots["value"])
    except (KeyError, TypeError, ValueError):
        return None


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix: d}
    out: dict[str, Any] = {}
    for key, value in d.items():
        out.update(_flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


def _settings(config: dict[str, Any]) -> dict[str, Any]:
    """Every setting by dotted path, without the curves and calibrations (described on their own)."""
    return _flat({k: v for k, v in config.items() if k not in ("impedance", "phase", "emg")})


def summary(config: dict[str, Any]) -> list[tuple[str, str]]:
    """(label, value) lines: the impedance curves' ranges, the gait-% estimator and the settings of SETTINGS."""
    mass = config.get("body_mass_kg")
    lines = []
    for name in CURVE_NAMES:
        curve = _curve(config, name)
        if curve is None:
            lines.append((f"{CURVE_LABELS[name]} curve", "not in the recording"))
            continue
        lo, hi = float(curve.value.min()), float(curve.value.max())
        text = f"{_num(lo)} to {_num(hi)} {CURVE_UNITS[name]} over the gait cycle ({curve.pct.size} knots)"
        if name != "theta_eq" and isinstance(mass, (int, float)):
            text += f"; {_num(lo * mass)} to {_num(hi * mass)} {CURVE_UNITS[name].removesuffix('/kg')} at {mass:g} kg"
        if name == "theta_eq":
            text += "; dorsiflexion +, plantarflexion \u2212"
        lines.append((f"{CURVE_LABELS[name]} curve", text))
    phase = config.get("phase")
    lines.append(("Gait phase estimator", f"{phase.get('method', '?')} (calibrated)" if isinstance(phase, dict)
                  else "not calibrated"))
    lines.append(("EMG decoder (PVI-HVC)", "calibrated" if isinstance(config.get("emg"), dict) else "not calibrated"))
    flat = _settings(config)
    lines += [(label, f"{_num(flat[path])} {unit}") for path, (label, unit) in SETTINGS.items() if path in flat]
    return lines


def calibration_quality(config: dict[str, Any]) -> list[tuple[str, str]]:
    """(label, value) lines on the phase (CPC) and EMG calibrations in force."""
    phase, emg = config.get("phase"), config.get("emg")
    if not isinstance(phase, dict):
        text = "not calibrated (PVIC and PVI-HVC cannot run)"
    else:
        q = (phase.get("info") or {}).get("quality") or {}
        text = "no quality figures recorded"
        if q:
            text = (f"{q.get('strides', '?')} strides; gait % of the fitted map against the truth: mean "
                    f"{_num(q.get('mean_error_pct'))} %, max {_num(q.get('max_error_pct'))} %")
            if "cv_mean_error_pct" in q:
                text += (f"; on strides left out of the fit: mean {_num(q['cv_mean_error_pct'])} %, max "
                         f"{_num(q.get('cv_max_error_pct'))} %")
            if "fused_cv_mean_error_pct" in q:
                text += (f"; the fused estimator on runs of strides left out of the fit: mean "
                         f"{_num(q['fused_cv_mean_error_pct'])} %, max {_num(q.get('fused_cv_max_error_pct'))} %")
            if q.get("reversal_fraction"):
                text += f"; phase ran backwards by up to {100 * q['reversal_fraction']:.1f} % of a turn"
            if q.get("excluded_strides"):
                text += f"; {q['excluded_strides']} irregular strides left out"
        date = (phase.get("info") or {}).get("date")
        if date:
            text += f" (calibrated {date})"
    lines = [("Phase calibration (CPC)", text)]
    if not isinstance(emg, dict):
        lines.append(("EMG calibration", "not calibrated (PVI-HVC cannot run)"))
    else:
        lines.append(("EMG calibration", ", ".join(f"{label} {_num(emg[key])}" for key, label in EMG_FIELDS
                                                   if key in emg) + " (envelope sensor units)"))
    return lines


def _curve_change(name: str, old: dict[str, Any], new: dict[str, Any]) -> str | None:
    a, b = _curve(old, name), _curve(new, name)
    label = f"{CURVE_LABELS[name]} curve"
    if a is None or b is None:
        return None if a is b else f"{label}: {'added' if a is None else 'removed'}"
    if np.array_equal(a.pct, b.pct) and np.array_equal(a.value, b.value):
        return None
    va, vb = a.evaluate(CURVE_GRID_PCT), b.evaluate(CURVE_GRID_PCT)
    d = vb - va
    changed = np.flatnonzero(np.abs(d) > 1e-9 * max(1.0, float(np.abs(va).max())))
    if not changed.size:
        return f"{label}: knots moved, the curve is unchanged"
    i = int(np.argmax(np.abs(d)))
    unit = CURVE_UNITS[name]
    # relative changes for the gains (positive quantities); an angle's percentage would mean nothing
    rel = f", {100 * d[i] / va[i]:+.0f} %" if name != "theta_eq" and va[i] > 1e-12 else ""
    return (f"{label}: changed between {CURVE_GRID_PCT[changed[0]]:g} % and {CURVE_GRID_PCT[changed[-1]]:g} % of the "
            f"gait cycle; largest change {d[i]:+.3g} {unit} at {CURVE_GRID_PCT[i]:g} % ({va[i]:.3g} \u2192 "
            f"{vb[i]:.3g}{rel})")


def differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """What changed from `old` to `new`, one sentence per curve, calibration or setting (empty: nothing)."""
    out = [c for c in (_curve_change(name, old, new) for name in CURVE_NAMES) if c]
    for section, label in (("phase", "Phase calibration"), ("emg", "EMG calibration")):
        a, b = old.get(section), new.get(section)
        if a == b:
            continue
        if not isinstance(a, dict) or not isinstance(b, dict):
            out.append(f"{label}: {'added' if b is not None else 'removed'}")
            continue
        moved = [f"{name} {_num(a.get(key))} \u2192 {_num(b.get(key))}" for key, name in EMG_FIELDS
                 if section == "emg" and a.get(key) != b.get(key)]
        out.append(f"{label}: redone" + (f" ({', '.join(moved)})" if moved else ""))
    fa, fb = _settings(old), _settings(new)
    for path in sorted(set(fa) | set(fb)):
        va, vb = fa.get(path), fb.get(path)
        if va == vb or (isinstance(va, float) and isinstance(vb, float) and math.isclose(va, vb, rel_tol=1e-12)):
            continue
        label, unit = SETTINGS.get(path, (path, ""))
        out.append(f"{label}: {_num(va)} \u2192 {_num(vb)} {unit}".rstrip())
    return out
