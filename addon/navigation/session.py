"""One interactive navigation, from invoke to confirm or cancel.

The modal operator only forwards Blender's events and timer ticks here; the
session turns them into controller steps on a *pose target* (the scene
camera or a viewport view).  Modal operators get no events headless, so
tests drive a session directly with stand-in events.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from ...core.navigation import NavState, controller_for
from ...core.navigation.events import CANCEL, CONFIRM, EventTranslator
from . import state as navigation_state


class CameraTarget:
    """The scene camera: pose in matrix_world, state in custom properties.
    ``override`` is the constraint that sets its rotation, if any: then only
    the location is written, and the operator warns on invoke (and does not
    start when the constraint sets the whole transform)."""

    CHANNELS = ("location", *navigation_state.ROTATION_AND_SCALE)

    def __init__(self, obj: bpy.types.Object):
        self.obj = obj
        self.override = navigation_state.rotation_override(obj)
        self.state = navigation_state.load(obj)
        self._start = {name: tuple(getattr(obj, name)) for name in self.CHANNELS}
        self._start_props = {p: obj[p] for p in navigation_state.PROPS.values() if p in obj}

    def matrix(self) -> np.ndarray:
        return navigation_state.matrix_of(self.obj)

    def write(self, matrix: np.ndarray) -> None:
        navigation_state.write(self.obj, matrix, self.state, location_only=self.override is not None)

    def restore(self) -> None:
        for name, value in self._start.items():
            setattr(self.obj, name, value)
        for prop in navigation_state.PROPS.values():
            if prop in self._start_props:
                self.obj[prop] = self._start_props[prop]
            elif prop in self.obj:
                del self.obj[prop]

    def confirm(self, scene: bpy.types.Scene) -> None:
        if scene.tool_settings.use_keyframe_insert_auto:
            self.obj.keyframe_insert("location")
            rotation = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(
                self.obj.rotation_mode, "rotation_euler")
            self.obj.keyframe_insert(rotation)


class ViewTarget:
    """A viewport view (RegionView3D): its view matrix is the inverse pose."""

    override = None  # no constraints on a view
    _states: dict[int, NavState] = {}

    def __init__(self, rv3d: bpy.types.RegionView3D):
        self.rv3d = rv3d
        self.state = self._states.setdefault(rv3d.as_pointer(), NavState())
        self._start = (rv3d.view_location.copy(), rv3d.view_rotation.copy(), rv3d.view_distance)

    def matrix(self) -> np.ndarray:
        return np.array(self.rv3d.view_matrix.inverted(), float)

    def write(self, matrix: np.ndarray) -> None:
        self.rv3d.view_matrix = Matrix(matrix.tolist()).inverted()
        self.state.last_matrix = matrix

    def restore(self) -> None:
        self.rv3d.view_location, self.rv3d.view_rotation, self.rv3d.view_distance = self._start

    def confirm(self, scene: bpy.types.Scene) -> None:
        pass


class NavigationSession:
    def __init__(self, mode: str, target, now: float, **options):
        self.target = target
        self.controller = controller_for(mode, **options)
        self.translator = EventTranslator(mode)
        self.last_time = now

    def header(self) -> str:
        return self.translator.header()

    def handle(self, event) -> str | None:
        """CONFIRM or CANCEL when the event ends the session (after which the
        target is already restored on cancel)."""
        action = self.translator.handle(event)
        if action == CANCEL:
            self.target.restore()
        return action

    def tick(self, now: float) -> None:
        motion = self.translator.tick(max(0.0, now - self.last_time))
        self.last_time = now
        self.target.write(self.controller.step(self.target.matrix(), motion, self.target.state))


__all__ = ["CameraTarget", "ViewTarget", "NavigationSession", "CONFIRM", "CANCEL"]
