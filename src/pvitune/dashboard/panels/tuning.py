"""The Tune tab's push: undo/redo, revert, push, restore an earlier version: what the edit changes (knob settings
or curve points), whether the device's rules accept it, and what the device said. It also builds the tab's Knobs
and Suggestions sections (`KnobsPanel`, `SuggestionsPanel`) over one `KnobDraft`, and drives them.

The push sends only the edited curves with `expected_version` = the version the edit started from. If someone
else changed the device in between, the device refuses (stale version) and the edit is kept; "Rebase" re-targets it
onto the device's current version after the clinician has looked at what changed. Pushes go through
`ConfigPusher`: one per click, disabled from the click to the device's answer, recorded in the active profile
(a knob change with its knob values as the note: "push-off +15 %").
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

import viser
from typing_extensions import override

from ...tuning.knobs import KnobSettings
from ..access import VIEWER_REASON
from ..config_pusher import ConfigPusher, Push
from ..curve_draft import CURVE_TITLES, Change, CurveDraft, Curves, point_name
from ..device_session import Frame
from ..handles import set_value
from ..knob_draft import KnobDraft
from ..layout import PanelContext
from ..panel import Panel
from ..style import DANGER, MUTED, OK, WARNING, box, esc
from . import tune_tab
from .knobs import KnobsPanel
from .suggestions import SuggestionsPanel

MAX_LISTED_CHANGES = 8
MAX_LISTED_PROBLEMS = 6
NO_VERSION = "(choose a version)"


class TuningControls(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        self._session = ctx.session
        self._access = ctx.access
        self.pusher = ConfigPusher(ctx.session, ctx.calibration.keeper if ctx.calibration is not None else None)
        self.knobs: KnobDraft | None = None
        """The knob settings over the session's draft (once the device's config arrived)."""
        self.knob_panel = KnobsPanel(ctx, lambda: self.knobs)
        self.suggestions = SuggestionsPanel(ctx, lambda: self.knobs, self.pusher, self.push_knobs)
        gui = ctx.server.gui
        with ctx.layout.add_tab("Tune"), gui.add_folder(None, order=tune_tab.PUSH):
            self._history = gui.add_button_group("Edit", ("↶ Undo", "↷ Redo", "Revert"))
            self._summary = gui.add_html("")
            self._rebase = gui.add_button("Rebase my edits onto the device's config", color="yellow",
                                          icon=viser.Icon.REFRESH, visible=False)
            self._push = gui.add_button("Push to device", color="green", icon=viser.Icon.SEND, disabled=True)
            self._result = gui.add_html("")
        with ctx.layout.add_tab("Tune"), gui.add_folder("Earlier versions", expand_by_default=False,
                                                        order=tune_tab.EARLIER_VERSIONS):
            self._version = gui.add_dropdown("Version", (NO_VERSION,), hint="A config the device ran during this visit")
            self._version_diff = gui.add_html("")
            self._restore = gui.add_button("Restore this version (one push)", color="orange", icon=viser.Icon.HISTORY,
                                           disabled=True)
        self._history.on_click(self._on_history)
        self._rebase.on_click(lambda _e: self._draft_op(CurveDraft.rebase))
        self._push.on_click(lambda _e: self.push())
        self._restore.on_click(lambda _e: self.restore(self._chosen_version()))
        self._drawn: tuple[object, ...] | None = None
        self._refusal: tuple[str, int] | None = None
        """A push refused before sending (local validation), and `draft.edits` when it came: the next edit hides
        it. Written by the push (a callback), drawn by `refresh`."""

    def _draft_op(self, op: Callable[[CurveDraft], object]) -> None:
        draft = self._session.draft
        if draft is not None and self._access.can_tune:
            op(draft)

    def _on_history(self, event: viser.GuiEvent) -> None:
        value = event.target.value
        knobs = self.knobs
        if "Revert" in value and knobs is not None:
            self._draft_op(lambda _draft: knobs.revert())  # the curves and the HVC gain, one undo step
            return
        self._draft_op(CurveDraft.undo if "Undo" in value else CurveDraft.redo if "Redo" in value
                       else CurveDraft.revert)

    # ------------------------------------------------------------------ actions (callbacks, tests)
    def push(self) -> None:
        """Validate locally, then one push of the edited curves (ignored while one is unanswered or when there is
        nothing to push: a double click is one push)."""
        draft = self._session.draft
        if draft is None or not self._access.can_tune or self.pusher.busy:
            return
        knobs = self.knobs
        if knobs is not None:
            knobs.sync()
            if knobs.pending:
                self.push_knobs(knobs.change(), knobs.settings)
                return
        changes = draft.changes()
        if not changes or not self._valid(draft):
            return
        self.pusher.push(draft.partial_config(), draft.base_version, draft.device_config, _describe(changes))

    def push_knobs(self, note: str, settings: KnobSettings) -> str | None:
        """Move the knobs to `settings` and push them (one push, `note` in the profile's history); the problem
        when nothing was sent. The one way a knob change reaches the device: the Push button, a suggestion's Accept
        and a Revert all come here, each from a click."""
        draft, knobs = self._session.draft, self.knobs
        if draft is None or knobs is None or not self._access.can_tune:
            return "Not connected to the device's configuration yet."
        if self.pusher.busy:
            return "The previous push has no answer yet: wait for it."
        if settings != knobs.settings:
            problem = knobs.set_all(settings, gesture="suggestion")
            if problem:
                return problem
        if not knobs.pending:
            return "Nothing to push: the device runs these settings."
        if not self._valid(draft):
            return "Not sent: the device would refuse these values."
        partial = {**(draft.partial_config() if draft.changed_curves() else {}), **knobs.emg_partial()}
        result = self.pusher.push(partial, draft.base_version, draft.device_config, note, knobs=knobs.settings)
        return None if result.ok else result.message

    def _valid(self, draft: CurveDraft) -> bool:
        """The device's rules accept the draft; else the refusal is shown until the next edit."""
        problems = draft.problems()
        if problems:
            self._refusal = (_refused("Not sent: the device would refuse these values.", "",
                                      _named(problems, draft.curves)), draft.edits)
            return False
        self._refusal = None
        return True

    def restore(self, version: int | None) -> None:
        """Push the whole config the device ran as `version` (its diff was shown when it was chosen)."""
        draft = self._session.draft
        old = self._session.versions.get(version) if version is not None else None
        if draft is None or old is None or not self._access.can_tune or self.pusher.busy:
            return
        self.pusher.push(old, draft.device_version, draft.device_config, f"restore v{version}")

    def _chosen_version(self) -> int | None:
        text = self._version.value
        return int(text[1:].split()[0]) if text.startswith("v") else None

    # ------------------------------------------------------------------ drawing (the refresh thread)
    @override
    def observe(self, frame: Frame) -> None:
        draft = self._session.draft
        if self.knobs is None and draft is not None:
            self.knobs = KnobDraft(draft)
        self.suggestions.observe(frame)

    @override
    def refresh_scene(self, frame: Frame) -> None:
        self.knob_panel.refresh_scene(frame)
        self.suggestions.refresh_scene(frame)

    @override
    def close(self) -> None:
        self.knob_panel.close()
        self.suggestions.close()

    @override
    def refresh(self, frame: Frame) -> None:
        self.knob_panel.refresh(frame)
        self.suggestions.refresh(frame)
        draft = self._session.draft
        if draft is None:
            self._summary.content = box(f"<span style='color:{MUTED}'>Waiting for the device's configuration…</span>")
            self._push.disabled = True
            return
        last = self.pusher.last
        busy = self.pusher.busy
        refusal = self._refusal
        self._result.content = (refusal[0] if refusal is not None and refusal[1] == draft.edits
                                else _push_html(last, frame.config_version, draft.curves) if last is not None else "")
        self._refresh_versions(draft, frame, busy)
        knobs = self.knobs
        knob_change = knobs.change() if knobs is not None and knobs.pending else None
        key = (draft.revision, frame.connected, busy, knob_change)
        if key == self._drawn:
            return
        self._drawn = key
        changes = draft.changes()
        problems = draft.problems() if changes else {}
        self._summary.content = _summary(draft, changes, _named(problems, draft.curves), self._access.can_tune,
                                         knob_change)
        self._rebase.visible = draft.stale and self._access.can_tune
        self._rebase.label = f"Rebase my edits onto the device's v{draft.device_version}"
        if busy:
            self._push.disabled = True
            self._push.label = "Pushing… (waiting for the device's answer)"
        else:
            self._push.disabled = not ((changes or knob_change) and not problems and frame.connected
                                       and self._access.can_tune)
            self._push.label = (f"Push {knob_change} to device" if knob_change else
                                f"Push {len(changes)} change{'s' if len(changes) != 1 else ''} to device"
                                if changes else "Push to device (nothing changed)")

    def _refresh_versions(self, draft: CurveDraft, frame: Frame, busy: bool) -> None:
        current = draft.device_version
        options = tuple(f"v{v}" + (" (running now)" if v == current else "")
                        for v in self._session.versions.versions()) or (NO_VERSION,)
        if tuple(self._version.options) != options:
            chosen = self._chosen_version()
            self._version.options = options
            keep = next((o for o in options if chosen is not None and o.split()[0] == f"v{chosen}"), options[0])
            set_value(self._version, keep)
        version = self._chosen_version()
        diff = self._session.versions.diff(draft.device_config, version) if version is not None else None
        if version is None or diff is None:
            html, can = "", False
        elif version == current:
            html, can = f"<span style='color:{MUTED}'>v{version} is what the device runs now.</span>", False
        elif not diff:
            html, can = f"<span style='color:{MUTED}'>v{version} has the same values as v{current}.</span>", False
        else:
            html = (f"Restoring <b>v{version}</b> changes on the device (now v{current}): "
                    f"<b>{esc(', '.join(diff))}</b>. It is one push, recorded in the profile.")
            can = True
        self._version_diff.content = box(html, "#fff9db", "#ffe066", "restore-diff") if html else ""
        self._restore.label = f"Restore v{version} (one push)" if can else "Restore this version (one push)"
        self._restore.disabled = not (can and frame.connected and not busy and self._access.can_tune)


def _describe(changes: list[Change]) -> str:
    """The history's note for a push of these changes: the curves and their first changed points."""
    by_curve: dict[str, list[str]] = {}
    for c in changes:
        by_curve.setdefault(c.curve, []).append(c.text)
    parts = [f"{CURVE_TITLES[curve]} {'; '.join(lines[:3])}" + (f" (+{len(lines) - 3} more)" if len(lines) > 3 else "")
             for curve, lines in by_curve.items()]
    return "tuning: " + " | ".join(parts)


def _named(problems: Mapping[str, str], curves: Curves) -> dict[str, str]:
    return {point_name(path, curves): problem for path, problem in problems.items()}


def _push_html(push: Push, running: int | None, curves: Curves) -> str:
    """The latest push as the clinician must read it: pending, not confirmed, applied (and kept), refused. Cleared
    once the device runs another version than the one it applied."""
    sent = time.strftime("%H:%M:%S", time.localtime(push.delivery.started))
    delivery = push.delivery
    if delivery.state == "sending":
        return box(f"Pushing {esc(push.what)} (sent at {sent})…", "#f8f9fa", "#dee2e6", "push-result")
    if delivery.state == "not_confirmed":
        return box(f"<b style='color:{WARNING}'>⚠ Push not confirmed</b> (sent at {sent}): no answer from the device "
                   f"yet, the link may be down. Re-sending the same request (attempt {delivery.attempts}); the device "
                   "applies it at most once. Push stays disabled until the device answers.", "#fff9db", "#ffe066",
                   "push-result")
    reply = delivery.reply
    assert reply is not None
    if not reply.ok:
        return _refused(f"Device refused the push (sent against v{push.base_version}) at {sent}.", reply.message,
                        _named(reply.fields, curves))
    version = push.applied_version
    if running is not None and version is not None and running != version:
        return ""  # the device moved on: "applied v5" would mislead
    late = " (its first answer was lost on the link; the device applied it once)" if delivery.duplicate else ""
    kept = push.kept
    keep = (f"<div style='color:{MUTED}'>Keeping it in the profile…</div>" if kept is None else
            f"<div style='color:{OK if kept.ok else WARNING}'>{'✔' if kept.ok else '⚠'} {esc(kept.message)}</div>")
    return box(f"<span style='color:{OK}'>✔</span> <b>Device applied config v{esc(version)}</b> at {sent}: "
               f"{esc(push.what)}{late}.{keep}", "#ebfbee", "#b2f2bb", "push-result")


def _summary(draft: CurveDraft, changes: list[Change], problems: dict[str, str], can_tune: bool,
             knob_change: str | None = None) -> str:
    parts = [] if can_tune else [f"<div data-testid='viewer-reason' style='color:{WARNING}'>{esc(VIEWER_REASON)}"
                                 "</div>"]
    if draft.stale:
        parts.append(f"<div style='color:{WARNING}'><b>The device's config changed</b> (now v{draft.device_version}"
                     f") since this edit started on v{draft.base_version}; a push will be refused until you "
                     "rebase.</div>")
    if knob_change is not None:
        moved = f" (moves {len(changes)} curve point{'s' if len(changes) != 1 else ''})" if changes else ""
        parts.append(f"<b>Knob change</b> vs device v{draft.device_version} (not pushed yet): "
                     f"<b>{esc(knob_change)}</b>{moved}")
    elif not changes:
        parts.append(f"<span style='color:{MUTED}'>No edits: the chart shows what the device runs "
                     f"(config v{draft.device_version}).</span>")
    else:
        by_curve: dict[str, list[str]] = {}
        for c in changes:
            by_curve.setdefault(c.curve, []).append(c.text)
        items = []
        for curve, lines in by_curve.items():
            shown = "".join(f"<li>{esc(t)}</li>" for t in lines[:MAX_LISTED_CHANGES])
            more = f"<li>… and {len(lines) - MAX_LISTED_CHANGES} more</li>" if len(lines) > MAX_LISTED_CHANGES else ""
            items.append(f"<b>{esc(CURVE_TITLES[curve])}</b><ul style='margin:0 0 2px 0;padding-left:18px'>"
                         f"{shown}{more}</ul>")
        parts.append(f"<b>{len(changes)} change{'s' if len(changes) != 1 else ''}</b> vs device "
                     f"v{draft.device_version} (not pushed yet):" + "".join(items))
    if problems:
        parts.append(_problem_list("The device would refuse this:", problems))
    edited = bool(changes or knob_change)
    return box("".join(parts), "#fff9db" if edited else "#f8f9fa", "#ffe066" if edited else "#dee2e6",
               "tune-summary")


def _problem_list(title: str, fields: Mapping[str, str]) -> str:
    rows = "".join(f"<li>{esc(k)}: {esc(v)}</li>" for k, v in list(fields.items())[:MAX_LISTED_PROBLEMS])
    more = f"<li>… and {len(fields) - MAX_LISTED_PROBLEMS} more</li>" if len(fields) > MAX_LISTED_PROBLEMS else ""
    return (f"<div style='color:{DANGER}'><b>{esc(title)}</b><ul style='margin:0;padding-left:18px'>{rows}{more}"
            "</ul></div>")


def _refused(title: str, error: str, fields: Mapping[str, str]) -> str:
    inner = f"<b style='color:{DANGER}'>✘ {esc(title)}</b>"
    if error:
        inner += f"<div>{esc(error)}</div>"
    if fields:
        inner += _problem_list("Fields:", fields)
    inner += f"<div style='color:{MUTED}'>Your edits are kept; the device keeps its config.</div>"
    return box(inner, "#fff5f5", "#ffc9c9", "push-result")
