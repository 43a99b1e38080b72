import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pvitune.control.curves import PeriodicCurve, curve_knot_problems
from pvitune.control.impedance import THETA_MAX_DEG, default_model, expected_torque
from pvitune.reference import load_reference

knots = st.lists(st.tuples(st.floats(0, 99.9), st.floats(-10, 10)), min_size=3, max_size=12,
                 unique_by=lambda k: round(k[0], 1))


@settings(max_examples=60, deadline=None)
@given(knots)
def test_periodic_curve_never_overshoots_and_closes_smoothly(ks):
    ks = sorted(ks)
    pct = [k[0] for k in ks]
    if min(np.diff(pct)) < 0.2:
        return
    val = [k[1] for k in ks]
    c = PeriodicCurve(pct, val)
    s = np.linspace(0, 100, 2001)
    y = c.evaluate(s)
    assert np.all(np.isfinite(y))
    assert y.min() >= min(val) - 1e-9 and y.max() <= max(val) + 1e-9
    assert c(0.0) == pytest.approx(c(100.0))  # value continuous across 100 -> 0


def test_slope_is_continuous_across_the_wrap():
    c = PeriodicCurve([10, 40, 70, 90], [1.0, 3.0, 2.0, 0.0])
    h = 0.1
    left = (c(100.0) - c(100.0 - h)) / h
    right = (c(h) - c(0.0)) / h
    assert left > 0.01  # rising from the 90 % knot (0) toward the 10 % knot (1) one period later
    assert left == pytest.approx(right, rel=0.02)


def test_phase_map_property_monotone_for_any_monotone_knots():
    from pvitune.control.phase import PhaseMap
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(4, 40))
        phi = 300.0 - np.sort(rng.uniform(0, 350, n))[::1]
        phi = np.unique(phi)[::-1]
        gait = np.sort(rng.uniform(0, 99, phi.size))
        if np.any(np.diff(gait) <= 0) or phi.size < 4:
            continue
        g = PhaseMap(phi, gait).evaluate(np.linspace(0, 360, 3601))
        assert np.all(np.isfinite(g)) and np.all((g >= 0) & (g < 100))
        assert np.all(np.mod(g[:-1] - g[1:], 100.0) < 50.0)  # never runs backwards as phi falls


def test_curve_knot_problems_name_the_field():
    assert curve_knot_problems([0, 50, 40], [1, 2, 3]) == {
        "pct[2]": "must be greater than pct[1] (50); knots are in increasing order"}
    assert "pct[0]" in curve_knot_problems([-1, 50, 60], [1, 2, 3])
    assert curve_knot_problems([0, 50, 60], [1, 2]) == {"value": "must have as many entries as pct (3), has 2"}


@pytest.fixture(scope="module")
def slow():
    r = load_reference("Slow")
    return r, default_model(r.pct, r.ankle_deg, r.torque_nm_per_kg)


def test_default_stiffness_shape(slow):
    r, m = slow
    k = m.stiffness
    assert k(0.0) == pytest.approx(k(99.99), abs=1e-3)  # equal at 0 and 100 %
    mid = np.array([k(s) for s in (15, 20, 25, 30, 35)])
    assert np.all(np.diff(mid) > 0)
    assert np.allclose(np.diff(mid), np.diff(mid)[0], rtol=0.05)  # linear rise through mid-stance
    assert np.ptp([k(s) for s in (50, 55, 60, 65, 70)]) < 1e-6  # constant through push-off
    assert k(92) < k(85)  # falls in late swing


def test_default_damping_has_two_peaks(slow):
    _, m = slow
    s = np.arange(0, 100, 0.5)
    b = m.damping.evaluate(s)
    peaks = [s[i] for i in range(1, len(s) - 1) if b[i] > b[i - 1] and b[i] >= b[i + 1]]
    assert len(peaks) == 2
    assert peaks[0] < 15 and 65 < peaks[1] < 95


def test_default_equilibrium_matches_torque_in_stance_and_kinematics_in_swing(slow):
    r, m = slow
    stance = (r.pct >= 8) & (r.pct <= 60) & (r.pct % 4 == 0)  # on knots
    tau = -m.stiffness.evaluate(r.pct[stance]) * (r.ankle_deg[stance] - m.theta_eq.evaluate(r.pct[stance]))
    np.testing.assert_allclose(tau, r.torque_nm_per_kg[stance], atol=0.02)
    swing = m.theta_eq.evaluate(np.arange(64, 100, 0.5))
    assert swing.min() == pytest.approx(-THETA_MAX_DEG, abs=0.3)  # scaled to the OSL limit


def test_expected_torque_follows_the_reference(slow):
    r, m = slow
    vel = np.gradient(r.ankle_deg, r.pct * 1.25 / 100)
    e = expected_torque(m, r.pct, r.ankle_deg, vel)
    assert np.sqrt(np.mean((e - r.torque_nm_per_kg) ** 2)) < 0.2
    assert e.min() == pytest.approx(r.torque_nm_per_kg.min(), abs=0.15)  # peak plantarflexor torque
