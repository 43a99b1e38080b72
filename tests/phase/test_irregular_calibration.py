"""Issue 15: phase calibration on irregular gait (tests/heldout/irregular.py) — the generator, the moved centre,
the clinician's heel-strike timing fallback, the outcome sentence, and accuracy where it calibrates.

Why: real patients' portraits loop in stance, are small, or are cut at odd heel strikes; the paper's CPC then
refuses or maps badly. These run in-process (phase_io, as the CLI does) except the CLI contract tests.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pvitune.control.calibration_error import CalibrationError
from pvitune.control.config import config_from_dict
from pvitune.control.cpc import Strides, calibrate_phase, cpc_params, reversal_fraction
from pvitune.control.gait import strikes_from_flags
from pvitune.control.phase import phase_deg_array
from pvitune.defaults import default_config_dict
from pvitune.phase_io import WalkData, evaluate

HELDOUT = Path(__file__).resolve().parents[1] / "heldout"


def _load(name: str, file: str):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HELDOUT / file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


IRR = _load("heldout_irregular", "irregular.py")


def walk_data(frame) -> WalkData:
    t = frame.t.to_numpy()
    return WalkData(t, frame.tibia_angle_deg.to_numpy(), frame.tibia_velocity_dps.to_numpy(),
                    strikes_from_flags(frame.heel_strike.to_numpy()), 220.0)


def strides_of(frame) -> Strides:
    d = walk_data(frame)
    return Strides.from_recording(d.t, d.theta, d.thetadot, d.strikes)


def case_frames(scenario: str, index: int):
    case = IRR.make_case(scenario, index)
    cal = IRR.record(case.patient, case.calibration_day, 15, 1000 * index + 17)
    ev = IRR.record(case.patient, case.use_day, None, 1000 * index + 18, duration_s=25.0)
    return case, cal, ev


def paper_reversal(frame) -> float:
    s = strides_of(frame)
    cpc = cpc_params(s)
    return max(reversal_fraction(phase_deg_array(th, v, cpc)) for th, v in zip(s.theta, s.thetadot))


# --- the generator -----------------------------------------------------------------------------------------------

def test_generator_is_deterministic_and_has_the_promised_strides():
    case, cal, _ = case_frames("asymmetric", 0)
    again = IRR.record(case.patient, case.calibration_day, 15, 17)
    assert cal.equals(again)
    assert cal.attrs["complete_strides"] == 15 == strides_of(cal).__len__()


def test_stance_loops_make_phi_run_backwards_and_small_portraits_are_small():
    assert paper_reversal(case_frames("stance_loop", 3)[1]) > 0.2  # a loop the paper refuses (> 20 % of a turn)
    assert paper_reversal(case_frames("stance_loop", 0)[1]) > 0.1
    small = case_frames("small_slow_stiff", 0)[1]
    normal = case_frames("strike_late", 0)[1]
    assert np.ptp(small.tibia_angle_deg) < 0.75 * np.ptp(normal.tibia_angle_deg)
    assert np.median(np.diff(small.t[small.heel_strike == 1])) > 1.55


def test_stride_spread_and_day_changes():
    _, cal, _ = case_frames("stride_spread_10pct", 0)
    periods = np.diff(cal.t[cal.heel_strike == 1].to_numpy())
    assert 0.1 < np.ptp(periods) / np.median(periods) < 0.45
    case, cal, ev = case_frames("day_mounting", 0)
    assert abs(case.use_day.angle_offset_deg) >= 1.5
    assert abs(np.median(ev.tibia_angle_deg) - np.median(cal.tibia_angle_deg)) > 1.0


# --- calibration ---------------------------------------------------------------------------------------------------

def test_paper_centre_is_exactly_the_papers_cpc():
    _, cal, _ = case_frames("stance_loop", 0)
    s = strides_of(cal)
    c = calibrate_phase(s)  # default: the paper's
    assert c.cpc == cpc_params(s) and c.centre == "paper" and c.method is None
    assert c.outcome.startswith("calibrated with the paper's CPC")


def test_moved_centre_calibrates_a_loop_the_paper_refuses():
    _, cal, ev = case_frames("stance_loop", 3)
    s = strides_of(cal)
    with pytest.raises(CalibrationError, match="monotone"):
        calibrate_phase(s)
    c = calibrate_phase(s, centre="monotone")
    assert c.centre == "monotone" and c.quality.reversal_fraction < 0.1
    assert "centre moved" in c.outcome and c.outcome.count(".") <= 6 and "\n" not in c.outcome
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.mean_abs_error_pct <= 1.0 and result.max_abs_error_pct <= 4.0


@pytest.mark.parametrize("scenario, index", [("stance_loop", 0), ("double_bump", 2), ("small_slow_stiff", 0),
                                             ("strike_early", 0), ("strike_late", 1), ("asymmetric", 3),
                                             ("stance_loop_large", 0), ("combined", 0), ("stride_spread_10pct", 0),
                                             ("walk_speed_change", 0), ("walk_speed_change", 1)])
def test_fused_meets_the_targets_where_it_calibrates(scenario, index):
    _, cal, ev = case_frames(scenario, index)
    c = calibrate_phase(strides_of(cal), centre="monotone")
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.mean_abs_error_pct <= 1.0 and result.max_abs_error_pct <= 4.0, (scenario, result.to_dict())


@pytest.mark.parametrize("index", [7, 10])
def test_a_change_of_pace_within_the_walk_is_followed_from_its_first_stride(index):
    """The first stride of a change of pace is beyond 3 sd of the mean period but does not move the period yet; the
    next stride's pace prior is widened by that departure, so the velocity and the map carry it (2.3 % max on both
    walks; 3.95 and 3.15 % when the period's own spread set the prior)."""
    _, cal, ev = case_frames("walk_speed_change", index)
    c = calibrate_phase(strides_of(cal), centre="monotone")
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.max_abs_error_pct <= 3.0, result.to_dict()


@pytest.mark.parametrize("scenario, index", [("day_shoe", 0), ("day_shoe", 1), ("day_shoe", 2), ("day_mounting", 0),
                                             ("day_mounting", 1), ("day_mounting", 2), ("day_mounting", 3),
                                             ("day_speed", 2)])
def test_day_to_day_targets(scenario, index):
    """Calibrated on one day, used on another (shoe, IMU mounting, cadence): in the first stride the tibia
    velocity's time scale tells the pace (a shoe or a sensor moves phi, not the velocity); from then on the map's
    bias is learned from the strides."""
    _, cal, ev = case_frames(scenario, index)
    c = calibrate_phase(strides_of(cal), centre="monotone")
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.mean_abs_error_pct <= 1.0 and result.max_abs_error_pct <= 4.0, result.to_dict()


KNOWN_GAPS = {
    ("stance_loop_large", 1): "4.3 % max (mean 0.62 %) at 89 % of the second stride, where phi swings near the "
                              "moved centre (the map's spread there is learned from that stride on)",
    ("small_irregular", 0): "5.5 % max, mean 1.09 %, at 45 % of a stride 7 % longer than the recent ones: the "
                            "map's own error is 4-5 % (sd) in stance and the stride's velocity tells its pace to "
                            "about 5 %",
}


@pytest.mark.parametrize("scenario, index", [pytest.param(
    *key, marks=pytest.mark.xfail(strict=True, reason=f"known gap (issue 15): {why}; see docs/phase-calibration.md"))
    for key, why in KNOWN_GAPS.items()])
def test_known_gaps_to_the_targets(scenario, index):
    _, cal, ev = case_frames(scenario, index)
    c = calibrate_phase(strides_of(cal), centre="monotone")
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.mean_abs_error_pct <= 1.0 and result.max_abs_error_pct <= 4.0


@pytest.mark.parametrize("scenario, index", [("stance_loop_large", 0), ("small_irregular", 0)])
def test_the_real_recordings_refusals_are_calibrated_with_a_moved_centre(scenario, index):
    """The generator's hard cases: what the paper's CPC refused on real recordings (a stance loop > 20 % of a turn,
    a stride that does not wind once around the centre); the moved centre calibrates them."""
    _, cal, _ = case_frames(scenario, index)
    s = strides_of(cal)
    with pytest.raises(CalibrationError, match="too far from monotone|turns around the calibrated centre"):
        calibrate_phase(s)
    c = calibrate_phase(s, centre="monotone")
    assert c.centre == "monotone" and c.quality.reversal_fraction < 0.2


def figure_eight(frame):
    """A portrait no centre can make monotone (velocity oscillates twice per stride): not walkable."""
    s = strides_of(frame)
    frame = frame.copy()
    strikes = strikes_from_flags(frame.heel_strike.to_numpy())
    pct = np.zeros(len(frame))
    for a, b in zip(strikes[:-1], strikes[1:]):
        pct[a:b] = np.linspace(0, 1, b - a, endpoint=False)
    frame["tibia_angle_deg"] = 20 * np.cos(2 * np.pi * pct)
    frame["tibia_velocity_dps"] = 100 * np.sin(4 * np.pi * pct)
    assert len(s) >= 10
    return frame.iloc[strikes[0]:strikes[-1] + 1].reset_index(drop=True)


def test_fallback_is_explicit_never_silent():
    _, cal, _ = case_frames("strike_late", 0)
    s = strides_of(figure_eight(cal))
    with pytest.raises(CalibrationError, match="heel-strike timing fallback"):
        calibrate_phase(s, centre="monotone")
    c = calibrate_phase(s, centre="monotone", fallback="timing")
    assert c.method == "timing" and c.fallback == "timing"
    assert c.outcome.startswith("heel-strike timing fallback (chosen by the clinician) because ")
    phase = c.to_phase_config("fused")
    assert phase.method == "timing" and phase.info["fallback"] == "timing"
    loaded = config_from_dict({**default_config_dict(), "phase": phase.to_dict()}).phase
    assert loaded is not None and loaded.method == "timing" and loaded.phi_noise_deg == 90.0


def test_timing_fallback_follows_heel_strikes():
    _, cal, ev = case_frames("strike_late", 0)
    c = calibrate_phase(strides_of(figure_eight(cal)), centre="monotone", fallback="timing")
    result = evaluate(walk_data(figure_eight(ev)), c.to_phase_config())
    assert result.method == "timing"
    assert result.mean_abs_error_pct < 2.5  # timing alone: about the stride CV times the progress


# --- the CLI -------------------------------------------------------------------------------------------------------

def cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pvitune", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_cli_outcome_sentence_refusal_and_fallback(tmp_path):
    _, cal, _ = case_frames("stance_loop", 3)
    rec = tmp_path / "loop.csv"
    cal.to_csv(rec, index=False)
    done = cli("phase", "calibrate", rec, "-o", tmp_path / "paper.yaml", "--method", "paper")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "too far from monotone" in done.stderr
    done = cli("phase", "calibrate", rec, "-o", tmp_path / "fused.yaml")
    assert done.returncode == 0, done.stderr
    outcome = [line for line in done.stdout.splitlines() if line.strip().startswith("outcome: ")]
    assert len(outcome) == 1 and "centre moved" in outcome[0]
    body = yaml.safe_load((tmp_path / "fused.yaml").read_text())
    assert body["phase"]["info"]["outcome"] in outcome[0] and body["phase"]["info"]["centre"] == "monotone"

    eight = tmp_path / "eight.csv"
    figure_eight(cal).to_csv(eight, index=False)
    done = cli("phase", "calibrate", eight, "-o", tmp_path / "x.yaml")
    assert done.returncode == 2 and "heel-strike timing fallback" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.yaml").exists()
    done = cli("phase", "calibrate", eight, "-o", tmp_path / "t.yaml", "--fallback", "timing")
    assert done.returncode == 0, done.stderr
    assert "estimator: timing" in done.stdout and "outcome: heel-strike timing fallback" in done.stdout
    assert yaml.safe_load((tmp_path / "t.yaml").read_text())["phase"]["method"] == "timing"


def test_a_stride_that_does_not_wind_once_is_left_out_not_a_refusal():
    """A small, irregular portrait (small_irregular[12]): with the moved centre one stride of 15 does not wind
    around it; that stride cannot be mapped but says nothing about the others. The paper's CPC still refuses."""
    _, cal, ev = case_frames("small_irregular", 12)
    s = strides_of(cal)
    with pytest.raises(CalibrationError, match="winds"):
        calibrate_phase(s)
    c = calibrate_phase(s, centre="monotone")
    assert c.quality.excluded_strides == 1 and c.quality.strides == 14
    assert "1 of 15 strides left out" in c.outcome and "\n" not in c.outcome
    result = evaluate(walk_data(ev), c.to_phase_config("fused"))
    assert result.mean_abs_error_pct <= 1.5 and result.max_abs_error_pct <= 5.0  # small_irregular's level
