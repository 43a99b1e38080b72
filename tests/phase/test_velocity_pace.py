"""The stride's pace from the tibia velocity's time scale (control/cadence.py) and the phase config's template.

Why: in the first stride of another day, a change of cadence and another shoe look alike to phi; the velocity is
blind to the shoe and the sensor's mounting, and it runs faster in a faster stride. These check the fit on exactly
known strides, the stride-to-stride weights, and that a calibration carries the template through its config.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pvitune.control.cadence import VelocityPace
from pvitune.control.config import ConfigError, config_from_dict
from pvitune.control.estimator import FusedEstimator, FusionNoise
from pvitune.control.gait import circular_error
from pvitune.control.phase import PhaseMap
from pvitune.defaults import default_config_dict

POINTS = 50
RATE = 220.0
PERIOD = 1.2


def shank_velocity(q: np.ndarray) -> np.ndarray:
    """A tibia-velocity-like stride (deg/s at stride fraction q): slow forward rotation in stance, a swing peak."""
    return -60.0 - 40.0 * np.sin(2 * np.pi * q) + 260.0 * np.exp(-(((q - 0.82) / 0.09) ** 2))


def template(spread: float = 5.0) -> tuple[tuple[float, ...], tuple[float, ...]]:
    q = np.arange(POINTS) / POINTS
    return tuple(shank_velocity(q).tolist()), (spread,) * POINTS


def pace_at(vp: VelocityPace, velocity, pace: float, upto: float) -> float | None:
    """Feed one stride walked at `pace` (x the expected rate) until `upto` of the expected period; the estimate."""
    out = None
    for x in np.arange(0.0, upto, 1.0 / (RATE * PERIOD)):
        out = vp.observe(float(x), float(velocity(min(pace * x, 0.999999))))
    return out


@pytest.mark.parametrize("pace", [0.88, 1.0, 1.12])
def test_the_pace_of_a_time_scaled_stride_is_read_by_mid_stance(pace):
    vp = VelocityPace(*template())
    got = pace_at(vp, lambda q: shank_velocity(np.array(q)) * pace, pace, 0.5)
    assert got is not None and abs(got - pace) < 0.01


def test_the_amplitude_and_the_sensor_mounting_do_not_move_it():
    """A tilted sensor scales the rate by cos(tilt), a smaller step scales the excursion: the amplitude is free."""
    vp = VelocityPace(*template())
    got = pace_at(vp, lambda q: 0.8 * shank_velocity(np.array(q)) * 1.1, 1.1, 0.5)
    assert got is not None and abs(got - 1.1) < 0.01


def walked(vp: VelocityPace, amplitude: float) -> VelocityPace:
    """One stride at the expected pace with the velocity scaled by `amplitude`, then its heel strike."""
    pace_at(vp, lambda q: amplitude * shank_velocity(np.array(q)), 1.0, 0.99)
    vp.learn(1.0)
    vp.restart()
    return vp


def stance_drift(pace: float, amplitude: float, drift_dps: float):
    """A stride at `pace` whose stance velocity drifts from the template by `drift_dps` per stride (another shape)."""
    return lambda q: float(amplitude * pace * (shank_velocity(np.array(q)) + drift_dps * (q - 0.15)))


@pytest.mark.parametrize("drift", [-60.0, 60.0])
def test_after_a_stride_the_walks_amplitude_tells_the_pace_in_stance(drift):
    """In stance a stretched stride and a stronger one look alike to the shape; a shank that sweeps the same
    angle in a shorter stride turns faster. The free fit of the first stride is fooled by the drift; once a stride
    has shown the walk's amplitude (0.8 here: a tilted sensor), it is not."""
    free = pace_at(VelocityPace(*template()), stance_drift(1.12, 0.8, drift), 1.12, 0.3)
    held = pace_at(walked(VelocityPace(*template()), 0.8), stance_drift(1.12, 0.8, drift), 1.12, 0.3)
    assert free is not None and held is not None
    assert abs(held - 1.12) < 0.03 < abs(free - 1.12)


def test_points_that_vary_from_stride_to_stride_count_less():
    """Today's stride has a backward bump at 10-20 % the calibration saw only sometimes (a stance loop)."""
    q = np.arange(POINTS) / POINTS
    bump = np.where(np.abs(q - 0.15) < 0.06, 1.0, 0.0)

    def today(x):
        return float(shank_velocity(np.array(x)) + 120.0 * np.exp(-(((x - 0.15) / 0.03) ** 2)))

    plain = pace_at(VelocityPace(*template()), today, 1.0, 0.45)
    weighted = pace_at(VelocityPace(template()[0], tuple((5.0 + 100.0 * bump).tolist())), today, 1.0, 0.45)
    assert plain is not None and weighted is not None
    assert abs(weighted - 1.0) < 0.02 < abs(plain - 1.0)


def test_the_estimate_is_kept_once_the_fastest_hypothesis_has_left_the_stride():
    vp = VelocityPace(*template())
    before = pace_at(vp, lambda q: shank_velocity(np.array(q)), 1.0, 0.79)
    assert vp.observe(0.85, 1e4) == before  # a wild sample late in the stride no longer counts
    vp.restart()
    assert vp.observe(-3.0, -60.0) is None  # a clock stepped back: before this stride's heel strike
    assert vp.observe(0.0, -60.0) is not None


def test_the_walks_own_bias_and_spread_are_learned_from_its_strides():
    """Today the velocity peaks 4 % later in the stride than at calibration (another gait): every stride reads as
    slower than it is, by the same amount; after LEARNED_AFTER_STRIDES strides that bias is taken out."""
    from pvitune.control.cadence import LEARNED_AFTER_STRIDES, LEARNED_SD_FLOOR, TEMPLATE_PACE_SD

    vp = VelocityPace(*template())
    late = 1.0 / 1.04
    reads = []
    for stride in range(LEARNED_AFTER_STRIDES + 2):
        if stride < LEARNED_AFTER_STRIDES:
            assert vp.bias == 0.0
        else:  # the mean of the strides' reads (gain 1/n), whatever the amplitude held from stride 2 on did
            assert vp.bias == pytest.approx(float(np.mean(reads)) - 1.0, abs=1e-9) and vp.bias < -0.02
        reads.append(pace_at(vp, lambda q: shank_velocity(np.array(q * late)), 1.0, 0.5 + 1.0 / (RATE * PERIOD)))
        vp.learn(1.0)
        vp.restart()
    assert reads[0] < 0.98  # the late peak reads as a slower stride
    assert vp.variance == LEARNED_SD_FLOOR ** 2 < TEMPLATE_PACE_SD ** 2  # consistent strides: the floor


def test_a_stride_that_never_reached_the_comparison_point_teaches_nothing():
    vp = VelocityPace(*template())
    pace_at(vp, lambda q: shank_velocity(np.array(q)) * 1.2, 1.2, 0.3)
    for _ in range(10):
        vp.learn(1.0)
    assert vp.bias == 0.0 and vp.variance == pytest.approx(0.07 ** 2)


def test_a_template_needs_as_many_spreads_as_points():
    with pytest.raises(ValueError, match="as many spread values"):
        VelocityPace(template()[0], (5.0,) * 3)


def test_the_first_stride_at_another_cadence_where_the_map_is_weak():
    """12 % faster than calibrated, with a map the calibration found weak (phi noise 20 deg, like push-off where phi
    stalls): timing alone runs 12 % slow; the velocity's time scale tells the pace."""
    period = PERIOD / 1.12
    n = int(round(period * RATE))
    g = np.arange(n) / n * 100.0
    t = np.arange(n) / RATE
    phi = np.mod(360.0 - 3.6 * g, 360.0)
    strike = np.arange(n) == 0
    velocity = shank_velocity(g / 100.0) * 1.12
    knots = np.arange(360.0, 0.0, -7.5)[:-1]

    def first_stride_max(tpl) -> float:
        est = FusedEstimator(PhaseMap(knots, (360.0 - knots) / 3.6), PERIOD,
                             FusionNoise(phi_noise_deg=20.0, stride_cv=0.03), *tpl)
        out = [est.update(a, b, c, d, 0.0) for a, b, c, d in zip(t.tolist(), phi.tolist(), strike.tolist(),
                                                                    velocity.tolist())]
        return float(circular_error(np.array(out), g).max())

    without, with_template = first_stride_max(((), ())), first_stride_max(template())
    assert with_template < 0.65 * without, (without, with_template)  # measured 3.1 -> 1.8 %


def phase_section(**changes):
    d = default_config_dict()
    section = {"x0_deg": 0.0, "y0_dps": 0.0, "k_s": 0.1, "map": {"phi_deg": [300.0, 200.0, 100.0, 50.0],
                                                                "gait_pct": [0.0, 30.0, 70.0, 85.0]}}
    return {**d, "phase": {**section, **changes}}


def test_a_config_without_a_template_is_what_it_was():
    cfg = config_from_dict(phase_section())
    assert cfg.phase is not None and cfg.phase.velocity_template_dps == ()
    assert "velocity_template_dps" not in cfg.phase.to_dict()


def test_the_template_round_trips_through_the_config():
    tpl, spread = template()
    cfg = config_from_dict(phase_section(velocity_template_dps=list(tpl), velocity_spread_dps=list(spread)))
    assert cfg.phase is not None and cfg.phase.velocity_template_dps == tpl
    again = config_from_dict({**default_config_dict(), "phase": cfg.phase.to_dict()})
    assert again.phase is not None and again.phase.velocity_spread_dps == spread


@pytest.mark.parametrize("changes, field, words", [
    ({"velocity_template_dps": [1.0] * 5, "velocity_spread_dps": [1.0] * 5}, "phase.velocity_template_dps",
     "20 to 200"),
    ({"velocity_template_dps": list(template()[0])}, "phase.velocity_spread_dps", "list of numbers"),
    ({"velocity_template_dps": list(template()[0]), "velocity_spread_dps": [1.0] * 49},
     "phase.velocity_spread_dps", "as many values"),
    ({"velocity_template_dps": [10.0] * 50, "velocity_spread_dps": [1.0] * 50}, "phase.velocity_template_dps",
     "flat"),
    ({"velocity_template_dps": list(template()[0]), "velocity_spread_dps": [-1.0] * 50},
     "phase.velocity_spread_dps", "within 0"),
    ({"velocity_template_dps": [math.inf] + list(template()[0][1:]), "velocity_spread_dps": [1.0] * 50},
     "phase.velocity_template_dps", "finite"),
])
def test_a_bad_template_is_refused_naming_the_field(changes, field, words):
    with pytest.raises(ConfigError) as err:
        config_from_dict(phase_section(**changes))
    assert field in err.value.fields and words in err.value.fields[field]
