"""The screen in the real browser at the clinic's laptop sizes (1440x900, 1180x820) against `pvitune demo`: the
status strip, EMERGENCY STOP and the mode stay in the viewport whatever is scrolled, the active mode is filled,
the estop's keyboard shortcut stops the device, the text is at least 14 px with 4.5:1 contrast (computed styles),
a double click on Push is one push, and an earlier version is restored in one click after its diff is shown."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pvitune.link import DeviceClient

from ..common import UI_WAIT_S, Demo, snapshot, type_into, wait_for
from .test_browser import STRIP, _set_mode, open_dashboard

VIEWPORTS = {"1440x900": {"width": 1440, "height": 900}, "1180x820": {"width": 1180, "height": 820}}
IN_VIEW = """(q) => { const e = q.startsWith('button=') ?
  [...document.querySelectorAll('button')].find(b => b.innerText.trim() === q.slice(7)) : document.querySelector(q);
  if (!e) return false; const r = e.getBoundingClientRect();
  const x = r.left + r.width / 2, y = r.top + Math.min(r.height / 2, 10);
  const top = document.elementFromPoint(x, y);
  return r.top >= 0 && r.bottom <= innerHeight && r.width > 0 && !!top && (e === top || e.contains(top)); }"""
"""The element (a CSS selector, or `button=<its text>`) is inside the viewport and nothing covers it."""
ESTOP_BUTTON = "button=EMERGENCY STOP"
TEXT_PROBLEMS = """() => {
  const lum = (c) => { const m = c.match(/[\\d.]+/g).map(Number); const f = v => { v /= 255;
    return v <= 0.03928 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4); };
    return [0.2126 * f(m[0]) + 0.7152 * f(m[1]) + 0.0722 * f(m[2]), m.length > 3 ? m[3] : 1]; };
  const background = (e) => { for (; e; e = e.parentElement) { const b = getComputedStyle(e).backgroundColor;
    if (b && !b.startsWith('rgba(0, 0, 0, 0)') && b !== 'transparent') return b; } return 'rgb(255, 255, 255)'; };
  const out = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const e = n.parentElement; const text = n.textContent.trim();
    if (!text || !e || e.closest('button:disabled, [data-disabled], .pvi-prompt, svg, canvas')) continue;
    const r = e.getBoundingClientRect(); const cs = getComputedStyle(e);
    if (r.width === 0 || r.height === 0 || r.bottom < 0 || r.top > innerHeight || cs.visibility === 'hidden'
        || cs.opacity === '0') continue;
    if (e.closest('[aria-hidden=true], .mantine-Modal-root, .mantine-Tooltip-tooltip')) continue;
    const size = parseFloat(cs.fontSize);
    const [fg, alpha] = lum(cs.color); const [bg] = lum(background(e));
    const ratio = (Math.max(fg, bg) + 0.05) / (Math.min(fg, bg) + 0.05);
    if (size < 13.95 || ratio * alpha < 4.5)
      out.push([text.slice(0, 40), size, Math.round(ratio * 100) / 100, e.className.toString().slice(0, 40)]);
  }
  return out; }"""
"""Visible DOM text (not the plots' canvas) smaller than 14 px or under 4.5:1 against its background."""


@pytest.fixture(scope="module")
def client(demo: Demo) -> Iterator[DeviceClient]:
    c = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    yield c
    c.close()


@pytest.mark.parametrize("size", VIEWPORTS)
def test_header_stays_in_view_when_scrolled_and_text_is_14_px_at_4_5_to_1(browser, demo: Demo, client, size):
    page = open_dashboard(browser, demo.url, VIEWPORTS[size])
    try:
        page.wait_for_timeout(2500)  # plots, captions and peaks drawn
        problems = []
        for tab in ("Tune", "Patient", "Calibrate", "Profiles"):
            page.get_by_role("tab", name=tab, exact=True).click()
            page.wait_for_timeout(600)
            problems += [(tab, *p) for p in page.evaluate(TEXT_PROBLEMS)]
        assert not problems, f"text below 14 px or 4.5:1 at {size}: {problems[:12]}"

        page.get_by_role("tab", name="Profiles").click()
        page.get_by_text("History (newest first)").wait_for()
        page.mouse.move(VIEWPORTS[size]["width"] - 150, VIEWPORTS[size]["height"] - 80)
        page.mouse.wheel(0, 3000)
        page.wait_for_timeout(800)
        page.get_by_text("Duplicate the active profile").wait_for()
        scrolled = page.evaluate("() => document.querySelector('.mantine-ScrollArea-viewport:has("
                                 "[data-testid=status-strip])').scrollTop")
        assert scrolled > 100, "the column did not scroll: the test would prove nothing"
        for sel in (STRIP, ESTOP_BUTTON, "button=PVI-HVC"):
            assert page.evaluate(IN_VIEW, sel), f"{sel} scrolled out of sight at {size}"
        mode = client.status()["mode"]
        label = {"passive": "Passive", "pvic": "PVIC", "hvc": "PVI-HVC"}[mode]
        wait_for(lambda: page.evaluate("() => [...document.querySelectorAll('button.pvi-active-mode')]"
                                       ".map(b => b.innerText.trim())") == [label], UI_WAIT_S, "the active mode filled")
        scene = page.evaluate("() => document.querySelector('canvas').getBoundingClientRect().width")
        assert scene >= 300, f"the leg and curve editor get only {scene:.0f} px at {size}"
        snapshot(page, f"pinned_header_{size}.png")
    finally:
        page.close()


def test_the_keyboard_shortcut_stops_the_device(browser, demo: Demo, client):
    page = open_dashboard(browser, demo.url, VIEWPORTS["1180x820"])
    try:
        _set_mode(page, client, "Passive", "passive")
        page.locator("canvas").first.click(position={"x": 50, "y": 50}, force=True)  # focus anywhere
        page.keyboard.press("Control+Shift+Space")
        wait_for(lambda: client.status().get("estopped"), UI_WAIT_S, "the estop from the shortcut")
        wait_for(lambda: "confirmed" in page.locator("[data-testid=estop-result]").inner_text(), UI_WAIT_S,
                 "the estop's confirmation")
        _set_mode(page, client, "Passive", "passive")
        wait_for(lambda: not client.status().get("estopped"), UI_WAIT_S, "the latch released")
    finally:
        page.close()


def test_a_double_click_on_push_is_one_push_and_it_is_kept_in_the_profile(browser, demo: Demo, client,
                                                                         calibrated_profile):
    from pvitune.profiles import load_profile

    page = open_dashboard(browser, demo.url, VIEWPORTS["1440x900"])
    try:
        page.get_by_role("button", name="Revert").click()
        type_into(page, "Point", "1")
        version = client.config()["version"]
        type_into(page, "Value (Nm/deg/kg)", "0.0410")
        summary = page.locator("[data-testid=tune-summary]")
        wait_for(lambda: "→ 0.0410" in summary.inner_text(), UI_WAIT_S, "the edit")
        page.locator("button", has_text="Push 1 change to device").dblclick()
        result = page.locator("[data-testid=push-result]")
        wait_for(lambda: f"Device applied config v{version + 1}" in result.inner_text(), UI_WAIT_S, "the push")
        page.wait_for_timeout(1500)  # a second push would have arrived by now
        assert client.config()["version"] == version + 1, "a double click sent two pushes"
        wait_for(lambda: "Saved" in result.inner_text(), UI_WAIT_S, "the push kept in the profile")
        saved = load_profile(calibrated_profile)
        assert saved.config.to_dict()["impedance"]["stiffness"]["value"][0] == 0.041
        assert saved.history[-1].config_version == version + 1 and "point 1" in saved.history[-1].note
        snapshot(page, "push_kept_in_profile.png")
    finally:
        page.close()


def test_an_earlier_version_is_restored_in_one_click_after_its_diff(browser, demo: Demo, client):
    page = open_dashboard(browser, demo.url, VIEWPORTS["1440x900"])
    try:
        before = client.config()
        assert client.set_config({"impedance": {"damping": {**before["config"]["impedance"]["damping"],
                                                            "value": [0.002] * len(before["config"]["impedance"][
                                                                "damping"]["value"])}}},
                                 expected_version=before["version"])["ok"]
        wait_for(lambda: page.locator(STRIP).get_attribute("data-version") == str(before["version"] + 1), UI_WAIT_S,
                 "the other push seen")
        page.get_by_text("Earlier versions").click()
        page.get_by_label("Version").click()
        page.get_by_role("option", name=f"v{before['version']}", exact=True).click()
        diff = page.locator("[data-testid=restore-diff]")
        wait_for(lambda: "impedance.damping" in diff.inner_text(), UI_WAIT_S, "the diff shown before restoring")
        page.get_by_role("button", name=f"Restore v{before['version']} (one push)").click()
        wait_for(lambda: client.config()["version"] == before["version"] + 2, UI_WAIT_S, "the restore pushed")
        restored = client.config()["config"]
        assert restored["impedance"] == before["config"]["impedance"]
        snapshot(page, "restored_version.png")
    finally:
        page.close()
