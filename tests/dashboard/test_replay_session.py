"""The replay without a browser: the clock (pause, speed, scrub, the end), and the session the panels see (the same
frames as live: samples, strides, the config in force; a scrub clears the picture; commands refused)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pvitune.dashboard.replay import NO_DEVICE, PREROLL_S, Player, ReplaySession
from pvitune.recording import Recording, RecordingError, read_recording, write_recording


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture(scope="module")
def recording(recordings: Path) -> Path:
    return recordings / "pvic.parquet"


def test_the_clock_plays_pauses_speeds_up_and_stops_at_the_end():
    clock = Clock()
    player = Player(np.arange(0.0, 10.0, 0.01) + 50.0, clock)  # 1000 samples over 10 s
    clock.now += 1.0
    start, end = player.due()
    assert (start, end) == (0, 101)  # t 50.00 .. 51.00
    player.pause()
    clock.now += 5.0
    assert player.due() == (101, 101)  # nothing while paused
    assert player.position() == pytest.approx(51.0)
    player.set_speed(4.0)
    player.play()
    clock.now += 1.0
    start, end = player.due()
    assert start == 101 and end == pytest.approx(501, abs=1)  # 4 s of recording in 1 s
    clock.now += 10.0
    start, end = player.due()
    assert end == 1000 and player.paused  # the end: paused there
    player.play()  # from the start again
    assert player.position() == pytest.approx(50.0)
    with pytest.raises(ValueError, match="speed must be one of"):
        player.set_speed(3.0)


def test_a_pause_freezes_at_the_newest_sample_delivered_not_at_the_clock():
    """A refresh that ran just before the pause must be the last picture: samples that fell due between it and the
    pause are never delivered (in a browser, the replay moved once more after "paused" was shown)."""
    clock = Clock()
    player = Player(np.arange(0.0, 10.0, 0.01), clock)
    clock.now += 1.0
    assert player.due() == (0, 101)  # t 0.00 .. 1.00 drawn
    clock.now += 0.3  # the next refresh has not run yet
    player.pause()
    assert player.position() == pytest.approx(1.0)
    assert player.due() == (101, 101)
    player.play()
    clock.now += 0.5
    assert player.due() == (101, 151)  # plays on from the frozen picture, nothing skipped
    player.seek(5.0)
    player.pause()  # right after a scrub, before its pre-roll is delivered: at the scrub's position
    assert player.position() == pytest.approx(5.0)


def test_a_scrub_delivers_the_window_before_the_new_position():
    clock = Clock()
    player = Player(np.arange(0.0, 60.0, 0.01), clock)
    player.seek(30.0)
    start, end = player.due()
    assert player.t[start] == pytest.approx(30.0 - PREROLL_S) and player.t[end - 1] == pytest.approx(30.0)
    player.seek(-5.0)  # clamped to the recording
    assert player.position() == 0.0
    with pytest.raises(ValueError, match="finite"):
        player.seek(float("nan"))


def test_the_panels_see_live_frames_and_a_scrub_restarts_the_picture(recording: Path):
    rec = read_recording(recording)
    session = ReplaySession.open(recording)
    try:
        frame = session.poll()
        assert frame.connected and frame.streaming and frame.device_id == rec.meta["device_id"]
        assert frame.config == rec.meta["config"] and session.draft is not None
        assert frame.status is not None and frame.status["mode"] == "pvic" and frame.status["sim"]["speed"] == "Slow"
        start = session.player.start_s
        session.player.seek(start + 20.0)
        frame = session.poll()
        t = frame.window["t"]
        assert t.min() >= start + 20.0 - PREROLL_S - 0.01 and t.max() == pytest.approx(start + 20.0, abs=0.01)
        assert len(frame.strides.strides) >= 3  # strides cut from the pre-roll, by the live code
        session.player.seek(start + 2.0)  # backwards: nothing of the later part stays
        frame = session.poll()
        assert frame.window["t"].max() == pytest.approx(start + 2.0, abs=0.01)
        session.player.pause()
        frame = session.poll()
        assert frame.streaming and frame.new_samples == []  # frozen, not "no data from the device"
        assert not session.command("set_mode", {"mode": "passive"}).ok
        assert session.command("sim", {"speed": "Free"}).message == NO_DEVICE
        delivery = session.deliver("estop", {})
        assert delivery is not None and delivery.wait(2.0) and delivery.reply is not None
        assert delivery.reply.message == NO_DEVICE
    finally:
        session.close()


def test_a_config_change_in_the_recording_is_followed(recording: Path, tmp_path: Path):
    rec = read_recording(recording)
    rec.data = rec.data.copy()  # Arrow-backed columns are read-only
    half = len(rec.data) // 2
    rec.data.loc[half:, "config_version"] = 3
    second = {**rec.meta["config"], "body_mass_kg": 80.0}
    rec.meta["configs"] = [{"version": 2, "t": None, "config": rec.meta["config"]},
                           {"version": 3, "t": float(rec.data["t"].iloc[half]), "config": second}]
    path = write_recording(tmp_path / "two-configs.parquet", rec)
    session = ReplaySession.open(path)
    try:
        assert session.poll().config_version == 2
        session.player.seek(float(rec.data["t"].iloc[half + 10]))
        frame = session.poll()
        assert frame.config_version == 3 and frame.config is not None and frame.config["body_mass_kg"] == 80.0
        assert session.versions.get(2) is not None and session.versions.get(3) is not None
    finally:
        session.close()


def test_what_cannot_be_replayed_is_named(tmp_path: Path):
    with pytest.raises(RecordingError, match="no such file"):
        ReplaySession.open(tmp_path / "missing.parquet")
    path = write_recording(tmp_path / "other.csv", Recording(pd.DataFrame({"t": [0.0, 1.0], "x": [1, 2]})))
    with pytest.raises(RecordingError, match="missing columns 'seq', 'stride', 'ankle_angle_deg'"):
        ReplaySession.open(path)
    backwards = Recording(pd.DataFrame({"t": [1.0, 0.0], "seq": [0, 1], "stride": [0, 0],
                                        "ankle_angle_deg": [0.0, 0.0]}))
    with pytest.raises(RecordingError, match="non-decreasing"):
        ReplaySession.open(write_recording(tmp_path / "backwards.parquet", backwards))
