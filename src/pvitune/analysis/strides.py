"""Stride segmentation of a recording and ensembles of any column against gait %.

Ground truth gait % is time normalised between consecutive heel strikes, as in the paper. Heel strikes come from
the recording's `heel_strike` column (the device's own detector), or, for recordings without it, from
`heel_pressure` through the same detector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..control.gait import strikes_from_flags, strikes_from_pressure
from ..recording import RecordingError

GRID_PCT = np.arange(0.0, 100.0 + 1e-9, 1.0)
"""Gait-% grid of the ensembles: 0, 1, ..., 100."""
STRIDE_RANGE = (0.6, 1.5)
"""Strides shorter or longer than these multiples of the median stride are not steady walking (a pause, a missed
or a double heel strike) and are left out."""


@dataclass
class StrideSet:
    """Complete strides of a recording: sample index ranges [start, end] (end = the next heel strike)."""

    t: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    excluded: int
    """Complete strides left out for their duration (see STRIDE_RANGE)."""

    def __len__(self) -> int:
        return int(self.starts.size)

    @property
    def durations_s(self) -> np.ndarray:
        return self.t[self.ends] - self.t[self.starts]

    def true_pct(self) -> np.ndarray:
        """Ground-truth gait % of every sample (NaN outside kept strides)."""
        pct = np.full(self.t.size, np.nan)
        for a, b in zip(self.starts, self.ends):
            pct[a:b] = 100.0 * (self.t[a:b] - self.t[a]) / (self.t[b] - self.t[a])
        return pct

    def stride_of_sample(self) -> np.ndarray:
        """Index of the kept stride each sample belongs to, -1 outside."""
        idx = np.full(self.t.size, -1, dtype=int)
        for j, (a, b) in enumerate(zip(self.starts, self.ends)):
            idx[a:b] = j
        return idx


def heel_strikes(data: pd.DataFrame) -> np.ndarray:
    """Sample indices of heel strikes: the `heel_strike` column if present, else detected from `heel_pressure`."""
    if "heel_strike" in data.columns:
        flags = pd.to_numeric(data["heel_strike"], errors="coerce").fillna(0.0).to_numpy(dtype=float)
        return strikes_from_flags(flags)
    if "heel_pressure" in data.columns:
        p = pd.to_numeric(data["heel_pressure"], errors="coerce").fillna(0.0).to_numpy(dtype=float)
        return strikes_from_pressure(_time(data), p)
    raise RecordingError("needs a 'heel_strike' or 'heel_pressure' column to find strides")


def _time(data: pd.DataFrame) -> np.ndarray:
    if "t" not in data.columns:
        raise RecordingError("missing column 't'")
    t = pd.to_numeric(data["t"], errors="coerce").to_numpy(dtype=float)
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise RecordingError("column 't' must be finite and strictly increasing")
    return t


def segment(data: pd.DataFrame) -> StrideSet:
    """Complete strides between consecutive heel strikes, steady ones only (STRIDE_RANGE of the median)."""
    t = _time(data)
    hs = heel_strikes(data)
    if hs.size < 2:
        return StrideSet(t, np.array([], dtype=int), np.array([], dtype=int), 0)
    a, b = hs[:-1], hs[1:]
    dur = t[b] - t[a]
    med = float(np.median(dur))
    keep = (dur >= STRIDE_RANGE[0] * med) & (dur <= STRIDE_RANGE[1] * med)
    return StrideSet(t, a[keep], b[keep], int((~keep).sum()))


def ensemble(strides: StrideSet, values: np.ndarray, grid: np.ndarray = GRID_PCT) -> np.ndarray:
    """Each stride's values resampled onto `grid` (gait %): an array of shape (strides, grid points).

    The next heel strike's sample stands at 100 %, so a stride's curve closes on the next one's start.
    """
    out = np.full((len(strides), grid.size), np.nan)
    t = strides.t
    for j, (a, b) in enumerate(zip(strides.starts, strides.ends)):
        pct = 100.0 * (t[a:b + 1] - t[a]) / (t[b] - t[a])
        v = values[a:b + 1]
        ok = np.isfinite(v)
        if ok.sum() >= 2:
            out[j] = np.interp(grid, pct[ok], v[ok])
    return out


def per_stride(strides: StrideSet, values: np.ndarray, reduce) -> np.ndarray:
    """`reduce` (e.g. np.nanmax) of `values` over each stride's samples [start, end)."""
    return np.array([reduce(values[a:b]) if np.isfinite(values[a:b]).any() else np.nan
                     for a, b in zip(strides.starts, strides.ends)], dtype=float)
