"""Issue 15 in the Calibrate tab: the phase calibration's outcome sentence is shown to the clinician, and after a
refused portrait heel-strike timing is offered (its limits in one line) and only used when clicked.

The browser test walks the virtual patient through a phase calibration against a real demo (device and dashboard
processes) and reads the sentence on the page and in the pushed config, once as the paper's patient walks and once
with a stance loop the paper's CPC refuses (`--gait stance-loop`: the centre is moved). No walkable portrait is
refused by the moved centre, so the refusal's drawing is checked on the tab's own HTML with a wizard fed a
figure-eight portrait (the wizard-level refusal path is tests/wizards/test_phase_outcome.py).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pvitune.dashboard.panels.calibrate import _status_html
from pvitune.dashboard.wizard_specs import WIZARDS
from pvitune.link import DeviceClient
from pvitune.profiles import PhaseSteps
from pvitune.wizards import PhaseWizard

from ..common import UI_WAIT_S, Demo, demo_process, dismiss_webgl_notice, new_page, wait_for
from ..wizards.conftest import LocalDevice
from ..wizards.test_phase_outcome import figure_eight_walk

STRIP = "[data-testid=status-strip]"


@pytest.fixture(scope="module", params=["typical", "stance-loop"])
def demo(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Demo]:
    """A new, uncalibrated patient, walking as the paper's patient or with a stance loop the paper's CPC refuses."""
    yield from demo_process(["--new-patient", "--gait", request.param,
                             "--profiles", str(tmp_path_factory.mktemp("outcome-profiles"))])


def press(locator) -> None:
    """A click without a pointer (under load viser's WebGL notice or the pinned header can lie over a control)."""
    locator.dispatch_event("click")


def text_of(page, testid: str) -> str:
    loc = page.locator(f"[data-testid={testid}]")
    return loc.first.inner_text() if loc.count() else ""


@pytest.mark.timeout(360)
def test_the_outcome_sentence_is_shown_after_a_phase_calibration(browser, demo: Demo):
    stance_loop = "stance-loop" in demo.proc.args
    client = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    page = new_page(browser, viewport={"width": 1440, "height": 900})
    try:
        page.goto(demo.url)
        page.locator(f"{STRIP}[data-connected='1']").wait_for()  # slow to start under load
        dismiss_webgl_notice(page)
        page.get_by_role("tab", name="Calibrate").click()  # a tab opens on a pointer, not on a dispatched click
        page.locator("[data-testid=wizard-phase-status]").wait_for()  # phase: the first sub-tab
        for label in ("Strides: at least", "Strides: stop at"):
            box = page.get_by_label(label, exact=True)
            box.fill("10")
            box.press("Tab")
        press(page.get_by_role("button", name="Start"))
        wait_for(lambda: "review" in text_of(page, "wizard-phase-status"), 180, "the phase calibration's review")
        shown = text_of(page, "phase-outcome")
        assert shown.startswith("calibrated with the centre moved" if stance_loop else "calibrated with the ") \
            and "the fused estimator cross-validated on this walk: " in shown, shown
        expected = text_of(page, "phase-expected")  # the figure of the estimator the device runs, in time too
        assert " % mean, " in expected and " ms at this stride" in expected and "target" in expected, expected
        assert not page.get_by_role("button", name="Use heel-strike timing instead").is_visible()
        assert not text_of(page, "wizard-phase-fallback")
        press(page.locator("button", has_text="Accept"))
        wait_for(lambda: "✔" in text_of(page, "wizard-phase-result"), UI_WAIT_S, "the device's acknowledgement")
        phase = client.config()["config"]["phase"]
        assert phase["info"]["outcome"] == shown and phase["method"] == "fused"
        assert phase["info"]["centre"] == "monotone" or not stance_loop
        q = phase["info"]["quality"]
        assert f"{q['fused_cv_mean_error_pct']:.2f} % mean" in expected, (q, expected)
    finally:
        page.close()
        client.close()


@pytest.fixture
def refused() -> PhaseWizard:
    wiz = PhaseWizard(LocalDevice(), PhaseSteps(strides_min=10, strides_max=12))
    wiz.start()
    walk = figure_eight_walk()
    for i in range(0, len(walk), 11):
        wiz.feed(walk[i:i + 11])
        wiz.poll()
    assert wiz.step == "failed"
    return wiz


def test_a_refusal_says_why_and_offers_timing_with_its_limits(refused: PhaseWizard):
    spec = next(s for s in WIZARDS if s.kind == "phase")
    html = _status_html(spec, refused.view())
    assert "calibration refused: " in html and "or choose the heel-strike timing fallback" in html
    assert "data-testid='wizard-phase-fallback'" in html and "needs every heel strike" in html
    assert "Only if you choose it below." in html


def test_after_choosing_timing_the_offer_is_gone_and_the_review_shows_it(refused: PhaseWizard):
    refused.use_fallback()
    spec = next(s for s in WIZARDS if s.kind == "phase")
    html = _status_html(spec, refused.view())
    assert "wizard-phase-fallback" not in html and "review" in html
