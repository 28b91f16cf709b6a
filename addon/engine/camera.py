"""The render camera as matrices: Blender's camera read, GL's matrices made
(``core.projection``)."""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core.projection import affine_inverse, lens_points, projection


@dataclass
class View:
    """A viewer: its world matrix, world-to-eye and eye-to-clip matrices."""

    camera_matrix: np.ndarray
    view: np.ndarray
    projection: np.ndarray


def render_size(scene: bpy.types.Scene) -> tuple[int, int]:
    """The whole frame's pixel size: resolution times its percentage in
    whole numbers, as Blender sizes its result (29 % of 100 is 29 pixels;
    ``int(100 * 0.29)`` would be 28)."""
    render = scene.render
    percentage = render.resolution_percentage
    return max(1, render.resolution_x * percentage // 100), max(1, render.resolution_y * percentage // 100)


def render_region(scene: bpy.types.Scene, width: int, height: int) -> tuple[int, int, int, int]:
    """The pixels a render draws of the ``width`` x ``height`` frame: x, y
    (from the bottom left), width, height.  The whole frame, or Render
    Region's border, rounded as Blender and Cycles round it: each edge is
    the border's single-precision fraction times the frame's size,
    truncated.  Blender sizes its result to that region (cropped or not:
    without Crop it places the region in the whole frame itself)."""
    render = scene.render
    if not render.use_border:
        return 0, 0, width, height
    fractions = np.array([render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y],
                         np.float32)
    sizes = np.array([width, width, height, height], np.float32)
    left, right, bottom, top = (int(v) for v in np.clip(fractions, 0.0, 1.0) * sizes)
    return left, bottom, max(1, right - left), max(1, top - bottom)


def camera_view(camera: bpy.types.Object, scene: bpy.types.Scene,
                eye: bpy.types.RenderEngine | None = None) -> tuple[View, str | None]:
    """The view through ``camera`` (evaluated) for ``scene``'s whole frame,
    and a line for the report where the camera is one GL cannot be (a
    panoramic one is drawn as a perspective one).  With ``eye`` (the render
    engine, its active view set) the view is that stereo eye's, as Blender
    places it for Cycles: the eye's matrix, and its shift (off-axis
    convergence moves each eye's image)."""
    data = camera.data
    matrix = np.array(camera.matrix_world, float)
    frame = np.array([tuple(corner) for corner in data.view_frame(scene=scene)], float)
    if eye is not None:
        spherical = eye.use_spherical_stereo(camera)
        matrix = np.array(eye.camera_model_matrix(camera, use_spherical_stereo=spherical), float)
        shift = eye.camera_shift_x(camera, use_spherical_stereo=spherical) - data.shift_x
        frame[:, 0] += shift * _shift_unit(frame, data.sensor_fit)
    problem = None
    if data.type == "PANO":
        problem = f"Camera {camera.name!r} is panoramic: drawn as a perspective camera"
    near, far = max(float(data.clip_start), 1e-6), float(data.clip_end)
    far = far if far > near else near * 2.0
    return View(matrix, affine_inverse(matrix), projection(frame, data.type == "ORTHO", near, far)), problem


def _shift_unit(frame: np.ndarray, sensor_fit: str) -> float:
    """What a shift of 1 moves the view frame by: its width or height,
    whichever the sensor fit measures (the larger for Auto), as Blender's
    view plane has it."""
    width, height = frame[0, 0] - frame[3, 0], frame[0, 1] - frame[1, 1]
    return {"HORIZONTAL": width, "VERTICAL": height}.get(sensor_fit, max(width, height))


def viewport_view(view_matrix, window_matrix) -> View:
    """The view a 3D viewport draws with (``RegionView3D.view_matrix`` and
    ``window_matrix``)."""
    view = np.array(view_matrix, float)
    return View(affine_inverse(view), view, np.array(window_matrix, float))


def aperture(camera: bpy.types.Object, count: int) -> tuple[np.ndarray, float] | None:
    """Where each of ``count`` samples looks through the lens, (count, 2)
    in camera x and y, and the focus distance, for ``camera`` (evaluated)
    with depth of field; None without.  Cycles' thin lens
    (``blender/camera.cpp``): the aperture's radius is the focal length
    over twice the f-stop (in metres; 1 / (2 f-stop) orthographic), the
    focus the distance along the view axis to the focus object, else the
    focus distance."""
    data = camera.data
    dof = data.dof
    if not dof.use_dof:
        return None
    fstop = max(float(dof.aperture_fstop), 1e-5)
    radius = 1.0 / (2.0 * fstop) if data.type == "ORTHO" else float(data.lens) * 1e-3 / (2.0 * fstop)
    focus = float(dof.focus_distance)
    if dof.focus_object is not None:
        to_focus = np.linalg.inv(np.array(camera.matrix_world, float)) @ np.array(dof.focus_object.matrix_world, float)
        focus = abs(float(to_focus[2, 3]))
    blades = int(dof.aperture_blades) if dof.aperture_blades >= 3 else 0
    points = lens_points(count, blades, float(dof.aperture_rotation), float(dof.aperture_ratio)) * radius
    return points, max(focus, 1e-6)
