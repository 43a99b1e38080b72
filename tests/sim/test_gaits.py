"""The virtual patient's walks a clinician can choose (`--gait`): the stance loop of issue 15 as a live patient.

Why: the phase wizard's moved centre and its outcome sentence could only be tried on recordings; with
`pvitune demo --new-patient --gait stance-loop` a clinician sees, in the Calibrate tab, what a patient who vaults
or hyperextends the knee over a stiff heel gets.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from pvitune.cli import build_parser
from pvitune.commands._errors import CommandError
from pvitune.commands.device import _options
from pvitune.control.calibration_error import CalibrationError
from pvitune.control.config import config_from_dict
from pvitune.control.controller import Controller
from pvitune.control.cpc import Strides, calibrate_phase
from pvitune.control.gait import strikes_from_flags
from pvitune.defaults import default_config_dict
from pvitune.device.runtime import make_backend
from pvitune.device.runtime_options import DeviceOptions
from pvitune.sim import VirtualPatient
from pvitune.sim.closed_loop import ClosedLoop, records_frame
from pvitune.sim.habits import ROLLBACK_CENTRE_PCT
from pvitune.sim.params import GAITS
from pvitune.sim.walking import WalkingPattern


def walks(habits_name: str, seconds: float = 6.0, rate: float = 1000.0):
    pattern = WalkingPattern(random.Random("same strides"), "Slow", habits=GAITS[habits_name])
    pattern.start(0.0)
    return [pattern.at(k / rate) for k in range(int(seconds * rate))]


def test_the_shank_rolls_back_in_loading_response_with_the_foot_flat():
    typical, loop = walks("typical"), walks("stance-loop")
    shank = np.array([w.shank_deg for w in loop]) - np.array([w.shank_deg for w in typical])
    ankle = np.array([w.ankle_deg for w in loop]) - np.array([w.ankle_deg for w in typical])
    pct = np.array([w.pct for w in loop])
    assert shank.max() == pytest.approx(GAITS["stance-loop"].loading_rollback_deg, abs=0.05)
    assert abs(pct[int(np.argmax(shank))] - ROLLBACK_CENTRE_PCT) < 0.5
    assert np.allclose(shank + ankle, 0.0, atol=1e-9)  # the ankle plantarflexes by as much: the foot stays flat
    assert np.all(shank[(pct > 20.0) & (pct < 99.0)] == 0.0)  # nothing else of the stride changes


def test_the_rates_are_the_derivatives_of_the_angles():
    rate = 1000.0
    loop = walks("stance-loop", 3.0, rate)
    shank = np.array([w.shank_deg for w in loop])
    reported = np.array([w.shank_rate_dps for w in loop])
    numeric = np.gradient(shank, 1.0 / rate)
    inner = slice(2, -2)
    assert np.max(np.abs(numeric[inner] - reported[inner])) < 0.02 * np.max(np.abs(reported))


def test_the_papers_cpc_refuses_the_stance_loop_and_the_moved_centre_calibrates_it():
    patient = VirtualPatient(seed=3, habits=GAITS["stance-loop"])
    loop = ClosedLoop(patient, Controller(config_from_dict(default_config_dict()), 220.0, "passive"))
    frame = records_frame(loop.run_strides(16, 60.0))
    strikes = strikes_from_flags(frame.heel_strike.to_numpy())
    strides = Strides.from_recording(frame.t.to_numpy(), frame.tibia_angle_deg.to_numpy(),
                                     frame.tibia_velocity_dps.to_numpy(), strikes, 15)
    with pytest.raises(CalibrationError, match="too far from monotone|winds"):  # the real recordings' refusals
        calibrate_phase(strides)
    moved = calibrate_phase(strides, centre="monotone")
    assert moved.centre == "monotone" and moved.quality.reversal_fraction < 0.1
    assert moved.outcome.startswith("calibrated with the centre moved") and moved.quality.fused_cv_max_error_pct < 4


def test_the_cli_takes_a_gait_only_for_the_virtual_patient():
    parse = build_parser().parse_args
    assert _options(parse(["device"])).gait == "typical" == DeviceOptions().gait
    assert _options(parse(["device", "--gait", "stance-loop"])).gait == "stance-loop"
    with pytest.raises(CommandError, match="--gait: must be one of typical, stance-loop, got 'limp'"):
        _options(parse(["device", "--gait", "limp"]))
    with pytest.raises(CommandError, match="only with --backend sim"):
        _options(parse(["device", "--backend", "osl", "--gait", "stance-loop"]))
    backend = make_backend(DeviceOptions(backend="sim", gait="stance-loop"), 75.0)
    try:
        assert backend.patient.habits == GAITS["stance-loop"]
    finally:
        backend.close()
