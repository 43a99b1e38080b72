"""The Knobs section of the Tune tab: the seven clinical knobs as sliders, and what a change is expected to do.

A knob move is an edit of the curve draft (`KnobDraft`), so it is previewed exactly as a dragged point is (the
orange curve in the chart, the orange dashed expected torque in the Ankle column) and pushed by the tab's one Push
button. Here, in words: the change, and its expected effect on the torque along the reference walking.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser
from typing_extensions import override

from ...reference import ReferenceChoice
from ...tuning.knobs import KNOBS, KnobSettings
from ..curve_draft import Curves
from ..device_session import Frame
from ..handles import set_value
from ..knob_draft import KnobDraft
from ..layout import PanelContext
from ..panel import Panel
from ..patient_reference import reference_label
from ..preview import expected_torque_per_kg, reference_kinematics
from ..style import DANGER, MUTED, WARNING, box, esc
from . import tune_tab

UNITS = {"%": "%", "% gait": "% of stride", "deg": "deg", "x": "×"}


def slider_label(name: str) -> str:
    spec = next(k for k in KNOBS if k.name == name)
    return f"{spec.label} ({UNITS.get(spec.unit, spec.unit)})"


@dataclass(frozen=True)
class Expected:
    """What curves are expected to do along the reference walking (paper Fig. 3c): peak plantarflexor torque and
    its gait %, and the torque's RMS difference from the reference."""

    peak_nm_per_kg: float
    peak_pct: float
    rmse_nm_per_kg: float


def expected(curves: Curves, choice: ReferenceChoice) -> Expected | None:
    kin = reference_kinematics(choice)
    tq = expected_torque_per_kg(curves, kin)
    if not np.all(np.isfinite(tq)):
        return None
    i = int(np.argmin(tq))
    return Expected(float(-tq[i]), float(kin.pct[i]), float(np.sqrt(np.mean((tq - kin.torque_nm_per_kg) ** 2))))


def preview_text(before: Expected | None, after: Expected | None, gain: tuple[float, float]) -> str:
    """The expected effect of a knob change in clinical words."""
    parts = []
    if before is not None and after is not None and before != after:
        parts.append(f"peak plantarflexor torque {before.peak_nm_per_kg:.2f} → <b>{after.peak_nm_per_kg:.2f} Nm/kg"
                     f"</b> (at {after.peak_pct:.0f} % of the stride), torque vs reference RMSE "
                     f"{before.rmse_nm_per_kg:.3f} → <b>{after.rmse_nm_per_kg:.3f} Nm/kg</b>")
    if gain[0] != gain[1]:
        parts.append(f"volitional (EMG) torque in PVI-HVC ×{gain[1] / gain[0]:.2f} (the curves do not change)")
    return "; ".join(parts)


class KnobsPanel(Panel):
    def __init__(self, ctx: PanelContext, knobs: Callable[[], KnobDraft | None]) -> None:
        self._knobs = knobs
        self._reference = ctx.shown_reference
        self._can_tune = ctx.access.can_tune
        gui = ctx.server.gui
        with ctx.layout.add_tab("Tune"), gui.add_folder("Knobs", order=tune_tab.KNOBS):
            self._basis = gui.add_html("")
            self._sliders = {k.name: gui.add_slider(slider_label(k.name), min=k.lo, max=k.hi, step=k.step,
                                                    initial_value=k.neutral, marks=(k.lo, k.neutral, k.hi),
                                                    hint=f"{k.help} (default {k.neutral:g})",
                                                    disabled=not self._can_tune)
                             for k in KNOBS}
            self._reset = gui.add_button("Back to what the device runs", icon=viser.Icon.ARROW_BACK_UP,
                                         disabled=True)
            self._preview = gui.add_html("")
        for name, slider in self._sliders.items():
            slider.on_update(self._moved(name))
        self._reset.on_click(lambda _e: self._back())
        self._problem: tuple[str, int] | None = None
        """The last refused move and the knob revision it was refused at (shown until anything changes)."""
        self._drawn: tuple[object, ...] | None = None
        self._expected: tuple[tuple[object, ...], Expected | None, Expected | None] | None = None

    def _moved(self, name: str) -> Callable[[viser.GuiEvent], None]:
        def on_update(event: viser.GuiEvent) -> None:
            knobs = self._knobs()
            if event.client is None or knobs is None or not self._can_tune:
                return
            problem = knobs.set(name, float(self._sliders[name].value))
            self._problem = (problem, knobs.revision) if problem else None
        return on_update

    def _back(self) -> None:
        knobs = self._knobs()
        if knobs is not None and self._can_tune and knobs.pending:
            knobs.set_all(knobs.device_settings, gesture="back")

    @override
    def refresh(self, frame: Frame) -> None:
        knobs = self._knobs()
        if knobs is None:
            self._basis.content = f"<span style='color:{MUTED}'>Waiting for the device's configuration…</span>"
            return
        knobs.sync()
        shown = self._reference(frame.status)
        key = (knobs.revision, shown, self._problem)
        if key == self._drawn:
            return
        self._drawn = key
        settings = knobs.settings
        for name, slider in self._sliders.items():
            value = getattr(settings, name)
            if slider.value != value:
                set_value(slider, value)
            slider.disabled = knobs.point_edits or not self._can_tune
        self._reset.disabled = not (knobs.pending and self._can_tune)
        running = knobs.device_settings.changed()
        runs = (esc(settings_text(knobs.device_settings)) if running else "every knob at its default")
        self._basis.content = (f"<div style='color:{MUTED};padding:0 2px' data-testid='knob-basis'>Device "
                               f"v{knobs.draft.device_version} runs: <b style='color:inherit'>{runs}</b>, relative "
                               f"to {esc(knobs.base_origin)}.</div>")
        self._preview.content = self._preview_html(knobs, shown.choice) + reference_label(shown, "knob-reference")

    def _preview_html(self, knobs: KnobDraft, choice: ReferenceChoice) -> str:
        problem = self._problem
        if problem is not None and problem[1] == knobs.revision:
            return box(f"<b style='color:{DANGER}'>✘ Not applied:</b> {esc(problem[0])}", "#fff5f5", "#ffc9c9",
                       "knob-preview")
        if knobs.point_edits:
            return box(f"<b style='color:{WARNING}'>Knobs locked:</b> the curves hold point edits (Curve points, "
                       "below). Push or revert them; the knobs then start from the curves the device runs.",
                       "#fff9db", "#ffe066", "knob-preview")
        if not knobs.pending:
            return box(f"<span style='color:{MUTED}'>Move a knob to preview its effect; nothing is sent until you "
                       "push.</span>", "#f8f9fa", "#dee2e6", "knob-preview")
        ekey = (knobs.revision, choice)
        if self._expected is None or self._expected[0] != ekey:
            self._expected = (ekey, expected(knobs.draft.device_curves(), choice),
                              expected(knobs.draft.curves, choice))
        effect = preview_text(self._expected[1], self._expected[2],
                              (knobs.device_settings.hvc_gain, knobs.settings.hvc_gain))
        return box(f"<b>Not pushed yet: {esc(knobs.change())}</b>"
                   + (f"<div>Expected on reference walking: {effect}.</div>" if effect else "")
                   + f"<div style='color:{MUTED}'>Orange in the curve chart and dashed orange in the torque plot. "
                   "<b>Push</b> below sends it.</div>", "#fff9db", "#ffe066", "knob-preview")


def settings_text(settings: KnobSettings) -> str:
    """Knob settings as values, the defaults left out ("push-off strength 115 %, toe clearance +2 deg")."""
    out = []
    for k in KNOBS:
        v = getattr(settings, k.name)
        if v == k.neutral:
            continue
        if k.unit == "%":
            out.append(f"{k.label.lower()} {v:g} %")
        elif k.name == "push_off_timing_pct":
            out.append(f"push-off {abs(v):g} % {'later' if v > 0 else 'earlier'}")
        elif k.unit == "x":
            out.append(f"{k.label} ×{v:.2f}")
        else:
            out.append(f"{k.label.lower()} {v:+g} {k.unit}")
    return ", ".join(out)
