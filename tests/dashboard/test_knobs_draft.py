"""The knobs over the curve draft: read back from the device's curves, a move is an undoable draft edit with the
knob values as its description, refusals change nothing, point edits lock the knobs, the base follows the device."""

from __future__ import annotations

from pathlib import Path

import pytest

from pvitune.control.config import config_from_dict, merge
from pvitune.dashboard.curve_draft import CurveDraft, curves_from_impedance
from pvitune.dashboard.knob_draft import PAPER, KnobDraft
from pvitune.defaults import default_config_dict
from pvitune.profiles.store import load_profile
from pvitune.profiles.update import config_dict
from pvitune.tuning.knobs import KnobSettings, apply_knobs

from ..common import example_profile_copy


@pytest.fixture()
def paper() -> dict:
    return config_from_dict(default_config_dict()).to_dict()


def knob_config(paper: dict, **knobs: float) -> dict:
    return apply_knobs(paper, KnobSettings(**knobs)).to_dict()


def test_the_device_s_knob_settings_are_read_back_against_the_paper_s_curves(paper):
    k = KnobDraft(CurveDraft(knob_config(paper, push_off_strength_pct=115.0, toe_clearance_deg=2.0), 4))
    assert k.base_origin.startswith(PAPER)
    assert k.device_settings.changed() == {"push_off_strength_pct": 115.0, "toe_clearance_deg": 2.0}
    assert k.settings == k.device_settings and not k.pending and not k.point_edits


def test_a_knob_move_is_a_draft_edit_of_the_knob_image_one_undo_step_per_gesture(paper):
    draft = CurveDraft(paper, 3)
    k = KnobDraft(draft)
    for value in (101.0, 105.0, 110.0, 115.0):  # one slider drag sends every value
        assert k.set("push_off_strength_pct", value) is None
    assert k.pending and k.change() == "push-off +15 %"
    expected = curves_from_impedance(knob_config(paper, push_off_strength_pct=115.0)["impedance"])
    for name, (pct, value) in expected.items():  # the config's 7 significant digits apart
        assert draft.curves[name][0] == pytest.approx(pct) and draft.curves[name][1] == pytest.approx(value, rel=1e-6)
    assert draft.changed_curves() == ("stiffness",) and draft.base_version == 3
    draft.undo()
    k.sync()
    assert not draft.dirty and not k.pending and k.settings.push_off_strength_pct == 100.0
    draft.redo()
    k.sync()
    assert k.pending and k.settings.push_off_strength_pct == 115.0


def test_a_knob_asks_the_chart_to_show_the_curve_it_changes(paper):
    draft = CurveDraft(paper, 1)
    k = KnobDraft(draft)
    k.set("toe_clearance_deg", 2.0)
    assert draft.focus is not None and draft.focus[1] == "theta_eq"
    first = draft.focus[0]
    k.set("swing_damping_pct", 150.0)
    assert draft.focus == (first + 1, "damping")
    k.set("push_off_timing_pct", 1.0)  # moves knots of every curve: the chart stays where it is
    assert draft.focus == (first + 1, "damping")


def test_moving_a_knob_back_to_what_the_device_runs_leaves_no_edit(paper):
    draft = CurveDraft(knob_config(paper, heel_stiffness_pct=80.0), 2)
    k = KnobDraft(draft)
    k.set("heel_stiffness_pct", 90.0)
    k.set("heel_stiffness_pct", 80.0)
    assert not draft.dirty and not k.pending and draft.changes() == []


def test_a_refused_knob_names_itself_and_changes_nothing(paper):
    draft = CurveDraft(paper, 1)
    k = KnobDraft(draft)
    revision = draft.revision
    problem = k.set("hvc_gain", 1.5)  # the paper's defaults have no EMG calibration
    assert problem is not None and problem.startswith("HVC gain:") and "EMG calibration" in problem
    problem = k.set("push_off_strength_pct", 400.0)
    assert problem is not None and problem.startswith("Push-off strength:") and "[50, 150]" in problem
    assert draft.revision == revision and k.settings == KnobSettings() and not k.pending


def test_point_edits_lock_the_knobs_until_reverted(paper):
    draft = CurveDraft(paper, 1)
    k = KnobDraft(draft)
    k.set("push_off_strength_pct", 110.0)
    draft.set_knot("damping", 3, value=0.004)  # a point edited by hand on top
    k.sync()
    assert k.point_edits and not k.pending and k.settings == k.device_settings
    assert "point edits" in (k.set("toe_clearance_deg", 1.0) or "")
    draft.revert()
    k.sync()
    assert not k.point_edits and k.set("toe_clearance_deg", 1.0) is None and k.change() == "toe clearance +1.0 deg"


def test_an_acknowledged_knob_push_is_read_back_and_points_pushed_become_the_new_base(paper):
    draft = CurveDraft(paper, 1)
    k = KnobDraft(draft)
    k.set("push_off_timing_pct", 2.0)
    draft.pushed(2, draft.merged_config())
    k.sync()
    assert k.device_settings.push_off_timing_pct == 2.0 and not k.pending and k.base_origin.startswith(PAPER)
    pointed = merge(draft.device_config, {})
    pointed["impedance"]["theta_eq"]["value"][4] += 1.0  # someone pushed a point edit
    draft.device_changed(pointed, 3)
    k.sync()
    assert k.base_origin == "the curves of config v3" and k.device_settings == KnobSettings()
    assert k.set("push_off_strength_pct", 120.0) is None and k.change() == "push-off +20 %"


def test_the_hvc_gain_scales_the_emg_calibration_and_is_pushed_with_the_curves(tmp_path: Path):
    config = config_dict(load_profile(example_profile_copy(tmp_path)))
    k = KnobDraft(CurveDraft(config, 1))
    assert k.emg_partial() == {}
    assert k.set("hvc_gain", 1.25) is None and k.pending and k.change() == "HVC gain x1.25"
    emg = k.emg_partial()["emg"]
    assert emg["mva_gas"] == pytest.approx(config["emg"]["mva_gas"] / 1.25)
    assert emg["mva_ta"] == pytest.approx(config["emg"]["mva_ta"] / 1.25)
    k.revert()
    assert not k.pending and k.emg_partial() == {}


def test_the_hvc_gain_is_on_the_undo_list_like_the_curve_knobs(tmp_path: Path):
    config = config_dict(load_profile(example_profile_copy(tmp_path)))
    draft = CurveDraft(config, 1)
    k = KnobDraft(draft)
    for gain in (1.1, 1.2, 1.25):  # one slider gesture: one undo step
        assert k.set("hvc_gain", gain) is None
    assert k.set("push_off_strength_pct", 110.0) is None
    assert k.change() == "push-off +10 %, HVC gain x1.25"

    def step(op) -> str:
        op()
        k.sync()
        return k.change() if k.pending else "no change"

    assert step(draft.undo) == "HVC gain x1.25"
    assert step(draft.undo) == "no change" and k.emg_partial() == {} and not draft.can_undo
    assert step(draft.redo) == "HVC gain x1.25" and k.emg_partial()["emg"]["mva_gas"] == pytest.approx(
        config["emg"]["mva_gas"] / 1.25)
    assert step(draft.redo) == "push-off +10 %, HVC gain x1.25"
    assert step(k.revert) == "no change"  # curves and gain, one undo step
    assert step(draft.undo) == "push-off +10 %, HVC gain x1.25"


def test_undo_after_an_hvc_gain_push_offers_the_gain_before_it(tmp_path: Path):
    config = config_dict(load_profile(example_profile_copy(tmp_path)))
    draft = CurveDraft(config, 1)
    k = KnobDraft(draft)
    k.set("hvc_gain", 1.2)
    draft.pushed(2, merge(draft.device_config, k.emg_partial()))
    k.sync()
    assert not k.pending and k.device_settings.hvc_gain == pytest.approx(1.2)
    draft.undo()
    k.sync()
    assert k.pending and k.settings.hvc_gain == 1.0  # undo offers the gain before the push, as for a curve
    assert k.emg_partial()["emg"]["mva_gas"] == pytest.approx(config["emg"]["mva_gas"])
    k.revert()
    assert not k.pending


def test_a_colleague_s_gain_change_is_followed_by_the_steps_that_held_the_device_s_gain(tmp_path: Path):
    config = config_dict(load_profile(example_profile_copy(tmp_path)))
    draft = CurveDraft(config, 1)
    k = KnobDraft(draft)
    k.set("push_off_strength_pct", 110.0)  # our curve change, the gain left as the device runs it
    colleague = merge(config, {"emg": {"mva_gas": config["emg"]["mva_gas"] / 1.5,
                                       "mva_ta": config["emg"]["mva_ta"] / 1.5}})
    draft.device_changed(colleague, 2)  # someone else pushed a gain
    k.sync()
    assert k.device_settings.hvc_gain == pytest.approx(1.5) and k.change() == "push-off +10 %"
    draft.undo()
    k.sync()
    assert not k.pending and k.settings.hvc_gain == pytest.approx(1.5)  # undo never reverts their change
