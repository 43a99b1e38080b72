"""uPlot charts as the panels use them: fixed axes (the x data of a phase portrait is not sorted, and stable axes
read better than jumping ones), NaN for gaps, labelled axes, updated only through `set_data`."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

Y_MARGIN = 0.05
"""Fraction of the y range added above and below."""


def series(label: str, colour: str, width: float = 1.5, dash: tuple[float, ...] | None = None,
           points: float | None = None) -> uplot.Series:
    s: dict[str, Any] = {"label": label, "stroke": colour, "width": width}
    if dash:
        s["dash"] = dash
    if points:
        s.update(width=0, points={"show": True, "size": points, "fill": colour, "stroke": colour})
    else:
        s["points"] = {"show": False}
    return uplot.Series(**s)  # type: ignore[typeddict-item]


class LinePlot:
    """A uPlot with fixed x and y ranges; `set_ranges` changes them (a chart rebuild: call it rarely)."""

    def __init__(self, gui: viser.GuiApi, x_label: str, y_label: str, lines: list[uplot.Series],
                 x_range: tuple[float, float], y_range: tuple[float, float], height: int = 190,
                 legend: bool = True, n: int = 2, bands: tuple[uplot.Band, ...] | None = None) -> None:
        self.n_lines = len(lines)
        self.x_range, self.y_range = x_range, y_range
        self._labels = (x_label, y_label)
        empty = (np.linspace(*x_range, n), *(np.full(n, np.nan) for _ in range(self.n_lines)))
        self.handle = gui.add_uplot(
            empty, (uplot.Series(label=x_label), *lines), scales=self._scales(), height=height,
            axes=self._axes(),
            legend=uplot.Legend(show=legend, live=False), cursor=uplot.Cursor(show=False), bands=bands)

    def _axes(self) -> tuple[uplot.Axis, uplot.Axis]:
        return (uplot.Axis(label=self._labels[0], size=52, labelSize=20),
                uplot.Axis(label=self._labels[1], size=48, labelSize=18))

    def set_labels(self, x_label: str, y_label: str) -> None:
        if (x_label, y_label) != self._labels:
            self._labels = (x_label, y_label)
            self.handle.axes = self._axes()

    def _scales(self) -> dict[str, uplot.Scale]:
        lo, hi = self.y_range
        margin = Y_MARGIN * (hi - lo)  # the top tick label is clipped when it sits on the chart's edge
        return {"x": uplot.Scale(time=False, auto=False, range=self.x_range),
                "y": uplot.Scale(auto=False, range=(lo - margin, hi + margin))}

    def set_ranges(self, x_range: tuple[float, float] | None = None, y_range: tuple[float, float] | None = None
                   ) -> None:
        new_x, new_y = x_range or self.x_range, y_range or self.y_range
        if (new_x, new_y) != (self.x_range, self.y_range):
            self.x_range, self.y_range = new_x, new_y
            self.handle.scales = self._scales()

    def set_data(self, x: np.ndarray, *ys: np.ndarray) -> None:
        if len(ys) != self.n_lines:
            raise ValueError(f"expected {self.n_lines} y arrays, got {len(ys)}")
        self.handle.data = (np.asarray(x, dtype=float), *(np.asarray(y, dtype=float) for y in ys))


def nice_range(lo: float, hi: float, step: float, minimum_span: float = 0.0) -> tuple[float, float]:
    """[lo, hi] widened outwards to multiples of `step` and to at least `minimum_span`."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return (-minimum_span / 2, minimum_span / 2) if minimum_span else (-step, step)
    lo, hi = np.floor(lo / step) * step, np.ceil(hi / step) * step
    if hi - lo < minimum_span:
        mid = (lo + hi) / 2
        lo, hi = mid - minimum_span / 2, mid + minimum_span / 2
    return float(lo), float(hi)
