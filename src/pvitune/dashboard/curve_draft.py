"""The clinician's edit of the impedance curves: points (knots), undo/redo, the diff against the device, validation.

Pure state, no GUI and no network, so that the editor panel, the push panel (and later the calibration wizards)
share one model and tests can drive it directly. Validation uses the device's own rules
(`config_from_dict` on the device's config merged with the edit), so a draft that passes here is refused by the
device only when the device changed in between (stale `expected_version`).
"""

from __future__ import annotations

import copy
import math
import re
import threading
import time
from dataclasses import dataclass
from typing import Any

from ..control.config import CURVE_RANGES, ConfigError, config_from_dict, merge
from ..control.impedance import CURVE_NAMES, CURVE_UNITS

MIN_KNOT_GAP_PCT = 0.5
"""Dragging keeps knots at least this far apart, so their order never changes under the pointer."""
MIN_KNOTS = 3
CURVE_TITLES = {"stiffness": "Stiffness K", "damping": "Damping B", "theta_eq": "Equilibrium angle"}
DISPLAY_RANGES = {"stiffness": (0.0, 0.15), "damping": (0.0, 0.006), "theta_eq": (-15.0, 15.0)}
"""Least vertical extent of each curve in the editor (the device accepts a wider range: CURVE_RANGES)."""
DISPLAY_TICKS = 5
VALUE_DECIMALS = {"stiffness": 4, "damping": 5, "theta_eq": 2}
TYPING_MERGE_S = 2.0
"""Keystrokes into the same field within this time are one undo step (a number input sends every keystroke)."""

Curve = tuple[tuple[float, ...], tuple[float, ...]]
"""(pct, value) of one curve's knots."""
Curves = dict[str, Curve]
Extra = dict[str, float]
"""Settings an undo step holds beside the curves (the knobs' HVC gain); the draft only keeps them per step."""


def curves_from_impedance(impedance: dict[str, Any]) -> Curves:
    return {name: (tuple(float(x) for x in impedance[name]["pct"]), tuple(float(x) for x in impedance[name]["value"]))
            for name in CURVE_NAMES}


def impedance_from_curves(curves: Curves, names: tuple[str, ...] = CURVE_NAMES) -> dict[str, Any]:
    return {name: {"pct": list(curves[name][0]), "value": list(curves[name][1])} for name in names}


def display_range(name: str, values: tuple[float, ...] | list[float]) -> tuple[float, float]:
    """The editor's vertical extent: the default range widened to show every knot, on round tick values
    (DISPLAY_TICKS ticks, a 1/2/2.5/5 x 10^k step apart)."""
    lo, hi = DISPLAY_RANGES[name]
    finite = [v for v in values if math.isfinite(v)]
    if finite:
        span = hi - lo
        lo = min(lo, min(finite) - 0.05 * span)
        hi = max(hi, max(finite) + 0.05 * span)
    step = _nice_ceil((hi - lo) / (DISPLAY_TICKS - 1))
    while True:
        nice_lo = math.floor(lo / step + 1e-9) * step
        nice_hi = nice_lo + step * (DISPLAY_TICKS - 1)
        if nice_hi >= hi - 1e-12:
            return round(nice_lo, 12), round(nice_hi, 12)
        step = _nice_ceil(step * 1.001)


def _nice_ceil(x: float) -> float:
    exponent = 10.0 ** math.floor(math.log10(x))
    return next(m * exponent for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * exponent >= x * (1 - 1e-9))


def format_value(name: str, value: float) -> str:
    return f"{value:.{VALUE_DECIMALS[name]}f}"


@dataclass(frozen=True)
class Change:
    """One line of "what a push changes", for display."""

    curve: str
    text: str


class CurveDraft:
    """Edited curves on top of the device's config, with undo/redo.

    `device_config`/`device_version` follow what the device runs; `base_version` is the version the edit started
    from and is sent as `expected_version`, so an edit made against an outdated config is refused by the device
    instead of silently overwriting someone else's push. Thread-safe: GUI callbacks run on viser's thread pool.
    """

    def __init__(self, device_config: dict[str, Any], device_version: int) -> None:
        self._lock = threading.RLock()
        self.device_config = copy.deepcopy(device_config)
        self.device_version = device_version
        self.base_version = device_version
        start = curves_from_impedance(device_config["impedance"])
        self._history: list[Curves] = [start]
        self._extras: list[Extra] = [{}]
        """Beside each step of `_history`: what else that step holds (`extra`)."""
        self._pos = 0
        self._dragging = False
        self._typing: tuple[tuple[str, int, str], float] | None = None
        """(curve, knot, field) of the last typed edit and when, to merge keystrokes into one undo step."""
        self.revision = 0
        """Bumped on every change, so panels redraw only when something changed."""
        self.edits = 0
        """Bumped on every change the clinician makes (not when the device moves on)."""
        self.focus: tuple[int, str] | None = None
        """(request number, curve): the curve a knob just changed, for the editor's chart to show."""

    # ---- reading ----
    @property
    def curves(self) -> Curves:
        with self._lock:
            return dict(self._history[self._pos])

    @property
    def extra(self) -> Extra:
        """The current step's settings beside the curves (empty unless a knob put some there)."""
        with self._lock:
            return dict(self._extras[self._pos])

    def fill_extra(self, key: str, value: float) -> None:
        """Give `key` the value `value` in every step that lacks it (steps made before anyone kept it held the
        value then in force), so that undoing to them restores it."""
        with self._lock:
            for extra in self._extras:
                extra.setdefault(key, value)

    def follow_extra(self, key: str, old: float, new: float) -> None:
        """The device now runs `new` for `key` (someone else's change): every step that held the device's `old`
        follows it, as the curves nobody edited do in `device_changed`."""
        with self._lock:
            for extra in self._extras:
                if extra.get(key) == old:
                    extra[key] = new
            self.revision += 1

    def curve(self, name: str) -> Curve:
        with self._lock:
            return self._history[self._pos][name]

    def device_curves(self) -> Curves:
        return curves_from_impedance(self.device_config["impedance"])

    @property
    def can_undo(self) -> bool:
        return self._pos > 0

    @property
    def can_redo(self) -> bool:
        return self._pos < len(self._history) - 1

    @property
    def stale(self) -> bool:
        """There are edits and the device's config changed since they started: a push would be refused."""
        return self.base_version != self.device_version and self.dirty

    def changed_curves(self) -> tuple[str, ...]:
        dev = self.device_curves()
        cur = self.curves
        return tuple(name for name in CURVE_NAMES if not _same_curve(cur[name], dev[name]))

    @property
    def dirty(self) -> bool:
        return bool(self.changed_curves())

    def partial_config(self) -> dict[str, Any]:
        """What `set_config` sends: the edited curves only."""
        return {"impedance": impedance_from_curves(self.curves, self.changed_curves())}

    def merged_config(self) -> dict[str, Any]:
        return merge(self.device_config, self.partial_config())

    def problems(self) -> dict[str, str]:
        """Field problems of the resulting config by the device's rules (empty when it would be accepted), keyed by
        the device's field path (`impedance.stiffness.value[14]`; `point_name` says it as the screen does)."""
        try:
            config_from_dict(self.merged_config())
        except ConfigError as exc:
            return dict(exc.fields)
        return {}

    def changes(self) -> list[Change]:
        """What a push changes on the device, knot by knot."""
        dev = self.device_curves()
        cur = self.curves
        out: list[Change] = []
        for name in CURVE_NAMES:
            out += [Change(name, text) for text in _curve_changes(name, dev[name], cur[name])]
        return out

    # ---- editing (each call is one undo step unless inside a drag) ----
    def _commit(self, curves: Curves, typing: tuple[str, int, str] | None = None,
                extra: Extra | None = None) -> None:
        """A new step (or the current one, inside a drag or a merged gesture); `extra` None keeps the step's."""
        extra = dict(self._extras[self._pos]) if extra is None else dict(extra)
        if not self.dirty:  # a new edit starts from what the device runs now
            self.base_version = self.device_version
        self.revision += 1
        self.edits += 1
        now = time.monotonic()
        merge_typing = (typing is not None and self._typing is not None and self._typing[0] == typing
                        and now - self._typing[1] < TYPING_MERGE_S and self._pos > 0)
        self._typing = (typing, now) if typing is not None else None
        if self._dragging or merge_typing:
            self._history[self._pos], self._extras[self._pos] = curves, extra
        elif (curves, extra) != (self._history[self._pos], self._extras[self._pos]):
            del self._history[self._pos + 1:], self._extras[self._pos + 1:]
            self._history.append(curves)
            self._extras.append(extra)
            self._pos += 1

    def _with_curve(self, name: str, pct: tuple[float, ...], value: tuple[float, ...],
                    typing: tuple[str, int, str] | None = None) -> None:
        curves = dict(self._history[self._pos])
        curves[name] = (pct, value)
        self._commit(curves, typing)

    def begin_drag(self) -> None:
        """A drag gesture is one undo step however many updates it sends."""
        with self._lock:
            if not self._dragging:
                del self._history[self._pos + 1:], self._extras[self._pos + 1:]
                self._history.append(dict(self._history[self._pos]))
                self._extras.append(dict(self._extras[self._pos]))
                self._pos += 1
                self._dragging = True

    def end_drag(self) -> None:
        with self._lock:
            if self._dragging:
                self._dragging = False
                if self._history[self._pos] == self._history[self._pos - 1]:
                    self._history.pop()
                    self._extras.pop()
                    self._pos -= 1

    def drag_knot(self, name: str, index: int, pct: float, value: float) -> tuple[float, float]:
        """Move a knot under the pointer, kept between its neighbours and inside the device's range; returns where
        it went."""
        with self._lock:
            pcts, values = (list(x) for x in self._history[self._pos][name])
            lo_pct = pcts[index - 1] + MIN_KNOT_GAP_PCT if index > 0 else 0.0
            hi_pct = pcts[index + 1] - MIN_KNOT_GAP_PCT if index < len(pcts) - 1 else 100.0 - MIN_KNOT_GAP_PCT
            lo_val, hi_val = CURVE_RANGES[name]
            pcts[index] = round(min(max(pct, lo_pct), hi_pct), 2)
            values[index] = round(min(max(value, lo_val), hi_val), VALUE_DECIMALS[name] + 1)
            self._with_curve(name, tuple(pcts), tuple(values))
            return pcts[index], values[index]

    def set_knot(self, name: str, index: int, pct: float | None = None, value: float | None = None) -> None:
        """Typed exact values: taken as they are, so that validation can name what is wrong with them."""
        with self._lock:
            pcts, values = (list(x) for x in self._history[self._pos][name])
            if pct is not None:
                pcts[index] = float(pct)
            if value is not None:
                values[index] = float(value)
            field = "pct" if value is None else "value" if pct is None else "both"
            self._with_curve(name, tuple(pcts), tuple(values), typing=(name, index, field))

    def add_knot(self, name: str, after: int) -> int:
        """Insert a knot halfway to the next one (across 100 % for the last), on the current curve so the shape
        does not change; returns its index."""
        from ..control.curves import PeriodicCurve

        with self._lock:
            pcts, values = (list(x) for x in self._history[self._pos][name])
            nxt = pcts[after + 1] if after + 1 < len(pcts) else pcts[0] + 100.0
            if nxt - pcts[after] < 2 * MIN_KNOT_GAP_PCT:
                raise ValueError(f"no room for a point after {pcts[after]:g} %: the next point is at {nxt % 100:g} %")
            new_pct = round((pcts[after] + nxt) / 2.0, 2) % 100.0
            try:
                new_val = PeriodicCurve(pcts, values)(new_pct)
            except ValueError:  # knots currently invalid (typed values): interpolate linearly
                new_val = (values[after] + values[(after + 1) % len(values)]) / 2.0
            new_val = round(new_val, VALUE_DECIMALS[name] + 1)
            index = after + 1 if new_pct > pcts[after] else 0
            pcts.insert(index, new_pct)
            values.insert(index, new_val)
            self._with_curve(name, tuple(pcts), tuple(values))
            return index

    def remove_knot(self, name: str, index: int) -> None:
        with self._lock:
            pcts, values = (list(x) for x in self._history[self._pos][name])
            if len(pcts) <= MIN_KNOTS:
                raise ValueError(f"a curve needs at least {MIN_KNOTS} points")
            del pcts[index], values[index]
            self._with_curve(name, tuple(pcts), tuple(values))

    def set_curves(self, curves: Curves, gesture: str, focus: str | None = None, extra: Extra | None = None) -> None:
        """Replace every curve at once (a knob moved): one undo step per `gesture` (a slider's updates within
        TYPING_MERGE_S of each other merge, as keystrokes do). `focus`: the curve the chart should show; `extra`:
        the step's settings beside the curves (None: unchanged)."""
        with self._lock:
            self._dragging = False
            self._commit({name: curves[name] for name in CURVE_NAMES}, typing=(gesture, -1, "curves"), extra=extra)
            if focus in CURVE_NAMES:
                self.focus = ((self.focus[0] if self.focus else 0) + 1, focus)

    def revert(self, extra: Extra | None = None) -> None:
        """Back to what the device runs (itself undoable); `extra` is what the device runs beside the curves
        (None: nothing kept)."""
        with self._lock:
            self._dragging = False
            self._commit(self.device_curves(), extra=extra or {})
            self.base_version = self.device_version

    def undo(self) -> None:
        with self._lock:
            self._dragging, self._typing = False, None
            if self._pos > 0:
                self._pos -= 1
                self.revision += 1
                self.edits += 1

    def redo(self) -> None:
        with self._lock:
            self._dragging, self._typing = False, None
            if self._pos < len(self._history) - 1:
                self._pos += 1
                self.revision += 1
                self.edits += 1

    # ---- the device moved on ----
    def device_changed(self, config: dict[str, Any], version: int) -> None:
        """The device runs a new config. Curves the clinician did not edit follow it (in every undo step too, so undo
        never reverts someone else's change); edited ones are kept with their base version, so their push is
        refused as stale until `rebase`. An edit-free draft simply follows the device."""
        with self._lock:
            old = self.device_curves()
            new = curves_from_impedance(config["impedance"])
            self._history = [{n: new[n] if _same_curve(h[n], old[n]) else h[n] for n in CURVE_NAMES}
                             for h in self._history]
            self.device_config = copy.deepcopy(config)
            self.device_version = version
            self.revision += 1
            if not self.dirty:
                self.base_version = version

    def rebase(self) -> None:
        """Keep the edits, but on top of the config the device runs now."""
        with self._lock:
            self.base_version = self.device_version
            self.revision += 1
            self.edits += 1

    def pushed(self, version: int, config: dict[str, Any] | None = None) -> None:
        """The device acknowledged our push as `version`."""
        with self._lock:
            self.device_config = copy.deepcopy(config) if config is not None else self.merged_config()
            self.device_version = version
            self.base_version = version
            self.revision += 1


_POINT_PATH = re.compile(r"^impedance\.(\w+)\.(pct|value)\[(\d+)\]$")


def point_name(path: str, curves: Curves) -> str:
    """A device field path as the screen says it, 1-based: `impedance.stiffness.value[14]` -> "Stiffness K, point
    15 at 52 % (value)"; other paths unchanged."""
    m = _POINT_PATH.match(path)
    if m is None or m.group(1) not in CURVE_TITLES:
        return path
    name, field, index = m.group(1), m.group(2), int(m.group(3))
    pct = curves[name][0]
    where = f" at {pct[index]:g} %" if index < len(pct) and math.isfinite(pct[index]) else ""
    return f"{CURVE_TITLES[name]}, point {index + 1}{where} ({'gait %' if field == 'pct' else 'value'})"


def same_curves(a: Curves, b: Curves) -> bool:
    """Every curve the same knots (to 1e-9)."""
    return all(_same_curve(a[name], b[name]) for name in CURVE_NAMES)


def _same_curve(a: Curve, b: Curve) -> bool:
    return len(a[0]) == len(b[0]) and all(math.isclose(x, y, abs_tol=1e-9) for x, y in zip(a[0] + a[1], b[0] + b[1]))


def _curve_changes(name: str, old: Curve, new: Curve) -> list[str]:
    unit = CURVE_UNITS[name]
    fmt = lambda v: format_value(name, v)
    if _same_curve(old, new):
        return []
    out: list[str] = []
    old_at = dict(zip(old[0], old[1]))
    new_at = dict(zip(new[0], new[1]))
    if len(old[0]) == len(new[0]):
        for i, (p0, v0, p1, v1) in enumerate(zip(old[0], old[1], new[0], new[1])):
            parts = []
            if not math.isclose(p0, p1, abs_tol=1e-9):
                parts.append(f"{p0:g} → {p1:g} %")
            if not math.isclose(v0, v1, abs_tol=1e-12):
                parts.append(f"{fmt(v0)} → {fmt(v1)} {unit}")
            if parts:
                out.append(f"point {i + 1} at {p1:g} %: " + ", ".join(parts))
        return out
    for p in new[0]:
        if p not in old_at:
            out.append(f"new point at {p:g} %: {fmt(new_at[p])} {unit}")
        elif not math.isclose(old_at[p], new_at[p], abs_tol=1e-12):
            out.append(f"point at {p:g} %: {fmt(old_at[p])} → {fmt(new_at[p])} {unit}")
    out += [f"point at {p:g} % removed" for p in old[0] if p not in new_at]
    return out
