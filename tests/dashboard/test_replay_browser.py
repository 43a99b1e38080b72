"""`pvitune dashboard --replay FILE` in a real browser: a recording made by `pvitune trials --record` plays through the
live panels from its start when the tab opens (the gait plot moves), pause freezes it, the position slider jumps,
commands say there is no device."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from pvitune.commands.dashboard import READY_PREFIX
from pvitune.dashboard.server import free_port

from ..common import ENV, UI_WAIT_S, dismiss_webgl_notice, new_page, snapshot, stop_process, wait_for

STRIP = "[data-testid=status-strip]"
OPENED_LATE_S = 3.0
"""The tab is opened this long after the replay's server is ready."""
REPLAY = "[data-testid=replay-status]"
GAIT_PLOT = """() => { const tps = Object.values((window.__viserTestpoints || {}).uplots || {});
  const gait = tps.find(tp => tp.chart.series.some(s => s.label === 'true (heel strikes)'));
  return Array.from(gait.chart.data[1]).map(v => Number.isFinite(v) ? Math.round(v * 100) : null).join(','); }"""
"""The estimated gait % the gait plot draws (the last 10 s, newest right): changes as the replay moves."""


@pytest.fixture(scope="module")
def replay(recordings: Path) -> Iterator[str]:
    proc = subprocess.Popen([sys.executable, "-m", "pvitune", "dashboard", "--replay", str(recordings / "pvic.parquet"),
                             "--port", str(free_port())], env=ENV, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if not line.startswith(READY_PREFIX):
        stop_process(proc)
        raise AssertionError(f"the replay did not start: {line!r}")
    yield line.removeprefix(READY_PREFIX).split()[0]
    stop_process(proc)
    assert proc.returncode == 0


def _t(page) -> float:
    return float(page.locator(STRIP).get_attribute("data-t"))


def test_a_recording_plays_pauses_and_scrubs(browser, replay: str):
    page = new_page(browser, viewport={"width": 1280, "height": 800})
    time.sleep(OPENED_LATE_S)
    opened = time.monotonic()
    page.goto(replay)
    page.locator(f"{STRIP}[data-connected='1']").wait_for()
    dismiss_webgl_notice(page)
    status = page.locator(REPLAY)
    assert "pvic.parquet" in status.inner_text() and "no device" in status.inner_text()
    assert page.locator(STRIP).get_attribute("data-mode") == "pvic"

    # The replay waited for this tab: it has not played for longer than the tab has been open (a replay that
    # started with the server would be OPENED_LATE_S further on; the position shown lags the replay, never leads it).
    assert float(status.get_attribute("data-position")) <= time.monotonic() - opened + 0.5

    # From here the test sets the pace: on a slow machine a test can take longer than the recording lasts at 1x.
    page.get_by_role("button", name="0.25×").click()
    page.locator(f"{REPLAY}[data-speed='0.25']").wait_for()
    slider = page.get_by_role("slider").first
    slider.focus()
    page.keyboard.press("Home")  # back to the start (playing on, or still paused if it had reached its end)
    wait_for(lambda: float(status.get_attribute("data-position")) < 2.0, UI_WAIT_S, "the scrub to the start")
    if page.locator(f"{REPLAY}[data-paused='1']").count():
        page.get_by_role("button", name="Play", exact=True).click()
    page.locator(f"{REPLAY}[data-paused='0']").wait_for()  # two minutes of recording ahead at 0.25x
    first = page.evaluate(GAIT_PLOT)
    wait_for(lambda: page.evaluate(GAIT_PLOT) != first, UI_WAIT_S, "the gait plot to move")

    page.get_by_role("button", name="Pause", exact=True).click()
    page.locator(f"{REPLAY}[data-paused='1']").wait_for()
    frozen, plot = _t(page), page.evaluate(GAIT_PLOT)
    page.wait_for_timeout(1000)
    assert _t(page) == frozen and page.evaluate(GAIT_PLOT) == plot, "the replay moved while paused"
    assert page.locator(STRIP).get_attribute("data-connected") == "1"  # frozen, not "no data"

    start = frozen - float(status.get_attribute("data-position"))
    slider.focus()
    page.keyboard.press("End")  # scrub to the end of the 30 s recording
    wait_for(lambda: _t(page) > start + 29.0, UI_WAIT_S, "the scrub to the end")
    wait_for(lambda: page.evaluate(GAIT_PLOT) != plot, UI_WAIT_S, "the gait plot redrawn at the new position")
    assert page.locator(f"{REPLAY}[data-paused='1']").count() == 1  # a scrub does not resume
    page.keyboard.press("Home")
    wait_for(lambda: _t(page) < start + 1.0, UI_WAIT_S, "the scrub back to the start")

    page.get_by_role("button", name="Play", exact=True).click()
    page.get_by_role("button", name="4×").click()
    page.locator(f"{REPLAY}[data-paused='0'][data-speed='4']").wait_for()
    wait_for(lambda: _t(page) > start + 4.0, UI_WAIT_S, "the replay to play on")

    page.get_by_role("button", name="PVIC", exact=True).click()  # a command: answered "no device"
    wait_for(lambda: "replay: no device" in page.locator("[data-testid=mode-result]").inner_text(), UI_WAIT_S,
             "the mode refusal")
    snapshot(page, "replay.png")
    page.close()


def test_a_replay_refuses_device_options_and_bad_files(tmp_path: Path):
    missing = subprocess.run([sys.executable, "-m", "pvitune", "dashboard", "--replay", str(tmp_path / "x.parquet")],
                             env=ENV, capture_output=True, text=True)
    assert missing.returncode == 2 and "--replay:" in missing.stderr and "no such file" in missing.stderr
    both = subprocess.run([sys.executable, "-m", "pvitune", "dashboard", "--replay", str(tmp_path / "x.parquet"),
                           "--connect", "tcp/127.0.0.1:7447"], env=ENV, capture_output=True, text=True)
    assert both.returncode == 2 and "--connect" in both.stderr and "do not apply" in both.stderr
