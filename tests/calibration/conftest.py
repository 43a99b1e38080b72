"""Real processes on loopback for the calibration tests: a sim device (its own process, over Zenoh), a dashboard
app in this process with the Calibrate and Profiles panels, the demo, and Debian's headless Chromium.

The browser and the process helpers come from tests/conftest.py, shared with tests/dashboard.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from pvitune.dashboard.app import DashboardApp
from pvitune.dashboard.calibration_runner import CalibrationRunner
from pvitune.dashboard.device_session import DeviceSession
from pvitune.dashboard.panels.calibrate import CalibratePanel, calibration_panels
from pvitune.dashboard.profile_keeper import ProfileKeeper
from pvitune.device.launch import DeviceProcess, spawn_device
from pvitune.link import DeviceClient

from ..conftest import (  # noqa: F401
    ARTIFACTS,
    CHROMIUM,
    CHROMIUM_FLAGS,
    ENV,
    EXAMPLE_PROFILE,
    REPO,
    Demo,
    artifact,
    demo_process,
    stop_process,
    wait_for,
)


@pytest.fixture(scope="module")
def sim_device() -> Iterator[DeviceProcess]:
    """`pvitune device --backend sim` with the default (uncalibrated) patient: a new patient's first visit."""
    proc = spawn_device("cal-test", args=["--backend", "sim", "--log-level", "WARNING"])
    yield proc
    proc.stop()


@dataclass
class Dashboard:
    """A dashboard app (real server, refresh thread, panels) in this process, on the test's device."""

    app: DashboardApp
    keeper: ProfileKeeper
    runner: CalibrationRunner
    client: DeviceClient
    endpoint: str
    panel: CalibratePanel


def open_dashboard(endpoint: str, device_id: str, profiles: Path, active: str | None = None) -> Dashboard:
    keeper = ProfileKeeper(profiles, active)
    client = DeviceClient([endpoint], device_id, wait=15.0)
    assert client.connected, "the sim device did not come up"
    app = DashboardApp(DeviceSession(client), "127.0.0.1", 0, extra_panels=calibration_panels(keeper))
    panel = next(p for p in app.panels if isinstance(p, CalibratePanel))
    return Dashboard(app, keeper, panel.runner, client, endpoint, panel)


@pytest.fixture(scope="module")
def profiles_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("profiles")


@pytest.fixture(scope="module")
def dashboard(sim_device: DeviceProcess, profiles_dir: Path) -> Iterator[Dashboard]:
    d = open_dashboard(sim_device.endpoint, sim_device.device_id, profiles_dir)
    yield d
    d.app.close()


@pytest.fixture(scope="session")
def calibrated_profile(tmp_path_factory) -> Path:
    """A private copy of the example profile (a colleague regenerating it mid-run cannot pull it away)."""
    import yaml

    def readable():
        try:
            text = EXAMPLE_PROFILE.read_text(encoding="utf-8")
            return text if isinstance(yaml.safe_load(text), dict) else None
        except (OSError, yaml.YAMLError):
            return None

    text = wait_for(readable, 10, f"a readable {EXAMPLE_PROFILE}", interval=0.2)
    folder = tmp_path_factory.mktemp("demo-profiles")
    path = folder / "example.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def demo(calibrated_profile: Path) -> Iterator[Demo]:
    """`pvitune demo --no-browser` on a free port, its profiles folder the private copy's."""
    yield from demo_process(["--profile", str(calibrated_profile), "--profiles", str(calibrated_profile.parent)])

