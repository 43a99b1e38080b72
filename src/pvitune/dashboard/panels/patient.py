"""Virtual-patient controls (demo and training): what the simulated patient does, how hard they try, how fast.

Changes are sent by one worker thread, latest value wins, so dragging the intent slider does not queue dozens of
commands. The controls follow the device's `status.sim`, so every tab (and any script) agrees.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from ...reference import SPEED_BANDS
from ..device_session import Frame
from ..layout import PanelContext
from ..style import DANGER, MUTED, box, esc

ACTIVITIES = {
    "Walk": "walk", "Stand quietly": "stand", "Rest (seated)": "rest", "Max. plantarflexion (MVC)": "mvc_plantarflex",
    "Max. dorsiflexion (MVC)": "mvc_dorsiflex", "Stand on tip-toes": "tiptoe", "Tap the foot": "tap",
}
"""The activities DESIGN.md names for the `sim` command, as a clinician would say them."""
USER_EDIT_HOLD_S = 3.0
"""After a user change, the device's reported state does not overwrite the controls for this long."""


class PatientControls:
    def __init__(self, ctx: PanelContext) -> None:
        self._session = ctx.session
        gui = ctx.server.gui
        with ctx.layout.add_tab("Patient"):
            self._note = gui.add_html("")
            self._activity = gui.add_dropdown("Activity", tuple(ACTIVITIES))
            self._intent = gui.add_slider("Intent", min=0.0, max=1.0, step=0.05, initial_value=0.1,
                                          hint="Volitional effort 0..1 (high: strong calf push-off in PVI-HVC)")
            self._speed = gui.add_dropdown("Speed", SPEED_BANDS, initial_value="Slow")
            self._result = gui.add_html("")
        for handle in (self._activity, self._intent, self._speed):
            handle.on_update(self._on_user_change)
        self._wanted: dict[str, Any] | None = None
        self._edited_at = 0.0
        self._wake = threading.Event()
        threading.Thread(target=self._sender, name="dashboard-sim-sender", daemon=True).start()

    def _on_user_change(self, event) -> None:
        if event.client is None:
            return
        self._edited_at = time.monotonic()
        self._wanted = {"activity": ACTIVITIES[self._activity.value], "intent": float(self._intent.value),
                        "speed": self._speed.value}
        self._wake.set()

    def _sender(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            wanted, self._wanted = self._wanted, None
            if wanted is None:
                continue
            reply = self._session.command("sim", wanted)
            self._result.content = "" if reply.ok else box(
                f"<b style='color:{DANGER}'>Virtual patient refused</b>: {esc(reply.error)}", "#fff5f5", "#ffc9c9")

    def refresh(self, frame: Frame) -> None:
        sim = (frame.status or {}).get("sim")
        is_sim = sim is not None
        for handle in (self._activity, self._intent, self._speed):
            handle.disabled = not (is_sim and frame.connected)
        if not is_sim:
            backend = (frame.status or {}).get("backend", "unknown")
            self._note.content = box(f"<span style='color:{MUTED}'>This device ({esc(backend)}) is not the virtual "
                                     "patient: nothing to control here.</span>")
            return
        self._note.content = box("<b>Virtual patient</b> · tell the simulated patient what to do, e.g. walk with "
                                 "high intent to see PVI-HVC add push-off.")
        if time.monotonic() - self._edited_at < USER_EDIT_HOLD_S:
            return
        label = next((k for k, v in ACTIVITIES.items() if v == sim.get("activity")), None)
        if label is not None:
            self._activity.value = label
        if isinstance(sim.get("intent"), (int, float)):
            self._intent.value = round(float(sim["intent"]) / 0.05) * 0.05
        if sim.get("speed") in SPEED_BANDS:
            self._speed.value = sim["speed"]
