"""A Session-tab trial over a Wi-Fi-like link (tests/linkemu.py) to a real device process: a 3 s stall in the middle
of the trial loses nothing of it. The device records every tick; the dashboard's `SessionTrials` copies the file over
the same link once the trial is stopped, with the Session tab's fetcher (`pvitune fetch`'s copy); analyses it."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pvitune.dashboard.device_session import DeviceSession
from pvitune.dashboard.trials import SessionTrials, copy_into
from pvitune.link import DeviceClient
from pvitune.recording import read_recording

from ..common import Device, wait_for
from ..linkemu import LinkEmulator

STALL_S = 3.0


def test_a_trial_keeps_every_sample_through_a_stall(device: Device, tmp_path: Path):
    port = int(device.endpoint.rsplit(":", 1)[1])
    with LinkEmulator(("127.0.0.1", port)) as link:
        session = DeviceSession(DeviceClient([f"tcp/{link.endpoint}"], device.device_id, wait=15.0))
        trials = SessionTrials(session, copy_into(tmp_path))
        try:
            wait_for(lambda: session.client.connected, 40, "the device (started by the fixture) to answer")
            assert trials.start("Walk through a stall").ok
            wait_for(lambda: trials.snapshot()[0].state == "recording", 15, "the recording to start")
            time.sleep(1.0)
            link.stall(STALL_S)
            wait_for(lambda: not session.poll().streaming, 5, "the dashboard to see the stall")
            time.sleep(STALL_S + 1.0)
            wait_for(lambda: session.poll().streaming, 10, "the link back")
            assert trials.stop().ok
            wait_for(lambda: trials.snapshot()[0].state in ("ready", "failed"), 60, "the trial's results")
            trial = trials.snapshot()[0]
            assert trial.state == "ready", trial.error
            assert trial.path is not None and trial.path.parent == tmp_path
            seq = read_recording(trial.path, ["seq"]).column("seq")
            assert seq.size == trial.samples  # what the device said it recorded
            assert np.all(np.diff(seq) == 1)  # every tick, the stall's included
            assert seq.size >= 0.9 * 220 * (2.0 + STALL_S)
            assert trial.analysis is not None and trial.analysis.metrics.strides >= 2
        finally:
            trials.close()
            session.close()
