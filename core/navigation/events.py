"""Blender events to :class:`Motion` increments, without bpy.

The modal operator feeds every event to :meth:`EventTranslator.handle` and,
on each timer tick, asks :meth:`EventTranslator.tick` for the motion of the
elapsed time: held keys move at a speed in units (or radians) per second, so
motion does not depend on the frame rate; mouse moves are per event.  Any
object with Blender's event attributes (type, value, shift, alt,
mouse_region_x, mouse_region_y) will do, which is how tests drive it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .controllers import Motion

CONFIRM, CANCEL = "CONFIRM", "CANCEL"
CONFIRM_KEYS = {"LEFTMOUSE", "RET", "NUMPAD_ENTER", "SPACE"}
CANCEL_KEYS = {"RIGHTMOUSE", "ESC"}

# key -> (channel, axis, sign); channels: translate, rotate, target
MOVE_KEYS = {"D": ("translate", 0, 1), "A": ("translate", 0, -1), "E": ("translate", 2, 1),
             "Q": ("translate", 2, -1)}
CAMERA_FORWARD = {"W": ("translate", 2, -1), "S": ("translate", 2, 1)}  # camera looks down -Z
WORLD_FORWARD = {"W": ("translate", 1, 1), "S": ("translate", 1, -1)}   # world +Y
WORLD_TURN = {"UP_ARROW": ("rotate", 0, 1), "DOWN_ARROW": ("rotate", 0, -1),      # pitch about X
              "LEFT_ARROW": ("rotate", 2, 1), "RIGHT_ARROW": ("rotate", 2, -1),   # yaw about Z
              "Z": ("rotate", 1, -1), "C": ("rotate", 1, 1)}                       # roll about Y
CAMERA_TURN = {"UP_ARROW": ("rotate", 0, 1), "DOWN_ARROW": ("rotate", 0, -1),
               "LEFT_ARROW": ("rotate", 1, 1), "RIGHT_ARROW": ("rotate", 1, -1),
               "Z": ("rotate", 2, 1), "C": ("rotate", 2, -1)}
TARGET_KEYS = {"RIGHT_ARROW": ("target", 0, 1), "LEFT_ARROW": ("target", 0, -1),
               "UP_ARROW": ("target", 1, 1), "DOWN_ARROW": ("target", 1, -1),
               "PAGE_UP": ("target", 2, 1), "PAGE_DOWN": ("target", 2, -1)}

KEYMAPS = {
    "ROTATE_TRANSLATE": {**MOVE_KEYS, **WORLD_FORWARD, **WORLD_TURN},
    "LOOKAT": {**MOVE_KEYS, **WORLD_FORWARD, **TARGET_KEYS},
    "ROLLING_BALL": {**TARGET_KEYS},
    "FLY": {**MOVE_KEYS, **CAMERA_FORWARD, **CAMERA_TURN},
    "MOUSELOOK": {**MOVE_KEYS, **CAMERA_FORWARD},
}

HELP = {
    "ROTATE_TRANSLATE": "WASD/QE move (world)  Arrows pitch/yaw, Z/C roll (world)",
    "LOOKAT": "WASD/QE move eye (world)  Arrows, PgUp/PgDn move target",
    "ROLLING_BALL": "Drag to roll the ball  Arrows, PgUp/PgDn move target",
    "FLY": "WASD/QE move  Mouse, Arrows pitch/yaw  Z/C roll (camera)",
    "MOUSELOOK": "Mouse look  WASD/QE move (camera)",
}
COMMON_HELP = "LMB/Enter confirm  RMB/Esc cancel  Shift faster  Alt slower  Wheel speed"


@dataclass
class Speeds:
    move: float = 2.0        # units per second
    turn: float = 1.0        # radians per second
    target: float = 2.0      # units per second
    mouse_turn: float = 0.004  # radians per pixel (FLY)
    fast: float = 4.0        # Shift
    slow: float = 0.25       # Alt
    wheel_step: float = 1.25


@dataclass
class EventTranslator:
    mode: str
    speeds: Speeds = field(default_factory=Speeds)
    scale: float = 1.0
    held: set = field(default_factory=set)
    shift: bool = False
    alt: bool = False
    _mouse: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _last_mouse: tuple | None = None

    def header(self) -> str:
        return f"{self.mode.replace('_', ' ').title()}: {HELP[self.mode]}  |  {COMMON_HELP}  |  speed x{self.scale:.2f}"

    def handle(self, event) -> str | None:
        """Take one event; CONFIRM or CANCEL when it ends the navigation."""
        self.shift, self.alt = bool(event.shift), bool(event.alt)
        kind, value = event.type, event.value
        if kind in CANCEL_KEYS and value == "PRESS":
            return CANCEL
        if kind in CONFIRM_KEYS and value == "PRESS":
            return CONFIRM
        if kind == "MOUSEMOVE":
            position = (event.mouse_region_x, event.mouse_region_y)
            if self._last_mouse is not None:
                self._mouse += np.subtract(position, self._last_mouse)
            self._last_mouse = position
        elif kind in ("WHEELUPMOUSE", "WHEELDOWNMOUSE"):
            step = self.speeds.wheel_step
            self.scale *= step if kind == "WHEELUPMOUSE" else 1.0 / step
        elif kind in KEYMAPS[self.mode]:
            if value == "PRESS":
                self.held.add(kind)
            elif value == "RELEASE":
                self.held.discard(kind)
        return None

    def tick(self, seconds: float) -> Motion:
        """The motion of ``seconds`` of held keys plus the mouse moves since
        the last tick."""
        factor = self.scale * (self.speeds.fast if self.shift else 1.0) * (self.speeds.slow if self.alt else 1.0)
        channels = {"translate": np.zeros(3), "rotate": np.zeros(3), "target": np.zeros(3)}
        rates = {"translate": self.speeds.move, "rotate": self.speeds.turn, "target": self.speeds.target}
        for key in self.held:
            channel, axis, sign = KEYMAPS[self.mode][key]
            channels[channel][axis] += sign * rates[channel] * factor * seconds
        mouse = self._mouse.copy()
        self._mouse[:] = 0.0
        if self.mode == "FLY":  # mouse turns the camera: right yaws right, up pitches up
            channels["rotate"] += np.array([mouse[1], -mouse[0], 0.0]) * self.speeds.mouse_turn
            mouse[:] = 0.0
        return Motion(rotate=tuple(channels["rotate"]), translate=tuple(channels["translate"]),
                      mouse=(float(mouse[0]), float(mouse[1])), target=tuple(channels["target"]))
