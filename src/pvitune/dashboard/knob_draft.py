"""`KnobDraft`: the clinical knobs over the curve draft, so that a knob move is an edit like a dragged point
(previewed, undoable, pushed with the same `expected_version`), and what the device runs is read back as knob
settings wherever it can be (docs/tuning-dashboard.md, "Knobs and point edits").

The knobs are settings relative to a *base*: the paper's default curves when the device's curves are a knob image
of them (so "push-off 115 %" is read back after a restart of the dashboard), else the curves the device runs when
the knobs first see them (knobs neutral there). The base is kept while every config the device runs is a knob image
of it; a config that is not (points pushed, a version restored, a profile applied) becomes the new base.

A knob move writes the knob image of the base into the draft (one undo step per slider gesture). Point edits and
knob changes never mix in one push: once the draft holds edits that are no knob setting of the base (a dragged
point), the knobs show what the device runs and are locked until those edits are pushed (then they are the new
base) or reverted. The HVC gain scales the EMG calibration, not a curve: each undo step of the draft keeps it beside
the curves (`CurveDraft.extra`), so undo and redo walk through gain changes as through curve changes; it is pushed
with the curves.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

from ..control.config import ControllerConfig, config_from_dict, merge
from ..defaults import default_impedance_dict
from ..reference import SPEED_BANDS
from ..tuning.knobs import SPECS, KnobError, KnobSettings, describe_change, knob_partial, read_knobs
from .curve_draft import CurveDraft, Curves, curves_from_impedance, same_curves

PAPER = "the paper's default curves"
GAIN = "hvc_gain"
"""The key of the HVC gain in the draft's steps (`CurveDraft.extra`)."""


class KnobDraft:
    """Knob settings over a `CurveDraft`. Thread-safe (GUI callbacks on viser's pool, `sync` on the refresh
    thread)."""

    def __init__(self, draft: CurveDraft) -> None:
        self._lock = threading.RLock()
        self.draft = draft
        self.base, self.base_origin = _first_base(draft.device_config, draft.device_version)
        self.device_settings = self._read(draft.device_config) or KnobSettings()
        self.settings = self.device_settings
        """What the sliders show: the device's settings, or the clinician's un-pushed knob change."""
        self.point_edits = False
        """The draft holds edits that are no knob setting of the base: the knobs are locked."""
        self.revision = 0
        """Bumped whenever anything shown changes."""
        draft.fill_extra(GAIN, self.device_settings.hvc_gain)
        self._synced: tuple[int, int] | None = (draft.device_version, draft.revision)
        self._image: Curves = draft.curves
        self._image_settings = self.settings
        """The knob settings `_image` is the image of (shown again when an undo comes back to it)."""

    # ---- reading ----
    @property
    def pending(self) -> bool:
        """Knob changes not pushed yet."""
        with self._lock:
            return not self.point_edits and self.settings != self.device_settings

    @property
    def synced_version(self) -> int | None:
        """The device config version the knobs last followed."""
        with self._lock:
            return self._synced[0] if self._synced is not None else None

    def change(self) -> str:
        """The pending change as the history records it ("push-off +15 %"), or "no change"."""
        with self._lock:
            return describe_change(self.device_settings, self.settings)

    def emg_partial(self) -> dict[str, Any]:
        """The EMG part of a push ({} unless the HVC gain changed)."""
        with self._lock:
            if self.point_edits or self.settings.hvc_gain == self.device_settings.hvc_gain:
                return {}
            return {"emg": knob_partial(self.base, self.settings)["emg"]}

    # ---- the clinician's moves ----
    def set(self, name: str, value: float) -> str | None:
        """Move one knob; the problem (naming the knob) when refused, and then nothing changes."""
        if name not in SPECS:
            return f"{name}: not a knob"
        return self.set_all(dataclasses.replace(self.settings, **{name: float(value)}), gesture=name)

    def set_all(self, settings: KnobSettings, gesture: str = "settings") -> str | None:
        """Every knob at once (a suggestion moved onto the sliders); the problem when refused."""
        with self._lock:
            self.sync()
            if self.point_edits:
                return ("The curves hold point edits: push or revert them first (Edit ▸ Revert), then use the "
                        "knobs.")
            try:
                curves = self._curves_of(settings)
            except KnobError as exc:
                knob, problem = next(iter(exc.fields.items()))
                return f"{SPECS[knob].label if knob in SPECS else knob}: {problem}"
            self.settings = self._image_settings = settings
            self._image = curves
            extra = self.draft.extra
            if not same_curves(curves, self.draft.curves) or extra.get(GAIN) != settings.hvc_gain:
                self.draft.set_curves(curves, f"knob:{gesture}", SPECS[gesture].target if gesture in SPECS else None,
                                      extra={**extra, GAIN: settings.hvc_gain})
            self._synced = (self.draft.device_version, self.draft.revision)
            self.revision += 1
            return None

    def revert(self) -> None:
        """Back to what the device runs, curves and HVC gain (one undo step of the draft)."""
        with self._lock:
            self.draft.revert(extra={GAIN: self.device_settings.hvc_gain})
            self.settings = self._image_settings = self.device_settings
            self._image = self.draft.device_curves()
            self._synced = (self.draft.device_version, self.draft.revision)
            self.revision += 1

    # ---- following the device and the draft (the refresh thread; cheap when nothing changed) ----
    def sync(self) -> None:
        with self._lock:
            draft = self.draft
            key = (draft.device_version, draft.revision)
            if key == self._synced:
                return
            if self._synced is None or self._synced[0] != draft.device_version:
                self._follow_device(draft.device_config, draft.device_version)
            self._synced = key
            self._follow_draft()
            self.revision += 1

    def _follow_device(self, config: dict[str, Any], version: int) -> None:
        was_following = self.settings == self.device_settings
        read = self._read(config)
        if read is None:  # points pushed, a version restored, a profile applied: the knobs start from there
            self.base, self.base_origin = config_from_dict(config), f"the curves of config v{version}"
            read = KnobSettings()
        old_gain = self.device_settings.hvc_gain
        if read.hvc_gain != old_gain and self.draft.extra.get(GAIN) == old_gain:  # not our gain change: follow it
            self.draft.follow_extra(GAIN, old_gain, read.hvc_gain)
        self.device_settings = read
        if was_following:
            self.settings = read

    def _follow_draft(self) -> None:
        """The knobs of the draft's current step (an edit, an undo or redo, a revert): its curves and HVC gain."""
        curves = self.draft.curves
        gain = float(self.draft.extra.get(GAIN, self.device_settings.hvc_gain))
        if same_curves(curves, self._image):
            self.point_edits = False
            self.settings = dataclasses.replace(self._image_settings, hvc_gain=gain)
            return
        if same_curves(curves, self.draft.device_curves()):  # reverted or undone to what the device runs
            self.settings = self._image_settings = dataclasses.replace(self.device_settings, hvc_gain=gain)
            self.point_edits = False
            self._image = curves
            return
        try:
            emg = knob_partial(self.base, dataclasses.replace(KnobSettings(), hvc_gain=gain))
        except KnobError:  # a gain kept from before the base lost its EMG calibration
            emg = {}
        read = self._read(merge(merge(self.draft.device_config, emg), {"impedance": _impedance(curves)}))
        self.point_edits = read is None
        if read is None:
            self.settings = self.device_settings
        else:  # undo/redo between knob settings
            self.settings = self._image_settings = read
            self._image = curves

    def _read(self, config: dict[str, Any]) -> KnobSettings | None:
        try:
            return read_knobs(self.base, config)
        except KnobError:
            return None

    def _curves_of(self, settings: KnobSettings) -> Curves:
        """The curves `settings` make of the base; exactly the device's when its knobs are these (no float-noise
        diff)."""
        impedance_same = dataclasses.replace(settings, hvc_gain=1.0) == dataclasses.replace(self.device_settings,
                                                                                             hvc_gain=1.0)
        partial = knob_partial(self.base, settings)  # validates every knob, also the gain
        if impedance_same:
            return self.draft.device_curves()
        return curves_from_impedance(partial["impedance"])


def _impedance(curves: Curves) -> dict[str, Any]:
    return {name: {"pct": list(pct), "value": list(value)} for name, (pct, value) in curves.items()}


def _first_base(config: dict[str, Any], version: int) -> tuple[ControllerConfig, str]:
    """The paper's default curves (of the speed band whose knob image the device runs), else the device's."""
    for band in SPEED_BANDS:
        base = config_from_dict({**config, "impedance": default_impedance_dict(band)})
        try:
            read_knobs(base, config)
        except KnobError:
            continue
        return base, f"{PAPER} ({band.lower()} walking)"
    return config_from_dict(config), f"the curves of config v{version}"
