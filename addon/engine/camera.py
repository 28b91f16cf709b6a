"""The render camera as matrices: Blender's camera read, GL's matrices made
(``core.projection``)."""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core.projection import affine_inverse, projection


@dataclass
class View:
    """A viewer: its world matrix, world-to-eye and eye-to-clip matrices."""

    camera_matrix: np.ndarray
    view: np.ndarray
    projection: np.ndarray


def render_size(scene: bpy.types.Scene) -> tuple[int, int]:
    """The render's pixel size (resolution times its percentage)."""
    render = scene.render
    scale = render.resolution_percentage / 100.0
    return max(1, int(render.resolution_x * scale)), max(1, int(render.resolution_y * scale))


def camera_view(camera: bpy.types.Object, scene: bpy.types.Scene) -> tuple[View, str | None]:
    """The view through ``camera`` (evaluated) for ``scene``'s render
    size, and a line for the report where the camera is one GL cannot be
    (a panoramic one is drawn as a perspective one)."""
    data = camera.data
    matrix = np.array(camera.matrix_world, float)
    frame = [tuple(corner) for corner in data.view_frame(scene=scene)]
    problem = None
    if data.type == "PANO":
        problem = f"Camera {camera.name!r} is panoramic: drawn as a perspective camera"
    near, far = max(float(data.clip_start), 1e-6), float(data.clip_end)
    far = far if far > near else near * 2.0
    return View(matrix, affine_inverse(matrix), projection(frame, data.type == "ORTHO", near, far)), problem


def viewport_view(view_matrix, window_matrix) -> View:
    """The view a 3D viewport draws with (``RegionView3D.view_matrix`` and
    ``window_matrix``)."""
    view = np.array(view_matrix, float)
    return View(affine_inverse(view), view, np.array(window_matrix, float))
