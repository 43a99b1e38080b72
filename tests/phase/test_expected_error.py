"""The fused estimator's error cross-validated on the calibration walk: the figure a clinician reads as "expected on
the device" (issue 15).

Why: the leave-one-stride-out figures are the paper's map(phi) alone; the device runs the fused estimator, whose
max error on the same walk is often a third of the map's, yet on a small irregular portrait still above 4 %. Each
third of the strides, in walking order, is estimated causally by a calibration fitted on the other two.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pvitune.control.cpc import CV_FOLDS, calibrate_phase
from pvitune.dashboard.panels.calibration_plots import _expected_html
from pvitune.phase_io import WalkData, evaluate

from .test_irregular_calibration import case_frames, strides_of, walk_data


def test_each_run_of_strides_is_scored_as_phase_evaluate_scores_a_walk():
    """Recomputed with the public pipeline: calibrate on the other strides, `phase_io.evaluate` on the run."""
    _, cal, _ = case_frames("strike_late", 0)
    strides = strides_of(cal)
    c = calibrate_phase(strides, centre="monotone")
    assert c.centre == "paper" and c.quality.excluded_strides == 0 and len(strides) == 15  # the fold fits are plain
    data = walk_data(cal)
    bounds = np.linspace(0, len(strides), CV_FOLDS + 1).round().astype(int)
    weighted, samples, worst = 0.0, 0, 0.0
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        others = calibrate_phase(strides.subset([i for i in range(len(strides)) if not lo <= i < hi]))
        a, b = data.strikes[lo], data.strikes[hi]
        run = WalkData(data.t[a:b + 1], data.theta[a:b + 1], data.thetadot[a:b + 1], data.strikes[lo:hi + 1] - a,
                       data.rate_hz)
        result = evaluate(run, others.to_phase_config("fused"))
        weighted += result.mean_abs_error_pct * (b - a)
        samples += b - a
        worst = max(worst, result.max_abs_error_pct)
    q = c.quality
    assert q.fused_cv_mean_error_pct == pytest.approx(weighted / samples, abs=0.02)
    assert q.fused_cv_max_error_pct == pytest.approx(worst, abs=0.05)
    assert q.fused_cv_max_error_pct < q.cv_max_error_pct  # the fused estimator beats the map on this walk


def test_the_outcome_gives_the_figure_of_the_estimator_the_device_will_run():
    _, cal, _ = case_frames("stance_loop", 0)
    strides = strides_of(cal)
    fused = calibrate_phase(strides, centre="monotone")
    q = fused.quality
    assert fused.outcome.endswith(f"the fused estimator cross-validated on this walk: {q.fused_cv_mean_error_pct:.1f}"
                                  f" % mean, {q.fused_cv_max_error_pct:.1f} % max")
    assert "fused_cv_max_error_pct" in fused.to_phase_config("fused").info["quality"]
    paper = calibrate_phase(strides_of(case_frames("strike_late", 0)[1]))  # --method paper: its own map's figure
    assert paper.quality.fused_cv_max_error_pct is None and "fused_cv_max_error_pct" not in paper.quality.to_dict()
    assert "leave-one-stride-out error" in paper.outcome


def test_a_small_irregular_portrait_reads_worse_than_a_regular_one():
    """The figure tells the walks apart as the use-day walks do (small_irregular[8]: 7.4 % max on its use day,
    stance_loop[0]: 1.6 %)."""
    small = calibrate_phase(strides_of(case_frames("small_irregular", 8)[1]), centre="monotone").quality
    loop = calibrate_phase(strides_of(case_frames("stance_loop", 0)[1]), centre="monotone").quality
    assert small.fused_cv_max_error_pct > 4.0 > 2.5 > loop.fused_cv_max_error_pct


def test_the_calibrate_tab_says_what_the_max_means_in_time_and_against_the_targets():
    good = _expected_html({"fused_cv_mean_error_pct": 0.62, "fused_cv_max_error_pct": 2.9, "stride_s": 1.2})
    assert "0.62 %" in good and "≈ 35 ms at this stride" in good
    assert "within the targets (mean ≤ 1 %, max ≤ 4 %)" in good
    poor = _expected_html({"fused_cv_mean_error_pct": 0.9, "fused_cv_max_error_pct": 4.6, "stride_s": 2.0})
    assert "≈ 92 ms" in poor and "above the 1 % mean / 4 % max targets" in poor and "push-off" in poor


def test_the_cli_prints_the_figure(tmp_path):
    _, cal, _ = case_frames("stance_loop", 0)
    rec = tmp_path / "walk.csv"
    cal.to_csv(rec, index=False)
    done = subprocess.run([sys.executable, "-m", "pvitune", "phase", "calibrate", rec, "-o", tmp_path / "c.yaml"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    line = [x for x in done.stdout.splitlines() if "fused estimator, cross-validated on the walk" in x]
    assert len(line) == 1 and "mean" in line[0] and "max" in line[0]
    done = subprocess.run([sys.executable, "-m", "pvitune", "phase", "calibrate", rec, "-o", tmp_path / "p.yaml",
                           "--method", "paper"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "fused estimator, cross-validated" not in done.stdout


def test_the_profile_summary_and_the_visit_report_carry_the_figure():
    from pvitune.analysis.configs import calibration_quality
    from pvitune.profiles.summary import _PHASE_QUALITY, _figures

    _, cal, _ = case_frames("stance_loop", 0)
    phase = calibrate_phase(strides_of(cal), centre="monotone").to_phase_config("fused")
    q = phase.info["quality"]
    report = dict(calibration_quality({"phase": phase.to_dict()}))
    line = next(v for k, v in report.items() if "hase" in k)
    mean = q["fused_cv_mean_error_pct"]
    assert f"the fused estimator on runs of strides left out of the fit: mean {mean:.3g}" in line
    assert f"fused estimator cross-validated {q['fused_cv_mean_error_pct']:.2f} %" in _figures(q, _PHASE_QUALITY)


def test_the_live_gait_caption_reads_the_figure_only_for_the_fused_estimator():
    from pvitune.dashboard.panels.gait_plot import _expected_max_pct

    def config(method: str, quality: dict) -> dict:
        return {"phase": {"method": method, "info": {"quality": quality}}}

    assert _expected_max_pct(config("fused", {"fused_cv_max_error_pct": 2.02})) == 2.02
    assert _expected_max_pct(config("paper", {"fused_cv_max_error_pct": 2.02})) is None  # the paper's map runs
    assert _expected_max_pct(config("fused", {"cv_max_error_pct": 2.9})) is None  # a calibration from before
    assert _expected_max_pct(config("fused", {"fused_cv_max_error_pct": float("nan")})) is None
    assert _expected_max_pct({"phase": None}) is None and _expected_max_pct(None) is None
