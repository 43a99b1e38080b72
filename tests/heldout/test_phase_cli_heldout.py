"""The `pvitune phase` CLI contract on recordings the project has not seen (tests/heldout/walkers.py).

Why: researchers replay their own recordings; these tests run the CLI as a subprocess on independently generated
walkers and check what issue 2 §3 promises (JSON shape, stride counts, exit code 2 with a one-line error for bad
recordings or a calibration that does not fit) and §6 (fused at least as good as the paper's method on average;
the paper's method within its published 1.6 % mean error on clean walkers).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

HERE = Path(__file__).resolve().parent


def _load_walkers():
    spec = importlib.util.spec_from_file_location("heldout_walkers", HERE / "walkers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


W = _load_walkers()
PVITUNE = str(Path(sys.executable).with_name("pvitune")) if Path(sys.executable).with_name("pvitune").exists() \
    else shutil.which("pvitune")


def cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([PVITUNE, *map(str, args)], capture_output=True, text=True, timeout=120)


def assert_one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    """Exit 2, nothing on stdout, exactly one stderr line `pvitune: ...` naming every word."""
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert done.stdout == "", done.stdout
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("pvitune: ")
    for word in words:
        assert word in lines[0], lines[0]


def evaluate_json(recording: Path, calibration: Path, *extra: object) -> dict:
    done = cli("phase", "evaluate", recording, "--calibration", calibration, "--json", *extra)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """One clean walker: calibration walk, evaluation trial and its fused calibration."""
    folder = tmp_path_factory.mktemp("clean")
    case = W.make_case("clean", 0)
    written = W.write_case(case, folder, seed=11)
    out = folder / "cal.yaml"
    done = cli("phase", "calibrate", written.calibration, "-o", out)
    assert done.returncode == 0, done.stderr
    return {"case": case, "cal": written.calibration, "ev": written.evaluation, "written": written, "yaml": out,
            "stdout": done.stdout, "folder": folder}


def test_calibrate_writes_a_device_phase_section(clean):
    doc = yaml.safe_load(clean["yaml"].read_text())
    phase = doc["phase"]
    for key in ("x0_deg", "y0_dps", "k_s"):
        assert isinstance(phase[key], float) and np.isfinite(phase[key])
    assert phase["k_s"] > 0
    phi, pct = np.array(phase["map"]["phi_deg"]), np.array(phase["map"]["gait_pct"])
    assert phi.size == pct.size >= 10
    assert np.all(np.diff(pct) > 0), "map must be monotone in gait %"
    assert phase["method"] == "fused"
    assert phase["info"]["quality"]["strides"] == clean["written"].calibration_strides == 15


def test_evaluate_json_follows_the_contract(clean):
    report = evaluate_json(clean["ev"], clean["yaml"])
    frame = pd.read_csv(clean["ev"])
    assert report["strides"] == W.true_strides(frame) == clean["written"].evaluation_strides
    assert len(report["per_stride"]) == report["strides"]
    assert report["method"] == "fused"
    assert isinstance(report["mean_abs_error_pct"], float) and isinstance(report["max_abs_error_pct"], float)
    assert 0 <= report["mean_abs_error_pct"] <= report["max_abs_error_pct"] <= 50
    for i, stride in enumerate(report["per_stride"], start=1):
        assert stride["stride"] == i
        assert 0 <= stride["mean_abs_error_pct"] <= stride["max_abs_error_pct"] <= report["max_abs_error_pct"]
        assert 0 <= stride["max_at_gait_pct"] < 100


def test_paper_calibration_and_override_agree(clean):
    """`calibrate --method paper` and `evaluate --method paper` on a fused calibration are the same estimator."""
    paper_yaml = clean["folder"] / "cal_paper.yaml"
    done = cli("phase", "calibrate", clean["cal"], "-o", paper_yaml, "--method", "paper")
    assert done.returncode == 0, done.stderr
    stored = evaluate_json(clean["ev"], paper_yaml)
    overridden = evaluate_json(clean["ev"], clean["yaml"], "--method", "paper")
    assert stored["method"] == overridden["method"] == "paper"
    assert stored["mean_abs_error_pct"] == pytest.approx(overridden["mean_abs_error_pct"], abs=1e-9)


def _bad(frame, problem):
    if problem == "missing_column":
        return frame.drop(columns="tibia_velocity_dps"), ("tibia_velocity_dps",)
    if problem == "nan":
        frame = frame.copy()
        frame.loc[1234, "tibia_angle_deg"] = np.nan
        return frame, ("tibia_angle_deg", "1235")  # rows named one-based
    raise ValueError(problem)


@pytest.mark.parametrize("problem", ["missing_column", "nan"])
@pytest.mark.parametrize("action", ["calibrate", "evaluate"])
def test_bad_recording_gives_one_line_error(clean, tmp_path, problem, action):
    frame, words = _bad(pd.read_csv(clean["cal"]), problem)
    path = W.write(frame, tmp_path / f"{problem}.csv")
    if action == "calibrate":
        done = cli("phase", "calibrate", path, "-o", tmp_path / "out.yaml")
        assert not (tmp_path / "out.yaml").exists()
    else:
        done = cli("phase", "evaluate", path, "--calibration", clean["yaml"], "--json")
    assert_one_line_error(done, *words)


def test_too_few_strides_is_refused(clean, tmp_path):
    case = clean["case"]
    sensor, trial = case.calibration
    path = W.write(W.record(case.walker, sensor, replace(trial, n_strides=8), seed=3), tmp_path / "short.csv")
    assert_one_line_error(cli("phase", "calibrate", path, "-o", tmp_path / "out.yaml"), "strides")
    assert_one_line_error(cli("phase", "calibrate", clean["cal"], "-o", tmp_path / "out.yaml", "--strides", "5"),
                          "strides")


@pytest.mark.parametrize("sensor_change", [
    pytest.param({"angle_sign": -1.0}, id="imu_mounted_reversed"),
    pytest.param({"velocity_unit": np.pi / 180}, id="rate_in_rad_per_s"),
])
def test_calibration_that_does_not_fit_is_refused(clean, tmp_path, sensor_change):
    case = clean["case"]
    sensor, trial = case.evaluation
    path = W.write(W.record(case.walker, replace(sensor, **sensor_change), trial, seed=5), tmp_path / "other.csv")
    assert_one_line_error(cli("phase", "evaluate", path, "--calibration", clean["yaml"], "--json"), "calibration")


def test_recording_that_starts_in_heel_contact_counts_only_real_strikes(clean, tmp_path):
    case = clean["case"]
    sensor, trial = case.calibration
    frame = W.record(case.walker, replace(sensor, events="flag"), replace(trial, start_pct=12.0), seed=7)
    assert frame["heel_strike"].iloc[0] == 1
    path = W.write(frame, tmp_path / "starts_in_contact.csv")
    report = evaluate_json(path, clean["yaml"])
    assert report["strides"] == W.true_strides(frame) == frame.attrs["complete_strides"]


def test_negative_filter_window_is_a_one_line_error(clean, tmp_path):
    done = cli("phase", "calibrate", clean["cal"], "-o", tmp_path / "out.yaml", "--filter-velocity-ms", "-5")
    assert_one_line_error(done, "filter-velocity-ms")


FAIR_SCENARIOS = ("clean", "raw_220hz", "pressure_volts", "contact_flag")


def _both_methods_on(scenario: str, folder: Path) -> dict[str, float]:
    """Calibrate one walker once and evaluate its held-out trial with each method."""
    case = W.make_case(scenario, 1)
    written = W.write_case(case, folder, seed=23)
    extra = [] if case.filter_ms is None else ["--filter-velocity-ms", case.filter_ms]
    done = cli("phase", "calibrate", written.calibration, "-o", folder / "cal.yaml", *extra)
    assert done.returncode == 0, f"{scenario}: {done.stderr}"
    return {m: evaluate_json(written.evaluation, folder / "cal.yaml", "--method", m, *extra)["mean_abs_error_pct"]
            for m in ("paper", "fused")}


@pytest.fixture(scope="module")
def both_methods(tmp_path_factory):
    """Mean error of paper and fused on one walker of each fair scenario (two walkers at a time)."""
    folders = {scenario: tmp_path_factory.mktemp(scenario) for scenario in FAIR_SCENARIOS}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {s: pool.submit(_both_methods_on, s, folder) for s, folder in folders.items()}
        return {s: future.result() for s, future in futures.items()}


def test_fused_is_at_least_as_good_as_paper_on_average(both_methods):
    paper = np.mean([r["paper"] for r in both_methods.values()])
    fused = np.mean([r["fused"] for r in both_methods.values()])
    assert fused <= paper, both_methods


def test_paper_method_meets_its_published_mean_error_on_clean_walkers(both_methods, clean):
    clean_paper = evaluate_json(clean["ev"], clean["yaml"], "--method", "paper")["mean_abs_error_pct"]
    assert clean_paper <= 1.6
    assert both_methods["clean"]["paper"] <= 1.6
