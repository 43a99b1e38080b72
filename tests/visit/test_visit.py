"""A whole first visit on the virtual patient, through the browser as a clinician runs it, at 1440x900: a new
profile (an out-of-range body mass refused first), the three calibrations (steps shortened in the profile's
calibration steps, typed in the UI), PVIC, a push-off change pushed, PVI-HVC, save, reload. At the end the
profile on disk holds the calibrations and the tuning, its history names every push, and the reloaded page
resynchronises without losing anything. Prints its duration (the goal: at most 6 minutes)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from pvitune.link import DeviceClient
from pvitune.profiles import load_profile

from ..common import UI_WAIT_S, Demo, demo_process, dismiss_webgl_notice, new_page, snapshot, type_into, wait_for

VIEWPORT = {"width": 1440, "height": 900}
STRIP = "[data-testid=status-strip]"
SHORT_STEPS = {"1 · Phase": {"Strides: at least": "10", "Strides: stop at": "10"},
               "2 · MVA": {"Contractions / muscle": "1", "Contract (s)": "1", "Relax (s)": "1", "Rest first (s)": "1"},
               "3 · Co-contraction": {"Walk (s)": "6"}}
"""The shortest steps the profile allows (the visit's time is the calibrations' own walking and contractions)."""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("visit-profiles")


@pytest.fixture(scope="module")
def demo(folder: Path) -> Iterator[Demo]:
    """A new, uncalibrated patient; the dashboard's profile folder is the test's."""
    yield from demo_process(["--new-patient", "--profiles", str(folder)])


def text_of(page, testid: str) -> str:
    loc = page.locator(f"[data-testid={testid}]")
    return loc.first.inner_text() if loc.count() else ""


def until(page, testid: str, needle: str, timeout: float = UI_WAIT_S) -> None:
    wait_for(lambda: needle in text_of(page, testid), timeout, f"{needle!r} in {testid}")


def number(page, label: str, value: str) -> None:
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Tab")


def mode(page, client: DeviceClient, button: str, wire: str) -> None:
    page.get_by_role("button", name=button, exact=True).click()
    wait_for(lambda: client.status().get("mode") == wire, UI_WAIT_S, f"mode {wire}")
    wait_for(lambda: page.locator("button.pvi-active-mode").inner_text().strip() == button, UI_WAIT_S,
             f"{button} shown active")


def calibrate(page, tab: str, kind: str, timeout: float) -> None:
    page.get_by_role("tab", name=tab).click()
    for label, value in SHORT_STEPS[tab].items():
        number(page, label, value)
    page.get_by_role("button", name="Start").click()
    prompt = page.locator("[data-testid=patient-prompt]")
    prompt.wait_for()  # full screen, left of the control column, while it records
    height = page.evaluate("() => { const e = document.querySelector('[data-testid=patient-prompt]');"
                           " return e ? e.getBoundingClientRect().height : 0; }")  # redrawn every second
    assert height >= 0.9 * VIEWPORT["height"], f"the patient prompt is {height} px high"
    snapshot(page, f"visit_prompt_{kind}.png")
    until(page, f"wizard-{kind}-status", "review", timeout)
    assert not prompt.count() or not prompt.is_visible(), "the prompt outlived the recording"
    accept = page.locator("button", has_text="Accept")
    accept.click()
    until(page, f"wizard-{kind}-result", "✔")


@pytest.mark.timeout(480)
def test_a_whole_visit_keeps_every_calibration_and_the_tuning(browser, demo: Demo, folder: Path):
    started = time.monotonic()
    client = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    page = new_page(browser, viewport=VIEWPORT)
    try:
        page.goto(demo.url)
        page.locator(f"{STRIP}[data-connected='1']").wait_for()
        dismiss_webgl_notice(page)

        # A new profile; a body mass out of range is refused with its reason, not clamped.
        page.get_by_role("tab", name="Profiles").click()
        page.get_by_text("New patient", exact=True).click()
        type_into(page, "User id", "visit")
        type_into(page, "Display name", "Visit Patient")
        number(page, "Body mass (kg)", "-5")
        page.get_by_role("button", name="Create profile").click()
        until(page, "profile-outcome", "body_mass")
        assert "20" in text_of(page, "profile-outcome") and not (folder / "visit.yaml").exists()
        number(page, "Body mass (kg)", "74")
        page.get_by_role("button", name="Create profile").click()
        until(page, "profile-outcome", "Created profile 'visit'")
        # The device runs its defaults, which no profile holds: Apply warns first, the second click applies.
        page.locator("button", has_text="Apply profile to device").click()
        until(page, "profile-outcome", "would overwrite")
        page.locator("button", has_text="Apply anyway").click()
        until(page, "profile-outcome", "Device applied")
        until(page, "profile-active", "runs this profile's config")

        # The three calibrations, each accepted (the MVA is kept for the co-contraction, which pushes both).
        page.get_by_role("tab", name="Calibrate").click()
        calibrate(page, "1 · Phase", "phase", 90)
        mode(page, client, "PVIC", "pvic")
        calibrate(page, "2 · MVA", "mva", 60)
        calibrate(page, "3 · Co-contraction", "cocontraction", 60)
        mode(page, client, "PVIC", "pvic")  # the wizards leave the prosthesis in passive

        # A push-off change: stiffness of the selected point, typed and pushed; kept and saved in the profile.
        page.get_by_role("tab", name="Tune").click()
        type_into(page, "Point", "12")
        type_into(page, "Value (Nm/deg/kg)", "0.1450")
        until(page, "tune-summary", "→ 0.1450")
        until(page, "unsaved-tuning", "not pushed")
        version = client.config()["version"]
        page.locator("button", has_text="Push 1 change to device").click()
        until(page, "push-result", f"Device applied config v{version + 1}")
        until(page, "push-result", "Saved")
        mode(page, client, "PVI-HVC", "hvc")

        # Save (nothing left unsaved), reload: the page resynchronises, the file holds the visit.
        page.get_by_role("tab", name="Profiles").click()
        save = page.locator("button", has_text="Save profile")
        if save.is_enabled():
            save.click()
            until(page, "profile-outcome", "Saved")
        snapshot(page, "visit_profiles.png")
        page.reload()
        page.locator(f"{STRIP}[data-connected='1']").wait_for()
        wait_for(lambda: page.locator(STRIP).get_attribute("data-version") == str(version + 1), UI_WAIT_S,
                 "the version after the reload")
        page.get_by_role("tab", name="Profiles").click()
        until(page, "profile-active", "runs this profile's config")
        assert text_of(page, "unsaved-tuning") == ""

        saved = load_profile(folder / "visit.yaml")
        cfg = saved.config.to_dict()
        assert saved.body_mass_kg == 74.0
        assert cfg["phase"] is not None and cfg["emg"] is not None
        assert client.config()["config"]["emg"]["m0"] == pytest.approx(cfg["emg"]["m0"])
        assert cfg["impedance"]["stiffness"]["value"][11] == 0.145
        assert saved.steps.mva.contractions == 1 and saved.steps.cocontraction.walk_s == 6.0
        notes = [h.note for h in saved.history if h.event == "push"]
        assert any("phase" in n for n in notes) and any("co-contraction" in n for n in notes)
        assert any("point 12" in n for n in notes)
        assert saved.history[-1].config_version == version + 1
        assert client.config()["config"]["impedance"] == cfg["impedance"]
    finally:
        page.close()
        client.close()
    print(f"\nscripted visit: {time.monotonic() - started:.0f} s of wall time")
