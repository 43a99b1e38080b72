"""This stride's pace read from the shape of the tibia velocity so far, against the calibration's mean stride.

Why: in the first stride of a walk (another day, another cadence) and in strides 10 % longer or shorter than the
recent ones, neither the period nor the map can say how fast this stride runs: another shoe or a re-donned sensor
moves phi by as much as a change of cadence does. The tibia velocity is blind to both (an angle offset does not
reach it; a tilt scales it by cos(tilt), which the free amplitude below absorbs), and it runs faster in a faster
stride: matched against the calibration's mean velocity over the stride, its time scale is the pace. Each tick adds
the current velocity to one weighted least-squares fit per pace hypothesis (v_today(tau) ~ a x template(pace x tau
/ T)), each point weighted by how much the velocity there varied from stride to stride at calibration (a stance
loop's bump, which comes and goes, counts little); the best hypothesis, refined by a parabola through its
neighbours, is the pace. The amplitude a is free in the walk's first stride (another day: the speed changes the
excursion, a tilted sensor scales the rate). From then on it is held near a0 x pace, a0 learned from the walk's
completed strides: the shank sweeps about the same angle in a shorter stride, so it turns faster, and in stance,
where the velocity's shape barely tells a stretched stride from a stronger one, that is the better cue. Per tick:
PACE_GRID's ten table look-ups and multiply-adds, nothing allocated.
"""

from __future__ import annotations

PACE_STEP = 0.05
PACE_GRID = tuple(0.8 + PACE_STEP * i for i in range(10))
"""Hypotheses of this stride's pace relative to the expected period (0.80-1.25: a quarter faster, a fifth slower)."""
TEMPLATE_PACE_SD = 0.07
"""Spread (share) of the velocity's pace estimate once a good part of the stride is seen: measured on the irregular
gait generator (tests/heldout/irregular.py), 4-6 % rms at 30-55 % of the stride, with outliers of 10-15 %."""
SPREAD_FLOOR_DPS = 2.5
"""Least stride-to-stride spread assumed at any point of the template: about the filtered gyro's own noise (a 70 ms
average of a gyro with 5-15 deg/s of noise). A small portrait's spread is 1.5-6 deg/s, so a floor near it keeps the
weights from trusting a point beyond the sensor, and one far above it (10) would make them all equal."""
TEMPLATE_RAMP_PCT = 45.0
"""The estimate's weight grows as (progress / this)^2 up to full: early in stance only a few samples shape it."""
LEARN_AT = 0.5
"""Share of the expected period at which each stride's estimate is compared, at its heel strike, with its pace."""
LEARNED_AFTER_STRIDES = 5
"""From this many compared strides on, the walk's own bias and spread of the estimate replace the fixed 7 %."""
LEARN_GAIN = 0.15
"""Share of the way each compared stride moves the learned bias and spread (1/n for the first strides)."""
LEARNED_SD_FLOOR = 0.03
"""The learned spread is never taken below this (a few agreeing strides prove little)."""
AMPLITUDE_PRIOR_SAMPLES = 300.0
"""Weight of the walk's amplitude (a0 x pace) in each fit, as this many samples of the mean template point: at 220 Hz
about 1.4 s, so in stance it dominates and by swing the velocity's shape has its say."""
AMPLITUDE_GAIN = 0.2
"""Share of the way each completed stride moves the learned amplitude a0 (1/n for the first strides)."""


def running_gain(n: int, gain: float) -> float:
    """The n-th stride's share: 1/n (a plain mean) until that falls below `gain`, then `gain` (recent strides)."""
    return 1.0 / n if n * gain < 1.0 else gain


class VelocityPace:
    """Pace hypotheses fitted to one stride's tibia velocity; `restart` at every heel strike."""

    __slots__ = ("_a0", "_amplitude_strides", "_at_learn", "_bias", "_compared", "_cost", "_frozen", "_n",
                 "_pace", "_prior", "_prior_weight", "_spread_sq", "_sxx", "_sxy", "_syy", "_tpl", "_w")

    def __init__(self, template_dps: tuple[float, ...], spread_dps: tuple[float, ...]) -> None:
        if len(spread_dps) != len(template_dps) or not template_dps:
            raise ValueError("a velocity template needs as many spread values as points, and at least one")
        self._tpl = list(template_dps) + [template_dps[0]]
        """Mean velocity at 0, 1/n, ... of the calibration stride; the last entry repeats the first (periodic)."""
        w = [1.0 / (sd * sd + SPREAD_FLOOR_DPS * SPREAD_FLOOR_DPS) for sd in spread_dps]
        mean = sum(w) / len(w)
        self._w = [x / mean for x in w] + [w[0] / mean]
        """Weight of each template point: the inverse of its stride-to-stride variance (mean 1)."""
        self._n = len(template_dps)
        mean_point = sum(self._w[i] * self._tpl[i] * self._tpl[i] for i in range(self._n)) / self._n
        self._prior_weight = AMPLITUDE_PRIOR_SAMPLES * mean_point
        """The amplitude prior's weight once a0 is learned (in the fits' units: weighted squared template)."""
        self._prior = 0.0
        """The weight in use this stride: 0 (amplitude free) until a stride of this walk has shown a0."""
        self._a0 = 1.0
        """Amplitude of today's velocity against the template at pace 1 (a tilt, another speed: not 1)."""
        self._amplitude_strides = 0
        k = len(PACE_GRID)
        self._sxy = [0.0] * k
        self._sxx = [0.0] * k
        self._syy = [0.0] * k
        self._cost = [0.0] * k
        self._pace: float | None = None
        self._frozen = False
        self._at_learn: float | None = None
        """This stride's estimate when it reached LEARN_AT of the expected period."""
        self._compared = 0
        self._bias = 0.0
        self._spread_sq = TEMPLATE_PACE_SD * TEMPLATE_PACE_SD

    @property
    def bias(self) -> float:
        """What the estimate has been too high by on this walk (0 until LEARNED_AFTER_STRIDES strides)."""
        return self._bias if self._compared >= LEARNED_AFTER_STRIDES else 0.0

    @property
    def variance(self) -> float:
        """Variance of the estimate (share^2): TEMPLATE_PACE_SD^2, then what this walk's strides showed."""
        if self._compared < LEARNED_AFTER_STRIDES:
            return TEMPLATE_PACE_SD * TEMPLATE_PACE_SD
        floor = LEARNED_SD_FLOOR * LEARNED_SD_FLOOR
        return self._spread_sq if self._spread_sq > floor else floor

    def learn(self, pace: float) -> None:
        """The stride just ended was walked at `pace` (the expected period over its own): how far off the
        estimate was at LEARN_AT. Why: how well the velocity tells the pace depends on the patient (a stance loop
        that comes and goes, a small portrait) and on the day; the walk itself shows it. The walk's amplitude a0 is
        learned here too."""
        self._learn_amplitude(pace)
        if self._at_learn is None:
            return
        self._compared += 1
        gain = running_gain(self._compared, LEARN_GAIN)
        e = self._at_learn - pace
        self._bias += gain * (e - self._bias)
        d = e - self._bias
        self._spread_sq += gain * (d * d - self._spread_sq)

    def _learn_amplitude(self, pace: float) -> None:
        """a0 from the fit nearest the stride's pace, with its sums as they were when the fits stopped."""
        j = min(range(len(PACE_GRID)), key=lambda k: abs(PACE_GRID[k] - pace))
        if self._sxx[j] <= 0.0:
            return
        self._amplitude_strides += 1
        gain = running_gain(self._amplitude_strides, AMPLITUDE_GAIN)
        self._a0 += gain * (self._sxy[j] / self._sxx[j] / pace - self._a0)

    def restart(self) -> None:
        """A heel strike: a new stride begins."""
        sxy, sxx, syy = self._sxy, self._sxx, self._syy
        for j in range(len(PACE_GRID)):
            sxy[j] = 0.0
            sxx[j] = 0.0
            syy[j] = 0.0
        self._pace = None
        self._frozen = False
        self._at_learn = None
        self._prior = self._prior_weight if self._amplitude_strides else 0.0

    def observe(self, progress: float, velocity_dps: float) -> float | None:
        """Add one sample at `progress` (share of the expected period since heel strike); the pace so far.

        Once the fastest hypothesis has passed the end of its stride the estimate is kept as it is until the next
        heel strike (the hypotheses would no longer be fitted to the same samples). A sample from before the heel
        strike (a clock that stepped back) is not used."""
        if self._frozen or progress < 0.0:
            return self._pace
        n, tpl = self._n, self._tpl
        base = n * progress
        if base * PACE_GRID[-1] >= n:
            self._frozen = True
            return self._pace
        sxy, sxx, syy, costs, weight = self._sxy, self._sxx, self._syy, self._cost, self._w
        prior, a0 = self._prior, self._a0
        v = velocity_dps
        best = 0
        best_cost = 0.0
        for j, r in enumerate(PACE_GRID):
            g = base * r
            i = int(g)
            f = g - i
            x = tpl[i] + f * (tpl[i + 1] - tpl[i])
            w = weight[i] + f * (weight[i + 1] - weight[i])
            sxy[j] += w * x * v
            sxx[j] += w * x * x
            syy[j] += w * v * v
            if prior > 0.0:  # min over a of the residual + prior x (a - a0 x r)^2
                m = a0 * r
                q = sxy[j] + prior * m
                c = syy[j] + prior * m * m - q * q / (sxx[j] + prior)
            else:
                c = syy[j] - sxy[j] * sxy[j] / sxx[j] if sxx[j] > 0.0 else syy[j]
            costs[j] = c
            if j == 0 or c < best_cost:
                best, best_cost = j, c
        pace = PACE_GRID[best]
        if 0 < best < len(PACE_GRID) - 1:
            cost_prev, cost_next = costs[best - 1], costs[best + 1]
            curvature = cost_prev - 2.0 * best_cost + cost_next
            if curvature > 0.0:
                pace += 0.5 * PACE_STEP * (cost_prev - cost_next) / curvature
        self._pace = pace
        if self._at_learn is None and progress >= LEARN_AT:
            self._at_learn = pace
        return pace

