"""Estimated against true gait % over the last 10 s, and how far off the estimate was, stride by stride.

The truth is the time between two heel strikes, so it exists only for completed strides: the black trace ends at
the last heel strike, while the estimate (what the controller uses right now) runs up to the present.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from typing_extensions import override

from ..device_session import WINDOW_S, Frame
from ..layout import PanelContext
from ..panel import Panel
from ..plots import LinePlot, series
from ..style import MEASURED, MUTED, TRUTH, WARNING, fmt

DECIMATE = 4
"""220 Hz -> 55 points/s on screen."""
ERROR_WARN_PCT = 5.0


class GaitPlot(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        gui = ctx.server.gui
        with ctx.layout.walking:
            self._caption = gui.add_html("")
            self._plot = LinePlot(gui, "time (s)", "gait %", [
                series("estimated", MEASURED, 1.6), series("true (heel strikes)", TRUTH, 1.2, dash=(5, 3))],
                x_range=(-WINDOW_S, 0.0), y_range=(0.0, 100.0), height=170)

    @override
    def refresh(self, frame: Frame) -> None:
        w = frame.window
        if w["t"].size < 2:
            self._caption.content = _caption("Gait % · waiting for telemetry…")
            return
        t = w["t"][::DECIMATE]
        truth = frame.strides.truth(w["t"], w["stride"])[::DECIMATE]
        est = w["gait_pct"][::DECIMATE]
        # A sawtooth drawn as a line gets a vertical stroke at each wrap: break it there instead.
        self._plot.set_data(t - w["t"][-1], _break_wraps(est), _break_wraps(truth))
        self._caption.content = _caption(_summary(frame, bool(np.isfinite(est).any())))


def _break_wraps(pct: np.ndarray) -> np.ndarray:
    out = pct.copy()
    drop = np.flatnonzero(np.diff(pct) < -50.0)
    out[drop + 1] = np.nan
    return out


def _summary(frame: Frame, has_estimate: bool) -> str:
    if not has_estimate:
        return (f"Gait % · <span style='color:{WARNING}'>no estimate: the controller needs a phase calibration"
                "</span>")
    errors = list(frame.strides.errors)
    if not errors:
        return "Gait % estimated vs true · waiting for a complete stride"
    mean, mx = errors[-1]
    recent = [e for e in errors[-10:] if math.isfinite(e[0])]
    avg = sum(e[0] for e in recent) / len(recent) if recent else math.nan
    worst = max((e[1] for e in recent), default=math.nan)
    colour = WARNING if mx > ERROR_WARN_PCT else "inherit"
    expected = _expected_max_pct(frame.config)
    return (f"Gait % estimated vs true · last stride error <span style='color:{colour}'>mean <b>{fmt(mean, 1)} %</b>, "
            f"max <b>{fmt(mx, 1)} %</b></span><br><span style='color:{MUTED}'>last {len(recent)} strides: mean "
            f"{fmt(avg, 1)} %, max {fmt(worst, 1)} %"
            + (f" (the calibration expected {fmt(expected, 1)} %)" if expected is not None else "")
            + f" · stride time {fmt(frame.strides.last_duration_s, 2, ' s')}</span>")


def _expected_max_pct(config: dict[str, Any] | None) -> float | None:
    """The fused estimator's max error the phase calibration foretold on its own walk (issue 15), when the device
    runs that estimator: beside the live figure, a walk doing much worse than its calibration shows (a moved
    sensor, another shoe, another speed) at a glance."""
    phase = (config or {}).get("phase")
    if not isinstance(phase, dict) or phase.get("method") != "fused":
        return None
    value = ((phase.get("info") or {}).get("quality") or {}).get("fused_cv_max_error_pct")
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def _caption(inner: str) -> str:
    return f"<div data-testid='gait-caption' style='padding:6px 4px 0 4px'>{inner}</div>"

