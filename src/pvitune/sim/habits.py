"""How one patient's walking departs from the reference pattern (sim/cohort.py draws the sizes per patient).

All are smooth functions of the gait % s (value and slope per %), zero or identity at heel strike, so strides join
continuously:
- `toe_off_warp`: the patient's stance ends `shift` % later (earlier if negative) than the reference's: s maps to
  the reference's gait % s_ref = s - shift w(s), w rising as sin^2 to 1 at the patient's toe-off and falling as
  cos^2 back to 0 at the next heel strike (monotone for |shift| < 24 %).
- `stance_window`: 0 at heel strike, rising as sin^2 to 1 at 78 % of stance (the reference's peak dorsiflexion)
  and back to 0 at 97 % of stance: where tibia progression over the flat foot sets the ankle's dorsiflexion.
- `loading_response`: a raised-cosine bump over 10 % of the stride centred at 13 %, after the foot is flat: where
  a patient who vaults or hyperextends the knee rotates the shank back.
- `late_stance`: 0 in loading response, 1 from 40 % to the end of swing's first half: where the patient's push-off
  habit scales the forefoot load and the moment.
"""

from __future__ import annotations

import math

_HALF_PI = 0.5 * math.pi


def toe_off_warp(s: float, toe_off_pct: float, shift: float) -> tuple[float, float]:
    """(s_ref, d s_ref / d s) for a patient whose toe-off is `shift` % after the reference's `toe_off_pct`."""
    if not shift:
        return s, 1.0
    end = toe_off_pct + shift
    if s <= end:
        w, dw = math.sin(_HALF_PI * s / end) ** 2, math.sin(math.pi * s / end) * _HALF_PI / end
    else:
        span = 100.0 - end
        w = math.cos(_HALF_PI * (s - end) / span) ** 2
        dw = -math.sin(math.pi * (s - end) / span) * _HALF_PI / span
    return s - shift * w, 1.0 - shift * dw


def stance_window(s_ref: float, toe_off_pct: float) -> tuple[float, float]:
    """(value, slope per %) of the mid-stance window on the reference's gait %."""
    lo, peak, hi = 0.2 * toe_off_pct, 0.78 * toe_off_pct, 0.97 * toe_off_pct
    if s_ref <= lo or s_ref >= hi:
        return 0.0, 0.0
    if s_ref <= peak:
        x, width = (s_ref - lo) / (peak - lo), peak - lo
        return math.sin(_HALF_PI * x) ** 2, math.sin(math.pi * x) * _HALF_PI / width
    x, width = (s_ref - peak) / (hi - peak), hi - peak
    return math.cos(_HALF_PI * x) ** 2, -math.sin(math.pi * x) * _HALF_PI / width


ROLLBACK_CENTRE_PCT = 13.0
ROLLBACK_WIDTH_PCT = 10.0


def loading_response(s: float) -> tuple[float, float]:
    """(value, slope per %) of the loading-response bump on the patient's gait %."""
    d = s - ROLLBACK_CENTRE_PCT
    if abs(d) >= 0.5 * ROLLBACK_WIDTH_PCT:
        return 0.0, 0.0
    x = 2.0 * math.pi * d / ROLLBACK_WIDTH_PCT
    return 0.5 * (1.0 + math.cos(x)), -math.pi * math.sin(x) / ROLLBACK_WIDTH_PCT


def late_stance(s: float) -> float:
    """Weight of the push-off habit: sin^2 ramps 20-40 % up and 80-95 % down (the load is zero in swing)."""
    if s <= 20.0 or s >= 95.0:
        return 0.0
    if s < 40.0:
        return math.sin(_HALF_PI * (s - 20.0) / 20.0) ** 2
    if s <= 80.0:
        return 1.0
    return math.cos(_HALF_PI * (s - 80.0) / 15.0) ** 2
