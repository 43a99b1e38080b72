"""The Profiles tab: the active patient (calibrations, whether the device runs their config, unsaved changes, the
last pushes), save, apply to the device in one push, the patient's walking that chooses their reference, and
open / create / duplicate profiles of the directory.

A save another dashboard got in first is refused, never overwritten: the box turns red and offers "Reload and
reapply" (their file, with this dashboard's pending changes replayed on top) or "Drop my changes".
Logic lives in `ProfileKeeper`; this module only draws and forwards clicks.
"""

from __future__ import annotations

import datetime as dt
import threading
from collections.abc import Callable

import viser
from typing_extensions import override

from ...profiles import PatientReference, Profile
from ...reference import DEFAULT_DATASET, available_datasets, choose_reference, dataset, dimensionless_speed
from ...result import Result
from ..device_session import Frame
from ..handles import set_value
from ..layout import PanelContext
from ..panel import Panel
from ..patient_reference import ShownReference, profile_source, reference_label
from ..profile_keeper import ProfileKeeper
from ..still_true import StillTrue
from ..style import DANGER, MUTED, OK, WARNING, badge, box, esc

HISTORY_SHOWN = 6
NO_PROFILES = "(no profiles in this folder yet)"
USE_REFERENCE, REMOVE_REFERENCE = "Use for this patient", "Remove"
TYPICAL_LEG_M, TYPICAL_SPEED_M_S = 0.90, 0.80


class ProfilesPanel(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        calibration = ctx.require_calibration()
        self.keeper, self.runner = calibration.keeper, calibration.runner
        self.session = ctx.session
        gui = ctx.server.gui
        with ctx.layout.add_tab("Profiles", viser.Icon.ID):
            self._active = gui.add_html("")
            self._conflict_actions = gui.add_button_group("After a conflict", ("Reload and reapply",
                                                                                "Drop my changes"), visible=False)
            self._save = gui.add_button("Save profile", color="blue", icon=viser.Icon.DEVICE_FLOPPY)
            self._apply = gui.add_button("Apply profile to device (one push)", color="green", icon=viser.Icon.SEND)
            self._outcome = gui.add_html("")
            self._history = gui.add_html("")
            with gui.add_folder("Reference walking (how the patient walks)", expand_by_default=True):
                # No min/max: the profile's check refuses a bad value with a reason instead of a silent clamp.
                self._leg = gui.add_number("Leg length (m)", TYPICAL_LEG_M, step=0.01,
                                           hint="Greater trochanter to floor, 0.3 to 1.3 m")
                self._walk_speed = gui.add_number("Walking speed (m/s)", TYPICAL_SPEED_M_S, step=0.05,
                                                  hint="The patient's usual walking speed, 0.1 to 2.5 m/s")
                datasets = available_datasets()
                self._dataset = gui.add_dropdown("Data set", datasets, initial_value=DEFAULT_DATASET,
                                                 hint="The able-bodied data the curves and metrics are compared with")
                self._reference_choice = gui.add_html("")
                self._reference_ops = gui.add_button_group("Reference", (USE_REFERENCE, REMOVE_REFERENCE))
            with gui.add_folder("Open a profile", expand_by_default=True):
                self._pick = gui.add_dropdown("Profile", (NO_PROFILES,))
                self._open = gui.add_button_group("Open", ("Load", "Refresh list"))
            with gui.add_folder("New patient", expand_by_default=False):
                self._new_id = gui.add_text("User id", "", hint="a-z, 0-9 and '-': also the file name")
                self._new_name = gui.add_text("Display name", "")
                # No min/max: viser would clamp silently (-5 -> 20 kg); the profile's check refuses with a reason.
                self._new_mass = gui.add_number("Body mass (kg)", 75.0, step=0.5, hint="20 to 250 kg")
                self._create = gui.add_button("Create profile", icon=viser.Icon.USER_PLUS)
            with gui.add_folder("Duplicate the active profile", expand_by_default=False):
                self._dup_id = gui.add_text("New user id", "")
                self._duplicate = gui.add_button("Duplicate", icon=viser.Icon.COPY)
        self._save.on_click(lambda _e: self._do(self.keeper.save))
        self._apply.on_click(lambda _e: self._on_apply())
        self._conflict_actions.on_click(lambda e: self._do(
            self.keeper.reload_and_reapply if e.target.value == "Reload and reapply" else self.keeper.discard_changes))
        self._open.on_click(self._on_open)
        self._create.on_click(lambda _e: self._do(lambda: self.keeper.create(
            self._new_id.value, self._new_name.value, float(self._new_mass.value))))
        self._duplicate.on_click(lambda _e: self._do(lambda: self.keeper.duplicate(self._dup_id.value)))
        self._reference_ops.on_click(lambda e: self._do(lambda: self.keeper.set_reference(
            self.typed_reference() if e.target.value == USE_REFERENCE else None)))
        self._busy = threading.Lock()
        self._labels: dict[str, str] = {}
        """Dropdown label -> profile id, as last listed (by the refresh)."""
        self._relist = True
        """Read the folder again at the next refresh (the clinician asked, or a profile was saved)."""
        self._confirm_load: str | None = None
        self._confirm_apply: tuple[str, ...] | None = None
        """What the last Apply click warned it would overwrite; a second click with the same overwrites it."""
        self._can_tune = ctx.access.can_tune
        self._outcome_html = ""
        """The last action's result (written by callbacks, drawn by `refresh` while it still describes the
        device and the profile)."""
        self._outcome_still = StillTrue()
        self._drawn: tuple[object, ...] | None = None
        self._reference_for: tuple[object, ...] | None = None
        """The profile (id, reference) the fields were last filled from."""
        self._choice_drawn: tuple[object, ...] | None = None

    def typed_reference(self) -> PatientReference:
        """The reference fields as typed (checked when it goes into the profile)."""
        return PatientReference(float(self._leg.value), float(self._walk_speed.value), str(self._dataset.value))

    # ------------------------------------------------------------------ actions (viser's callback threads)
    def _do(self, action: Callable[[], Result]) -> None:
        if not self._busy.acquire(blocking=False):
            return
        try:
            self._show(action())
        finally:
            self._busy.release()

    def _show(self, result: Result) -> None:
        colour, mark, bg, border = (OK, "✔", "#ebfbee", "#b2f2bb") if result.ok else \
            (DANGER, "✘", "#fff5f5", "#ffc9c9")
        fields = "".join(f"<li><code>{esc(k)}</code>: {esc(v)}</li>" for k, v in result.fields.items())
        self._outcome_still = StillTrue()
        self._outcome_html = box(
            f"<span style='color:{colour}'><b>{mark}</b></span> {esc(result.message)} "
            f"<span style='color:{MUTED}'>({stamp()})</span>"
            + (f"<ul style='margin:0;padding-left:18px;color:{DANGER}'>{fields}</ul>" if fields else ""),
            bg, border, "profile-outcome")

    def _on_apply(self) -> None:
        """Apply, but first say what it would overwrite that is not in the profile (pushed tuning, edits not
        pushed): the clinician presses again to confirm."""
        if not self._can_tune:
            return
        at_risk = self.overwritten()
        if at_risk and self._confirm_apply != at_risk:
            self._confirm_apply = at_risk
            self._show(Result.refused("Not applied yet: this would overwrite tuning the profile does not hold: "
                                      + "; ".join(at_risk) + ". Save it first (Save profile), or press Apply again "
                                      "to overwrite it."))
            return
        self._confirm_apply = None
        self._do(lambda: self.keeper.apply_to_device(self.session.client))

    def overwritten(self) -> tuple[str, ...]:
        """What applying the profile would overwrite that is not saved in it."""
        out = []
        cfg = self.session.client.last_config
        diff = self.keeper.device_differences(cfg.get("config") if cfg else None) or []
        if diff:
            out.append("the device runs " + ", ".join(diff))
        draft = self.session.draft
        if draft is not None and draft.dirty:
            n = len(draft.changes())
            out.append(f"{n} edit{'s' if n != 1 else ''} not pushed (Tune tab)")
        return tuple(out)

    def _on_open(self, event: viser.GuiEvent) -> None:
        if event.target.value == "Refresh list":
            self._relist = True
            return
        user_id = self._labels.get(self._pick.value)
        if user_id is None:
            return
        pending, active = self.keeper.pending, self.keeper.active
        if pending and active is not None and self._confirm_load != user_id:
            self._confirm_load = user_id
            self._show(Result.refused(f"{len(pending)} unsaved change(s) of {active.user.id!r} would be lost: Save "
                                      "first, or press Load again to drop them."))
            return
        self._confirm_load = None
        self._do(lambda: self.keeper.load(user_id))

    # ------------------------------------------------------------------ drawing (the refresh thread)
    def _list_profiles(self) -> None:
        listing = self.keeper.listing()
        labels: dict[str, str] = {}
        for item in listing:
            if item.problem:
                label = f"{item.id} ⚠ cannot load: {item.problem}"
            else:
                cal = ", ".join(n for n, has in (("phase", item.has_phase), ("EMG", item.has_emg)) if has)
                label = f"{item.id} · {item.display_name}, {item.body_mass_kg:g} kg" + (f" · {cal}" if cal else "")
            labels[label] = item.id
        self._labels = labels
        options = tuple(labels) or (NO_PROFILES,)
        if tuple(self._pick.options) != options:
            self._pick.options = options
        active = self.keeper.active
        current = next((k for k, v in labels.items() if active and v == active.user.id), None)
        if current is not None:
            set_value(self._pick, current)

    @override
    def refresh(self, frame: Frame) -> None:
        active = self.keeper.active
        if not self._outcome_still.check((frame.config_version, active.user.id if active else None)):
            self._outcome_html = ""
        self._outcome.content = self._outcome_html
        key = (self.keeper.revision, self.runner.revision, frame.config_version, frame.connected,
               self._busy.locked(), self._confirm_apply)
        if self._relist or self._drawn is None or key[0] != self._drawn[0]:
            self._relist = False
            self._list_profiles()  # a save or create changed what the folder holds
        self._refresh_reference(active)
        if key == self._drawn:
            return
        self._drawn = key
        profile = self.keeper.active
        pending = self.keeper.pending
        self._active.content = _active_html(profile, self.keeper, frame)
        self._history.content = _history_html(profile)
        self._conflict_actions.visible = self.keeper.conflict is not None
        self._save.disabled = profile is None or not pending or self.keeper.conflict is not None
        self._save.label = (f"Save profile: {_short('; '.join(pending))}" if pending and profile is not None
                            else "Save profile (nothing unsaved)")
        self._apply.disabled = (profile is None or not frame.connected or self.runner.recording is not None
                                or not self._can_tune)
        self._apply.label = ("Apply anyway: overwrite the device's tuning" if self._confirm_apply else
                             "Apply profile to device (one push)")
        self._duplicate.disabled = profile is None


    def _refresh_reference(self, profile: Profile | None) -> None:
        """The fields follow the profile's reference when another profile is loaded or the reference changes (not
        at every other change, which would overwrite what is being typed); under them, what they would choose."""
        ref = profile.reference if profile is not None else None
        whose = (profile.user.id if profile else None, ref)
        if whose != self._reference_for:
            self._reference_for = whose
            shown = ref or PatientReference(TYPICAL_LEG_M, TYPICAL_SPEED_M_S)
            set_value(self._leg, shown.leg_length_m)
            set_value(self._walk_speed, shown.walking_speed_m_s)
            if shown.dataset in self._dataset.options:
                set_value(self._dataset, shown.dataset)
            self._reference_ops.visible = profile is not None  # viser cannot disable a button group
        typed = (self._leg.value, self._walk_speed.value, self._dataset.value, whose)
        if typed != self._choice_drawn:
            self._choice_drawn = typed
            self._reference_choice.content = _choice_html(float(self._leg.value), float(self._walk_speed.value),
                                                          str(self._dataset.value), profile)


def _choice_html(leg: float, speed: float, dataset_name: str, profile: Profile | None) -> str:
    """"v* 0.27 → Schwartz 2008 (children), Slow, v* 0.29" for the typed values, and what the profile holds."""
    try:
        v_star = dimensionless_speed(speed, leg)
        choice = choose_reference(v_star, dataset_name)
        typed = (f"<span data-testid='reference-choice'>{speed:.2f} m/s, leg {leg:.2f} m: "
                 f"<b>v* {v_star:.2f} → {esc(ShownReference(choice, '').name)}</b> (its v* "
                 f"{dataset(dataset_name).bands[choice.band].dimensionless_speed:.2f})</span>")
    except (ValueError, ZeroDivisionError):  # a leg length of 0 or less
        typed = f"<span style='color:{WARNING}'>Type a leg length and a walking speed.</span>"
    if profile is None:
        held = f"<span style='color:{MUTED}'>Load a profile to keep a reference in it.</span>"
    elif profile.reference is None:
        held = (f"<span style='color:{MUTED}'>The profile has none: the plots use the virtual patient's band, "
                "else slow walking.</span>")
    else:
        held = reference_label(ShownReference(profile.reference.choice, profile_source(profile.reference), True),
                               "profile-reference")
    return box(f"{typed}<br>{held}", "#f8f9fa", "#dee2e6", "reference-fields")


def _short(text: str, limit: int = 70) -> str:
    return text if len(text) <= limit else text[:limit - 1] + "…"


def stamp(when: dt.datetime | None = None) -> str:
    """Local wall-clock time for "at 14:02:11" in messages."""
    return (when or dt.datetime.now()).strftime("%H:%M:%S")


def _calibration_line(profile: Profile) -> str:
    cfg = profile.config
    parts = []
    if cfg.phase is not None:
        q = cfg.phase.info.get("quality") or {}
        fused = cfg.phase.method == "fused" and q.get("fused_cv_max_error_pct") is not None
        cv = q.get("fused_cv_mean_error_pct" if fused else "cv_mean_error_pct")
        error = (f", expected error {cv:.2f} % mean, {q['fused_cv_max_error_pct']:.1f} % max" if fused
                 else f", CV error {cv:.2f} %" if cv is not None else "")
        parts.append(badge("phase ✓", OK, title="phase calibration")
                     + f" {esc(cfg.phase.info.get('date', ''))}" + error)
    else:
        parts.append(badge("no phase calibration", WARNING, solid=False))
    if cfg.emg is not None:
        parts.append(badge("EMG ✓", OK) + f" {esc(profile.emg_info.get('date', ''))}, MVA GAS {cfg.emg.mva_gas:.3g}, "
                     f"TA {cfg.emg.mva_ta:.3g}; m0 {cfg.emg.m0:.3g}")
    else:
        parts.append(badge("no EMG calibration", WARNING, solid=False))
    return "<br>".join(parts)


def _active_html(profile: Profile | None, keeper: ProfileKeeper, frame: Frame) -> str:
    where = esc(keeper.store.directory)
    if profile is None:
        return box(f"<b>No active profile.</b> Open one below or create a new patient; calibrations and pushes are "
                   f"then kept in it.<br><span style='color:{MUTED}'>Folder: {where}</span>", "#fff9db", "#ffe066",
                   "profile-active")
    lines = [f"<b style='font-size:1.1em'>{esc(profile.user.display_name)}</b> ({esc(profile.user.id)}) · "
             f"{profile.body_mass_kg:g} kg · revision {profile.revision}",
             _calibration_line(profile)]
    diff = keeper.device_differences(frame.config)
    if not frame.connected or diff is None:
        lines.append(f"<span style='color:{MUTED}'>Device: not connected.</span>")
    elif not diff:
        lines.append(f"<span style='color:{OK}' data-testid='profile-device-match'><b>✔ The device (v"
                     f"{frame.config_version}) runs this profile's config.</b></span>")
    else:
        shown = ", ".join(diff[:5]) + (f" and {len(diff) - 5} more" if len(diff) > 5 else "")
        lines.append(f"<span style='color:{WARNING}'><b>The device (v{frame.config_version}) differs</b> in "
                     f"{esc(shown)}. Apply to push this profile.</span>")
    if keeper.pending:
        lines.append(f"<span style='color:{WARNING}'><b>Unsaved:</b> {esc('; '.join(keeper.pending))}</span>")
    if keeper.conflict:
        n = len(keeper.pending)
        lines.append(f"<div data-testid='profile-conflict' style='color:{DANGER}'><b>✘ Save refused: someone else "
                     "(another dashboard, or a hand edit) saved this profile since it was loaded.</b> Nothing was "
                     f"overwritten.<br><b>Reload and reapply</b>: their version plus your {n} unsaved change"
                     f"{'s' if n != 1 else ''}. <b>Drop my changes</b>: their version only.</div>")
    lines.append(f"<span style='color:{MUTED}'>File: {where}/{esc(profile.user.id)}.yaml</span>")
    border = "#ffc9c9" if keeper.conflict else "#ffe066" if keeper.pending else "#b2f2bb"
    return box("<br>".join(lines), "#ffffff", border, "profile-active")


def _history_html(profile: Profile | None) -> str:
    if profile is None or not profile.history:
        return ""
    rows = []
    for h in reversed(profile.history[-HISTORY_SHOWN:]):
        version = f"v{h.config_version}" if h.config_version is not None else ""
        changed = ", ".join(h.changed[:4]) + (" …" if len(h.changed) > 4 else "")
        rows.append(f"<tr><td style='white-space:nowrap;color:{MUTED};vertical-align:top'>{esc(h.at.replace('T', ' '))}"
                    f"</td><td style='vertical-align:top'>{badge(h.event, OK if h.event == 'push' else MUTED)} "
                    f"<b>{esc(version)}</b> {esc(h.note)}<br><span style='color:{MUTED}'>{esc(changed)}</span></td>"
                    "</tr>")
    more = len(profile.history) - HISTORY_SHOWN
    tail = f"<div style='color:{MUTED}'>… {more} earlier entries in the file</div>" if more > 0 else ""
    return box(f"<b>History</b> (newest first)<table style='border-collapse:collapse;'>"
               f"{''.join(rows)}</table>{tail}", "#f8f9fa", "#dee2e6", "profile-history")
