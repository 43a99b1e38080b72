"""A profile in a dozen readable lines: who, which calibrations (quality, date), curves, wizards, history."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .migrations import CURRENT_SCHEMA
from .model import Profile

_PHASE_QUALITY: dict[str, Callable[[Any], str]] = {
    "strides": lambda v: f"{v} strides",
    "mean_error_pct": lambda v: f"mean error {v:.2f} %",
    "max_error_pct": lambda v: f"max {v:.1f} %",
    "cv_mean_error_pct": lambda v: f"cross-validated {v:.2f} %",
    "cv_max_error_pct": lambda v: f"max {v:.1f} %",
    "fused_cv_mean_error_pct": lambda v: f"fused estimator cross-validated {v:.2f} %",
    "fused_cv_max_error_pct": lambda v: f"max {v:.1f} %",
    "reversal_fraction": lambda v: f"phi reversal {100 * v:.1f} % of a turn",
}


def _figures(quality: Any, known: dict[str, Callable[[Any], str]] | None = None) -> str:
    """Quality figures: the known ones in words, any others as `name value`."""
    if not isinstance(quality, dict) or not quality:
        return "no quality figures recorded"
    parts = []
    for key, value in quality.items():
        try:
            parts.append(known[key](value) if known and key in known else f"{key} {value:g}")
        except (TypeError, ValueError):
            parts.append(f"{key} {value}")
    return ", ".join(parts)


def _when(info: dict[str, Any]) -> str:
    return f" {info['date']}" if info.get("date") else " (no date)"


def summarize(profile: Profile, source: str | None = None) -> str:
    cfg = profile.config
    lines = [f"{profile.user.display_name} ({profile.user.id}), {cfg.body_mass_kg:g} kg"
             + (f" - {source}" if source else "") + f", revision {profile.revision}"
             + (f", migrated from {profile.migrated_from} (saving writes {CURRENT_SCHEMA})"
                if profile.migrated_from else "")]

    def row(name: str, text: str) -> None:
        lines.append(f"  {name:<12}{text}")

    row("device", f"{profile.device.id} at {', '.join(profile.device.endpoints)}")
    ref = profile.reference
    row("reference", "not given (the dashboard uses the virtual patient's band, else slow walking)" if ref is None
        else f"{ref.choice.label}: {ref.walking_speed_m_s:g} m/s with a {ref.leg_length_m:g} m leg, "
             f"v* {ref.dimensionless_speed:.2f}")
    if cfg.phase is None:
        row("phase", "not calibrated (PVIC and PVI-HVC need it)")
    else:
        info = cfg.phase.info
        row("phase", f"calibrated{_when(info)}, method {cfg.phase.method}: "
                     f"{_figures(info.get('quality'), _PHASE_QUALITY)}")
    if cfg.emg is None:
        row("emg", "not calibrated (PVI-HVC needs it)")
    else:
        e = cfg.emg
        row("emg", f"calibrated{_when(profile.emg_info)}: MVA GAS {e.mva_gas:.4g}, TA {e.mva_ta:.4g}; "
                   f"m_GAS {e.m_gas:.4g}, m_TA {e.m_ta:.4g}, m0 {e.m0:.4g}; rest GAS {e.rest_gas:.4g}, "
                   f"TA {e.rest_ta:.4g}")
        if profile.emg_info.get("quality"):
            row("", f"quality: {_figures(profile.emg_info['quality'])}")
    row("impedance", ", ".join(f"{name} {curve.pct.size} knots" for name, curve in cfg.impedance.curves().items()))
    p, lim = cfg.passive, cfg.limits
    row("controller", f"passive K {p.stiffness:g} Nm/deg/kg, B {p.damping:g} Nm s/deg/kg, theta_eq "
                      f"{p.theta_eq_deg:g} deg; torque limit {lim.torque_nm:g} Nm, range +-{lim.theta_max_deg:g} deg")
    s = profile.steps
    row("wizards", f"phase {s.phase.strides_min}-{s.phase.strides_max} strides (heel {s.phase.heel_threshold:g}); "
                   f"MVA {s.mva.contractions} x {s.mva.contract_s:g} s contract / {s.mva.relax_s:g} s relax after "
                   f"{s.mva.rest_s:g} s rest; co-contraction {s.cocontraction.walk_s:g} s walk "
                   f"(threshold {s.cocontraction.threshold:g})")
    if profile.notes.strip():
        note_lines = profile.notes.strip().splitlines()
        row("notes", note_lines[0] + (f" (+{len(note_lines) - 1} more lines)" if len(note_lines) > 1 else ""))
    push = profile.last_push
    last = "no push yet" if push is None else (
        f"last push {push.at} to {push.device_id} as config version {push.config_version}"
        + (f": {', '.join(push.changed)}" if push.changed else " (nothing changed)"))
    row("history", f"{len(profile.history)} entr{'y' if len(profile.history) == 1 else 'ies'}; {last}")
    return "\n".join(lines)
