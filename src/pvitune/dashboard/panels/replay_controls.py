"""The replay's transport, in the header (always in view): what is being played, pause and play, the speed, and a
position slider to scrub. Built by `pvitune dashboard --replay FILE` only.

The replay waits, paused at its start, for the first browser tab to connect, then plays: a clinician who opens the
page a minute after starting `pvitune dashboard --replay` sees the trial from its beginning, not its last frame.
The slider follows the replay twice a second (a value written from here is not a scrub: its event has no client);
dragging it is a scrub.
"""

from __future__ import annotations

import viser
from typing_extensions import override

from ..device_session import Frame
from ..handles import set_value
from ..layout import PanelContext
from ..panel import Panel
from ..replay import NO_DEVICE, SPEEDS, ReplaySession
from ..style import MODE_BLUE, badge, esc

PLAY, PAUSE = "Play", "Pause"
SLIDER_EVERY_S = 0.5
"""The position slider is redrawn when the replay has moved this far from it."""


def speed_label(speed: float) -> str:
    return f"{speed:g}×"


def clock(seconds: float) -> str:
    """"1:05" (minutes and seconds)."""
    seconds = max(0.0, seconds)
    return f"{int(seconds // 60)}:{int(seconds % 60):02d}"


class ReplayControls(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        if not isinstance(ctx.session, ReplaySession):
            raise ValueError("ReplayControls needs a ReplaySession (pvitune dashboard --replay FILE)")
        self.session = ctx.session
        self.player = ctx.session.player
        gui = ctx.server.gui
        with ctx.layout.header:
            self._html = gui.add_html("")
            self._play = gui.add_button_group("Replay", (PAUSE, *(speed_label(s) for s in SPEEDS)))
            self._position = gui.add_slider("Position (s)", min=0.0, max=max(0.1, round(self.player.duration_s, 1)),
                                            step=0.1, initial_value=0.0)
        self._play.on_click(self._on_button)
        self._position.on_update(self._on_position)
        self._shown = 0.0
        self.player.pause()
        self._first_viewer = True
        ctx.server.on_client_connect(self._on_connect)

    def _on_connect(self, _client: viser.ClientHandle) -> None:
        if self._first_viewer:
            self._first_viewer = False
            self.player.play()

    def _on_button(self, event: viser.GuiEvent) -> None:
        value = event.target.value
        if value == PLAY:
            self.player.play()
        elif value == PAUSE:
            self.player.pause()
        else:
            self.player.set_speed(next(s for s in SPEEDS if speed_label(s) == value))

    def _on_position(self, event: viser.GuiEvent) -> None:
        if event.client is not None:  # the clinician dragged it (not the refresh following the replay)
            self.seek(float(self._position.value))

    def seek(self, seconds_in: float) -> None:
        """Jump to `seconds_in` seconds from the recording's start."""
        self.player.seek(self.player.start_s + seconds_in)

    @override
    def refresh(self, frame: Frame) -> None:
        p = self.player
        at = p.position() - p.start_s
        paused = p.paused
        self._play.options = ((PLAY if paused else PAUSE), *(speed_label(s) for s in SPEEDS))
        state = "paused" if paused else f"playing at {speed_label(p.speed)}"
        self._html.content = (
            f"<div data-testid='replay-status' data-paused='{int(paused)}' data-position='{at:.2f}' "
            f"data-speed='{p.speed:g}' style='border-left:6px solid {MODE_BLUE};background:#f8f9fa;"
            f"border-radius:6px;padding:4px 10px;margin-bottom:3px'>{badge('REPLAY', MODE_BLUE)} "
            f"<b>{esc(self.session.source)}</b> · {clock(at)} / {clock(p.duration_s)} · {esc(state)}"
            f"<div style='color:#495057'>No device: the controls answer “{esc(NO_DEVICE)}”.</div></div>")
        if abs(at - self._shown) >= SLIDER_EVERY_S or (paused and at != self._shown):
            self._shown = at
            set_value(self._position, round(min(at, self._position.max), 1))
