"""Ankle angle, torque and power against gait %: the current stride (bold), the two before it (faint), the
able-bodied reference (grey, dashed) and, for torque, what the impedance model should give along the reference
kinematics — the device's curves (green) and the un-pushed draft (orange), i.e. the paper's Fig. 3c, live.

Torque and power are per kg of body mass so that they compare directly with the reference. Directions are named
on every axis and in the tables, with the device's signs (dorsiflexion up, plantarflexion down). Strides that ran
on an earlier config version than the device's current one are drawn in purple; the soft stop and the torque
clamp are red dotted limit lines; under the peaks, the before/after summary of the last push. When no heel strike
comes (standing, an MVA recording) the plots say they are frozen instead of passing the last stride off as live.
"""

from __future__ import annotations

import math

import numpy as np
import viser.uplot as uplot
from typing_extensions import override

from ...reference import ReferenceChoice
from ..curve_draft import Curves, curves_from_impedance
from ..device_session import Frame
from ..layout import PanelContext
from ..live_data import GRID_PCT
from ..panel import Panel
from ..patient_reference import reference_label
from ..plots import LinePlot, nice_range, series
from ..preview import DEFAULT_STRIDE_S, expected_torque_per_kg, reference_kinematics
from ..stride_summary import METRICS, before_after, change_text
from ..style import (
    DANGER,
    DRAFT,
    EXPECTED,
    MEASURED,
    MEASURED_LAST,
    MEASURED_OLD,
    MUTED,
    REFERENCE,
    REFERENCE_BAND,
    esc,
    fmt,
    no_data_note,
    swatch,
)

OLD_STRIDES = 2
EARLIER = "#9c36b5"
"""Strides that ran on an earlier config version."""
FROZEN_AFTER_S = 3.0
ANGLE_AXIS = "angle °, + dorsi"
TORQUE_AXIS = "Nm/kg, + dorsi"
POWER_AXIS = "W/kg, + generated"
"""Short enough for the charts' height; the caption says it whole (dorsiflexion up, plantarflexion down)."""
TORQUE_RANGE = (-1.5, 0.5)
"""Nm/kg; grows to fit."""
POWER_RANGE = (-1.0, 2.0)


def stride_time(frame: Frame) -> float:
    """Recent stride time rounded to 50 ms (it sets the reference ankle velocity of the expected torque)."""
    s = frame.strides.last_duration_s
    phase = (frame.config or {}).get("phase") or {}
    s = s if math.isfinite(s) else float(phase.get("stride_s", DEFAULT_STRIDE_S))
    return round(s * 20.0) / 20.0


def _stride_series() -> list[uplot.Series]:
    """Older strides faint, the last complete stride clear, the one in progress bold and dark; each older stride
    twice, once for this config version and once (purple) for an earlier one (NaN in the other)."""
    old = [series(f"stride −{OLD_STRIDES - i}", MEASURED_OLD if i < OLD_STRIDES - 1 else MEASURED_LAST,
                  1.2 if i < OLD_STRIDES - 1 else 2.0) for i in range(OLD_STRIDES)]
    earlier = [series(f"stride −{OLD_STRIDES - i}, earlier version", EARLIER, 1.2 if i < OLD_STRIDES - 1 else 2.0)
               for i in range(OLD_STRIDES)]
    return [*old, *earlier, series("current stride", MEASURED, 2.6)]


def _limit_series() -> list[uplot.Series]:
    return [series("limit +", DANGER, 1.0, dash=(2, 4)), series("limit −", DANGER, 1.0, dash=(2, 4))]


LEGEND = (swatch(MEASURED, "this stride") + swatch(MEASURED_LAST, "last stride") + swatch(MEASURED_OLD, "before")
          + swatch(EARLIER, "on an earlier version")
          + swatch(REFERENCE, "able-bodied ±1 SD", dashed=True, band=REFERENCE_BAND)
          + swatch(EXPECTED, "expected (device curves)") + swatch(DRAFT, "expected (your draft)", dashed=True)
          + swatch(DANGER, "soft stop, torque clamp", dashed=True))


class JointPlots(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        self._session = ctx.session
        self._reference = ctx.shown_reference
        gui = ctx.server.gui
        with ctx.layout.ankle:
            self._caption = gui.add_html("")
            self._angle = LinePlot(gui, "gait %", ANGLE_AXIS, [
                series("reference", REFERENCE, 1.4, dash=(6, 4)), series("ref +1 SD", REFERENCE_BAND, 0.5),
                series("ref −1 SD", REFERENCE_BAND, 0.5), *_limit_series(), *_stride_series()], (0, 100), (-20, 20),
                height=200, bands=(uplot.Band(series=(2, 3), fill=REFERENCE_BAND),), legend=False)
            self._torque = LinePlot(gui, "gait %", TORQUE_AXIS, [
                series("reference", REFERENCE, 1.4, dash=(6, 4)), series("expected, device", EXPECTED, 1.6),
                series("expected, draft", DRAFT, 1.8, dash=(3, 2)), *_limit_series(), *_stride_series()], (0, 100),
                TORQUE_RANGE, height=220, legend=False)
            self._power = LinePlot(gui, "gait %", POWER_AXIS, [
                series("reference", REFERENCE, 1.4, dash=(6, 4)), *_stride_series()], (0, 100), POWER_RANGE,
                height=190, legend=False)
            self._peaks = gui.add_html("")
            self._versions = gui.add_html("")
        self._expected_key: tuple | None = None
        self._mode: str | None = None
        self._expected: tuple[np.ndarray, np.ndarray] = (np.full(GRID_PCT.size, np.nan),) * 2

    def _expected_torques(self, frame: Frame, choice: ReferenceChoice,
                          stride_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Device and draft expected torque on GRID_PCT, recomputed only when curves, reference or stride time
        change."""
        draft = self._session.draft
        key = (frame.config_version, draft.revision if draft else None, choice, stride_s)
        if key != self._expected_key and frame.config:
            kin = reference_kinematics(choice, stride_s)
            device = np.interp(GRID_PCT, kin.pct, expected_torque_per_kg(
                curves_from_impedance(frame.config["impedance"]), kin))
            drafted = np.full(GRID_PCT.size, np.nan)
            if draft is not None and draft.dirty:
                curves: Curves = draft.curves
                drafted = _where_different(np.interp(GRID_PCT, kin.pct, expected_torque_per_kg(curves, kin)), device)
            self._expected_key, self._expected = key, (device, drafted)
        return self._expected

    @override
    def refresh(self, frame: Frame) -> None:
        shown = self._reference(frame.status)
        stride_s = stride_time(frame)
        kin = reference_kinematics(shown.choice, stride_s)
        mass = float((frame.config or {}).get("body_mass_kg") or math.nan)
        strides = list(frame.strides.strides)[-OLD_STRIDES:]
        old: list[dict[str, np.ndarray] | None] = [None] * (OLD_STRIDES - len(strides))
        old += [s.curves for s in strides]
        current = frame.strides.current()

        current_version = frame.config_version
        nan = np.full(GRID_PCT.size, np.nan)

        def traces(field: str, scale: float = 1.0) -> list[np.ndarray]:
            now = [c[field] * scale if c is not None and _same_version(s, current_version) else nan
                   for c, s in zip(old, olds)]
            earlier = [c[field] * scale if c is not None and not _same_version(s, current_version) else nan
                       for c, s in zip(old, olds)]
            return [*now, *earlier, current[field] * scale if current is not None else nan]

        olds = [None] * (OLD_STRIDES - len(strides)) + strides
        limits = (frame.config or {}).get("limits") or {}
        soft = float(limits.get("soft_stop_deg", np.nan))
        clamp = float(limits.get("torque_nm", np.nan)) / mass

        def limit(value: float) -> list[np.ndarray]:
            return [np.full(GRID_PCT.size, value), np.full(GRID_PCT.size, -value)]

        ref_angle = np.interp(GRID_PCT, kin.pct, kin.ankle_deg)
        ref_sd = np.interp(GRID_PCT, kin.pct, kin.ankle_sd_deg)
        self._angle.set_data(GRID_PCT, ref_angle, ref_angle + ref_sd, ref_angle - ref_sd, *limit(soft),
                             *traces("ankle_angle_deg"))
        device, drafted = self._expected_torques(frame, shown.choice, stride_s)
        self._torque.set_data(GRID_PCT, np.interp(GRID_PCT, kin.pct, kin.torque_nm_per_kg), device, drafted,
                              *limit(clamp), *traces("torque_nm", 1.0 / mass))
        self._power.set_data(GRID_PCT, np.interp(GRID_PCT, kin.pct, kin.power_w_per_kg), *traces("power_w", 1.0 / mass))
        mode = frame.status.get("mode") if frame.status else None
        if mode != self._mode:
            self._mode = mode
            self._reset_ranges()
        if strides:
            self._fit_ranges([s.curves for s in strides], mass, kin)
        frozen = frame.strides.since_last_stride_s > FROZEN_AFTER_S and frame.streaming
        self._caption.content = (
            no_data_note(frame.connected, frame.streaming)
            + (f"<div data-testid='plots-frozen' style='color:{DANGER};font-weight:600;padding:2px 4px'>"
               f"Not walking: plots frozen (no heel strike for {_seconds(frame.strides.since_last_stride_s)}). They "
               "show the last strides walked.</div>" if frozen else "")
            + f"<div data-testid='joint-caption' style='padding:2px 4px;line-height:1.6'>{LEGEND}</div>"
            + reference_label(shown)
            + f"<div style='padding:0 4px;color:{MUTED}'>Heel strike (0 %) to heel strike; torque and power per kg "
            "body mass; dorsiflexion up, plantarflexion down.</div>")
        self._peaks.content = _peaks(strides[-1].curves if strides else None, mass, kin)
        self._versions.content = _versions_html(list(frame.strides.recent), mass)

    def _fit_ranges(self, curves: list[dict[str, np.ndarray]], mass: float, kin) -> None:
        """Grow the torque and power axes to fit (never shrink them: a new range rebuilds the chart, and axes that
        jump from stride to stride are hard to read); they start over when the mode changes."""
        torque = np.concatenate([c["torque_nm"] / mass for c in curves] + [kin.torque_nm_per_kg])
        power = np.concatenate([c["power_w"] / mass for c in curves] + [kin.power_w_per_kg])
        for plot, values, step, span in ((self._torque, torque, 0.5, 1.5), (self._power, power, 0.5, 2.0)):
            lo, hi = nice_range(np.nanmin(values), np.nanmax(values), step, span)
            plot.set_ranges(y_range=(min(lo, plot.y_range[0]), max(hi, plot.y_range[1])))

    def _reset_ranges(self) -> None:
        self._torque.set_ranges(y_range=TORQUE_RANGE)
        self._power.set_ranges(y_range=POWER_RANGE)


def _where_different(draft: np.ndarray, device: np.ndarray) -> np.ndarray:
    """The draft's curve only where it departs from the device's (plus one point each side, so the orange piece
    joins the green line): an unchanged stretch would hide the green line under the orange one."""
    differs = ~np.isclose(draft, device, rtol=0.0, atol=1e-4)
    keep = differs | np.roll(differs, 1) | np.roll(differs, -1)
    return np.where(keep, draft, np.nan)


def _peaks(curves: dict[str, np.ndarray] | None, mass: float, kin) -> str:
    if curves is None:
        return (f"<div style='color:{MUTED};padding:4px'>Peaks appear after the first full stride."
                "</div>")

    def peak(a: np.ndarray, sign: float) -> float:
        """The extreme in the direction `sign`, with its sign (plantarflexion is negative, as in the plots)."""
        a = a[np.isfinite(a)]
        return sign * float(np.max(sign * a)) if a.size else math.nan

    rows = [("peak plantarflexion (−)", peak(curves["ankle_angle_deg"], -1), peak(kin.ankle_deg, -1), "°", 1),
            ("peak plantarflexor torque (−)", peak(curves["torque_nm"] / mass, -1), peak(kin.torque_nm_per_kg, -1),
             " Nm/kg", 2),
            ("peak power (+ generated)", peak(curves["power_w"] / mass, 1), peak(kin.power_w_per_kg, 1), " W/kg", 2)]
    cells = "".join(f"<tr><td>{name}</td><td style='text-align:right'><b>{fmt(v, d, u)}</b></td>"
                    f"<td style='text-align:right;color:{MUTED}'>ref {fmt(r, d, u)}</td></tr>"
                    for name, v, r, u, d in rows)
    return (f"<div data-testid='stride-peaks' style='padding:2px 4px'>"
            f"<b>Peaks of the last stride</b> (signs as in the plots)<table style='width:100%;white-space:nowrap'>"
            f"{cells}</table></div>")


def _same_version(stride: object, version: int | None) -> bool:
    return getattr(stride, "config_version", None) == version


def _seconds(s: float) -> str:
    return f"{s:.0f} s" if math.isfinite(s) else "a while"


def _versions_html(strides: list, mass: float) -> str:
    """"v4 → v5: peak power 1.90 ± 0.12 → 2.47 ± 0.10 W/kg (+30 %)", over the last strides of each."""
    if not math.isfinite(mass):
        return ""
    before, now = before_after(strides, mass)
    if now is None:
        return ""
    if before is None:
        return (f"<div data-testid='version-summary' style='padding:2px 4px;color:{MUTED}'>All recent strides ran on "
                f"v{now.version} ({now.strides}); a push starts the before/after comparison.</div>")
    rows = "".join(f"<li>{esc(change_text(before, now, m))}</li>" for m in METRICS)
    return (f"<div data-testid='version-summary' style='padding:2px 4px'><b>v{before.version} → v{now.version}</b> "
            f"(mean ± SD of the last {before.strides} and {now.strides} strides)"
            f"<ul style='margin:0;padding-left:18px'>{rows}</ul></div>")
