"""The `pvitune phase` CLI contract, run as a real process on recordings written here with pandas."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml


def pvitune(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pvitune", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


@pytest.fixture
def recordings(tmp_path, walk):
    cal = tmp_path / "cal.csv"
    walk(16, seed=11).frame().to_csv(cal, index=False)
    ev = tmp_path / "eval.parquet"
    walk(25, seed=12, stride_s=1.2, noise_deg=0.5).frame().to_parquet(ev)
    return cal, ev


def test_calibrate_then_evaluate_both_methods(tmp_path, recordings):
    cal, ev = recordings
    out = tmp_path / "cal.yaml"
    r = pvitune("phase", "calibrate", cal, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "15 strides" in r.stdout
    body = yaml.safe_load(out.read_text())
    assert {"x0_deg", "y0_dps", "k_s", "map"} <= set(body["phase"])
    assert body["phase"]["info"]["quality"]["cv_mean_error_pct"] < 2.0
    results = {}
    for method in ("paper", "fused"):
        r = pvitune("phase", "evaluate", ev, "--calibration", out, "--json", "--method", method)
        assert r.returncode == 0, r.stderr
        results[method] = json.loads(r.stdout)
    for res in results.values():
        assert res["strides"] == 24 and len(res["per_stride"]) == 24
        assert 0 < res["mean_abs_error_pct"] <= res["max_abs_error_pct"] <= 50
    assert results["paper"]["mean_abs_error_pct"] < 2.0
    assert results["fused"]["mean_abs_error_pct"] < results["paper"]["mean_abs_error_pct"]
    assert results["fused"]["max_abs_error_pct"] < results["paper"]["max_abs_error_pct"]


def test_strides_option_and_heel_pressure_column(tmp_path, walk):
    w = walk(30, seed=5)
    df = w.frame().drop(columns="heel_strike")
    # a heel sensor in its own units (0..600), loaded for the first 35 % of each stride
    pct = np.concatenate([np.linspace(0, 1, b - a, endpoint=False) for a, b in zip(w.strikes[:-1], w.strikes[1:])]
                         + [np.linspace(0, 1, len(w.t) - w.strikes[-1], endpoint=False)])
    df["heel_pressure"] = np.where(pct < 0.35, 600.0, 20.0)
    rec = tmp_path / "rec.csv"
    df.to_csv(rec, index=False)
    r = pvitune("phase", "calibrate", rec, "-o", tmp_path / "c.yaml", "--strides", "12",
                "--filter-velocity-ms", "30")
    assert r.returncode == 0, r.stderr
    assert "from 12 strides" in r.stdout


@pytest.mark.parametrize("mutate, message", [
    (lambda df: df.drop(columns="tibia_velocity_dps"), "missing column 'tibia_velocity_dps'"),
    (lambda df: df.drop(columns="heel_strike"), "missing column 'heel_strike'"),
    (lambda df: df.assign(tibia_angle_deg=df.tibia_angle_deg.where(df.index != 100, np.nan)),
     "non-finite value in column 'tibia_angle_deg' at row 101"),
    (lambda df: df.iloc[:1500], "too few strides"),
])
def test_bad_recordings_exit_non_zero_with_one_line(tmp_path, walk, mutate, message):
    rec = tmp_path / "bad.csv"
    mutate(walk(14, seed=1).frame()).to_csv(rec, index=False)
    r = pvitune("phase", "calibrate", rec, "-o", tmp_path / "c.yaml")
    assert r.returncode != 0
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_calibration_that_does_not_fit(tmp_path, recordings):
    cal, _ = recordings
    out = tmp_path / "cal.yaml"
    assert pvitune("phase", "calibrate", cal, "-o", out).returncode == 0
    body = yaml.safe_load(out.read_text())
    body["phase"]["x0_deg"] = 60.0  # centre far outside the portrait: phi no longer winds around it
    out.write_text(yaml.safe_dump(body))
    r = pvitune("phase", "evaluate", cal, "--calibration", out)
    assert r.returncode != 0 and "does not fit" in r.stderr
    body["phase"]["k_s"] = -1
    out.write_text(yaml.safe_dump(body))
    r = pvitune("phase", "evaluate", cal, "--calibration", out)
    assert r.returncode != 0 and "phase.k_s: must be > 0" in r.stderr
