"""Real processes on loopback for the calibration tests: a sim device (its own process, over Zenoh), a dashboard
app in this process with the Calibrate and Profiles panels, the demo, and Debian's headless Chromium.

The browser and the calibrated profile come from tests/conftest.py, the helpers from tests/common.py.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from pvitune.device.launch import DeviceProcess, spawn_device

from ..common import Dashboard, open_dashboard


@pytest.fixture(scope="module")
def sim_device() -> Iterator[DeviceProcess]:
    """`pvitune device --backend sim` with the default (uncalibrated) patient: a new patient's first visit."""
    proc = spawn_device("cal-test", args=["--backend", "sim", "--log-level", "WARNING"])
    yield proc
    proc.stop()


@pytest.fixture(scope="module")
def profiles_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("profiles")


@pytest.fixture(scope="module")
def dashboard(sim_device: DeviceProcess, profiles_dir: Path) -> Iterator[Dashboard]:
    d = open_dashboard(sim_device.endpoint, sim_device.device_id, profiles_dir)
    yield d
    d.app.close()
