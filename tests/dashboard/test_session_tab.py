"""The Session tab in a real browser against a running `pvitune demo`: two named trials recorded on the device, each
one's results as soon as it is stopped, the comparison with what was changed between them, and the visit report."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from pvitune.link import DeviceClient

from ..common import UI_WAIT_S, Demo, dismiss_webgl_notice, input_for, new_page, snapshot, type_into, wait_for

"""Copying and analysing a trial on a busy 2-core machine, generously."""
WALK_S = 5.0
"""Long enough for a few complete strides at the virtual patient's Slow pace (1.25 s)."""
STRIP = "[data-testid=status-strip]"


@pytest.fixture(scope="module")
def client(demo: Demo) -> Iterator[DeviceClient]:
    c = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    yield c
    c.close()


def _card(page, number: int):
    return page.locator(f"[data-testid=trial][data-number='{number}']")


def _record(page, number: int) -> None:
    page.get_by_role("button", name="Start trial").click()
    wait_for(lambda: _card(page, number).get_attribute("data-state") == "recording", UI_WAIT_S,
             f"trial {number} recording")
    time.sleep(WALK_S)
    page.get_by_role("button", name="Stop trial").click()
    wait_for(lambda: _card(page, number).get_attribute("data-state") in ("ready", "failed"), UI_WAIT_S,
             f"trial {number}'s results")
    assert _card(page, number).get_attribute("data-state") == "ready", _card(page, number).inner_text()


def test_two_trials_compared_and_reported(browser, demo: Demo, client: DeviceClient):
    page = new_page(browser, viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page.goto(demo.url)
    page.locator(f"{STRIP}[data-connected='1']").wait_for()  # a loaded machine: software WebGL
    with contextlib.suppress(PlaywrightTimeout):  # the notice may go by itself between finding and closing it
        dismiss_webgl_notice(page)
    # the fifth tab wraps onto a second row under a header that redraws 30 times a second: under load a pointer
    # click waits its whole timeout to scroll the tab into a stable place; the keyboard opens it (Enter on the tab)
    page.get_by_role("tab", name="Session").press("Enter")
    input_for(page, "Trial name").wait_for(state="visible")
    version = client.config()["version"]
    name_box = input_for(page, "Trial name")
    wait_for(lambda: f" v{version}" in name_box.input_value(), UI_WAIT_S, "the prefilled trial name")
    assert name_box.input_value().startswith("Passive") and "Slow" in name_box.input_value()

    type_into(page, "Trial name", "Baseline walk")
    _record(page, 1)
    card = _card(page, 1)
    assert "Baseline walk" in card.inner_text()
    assert int(card.get_attribute("data-strides")) >= 2
    for words in ("Gait phase error", "Ankle angle vs able-bodied", "Peak plantarflexion", "Peak power"):
        assert words in card.inner_text()
    listed = {e["name"]: e for e in client.recordings()["recordings"]}
    assert "Baseline walk" in listed and not listed["Baseline walk"]["active"]

    # a change between the trials: the stiffness curve 20 % higher, then PVIC (the name follows, untyped)
    stiffness = client.config()["config"]["impedance"]["stiffness"]
    assert client.set_config({"impedance": {"stiffness": {
        "pct": stiffness["pct"], "value": [1.2 * v for v in stiffness["value"]]}}})["ok"]
    page.get_by_role("button", name="PVIC", exact=True).click()
    wait_for(lambda: name_box.input_value().startswith(f"PVIC v{version + 1}"), UI_WAIT_S,
             "the name to follow the mode")
    _record(page, 2)

    compare = page.locator("[data-testid=session-compare]")
    wait_for(lambda: "against" in compare.inner_text(), UI_WAIT_S, "the comparison of the last two trials")
    text = compare.inner_text()
    assert "1. Baseline walk" in text and "2. PVIC" in text
    assert "Stiffness curve: changed between" in text and "Mode:" in text
    rows = page.locator("[data-testid=compare-metrics] tr")
    assert rows.count() == 9  # the header and the paper's eight metrics
    series = page.evaluate("""() => Object.values((window.__viserTestpoints || {}).uplots || {})
        .map(tp => tp.chart.data.length)""")
    assert series.count(8) >= 3  # angle, torque, power: gait %, reference, two trials' mean and ±SD
    snapshot(page, "session_tab.png")

    with page.expect_download() as download:
        page.get_by_role("button", name="Download the visit report").click()
    report = download.value.path().read_text(encoding="utf-8")
    assert "Ankle prosthesis tuning report" in report
    assert "Baseline walk" in report and "PVIC v" in report
    assert "Stiffness curve: changed between" in report
    assert download.value.suggested_filename.startswith("visit-report-")
    page.close()
