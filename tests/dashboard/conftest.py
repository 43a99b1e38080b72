"""Real processes on loopback for the dashboard tests: a sim device, the demo, a headless Chromium."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from pvitune.dashboard.server import free_port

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


def websocket_handshake(port: int, origin: str | None) -> str:
    """"open", or "HTTP <status>" when the dashboard refuses the websocket handshake."""
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    try:
        with connect(f"ws://127.0.0.1:{port}", origin=origin, open_timeout=10,
                     subprotocols=[f"viser-v{viser.__version__}"]):
            return "open"
    except InvalidStatus as exc:
        return f"HTTP {exc.response.status_code}"


@pytest.fixture(scope="session")
def calibrated_profile(tmp_path_factory) -> Path:
    """A private copy of the example profile (calibrated: PVIC and PVI-HVC allowed), read once it parses, so that a
    colleague regenerating profiles/example.yaml mid-run cannot pull it away from a starting device."""
    import yaml

    def readable():
        try:
            text = EXAMPLE_PROFILE.read_text(encoding="utf-8")
            return text if isinstance(yaml.safe_load(text), dict) else None
        except (OSError, yaml.YAMLError):
            return None

    text = wait_for(readable, 10, f"a readable {EXAMPLE_PROFILE}", interval=0.2)
    path = tmp_path_factory.mktemp("profile") / "example.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@dataclass
class Device:
    """A `pvitune device --backend sim` process."""

    endpoint: str
    device_id: str
    profile: Path | None = None
    proc: subprocess.Popen | None = None

    def start(self) -> Device:
        cmd = [sys.executable, "-m", "pvitune", "device", "--backend", "sim", "--id", self.device_id,
               "--listen", self.endpoint, "--log-level", "WARNING"]
        if self.profile is not None:
            cmd += ["--profile", str(self.profile)]
        self.proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL)
        return self

    def stop(self) -> None:
        if self.proc is not None:
            stop_process(self.proc)


@pytest.fixture()
def device(calibrated_profile: Path) -> Iterator[Device]:
    d = Device(f"tcp/127.0.0.1:{free_port()}", "dash-test", calibrated_profile).start()
    yield d
    d.stop()


@pytest.fixture(scope="session")
def demo(calibrated_profile: Path) -> Iterator[Demo]:
    """`pvitune demo --no-browser` on a free port, as a user runs it."""
    running = None
    for running in demo_process(["--profile", str(calibrated_profile)]):
        yield running
    wait_for(lambda: not _processes_mentioning(running.endpoint), 5, "the demo's device and dashboard to exit")


def _processes_mentioning(text: str) -> list[int]:
    """Pids whose command line contains `text` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found
