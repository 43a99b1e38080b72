"""The dashboard application: the hardened server, the layout, the panels and the refresh loop.

One refresh thread does all drawing: it polls the device session (telemetry drained, strides cut, connection
tracked), lets panels observe every frame, and while a browser is connected lets them draw — the GUI in one
`server.atomic()` batch REFRESH_HZ times a second, the 3D scene in its own batch every SCENE_EVERY-th time. GUI
callbacks (viser's thread pool) only change server-side state (draft, selection) or send commands; the next refresh
draws the result, so every tab shows the same thing.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from collections.abc import Callable, Sequence

import viser

from .device_session import DeviceSession, Frame
from .layout import Layout, Panel, PanelContext, PanelFactory
from .panels.curve_editor import CurveEditor
from .panels.emg_bars import EmgBars
from .panels.gait_plot import GaitPlot
from .panels.joint_plots import JointPlots
from .panels.leg_view import LegView
from .panels.patient import PatientControls
from .panels.phase_portrait import PhasePortrait
from .panels.safety import SafetyControls
from .panels.status_strip import StatusStrip
from .panels.tuning import TuningControls
from .scene_geometry import configure_scene
from .server import secure_viser_server

log = logging.getLogger(__name__)

REFRESH_HZ = 30.0
SCENE_EVERY = 2
"""The 3D scene is updated every SCENE_EVERY-th refresh (15 Hz)."""
TABS = (("Tune", viser.Icon.ADJUSTMENTS), ("Patient", viser.Icon.USER))
DEFAULT_PANELS: tuple[PanelFactory, ...] = (
    StatusStrip, SafetyControls, PhasePortrait, GaitPlot, EmgBars, JointPlots, LegView, CurveEditor,
    TuningControls, PatientControls)
"""Built in this order (order within a container is order of creation)."""


class DashboardApp:
    """A running dashboard; `extra_panels` are built after the default ones (e.g. calibration wizards)."""

    def __init__(self, session: DeviceSession, host: str = "127.0.0.1", port: int = 8080,
                 extra_panels: Sequence[PanelFactory] = (), refresh_hz: float = REFRESH_HZ) -> None:
        self.session = session
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print the URL
            self.server = secure_viser_server(host, port, label="pvitune")
        self.server.gui.configure_theme(control_width="large", show_logo=False, show_share_button=False,
                                        brand_color=(28, 126, 214))
        configure_scene(self.server)
        self.layout = Layout.build(self.server, TABS)
        self.context = PanelContext(self.server, session, self.layout)
        self.panels: list[Panel] = [factory(self.context) for factory in (*DEFAULT_PANELS, *extra_panels)]
        self._gui_refreshers = [p.refresh for p in self.panels if hasattr(p, "refresh")]
        self._scene_refreshers = [p.refresh_scene for p in self.panels if hasattr(p, "refresh_scene")]
        self._observers = [p.observe for p in self.panels if hasattr(p, "observe")]
        self.frames = 0
        """Refreshes drawn (only while a browser is connected)."""
        self._failed: set[str] = set()
        self._period = 1.0 / refresh_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dashboard-refresh", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("", "0.0.0.0") else f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.server.get_port()}"

    def refresh_once(self) -> None:
        frame = self.session.poll()
        self._call(self._observers, frame)
        if not self.server.get_clients():
            return  # nobody watching: keep draining, skip drawing (a new tab gets the next frame)
        with self.server.atomic():
            self._call(self._gui_refreshers, frame)
        if self.frames % SCENE_EVERY == 0:
            with self.server.atomic():
                self._call(self._scene_refreshers, frame)
        self.frames += 1

    def _call(self, methods: list[Callable[[Frame], None]], frame: Frame) -> None:
        for method in methods:
            try:
                method(frame)
            except Exception:  # one broken panel must not blank the others (logged once per panel and method)
                key = f"{type(method.__self__).__name__}.{method.__name__}"
                if key not in self._failed:
                    self._failed.add(key)
                    log.exception("%s failed (further failures not logged)", key)

    def _run(self) -> None:
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.refresh_once()
            except Exception:
                log.exception("refresh failed")
            next_t += self._period
            delay = next_t - time.perf_counter()
            if delay < 0:  # behind: skip missed frames rather than bursting
                next_t = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
        self.session.close()
