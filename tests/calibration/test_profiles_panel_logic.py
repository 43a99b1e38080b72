"""Profiles from the dashboard: create, save, apply to a real sim device in one push, history, duplicate, listing,
and two dashboards saving the same profile at once (a conflict, never a lost write)."""

from __future__ import annotations

import threading
from dataclasses import replace

import pytest

from pvitune.dashboard.profile_keeper import ProfileKeeper
from pvitune.profiles import CocontractionSteps, load_profile

from ..common import Dashboard, FirstReplyLost, wait_for


def test_create_apply_and_history(dashboard: Dashboard):
    keeper, client = dashboard.keeper, dashboard.client
    created = keeper.create("alice", "Alice A.", 64.0)
    assert created.ok and keeper.active.user.id == "alice" and keeper.store.exists("alice")
    before = client.config()
    outcome = keeper.apply_to_device(client)
    assert outcome.ok, outcome.message
    after = client.config()
    assert after["version"] == before["version"] + 1 and after["config"]["body_mass_kg"] == 64.0
    assert f"v{after['version']}" in outcome.message
    entry = keeper.store.load("alice").history[-1]
    assert (entry.event, entry.config_version, entry.device_id) == ("push", after["version"], "cal-test")
    assert "user.body_mass_kg" in entry.changed
    wait_for(lambda: keeper.device_differences(client.last_config["config"]) == [], 5, "the device to match")

    again = keeper.apply_to_device(client)  # the device already runs it: still a push, nothing changed
    assert again.ok and "already ran" in again.message
    assert keeper.active.history[-1].changed == () and len(keeper.active.history) == 2


def test_a_refused_apply_shows_the_field_and_records_nothing(dashboard: Dashboard, calibrated_profile):
    keeper, client = dashboard.keeper, dashboard.client
    assert keeper.create("no-phase", "No Phase Yet", 80.0).ok
    phase = load_profile(calibrated_profile).config.phase.to_dict()
    assert client.set_config({"phase": phase})["ok"] and client.set_mode("pvic")["ok"]
    try:  # the device runs PVIC: a profile without a phase calibration would leave it without one
        wait_for(lambda: client.last_config["config"]["phase"] is not None, 5, "the phase config")
        outcome = keeper.apply_to_device(client)
        assert not outcome.ok and "refused" in outcome.message and "phase" in outcome.fields
        assert keeper.store.load("no-phase").history == () and not keeper.pending
    finally:
        assert client.set_mode("passive")["ok"]


def test_steps_edited_are_saved_with_the_profile_and_duplicated(dashboard: Dashboard, profiles_dir):
    keeper = ProfileKeeper(profiles_dir)
    assert keeper.create("bob", "Bob B.", 90.0).ok
    bad = keeper.set_steps(replace(keeper.steps, phase=replace(keeper.steps.phase, strides_min=15, strides_max=12)))
    assert not bad.ok and "calibration_steps.phase.strides_max" in bad.fields and not keeper.pending
    assert keeper.set_steps(replace(keeper.steps, cocontraction=CocontractionSteps(walk_s=20.0))).ok
    assert keeper.pending == ["calibration steps"]
    assert keeper.save().ok and not keeper.pending
    assert keeper.store.load("bob").steps.cocontraction.walk_s == 20.0
    dup = keeper.duplicate("bob-left")
    assert dup.ok and keeper.active.user.id == "bob-left" and keeper.active.steps.cocontraction.walk_s == 20.0
    (profiles_dir / "broken.yaml").write_text("schema: pvitune/profile/v1\nuser: [\n", encoding="utf-8")
    listed = {item.id: item for item in keeper.listing()}
    assert {"bob", "bob-left", "broken"} <= set(listed) and "YAML syntax" in listed["broken"].problem
    assert not keeper.load("broken").ok and keeper.active.user.id == "bob-left"


def test_two_dashboards_saving_at_once_get_a_conflict_not_a_lost_write(profiles_dir):
    assert ProfileKeeper(profiles_dir).create("shared", "Shared Patient", 70.0).ok
    a, b = ProfileKeeper(profiles_dir, "shared"), ProfileKeeper(profiles_dir, "shared")
    pushes = {"a": (a, {"limits": {"torque_nm": 60.0}}, 7), "b": (b, {"passive": {"stiffness": 0.1}}, 8)}
    start = threading.Barrier(2)
    results = {}

    def record(name):  # each dashboard records an accepted push (a history entry) and saves, at the same moment
        keeper, partial, version = pushes[name]
        start.wait()
        results[name] = keeper.record_push(partial, "cal-test", version, f"push from {name}")

    threads = [threading.Thread(target=record, args=(name,)) for name in pushes]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    winner = next(n for n, r in results.items() if r.ok)
    loser = "b" if winner == "a" else "a"
    assert results[loser].conflict and not results[loser].ok, results
    disk = a.store.load("shared")
    assert [h.note for h in disk.history] == [f"push from {winner}"]  # the winner's write, whole
    assert pushes[loser][0].pending and pushes[loser][0].conflict  # the loser's is kept, not lost

    merged = pushes[loser][0].reload_and_reapply()
    assert merged.ok, merged.message
    disk = a.store.load("shared")
    assert [h.note for h in disk.history] == [f"push from {winner}", f"push from {loser}"]
    assert (disk.config.limits.torque_nm, disk.config.passive.stiffness) == (60.0, 0.1)
    assert disk.revision == 3


@pytest.mark.parametrize("user_id, problem", [("Bad Id", "user id"), ("ok-id", "body_mass_kg")])
def test_create_refuses_bad_input_naming_the_field(profiles_dir, user_id, problem):
    outcome = ProfileKeeper(profiles_dir).create(user_id, "Name", 10.0 if user_id == "ok-id" else 70.0)
    assert not outcome.ok and problem in outcome.message + " ".join(outcome.fields)


def test_an_apply_whose_reply_is_lost_is_applied_once_and_confirmed(dashboard: Dashboard):
    keeper, client = dashboard.keeper, dashboard.client
    assert keeper.create("carol", "Carol C.", 71.0).ok
    before = client.config()["version"]
    lossy = FirstReplyLost(client)
    outcome = keeper.apply_to_device(lossy)
    assert outcome.ok, outcome.message
    assert [rid for _, rid in lossy.sent] == [lossy.sent[0][1]] * 2 and lossy.sent[0][1], "re-sent with one id"
    assert client.config()["version"] == before + 1, "applied once, not twice"
    assert keeper.store.load("carol").history[-1].config_version == before + 1
