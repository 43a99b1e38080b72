"""The figures of the calibration wizards: what each recording looks like and what the clinician checks.

Phase: the raw portrait of the walk (live), the portrait centred and scaled by the calibration, and the learned
phi -> gait % map over the measured points. MVA: every contraction's envelope, per muscle, against the MVA and the
rest baseline. Co-contraction: the walk's (u_d, u_p) scatter, coloured by which muscle dominates, with the m_GAS,
m_TA and bisector m0 lines through the origin. uPlot charts share one x column per chart: each series is NaN where
it has no point (see `phase_portrait`), and point counts are kept under uPlot's decimation limit.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from ...wizards import CocontractionWizard, MvaWizard, PhaseWizard
from ..plots import LinePlot, nice_range, series
from ..style import DANGER, MEASURED, MUTED, REFERENCE, TRUTH, WARNING, esc

MAX_POINTS = 700
"""Points per chart: under uPlot's decimation threshold (4x the ~360 px plot width), so unsorted x is drawn as is."""
CONTRACTION_COLOURS = ("#1864ab", "#e8590c", "#2f9e44", "#9c36b5", "#c2255c", "#0b7285", "#5f3dc4", "#a61e4d",
                       "#5c940d", "#d9480f")
GAS_COLOUR = "#e8590c"
TA_COLOUR = "#0b7285"
PLOT_HEIGHT = 210


def _thin(n: int, limit: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, math.ceil(n / limit)))


def _nan(n: int) -> np.ndarray:
    return np.full(n, np.nan)


def caption(title: str, detail: str) -> str:
    return (f"<div style='font-size:0.86em;padding:6px 4px 0 4px'><b>{esc(title)}</b>"
            f"<br><span style='color:{MUTED}'>{detail}</span></div>")


class PhasePlots:
    """Raw portrait (live while walking), scaled portrait and phi -> gait % map (after the fit)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._raw_caption = gui.add_html(caption("Raw phase portrait", "tibia angle θ against its velocity θ̇"))
        self.raw = LinePlot(gui, "tibia angle θ (deg)", "θ̇ (deg/s)", [series("walk", MEASURED, 1.0)],
                            (-30, 30), (-300, 300), height=PLOT_HEIGHT, legend=False)
        self._scaled_caption = gui.add_html(caption("Scaled portrait (after CPC)", "shown once calibrated"))
        self.scaled = LinePlot(gui, "Θ = θ − x0 (deg)", "k (θ̇ − y0) (deg)", [
            series("walk", MEASURED, 1.0), series("critical point axes", REFERENCE, 1.0, dash=(4, 4))],
            (-30, 30), (-30, 30), height=PLOT_HEIGHT, legend=False)
        self._map_caption = gui.add_html(caption("Phase variable φ → gait %", "shown once calibrated"))
        self.map = LinePlot(gui, "φ (deg)", "gait %", [
            series("measured (heel-strike truth)", REFERENCE, points=2.0), series("learned map", DANGER, 2.5)],
            (0, 360), (0, 100), height=PLOT_HEIGHT)

    def draw(self, wizard: PhaseWizard | None) -> None:
        p = wizard.portraits() if wizard is not None else {}
        if "theta" not in p:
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
        if "Theta" not in p:
            return
        x, y = p["Theta"][k], p["Thetadot"][k]
        r = math.ceil(max(np.abs(x).max(), np.abs(y).max(), 10.0) * 1.1 / 10.0) * 10.0
        self.scaled.set_ranges((-r, r), (-r, r))
        ax, ay = np.array([-r, 0, 0, 0, 0, r]), np.array([0, 0, r, -r, 0, 0.0])
        self.scaled.set_data(np.concatenate((x, ax)), np.concatenate((y, _nan(6))), np.concatenate((_nan(x.size), ay)))
        cal = wizard.calibration
        self._scaled_caption.content = caption(
            "Scaled portrait (after CPC)", f"centred on x0 {cal.cpc.x0_deg:.1f}°, y0 {cal.cpc.y0_dps:.0f} °/s, "
            f"scaled by k {cal.cpc.k_s:.3f} s: one round loop per stride, φ is its polar angle")
        truth = p["truth_pct"]
        phi = p["phi"]
        ok = np.isfinite(truth)
        phi_pts, truth_pts = phi[ok][_thin(int(ok.sum()), 500)], truth[ok][_thin(int(ok.sum()), 500)]
        mx, my = p["map_phi"][::3], p["map_gait"][::3]
        self.map.set_data(np.concatenate((phi_pts, mx)), np.concatenate((truth_pts, _nan(mx.size))),
                          np.concatenate((_nan(phi_pts.size), my)))
        self._map_caption.content = caption(
            "Phase variable φ → gait %", "red: the map the device will use; grey: each sample's gait % from the "
            "heel strikes. Points far from the line are where the estimate will be off")


class MvaPlots:
    """One chart per muscle: every contraction's envelope (seconds since the prompt), the MVA and the baseline."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._gui = gui
        self._folders = {m: gui.add_folder(f"{name} contractions", expand_by_default=True)
                         for m, name in (("GAS", "Plantarflexion (GAS)"), ("TA", "Dorsiflexion (TA)"))}
        self._plots: dict[str, LinePlot] = {}
        self._shape: tuple[int, float] | None = None

    def _build(self, n: int, contract_s: float) -> None:
        for m, folder in self._folders.items():
            if m in self._plots:
                self._plots[m].handle.remove()
            lines = [series(f"{k + 1}", CONTRACTION_COLOURS[k % len(CONTRACTION_COLOURS)], 1.6) for k in range(n)]
            lines += [series("MVA", TRUTH, 1.2, dash=(6, 4)), series("rest", MUTED, 1.0, dash=(2, 3))]
            with folder:
                self._plots[m] = LinePlot(self._gui, "s since the prompt", "envelope (sensor units)", lines,
                                          (0, contract_s), (0, 1.0), height=PLOT_HEIGHT)
        self._shape = (n, contract_s)

    def draw(self, wizard: MvaWizard | None) -> None:
        if wizard is None:
            return
        n, contract_s = wizard.steps.contractions, wizard.steps.contract_s
        if self._shape != (n, contract_s):
            self._build(n, contract_s)
        traces = wizard.traces()
        r = wizard.result
        for m, plot in self._plots.items():
            rows = traces.get(m, [])
            ts = [t for t, _ in rows]
            t_all = np.concatenate([*ts, [0.0, contract_s, 0.0, contract_s]]) if ts else np.array([0.0, contract_s])
            ys = []
            at = 0
            for t, env in rows:
                col = _nan(t_all.size)
                col[at:at + t.size] = env
                ys.append(col)
                at += t.size
            rest = (r.rest_gas if m == "GAS" else r.rest_ta) if r else math.nan
            top = (rest + (r.mva_gas if m == "GAS" else r.mva_ta)) if r else math.nan
            mva_col, rest_col = _nan(t_all.size), _nan(t_all.size)
            mva_col[-4:-2], rest_col[-2:] = top, rest
            peak = max([float(np.nanmax(y)) for y in ys if np.isfinite(y).any()] + [0.1])
            plot.set_ranges(y_range=(0.0, nice_range(0, peak * 1.1, 0.1)[1]))
            plot.set_data(t_all, *ys, mva_col, rest_col)


class CocontractionPlot:
    """(u_d, u_p) of the passive walk with the three lines u_p = m u_d."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._caption = gui.add_html(caption("Co-contraction scatter", "u_p against u_d during the walk"))
        self.plot = LinePlot(gui, "u_d: TA (× MVA)", "u_p: GAS (× MVA)", [
            series("GAS dominant", GAS_COLOUR, points=3.0), series("TA dominant", TA_COLOUR, points=3.0),
            series("other", "rgba(134,142,150,0.45)", points=2.0), series("m_GAS", GAS_COLOUR, 2.0),
            series("m_TA", TA_COLOUR, 2.0), series("m0 bisector", TRUTH, 2.0, dash=(6, 4)),
            series("threshold", WARNING, 1.0, dash=(2, 4))], (0, 1.2), (0, 1.2), height=300)

    def draw(self, wizard: CocontractionWizard | None) -> None:
        if wizard is None:
            return
        up, ud = wizard.live_points()
        if up.size == 0:
            return
        k = _thin(up.size, 900)
        up, ud = up[k], ud[k]
        hi = max(1.0, float(np.percentile(np.concatenate((up, ud)), 99.5)) * 1.1)
        hi = math.ceil(hi * 5) / 5
        th = wizard.steps.threshold
        gas = (up > th) & (ud < th) & (ud > 0)
        ta = (up < th) & (ud > th)
        other = ~(gas | ta)
        cols = [np.where(mask, up, np.nan) for mask in (gas, ta, other)]
        x_parts, line_cols = [ud], []
        c = wizard.calibration
        slopes = (c.m_gas, c.m_ta, c.m0) if c else (math.nan,) * 3
        for m in slopes:
            end = min(hi, hi / m) if m > 0 else hi
            x_parts.append(np.array([0.0, end]))
            line_cols.append(np.array([0.0, m * end]))
        x_parts.append(np.array([0.0, hi, hi, th, th]))  # u_p = th, a gap (NaN y), then u_d = th
        th_col = np.array([th, th, np.nan, 0.0, hi])
        x_all = np.concatenate(x_parts)
        n_pts = ud.size
        out = [np.concatenate((col, _nan(x_all.size - n_pts))) for col in cols]
        at = n_pts
        for line in line_cols:
            col = _nan(x_all.size)
            col[at:at + 2] = line
            out.append(col)
            at += 2
        out.append(np.concatenate((_nan(at), th_col)))
        self.plot.set_ranges((0, hi), (0, hi))
        self.plot.set_data(x_all, *out)
        detail = (f"{wizard.up.size or up.size} samples; orange: GAS dominant (u_p > {th:g} > u_d), teal: TA dominant "
                  f"(u_d > {th:g} > u_p)")
        if c:
            detail += f"; lines u_p = m·u_d: m_GAS {c.m_gas:.3g}, m_TA {c.m_ta:.3g}, bisector m0 {c.m0:.3g}"
        self._caption.content = caption("Co-contraction scatter", esc(detail))
