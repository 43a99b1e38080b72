"""The curve editor: K(s), B(s) and theta_eq(s) as a chart in the 3D scene whose knots are dragged with the mouse,
plus exact number inputs, add/remove knot, in the "Tune" tab's "Curve points" section (below the clinical knobs,
which edit the same draft).

Dragging moves a knot within its neighbours and within the chart's vertical extent as it was when the drag began
(so the chart does not rescale under the pointer); typed values go in as typed, and validation names what is wrong.
What the edit does to the torque is previewed in the Ankle column's torque plot (orange, dashed). The device's
curve is drawn in grey under the draft, and a red line shows where in the stride the patient is now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
from typing_extensions import override

from ...control.curves import PeriodicCurve
from ...control.impedance import CURVE_NAMES, CURVE_UNITS
from ..curve_draft import CURVE_TITLES, DISPLAY_TICKS, VALUE_DECIMALS, CurveDraft, display_range, format_value
from ..device_session import Frame
from ..handles import set_value
from ..layout import PanelContext
from ..panel import Panel
from ..patient_reference import ShownReference
from ..scene_geometry import EDITOR_HEIGHT, EDITOR_WIDTH, pct_to_x, value_to_z, x_to_pct, z_to_value
from ..style import DANGER, MUTED, RGB, esc
from . import tune_tab

CURVE_OPTIONS = {f"{CURVE_TITLES[n]} ({CURVE_UNITS[n]})": n for n in CURVE_NAMES}
EVAL_PCT = np.linspace(0.0, 100.0, 201)
KNOT_RADIUS = 0.022
Y_KNOTS, Y_LINES = -0.05, -0.02
"""Depth order towards the camera (-y): knots in front of the lines."""


@dataclass
class EditorSelection:
    """Which curve and knot the editor works on; server-side, so every browser tab edits the same knot."""

    curve: str = "stiffness"
    knot: int = 0
    drag_range: tuple[float, float] | None = None
    """The chart's vertical extent frozen for the drag in progress."""
    grab_offset: tuple[float, float] = (0.0, 0.0)
    """Knot centre minus the point the pointer grabbed (x, z), so the knot does not jump to the pointer."""


def _segments(x: np.ndarray, z: np.ndarray, y: float) -> np.ndarray:
    pts = np.stack([x, np.full_like(x, y), z], axis=1)
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)


def _colours(n: int, rgb: tuple[int, int, int]) -> np.ndarray:
    return np.tile(np.asarray(rgb, dtype=np.uint8), (n, 2, 1))


def _parse(text: str) -> float | None:
    try:
        return float(text.strip().replace(",", "."))
    except ValueError:
        return None


def curve_line(pct: tuple[float, ...], value: tuple[float, ...]) -> tuple[np.ndarray, bool]:
    """Values on EVAL_PCT: the device's periodic interpolant, or straight lines while the knots are invalid."""
    try:
        return PeriodicCurve(pct, value).evaluate(EVAL_PCT), True
    except ValueError:
        return np.interp(EVAL_PCT, pct, value, period=100.0), False


class CurveEditor(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        self._server = ctx.server
        self._session = ctx.session
        self._reference = ctx.shown_reference
        self._can_tune = ctx.access.can_tune
        self.sel = EditorSelection()
        scene, gui = ctx.server.scene, ctx.server.gui
        self._build_chart(scene)
        self._knots: list[viser.IcosphereHandle] = []
        with ctx.layout.add_tab("Tune"), gui.add_folder("Curve points (advanced)", order=tune_tab.CURVE_POINTS):
            self._curve = gui.add_dropdown("Curve", tuple(CURVE_OPTIONS), hint="Which curve the chart edits")
            self._knot = gui.add_slider("Point", min=1, max=2, step=1, initial_value=1)
            self._pct = gui.add_number("Gait %", 0.0, step=0.1, hint="Where in the stride (0 = heel strike)")
            # A text box, not a number input: viser's number input turns a typed "-0" into "0", so "-0.5" could
            # not be typed.
            self._value = gui.add_text("Value", "", hint="Type the exact value; it is checked as you type")
            self._knot_info = gui.add_html("")
            self._knot_ops = gui.add_button_group("Points", ("+ Add after", "− Remove"))
        self._curve.on_update(self._on_curve)
        self._knot.on_update(self._on_knot)
        self._pct.on_update(lambda e: self._typed(e, pct=self._pct.value))
        self._value.on_update(self._typed_value)
        self._knot_ops.on_click(self._on_knot_op)
        for handle in (self._pct, self._value):
            handle.disabled = not self._can_tune  # a viewer sees the values, cannot change them
        self._drawn: tuple | None = None
        """What the inputs show; None forces a refresh."""
        self._charted: tuple | None = None
        """What the chart shows."""
        self._value_problem = ""
        """Why the typed value text is not a number (shown under the inputs), or empty."""
        self._knot_problem: tuple[str, int, str, int] | None = None
        """Why the last add/remove was refused, with the draft revision and the selection it applies to (shown
        until either changes)."""
        self._focused = 0
        """The last knob focus request (`CurveDraft.focus`) followed."""
        self._shown_value: tuple[str, int, float] | None = None
        """(curve, knot, value) the value box shows: it is rewritten only when that changes, never mid-typing."""

    # ---- scene ----
    def _build_chart(self, scene: viser.SceneApi) -> None:
        w, h = EDITOR_WIDTH, EDITOR_HEIGHT
        grid_x = np.arange(0.0, 101.0, 10.0)
        grid = [((pct_to_x(p), Y_LINES + 0.01, 0.0), (pct_to_x(p), Y_LINES + 0.01, h)) for p in grid_x]
        grid += [((0.0, Y_LINES + 0.01, z), (w, Y_LINES + 0.01, z)) for z in np.linspace(0.0, h, DISPLAY_TICKS)]
        scene.add_line_segments("/editor/grid", np.asarray(grid, dtype=np.float32), RGB["grid"], thickness=1.0,
                                thickness_units="screen")
        for p in grid_x[::2]:
            scene.add_label(f"/editor/xtick/{int(p)}", f"{int(p)} %", position=(pct_to_x(p), 0.0, -0.03),
                            anchor="top-center", font_screen_scale=0.85)
        scene.add_label("/editor/xlabel", "gait % (0 = heel strike)", position=(w / 2, 0.0, -0.13),
                        anchor="top-center", font_screen_scale=0.85)
        self._reference_label = scene.add_label("/editor/reference", "", position=(w / 2, 0.0, -0.2),
                                                anchor="top-center", font_screen_scale=0.8)
        self._yticks = [scene.add_label(f"/editor/ytick/{i}", "", position=(-0.03, 0.0, z), anchor="center-right",
                                        font_screen_scale=0.85)
                        for i, z in enumerate(np.linspace(0.0, h, DISPLAY_TICKS))]
        self._title = scene.add_label("/editor/title", "", position=(0.0, 0.0, h + 0.04), anchor="bottom-left")
        self._toe_off_line = scene.add_line_segments(
            "/editor/toe_off", np.asarray([[(0.0, Y_LINES, 0.0), (0.0, Y_LINES, h)]], dtype=np.float32),
            RGB["device"], thickness=1.5, thickness_units="screen")
        self._stance_label = scene.add_label("/editor/stance", "stance", position=(0.0, 0.0, h - 0.01),
                                             anchor="top-center", font_screen_scale=0.8)
        self._swing_label = scene.add_label("/editor/swing", "swing", position=(0.0, 0.0, h - 0.01),
                                            anchor="top-center", font_screen_scale=0.8)
        n = EVAL_PCT.size - 1
        zeros = np.zeros((n, 2, 3), dtype=np.float32)
        self._device_line = scene.add_line_segments("/editor/device", zeros, _colours(n, RGB["device"]),
                                                    thickness=2.0, thickness_units="screen")
        self._draft_line = scene.add_line_segments("/editor/draft", zeros, _colours(n, RGB["draft"]),
                                                   thickness=3.5, thickness_units="screen")
        self._playhead = scene.add_line_segments(
            "/editor/now", np.asarray([[(0.0, Y_LINES - 0.005, 0.0), (0.0, Y_LINES - 0.005, h)]], dtype=np.float32),
            RGB["selected"], thickness=1.5, thickness_units="screen")

    def _sync_knot_spheres(self, n: int) -> None:
        scene = self._server.scene
        while len(self._knots) > n:
            self._knots.pop().remove()
        while len(self._knots) < n:
            i = len(self._knots)
            sphere = scene.add_icosphere(f"/editor/knot/{i}", radius=KNOT_RADIUS, color=RGB["draft"], subdivisions=2,
                                         cast_shadow=False, receive_shadow=False)
            sphere.on_drag(self._drag_handler(i))
            sphere.on_click(self._click_handler(i))
            self._knots.append(sphere)

    def _click_handler(self, i: int):
        async def on_click(_event: viser.SceneNodePointerEvent) -> None:
            self.sel.knot = i
        return on_click

    def _drag_handler(self, i: int):
        async def on_drag(event: viser.SceneNodeDragEvent) -> None:
            draft = self._session.draft
            if draft is None or not self._can_tune:
                return
            name = self.sel.curve
            if event.phase == "start":
                self.sel.knot = i
                self.sel.drag_range = display_range(name, draft.curve(name)[1])
                centre = event.target.position
                self.sel.grab_offset = (float(centre[0] - event.start_position[0]),
                                        float(centre[2] - event.start_position[2]))
                draft.begin_drag()
            lo, hi = self.sel.drag_range or display_range(name, draft.curve(name)[1])
            x = event.end_position[0] + self.sel.grab_offset[0]
            z = event.end_position[2] + self.sel.grab_offset[1]
            value = z_to_value(min(max(z, 0.0), EDITOR_HEIGHT), lo, hi)
            pct, value = draft.drag_knot(name, i, x_to_pct(x), value)
            event.target.position = (pct_to_x(pct), Y_KNOTS, value_to_z(value, lo, hi))
            if event.phase == "end":
                draft.end_drag()
                self.sel.drag_range = None
        return on_drag

    # ---- GUI callbacks ----
    def _on_curve(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        self.sel.curve = CURVE_OPTIONS[self._curve.value]
        self.sel.knot = 0

    def _on_knot(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        self.sel.knot = int(self._knot.value) - 1

    def _typed(self, event: viser.GuiEvent, pct: float | None = None, value: float | None = None) -> None:
        draft = self._session.draft
        if event.client is None or draft is None or not self._can_tune:
            return
        draft.set_knot(self.sel.curve, self._index(draft), pct=pct, value=value)

    def _typed_value(self, event: viser.GuiEvent) -> None:
        draft = self._session.draft
        if event.client is None or draft is None:
            return
        value = _parse(self._value.value)
        self._value_problem = "" if value is not None or not self._value.value.strip() else \
            f"“{self._value.value}” is not a number"
        if value is not None:
            self._shown_value = (self.sel.curve, self._index(draft), value)
            self._typed(event, value=value)

    def _on_knot_op(self, event: viser.GuiEvent) -> None:
        draft = self._session.draft
        if draft is None or not self._can_tune:
            return
        name, i = self.sel.curve, self._index(draft)
        try:
            if event.target.value.startswith("+"):
                self.sel.knot = draft.add_knot(name, i)
            else:
                draft.remove_knot(name, i)
                self.sel.knot = max(0, i - 1)
        except ValueError as exc:
            self._knot_problem = (str(exc), draft.revision, name, i)

    def _index(self, draft: CurveDraft) -> int:
        n = len(draft.curve(self.sel.curve)[0])
        self.sel.knot = min(max(self.sel.knot, 0), n - 1)
        return self.sel.knot

    # ---- refresh ----
    def _key(self, draft: CurveDraft, frame: Frame) -> tuple:
        return (draft.revision, self.sel.curve, self.sel.knot, self.sel.drag_range, frame.config_version,
                self._value_problem, self._knot_problem)

    @override
    def refresh(self, frame: Frame) -> None:
        """The inputs in the Tune tab mirror the selected knot; a knob just moved shows the curve it changes."""
        draft = self._session.draft
        if draft is None:
            return
        focus = draft.focus
        if focus is not None and focus[0] != self._focused and self.sel.drag_range is None:
            self._focused = focus[0]
            if focus[1] != self.sel.curve:
                self.sel.curve, self.sel.knot = focus[1], 0
        key = self._key(draft, frame)
        if key != self._drawn:
            self._drawn = key
            self._mirror_inputs(draft, frame)

    @override
    def refresh_scene(self, frame: Frame) -> None:
        """The chart: curves and knots when they changed, the 'now' line always."""
        draft = self._session.draft
        if draft is None:
            self._title.text = "Curve editor: waiting for the device's configuration…"
            return
        shown = self._reference(frame.status)
        key = (*self._key(draft, frame), shown.choice)
        if key != self._charted:
            self._charted = key
            self._draw_chart(draft, shown)
        gait = (frame.latest or {}).get("gait_pct")
        if isinstance(gait, (int, float)) and math.isfinite(gait) and frame.streaming:
            x = pct_to_x(gait)
            self._playhead.visible = True
            self._playhead.points = np.asarray([[(x, Y_LINES - 0.005, 0.0), (x, Y_LINES - 0.005, EDITOR_HEIGHT)]],
                                               dtype=np.float32)
        else:
            self._playhead.visible = False

    def _draw_chart(self, draft: CurveDraft, shown: ShownReference) -> None:
        name = self.sel.curve
        pct, value = draft.curve(name)
        dev_pct, dev_value = draft.device_curves()[name]
        i = self._index(draft)
        lo, hi = self.sel.drag_range or display_range(name, value)
        x = pct_to_x(EVAL_PCT)
        dev_line, _ = curve_line(dev_pct, dev_value)
        line, valid = curve_line(pct, value)
        self._device_line.points = _segments(x, value_to_z(dev_line, lo, hi), Y_LINES)
        self._draft_line.points = _segments(x, value_to_z(line, lo, hi), Y_LINES - 0.002)
        self._draft_line.colors = _colours(EVAL_PCT.size - 1, RGB["draft"] if valid else RGB["danger"])
        self._sync_knot_spheres(len(pct))
        for k, (p, v, sphere) in enumerate(zip(pct, value, self._knots)):
            sphere.position = (pct_to_x(p), Y_KNOTS, float(np.clip(value_to_z(v, lo, hi), -0.05, EDITOR_HEIGHT + 0.05)))
            sphere.color = RGB["selected"] if k == i else RGB["draft"]
            sphere.scale = 1.5 if k == i else 1.0
        for label, tick in zip(self._yticks, np.linspace(lo, hi, DISPLAY_TICKS)):
            label.text = f"{float(tick):g}"
        self._title.text = f"{CURVE_TITLES[name]} ({CURVE_UNITS[name]}) · drag a point, or type exact values →"
        toe_off = shown.toe_off_pct
        self._toe_off_line.position = (pct_to_x(toe_off), 0.0, 0.0)
        self._stance_label.position = (pct_to_x(toe_off) / 2, 0.0, EDITOR_HEIGHT - 0.01)
        self._swing_label.position = (pct_to_x((toe_off + 100.0) / 2), 0.0, EDITOR_HEIGHT - 0.01)
        self._stance_label.text = f"stance (to toe-off at {toe_off:g} %)"
        self._reference_label.text = f"toe-off of the reference: {shown.name}"

    def _mirror_inputs(self, draft: CurveDraft, frame: Frame) -> None:
        """These assignments do not re-enter the callbacks (their event.client is None)."""
        name = self.sel.curve
        pct, value = draft.curve(name)
        dev_pct, dev_value = draft.device_curves()[name]
        i = self._index(draft)
        set_value(self._curve, next(k for k, v in CURVE_OPTIONS.items() if v == name))
        self._knot.max = max(2, len(pct))
        set_value(self._knot, i + 1)
        decimals = VALUE_DECIMALS[name]
        self._value.label = f"Value ({CURVE_UNITS[name]})"
        set_value(self._pct, float(pct[i]))
        if self._shown_value != (name, i, value[i]):
            set_value(self._value, format_value(name, value[i]))
            self._shown_value = (name, i, value[i])
            self._value_problem = ""
        mass = float((frame.config or {}).get("body_mass_kg") or math.nan)
        per_mass = ""
        if name != "theta_eq" and math.isfinite(mass):
            unit = CURVE_UNITS[name].replace("/kg", "")
            per_mass = f" = <b>{value[i] * mass:.{max(decimals - 2, 2)}f} {esc(unit)}</b> at {mass:g} kg"
        changed = len(dev_pct) != len(pct) or (pct[i], value[i]) != (dev_pct[i], dev_value[i])
        state = "edited" if changed else "as on the device"
        problem = f"<div style='color:{DANGER}'>{esc(self._value_problem)}</div>" if self._value_problem else ""
        refused = self._knot_problem
        if refused is not None and refused[1:] == (draft.revision, name, i):  # refused, and nothing changed since
            self._knot_info.content = f"<div style='color:{DANGER}'>{esc(refused[0])}</div>"
            return
        self._knot_info.content = (f"<div style='color:{MUTED};padding:0 2px'>point {i + 1} of "
                                   f"{len(pct)} at {pct[i]:g} %: {format_value(name, value[i])}{per_mass} "
                                   f"({state})</div>{problem}")
