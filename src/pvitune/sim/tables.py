"""The reference gait resampled for O(1) look-ups on the 220 Hz path: each channel's value and slope per gait %."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from ..reference import ReferenceGait

STEP_PCT = 0.1
_N = int(round(100.0 / STEP_PCT))

CHANNELS = ("shank", "ankle", "torque", "load", "ta", "gas")
"""shank: tibia angle, deg; ankle: ankle angle, deg; torque: Nm/kg (dorsiflexing +); load: vertical ground
reaction, body weights; ta, gas: EMG envelope shapes scaled to 0..1 over the stride."""


def _periodic(pct: np.ndarray, value: np.ndarray) -> PchipInterpolator:
    """A periodic PCHIP (no overshoot, so the load never goes negative) through the 0..98 % rows."""
    p, v = pct[:-1], value[:-1]
    return PchipInterpolator(np.concatenate((p - 100.0, p, p + 100.0)), np.tile(v, 3))


def _unit(x: np.ndarray) -> np.ndarray:
    return (x - x.min()) / (x.max() - x.min())


class GaitTable:
    """Value and slope (per gait %) of every channel, tabulated every 0.1 %."""

    def __init__(self, ref: ReferenceGait) -> None:
        self.band = ref.band
        self.toe_off_pct = ref.toe_off_pct
        source = {"shank": ref.shank_deg, "ankle": ref.ankle_deg, "torque": ref.torque_nm_per_kg,
                  "load": np.clip(ref.vgrf_bw, 0.0, None), "ta": _unit(ref.ta), "gas": _unit(ref.gas)}
        grid = np.arange(_N + 1) * STEP_PCT
        self.value: list[list[float]] = []
        self.slope: list[list[float]] = []
        for name in CHANNELS:
            f = _periodic(ref.pct, source[name])
            self.value.append(f(grid).tolist())
            self.slope.append(f.derivative()(grid).tolist())
        # A periodic cubic spline: its second derivative is continuous (PCHIP's jumps at every knot).
        ankle = np.append(ref.ankle_deg[:-1], ref.ankle_deg[0])
        self.ankle_curvature: list[float] = CubicSpline(ref.pct, ankle, bc_type="periodic").derivative(2)(
            grid).tolist()
        """d^2 ankle / d pct^2: the loaded trajectory's acceleration (the body's inertia follows it)."""

    def at(self, s: float) -> tuple[list[float], list[float], float]:
        """(values, slopes per %) of all channels at gait % s in CHANNELS order, and the ankle's curvature."""
        x = (s % 100.0) / STEP_PCT
        i = int(x)
        if i >= _N:
            i = _N - 1
        f = x - i
        vals = [v[i] + f * (v[i + 1] - v[i]) for v in self.value]
        slopes = [d[i] + f * (d[i + 1] - d[i]) for d in self.slope]
        c = self.ankle_curvature
        return vals, slopes, c[i] + f * (c[i + 1] - c[i])
