"""Causal gait-% estimators run once per tick: the paper's map(phi), and a fusion with heel-strike timing.

The fused estimator (pvitune's default) keeps what the paper's estimator gets right and repairs where it is weak:
where phi barely moves (about 10 % and 50 % of the stride) one degree of phi is worth several gait %, so there it
leans on the time since heel strike over the (filtered) stride period; where phi moves fast it follows the map. The two
are blended by inverse variance (the map's error ~ slope x phi noise, timing's ~ progress x stride-time CV), then a
predictor-corrector keeps the output monotone within a stride and continuous across heel strike (the estimate
wraps forward from ~100 to 0; it never runs backwards). Timing's pace within a stride comes from the map and, where
the calibration carries the tibia velocity's template, from the velocity's time scale (`cadence.py`): the one cue
that another shoe or a re-donned sensor does not move. phi itself is taken about a centre that follows the
stride-to-stride shift of the tibia angle (`recentre.py`), which moves a small portrait's phi most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .cadence import TEMPLATE_RAMP_PCT, VelocityPace
from .phase import CpcParams, PhaseMap
from .recentre import PortraitCentre

CORRECTOR_TAU_S = 0.06
"""Time constant with which the estimate is pulled toward the blended target (rate-independent)."""
PERIOD_DRIFT = 0.01
"""How much (share, sd) the mean stride period may change from one stride to the next (speed drifts)."""
PERIOD_CHANGE_SIGMAS = 3.0
"""Two strides in a row further than this many predicted sd from the mean period, the same way, reopen the filter
(a change of speed); one such stride alone (a stumble) is filtered like any other."""
TIMING_ONLY_PHI_NOISE_DEG = 90.0
"""phi noise at the config's maximum means the map carries no information (the heel-strike timing fallback, method
"timing"): while heel strikes come, the target is timing alone; the map only fills in when they stop."""
DAY_PACE_SD = 0.1
"""Until a stride period has been measured on this walk, the pace may differ from the calibration's by about this
share (another day, another speed): the period filter's starting spread."""
CORRECTION_BINS = 72
"""Bins of phi (5 degrees each) in which the map's bias is learned online."""
MAX_CORRECTION_PCT = 15.0
"""A bin's offset never exceeds this (a run of odd strides cannot rewrite the map)."""
SPREAD_GAIN = 0.2
"""Share of the way each completed stride moves a bin's learned spread toward its squared residual."""
CORRECTION_FLOOR_VAR = 1.0
"""Prior variance (gait %^2) of a bin's offset where the map is steep enough that phi's shift barely matters."""
CORRECTION_DRIFT_VAR = 0.25
"""How much (variance, gait %^2) a bin's offset may change from one stride to the next (the gait drifts)."""
UNVERIFIED_PHI_VAR = 25.0
"""Until a stride has been walked today, phi may sit this far (variance, deg^2) from where the calibration put it:
another shoe or a re-donned sensor moves the portrait."""
PLAUSIBLE_PACE_CHANGE = 0.1
"""In the first stride, a map further from timing than this share of the progress is doubted by the excess."""
MAP_BIAS_PCT = 2.0
"""Spread of the (corrected) map that no phi noise explains: the stride-to-stride change of the gait's shape."""
MAP_CORRELATION_S = 0.3
"""Map readings closer than this in time carry the same error (for the pace estimate)."""
MAP_FLOOR_PCT = 1.25
"""Least spread of the map in the blend, however fast phi moves: where the portrait passes close to its centre
phi swings through many degrees for little gait and its noise there is larger than the calibration's average."""


def circular_delta(a: float, b: float) -> float:
    """Signed a - b on the 100 % circle, in (-50, 50]."""
    d = (a - b) % 100.0
    return d - 100.0 if d > 50.0 else d


def replay(estimator: PaperEstimator | FusedEstimator, t: Sequence[float], phi: Sequence[float],
           heel_strike: Sequence[bool], velocity_dps: Sequence[float], theta_deg: Sequence[float]) -> list[float]:
    """The estimator run over recorded samples one by one, exactly as the device runs it (causal): what
    `pvitune phase evaluate` and the calibration's cross-validation score."""
    update = estimator.update
    return [update(a, b, c, d, e) for a, b, c, d, e in zip(t, phi, heel_strike, velocity_dps, theta_deg)]


class PaperEstimator:
    """Gait % = map(phi), exactly the published method."""

    def __init__(self, phase_map: PhaseMap) -> None:
        self._map = phase_map

    def update(self, t: float, phi: float, heel_strike: bool, velocity_dps: float, theta_deg: float) -> float:
        return self._map(phi)


@dataclass
class FusionNoise:
    """Noise figures learned at calibration that set the blend."""

    phi_noise_deg: float = 2.0
    stride_cv: float = 0.025


def _bin_slope_sq(phase_map: PhaseMap, bins: int) -> list[float]:
    """Mean squared slope of the map (gait % per degree) over each bin of phi."""
    width = 360.0 / bins
    out = []
    for i in range(bins):
        q = [phase_map.with_slope(width * (i + (j + 0.5) / 10.0))[1] for j in range(10)]
        out.append(sum(x * x for x in q) / len(q))
    return out


class MapCorrection:
    """What the map gets wrong today, learned from the strides walked so far: a gait-% offset per phi bin.

    Why: a shoe or a re-donned sensor shifts and scales the tibia portrait between calibration and use, so the
    calibrated map is biased by a few gait % in places (stance above all). Every completed stride shows the bias:
    its heel strikes give the time-normalised truth. Per tick only three sums grow (the mean elapsed time and the
    mean map-minus-prediction of the bin phi is in). At a heel strike each bin's offset is a scalar Kalman filter
    of the strides' mean residuals there: its prior variance is what a moved portrait does to the map in that bin
    (slope^2 x UNVERIFIED_PHI_VAR), one stride's residual is as noisy as the map there (slope^2 x phi noise^2 +
    MAP_BIAS_PCT^2), and the offset may drift CORRECTION_DRIFT_VAR per stride. So a real bias is learned in one or
    two strides, while one stride's own shape (noise) moves the offsets little, and less as strides accumulate.
    Offsets are blended linearly between bin centres. Each bin also learns its spread (mean square of the residual
    about the offset): where today's map is worse than phi noise explains (phi swinging near the portrait's
    centre, a loop), the blend leans on timing there.
    """

    __slots__ = ("_cnt", "_n", "_off", "_r", "_spread", "_sum_d", "_sum_tau", "_var", "_w")

    def __init__(self, phase_map: PhaseMap, phi_var: float, bins: int = CORRECTION_BINS) -> None:
        self._n = bins
        self._w = bins / 360.0
        self._off = [0.0] * (bins + 1)
        """Offset per bin (gait %); the last entry mirrors the first (the blend across 0/360 degrees)."""
        slope_sq = _bin_slope_sq(phase_map, bins)
        self._r = [q * phi_var + MAP_BIAS_PCT * MAP_BIAS_PCT for q in slope_sq]
        """Variance of one stride's mean residual in each bin (the map's own spread there)."""
        self._var = [q * UNVERIFIED_PHI_VAR + CORRECTION_FLOOR_VAR for q in slope_sq]
        """Variance of each bin's offset: how far today's map may still be off there."""
        self._spread = [0.0] * bins
        """Mean square of each bin's residual about its offset over the recent strides (0 until learned)."""
        self._cnt = [0] * bins
        self._sum_tau = [0.0] * bins
        self._sum_d = [0.0] * bins

    def spread(self, phi: float) -> float:
        """Learned variance (gait %^2) of the corrected map in the bin phi is in."""
        i = int(phi * self._w)
        return self._spread[i if i < self._n else self._n - 1]

    def offset(self, phi: float) -> float:
        x = phi * self._w - 0.5
        if x < 0.0:
            x += self._n
        i = int(x)
        if i >= self._n:
            i = self._n - 1
        off = self._off
        return off[i] + (x - i) * (off[i + 1] - off[i])

    def observe(self, phi: float, tau: float, d: float) -> None:
        """One sample `tau` s after the heel strike whose raw map reading is `d` gait % past the prediction."""
        i = int(phi * self._w)
        if i >= self._n:
            i = self._n - 1
        self._cnt[i] += 1
        self._sum_tau[i] += tau
        self._sum_d[i] += d

    def learn(self, period: float, predicted_period: float) -> None:
        """The stride just ended after `period` s; its samples were predicted at 100 %/`predicted_period`."""
        n, off, cnt, var, r, spread = self._n, self._off, self._cnt, self._var, self._r, self._spread
        scale = 100.0 * (1.0 / period - 1.0 / predicted_period)
        for i in range(n):
            c = cnt[i]
            if c:
                residual = scale * self._sum_tau[i] / c - self._sum_d[i] / c
                e = residual - off[i]
                spread[i] += SPREAD_GAIN * (e * e - spread[i])
                gain = var[i] / (var[i] + r[i])
                var[i] = (1.0 - gain) * var[i] + CORRECTION_DRIFT_VAR
                v = off[i] + gain * (residual - off[i])
                off[i] = MAX_CORRECTION_PCT if v > MAX_CORRECTION_PCT else \
                    -MAX_CORRECTION_PCT if v < -MAX_CORRECTION_PCT else v
        off[n] = off[0]
        self.forget_stride()

    def forget_stride(self) -> None:
        """Drop the sums of the stride in progress (a missed or a double heel strike: its truth is unknown)."""
        cnt, sum_tau, sum_d = self._cnt, self._sum_tau, self._sum_d
        for i in range(self._n):
            cnt[i] = 0
            sum_tau[i] = 0.0
            sum_d[i] = 0.0


class FusedEstimator:
    """map(phi), corrected online, fused with heel-strike timing; monotone within a stride, continuous across
    heel strike."""

    def __init__(self, phase_map: PhaseMap, stride_s: float, noise: FusionNoise = FusionNoise(),
                 velocity_template_dps: tuple[float, ...] = (), velocity_spread_dps: tuple[float, ...] = (),
                 cpc: CpcParams | None = None) -> None:
        self._map = phase_map
        self._period = stride_s
        self._period_var = (DAY_PACE_SD * stride_s) ** 2
        """Variance of the mean period (s^2): the calibration's period is a guess until strides are measured here
        (another day, another speed)."""
        self._verified = False
        """A stride has been completed on this walk (its period measured, the map's bias observed once)."""
        self._surprise = 0.0
        """The last stride's departure from the mean period (s) if it was beyond PERIOD_CHANGE_SIGMAS, else 0: it
        widens the next stride's pace prior by as much."""
        self._phi_var = noise.phi_noise_deg ** 2
        self._cv = noise.stride_cv
        self._timing_only = noise.phi_noise_deg >= TIMING_ONLY_PHI_NOISE_DEG
        self._correction = MapCorrection(phase_map, self._phi_var)
        self._rate_info = 0.0
        """Information (1/variance) about this stride's pace relative to the period, from the prior and the map."""
        self._rate_sum = 0.0
        self._cadence = VelocityPace(velocity_template_dps, velocity_spread_dps) if velocity_template_dps else None
        """This stride's pace from the tibia velocity's time scale (a calibration without a template: none)."""
        self._centre = PortraitCentre(cpc) if cpc is not None else None
        """phi about a centre that follows the stride-to-stride shift of the tibia angle (the CPC phi came from)."""
        self._t_hs: float | None = None
        self._t_prev: float | None = None
        self._s: float | None = None

    def update(self, t: float, phi: float, heel_strike: bool, velocity_dps: float, theta_deg: float) -> float:
        """Gait % at `t` from phi, the heel strike flag, and the (filtered) tibia velocity and the tibia angle phi
        was computed from."""
        first_strike = heel_strike and self._t_hs is None
        if heel_strike:
            self._on_heel_strike(t)
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        progress = 0.0 if self._t_hs is None else 100.0 * (t - self._t_hs) / self._period
        centre = self._centre
        if centre is not None and self._t_hs is not None:
            centre.observe(progress, theta_deg)
            phi = centre.phi(phi, progress, theta_deg, velocity_dps)
        s_raw, slope = self._map.with_slope(phi)
        correction = self._correction
        s_map = (s_raw + correction.offset(phi)) % 100.0
        target = s_map
        pace = 1.0
        if self._t_hs is not None:
            tau = t - self._t_hs
            if progress < 110.0:
                d_map = circular_delta(s_map, progress)
                correction.observe(phi, tau, circular_delta(s_raw, progress))
                if self._verified:
                    var_map = slope * slope * self._phi_var
                    learned = correction.spread(phi)  # where today's strides showed the map worse than phi noise
                    if learned > var_map:
                        var_map = learned
                else:
                    # first stride: neither the period nor the map is verified today; a map further from timing
                    # than a plausible change of speed explains has more likely moved (another shoe, sensor)
                    excess = abs(d_map) - PLAUSIBLE_PACE_CHANGE * progress
                    var_map = slope * slope * (self._phi_var + UNVERIFIED_PHI_VAR) + \
                        (excess * excess if excess > 0.0 else 0.0)
                rate_sum, rate_info = self._rate_sum, self._rate_info
                cadence = self._cadence
                if cadence is not None:
                    from_velocity = cadence.observe(0.01 * progress, velocity_dps)
                    if from_velocity is not None and progress > 5.0:
                        ramp = progress / TEMPLATE_RAMP_PCT
                        info = (ramp * ramp if ramp < 1.0 else 1.0) / cadence.variance
                        rate_sum += info * (from_velocity - cadence.bias)
                        rate_info += info
                pace = rate_sum / rate_info
                s_time = pace * progress
                if not self._timing_only and progress > 1.0:
                    # this stride's pace: a regression of the map on progress through the origin (heel strike),
                    # each reading worth dt / MAP_CORRELATION_S independent samples (they are correlated)
                    info = progress * progress / (var_map + MAP_BIAS_PCT * MAP_BIAS_PCT) * (dt / MAP_CORRELATION_S)
                    self._rate_info += info
                    self._rate_sum += info * (1.0 + d_map / progress)
                    rate_info += info
                sd_time = s_time / math.sqrt(rate_info)
                var_blend = var_map + MAP_FLOOR_PCT * MAP_FLOOR_PCT
                w_map = 0.0 if self._timing_only else sd_time * sd_time / (sd_time * sd_time + var_blend)
                if s_time > 99.9:
                    s_time = 99.9
                target = s_time + w_map * circular_delta(s_map, s_time)
        s = self._s
        if s is None:
            self._s = target % 100.0
            return self._s
        if heel_strike and (s > 50.0 or first_strike):
            s = 0.0  # wrap forward to the new stride (the first heel strike corrects what the map alone said)
        predicted = s + 100.0 * dt * pace / self._period
        gain = dt / (CORRECTOR_TAU_S + dt)  # first-order pull, the same in seconds at any tick rate
        new = predicted + gain * circular_delta(target, predicted)
        if new < s:
            new = s  # monotone: hold rather than run backwards
        if new >= 99.9 and self._t_hs is not None and 0.5 * self._period < t - self._t_hs < self._period:
            new = 99.9  # late in the stride: do not wrap before the heel strike is due
        self._s = new % 100.0
        return self._s

    def _on_heel_strike(self, t: float) -> None:
        if self._t_hs is not None:
            period = t - self._t_hs
            regular = 0.5 * self._period < period < 1.6 * self._period
            if self._centre is not None:
                self._centre.end_stride(regular)
            if regular:
                self._correction.learn(period, self._period)
                if self._cadence is not None:
                    self._cadence.learn(self._period / period)
                # the mean period, a scalar Kalman filter: each stride measures it with the stride CV's spread
                r = (self._cv * self._period) ** 2
                e = period - self._period
                surprise = 0.0
                if e * e > PERIOD_CHANGE_SIGMAS * PERIOD_CHANGE_SIGMAS * (self._period_var + r):
                    surprise = e
                    if e * self._surprise > 0.0:  # two such strides in a row, the same way: the pace changed
                        self._period_var = e * e - r
                self._surprise = surprise
                gain = self._period_var / (self._period_var + r)
                self._period += gain * e
                self._period_var = (1.0 - gain) * self._period_var + (PERIOD_DRIFT * self._period) ** 2
                self._verified = True
            else:
                self._correction.forget_stride()
        self._t_hs = t
        if self._cadence is not None:
            self._cadence.restart()
        var = self._cv * self._cv + self._period_var / (self._period * self._period)
        # after a stride far from the mean period (a stumble, or the first of a change of pace) this one's pace is
        # as uncertain as that departure: the velocity and the map, not the period, say which it was
        var += (self._surprise / self._period) ** 2
        self._rate_info = 1.0 / var
        self._rate_sum = self._rate_info
