"""Helpers the suites share around real processes, the browser and files (plain functions and classes; the
fixtures built on them live in the conftest.py files)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pvitune.dashboard.app import DashboardApp
    from pvitune.dashboard.calibration_runner import CalibrationRunner
    from pvitune.dashboard.panels.calibrate import CalibratePanel
    from pvitune.dashboard.profile_keeper import ProfileKeeper
    from pvitune.link import DeviceClient

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_PROFILE = REPO / "profiles" / "example.yaml"
ARTIFACTS = REPO / "tests" / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
# Every process the tests start keeps its per-user state (demo profiles, recordings) in a folder of this run.
os.environ["XDG_STATE_HOME"] = tempfile.mkdtemp(prefix="pvitune-tests-state-")
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
OPEN_TIMEOUT_S = 30.0
"""A test's own connection to a server that already runs (TCP, TLS, then the HTTP or websocket handshake, all in
one bound): milliseconds on a quiet machine, but on a loaded 2-core machine (CI: the suite's device processes and
Chromium; a server that is a thread of the pytest process also shares its GIL) a 10 s bound
once ran out before the websocket's 101 arrived. A refusal (403), a reset or a closed port still fails at once;
only a server that never answers waits the whole bound."""


UI_WAIT_S = 60.0
"""How long a browser test waits for the page to show something, and Playwright's bound on each action (a click, a
locator's wait) on the pages `new_page` opens. Every wait returns as soon as its condition holds, so only a failing
test takes longer. Fresh-clone CI has run on machines about 5 x slow at load 3-5 (the suite's device processes,
the dashboards and software-WebGL Chromium on 2 cores), where 5-40 s bounds and Playwright's own 30 s ran out
on pages that were still catching up; this one bound replaced the files' own."""


def new_page(opener: Any, **options: Any) -> Any:
    """`opener.new_page(**options)` (a Playwright browser or context) with UI_WAIT_S as its actions' bound."""
    page = opener.new_page(**options)
    page.set_default_timeout(UI_WAIT_S * 1000)
    return page


def wait_for(predicate: Callable[[], object], timeout: float, what: str, interval: float = 0.05) -> object:
    """Poll `predicate` until it returns something truthy; fail naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)


def stop_process(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def artifact(name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS / name


@dataclass
class Demo:
    url: str
    endpoint: str
    device_id: str
    proc: subprocess.Popen
    output: str
    """What the demo printed up to its "Ctrl-C stops both" line."""


def demo_process(args: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> Iterator[Demo]:
    """`pvitune demo --no-browser` on a free port with `args`, as a user runs it (in `cwd`, with `env`, default
    ENV); stopped with SIGINT (Ctrl-C), which must end it with status 0."""
    from pvitune.dashboard.server import free_port

    proc = subprocess.Popen([sys.executable, "-m", "pvitune", "demo", "--no-browser", "--port", str(free_port()),
                             *args], env=env or ENV, cwd=cwd, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + 40
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if "Ctrl-C" in line:
            break
    text = "".join(lines)
    url = re.search(r"dashboard at (https?://\S+)", text)
    where = re.search(r"on ((?:tcp|tls)/\S+), device id '([a-z0-9-]+)'", text)
    if not (url and where):
        stop_process(proc)
        raise AssertionError(f"pvitune demo did not start:\n{text}")
    yield Demo(url.group(1), where.group(1), where.group(2), proc, text)
    proc.send_signal(signal.SIGINT)  # what Ctrl-C does
    try:
        proc.wait(15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError("pvitune demo did not stop on SIGINT within 15 s") from None
    assert proc.returncode == 0, f"pvitune demo ended with status {proc.returncode} on SIGINT"


def example_profile_copy(folder: Path) -> Path:
    """A private copy of the example profile (calibrated: PVIC and PVI-HVC allowed) in `folder`, read once it
    parses, so that a colleague regenerating profiles/example.yaml mid-run cannot pull it away from a test."""
    import yaml

    def readable() -> str | None:
        try:
            text = EXAMPLE_PROFILE.read_text(encoding="utf-8")
            return text if isinstance(yaml.safe_load(text), dict) else None
        except (OSError, yaml.YAMLError):
            return None

    text = wait_for(readable, 10, f"a readable {EXAMPLE_PROFILE}", interval=0.2)
    path = folder / "example.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def websocket_handshake(port: int, origin: str | None) -> str:
    """"open", or "HTTP <status>" when the dashboard refuses the websocket handshake."""
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    try:
        with connect(f"ws://127.0.0.1:{port}", origin=origin, open_timeout=OPEN_TIMEOUT_S,
                     subprotocols=[f"viser-v{viser.__version__}"]):
            return "open"
    except InvalidStatus as exc:
        return f"HTTP {exc.response.status_code}"


@contextmanager
def viewer(port: int) -> Iterator[None]:
    """A websocket client connected to the dashboard as a browser tab is (so the app draws every frame), which
    renders nothing: what it receives is buffered and dropped when it disconnects. viser counts a client as
    connected from its first camera message, so it sends one."""
    import msgspec
    import viser
    from viser import _messages
    from websockets.sync.client import connect

    camera = _messages.ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.95, -10.5, 1.05), fov=0.35,
                                           near=0.01, far=100.0, image_height=1080, image_width=820,
                                           look_at=(0.95, 0.0, 1.05), up_direction=(0.0, 0.0, 1.0))
    with connect(f"ws://127.0.0.1:{port}", open_timeout=OPEN_TIMEOUT_S, max_queue=None, max_size=None,
                 subprotocols=[f"viser-v{viser.__version__}"]) as ws:
        ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        yield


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


def processes_mentioning(text: str) -> list[int]:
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


@dataclass
class Dashboard:
    """A dashboard app (real server, refresh thread, panels) in this process, on the test's device."""

    app: DashboardApp
    keeper: ProfileKeeper
    runner: CalibrationRunner
    client: DeviceClient
    endpoint: str
    panel: CalibratePanel


def open_dashboard(endpoint: str, device_id: str, profiles: Path, active: str | None = None,
                   client: DeviceClient | None = None) -> Dashboard:
    """A dashboard app with the Calibrate and Profiles panels on the device at `endpoint`, profiles in `profiles`,
    built as `pvitune dashboard` builds it (`client`: a ready one to use instead of a new `DeviceClient`)."""
    from pvitune.dashboard.app import DashboardApp
    from pvitune.dashboard.calibration import Calibration
    from pvitune.dashboard.device_session import DeviceSession
    from pvitune.dashboard.panels.calibrate import CalibratePanel
    from pvitune.dashboard.profile_keeper import ProfileKeeper
    from pvitune.link import DeviceClient

    keeper = ProfileKeeper(profiles, active)
    client = client or DeviceClient([endpoint], device_id, wait=15.0)
    assert client.connected, "the sim device did not come up"
    session = DeviceSession(client)
    calibration = Calibration.build(session, keeper)
    app = DashboardApp(session, "127.0.0.1", 0, calibration)
    panel = next(p for p in app.panels if isinstance(p, CalibratePanel))
    return Dashboard(app, keeper, calibration.runner, client, endpoint, panel)


def input_for(page, label: str):
    """The input in the GUI row labelled `label` (viser's text inputs are not linked to their label)."""
    row = page.locator("label", has_text=label).first
    return row.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
                       "//input[not(@type='hidden')]").first


def type_into(page, label: str, text: str) -> None:
    """Select what the input labelled `label` holds and type `text`, then leave it (as a clinician does)."""
    box = input_for(page, label)
    box.click()
    box.press("Control+a")
    box.type(text, delay=20)
    box.press("Tab")


def snapshot(page: Any, name: str) -> None:
    """A screenshot in tests/artifacts/ for a human to look at, never an assertion: headless Chromium renders WebGL
    in software, and under load a screenshot can time out while the page itself is fine (the test goes on)."""
    from playwright.sync_api import Error as PlaywrightError

    try:
        page.screenshot(path=artifact(name), timeout=15000)
    except PlaywrightError as exc:
        print(f"screenshot {name} not taken: {str(exc).splitlines()[0]}")


def dismiss_webgl_notice(page: Any) -> None:
    """Close viser's "software WebGL" notice (headless Chromium renders WebGL in software) without a pointer click:
    the pinned header may lie over it, and a positional click could land on the emergency stop."""
    # One script, so a notice that closes by itself between a lookup and a click cannot leave a click waiting.
    page.evaluate("document.querySelector('#webgl-software-rendering button')?.click()")


def clinic_keystore(root: Path, device: str, people: list[tuple[str, str]], revoked: tuple[str, ...] = ()
                    ) -> tuple[Path, Path]:
    """A clinic's keystore in `root/keys` with `device` and `people` ((name, role)...), `revoked` revoked, and the
    device's identity exported after that (`root/<device>`, its roster knows the revocations): (keystore folder,
    device's identity folder)."""
    from pvitune.keystore import Keystore

    store = Keystore(root / "keys")
    store.init()
    store.add(device, "device")
    for name, role in people:
        store.add(name, role)
    for name in revoked:
        store.revoke(name)
    return store.folder, store.export(device, root / device).folder


class FirstReplyLost:
    """The dashboard's client on a link that loses the reply to the first `set_config` (the device did apply it)."""

    def __init__(self, client) -> None:  # type: ignore[no-untyped-def]
        self._client, self.sent = client, []

    def command(self, name, payload=None, timeout=None, request_id=None):  # type: ignore[no-untyped-def]
        reply = self._client.command(name, payload, timeout, request_id)
        self.sent.append((name, request_id))
        if name == "set_config" and len(self.sent) == 1:
            from pvitune.link import NoReply

            raise NoReply("set_config: no reply (the test's link lost it)")
        return reply

    def __getattr__(self, attr):  # type: ignore[no-untyped-def]
        return getattr(self._client, attr)
