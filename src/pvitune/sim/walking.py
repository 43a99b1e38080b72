"""The walking pattern: the reference gait replayed stride by stride with human variability.

Each stride draws a period, a smooth monotone time warp and small amplitude/offset changes. The drawn values sit on
heel strikes and are blended linearly through the stride, so every trajectory stays continuous across strides.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from functools import cache

from ..reference import load_reference
from .habits import late_stance, loading_response, stance_window, toe_off_warp
from .params import STRIDE_S, GaitVariability, Habits
from .tables import GaitTable

_TWO_PI = 2.0 * math.pi


@cache
def gait_table(band: str) -> GaitTable:
    return GaitTable(load_reference(band))


@dataclass(slots=True)
class WalkState:
    """The body's walking pattern at one instant."""

    pct: float
    """True gait %, 0 at heel strike."""
    shank_deg: float
    shank_rate_dps: float
    ankle_deg: float
    """The loaded human ankle trajectory (what an intact ankle would do under this load)."""
    ankle_rate_dps: float
    ankle_accel_dps2: float
    torque_nm_per_kg: float
    """The human ankle moment along that trajectory, dorsiflexing positive."""
    load_bw: float
    """Vertical load on the prosthetic foot, body weights."""
    ta: float
    """Tibialis anterior and gastrocnemius envelope shapes (0..1 of their walking burst) times this stride's
    amplitude."""
    gas: float


@dataclass(frozen=True, slots=True)
class _Draw:
    period_s: float
    warp: float
    shank_scale: float
    shank_offset: float
    ankle_offset: float
    torque_scale: float
    ta_scale: float
    gas_scale: float


class WalkingPattern:
    """Stride sequence from a seeded random source; query with increasing times."""

    def __init__(self, rng: random.Random, band: str, variability: GaitVariability = GaitVariability(),
                 habits: Habits = Habits()) -> None:
        self._rng = rng
        self._habits = habits
        self._var = variability
        self._band = band
        self._pending_band: str | None = None
        self._table = gait_table(band)
        self._t0 = 0.0
        self._cur = self._draw()
        self._next = self._draw()
        self.strides = 0

    @property
    def band(self) -> str:
        return self._pending_band or self._band

    def set_band(self, band: str) -> None:
        """Change speed from the next heel strike on."""
        gait_table(band)  # validates and loads now, not on the hot path
        self._pending_band = band

    def start(self, t: float) -> None:
        """Begin a stride (heel strike) at time t."""
        self._t0 = t
        if self._pending_band:
            self._apply_band()

    def _apply_band(self) -> None:
        self._band = self._pending_band or self._band
        self._pending_band = None
        self._table = gait_table(self._band)
        self._next = self._draw()

    def _draw(self) -> _Draw:
        g, v = self._rng.gauss, self._var
        period = STRIDE_S[self._band] * self._habits.stride_scale * max(0.8, 1.0 + v.stride_cv * g(0.0, 1.0))
        warp = max(-0.3, min(0.3, v.warp * g(0.0, 1.0)))
        return _Draw(period, warp, 1.0 + v.shank_scale_sd * g(0.0, 1.0), v.shank_offset_sd_deg * g(0.0, 1.0),
                     v.ankle_offset_sd_deg * g(0.0, 1.0), 1.0 + v.torque_scale_sd * g(0.0, 1.0),
                     max(0.3, 1.0 + v.emg_scale_sd * g(0.0, 1.0)), max(0.3, 1.0 + v.emg_scale_sd * g(0.0, 1.0)))

    def at(self, t: float) -> WalkState:
        while t - self._t0 >= self._cur.period_s:
            self._t0 += self._cur.period_s
            self._cur = self._next
            self.strides += 1
            if self._pending_band:
                self._apply_band()
            else:
                self._next = self._draw()
        c, n = self._cur, self._next
        period = c.period_s
        tau = (t - self._t0) / period
        x = _TWO_PI * tau
        s = 100.0 * (tau + c.warp * (1.0 - math.cos(x)) / _TWO_PI)
        ds_dt = patient_rate = 100.0 * (1.0 + c.warp * math.sin(x)) / period  # patient's gait %/s
        h, table = self._habits, self._table
        s_ref, dref = toe_off_warp(s % 100.0, table.toe_off_pct, h.toe_off_shift_pct)
        ds_dt *= dref
        vals, slopes, curvature = table.at(s_ref)
        scale = c.shank_scale + tau * (n.shank_scale - c.shank_scale)
        offset = c.shank_offset + tau * (n.shank_offset - c.shank_offset)
        shank_rate = (scale * slopes[0] * ds_dt + (n.shank_scale - c.shank_scale) / period * vals[0]
                      + (n.shank_offset - c.shank_offset) / period)
        ankle_offset = c.ankle_offset + tau * (n.ankle_offset - c.ankle_offset)
        torque, load = vals[2], vals[3]
        torque_slope = slopes[2]
        if h.push_off != 1.0:
            k = 1.0 + (h.push_off - 1.0) * late_stance(s_ref)
            load *= k
            if torque < 0.0:  # the plantarflexor part (continuous: it starts and ends at zero)
                torque *= k
                torque_slope *= k
        # Dorsiflexion the patient adds to the reference (tibia progression, pylon lean): the tibia tilts forward
        # by as much, so the foot stays flat.
        bump, bump_slope = stance_window(s_ref, table.toe_off_pct)
        lean = h.socket_lean_deg_per_nm_kg
        extra = h.stance_dorsiflexion_deg * bump + (lean * -torque if torque < 0.0 else 0.0)
        extra_rate = (h.stance_dorsiflexion_deg * bump_slope + (lean * -torque_slope if torque < 0.0 else 0.0)) * ds_dt
        if h.loading_rollback_deg:  # the shank rotates back over the flat foot: the ankle plantarflexes by as much
            roll, roll_slope = loading_response(s % 100.0)
            extra -= h.loading_rollback_deg * roll
            extra_rate -= h.loading_rollback_deg * roll_slope * patient_rate
        return WalkState(
            pct=s % 100.0,
            shank_deg=scale * vals[0] + offset - extra,
            shank_rate_dps=shank_rate - extra_rate,
            ankle_deg=vals[1] + ankle_offset + extra,
            ankle_rate_dps=slopes[1] * ds_dt + (n.ankle_offset - c.ankle_offset) / period + extra_rate,
            ankle_accel_dps2=curvature * ds_dt * ds_dt,
            torque_nm_per_kg=torque * (c.torque_scale + tau * (n.torque_scale - c.torque_scale)),
            load_bw=load,
            ta=vals[4] * (c.ta_scale + tau * (n.ta_scale - c.ta_scale)),
            gas=vals[5] * (c.gas_scale + tau * (n.gas_scale - c.gas_scale)),
        )
