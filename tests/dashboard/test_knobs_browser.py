"""The Tune tab's knobs and suggestions in the browser, against a real demo whose patient's profile has a weak
push-off (push-off strength 70 % of the paper's default curves, so there is something to improve):
the patient walks, Suggest shows a suggestion that is not pushed until Accept; Accept pushes it and the next strides
are better; a knob moved by hand is previewed and pushed (version +1, the knob values in the profile's history)."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from pvitune.control.config import config_from_dict
from pvitune.defaults import default_impedance_dict
from pvitune.link import DeviceClient
from pvitune.profiles.store import load_profile, save_profile
from pvitune.profiles.update import config_dict, updated_from_config
from pvitune.tuning.knobs import KnobSettings, apply_knobs

from ..common import (
    UI_WAIT_S,
    Demo,
    demo_process,
    dismiss_webgl_notice,
    example_profile_copy,
    input_for,
    new_page,
    snapshot,
    wait_for,
)

VIEWPORT = {"width": 1440, "height": 900}
STRIP = "[data-testid=status-strip]"
WEAK_PUSH_OFF = KnobSettings(push_off_strength_pct=70.0)


def weak_push_off_profile(folder: Path) -> Path:
    """The calibrated example profile with the paper's default curves at push-off strength 70 %."""
    path = example_profile_copy(folder)
    profile = load_profile(path)
    paper = config_from_dict({**config_dict(profile), "impedance": default_impedance_dict("Slow")})
    save_profile(path, updated_from_config(profile, apply_knobs(paper, WEAK_PUSH_OFF), event="edit",
                                           note="test: a weak push-off to tune"), force=True)
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("knob-profiles")


@pytest.fixture(scope="module")
def weak_demo(folder: Path) -> Iterator[Demo]:
    profile = weak_push_off_profile(folder)
    yield from demo_process(["--profile", str(profile), "--profiles", str(folder)])


def text_of(page, testid: str) -> str:
    loc = page.locator(f"[data-testid={testid}]")
    return loc.first.inner_text() if loc.count() else ""


def until(page, testid: str, needle: str, timeout: float = UI_WAIT_S) -> str:
    wait_for(lambda: needle in text_of(page, testid), timeout,
             f"{needle!r} in {testid} (now {text_of(page, testid)!r})")
    return text_of(page, testid)


def press(locator) -> None:
    """A click without a pointer: under load viser's WebGL notice or the pinned header can lie over a control, and a
    positional click then times out (or lands on the emergency stop)."""
    locator.dispatch_event("click")


def rmse(text: str, name: str) -> tuple[float, float]:
    """(before, after) of `name` in the check's text ("Torque RMSE 0.189 Nm/kg → 0.168 Nm/kg")."""
    m = re.search(rf"{name} ([\d.]+) \S+ → ([\d.]+)", text)
    assert m, f"no {name} in {text!r}"
    return float(m.group(1)), float(m.group(2))


@pytest.mark.timeout(420)
def test_a_knob_and_an_accepted_suggestion_are_pushed_and_help(browser, weak_demo: Demo, folder: Path):
    started = time.monotonic()
    client = DeviceClient([weak_demo.endpoint], weak_demo.device_id, wait=10.0)
    page = new_page(browser, viewport=VIEWPORT)
    try:
        page.goto(weak_demo.url)
        page.locator(f"{STRIP}[data-connected='1']").wait_for()  # slow to start under load
        dismiss_webgl_notice(page)
        press(page.get_by_role("button", name="PVIC", exact=True))
        wait_for(lambda: client.status().get("mode") == "pvic", UI_WAIT_S,
                 f"PVIC (the dashboard says {text_of(page, 'mode-result')!r})")
        press(page.get_by_role("tab", name="Tune"))
        until(page, "knob-basis", "push-off strength 70 %")
        version = client.config()["version"]

        # Walk, Suggest: shown, not pushed.
        button = page.locator("button", has_text="Suggest")
        wait_for(lambda: "(15 of 15" in button.inner_text(), 2 * UI_WAIT_S, "15 strides in PVIC")
        press(button)
        card = until(page, "suggestion", "Suggested:")
        assert "Torque RMSE" in card and "Likely to improve" in card
        snapshot(page, "suggestion_1440.png")
        page.set_viewport_size({"width": 1180, "height": 820})
        page.wait_for_timeout(1000)  # the 3D scene re-lays out
        snapshot(page, "suggestion_1180.png")
        page.set_viewport_size(VIEWPORT)
        time.sleep(2.0)
        assert client.config()["version"] == version, "a suggestion was pushed without the clinician's click"

        # Accept: one push; the next strides are compared with the ones before, and are better.
        press(page.locator("button", has_text="Accept & push"))
        until(page, "push-result", f"Device applied config v{version + 1}")
        assert client.config()["version"] == version + 1
        until(page, "suggestion-check", "Checking")
        check = until(page, "suggestion-check", "After", timeout=2 * UI_WAIT_S)  # strides to walk, then the check
        snapshot(page, "suggestion_checked_1440.png")
        before, after = rmse(check, "Torque RMSE")
        assert after < before, check
        until(page, "push-result", "Saved")
        notes = [h.note for h in load_profile(folder / "example.yaml").history]
        assert notes[-1].endswith("(suggested)"), notes[-3:]

        # A knob moved by hand: previewed in clinical words, pushed once, recorded with its value.
        strength = float(input_for(page, "Push-off strength (%)").input_value())
        box = input_for(page, "Push-off strength (%)")
        box.fill(f"{strength + 5:g}")  # no pointer: the pinned header may lie over the scrolled input
        box.press("Tab")
        preview = until(page, "knob-preview", "Not pushed yet: push-off +5 %")
        assert "peak plantarflexor torque" in preview
        until(page, "tune-summary", "Knob change")
        snapshot(page, "knobs_preview_1440.png")
        page.set_viewport_size({"width": 1180, "height": 820})
        page.wait_for_timeout(1000)
        snapshot(page, "knobs_preview_1180.png")
        assert client.config()["version"] == version + 1  # a preview sends nothing
        press(page.locator("button", has_text="Push push-off +5 % to device"))
        until(page, "push-result", f"Device applied config v{version + 2}")
        assert client.config()["version"] == version + 2
        until(page, "push-result", "Saved")
        notes = [h.note for h in load_profile(folder / "example.yaml").history]
        assert notes[-1] == "push-off +5 %", notes[-3:]
        until(page, "knob-basis", f"push-off strength {strength + 5:g} %")
    except Exception:
        snapshot(page, "knobs_failure.png")
        raise
    finally:
        page.close()
        client.close()
    print(f"knobs and suggestion in the browser: {time.monotonic() - started:.1f} s")
