import numpy as np

from pvitune.control.cpc import Strides, calibrate_phase
from pvitune.phase_io import WalkData, estimate


def test_fused_estimate_is_monotone_within_strides_and_continuous_across_heel_strike(walk):
    w = walk(15, seed=8)
    cal = calibrate_phase(Strides.from_recording(w.t, w.theta, w.thetadot, w.strikes))
    e = walk(20, seed=9, stride_s=1.15, noise_deg=0.6)
    est = estimate(WalkData(e.t, e.theta, e.thetadot, e.strikes, 220.0), cal.to_phase_config("fused"))
    step = np.mod(np.diff(est), 100.0)  # forward progress per tick on the circle
    assert np.all(step < 5.0)  # never a jump (a backward move would show as ~100)
    wraps = np.flatnonzero(np.diff(est) < -50.0)
    # exactly one wrap per stride (the last one, after the final heel strike, wraps when its period is up)
    assert len(wraps) == len(e.strikes)
    assert np.all(np.abs(wraps[:-1] + 1 - e.strikes[1:]) <= 25)  # at heel strike, within ~0.1 s


def test_paper_estimate_is_the_map_of_phi(walk):
    from pvitune.control.phase import phase_deg_array
    w = walk(12, seed=2)
    cal = calibrate_phase(Strides.from_recording(w.t, w.theta, w.thetadot, w.strikes))
    data = WalkData(w.t, w.theta, w.thetadot, w.strikes, 220.0)
    est = estimate(data, cal.to_phase_config("paper"))
    np.testing.assert_allclose(est, cal.phase_map.evaluate(phase_deg_array(w.theta, w.thetadot, cal.cpc)))
