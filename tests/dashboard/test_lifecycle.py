"""The dashboard's lifecycle against a real `pvitune device --backend sim` process: closing it leaves no thread
behind, and a slow link (every reply 2 s late) never stops the refresh loop from drawing while a calibration
wizard starts and while it is accepted."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from pvitune.dashboard.app import DashboardApp
from pvitune.link import DeviceClient
from pvitune.profiles import CalibrationSteps, CocontractionSteps, profile_lock

from ..common import Device, open_dashboard, viewer, wait_for

REPLY_DELAY_S = 2.0
MAX_STALL_S = 1.0
"""The longest the refresh loop may go without drawing while an action waits for the slow device (a loop that
waited for the device would stall for REPLY_DELAY_S or more; the busy 2-core test machine stalls ~0.3 s at worst)."""


SHORT_WALK = CocontractionSteps(walk_s=5.0, threshold=0.4)
"""A walk short enough for the test, with a threshold its few strides reliably cross: this test is about the refresh
loop, not the fit. At the paper's 0.5 the virtual patient's TA envelope peaks at about 0.48 of the example profile's
MVA in natural walking, so 4.5 s (3-4 strides, the first of them from standing) gave 0-15 samples of the 20 the
m_TA fit needs; a 30 s walk (the default) gives 90-300."""


def _threads() -> dict[int | None, str]:
    return {t.ident: t.name for t in threading.enumerate()}


def test_starting_and_closing_a_dashboard_leaves_no_thread_behind(device: Device, tmp_path: Path):
    """Every thread the dashboard starts is stopped and joined by `close()`: the refresh loop, the session's link
    thread, both "latest value wins" senders (the Patient tab's and the wizards'), the `DeviceClient`'s receiver
    and supervisor, viser's server thread and its callback pool, and the threads Zenoh's Python binding starts for
    the session's handlers. None is allowed for: measured, none of them outlives `close()`."""
    before = _threads()
    d = open_dashboard(device.endpoint, device.device_id, tmp_path / "profiles")
    with viewer(d.app.server.get_port()):
        wait_for(lambda: d.app.server.get_clients() and d.app.frames > 5, 15, "the dashboard drawing for a viewer")
        started = d.runner.start("phase")  # the wizards' prompt sender at work
        assert started.ok, started.message
        assert d.runner.link.flush(5.0)
        during = set(_threads().values())
        assert {"dashboard-refresh", "dashboard-link", "dashboard-sim-sender", "dashboard-wizard-sim"} <= during
    d.app.close()

    def leftovers() -> dict[int | None, str]:
        return {ident: name for ident, name in _threads().items() if ident not in before}

    try:
        wait_for(lambda: not leftovers(), 10, "every thread the dashboard started to end")
    except AssertionError:
        raise AssertionError(f"threads left after close(): {sorted(leftovers().values())}") from None


class SlowClient:
    """A `DeviceClient` on a bad link: every request it sends is answered REPLY_DELAY_S late (telemetry and status
    still stream; the client's own reconnection fetches are not delayed)."""

    def __init__(self, client: DeviceClient) -> None:
        self._client = client
        self.requests = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._client, name)

    def _late(self, ask: Callable[[], Any]) -> Any:
        self.requests += 1
        time.sleep(REPLY_DELAY_S)
        return ask()

    def command(self, name: str, payload: Any = None, timeout: float | None = None,
                request_id: str | None = None) -> Any:
        return self._late(lambda: self._client.command(name, payload, timeout, request_id))

    def set_config(self, partial: Any, expected_version: int | None = None, timeout: float | None = None) -> Any:
        return self._late(lambda: self._client.set_config(partial, expected_version, timeout))

    def set_mode(self, mode: Any, timeout: float | None = None) -> Any:
        return self._late(lambda: self._client.set_mode(mode, timeout))

    def status(self, timeout: float | None = None) -> Any:
        return self._late(lambda: self._client.status(timeout))

    def config(self, timeout: float | None = None) -> Any:
        return self._late(lambda: self._client.config(timeout))

    def ping(self, timeout: float | None = None) -> Any:
        return self._late(lambda: self._client.ping(timeout))


@contextmanager
def drawing(app: DashboardApp) -> Iterator[list[float]]:
    """The times the app drew a frame while the block ran (sampled every 10 ms), from its start to its end."""
    stamps = [time.monotonic()]
    stop = threading.Event()

    def watch() -> None:
        last = app.frames
        while not stop.wait(0.01):
            if app.frames != last:
                last = app.frames
                stamps.append(time.monotonic())

    watcher = threading.Thread(target=watch, name="test-frame-watch")
    watcher.start()
    try:
        yield stamps
    finally:
        stop.set()
        watcher.join()
        stamps.append(time.monotonic())


def kept_drawing(stamps: list[float], action_s: float) -> None:
    gaps = np.diff(stamps)
    assert gaps.max() < MAX_STALL_S, f"the refresh loop stalled {gaps.max():.2f} s in an action of {action_s:.1f} s"
    assert len(stamps) - 2 > 5 * action_s, f"only {len(stamps) - 2} frames in {action_s:.1f} s"


def test_the_refresh_loop_keeps_drawing_while_a_wizard_starts_and_is_accepted_on_a_slow_link(device: Device,
                                                                                             tmp_path: Path):
    slow = SlowClient(DeviceClient([device.endpoint], device.device_id, wait=15.0))
    d = open_dashboard(device.endpoint, device.device_id, tmp_path, client=slow)
    try:
        assert d.keeper.create("slow-link", "Slow Link", 70.0).ok
        assert d.keeper.set_steps(CalibrationSteps(cocontraction=SHORT_WALK)).ok
        with viewer(d.app.server.get_port()):
            wait_for(lambda: d.app.frames > 5, 15, "the dashboard drawing for a viewer")

            with drawing(d.app) as stamps:  # Start: the device's status (estop?) and passive mode, 2 s each
                t0 = time.monotonic()
                started = d.runner.start("cocontraction")  # the device's EMG calibration gives the MVA
                start_s = time.monotonic() - t0
            assert started.ok, started.message
            assert start_s >= 2 * REPLY_DELAY_S
            kept_drawing(stamps, start_s)

            wait_for(lambda: d.runner.view("cocontraction").step in ("review", "failed"), 30, "the walk recorded")
            assert d.runner.view("cocontraction").step == "review", d.runner.view("cocontraction").error

            profile = d.keeper.store.path("slow-link")
            held = threading.Event()

            def another_save_in_progress() -> None:  # the profile folder's lock, as another dashboard's save holds it
                with profile_lock(profile):
                    held.set()
                    time.sleep(REPLY_DELAY_S)

            other = threading.Thread(target=another_save_in_progress, name="test-other-save")
            other.start()
            assert held.wait(5)
            with drawing(d.app) as stamps:  # Accept: the push (2 s late), then the save waits for the folder lock
                t0 = time.monotonic()
                accepted = d.runner.accept("cocontraction")
                accept_s = time.monotonic() - t0
            other.join()
            assert accepted.ok, accepted.message
            assert d.runner.records["cocontraction"].ok, d.runner.records["cocontraction"].message
            assert accept_s >= REPLY_DELAY_S
            kept_drawing(stamps, accept_s)
            assert d.keeper.store.load("slow-link").history[-1].config_version == accepted.data["version"]
    finally:
        d.app.close()
