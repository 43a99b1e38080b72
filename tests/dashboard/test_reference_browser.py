"""On a 1180x820 screen (the smallest the dashboard is laid out for), the reference label is visible in the Ankle
column, and a suggestion's Accept button is inside the viewport without scrolling (the Suggestions section comes
first in the Tune tab). Short: 5 strides in PVIC on the shared demo; nothing is accepted."""

from __future__ import annotations

import pytest

from pvitune.link import DeviceClient

from ..common import UI_WAIT_S, Demo, dismiss_webgl_notice, input_for, new_page, snapshot, wait_for

SMALL = {"width": 1180, "height": 820}


def press(locator) -> None:
    """A click without a pointer (viser's WebGL notice or the pinned header may lie over a control)."""
    locator.dispatch_event("click")


def set_strides(page, n: int) -> None:
    box = input_for(page, "Strides to use")
    box.fill(str(n))
    box.press("Tab")


def inside(box: dict | None, viewport: dict) -> bool:
    return box is not None and box["x"] >= 0 and box["y"] >= 0 and box["x"] + box["width"] <= viewport["width"] \
        and box["y"] + box["height"] <= viewport["height"]


@pytest.mark.timeout(420)
def test_the_reference_label_and_a_suggestion_s_accept_are_in_view_at_1180x820(browser, demo: Demo):
    client = DeviceClient([demo.endpoint], demo.device_id, wait=10.0)
    page = new_page(browser, viewport=SMALL)
    try:
        page.goto(demo.url)
        page.locator("[data-testid=status-strip][data-connected='1']").wait_for()
        dismiss_webgl_notice(page)
        label = page.locator("[data-testid=reference-label]").first
        label.wait_for()
        assert label.inner_text().startswith("reference: Schwartz 2008 (children), Slow")
        assert label.is_visible() and inside(label.bounding_box(), SMALL)

        press(page.get_by_role("button", name="PVIC", exact=True))
        wait_for(lambda: client.status().get("mode") == "pvic", UI_WAIT_S, "PVIC")
        version = client.config()["version"]
        set_strides(page, 5)
        button = page.locator("button", has_text="Suggest a change")
        wait_for(lambda: "(5 of 5" in button.inner_text(), UI_WAIT_S, f"5 strides in PVIC ({button.inner_text()!r})")
        accept = page.locator("button", has_text="Accept & push")

        def suggested() -> bool:
            """Suggest until a suggestion is shown: the button counts the stride the mode changed in, the assistant
            may not yet (it asks for one more stride). Press only a button seen enabled *before* seeing no
            suggestion: the suggestion and the enabled button arrive together, so that order never presses over a
            suggestion just shown (a new click starts over). While one is worked on the button says "Working…"
            and this locator matches nothing: `count()` does not wait for it (`is_disabled()` would, then see it
            enabled with its suggestion and press again: on a slow machine, a suggestion in 2-3 s, none was ever
            seen for 120 s, stop 20's CI)."""
            enabled = button.count() == 1 and button.is_enabled()
            if accept.is_visible():
                return True
            if enabled:
                press(button)
                page.wait_for_timeout(1500)  # the click reaches the dashboard, which says "Working…"
            return accept.is_visible()

        card = page.locator("[data-testid=suggestion]").first
        try:
            wait_for(suggested, 2 * UI_WAIT_S, "a suggestion")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; the card says {card.inner_text()!r}") from None
        page.wait_for_timeout(500)  # the card's HTML above it settles
        snapshot(page, "reference_suggestion_1180.png")
        assert "reference: Schwartz 2008" in card.inner_text()
        assert inside(accept.bounding_box(), SMALL), accept.bounding_box()
        assert inside(card.bounding_box(), SMALL), card.bounding_box()  # the change and its predictions too
        press(page.locator("button", has_text="Reject"))
        assert client.config()["version"] == version  # shown, never pushed
    except Exception:
        snapshot(page, "reference_failure.png")
        raise
    finally:
        try:  # leave the shared demo as other tests expect it
            set_strides(page, 15)
            press(page.get_by_role("button", name="Passive", exact=True))
        finally:
            page.close()
            client.close()
