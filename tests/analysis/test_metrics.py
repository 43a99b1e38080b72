"""Analysis on recordings with known answers, written without the project's writer (plain pandas CSV)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pvitune.analysis import analyse, segment
from pvitune.analysis.metrics import TrialMetrics
from pvitune.cli import main
from pvitune.recording import Recording, RecordingError, read_recording
from pvitune.reference import load_reference

RATE = 200.0
MASS = 70.0


def reference_walk(strides: int = 12, period: float = 1.25, ankle_offset: float = 0.0, gait_shift: float = 0.0,
                   jitter: float = 0.0) -> pd.DataFrame:
    """A recording whose ankle, torque and power follow the Slow reference exactly (plus an optional ankle
    offset), with heel-strike flags at stride starts and an estimated gait % shifted by `gait_shift`.
    1.25 s strides at 200 Hz put a sample on every 2 % knot of the reference."""
    ref = load_reference("Slow")
    rng = np.random.default_rng(0)
    periods = period * (1.0 + jitter * rng.standard_normal(strides))
    rows = []
    t0 = 0.0
    for p in periods:
        n = int(round(p * RATE))
        pct = 100.0 * np.arange(n) / n
        rows.append(pd.DataFrame({
            "t": t0 + pct / 100.0 * p,
            "heel_strike": (np.arange(n) == 0).astype(int),
            "gait_pct": np.mod(pct + gait_shift, 100.0),
            "ankle_angle_deg": np.interp(pct, ref.pct, ref.ankle_deg) + ankle_offset,
            "torque_nm": np.interp(pct, ref.pct, ref.torque_nm_per_kg) * MASS,
            "power_w": np.interp(pct, ref.pct, ref.power_w_per_kg) * MASS,
            "u": np.zeros(n),
        }))
        t0 += p
    tail = rows[0].iloc[:1].copy()  # the closing heel strike
    tail["t"] = t0
    return pd.concat(rows + [tail], ignore_index=True)


def test_an_ankle_that_follows_the_reference_exactly_has_zero_error():
    a = analyse(Recording(reference_walk(), {"body_mass_kg": MASS}), "exact")
    m = a.metrics
    ref = load_reference("Slow")
    assert m.strides == 12
    assert m.gait_error_mean_pct == pytest.approx(0.0, abs=1e-9)
    assert m.gait_error_max_pct == pytest.approx(0.0, abs=1e-9)
    # (the reference's 100 % row differs from its 0 % row by 0.03 deg: the only residual)
    assert m.angle_rmse_deg == pytest.approx(0.0, abs=0.005)
    assert m.torque_rmse_nm_per_kg == pytest.approx(0.0, abs=0.001)
    assert m.peak_plantarflexion_deg == pytest.approx(-ref.ankle_deg.min(), abs=1e-6)
    assert m.peak_torque_nm_per_kg == pytest.approx(-ref.torque_nm_per_kg.min(), abs=1e-6)
    assert m.peak_power_w_per_kg == pytest.approx(ref.power_w_per_kg.max(), abs=1e-6)
    assert a.curves["ankle_deg"].shape == (12, 101)


def test_known_offsets_give_known_errors():
    m = analyse(Recording(reference_walk(ankle_offset=2.0, gait_shift=3.0), {"body_mass_kg": MASS})).metrics
    assert m.angle_rmse_deg == pytest.approx(2.0, abs=0.005)
    assert m.gait_error_mean_pct == pytest.approx(3.0, abs=1e-6)
    assert m.gait_error_max_pct == pytest.approx(3.0, abs=1e-6)
    # circular: an estimate 97 % ahead is 3 % behind
    m2 = analyse(Recording(reference_walk(gait_shift=97.0), {"body_mass_kg": MASS})).metrics
    assert m2.gait_error_max_pct == pytest.approx(3.0, abs=1e-6)


def test_torque_is_normalised_by_the_body_mass():
    data = reference_walk()
    m = analyse(Recording(data, {}), body_mass_kg=2 * MASS).metrics
    ref = load_reference("Slow")
    assert m.peak_torque_nm_per_kg == pytest.approx(-ref.torque_nm_per_kg.min() / 2, abs=0.01)
    with pytest.raises(RecordingError, match="--mass"):
        analyse(Recording(data, {}))
    with pytest.raises(RecordingError, match="body mass"):
        analyse(Recording(data, {}), body_mass_kg=3.0)


def test_strides_from_heel_pressure_when_there_is_no_heel_strike_column():
    data = reference_walk(strides=8)
    pct = 100.0 * (data.t - data.t.where(data.heel_strike == 1).ffill()) / 1.25
    data["heel_pressure"] = np.where(pct < 35.0, 0.9, 0.0)
    data = data.drop(columns="heel_strike")
    s = segment(data)
    # the recording starts on a loaded heel: that first sample is not a heel strike, so the first stride is partial
    assert len(s) == 7 and s.starts[0] == 250
    assert np.allclose(np.diff(data.t.to_numpy()[s.starts]), 1.25, atol=0.01)


def test_irregular_strides_are_left_out():
    data = reference_walk(strides=10)
    later = data.t > 6.0
    data.loc[later, "t"] += 3.0  # a 3 s pause inside one stride
    s = segment(data)
    assert len(s) == 9 and s.excluded == 1


def test_bad_recordings_are_named_problems():
    with pytest.raises(RecordingError, match="heel_strike"):
        segment(pd.DataFrame({"t": [0.0, 0.1]}))
    with pytest.raises(RecordingError, match="increasing"):
        segment(pd.DataFrame({"t": [0.0, 0.2, 0.1], "heel_strike": [1, 0, 1]}))
    with pytest.raises(RecordingError, match="missing column 'ankle_angle_deg'"):
        analyse(Recording(reference_walk().drop(columns="ankle_angle_deg"), {"body_mass_kg": MASS}))


def test_no_gait_estimate_gives_null_errors():
    data = reference_walk().drop(columns="gait_pct")
    d = analyse(Recording(data, {"body_mass_kg": MASS})).metrics.to_dict()
    assert d["gait_error_mean_pct"] is None and d["gait_error_max_pct"] is None
    assert set(d) == set(TrialMetrics.__dataclass_fields__)
    json.dumps(d)


def test_analyze_cli_on_a_plain_csv(tmp_path, capsys):
    path = tmp_path / "walk.csv"
    reference_walk(ankle_offset=1.0).to_csv(path, index=False)
    assert read_recording(path).meta == {}
    assert main(["analyze", str(path), "--json"]) == 2
    assert "--mass" in capsys.readouterr().err
    assert main(["analyze", str(path), "--json", "--mass", str(MASS)]) == 0
    out = json.loads(capsys.readouterr().out)
    (trial,) = out["trials"]
    assert trial["name"] == "walk" and trial["strides"] == 12
    assert trial["angle_rmse_deg"] == pytest.approx(1.0, abs=0.005)
    assert main(["analyze", str(path), "--mass", str(MASS)]) == 0
    assert "ankle angle RMSE" in capsys.readouterr().out
    assert main(["analyze", str(tmp_path / "missing.csv"), "--mass", "70"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_fig5_png_and_html(tmp_path):
    from pvitune.analysis.plot import save_fig5
    from pvitune.reference import CITATION

    a = analyse(Recording(reference_walk(ankle_offset=1.0, jitter=0.02), {"body_mass_kg": MASS, "trial": "pvic"}))
    png = save_fig5([a], tmp_path / "fig.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = save_fig5([a], tmp_path / "fig.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "<svg" in html and "Schwartz" in html
    assert CITATION.split(",")[0] in html
    with pytest.raises(ValueError, match=".png or .html"):
        save_fig5([a], tmp_path / "fig.pdf")
