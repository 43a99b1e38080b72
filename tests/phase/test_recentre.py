"""The portrait's centre followed from stride to stride (control/recentre.py) and what it does for the fused
estimator on the irregular-gait generator's small portraits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pvitune.control.cpc import calibrate_phase
from pvitune.control.estimator import FusedEstimator, FusionNoise, replay
from pvitune.control.gait import circular_error, ground_truth_pct
from pvitune.control.phase import CpcParams, phase_deg, phase_deg_array
from pvitune.control.recentre import MAX_SHIFT_DEG, PortraitCentre

from .test_irregular_calibration import case_frames, strides_of, walk_data

CPC = CpcParams(x0_deg=-2.0, y0_dps=-10.0, k_s=0.2)


def walk_stride(centre: PortraitCentre, middle_deg: float, regular: bool = True) -> None:
    """One stride of a cosine portrait: most forward (middle + 15 deg) at heel strike, most backward at 50 %."""
    for p in np.linspace(0.0, 99.5, 200):
        centre.observe(float(p), middle_deg + 15.0 * math.cos(2.0 * math.pi * p / 100.0))
    centre.end_stride(regular)


def test_a_stride_starts_shifted_by_the_last_strides_departure_from_the_walks_centre():
    centre = PortraitCentre(CPC)
    for middle in (1.0, 1.0, 1.0):
        walk_stride(centre, middle)
    theta, velocity, phi = 4.0, 30.0, phase_deg(4.0, 30.0, CPC)
    assert centre.phi(phi, 0.0, theta, velocity) == phi  # the walk's centre so far: nothing to shift
    walk_stride(centre, 2.5)  # the whole portrait 1.5 deg forward
    assert centre.phi(phi, 0.0, theta, velocity) == pytest.approx(phase_deg(theta - 1.5, velocity, CPC))
    assert centre.phi(phi, 40.0, theta, velocity) == pytest.approx(phase_deg(theta - 0.9, velocity, CPC))
    assert centre.phi(phi, 100.0, theta, velocity) == phi  # faded out by the stride's due end


def test_the_first_stride_an_odd_one_and_a_jump_start_unshifted():
    centre = PortraitCentre(CPC)
    theta, velocity = 4.0, 30.0
    phi = phase_deg(theta, velocity, CPC)
    walk_stride(centre, 3.0)
    assert centre.phi(phi, 10.0, theta, velocity) == phi  # one stride: no walk centre to depart from yet
    walk_stride(centre, 3.0)
    walk_stride(centre, 5.0, regular=False)  # a missed or double heel strike
    assert centre.phi(phi, 10.0, theta, velocity) == phi
    walk_stride(centre, 3.0 + MAX_SHIFT_DEG + 1.0)  # a stumble or a turn, not an offset
    assert centre.phi(phi, 10.0, theta, velocity) == phi


def test_the_walks_centre_is_a_running_mean_so_a_days_offset_is_not_a_shift():
    centre = PortraitCentre(CPC)
    theta, velocity = 4.0, 30.0
    phi = phase_deg(theta, velocity, CPC)
    for _ in range(6):
        walk_stride(centre, 7.0)  # another shoe: every stride 7 deg off the calibration, and steady
    assert centre.phi(phi, 10.0, theta, velocity) == phi


def late_toe_off_shape(q: float) -> float:
    """A shank angle over one stride (q = 0..1): most forward at heel strike, most backward at 76 % (a late toe-off,
    as in a slow walker's long stance)."""
    if q < 0.76:
        return 15.0 * math.cos(math.pi * q / 0.76)
    return 15.0 * math.cos(math.pi * (1.0 - q) / 0.24)


def test_a_longer_or_shorter_stride_of_the_same_shape_is_not_a_shift():
    """Strides 8 % longer and shorter than expected, same shape, same place: the centre must not move. In a long
    stride the toe-off comes at 82 % of the expected period; the first window (to 80 %) cut it and shifted phi."""
    centre = PortraitCentre(CPC)
    theta, velocity = 4.0, 30.0
    phi = phase_deg(theta, velocity, CPC)
    moved = []
    for stretch in (1.0, 1.0, 0.92, 1.08, 1.0, 1.08, 0.92, 1.0):
        ticks = round(200 * stretch)
        for j in range(ticks):
            centre.observe(0.5 * j, 2.0 + late_toe_off_shape(j / ticks))
        centre.end_stride(True)
        moved.append(abs(centre.phi(phi, 0.0, theta, velocity) - phi))
    assert max(moved) < 0.05  # degrees of phi


def fused_errors(scenario: str, index: int, recentre: bool) -> np.ndarray:
    _, cal, ev = case_frames(scenario, index)
    phase = calibrate_phase(strides_of(cal), centre="monotone").to_phase_config("fused")
    data = walk_data(ev)
    estimator = FusedEstimator(phase.phase_map, phase.stride_s, FusionNoise(phase.phi_noise_deg, phase.stride_cv),
                               phase.velocity_template_dps, phase.velocity_spread_dps,
                               phase.cpc if recentre else None)
    phi = phase_deg_array(data.theta, data.thetadot, phase.cpc)
    strike = np.zeros(data.t.size, dtype=bool)
    strike[data.strikes] = True
    estimate = replay(estimator, data.t.tolist(), phi.tolist(), strike.tolist(), data.thetadot.tolist(),
                      data.theta.tolist())
    truth, stride = ground_truth_pct(data.t, data.strikes)
    return circular_error(np.array(estimate), truth)[stride >= 0]


def test_following_the_centre_lowers_the_error_on_small_irregular_portraits():
    """The generator shifts each stride's tibia angle by about a degree (its per-stride offset); on small
    portraits that is the largest cause of the worst strides."""
    cases = [("small_irregular", i) for i in range(4)] + [("small_slow_stiff", 0), ("asymmetric", 3)]
    without = np.concatenate([fused_errors(*case, recentre=False) for case in cases])
    with_centre = np.concatenate([fused_errors(*case, recentre=True) for case in cases])
    assert with_centre.mean() < 0.97 * without.mean(), (with_centre.mean(), without.mean())
    assert np.percentile(with_centre, 99) < np.percentile(without, 99)
