"""The prosthetic leg in 3D: the shank swings with the measured tibia angle, the foot turns with the ankle angle.

A translucent foot shows where the able-bodied ankle would be at the same gait %, so a lack of push-off is visible
without reading a plot. The knee is pinned (the thigh is not measured).
"""

from __future__ import annotations

import math
from typing import TypedDict

import numpy as np
from typing_extensions import override

from ..device_session import Frame
from ..layout import PanelContext
from ..panel import Panel
from ..preview import reference_kinematics
from ..scene_geometry import KNEE, SHANK_LENGTH, pitch_wxyz
from ..style import RGB, fmt
from ..vocabulary import mode_label

TITLE = "Prosthesis, side view (walking →)"
FOOT_LENGTH, FOOT_HEIGHT, FOOT_WIDTH = 0.36, 0.07, 0.12
HEEL_BEHIND_ANKLE = 0.07


class _Shadows(TypedDict):
    cast_shadow: bool
    receive_shadow: bool


FLAT: _Shadows = {"cast_shadow": False, "receive_shadow": False}
"""No shadows: a flat, diagram-like leg."""


class LegView(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        scene = ctx.server.scene
        self._reference = ctx.shown_reference
        self._knee = scene.add_frame("/leg", show_axes=False, position=KNEE)
        scene.add_icosphere("/leg/knee", radius=0.06, color=RGB["shank"], **FLAT)
        scene.add_box("/leg/socket", color=(206, 212, 218), dimensions=(0.15, 0.15, 0.2), position=(0, 0, -0.04),
                      **FLAT)
        scene.add_cylinder("/leg/pylon", radius=0.03, height=SHANK_LENGTH, color=RGB["shank"],
                           position=(0.0, 0.0, -SHANK_LENGTH / 2), **FLAT)
        self._ankle = scene.add_frame("/leg/ankle", show_axes=False, position=(0.0, 0.0, -SHANK_LENGTH))
        scene.add_icosphere("/leg/ankle/joint", radius=0.04, color=RGB["joint"], **FLAT)
        foot_centre = (FOOT_LENGTH / 2 - HEEL_BEHIND_ANKLE, 0.0, -FOOT_HEIGHT / 2 - 0.02)
        scene.add_box("/leg/ankle/foot", color=RGB["foot"], dimensions=(FOOT_LENGTH, FOOT_WIDTH, FOOT_HEIGHT),
                      position=foot_centre, **FLAT)
        self._ghost = scene.add_frame("/leg/ghost", show_axes=False, position=(0.0, 0.0, -SHANK_LENGTH))
        scene.add_box("/leg/ghost/foot", color=(134, 142, 150), opacity=0.3,
                      dimensions=(FOOT_LENGTH, FOOT_WIDTH * 0.9, FOOT_HEIGHT), position=foot_centre, **FLAT)
        self._label = scene.add_label("/leg_label", "", position=(KNEE[0] + 0.5, 0.0, KNEE[2] - 0.25),
                                      anchor="center-left", font_screen_scale=1.0)
        self._title = scene.add_label("/leg_title", TITLE, position=(KNEE[0], 0.0, KNEE[2] + 0.15),
                                      anchor="bottom-center")

    @override
    def refresh_scene(self, frame: Frame) -> None:
        shown = self._reference(frame.status)
        title = f"{TITLE}\ngrey foot: able-bodied, {shown.name}"
        if self._title.text != title:
            self._title.text = title
        s = frame.latest
        if s is None:
            self._label.text = "waiting for telemetry…"
            return
        if not (frame.connected and frame.streaming):
            self._label.text = "⚠ NOT LIVE\nno data from\nthe device"
            return
        tibia, ankle = _num(s.get("tibia_angle_deg")), _num(s.get("ankle_angle_deg"))
        if math.isfinite(tibia):
            self._knee.wxyz = pitch_wxyz(tibia)
        if math.isfinite(ankle):
            self._ankle.wxyz = pitch_wxyz(ankle)
        gait = _num(s.get("gait_pct"))
        if math.isfinite(gait):
            kin = reference_kinematics(shown.choice)
            self._ghost.visible = True
            self._ghost.wxyz = pitch_wxyz(float(np.interp(gait, kin.pct, kin.ankle_deg)))
        else:
            self._ghost.visible = False
        mode = mode_label(s.get("mode"))
        self._label.text = (f"tibia {fmt(tibia, 1, '°')}\nankle {fmt(ankle, 1, '°')}\n"
                            f"torque {fmt(_num(s.get('torque_nm')), 1, ' Nm')}\n"
                            f"gait {fmt(gait, 0, ' %')}\n{mode}")


def _num(v: object) -> float:
    return float(v) if isinstance(v, (int, float)) else math.nan
