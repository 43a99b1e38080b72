"""The Calibrate tab: the three guided calibrations (phase, rest + MVA, co-contraction), one sub-tab each.

Each shows what to do now (a big prompt and countdown the patient can read from the treadmill), progress, live
feedback while recording, the quality figures and figures to check, and Accept (push to the device with the version
this dashboard last saw; the device's acknowledgement or refusal with its field errors is shown) or Redo. The
wizard's settings (strides, contractions, seconds, thresholds) sit under it and are kept in the active profile.
Logic lives in `CalibrationRunner` and the `pvitune.wizards` engines; this module only draws and forwards clicks.
"""

from __future__ import annotations

import time
from dataclasses import fields, replace
from typing import Any

import viser

from ...profiles import CalibrationSteps
from ...wizards import MUSCLES, MvaWizard, StepView
from ..calibration_runner import KINDS, AcceptResult, CalibrationRunner
from ..device_session import Frame
from ..layout import PanelContext
from ..profile_keeper import ProfileKeeper
from ..style import DANGER, MUTED, OK, WARNING, badge, box, esc
from .calibration_plots import CocontractionPlot, MvaPlots, PhasePlots

PLOT_PERIOD_S = 0.25
"""Live figures are redrawn at most this often while recording (the status line every refresh)."""
TITLES = {"phase": "1 · Phase", "mva": "2 · MVA", "cocontraction": "3 · Co-contraction"}
SETTING_LABELS: dict[str, dict[str, tuple[str, str]]] = {
    "phase": {"strides_min": ("Strides: at least", "the fit needs at least 10"),
              "strides_max": ("Strides: stop at", "recording stops here"),
              "heel_threshold": ("Heel threshold (× BW)", "heel pressure that counts a heel strike")},
    "mva": {"contractions": ("Contractions / muscle", "the paper uses 5"),
            "contract_s": ("Contract (s)", "each 'contract!' prompt"),
            "relax_s": ("Relax (s)", "pause between contractions"),
            "rest_s": ("Rest first (s)", "quiet rest for the baseline")},
    "cocontraction": {"walk_s": ("Walk (s)", "passive walk; the paper uses 30 s"),
                      "threshold": ("Dominance threshold", "× MVA; the paper uses 0.5")},
}
"""Setting field -> (label, hint) in each wizard's section of `CalibrationSteps`."""
STEP_COLOURS = {"idle": MUTED, "walking": "#1c7ed6", "rest": "#1c7ed6", "relax": OK, "contract": DANGER,
                "review": WARNING, "failed": DANGER, "done": OK}
PROMPT_STYLES = {"CONTRACT!": ("#fff5f5", DANGER), "relax": ("#ebfbee", OK), "REST": ("#e7f5ff", "#1864ab"),
                 "WALK": ("#e7f5ff", "#1864ab")}


def calibration_panels(keeper: ProfileKeeper) -> tuple:
    """The Calibrate and Profiles panel factories sharing one profile keeper (for `DashboardApp(extra_panels=)`)."""
    from .profiles import ProfilesPanel

    return (lambda ctx: CalibratePanel(ctx, keeper), lambda ctx: ProfilesPanel(ctx, keeper))


def shared_runner(ctx: PanelContext, keeper: ProfileKeeper) -> CalibrationRunner:
    """One runner per dashboard, whichever panel asks first."""
    return ctx.shared.setdefault("calibration_runner", CalibrationRunner(ctx.session, keeper))


class _WizardSection:
    """Status, progress, buttons, result and settings of one wizard (the figures are the kind's own)."""

    def __init__(self, gui: viser.GuiApi, kind: str, runner: CalibrationRunner, keeper: ProfileKeeper) -> None:
        self.kind, self.runner, self.keeper = kind, runner, keeper
        self.status = gui.add_html("")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.start = gui.add_button("Start", color="blue", icon=viser.Icon.PLAYER_PLAY)
        self.finish = gui.add_button("Calibrate now", color="teal", icon=viser.Icon.CHECK, visible=False)
        self.cancel = gui.add_button("Cancel", color="gray", icon=viser.Icon.X, visible=False)
        self.accept = gui.add_button("Accept and push to device", color="green", icon=viser.Icon.SEND,
                                     visible=False)
        self.result = gui.add_html("")
        self.start.on_click(lambda _e: self._act(lambda: self.runner.start(kind)))
        self.finish.on_click(lambda _e: self._act(lambda: self.runner.finish(kind)))
        self.cancel.on_click(lambda _e: self._act(lambda: self.runner.cancel(kind)))
        self.accept.on_click(lambda _e: self.runner.accept(kind))
        self.message: str = ""

    def _act(self, action) -> None:
        problem = action()
        self.message = box(f"<b style='color:{DANGER}'>Could not start:</b> {esc(problem)}", "#fff5f5", "#ffc9c9") \
            if problem else ""

    def add_settings(self, gui: viser.GuiApi) -> None:
        section = getattr(CalibrationSteps(), self.kind)
        self.inputs: dict[str, Any] = {}
        with gui.add_folder("Steps (kept in the profile)", expand_by_default=True):
            for f in fields(section):
                lo, hi = f.metadata["range"]
                label, hint = SETTING_LABELS[self.kind][f.name]
                whole = isinstance(f.default, int)
                handle = gui.add_number(label, f.default, min=lo, max=hi, step=1 if whole else 0.01 if hi <= 1
                                        else 0.5, hint=f"{hint} ({lo:g}..{hi:g} {f.metadata['unit']})")
                handle.on_update(lambda e: self._on_setting(e))
                self.inputs[f.name] = handle
            self.settings_note = gui.add_html("")
        self._settings_revision = -1

    def _on_setting(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return  # the refresh following the profile, not the clinician
        steps = self.keeper.steps
        section = replace(getattr(steps, self.kind), **{k: type(getattr(getattr(steps, self.kind), k))(h.value)
                                                         for k, h in self.inputs.items()})
        outcome = self.keeper.set_steps(replace(steps, **{self.kind: section}))
        colour = MUTED if outcome.ok else DANGER
        detail = "".join(f"<br><code>{esc(k)}</code>: {esc(v)}" for k, v in outcome.fields.items())
        self.settings_note.content = (f"<div data-testid='settings-{self.kind}' style='color:{colour};font-size:0.82em'>"
                                      f"{esc(outcome.message)}{detail}</div>")

    def refresh_settings(self, recording: bool) -> None:
        section = getattr(self.keeper.steps, self.kind)
        if self.keeper.revision != self._settings_revision:
            self._settings_revision = self.keeper.revision
            for name, handle in self.inputs.items():
                value = getattr(section, name)
                if handle.value != value:
                    handle.value = value
            who = self.keeper.active
            if who is None:
                note = "No profile loaded: these settings are used now but not kept (Profiles tab)."
            elif self.keeper.pending:
                note = f"Kept in {who.user.display_name}'s profile; unsaved (saved with the next accepted " \
                       "calibration, or Profiles ▸ Save)."
            else:
                note = f"Kept in {who.user.display_name}'s profile. They apply at the next Start."
            self.settings_note.content = (f"<div data-testid='settings-{self.kind}' style='color:{MUTED};"
                                          f"font-size:0.82em'>{esc(note)}</div>")
        for handle in self.inputs.values():
            handle.disabled = recording

    def refresh(self, view: StepView | None, title: str, busy: str | None, connected: bool) -> None:
        step = view.step if view else "idle"
        recording = view is not None and step not in ("idle", "review", "failed", "done")
        other_busy = busy is not None and busy != self.kind
        self.status.content = _status_html(self.kind, view, title) + self.message
        self.progress.value = 100.0 * (view.progress if view else 0.0)
        self.progress.color = "green" if step == "done" else "red" if step == "failed" else "blue"
        self.start.visible = not recording
        self.start.label = "Start" if step == "idle" else "Redo: record again"
        self.start.disabled = other_busy or not connected
        self.finish.visible = bool(view and view.can_finish)
        self.cancel.visible = recording
        self.accept.visible = bool(view and view.can_accept)
        self.accept.disabled = not connected
        result: AcceptResult | None = self.runner.results.get(self.kind)
        self.result.content = _result_html(self.kind, view, result)
        self.refresh_settings(recording)


def _status_html(kind: str, view: StepView | None, title: str) -> str:
    step = view.step if view else "idle"
    head = f"<b>{esc(view.title if view else title)}</b> {badge(step, STEP_COLOURS.get(step, MUTED))}"
    instruction = view.instruction if view else _IDLE[kind]
    inner = f"{head}<div style='margin-top:3px'>{esc(instruction)}</div>"
    if view and view.prompt:
        bg, fg = PROMPT_STYLES.get(view.prompt, ("#f1f3f5", "#212529"))
        count = f" {view.seconds_left:.0f} s" if view.seconds_left is not None else ""
        inner += (f"<div data-testid='wizard-prompt' style='background:{bg};border:2px solid {fg};color:{fg};"
                  f"border-radius:8px;text-align:center;font-size:2.1em;font-weight:800;padding:4px;margin:6px 0'>"
                  f"{esc(view.prompt)}{count}</div>")
    if view and view.progress_text:
        inner += f"<div style='font-weight:600'>{esc(view.progress_text)}</div>"
    if view and view.error and step == "failed":
        inner += f"<div style='color:{DANGER};margin-top:3px'><b>✘ {esc(view.error)}</b></div>"
    return box(inner, "#f8f9fa", "#dee2e6", f"wizard-{kind}-status")


_IDLE = {
    "phase": "Walk 10-20 strides in passive mode; the CPC fit centres and scales the tibia's phase portrait and "
             "learns the phi -> gait % map. Press Start.",
    "mva": "Rest, then maximal plantar- and dorsiflexion contractions with countdown prompts. Press Start.",
    "cocontraction": "A passive walk; the slopes of u_p against u_d where one muscle dominates give m_GAS, m_TA "
                     "and their bisector m0. Run the MVA first. Press Start.",
}


def _figures(kind: str, r: dict) -> str:
    if kind == "phase":
        cv = r["cv_mean_error_pct"]
        verdict, colour = (("good", OK) if cv <= 3 else ("usable", WARNING) if cv <= 6 else ("poor", DANGER))
        rows = [("Strides used", f"{r['strides']}" + (f" ({r['excluded_strides']} odd left out)"
                                                       if r.get("excluded_strides") else "")),
                ("Cross-validated error", f"<b style='color:{colour}'>{cv:.2f} %</b> mean, "
                                          f"{r['cv_max_error_pct']:.1f} % max · {verdict}"),
                ("Fit error", f"{r['mean_error_pct']:.2f} % mean, {r['max_error_pct']:.1f} % max"),
                ("Monotonicity", f"φ runs backwards at most {100 * r['reversal_fraction']:.1f} % of a turn "
                                 "(refused above 20 %)"),
                ("CPC", f"x0 {r['x0_deg']:.2f}°, y0 {r['y0_dps']:.1f} °/s, k {r['k_s']:.4f} s"),
                ("Stride", f"{r['stride_s']:.2f} s")]
    elif kind == "mva":
        rows = [("MVA GAS", f"<b>{r['mva_gas']:.4g}</b> · peaks {_peaks(r['peaks_gas'], r['mva_gas'])}"),
                ("MVA TA", f"<b>{r['mva_ta']:.4g}</b> · peaks {_peaks(r['peaks_ta'], r['mva_ta'])}"),
                ("Rest baseline", f"GAS {r['rest_gas']:.4g}, TA {r['rest_ta']:.4g}")]
    else:
        rows = [("m_GAS", f"<b>{r['m_gas']:.4g}</b> ({r['gas_samples']} GAS-dominant samples)"),
                ("m_TA", f"<b>{r['m_ta']:.4g}</b> ({r['ta_samples']} TA-dominant samples)"),
                ("m0 (bisector)", f"<b>{r['m0']:.4g}</b>"), ("Walk", f"{r['samples']} samples")]
    cells = "".join(f"<tr><td style='color:{MUTED};padding-right:8px;vertical-align:top'>{esc(k)}</td><td>{v}</td>"
                    "</tr>" for k, v in rows)
    return f"<table style='border-collapse:collapse'>{cells}</table>"


def _peaks(peaks: list[float], best: float) -> str:
    """Each contraction's peak; the best in bold, weak ones (< 70 % of the best) in amber."""
    out = []
    for k, p in enumerate(peaks):
        style = "font-weight:700" if p == best else f"color:{WARNING}" if p < 0.7 * best else ""
        out.append(f"<span style='{style}'>{k + 1}: {p:.3g}</span>")
    return " ".join(out)


def _result_html(kind: str, view: StepView | None, result: AcceptResult | None) -> str:
    parts = []
    if view and view.result:
        parts.append(_figures(kind, view.result))
    if result is not None:
        if result.ok:
            parts.append(f"<div data-testid='wizard-ack' style='color:{OK}'><b>✔ {esc(result.message)}</b></div>")
        else:
            fields = "".join(f"<li><code>{esc(k)}</code>: {esc(v)}</li>" for k, v in result.fields.items())
            parts.append(f"<div data-testid='wizard-refusal' style='color:{DANGER}'><b>✘ {esc(result.message)}</b>"
                         + (f"<ul style='margin:0;padding-left:18px'>{fields}</ul>" if fields else "")
                         + f"<span style='color:{MUTED}'>The result is kept here: Accept again after fixing "
                           "the cause.</span></div>")
        if result.profile is not None:
            colour = OK if result.profile.ok else WARNING
            parts.append(f"<div style='color:{colour}'>{'✔' if result.profile.ok else '⚠'} "
                         f"{esc(result.profile.message)}</div>")
    if view and view.step == "done" and kind != "mva":
        parts.append(f"<div style='color:{MUTED}'>The device stays in passive: choose the mode above when ready.</div>")
    if not parts:
        return ""
    return box("".join(parts), "#ffffff", "#dee2e6", f"wizard-{kind}-result")


class CalibratePanel:
    """The Calibrate tab: one sub-tab per wizard."""

    def __init__(self, ctx: PanelContext, keeper: ProfileKeeper) -> None:
        self.runner = shared_runner(ctx, keeper)
        self.keeper = keeper
        gui = ctx.server.gui
        with ctx.layout.add_tab("Calibrate", viser.Icon.TARGET):
            self._intro = gui.add_html("")
            tabs = gui.add_tab_group()
            self.sections: dict[str, _WizardSection] = {}
            with tabs.add_tab(TITLES["phase"], viser.Icon.WALK):
                self.sections["phase"] = _WizardSection(gui, "phase", self.runner, keeper)
                self.phase_plots = PhasePlots(gui)
                self.sections["phase"].add_settings(gui)
            with tabs.add_tab(TITLES["mva"], viser.Icon.BARBELL):
                self.sections["mva"] = _WizardSection(gui, "mva", self.runner, keeper)
                self._redo_pick = gui.add_dropdown("Contraction", ("GAS 1",), hint="pick a weak one to redo")
                self._redo = gui.add_button("Redo this contraction", color="orange", icon=viser.Icon.REFRESH,
                                            disabled=True)
                self._redo.on_click(lambda _e: self._on_redo())
                self.mva_plots = MvaPlots(gui)
                self.sections["mva"].add_settings(gui)
            with tabs.add_tab(TITLES["cocontraction"], viser.Icon.CHART_DOTS):
                self.sections["cocontraction"] = _WizardSection(gui, "cocontraction", self.runner, keeper)
                self.co_plot = CocontractionPlot(gui)
                self.sections["cocontraction"].add_settings(gui)
        self._drawn_revision = -1
        self._last_plot = 0.0

    def _on_redo(self) -> None:
        muscle, k = self._redo_pick.value.split()
        problem = self.runner.redo_contraction(muscle, int(k) - 1)
        self.sections["mva"].message = box(f"<b style='color:{DANGER}'>{esc(problem)}</b>") if problem else ""

    def observe(self, frame: Frame) -> None:
        self.runner.observe(frame)

    def refresh(self, frame: Frame) -> None:
        busy = self.runner.recording
        for kind in KINDS:
            self.sections[kind].refresh(self.runner.view(kind), _wizard_title(kind), busy, frame.connected)
        self._intro.content = _intro_html(self.keeper, busy)
        mva = self.runner.wizard("mva")
        options = tuple(f"{m} {k + 1}" for m in MUSCLES for k in range(self.keeper.steps.mva.contractions
                                                                        if not isinstance(mva, MvaWizard)
                                                                        else mva.steps.contractions))
        if tuple(self._redo_pick.options) != options:
            self._redo_pick.options = options
        self._redo.disabled = not (isinstance(mva, MvaWizard) and mva.step in ("review", "failed")) or busy is not None
        now = time.monotonic()
        changed = self.runner.revision != self._drawn_revision
        if changed and isinstance(mva, MvaWizard) and mva.step == "review" and mva.result is not None:
            self._redo_pick.value = _weakest(mva)
        if changed or (busy is not None and now - self._last_plot >= PLOT_PERIOD_S):
            self._drawn_revision, self._last_plot = self.runner.revision, now
            self.phase_plots.draw(self.runner.wizard("phase"))
            self.mva_plots.draw(self.runner.wizard("mva"))
            self.co_plot.draw(self.runner.wizard("cocontraction"))


def _weakest(mva: MvaWizard) -> str:
    """The contraction furthest below its muscle's MVA (what a clinician would redo first), e.g. `TA 3`."""
    r = mva.result
    ratios = [(p / r.mva_gas, f"GAS {k + 1}") for k, p in enumerate(r.peaks_gas)]
    ratios += [(p / r.mva_ta, f"TA {k + 1}") for k, p in enumerate(r.peaks_ta)]
    return min(ratios)[1]


def _wizard_title(kind: str) -> str:
    return {"phase": "Phase calibration (CPC)", "mva": "Rest baseline and MVA",
            "cocontraction": "Co-contraction (m_GAS, m_TA)"}[kind]


def _intro_html(keeper: ProfileKeeper, busy: str | None) -> str:
    who = keeper.active
    patient = (f"Results are pushed to the device and kept in <b>{esc(who.user.display_name)}</b>'s profile."
               if who else f"<span style='color:{WARNING}'><b>No profile loaded</b>: results go to the device only "
                           "(Profiles tab to keep them).</span>")
    doing = f" Recording: <b>{esc(_wizard_title(busy))}</b>." if busy else ""
    return box(f"Order: phase, then MVA, then co-contraction. While recording the prosthesis is in "
               f"<b>passive</b>.{doing}<br>{patient}", "#f8f9fa", "#dee2e6", "calibrate-intro")
