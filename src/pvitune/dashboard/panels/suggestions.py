"""The Suggestions section of the Tune tab: "Suggest" proposes a knob change from the last strides of the current
mode, with the predicted change of each metric and how sure; Accept pushes it (one push, the clinician's click),
Edit moves it onto the knobs unpushed, Reject drops it. After any knob push the next strides are compared with the
ones before, and a change that made things worse is flagged with a one-click Revert.

Nothing here pushes by itself: `Assist` cannot push at all, and the only calls to the push path are the Accept and
Revert click handlers.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import viser
from typing_extensions import override

from ...tuning.features import DEFAULT_STRIDES, MIN_STRIDES
from ...tuning.knobs import KnobSettings
from ...tuning.suggest import GOALS, Suggestion
from ..assist import MAX_STRIDES, METRIC_NAMES, Assist, Verdict
from ..config_pusher import ConfigPusher
from ..device_session import Frame
from ..handles import set_value
from ..knob_draft import KnobDraft
from ..layout import PanelContext
from ..panel import Panel
from ..patient_reference import ShownReference, reference_label
from ..style import DANGER, MUTED, OK, WARNING, box, esc
from ..walk_buffer import WalkBuffer
from . import tune_tab

GOAL_LABELS = {g.label[0].upper() + g.label[1:]: g.name for g in GOALS.values()}
ACCEPT, EDIT, REJECT = "✔ Accept & push", "✎ Edit on the knobs", "✘ Reject"
MODE_NAMES = {"pvic": "PVIC", "hvc": "PVI-HVC", "passive": "passive", "off": "off"}

PushKnobs = Callable[[str, KnobSettings], str | None]
"""Move the knobs to these settings and push them with this note (the Tune tab's push path); the problem, if
refused."""


class SuggestionsPanel(Panel):
    def __init__(self, ctx: PanelContext, knobs: Callable[[], KnobDraft | None], pusher: ConfigPusher,
                 push_knobs: PushKnobs) -> None:
        self._knobs, self._pusher, self._push_knobs = knobs, pusher, push_knobs
        self._reference = ctx.shown_reference
        self.shown: ShownReference = ctx.shown_reference(None)
        """The reference the strides are measured against (set every poll)."""
        self._can_tune = ctx.access.can_tune
        self.buffer = WalkBuffer()
        self.assist: Assist | None = None
        gui = ctx.server.gui
        with ctx.layout.add_tab("Tune"), gui.add_folder("Suggestions", order=tune_tab.SUGGESTIONS):
            # The button, the suggestion and its answer first, the options under them: the card stays in view
            # at 1180x820 (docs/tuning-dashboard.md).
            self._suggest = gui.add_button("Suggest a change", color="blue", icon=viser.Icon.BULB,
                                           disabled=not self._can_tune)  # blue: darkened to 4.5:1 (page_script)
            self._card = gui.add_html("")
            self._answer = gui.add_button_group("Your answer", (ACCEPT, EDIT, REJECT), visible=False)
            self._check = gui.add_html("")
            self._revert = gui.add_button("Revert (one push)", color="red", icon=viser.Icon.ARROW_BACK_UP,
                                          visible=False)
            self._goal = gui.add_dropdown("Aim", tuple(GOAL_LABELS), hint="What the suggestion should improve")
            self._strides = gui.add_number("Strides to use", DEFAULT_STRIDES, min=MIN_STRIDES, max=MAX_STRIDES,
                                           step=1, hint="The last strides walked on the current settings")
        self._goal.on_update(self._on_goal)
        self._strides.on_update(self._on_strides)
        self._suggest.on_click(self._on_suggest)
        self._answer.on_click(self._on_answer)
        self._revert.on_click(lambda _e: self.revert())
        self._suggesting = threading.Lock()
        """One Suggest at a time: a click while one is worked on asks the same question."""
        self._checking = threading.Lock()
        """One background check of a pushed change at a time; a Suggest waits for it (the assistant's lock)."""
        self._busy = False
        self._note = ""
        """A one-line outcome of the last click (refused, pushed), shown under the card."""
        self._seen_push: object = None
        self._followed: int | None = None
        """The config version the assistant last took the device's settings from."""
        self._meta: dict[str, Any] = {}
        self._drawn: tuple[object, ...] | None = None

    # ---- the clinician's clicks (viser's callback threads) ----
    def _on_goal(self, event: viser.GuiEvent) -> None:
        if event.client is not None and self.assist is not None:
            self.assist.set_options(goal=GOAL_LABELS[self._goal.value])

    def _on_strides(self, event: viser.GuiEvent) -> None:
        if event.client is None or self.assist is None:
            return
        value = self._strides.value
        problem = self.assist.set_options(strides=int(value) if float(value).is_integer() else None)
        self._note = problem or ""

    def _on_suggest(self, _event: viser.GuiEvent) -> None:
        self.suggest()

    def suggest(self) -> Suggestion | None:
        """Ask the assistant (about half a second, after a check of the last push if one is running: the button
        says "Working…" meanwhile, never drops the click); shows the suggestion, pushes nothing."""
        assist, knobs = self.assist, self._knobs()
        if assist is None or knobs is None or not self._can_tune or not self._suggesting.acquire(blocking=False):
            return None
        try:
            self._busy, self._note = True, ""
            return assist.suggest(self.buffer, self._meta, knobs.draft.device_version)
        finally:
            self._busy = False
            self._suggesting.release()

    def _on_answer(self, event: viser.GuiEvent) -> None:
        value = event.target.value
        if value == ACCEPT:
            self.accept()
        elif value == EDIT:
            self.edit()
        elif value == REJECT and self.assist is not None:
            self.assist.reject()
            self._note = ""

    def accept(self) -> None:
        """The clinician's Accept: one push of the suggested settings."""
        assist = self.assist
        s = assist.suggestion if assist is not None else None
        if s is None or not self._can_tune or self._pusher.busy:
            return
        problem = self._push_knobs(f"{s.description} (suggested)", s.proposed)
        self._note = problem or ""

    def edit(self) -> None:
        assist, knobs = self.assist, self._knobs()
        s = assist.suggestion if assist is not None else None
        if s is None or knobs is None or not self._can_tune:
            return
        problem = knobs.set_all(s.proposed, gesture="suggestion")
        self._note = problem or "Moved onto the knobs above (not pushed): adjust them, then Push."

    def revert(self) -> None:
        """The one-click revert of a change that made things worse: one push of the settings before it."""
        assist = self.assist
        verdict = assist.verdict if assist is not None else None
        if assist is None or verdict is None or verdict.revert is None or not self._can_tune or self._pusher.busy:
            return
        problem = self._push_knobs(f"revert {verdict.change}", verdict.revert)
        self._note = problem or ""
        if problem is None:
            assist.dismiss()

    # ---- the refresh thread ----
    @override
    def observe(self, frame: Frame) -> None:
        self.buffer.feed(frame.new_samples)
        knobs = self._knobs()
        if knobs is None:
            return
        knobs.sync()
        mass = (frame.config or {}).get("body_mass_kg")
        self.shown = self._reference(frame.status)
        self._meta = meta_of(mass, self.shown)
        if self.assist is None:
            self.assist = Assist(knobs.base, knobs.device_settings)
        push = self._pusher.last
        if push is not None and push is not self._seen_push and push.followed:
            self._seen_push = push
            if push.applied_version is not None and push.knobs is not None:
                self.assist.pushed(push.applied_version, push.knobs, knobs.base)
                self._followed = push.applied_version
        if not self._pusher.busy and knobs.synced_version != self._followed:
            self._followed = knobs.synced_version  # the device changed otherwise: tune from what it runs
            self.assist.follow(knobs.base, knobs.device_settings)
        if self.assist.check_due(self.buffer) and self._checking.acquire(blocking=False):
            threading.Thread(target=self._run_check, name="suggestion-check", daemon=True).start()

    def _run_check(self) -> None:
        try:
            assert self.assist is not None
            self.assist.check(self.buffer, self._meta)
        finally:
            self._checking.release()

    @override
    def refresh(self, frame: Frame) -> None:
        assist, knobs = self.assist, self._knobs()
        if assist is None or knobs is None:
            self._card.content = ""
            return
        mode = self.buffer.last_mode()
        version = knobs.draft.device_version
        walked = self.buffer.strides_on(version, mode)
        busy = self._pusher.busy
        shown = self.shown
        key = (assist.revision, self._busy, self._note, walked, busy, mode, frame.connected, shown)
        if key == self._drawn:
            return
        self._drawn = key
        if self._strides.value != assist.strides:
            set_value(self._strides, assist.strides)
        s = assist.suggestion
        self._suggest.disabled = self._busy or not (self._can_tune and frame.connected)
        self._suggest.label = ("Working…" if self._busy else
                               f"Suggest a change ({min(walked, assist.strides)} of {assist.strides} strides)")
        self._answer.visible = s is not None and self._can_tune
        self._answer.disabled = busy
        self._card.content = (_suggestion_html(s, shown) if s is not None else
                              box(f"<span style='color:{WARNING}'>{esc(assist.message)}</span>", "#fff9db",
                                  "#ffe066", "suggestion") if assist.message else
                              box(f"<span style='color:{MUTED}'>Walk {assist.strides} strides in "
                                  f"{esc(MODE_NAMES.get(mode or '', mode or 'PVIC'))} on the current settings, then "
                                  "Suggest. Nothing is sent until you accept."
                                  f"</span>{reference_label(shown, 'suggestion-reference')}", "#f8f9fa",
                                  "#dee2e6", "suggestion"))
        if self._note:
            self._card.content += f"<div style='color:{MUTED};padding:2px' data-testid='suggestion-note'>" \
                                  f"{esc(self._note)}</div>"
        self._check.content = _check_html(assist, walked)
        verdict = assist.verdict
        self._revert.visible = verdict is not None and verdict.worse and verdict.revert is not None and \
            self._can_tune
        self._revert.disabled = busy
        if verdict is not None:
            self._revert.label = f"Revert {verdict.change} (one push)"


def meta_of(mass: object, shown: ShownReference) -> dict[str, Any]:
    """The walk's recording metadata: what the assistant measures it against (`analysis.reference_of` reads
    `reference`)."""
    return {"body_mass_kg": mass, "band": shown.choice.band, "reference": shown.choice.to_dict()}


def _suggestion_html(s: Suggestion, shown: ShownReference) -> str:
    if not s.worthwhile or s.proposed == s.current:
        head = (f"<b>No change is expected to help</b> more than the stride-to-stride noise "
                f"({esc(MODE_NAMES.get(s.mode, s.mode))}). Keep walking, or pick another aim."
                if s.proposed == s.current else
                f"<b>Suggested: {esc(s.description)}</b> <span style='color:{WARNING}'>(small: the gain may not "
                "show above the stride-to-stride noise)</span>")
    else:
        head = f"<b>Suggested: {esc(s.description)}</b>"
    rows = "".join(_row(k, p.now, p.predicted, p.sd, p.confidence) for k, p in s.predictions.items())
    learnt = (f"learnt from {s.model_updates} of this patient's changes" if s.model_updates else
              "from the virtual patient (not yet from this patient)")
    return box(f"{head}<div>Likely to improve the aim: <b>{round(100 * s.confidence)}&nbsp;%</b> "
               f"<span style='color:{MUTED}'>({learnt})</span></div>"
               "<table style='width:100%;border-collapse:collapse;margin-top:3px'>"
               f"<tr style='color:{MUTED}'><td>predicted</td><td>now</td><td>after</td><td>sure</td></tr>{rows}"
               f"</table>{reference_label(shown, 'suggestion-reference', short=True)}", "#e7f5ff", "#a5d8ff",
               "suggestion")


def _row(key: str, now: float, after: float, sd: float, confidence: float) -> str:
    name, unit, decimals, better = METRIC_NAMES.get(key, (key, "", 3, ""))
    delta = after - now
    good = (better == "lower" and delta < 0) or (better == "higher" and delta > 0)
    bad = (better == "lower" and delta > 0) or (better == "higher" and delta < 0)
    colour = OK if good else DANGER if bad else "inherit"
    sure = f"{round(100 * confidence)}&nbsp;%" if math.isfinite(confidence) else "—"
    cell = "style='white-space:nowrap;padding-left:4px'"
    return (f"<tr><td>{esc(name)} <span style='color:{MUTED}'>{esc(unit)}</span></td><td {cell}>"
            f"{now:.{decimals}f}</td><td {cell}><b style='color:{colour}'>{after:.{decimals}f}</b>"
            f"<span style='color:{MUTED}'> ±{sd:.{decimals}f}</span></td><td {cell}>{sure}</td></tr>")


def _check_html(assist: Assist, walked: int) -> str:
    p = assist.pending
    if p is not None:
        return box(f"<span style='color:{MUTED}'>Checking <b style='color:inherit'>{esc(p.change)}</b> (v{p.version})"
                   f": {min(walked, assist.strides)} of {assist.strides} strides walked on it…</span>", "#f8f9fa",
                   "#dee2e6", "suggestion-check")
    v: Verdict | None = assist.verdict
    if v is None:
        return ""
    if v.worse:
        return box(f"<b style='color:{DANGER}'>⚠ {esc(v.text())}</b><div>Revert pushes the settings before it.</div>",
                   "#fff5f5", "#ffc9c9", "suggestion-check")
    return box(f"<span style='color:{OK}'>✔</span> {esc(v.text())}", "#ebfbee", "#b2f2bb", "suggestion-check")
