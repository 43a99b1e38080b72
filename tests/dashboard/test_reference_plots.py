"""The reference the live plots show, through the panels' own code on a replayed walk: the virtual patient's band
while the loaded profile gives none, the profile's choice (by dimensionless speed) once it does, a bad value refused
with the field named and nothing changed, and the label that says which reference each plot shows."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from pvitune.dashboard.app import DashboardApp
from pvitune.dashboard.calibration import Calibration
from pvitune.dashboard.device_session import Frame
from pvitune.dashboard.live_data import GRID_PCT
from pvitune.dashboard.panels.curve_editor import CurveEditor
from pvitune.dashboard.panels.joint_plots import JointPlots
from pvitune.dashboard.panels.leg_view import LegView
from pvitune.dashboard.panels.profiles import ProfilesPanel
from pvitune.dashboard.panels.tuning import TuningControls
from pvitune.dashboard.patient_reference import shown_reference
from pvitune.dashboard.profile_keeper import ProfileKeeper
from pvitune.dashboard.replay import ReplaySession
from pvitune.dashboard.trial_compare import compare
from pvitune.dashboard.trials import SessionTrials, Trial
from pvitune.profiles import PatientReference
from pvitune.reference import ReferenceChoice, load_reference

from ..common import example_profile_copy, wait_for

FREE = PatientReference(leg_length_m=0.9, walking_speed_m_s=1.2)
"""v* 0.40: Schwartz's Free walking (v* 0.43), not the virtual patient's Slow (0.29)."""


@pytest.fixture(scope="module")
def pvic(recordings: Path) -> Path:
    """The virtual patient's PVIC trial (Slow walking) as a recording."""
    return recordings / "pvic.parquet"


@dataclass
class Replayed:
    app: DashboardApp
    keeper: ProfileKeeper

    def panel(self, kind: type):
        return next(p for p in self.app.panels if isinstance(p, kind))

    def draw(self) -> Frame:
        """One refresh as the app's refresh thread does it (that thread is asleep: refresh_hz is tiny)."""
        frame = self.app.session.poll()
        for panel in self.app.panels:
            panel.observe(frame)
            panel.refresh(frame)
            panel.refresh_scene(frame)
        return frame


@pytest.fixture()
def replayed(pvic: Path, tmp_path: Path) -> Iterator[Replayed]:
    example_profile_copy(tmp_path)  # no reference in it
    session = ReplaySession.open(pvic)
    keeper = ProfileKeeper(tmp_path, "example")
    app = DashboardApp(session, "127.0.0.1", 0, Calibration.build(session, keeper), refresh_hz=0.001)
    try:
        wait_for(lambda: session.poll().config is not None, 10, "the replay's config")
        yield Replayed(app, keeper)
    finally:
        app.close()


def reference_angle(band: str) -> np.ndarray:
    ref = load_reference(band)
    return np.interp(GRID_PCT, ref.pct, ref.ankle_deg)


def shown_in_plots(r: Replayed) -> dict[str, object]:
    r.draw()
    joint, editor, leg = r.panel(JointPlots), r.panel(CurveEditor), r.panel(LegView)
    tuning = r.panel(TuningControls)
    return {"caption": joint._caption.content, "angle_reference": np.asarray(joint._angle.handle.data[1]),
            "toe_off": editor._stance_label.text, "editor": editor._reference_label.text, "leg": leg._title.text,
            "knobs": tuning.knob_panel._preview.content, "suggestions": tuning.suggestions._card.content,
            "meta": tuning.suggestions._meta}


def test_without_a_profile_reference_the_plots_show_the_virtual_patient_s_band(replayed: Replayed):
    got = shown_in_plots(replayed)
    label = "reference: Schwartz 2008 (children), Slow (the virtual patient&#x27;s band)"
    for where in ("caption", "knobs", "suggestions"):
        assert label in str(got[where]), where
    assert np.allclose(got["angle_reference"], reference_angle("Slow"))
    assert "toe-off at 62 %" in str(got["toe_off"]) and "Schwartz 2008 (children), Slow" in str(got["editor"])
    assert "able-bodied, Schwartz 2008 (children), Slow" in str(got["leg"])
    assert got["meta"]["reference"] == {"dataset": "schwartz2008", "band": "Slow"}  # type: ignore[index]


def test_the_profile_s_reference_is_chosen_by_speed_shown_everywhere_and_a_bad_one_refused(replayed: Replayed):
    profiles = replayed.panel(ProfilesPanel)
    replayed.draw()
    typical = "v* 0.27 → Schwartz 2008 (children), Slow</b> (its v* 0.29)"  # the fields' start: 0.9 m, 0.8 m/s
    assert typical in profiles._reference_choice.content
    profiles._leg.value, profiles._walk_speed.value = FREE.leg_length_m, FREE.walking_speed_m_s  # typed
    replayed.draw()
    assert "v* 0.40 → Schwartz 2008 (children), Free</b> (its v* 0.43)" in profiles._reference_choice.content
    assert replayed.keeper.set_reference(profiles.typed_reference()).ok  # what "Use for this patient" does
    assert replayed.keeper.pending == ["patient reference"]

    got = shown_in_plots(replayed)
    label = "reference: Schwartz 2008 (children), Free (from the profile, v* 0.40)"
    for where in ("caption", "knobs", "suggestions"):
        assert label in str(got[where]), where
    assert np.allclose(got["angle_reference"], reference_angle("Free"))
    assert not np.allclose(got["angle_reference"], reference_angle("Slow"))
    assert "toe-off at 59 %" in str(got["toe_off"]) and "Free" in str(got["editor"]) and "Free" in str(got["leg"])
    assert got["meta"]["reference"] == {"dataset": "schwartz2008", "band": "Free"}  # type: ignore[index]
    assert "profile-reference" in profiles._reference_choice.content

    refused = replayed.keeper.set_reference(PatientReference(5.0, 1.2))
    assert not refused.ok and refused.fields == {"user.reference.leg_length_m": "must be <= 1.3"}
    assert replayed.keeper.active is not None and replayed.keeper.active.reference == FREE  # nothing changed

    assert replayed.keeper.save().ok
    saved = replayed.keeper.store.load("example")
    assert saved.reference == FREE

    assert replayed.keeper.set_reference(None).ok  # "Remove": back to the virtual patient's band
    assert "Slow (the virtual patient" in str(shown_in_plots(replayed)["caption"])


def test_without_a_profile_or_a_virtual_patient_the_default_is_slow_walking():
    shown = shown_reference(None, {"sim": None})
    assert shown.choice.band == "Slow" and shown.label.startswith("reference: Schwartz 2008 (children), Slow (default")


def test_a_profile_naming_a_data_set_this_computer_lacks_shows_the_shipped_one_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    from pvitune.profiles import load_profile
    from pvitune.reference import REFERENCE_PATH_ENV

    monkeypatch.delenv(REFERENCE_PATH_ENV, raising=False)
    adult = replace(load_profile(example_profile_copy(tmp_path)),
                    reference=PatientReference(leg_length_m=0.9, walking_speed_m_s=0.8, dataset="bovi2011"))
    shown = shown_reference(adult, {"sim": {"speed": "Fast"}})
    assert shown.choice == ReferenceChoice("schwartz2008", "Slow")  # by the profile's v* 0.27, not the sim's band
    assert "the profile's bovi2011 is not on this computer, v* 0.27" in shown.label
    load_reference(shown.choice.band, shown.choice.dataset)  # what the plots then load: readable here


def test_a_session_trial_started_with_the_profile_s_reference_is_analysed_and_compared_against_it(pvic: Path):
    session = ReplaySession.open(pvic)
    trials = SessionTrials(session, lambda client, rid, progress: pvic)
    try:
        free, own = (Trial(1, "PVIC, profile's reference", recording="r1", reference=FREE.choice),
                     Trial(2, "PVIC, the recording's", recording="r2"))
        for trial in (free, own):
            trials._fetch_and_analyse(trial)  # what the worker does once the device stopped the recording
        assert free.state == own.state == "ready" and free.analysis is not None and own.analysis is not None
        assert free.analysis.reference == ReferenceChoice("schwartz2008", "Free")
        assert own.analysis.reference == ReferenceChoice("schwartz2008", "Slow")  # the virtual patient's band
        assert free.analysis.metrics.angle_rmse_deg != own.analysis.metrics.angle_rmse_deg
        c = compare(free, own)
        assert c.choice == free.analysis.reference
        assert np.allclose(c.reference["ankle_deg"], reference_angle("Free"))
    finally:
        trials.close()
        session.close()


def test_with_no_profile_loaded_the_profiles_tab_draws_and_offers_no_reference_to_use(pvic: Path, tmp_path: Path):
    session = ReplaySession.open(pvic)
    keeper = ProfileKeeper(tmp_path)  # a new patient: no profile yet
    app = DashboardApp(session, "127.0.0.1", 0, Calibration.build(session, keeper), refresh_hz=0.001)
    try:
        wait_for(lambda: session.poll().config is not None, 10, "the replay's config")
        replayed = Replayed(app, keeper)
        replayed.draw()  # every panel's refresh, raising what the refresh thread would only log
        assert replayed.panel(ProfilesPanel)._reference_ops.visible is False
        assert "reference: Schwartz 2008 (children), Slow" in str(shown_in_plots(replayed)["caption"])
    finally:
        app.close()
