"""The Session tab's logic without a browser: the prefilled name, the comparison of two trials (metric changes and
what was changed on the prosthesis), and what a viewer and a replay may do with the tab."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from pvitune.analysis import analyse
from pvitune.analysis.report import ROWS
from pvitune.dashboard.access import Access
from pvitune.dashboard.app import DashboardApp
from pvitune.dashboard.panels.session import VIEWER_LINE, SessionPanel, comparison_html, trial_card
from pvitune.dashboard.replay import NO_DEVICE, ReplaySession
from pvitune.dashboard.trial_compare import compare, config_changes
from pvitune.dashboard.trials import SessionTrials, Trial, name_problem, trial_name
from pvitune.recording import read_recording

from ..common import wait_for


def _trial(path: Path, number: int, name: str) -> Trial:
    rec = read_recording(path)
    return Trial(number, name, state="ready", path=path, analysis=analyse(rec, name), meta=rec.meta)


def test_the_prefilled_name_says_mode_version_and_speed():
    status = {"mode": "pvic", "sim": {"speed": "Slow", "intent": 0.3}}
    assert trial_name(status, 7) == "PVIC v7, Slow"
    assert trial_name({**status, "mode": "hvc"}, 8) == "PVI-HVC v8, Slow, intent 0.3"
    assert trial_name({"mode": "passive", "sim": None}, 2) == "Passive v2"  # a real device: no speed known
    assert trial_name(None, None) == "?"


def test_a_trial_name_follows_the_devices_rule():
    assert name_problem("PVIC v7, 1.0 m/s") is None
    assert name_problem("   ") == "Give the trial a name."
    assert "at most 120" in (name_problem("x" * 121) or "")
    assert "at most 120" in (name_problem("tab\there") or "")


def test_two_trials_compared_metric_by_metric_with_the_changes(recordings: Path):
    passive = _trial(recordings / "passive.parquet", 1, "passive")
    pvic = _trial(recordings / "pvic.parquet", 2, "pvic")
    c = compare(passive, pvic)
    assert [m.label.lower() for m in c.metrics] == [label.lower() for _, label, _ in ROWS]
    a, b = passive.analysis.metrics, pvic.analysis.metrics  # type: ignore[union-attr]
    change = {m.label: m.change for m in c.metrics}
    assert float(change["Peak plantarflexion (deg)"]) == pytest.approx(
        b.peak_plantarflexion_deg - a.peak_plantarflexion_deg, abs=0.006)
    assert change["Strides"] == (f"{b.strides - a.strides:+d}" if b.strides != a.strides else "0")
    unknown = copy.deepcopy(passive)
    unknown.analysis.metrics.gait_error_mean_pct = float("nan")  # type: ignore[union-attr]  # no gait % estimate
    assert {m.label: m.change for m in compare(unknown, pvic).metrics}["Gait % error, mean (%)"] == "-"
    assert any(line.startswith("Mode: passive") and "PVIC" in line for line in c.changes)
    ankle_a, ankle_b = c.ensembles["ankle_deg"]
    assert np.allclose(ankle_b.mean, np.nanmean(pvic.analysis.curves["ankle_deg"], axis=0))  # type: ignore[union-attr]
    assert np.all(ankle_a.sd[np.isfinite(ankle_a.sd)] >= 0)
    assert c.reference["ankle_deg"].shape == ankle_a.mean.shape
    html = comparison_html(c)
    assert "Mode: passive" in html and "against" in html


def test_a_changed_curve_is_named_and_sized(recordings: Path):
    first = _trial(recordings / "pvic.parquet", 1, "pvic")
    second = copy.deepcopy(first)
    second.number = 2
    config = second.meta["config"]
    config["impedance"]["stiffness"]["value"] = [1.2 * v for v in config["impedance"]["stiffness"]["value"]]
    lines = config_changes(first, second)
    assert len(lines) == 1 and lines[0].startswith("Stiffness curve: changed between 0 % and")
    assert "+20 %" in lines[0]
    assert config_changes(first, first) == []
    same = compare(first, first)
    assert "Nothing was changed" in comparison_html(same)
    assert all(m.change in ("0", "0.00", "0.000", "-") for m in same.metrics)


def test_a_trial_card_shows_its_state_and_results(recordings: Path):
    ready = _trial(recordings / "pvic.parquet", 3, "PVIC v7, Slow")
    html = trial_card(ready)
    assert "data-state='ready'" in html and f"data-strides='{ready.analysis.metrics.strides}'" in html  # type: ignore[union-attr]
    assert "Peak push-off torque" in html and "3. PVIC v7, Slow" in html
    copying = Trial(4, "next", state="fetching", progress=0.42, samples=1320)
    assert "42 % of 1320 samples copied" in trial_card(copying)
    failed = Trial(5, "bad", state="failed", error="Could not copy the recording from the prosthesis: gone.")
    assert "Could not copy" in trial_card(failed)


def test_a_replay_refuses_to_record_and_a_viewer_cannot_start(recordings: Path):
    """On a replay the device's refusal comes back ("replay: no device"); a viewer's buttons are disabled and a
    start from it is refused before anything is sent."""
    session = ReplaySession.open(recordings / "pvic.parquet")
    trials = SessionTrials(session, lambda client, rid, progress: Path("never"))
    assert trials.start("A walk").ok
    wait_for(lambda: trials.message is not None, 5, "the refusal")
    assert trials.message is not None and NO_DEVICE in trials.message.message
    assert trials.snapshot() == []  # nothing half-started
    assert not trials.stop().ok  # nothing to stop
    app = DashboardApp(session, "127.0.0.1", 0, access=Access("ann", "viewer"), trials=trials)
    try:
        panel = next(p for p in app.panels if isinstance(p, SessionPanel))
        assert panel._start.disabled and panel._name.disabled
        refused = panel.start()
        assert not refused.ok and refused.message == VIEWER_LINE
        assert trials.snapshot() == []
    finally:
        app.close()


def test_a_name_being_typed_is_never_written_over_by_the_prefill(recordings: Path):
    """The refresh may see the field's new value before viser has run its update callback: what is in the field
    then is the clinician's, even if the mode or version changes at that moment."""
    session = ReplaySession.open(recordings / "pvic.parquet")
    trials = SessionTrials(session, lambda client, rid, progress: Path("never"))
    app = DashboardApp(session, "127.0.0.1", 0, trials=trials, refresh_hz=0.001)
    try:
        panel = next(p for p in app.panels if isinstance(p, SessionPanel))
        frame = wait_for(lambda: (f := session.poll()).status and f, 10, "the replay's status")
        panel._prefill(frame, [], recording=False)
        prefilled = panel._name.value
        assert prefilled == trial_name(frame.status, frame.config_version)
        panel._name.value = "Base"  # a keystroke's update, its callback not yet run
        moved = {**frame.status, "mode": "hvc" if frame.status.get("mode") != "hvc" else "pvic"}
        panel._prefill(type(frame)(**{**frame.__dict__, "status": moved}), [], recording=False)
        assert panel._name.value == "Base"
        panel._prefill(frame, [], recording=False)
        assert panel._name.value == "Base", "once typed, the name stays the clinician's until a trial starts"
    finally:
        app.close()
