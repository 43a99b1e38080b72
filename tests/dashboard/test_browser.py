"""The dashboard in a real browser (Debian's headless Chromium) against a running `pvitune demo`.

Each test leaves a screenshot in tests/artifacts/ for a human to look at.
"""

from __future__ import annotations

import http.server
import re
import subprocess
import sys
import threading
from collections.abc import Iterator

import numpy as np
import pytest
import viser

from pvitune.control.curves import PeriodicCurve
from pvitune.link import DeviceClient

from ..common import (
    ENV,
    UI_WAIT_S,
    Demo,
    Device,
    dismiss_webgl_notice,
    input_for,
    new_page,
    snapshot,
    stop_process,
    type_into,
    wait_for,
    websocket_handshake,
)

VIEWPORT = {"width": 1920, "height": 1080}
SMALL_VIEWPORT = {"width": 1280, "height": 800}
"""For tabs nobody screenshots: software WebGL renders a smaller window faster."""
"""Generous: the browser renders WebGL in software, and the test machine may be busy."""
STRIP = "[data-testid=status-strip]"
PROJECT_NODE = """(name) => {
  const m = window.__viserMutable; const o = m && m.nodeRefFromName[name]; if (!o) return null;
  const V = o.position.constructor; const v = new V(); o.getWorldPosition(v); v.project(m.camera);
  const r = m.canvas.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height]; }"""
"""Screen position of a scene node, projected with the browser's own camera."""
UPLOT_LAST = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(
  tp => tp.chart.data.map(col => Array.from(col).filter(Number.isFinite).slice(-3)))"""


@pytest.fixture(scope="module")
def client(demo: Demo) -> Iterator[DeviceClient]:
    """A second, independent client of the demo's device (what a lab script would be)."""
    c = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    yield c
    c.close()


def open_dashboard(browser, url: str, viewport: dict | None = None):
    page = new_page(browser, viewport=viewport or VIEWPORT)
    page.goto(url)
    page.locator(f"{STRIP}[data-connected='1']").wait_for()
    dismiss_webgl_notice(page)
    return page


@pytest.fixture(scope="module")
def shared_page(browser, demo: Demo, client: DeviceClient):
    p = open_dashboard(browser, demo.url)
    yield p
    p.close()


@pytest.fixture()
def page(shared_page):
    """The one dashboard tab most tests use, with no edits pending (tests share one demo)."""
    shared_page.get_by_role("button", name="Revert").click()
    wait_for(lambda: "No edits" in shared_page.locator("[data-testid=tune-summary]").inner_text(), UI_WAIT_S,
             "a clean draft")
    return shared_page


def _set_mode(page, client: DeviceClient, button: str, mode: str) -> None:
    page.get_by_role("button", name=button, exact=True).click()
    wait_for(lambda: client.status().get("mode_requested") == mode, UI_WAIT_S, f"mode {mode}")


# First in the file: it brings its own dashboard and needs no shared tab, so no 1920x1080 tab renders beside its own
# (each open viser tab keeps Chromium's software-WebGL GPU process busy).
def test_lost_device_is_shown_and_the_dashboard_resynchronises(browser, device: Device):
    from pvitune.dashboard.server import free_port

    port = free_port()
    dash = subprocess.Popen([sys.executable, "-m", "pvitune", "dashboard", "--connect", device.endpoint, "--device",
                             device.device_id, "--port", str(port)], env=ENV, stdout=subprocess.DEVNULL)
    page = None
    try:
        page = wait_for(lambda: _try_open(browser, f"http://127.0.0.1:{port}"), 30, "the dashboard")
        page.locator(f"{STRIP}[data-connected='1']").wait_for()  # connected first: then lost
        device.proc.kill()  # a crash: no goodbye on the network
        device.proc.wait()
        page.locator(f"{STRIP}[data-connected='0']").wait_for()
        assert "DEVICE NOT CONNECTED" in page.locator(STRIP).inner_text()
        snapshot(page, "device_lost.png")
        device.start()
        page.locator(f"{STRIP}[data-connected='1']").wait_for()
        wait_for(lambda: page.locator(STRIP).get_attribute("data-version") == "1", UI_WAIT_S, "the restarted config")
    finally:
        if page is not None:
            page.close()  # a tab left open would render beside every later browser test
        stop_process(dash)


def _try_open(browser, url: str):
    """A dashboard tab once the server answers (None while it does not yet)."""
    import urllib.request

    try:
        urllib.request.urlopen(url, timeout=2).close()
    except OSError:
        return None
    return open_dashboard(browser, url, SMALL_VIEWPORT)


def test_live_plots_update(page, client: DeviceClient):
    before = page.evaluate(UPLOT_LAST)
    seq0 = int(page.locator(STRIP).get_attribute("data-seq"))
    page.wait_for_timeout(1500)
    after = page.evaluate(UPLOT_LAST)
    seq1 = int(page.locator(STRIP).get_attribute("data-seq"))
    assert len(after) >= 5  # phase portrait, gait %, angle, torque, power
    assert seq1 > seq0 + 100  # 220 Hz telemetry reached the page
    changed = sum(a != b for a, b in zip(before, after))
    assert changed >= 3, "the live plots did not change in 1.5 s"
    caption = page.locator("[data-testid=gait-caption]")
    assert "Gait % estimated vs true" in caption.inner_text()
    # beside the live error, what the phase calibration foretold for the device's estimator (the example's)
    expected = client.config()["config"]["phase"]["info"]["quality"]["fused_cv_max_error_pct"]
    wait_for(lambda: f"(the calibration expected {expected:.1f} %)" in caption.inner_text(), UI_WAIT_S,
             "the calibration's expected max beside the live error")
    snapshot(page, "dashboard_overview.png")


def test_drag_then_type_then_push_changes_the_device(page, client: DeviceClient):
    _set_mode(page, client, "PVIC", "pvic")
    version = client.config()["version"]
    knot = "/editor/knot/11"
    x, y = page.evaluate(PROJECT_NODE, knot)
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 9):
        page.mouse.move(x, y - 6 * i)
        page.wait_for_timeout(60)
    page.mouse.up()
    summary = page.locator("[data-testid=tune-summary]")
    wait_for(lambda: "point 12" in summary.inner_text(), UI_WAIT_S, "the dragged point in the change list")
    type_into(page, "Value (Nm/deg/kg)", "0.1500")
    wait_for(lambda: "→ 0.1500" in summary.inner_text(), UI_WAIT_S, "the typed value in the change list")
    snapshot(page, "edit_before_push.png")
    page.get_by_role("button", name="Push 1 change to device").click()
    result = page.locator("[data-testid=push-result]")
    wait_for(lambda: f"Device applied config v{version + 1}" in result.inner_text(), UI_WAIT_S, "the acknowledgement")
    cfg = client.config()
    assert cfg["version"] == version + 1
    stiffness = cfg["config"]["impedance"]["stiffness"]
    assert stiffness["value"][11] == 0.15
    wait_for(lambda: page.locator(STRIP).get_attribute("data-version") == str(version + 1), UI_WAIT_S, "strip version")
    # The controller now uses the new curve: telemetry K(s) = curve(gait %) x body mass.
    expected = PeriodicCurve(stiffness["pct"], stiffness["value"])
    mass = cfg["config"]["body_mass_kg"]
    client.drain_telemetry()
    got: list[dict] = []

    def new_telemetry():
        got.extend(s for s in client.drain_telemetry() if s.get("config_version") == version + 1
                   and s.get("mode") == "pvic" and s.get("gait_pct") is not None)
        return got if len(got) > 200 else None

    samples = wait_for(new_telemetry, 10, "pvic telemetry with the new version")
    k = np.array([s["stiffness_nm_per_deg"] for s in samples])
    k_expected = expected.evaluate(np.array([s["gait_pct"] for s in samples])) * mass
    np.testing.assert_allclose(k, k_expected, rtol=1e-6, atol=1e-6)
    # Beside the typed knot (its neighbours are lower): within 0.5 % of it the curve stays within 2 % of 0.15
    # (at 1 % it is already 5 % lower, which made a looser window fail by chance).
    near_knot = np.abs(np.array([s["gait_pct"] for s in samples]) - stiffness["pct"][11]) < 0.5
    if near_knot.any():
        assert np.allclose(k[near_knot], 0.15 * mass, rtol=0.05)
    page.wait_for_timeout(1500)
    snapshot(page, "push_acknowledged.png")


def test_refused_push_shows_the_devices_error_and_keeps_the_edit(page, client: DeviceClient):
    type_into(page, "Value (Nm/deg/kg)", "0.0450")
    summary = page.locator("[data-testid=tune-summary]")
    wait_for(lambda: "→ 0.0450" in summary.inner_text(), UI_WAIT_S, "the edit")
    version = client.config()["version"]
    assert client.set_config({"passive": {"damping": 0.07}}, expected_version=version)["ok"]  # someone else
    wait_for(lambda: "config changed" in summary.inner_text(), UI_WAIT_S, "the stale warning")
    page.get_by_role("button", name="Push 1 change to device").click()
    result = page.locator("[data-testid=push-result]")
    wait_for(lambda: "refused" in result.inner_text(), UI_WAIT_S, "the refusal")
    text = result.inner_text()
    assert "stale expected_version" in text and "expected_version" in text and "edits are kept" in text
    assert client.config()["version"] == version + 1  # the refused push changed nothing
    assert "→ 0.0450" in summary.inner_text()
    snapshot(page, "push_refused.png")

    # Values the device would refuse are caught before sending: named field, push disabled.
    page.get_by_role("button", name="Rebase my edits onto the device's", exact=False).click()
    type_into(page, "Value (Nm/deg/kg)", "-0.02")
    wait_for(lambda: "would refuse" in summary.inner_text(), UI_WAIT_S, "local validation")
    assert re.search(r"Stiffness K, point 12 at [\d.]+ % \(value\): must be >= 0", summary.inner_text())
    assert page.locator("button", has_text="Push 1 change").is_disabled()
    snapshot(page, "validation_error.png")


def test_emergency_stop_zeroes_the_torque_and_latches(page, client: DeviceClient):
    _set_mode(page, client, "Passive", "passive")
    page.get_by_role("button", name="EMERGENCY STOP").click()
    page.locator("[data-testid=estop-result]").wait_for()
    wait_for(lambda: client.status().get("estopped"), UI_WAIT_S, "estop on the device")
    client.drain_telemetry()
    page.wait_for_timeout(300)
    after = [s for s in client.drain_telemetry() if s.get("mode") == "off"]
    assert after and all(s["torque_cmd_nm"] == 0.0 for s in after)
    wait_for(lambda: "EMERGENCY STOP" in page.locator(STRIP).inner_text(), UI_WAIT_S, "estop in the status strip")
    snapshot(page, "estop.png")
    _set_mode(page, client, "Passive", "passive")
    wait_for(lambda: not client.status().get("estopped"), UI_WAIT_S, "estop cleared by choosing a mode")


def test_refused_mode_shows_the_devices_reason(page, client: DeviceClient):
    _set_mode(page, client, "Passive", "passive")
    emg = client.config()["config"]["emg"]
    assert client.set_config({"emg": None})["ok"]
    try:
        page.get_by_role("button", name="PVI-HVC", exact=True).click()
        result = page.locator("[data-testid=mode-result]")
        wait_for(lambda: "refused" in result.inner_text(), UI_WAIT_S, "the mode refusal")
        assert "EMG calibration" in result.inner_text()
        snapshot(page, "mode_refused.png")
    finally:
        assert client.set_config({"emg": emg})["ok"]


def test_two_tabs_see_one_state(browser, demo: Demo, page):
    other = open_dashboard(browser, demo.url, SMALL_VIEWPORT)
    try:
        # One update (not typed keys): the undo below must be one step. Typed keys merge into one step only when
        # they reach the dashboard within TYPING_MERGE_S of each other, and with two tabs of software WebGL on a
        # slow machine Chromium took about 1 s per key, sometimes over 2 s (the step "0" stayed after the undo).
        box = input_for(page, "Value (Nm/deg/kg)")
        box.fill("0.0610")
        box.press("Tab")
        other_summary = other.locator("[data-testid=tune-summary]")
        wait_for(lambda: "→ 0.0610" in other_summary.inner_text(), UI_WAIT_S, "the edit in the second tab")
        # The same number in the second tab's box (its text may still read "0.061" until it is redrawn).
        wait_for(lambda: abs(float(input_for(other, "Value (Nm/deg/kg)").input_value() or "nan") - 0.061) < 1e-9,
                 UI_WAIT_S, "the value in the second tab's box")
        other.get_by_role("button", name="↶ Undo").click()
        summary = page.locator("[data-testid=tune-summary]")
        wait_for(lambda: "No edits" in summary.inner_text(), UI_WAIT_S,
                 f"the undo in the first tab (it shows {summary.inner_text()!r})")
    finally:
        other.close()


def test_virtual_patient_controls_reach_the_device(page, client: DeviceClient):
    page.get_by_role("tab", name="Patient").click()
    page.get_by_label("Activity").click()
    page.get_by_role("option", name="Stand quietly").click()
    wait_for(lambda: page.get_by_label("Activity").input_value() == "Stand quietly", UI_WAIT_S, "the choice shown")
    try:
        wait_for(lambda: (client.status().get("sim") or {}).get("activity") == "stand", UI_WAIT_S,
                 "the patient to stand")
    finally:
        page.get_by_label("Activity").click()
        page.get_by_role("option", name="Walk").click()
        wait_for(lambda: (client.status().get("sim") or {}).get("activity") == "walk", UI_WAIT_S, "walking again")
        page.get_by_role("tab", name="Tune").click()


def test_foreign_origin_websocket_is_refused(browser, demo: Demo):
    port = int(demo.url.rsplit(":", 1)[1])

    assert websocket_handshake(port, "http://evil.example") == "HTTP 403"
    assert websocket_handshake(port, f"http://127.0.0.1:{port}") == "open"

    # A real page from another origin (another local web server) cannot open the dashboard's websocket.
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    attacker = new_page(browser)
    try:
        attacker.goto(f"http://127.0.0.1:{httpd.server_address[1]}/")
        outcome = attacker.evaluate("""([url, protocol]) => new Promise(done => {
            const ws = new WebSocket(url, [protocol]);
            ws.onopen = () => done("open"); ws.onerror = () => done("refused");
            setTimeout(() => done("timeout"), 5000); })""", [f"ws://127.0.0.1:{port}", f"viser-v{viser.__version__}"])
        assert outcome == "refused"
    finally:
        attacker.close()
        httpd.shutdown()
