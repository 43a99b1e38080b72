"""Real processes on loopback for the dashboard tests: a sim device, the demo, a headless Chromium."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from pvitune.dashboard.server import free_port

from ..common import ENV, Demo, Device, demo_process, processes_mentioning, wait_for


@pytest.fixture()
def device(calibrated_profile: Path) -> Iterator[Device]:
    d = Device(f"tcp/127.0.0.1:{free_port()}", "dash-test", calibrated_profile).start()
    yield d
    d.stop()


@pytest.fixture(scope="package")
def demo(calibrated_profile: Path) -> Iterator[Demo]:
    """`pvitune demo --no-browser` on a free port, as a user runs it; its profiles folder the private copy's (the
    dashboard keeps every push in the active profile: never the source tree's). Stopped when this folder's tests
    are done: its device, dashboard and open tab would cost the rest of the suite about half a core."""
    running = None
    for running in demo_process(["--profile", str(calibrated_profile), "--profiles", str(calibrated_profile.parent)]):
        yield running
    wait_for(lambda: not processes_mentioning(running.endpoint), 5, "the demo's device and dashboard to exit")


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper's four trials of the virtual patient as recordings (`pvitune trials --record`, as a user runs it),
    made once for every test that replays or analyses them (they only read them)."""
    folder = tmp_path_factory.mktemp("trials")
    subprocess.run([sys.executable, "-m", "pvitune", "trials", "--record", str(folder), "--format", "parquet"],
                   env=ENV, check=True, stdout=subprocess.DEVNULL)
    return folder
