"""Where panels go, and what a panel is built with.

The screen: two columns of live plots on the left ("Walking": phase portrait, gait %, EMG; "Ankle": angle, torque,
power against gait %), the 3D scene in the middle (the leg and the curve editor), and the control column on the
right: the status strip, the emergency stop and the mode buttons on top — outside any tab, so always in view —
then one tab per task ("Tune", "Patient", "Calibrate", "Profiles", "Session").

A panel (`panel.Panel`) is built with a `PanelContext`: `ctx.layout` says where its elements go
(`ctx.layout.add_tab("Calibrate")` gives it a tab), `ctx.session` is the device, `ctx.calibration` the profile
keeper and wizard runner the Calibrate and Profiles tabs share, `ctx.trials` the Session tab's trials.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import viser

from .access import LOCAL, Access
from .device_session import DeviceSession
from .patient_reference import ShownReference, shown_reference

if TYPE_CHECKING:
    from .calibration import Calibration
    from .trials import SessionTrials

ANKLE_WIDTH = 370
CONTROLS_WIDTH = 400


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


@dataclass(frozen=True)
class PanelContext:
    """What a panel is built with."""

    server: viser.ViserServer
    session: DeviceSession
    layout: Layout
    calibration: Calibration | None = None
    """The profile keeper and wizard runner (None: a dashboard without the Calibrate and Profiles tabs)."""
    access: Access = LOCAL
    """Who this dashboard is and what its role allows (`access.can_tune`; a viewer may only watch and stop)."""
    trials: SessionTrials | None = None
    """This session's trials (None: a dashboard without the Session tab, e.g. a replay)."""

    def shown_reference(self, status: Mapping[str, Any] | None) -> ShownReference:
        """The reference the live plots show: the loaded profile's choice, else the virtual patient's band, else
        slow walking (reads the keeper's active profile, no I/O: the refresh thread calls it)."""
        keeper = self.calibration.keeper if self.calibration is not None else None
        return shown_reference(keeper.active if keeper is not None else None, status)

    def require_calibration(self) -> Calibration:
        """For the panels that cannot work without it."""
        if self.calibration is None:
            raise ValueError("this panel needs DashboardApp(..., calibration=Calibration.build(...))")
        return self.calibration
