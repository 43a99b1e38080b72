"""Where panels go, and the contract every panel module follows.

The screen: two columns of live plots on the left ("Walking": phase portrait, gait %, EMG; "Ankle": angle, torque,
power against gait %), the 3D scene in the middle (the leg and the curve editor), and the control column on the
right: the status strip, the emergency stop and the mode buttons on top — outside any tab, so always in view —
then one tab per task ("Tune", "Patient", ...).

A panel is a class built with a `PanelContext` (it adds its GUI elements where it belongs) that has
`refresh(frame)` for its GUI elements, called about 30 times a second with the latest `Frame`, and/or
`refresh_scene(frame)` for what it draws in the 3D scene, called half as often in a separate batch (the browser
applies GUI-only batches without re-rendering the 3D view, which is what keeps the plots fluid on a slow machine).
A panel that must see every telemetry sample, browser or not (e.g. a wizard counting strides), also has
`observe(frame)`, called on every poll even while no browser is connected; `frame.new_samples` holds the samples
that arrived since the previous poll.
Adding a feature (e.g. the calibration wizards) is one more panel module: `ctx.layout.add_tab("Calibrate")` gives
it a tab, `ctx.session` the device.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import viser

from .device_session import DeviceSession

ANKLE_WIDTH = 370
CONTROLS_WIDTH = 400


class Panel(Protocol):
    """Has `refresh(frame)` (GUI) and/or `refresh_scene(frame)` (3D scene), both run on the refresh thread inside
    `server.atomic()` while a browser is connected; optionally `observe(frame)`, run on every poll."""


PanelFactory = Callable[["PanelContext"], Panel]


@dataclass
class Layout:
    """The containers panels add themselves to (use them as context managers)."""

    walking: Any
    ankle: Any
    header: Any
    """Top of the control column, above the tabs: always visible."""
    tabs: Any
    _tabs_by_label: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def build(cls, server: viser.ViserServer, tab_labels: tuple[tuple[str, Any], ...]) -> Layout:
        gui = server.gui
        # viser 1.1.1 honours set_width only for the first panel docked on an edge, which becomes the inner column;
        # later ones go to the outer edge at the default 300 px. So: the wider "Ankle" column first, inside.
        ankle_panel = gui.add_panel()
        ankle = ankle_panel.add_tab("Ankle over the stride", viser.Icon.CHART_LINE)
        ankle_panel.dock_left()
        ankle_panel.set_width(ANKLE_WIDTH)
        walking_panel = gui.add_panel()
        walking = walking_panel.add_tab("Walking", viser.Icon.WALK)
        walking_panel.dock_left()
        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROLS_WIDTH)
        header = gui.add_folder(None, order=0)
        tabs = gui.add_tab_group(order=10)
        layout = cls(walking, ankle, header, tabs)
        for label, icon in tab_labels:
            layout.add_tab(label, icon)
        return layout

    def add_tab(self, label: str, icon: Any = None) -> Any:
        """A tab in the control column (created once; later calls return the same tab)."""
        if label not in self._tabs_by_label:
            self._tabs_by_label[label] = self.tabs.add_tab(label, icon)
        return self._tabs_by_label[label]


@dataclass
class PanelContext:
    """What a panel is built with."""

    server: viser.ViserServer
    session: DeviceSession
    layout: Layout
    shared: dict[str, Any] = field(default_factory=dict)
    """State panels share by name (e.g. the editor's selection), server-side so every browser tab agrees."""
