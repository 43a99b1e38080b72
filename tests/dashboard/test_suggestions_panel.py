"""The Suggestions section never drops the clinician's Suggest click.

Why: after a knob push the section checks the next strides on a worker thread. A Suggest clicked while that check
ran was silently ignored: the button stayed enabled, nothing was shown, and the clinician had to guess that a
second click was needed. Now the click waits for the check (the button says "Working…") and is answered.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from pvitune.dashboard.app import DashboardApp
from pvitune.dashboard.assist import Assist, Verdict
from pvitune.dashboard.panels.tuning import TuningControls
from pvitune.dashboard.replay import ReplaySession
from pvitune.dashboard.walk_buffer import WalkBuffer

from ..common import wait_for

CHECK_S = 1.0


class SlowCheck(Assist):
    """An assistant whose check of the last push is due at once and takes CHECK_S, as on a loaded machine."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.started = threading.Event()
        self.checked = False

    def check_due(self, buffer: WalkBuffer) -> bool:
        return not self.checked

    def check(self, buffer: WalkBuffer, meta: dict[str, object]) -> Verdict | None:
        with self._lock:
            self.started.set()
            time.sleep(CHECK_S)
            self.checked = True
            return None


def test_a_suggest_clicked_while_the_last_push_is_checked_waits_and_is_answered(recordings: Path):
    session = ReplaySession.open(recordings / "pvic.parquet")
    app = DashboardApp(session, "127.0.0.1", 0, refresh_hz=0.001)
    try:
        tuning = next(p for p in app.panels if isinstance(p, TuningControls))
        panel = tuning.suggestions
        frame = wait_for(lambda: (f := session.poll()).config and f, 10, "the replay's config")
        tuning.observe(frame)
        knobs = tuning.knobs
        assert knobs is not None and panel.assist is not None
        panel.assist = SlowCheck(knobs.base, knobs.device_settings)
        revision = panel.assist.revision
        panel.observe(frame)  # the check starts on its worker thread
        assert panel.assist.started.wait(5)

        answered: list[float] = []
        click = threading.Thread(target=lambda: (panel.suggest(), answered.append(time.monotonic())))
        clicked = time.monotonic()
        click.start()
        wait_for(lambda: panel._busy or answered, 5, "the click to be taken")
        assert not answered and panel._busy, "the click was dropped while the check ran"
        panel.refresh(frame)
        assert panel._suggest.label == "Working…" and panel._suggest.disabled
        click.join(10)
        assert answered and panel.assist.checked, "the click was not answered after the check"
        assert panel.assist.revision > revision  # a suggestion or why not ("walk N more strides"), shown
        assert panel.assist.suggestion is not None or panel.assist.message
        assert answered[0] - clicked < CHECK_S + 5
        assert not panel._busy
    finally:
        app.close()
