"""The fused estimator's issue-15 parts on exactly known strides: the map's bias learned online from completed
strides, the first heel strike correcting a map-only start, and the paper's estimator left as published.

Why: after another shoe or a re-donned sensor the calibrated map is off by a few gait % in places; every completed
stride shows by how much (its heel strikes give the truth), and the estimator must stop repeating the error.
"""

from __future__ import annotations

import numpy as np

from pvitune.control.estimator import FusedEstimator, FusionNoise, PaperEstimator
from pvitune.control.gait import circular_error
from pvitune.control.phase import PhaseMap

RATE = 220.0
PERIOD = 1.2


def linear_map() -> PhaseMap:
    """phi falls uniformly through the stride: 360 deg at 0 %, 0 deg at 100 %."""
    phi = np.arange(360.0, 0.0, -7.5)[:-1]
    return PhaseMap(phi, (360.0 - phi) / 3.6)


def walk(strides: int, map_bias_pct, period: float = PERIOD):
    """(t, phi, heel strike, truth) for strides of `period`; today's phi reads `map_bias_pct(truth)` gait % late."""
    n = int(round(period * RATE))
    g = np.tile(np.arange(n) / n * 100.0, strides)
    t = np.arange(g.size) / RATE
    phi = np.mod(360.0 - 3.6 * (g - map_bias_pct(g)), 360.0)
    strike = np.tile(np.arange(n) == 0, strides)
    return t, phi, strike, g


def run(est, t, phi, strike) -> np.ndarray:
    return np.array([est.update(a, b, c, 0.0, 0.0) for a, b, c in zip(t.tolist(), phi.tolist(), strike.tolist())])


def stance_shift(g):
    """Another shoe: the map reads up to 6 % behind in stance (10-50 %), right in swing."""
    return 6.0 * np.exp(-(((g - 30.0) / 12.0) ** 2))


def test_the_maps_bias_is_learned_from_completed_strides():
    t, phi, strike, truth = walk(12, stance_shift)
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    err = circular_error(run(est, t, phi, strike), truth)
    n = int(round(PERIOD * RATE))
    per_stride = err.reshape(12, n).max(axis=1)
    assert per_stride[0] > 2.0  # the first stride follows the biased map
    assert per_stride[-3:].max() < 0.5 * per_stride[0] and per_stride[-3:].max() < 1.0
    for g in (20.0, 30.0, 40.0, 80.0):  # the offsets are the bias, where phi reads it
        phi_g = 360.0 - 3.6 * (g - stance_shift(g))
        assert abs(est._correction.offset(phi_g) - stance_shift(g)) < 0.4, g


def test_a_stride_with_a_missed_heel_strike_teaches_nothing():
    t, phi, strike, truth = walk(10, stance_shift)
    strike[int(round(4 * PERIOD * RATE))] = False  # stride 4 and 5 become one double stride
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    err = circular_error(run(est, t, phi, strike), truth)
    n = int(round(PERIOD * RATE))
    assert err.reshape(10, n)[-2:].max() < 1.0


def walk_periods(periods, map_bias_pct):
    """Like `walk`, stride j lasting periods[j] s; `map_bias_pct(truth, j)` is stride j's map error."""
    t, phi, strike, g = [], [], [], []
    t0 = 0.0
    for j, period in enumerate(periods):
        n = int(round(period * RATE))
        gj = np.arange(n) / n * 100.0
        t.append(t0 + np.arange(n) / RATE)
        phi.append(np.mod(360.0 - 3.6 * (gj - map_bias_pct(gj, j)), 360.0))
        strike.append(np.arange(n) == 0)
        g.append(gj)
        t0 += n / RATE
    return np.concatenate(t), np.concatenate(phi), np.concatenate(strike), np.concatenate(g)


def test_the_period_follows_a_speed_change_and_averages_odd_strides():
    """The mean period is filtered: another day's cadence is taken up from the first stride, one odd stride in a
    steady walk moves it only part of the way, a change of speed within the walk is taken up in a few strides."""
    t, phi, strike, _ = walk_periods([1.0] * 6, lambda g, j: 0.0 * g)
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    run(est, t, phi, strike)
    assert abs(est._period - 1.0) < 0.01  # calibrated at 1.2 s; 17 % faster today
    steady = [1.2] * 12
    t, phi, strike, _ = walk_periods(steady + [1.0, 1.2], lambda g, j: 0.0 * g)
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    upto = t < sum(steady) + 1.0 + 0.1  # just past the heel strike that ends the odd stride
    run(est, t[upto], phi[upto], strike[upto])
    assert est._period > 1.2 - 0.5 * 0.2
    t, phi, strike, _ = walk_periods(steady + [1.0] * 3 + [1.0], lambda g, j: 0.0 * g)
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    upto = t < sum(steady) + 3.0 + 0.1
    run(est, t[upto], phi[upto], strike[upto])
    assert abs(est._period - 1.0) < 0.03  # two strides at another pace reopen the filter: a change of speed


def test_where_the_map_is_noisy_today_timing_carries_the_estimate():
    """A stretch of phi where the map errs by +-6 % from stride to stride (a portrait passing near its centre): the
    bin's learned spread hands that stretch to timing, so the error there falls well below the map's."""
    def noisy(g, j):
        return np.where((g > 80.0) & (g < 90.0), 6.0 if j % 2 else -6.0, 0.0)

    t, phi, strike, truth = walk_periods([PERIOD] * 12, noisy)
    est = FusedEstimator(linear_map(), PERIOD, FusionNoise(phi_noise_deg=0.5, stride_cv=0.03))
    err = circular_error(run(est, t, phi, strike), truth)
    n = int(round(PERIOD * RATE))
    per_stride = err.reshape(12, n).max(axis=1)
    assert per_stride[:2].min() > 3.0 and per_stride[-4:].max() < 2.0


def test_the_first_heel_strike_corrects_a_map_only_start():
    """Before any heel strike only the map speaks; if it said 30 % the first heel strike brings it back to 0."""
    t, phi, strike, _ = walk(3, lambda g: 0.0 * g)
    lead = int(0.1 * RATE)
    phi = np.concatenate((np.full(lead, 360.0 - 3.6 * 30.0), phi))
    t = np.concatenate((np.arange(lead) / RATE, t + lead / RATE))
    strike = np.concatenate((np.zeros(lead, dtype=bool), strike))
    est = FusedEstimator(linear_map(), PERIOD)
    out = run(est, t, phi, strike)
    assert out[lead - 1] > 25.0 and out[lead] < 1.0


def test_the_papers_estimator_is_the_map_exactly():
    t, phi, strike, _ = walk(3, stance_shift)
    m = linear_map()
    est = PaperEstimator(m)
    assert np.array_equal(run(est, t, phi, strike), np.array([m(p) for p in phi.tolist()]))
