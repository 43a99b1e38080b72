"""The figures of the calibration wizards: what each recording looks like and what the clinician checks.

Phase: the raw portrait of the walk (live), the portrait centred and scaled by the calibration, and the learned
phi -> gait % map over the measured points. MVA: every contraction's envelope, per muscle, against the MVA and the
rest baseline. Co-contraction: the walk's (u_d, u_p) scatter, coloured by which muscle dominates, with the m_GAS,
m_TA and bisector m0 lines through the origin.

uPlot charts share one x column per chart, each series NaN where it has no point, and uPlot finds the visible part
of a series by bisecting that column: so every chart with several series gets a sorted x column (`sorted_columns`);
only the portraits, one loop series each, keep the walk's order. Point counts stay under uPlot's decimation limit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser
from typing_extensions import override

from ...wizards import CocontractionWizard, Muscle, MvaWizard, PhaseWizard
from ..plots import LinePlot, nice_range, series
from ..style import DANGER, MEASURED, MEASURED_LAST, MUTED, OK, REFERENCE, TRUTH, WARNING, esc
from .wizard_figures import WizardFigures

MAX_POINTS = 700
"""Points per chart: under uPlot's decimation threshold (4x the ~360 px plot width), so unsorted x is drawn as is."""
CONTRACTION_COLOURS = ("#1864ab", "#e8590c", "#2f9e44", "#9c36b5", "#c2255c", "#0b7285", "#5f3dc4", "#a61e4d",
                       "#5c940d", "#d9480f")
GAS_COLOUR = "#e8590c"
TA_COLOUR = "#0b7285"
PLOT_HEIGHT = 210
GRID_POINTS = 121
"""Samples of each contraction's envelope on the common time axis of the MVA charts."""


def _thin(n: int, limit: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, math.ceil(n / limit)))


def _nan(n: int) -> np.ndarray:
    return np.full(n, np.nan)


def sorted_columns(parts: list[tuple[np.ndarray, list[np.ndarray | None]]], n_series: int
                   ) -> tuple[np.ndarray, ...]:
    """One sorted x column and `n_series` y columns from pieces `(x, ys)`, `ys[i]` the piece's values of series i
    (None: no values there). Ties keep their order (a vertical segment is two points at one x)."""
    x = np.concatenate([px for px, _ in parts])
    cols = []
    for i in range(n_series):
        cols.append(np.concatenate([ys[i] if ys[i] is not None else _nan(px.size) for px, ys in parts]))
    order = np.argsort(x, kind="stable")
    return (x[order], *(c[order] for c in cols))


def caption(title: str, detail: str) -> str:
    return (f"<div style='padding:6px 4px 0 4px'><b>{esc(title)}</b>"
            f"<br><span style='color:{MUTED}'>{detail}</span></div>")


class PhasePlots(WizardFigures[PhaseWizard]):
    """Raw portrait (live while walking), scaled portrait and phi -> gait % map (after the fit)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        super().__init__(PhaseWizard)
        self._raw_caption = gui.add_html(caption("Raw phase portrait", "tibia angle θ against its velocity θ̇"))
        self.raw = LinePlot(gui, "tibia angle θ (deg)", "θ̇ (deg/s)", [series("walk", MEASURED, 1.0)],
                            (-30, 30), (-300, 300), height=PLOT_HEIGHT, legend=False)
        self._scaled_caption = gui.add_html("")
        self.scaled = LinePlot(gui, "Θ = θ − x0 (deg)", "k (θ̇ − y0) (deg)", [
            series("walk", MEASURED, 1.0), series("critical point axes", REFERENCE, 1.0, dash=(4, 4))],
            (-30, 30), (-30, 30), height=PLOT_HEIGHT, legend=False)
        self._map_caption = gui.add_html("")
        self.map = LinePlot(gui, "φ at heel strike − φ (deg)", "gait %", [
            series("measured (heel-strike truth)", MEASURED_LAST, points=3.0), series("learned map", DANGER, 2.0)],
            (0, 360), (0, 100), height=PLOT_HEIGHT)
        self._show(raw=False, fitted=False)

    @override
    def quality(self, result: dict[str, Any]) -> list[tuple[str, str]]:
        r = result
        cv = r["cv_mean_error_pct"]
        verdict, colour = (("good", OK) if cv <= 3 else ("usable", WARNING) if cv <= 6 else ("poor", DANGER))
        timing = r.get("method") == "timing"
        rows = [("Outcome", f"<span data-testid='phase-outcome'>{esc(str(r.get('outcome', '')))}</span>"),
                ("Estimator", "<b>heel-strike timing</b> (chosen after a refusal)" if timing
                 else esc(str(r.get("method", "")))),
                ("Strides used", f"{r['strides']}" + (f" ({r['excluded_strides']} odd left out)"
                                                       if r.get("excluded_strides") else ""))]
        if r.get("method") == "fused" and r.get("fused_cv_max_error_pct") is not None:
            # the verdict is the device's estimator's; the map's own figure is context, not a second verdict
            rows += [("Expected on the device", _expected_html(r)),
                     ("Map alone, cross-validated", f"{cv:.2f} % mean, {r['cv_max_error_pct']:.1f} % max (the paper's "
                                                    "estimator, map(φ) without timing)")]
        else:
            rows.append(("Timing error on the walk" if timing else "Cross-validated error",
                         f"<b style='color:{colour}'>{cv:.2f} %</b> mean, {r['cv_max_error_pct']:.1f} % max · "
                         f"{verdict}"))
        return rows + [
            ("Fit error", f"{r['mean_error_pct']:.2f} % mean, {r['max_error_pct']:.1f} % max"),
            ("Monotonicity", f"φ runs backwards at most {100 * r['reversal_fraction']:.1f} % of a turn "
                             "(refused above 20 %)"),
            ("CPC", f"x0 {r['x0_deg']:.2f}°, y0 {r['y0_dps']:.1f} °/s, k {r['k_s']:.4f} s"),
            ("Stride", f"{r['stride_s']:.2f} s")]

    def _show(self, raw: bool, fitted: bool) -> None:
        """Figures appear once they have something to show (an empty chart reads as a broken one)."""
        for handle in (self._raw_caption, self.raw.handle):
            handle.visible = raw
        for handle in (self._scaled_caption, self.scaled.handle, self._map_caption, self.map.handle):
            handle.visible = fitted

    @override
    def draw(self, wizard: PhaseWizard | None) -> None:
        p = wizard.portraits() if wizard is not None else {}
        self._show("theta" in p, "Theta" in p)
        if wizard is None or "theta" not in p:
            return
        theta, vel = p["theta"], p["thetadot"]
        k = _thin(theta.size)
        self.raw.set_ranges(nice_range(theta.min(), theta.max(), 10.0, 40.0), nice_range(vel.min(), vel.max(), 100.0,
                                                                                         200.0))
        self.raw.set_data(theta[k], vel[k])
        n = wizard.strides_counted()
        self._raw_caption.content = caption("Raw phase portrait",
                                            f"{theta.size} samples, {n} stride{'s' if n != 1 else ''} · a round, "
                                            "repeatable loop is what the phase variable needs")
        cal = wizard.calibration
        if cal is None or "Theta" not in p:
            return
        x, y = p["Theta"][k], p["Thetadot"][k]
        r = math.ceil(max(np.abs(x).max(), np.abs(y).max(), 10.0) * 1.1 / 10.0) * 10.0
        self.scaled.set_ranges((-r, r), (-r, r))
        ax, ay = np.array([-r, 0, 0, 0, 0, r]), np.array([0, 0, r, -r, 0, 0.0])
        self.scaled.set_data(np.concatenate((x, ax)), np.concatenate((y, _nan(6))), np.concatenate((_nan(x.size), ay)))
        self._scaled_caption.content = caption(
            "Scaled portrait (after CPC)", f"centred on x0 {cal.cpc.x0_deg:.1f}°, y0 {cal.cpc.y0_dps:.0f} °/s, "
            f"scaled by k {cal.cpc.k_s:.3f} s: one round loop per stride, φ is its polar angle")
        self._draw_map(p)

    def _draw_map(self, p: dict[str, np.ndarray]) -> None:
        """The map against the phase travelled since heel strike: phi falls through the stride, and the map wraps
        from 100 % to 0 % at the heel strike's phi; measured from there, a good map is one rising curve, 0 -> 100 %.
        (A NaN does not break a uPlot line here, so the wrap cannot simply be blanked out.)"""
        grid, gait = p["map_phi"], p["map_gait"]
        wraps = np.flatnonzero(np.abs(np.diff(gait)) > 50.0)
        phi_hs = float((grid[wraps[0]] + grid[wraps[0] + 1]) / 2) if wraps.size else 0.0
        truth, ok = p["truth_pct"], np.isfinite(p["truth_pct"])
        keep = _thin(int(ok.sum()), 500)
        points_x = np.mod(phi_hs - p["phi"][ok][keep], 360.0)
        self.map.set_data(*sorted_columns([(points_x, [truth[ok][keep], None]),
                                           (np.mod(phi_hs - grid, 360.0), [None, gait])], 2))
        self._map_caption.content = caption(
            "Phase variable φ → gait %", f"x: phase travelled since heel strike (φ = {phi_hs:.0f}° there, falling "
            "through the stride). Red: the map the device will use; blue: each sample's gait % from the heel "
            "strikes. Where the points leave the line, the estimate will be off")


class MvaPlots:
    """One chart per muscle: every contraction's envelope (seconds since the prompt), the MVA and the baseline
    (part of `mva_review.MvaReview`)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._gui = gui
        names: dict[Muscle, str] = {"GAS": "Plantarflexion (GAS)", "TA": "Dorsiflexion (TA)"}
        self._folders = {m: gui.add_folder(f"{name} contractions", expand_by_default=True) for m, name in names.items()}
        self._plots: dict[Muscle, LinePlot] = {}
        self._shape: tuple[int, float] | None = None
        for folder in self._folders.values():
            folder.visible = False

    def _build(self, n: int, contract_s: float) -> None:
        for m, folder in self._folders.items():
            if m in self._plots:
                self._plots[m].handle.remove()
            lines = [series(f"{k + 1}", CONTRACTION_COLOURS[k % len(CONTRACTION_COLOURS)], 1.6) for k in range(n)]
            lines += [series("MVA", TRUTH, 1.2, dash=(6, 4)), series("rest", MUTED, 1.0, dash=(2, 3))]
            with folder:
                self._plots[m] = LinePlot(self._gui, "s since the 'contract!' prompt", "EMG envelope", lines,
                                          (0, contract_s), (0, 1.0), height=PLOT_HEIGHT)
        self._shape = (n, contract_s)

    def draw(self, wizard: MvaWizard | None) -> None:
        for folder in self._folders.values():
            folder.visible = wizard is not None
        if wizard is None:
            return
        n, contract_s = wizard.steps.contractions, wizard.steps.contract_s
        if self._shape != (n, contract_s):
            self._build(n, contract_s)
        traces = wizard.traces()
        r = wizard.result
        grid = np.linspace(0.0, contract_s, GRID_POINTS)
        for m, plot in self._plots.items():
            ys = [np.interp(grid, t, env, left=np.nan, right=np.nan) if t.size > 1 else _nan(grid.size)
                  for t, env in traces.get(m, [])]
            rest = (r.rest_gas if m == "GAS" else r.rest_ta) if r else math.nan
            top = rest + (r.mva_gas if m == "GAS" else r.mva_ta) if r else math.nan
            peak = max([float(np.nanmax(y)) for y in ys if np.isfinite(y).any()] + [0.1])
            plot.set_ranges(y_range=(0.0, nice_range(0, peak * 1.1, 0.1)[1]))
            plot.set_data(grid, *ys, np.full(grid.size, top), np.full(grid.size, rest))


class CocontractionPlot(WizardFigures[CocontractionWizard]):
    """(u_d, u_p) of the passive walk with the three lines u_p = m u_d."""

    def __init__(self, gui: viser.GuiApi) -> None:
        super().__init__(CocontractionWizard)
        self._caption = gui.add_html(caption("Co-contraction scatter", "u_p against u_d during the walk"))
        self.plot = LinePlot(gui, "u_d: TA (× MVA)", "u_p: GAS (× MVA)", [
            series("GAS dominant", GAS_COLOUR, points=3.0), series("TA dominant", TA_COLOUR, points=3.0),
            series("other", "rgba(134,142,150,0.45)", points=2.0), series("m_GAS", GAS_COLOUR, 2.0),
            series("m_TA", TA_COLOUR, 2.0), series("m0 bisector", TRUTH, 2.0, dash=(6, 4)),
            series("u_p threshold", WARNING, 1.2, dash=(3, 3)), series("u_d threshold", WARNING, 1.2, dash=(3, 3))],
            (0, 1.2), (0, 1.2), height=300)
        self._caption.visible = self.plot.handle.visible = False

    @override
    def quality(self, result: dict[str, Any]) -> list[tuple[str, str]]:
        r = result
        return [("m_GAS", f"<b>{r['m_gas']:.4g}</b> ({r['gas_samples']} GAS-dominant samples)"),
                ("m_TA", f"<b>{r['m_ta']:.4g}</b> ({r['ta_samples']} TA-dominant samples)"),
                ("m0 (bisector)", f"<b>{r['m0']:.4g}</b>"), ("Walk", f"{r['samples']} samples")]

    @override
    def draw(self, wizard: CocontractionWizard | None) -> None:
        up, ud = wizard.live_points() if wizard is not None else (np.empty(0), np.empty(0))
        self._caption.visible = self.plot.handle.visible = up.size > 0
        if wizard is None or up.size == 0:
            return
        k = _thin(up.size, 900)
        up, ud = up[k], ud[k]
        hi = max(1.0, float(np.percentile(np.concatenate((up, ud)), 99.5)) * 1.1)
        hi = math.ceil(hi * 5) / 5
        th = wizard.steps.threshold
        gas = (up > th) & (ud < th) & (ud > 0)
        ta = (up < th) & (ud > th)
        points = [np.where(mask, up, np.nan) for mask in (gas, ta, ~(gas | ta))]
        c = wizard.calibration
        slopes = (c.m_gas, c.m_ta, c.m0) if c else ()
        ends = np.array([min(hi, hi / m) for m in slopes if m > 0])  # where each line leaves the chart
        extra = np.concatenate(([0.0, hi], ends))
        x, *cols = sorted_columns([(ud, [*points, _nan(ud.size)]), (extra, [None, None, None, None]),
                                   (np.full(2, th), [None, None, None, np.array([0.0, hi])])], 4)
        lines = [np.where(m * x <= hi * (1 + 1e-9), m * x, np.nan) for m in slopes] or [_nan(x.size)] * 3
        self.plot.set_ranges((0, hi), (0, hi))
        self.plot.set_data(x, *cols[:3], *lines, np.full(x.size, th), cols[3])
        detail = (f"{wizard.up.size or up.size} samples; orange: GAS dominant (u_p > {th:g} > u_d), teal: TA dominant "
                  f"(u_d > {th:g} > u_p)")
        if c:
            detail += f"; lines u_p = m·u_d: m_GAS {c.m_gas:.3g}, m_TA {c.m_ta:.3g}, bisector m0 {c.m0:.3g}"
        self._caption.content = caption("Co-contraction scatter", esc(detail))


TARGET_MEAN_PCT = 1.0
TARGET_MAX_PCT = 4.0
"""The project's targets for the fused estimator (issue 15): the paper reports 1.6 % mean and 4.8 % max."""


def _expected_html(r: dict[str, Any]) -> str:
    """The fused estimator's cross-validated error, and what its max means in time at this stride period."""
    mean, peak = r["fused_cv_mean_error_pct"], r["fused_cv_max_error_pct"]
    within = mean <= TARGET_MEAN_PCT and peak <= TARGET_MAX_PCT
    colour = OK if within else WARNING
    ms = 10.0 * peak * r["stride_s"]
    verdict = (f"within the targets (mean ≤ {TARGET_MEAN_PCT:g} %, max ≤ {TARGET_MAX_PCT:g} %)" if within else
               f"above the {TARGET_MEAN_PCT:g} % mean / {TARGET_MAX_PCT:g} % max targets: push-off may come "
               "early or late by that much; watch the Gait % plot while walking")
    return (f"<span data-testid='phase-expected'><b style='color:{colour}'>{mean:.2f} %</b> mean, "
            f"<b style='color:{colour}'>{peak:.1f} %</b> max (≈ {ms:.0f} ms at this stride) · {verdict}</span>")
