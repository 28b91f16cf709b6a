"""The five navigation modes against an independent NumPy oracle: motions
composed from their definitions (axis rotations, quaternions, gluLookAt's
published construction), after long sequences, through the real operator."""

import math
import time
import types

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from conftest import orthonormal_error, stand_in_event as event
from devtools import scenes


# ---------------------------------------------------------------- oracle
def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_rotation(axis, angle):
    """Rotation matrix from a unit quaternion (a second, independent route)."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis) * math.sin(angle / 2)
    w = math.cos(angle / 2)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose(rot, pos):
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, pos
    return m


def glu_look_at(eye, center, up):
    """gluLookAt as published: the view matrix M T(-eye); returns its inverse."""
    f = np.subtract(center, eye)
    f = f / np.linalg.norm(f)
    s = np.cross(f, np.asarray(up) / np.linalg.norm(up))
    u = np.cross(s / np.linalg.norm(s), f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s / np.linalg.norm(s), u, -f
    t = np.eye(4)
    t[:3, 3] = -np.asarray(eye)
    return np.linalg.inv(m @ t)


# ---------------------------------------------------------------- helpers
@pytest.fixture
def camera(scene):
    cam = scenes.add_camera(scene, location=(1.0, -8.0, 2.0), target=(0.0, 0.0, 0.5))
    bpy.context.view_layer.update()
    return cam


def step(mode, **kwargs):
    assert bpy.ops.fixed_function.navigate_step(mode=mode, **kwargs) == {"FINISHED"}


def world(cam):
    return np.array(cam.matrix_world, float)


RNG = np.random.default_rng(7)


# ---------------------------------------------------------------- modes
def test_rotate_translate_is_absolute_and_order_free(camera):
    start_angles = np.array(camera.matrix_world.to_euler("XYZ"))
    start_pos = np.array(camera.location)
    moves = [dict(rotate=tuple(RNG.normal(0, 0.2, 3)), translate=tuple(RNG.normal(0, 0.5, 3))) for _ in range(6)]
    start = camera.matrix_world.copy()
    finals = []
    for order in (moves, moves[::-1], [moves[i] for i in (2, 0, 5, 1, 4, 3)]):
        camera.matrix_world = start
        for key in [k for k in list(camera.keys()) if k.startswith("ff_nav")]:
            del camera[key]
        for move in order:
            step("ROTATE_TRANSLATE", **move)
        finals.append(world(camera))
    angles = start_angles + sum(np.array(m["rotate"]) for m in moves)
    expected = pose(rz(angles[2]) @ ry(angles[1]) @ rx(angles[0]),
                    start_pos + sum(np.array(m["translate"]) for m in moves))
    for final in finals:
        assert np.abs(final - expected).max() < 1e-5


def test_rotate_translate_rederives_state_after_outside_moves(camera):
    step("ROTATE_TRANSLATE", rotate=(0.1, 0.0, 0.2))
    camera.location = (5.0, 5.0, 5.0)  # the artist grabbed it
    camera.rotation_euler = (1.0, 0.0, 0.3)
    bpy.context.view_layer.update()
    before = world(camera)
    step("ROTATE_TRANSLATE", translate=(1.0, 0.0, 0.0))
    after = world(camera)
    assert np.abs(after[:3, :3] - before[:3, :3]).max() < 1e-6  # no jump back
    assert np.allclose(after[:3, 3], before[:3, 3] + (1.0, 0.0, 0.0), atol=1e-5)


def test_lookat_matches_glu_after_a_sequence(camera):
    eye = np.array(camera.location)
    target = eye - np.array(camera.matrix_world)[:3, 2][:3] * 10.0
    for _ in range(20):
        d_eye, d_target = RNG.normal(0, 0.4, 3), RNG.normal(0, 0.4, 3)
        step("LOOKAT", translate=tuple(d_eye), target=tuple(d_target))
        eye, target = eye + d_eye, target + d_target
    assert np.abs(world(camera) - glu_look_at(eye, target, (0, 0, 1))).max() < 1e-5
    assert np.allclose(camera["ff_nav_target"], target, atol=1e-5)  # kept per camera


def test_lookat_with_up_parallel_to_view_is_finite(camera):
    camera.location = (0.0, 0.0, 5.0)
    bpy.context.view_layer.update()
    camera["ff_nav_target"] = [0.0, 0.0, 0.0]
    step("LOOKAT")
    m = world(camera)
    assert np.isfinite(m).all() and orthonormal_error(m) < 1e-5
    assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0, abs=1e-5)
    assert np.allclose(-m[:3, 2], (0, 0, -1), atol=1e-6)  # still looks at the target


def test_rolling_ball_single_step(camera):
    target = np.array([0.0, 0.0, 0.5])
    camera["ff_nav_target"] = list(target)
    before = world(camera)
    dx, dy, radius = 40.0, -25.0, 200.0
    step("ROLLING_BALL", mouse=(dx, dy), radius=radius)
    angle = math.atan(math.hypot(dx, dy) / radius)
    axis = before[:3, :3] @ np.array([-dy, dx, 0.0])
    turn = quat_rotation(axis, -angle)  # the scene turns +angle: the camera orbits -angle
    expected = pose(turn @ before[:3, :3], target + turn @ (before[:3, 3] - target))
    after = world(camera)
    assert np.abs(after - expected).max() < 1e-5
    assert np.linalg.norm(after[:3, 3] - target) == pytest.approx(np.linalg.norm(before[:3, 3] - target), abs=1e-5)


def test_rolling_ball_drag_right_turns_the_front_of_the_scene_right(camera):
    camera["ff_nav_target"] = [0.0, 0.0, 0.5]
    before = world(camera)
    step("ROLLING_BALL", mouse=(30.0, 0.0))
    after = world(camera)
    front = np.array([0.0, 0.0, 0.5]) + 0.3 * before[:3, 2]  # a point on the near side of the target
    def cam_x(m):
        return (np.linalg.inv(m) @ np.append(front, 1.0))[0]

    assert cam_x(after) > cam_x(before)


def test_rolling_ball_closed_loop_is_path_dependent(camera):
    camera["ff_nav_target"] = [0.0, 0.0, 0.5]
    before = world(camera)
    for mouse in ((60.0, 0.0), (0.0, 60.0), (-60.0, 0.0), (0.0, -60.0)):
        step("ROLLING_BALL", mouse=mouse)
    after = world(camera)
    assert np.abs(after[:3, :3] - before[:3, :3]).max() > 1e-3  # a loop leaves a net rotation
    def dist(m):
        return np.linalg.norm(m[:3, 3] - (0.0, 0.0, 0.5))

    assert dist(after) == pytest.approx(dist(before), abs=1e-5)


def test_fly_premultiplies_the_view_and_order_matters(camera):
    start = world(camera)
    moves = [(tuple(RNG.normal(0, 0.3, 3)), tuple(RNG.normal(0, 0.5, 3))) for _ in range(30)]
    expected = start.copy()
    for rotate, translate in moves:
        step("FLY", rotate=rotate, translate=translate)
        increment_inverse = pose(np.eye(3), translate) @ pose(rz(rotate[2]) @ ry(rotate[1]) @ rx(rotate[0]), (0, 0, 0))
        view = np.linalg.inv(increment_inverse) @ np.linalg.inv(expected)  # V' = I V
        expected = np.linalg.inv(view)
    assert np.abs(world(camera) - expected).max() < 1e-4
    a, b = dict(rotate=(0.0, 0.5, 0.0)), dict(translate=(0.0, 0.0, -2.0))
    results = []
    for first, second in ((a, b), (b, a)):
        camera.matrix_world = Matrix(start.tolist())
        step("FLY", **first)
        step("FLY", **second)
        results.append(world(camera))
    assert np.abs(results[0] - results[1]).max() > 0.1


def test_fly_forward_is_the_cameras_view_direction(camera):
    before = world(camera)
    step("FLY", translate=(0.0, 0.0, -1.0))
    assert np.allclose(world(camera)[:3, 3], before[:3, 3] - before[:3, 2], atol=1e-5)


def test_mouselook_clamps_pitch_without_yaw_flip_or_roll(camera):
    def heading(m):
        return math.atan2(-m[1, 2], -m[0, 2])

    start_heading = heading(world(camera))
    for _ in range(200):
        step("MOUSELOOK", mouse=(0.0, 40.0))
    m = world(camera)
    forward = -m[:3, 2]
    assert math.degrees(math.asin(forward[2])) == pytest.approx(89.0, abs=1e-3)
    assert heading(m) == pytest.approx(start_heading, abs=1e-4)
    assert abs(m[2, 0]) < 1e-6  # right axis stays horizontal: no roll
    for _ in range(400):
        step("MOUSELOOK", mouse=(13.0, -40.0))
    m = world(camera)
    assert math.degrees(math.asin(-m[2, 2])) == pytest.approx(-89.0, abs=1e-3)
    assert abs(m[2, 0]) < 1e-6 and orthonormal_error(m) < 1e-5


def test_mouselook_moves_in_the_camera_frame(camera):
    before = world(camera)
    step("MOUSELOOK", translate=(0.5, 0.0, -1.0))
    assert np.allclose(world(camera)[:3, 3], before[:3, 3] + before[:3, 0] * 0.5 - before[:3, 2], atol=1e-5)


def test_navigate_step_without_camera_is_a_clear_error(scene):
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.fixed_function.navigate_step(mode="FLY")


# ---------------------------------------------------------------- bad input and constraints
MODES = ["FLY", "ROLLING_BALL", "MOUSELOOK", "ROTATE_TRANSLATE", "LOOKAT"]
POSE_CHANNELS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale")


def startup_camera():
    """Blender's own startup file: Cube, Light and a camera named "Camera"."""
    bpy.ops.wm.read_homefile()
    return bpy.context.scene.camera


@pytest.fixture(params=["added camera", "startup Camera"])
def any_camera(request):
    return startup_camera() if request.param == "startup Camera" else request.getfixturevalue("camera")


def aim_point():
    """The startup scene's Cube, else a new empty at the origin."""
    obj = bpy.data.objects.get("Cube")
    if obj is None:
        obj = bpy.data.objects.new("Aim", None)
        bpy.context.scene.collection.objects.link(obj)
    return obj


def clear_state(cam):
    for key in [k for k in cam.keys() if k.startswith("ff_nav")]:
        del cam[key]


def snapshot(cam):
    """All that navigation could write: channels, world matrix, ff_nav_* properties."""
    props = {k: cam[k].to_list() if hasattr(cam[k], "to_list") else cam[k]
             for k in cam.keys() if k.startswith("ff_nav")}
    return ({n: tuple(getattr(cam, n)) for n in POSE_CHANNELS}, [tuple(row) for row in cam.matrix_world], props)


NON_FINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
ARGUMENT_SIZES = {"rotate": 3, "translate": 3, "mouse": 2, "target": 3, "radius": None}


@pytest.mark.parametrize("value", NON_FINITE.values(), ids=NON_FINITE.keys())
@pytest.mark.parametrize("argument", ARGUMENT_SIZES)
def test_non_finite_input_is_an_error_and_changes_nothing(any_camera, argument, value):
    step("ROTATE_TRANSLATE", rotate=(0.1, 0.0, 0.0))  # stored angles, position and last pose
    step("LOOKAT", target=(0.1, 0.0, 0.0))            # and a look-at target
    before = snapshot(any_camera)
    size = ARGUMENT_SIZES[argument]
    bad = value if size is None else tuple(value if i == 1 else 0.5 for i in range(size))
    for mode in MODES:
        with pytest.raises(RuntimeError, match=f"{argument} is not finite"):
            bpy.ops.fixed_function.navigate_step(mode=mode, **{argument: bad})
        assert snapshot(any_camera) == before, mode


def test_rolling_ball_radius_must_be_positive(camera):
    before = snapshot(camera)
    with pytest.raises(RuntimeError, match="radius must be positive"):
        bpy.ops.fixed_function.navigate_step(mode="ROLLING_BALL", mouse=(10.0, 0.0), radius=0.0)
    assert snapshot(camera) == before


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # NumPy on the zero axes
@pytest.mark.parametrize("case", ["zero scale", "overflow"])
def test_a_step_that_would_give_a_non_finite_pose_is_refused(camera, case):
    if case == "zero scale":  # a degenerate camera: no axes to move along
        camera.scale = (0.0, 0.0, 0.0)
        moves = [("FLY", dict(translate=(0.0, 0.0, -1.0))), ("MOUSELOOK", dict(mouse=(5.0, 0.0))),
                 ("ROTATE_TRANSLATE", dict(rotate=(0.1, 0.0, 0.0))), ("ROLLING_BALL", dict(mouse=(5.0, 0.0)))]
    else:  # finite input whose sum leaves float32
        camera.location = (3e38, 0.0, 0.0)
        moves = [("ROTATE_TRANSLATE", dict(translate=(3e38, 0.0, 0.0))), ("LOOKAT", dict(translate=(3e38, 0.0, 0.0)))]
    bpy.context.view_layer.update()
    before = snapshot(camera)
    for mode, motion in moves:
        with pytest.raises(RuntimeError, match="pose that is not finite"):
            bpy.ops.fixed_function.navigate_step(mode=mode, **motion)
        assert snapshot(camera) == before, mode


STATE_SIZES = {"ff_nav_target": 3, "ff_nav_angles": 3, "ff_nav_position": 3, "ff_nav_last": 16}
CORRUPT = {"too short": lambda n: [1.0] * (n - 1), "too long": lambda n: [1.0] * (n + 1),
           "string": lambda n: " ".join(["0"] * n), "number": lambda n: 5.0,
           "nan": lambda n: [math.nan] + [0.0] * (n - 1), "inf": lambda n: [math.inf] * n,
           "group": lambda n: {"x": 1.0}}


@pytest.mark.parametrize("corrupt", CORRUPT.values(), ids=CORRUPT.keys())
@pytest.mark.parametrize("prop", STATE_SIZES)
def test_hand_edited_state_reads_as_fresh(any_camera, prop, corrupt):
    """A user may type anything into the ff_nav_* custom properties: a
    wrong one counts as absent, so the step equals one without it (the
    others stored and the last pose matching, so they are all used)."""
    start = any_camera.matrix_world.copy()
    motion = dict(rotate=(0.05, 0.02, -0.03), translate=(0.2, -0.1, 0.3), mouse=(12.0, -7.0), target=(0.1, 0.2, 0.0))
    for mode in MODES:
        results = []
        for stored in (corrupt(STATE_SIZES[prop]), None):
            any_camera.matrix_world = start
            clear_state(any_camera)
            step("LOOKAT", target=(0.1, 0.0, 0.0))
            step("ROTATE_TRANSLATE", rotate=(0.1, 0.0, 0.0))
            if stored is None:
                del any_camera[prop]
            else:
                any_camera[prop] = stored
            step(mode, **motion)
            results.append(world(any_camera))
        assert np.isfinite(results[0]).all() and np.abs(results[0] - results[1]).max() < 1e-6, mode


def add_constraint(cam, kind, **settings):
    con = cam.constraints.new(kind)
    con.target = aim_point()
    for name, value in settings.items():
        setattr(con, name, value)
    bpy.context.view_layer.update()
    return con


ROTATION_CONSTRAINTS = {"TRACK_TO": "Track To", "DAMPED_TRACK": "Damped Track", "LOCKED_TRACK": "Locked Track",
                        "COPY_ROTATION": "Copy Rotation", "STRETCH_TO": "Stretch To"}


@pytest.mark.parametrize("kind", ROTATION_CONSTRAINTS)
def test_rotation_constraint_warns_and_moves_the_location_only(any_camera, kind, capfd):
    add_constraint(any_camera, kind)
    before, kept = world(any_camera), {n: tuple(getattr(any_camera, n)) for n in POSE_CHANNELS[1:]}
    capfd.readouterr()
    step("FLY", translate=(0.0, 0.0, -1.0), rotate=(0.0, 0.3, 0.0))
    assert (f"Warning: Camera '{any_camera.name}' has a {ROTATION_CONSTRAINTS[kind]} constraint that overrides "
            "its rotation: navigation moves its location only") in capfd.readouterr().out
    assert {n: tuple(getattr(any_camera, n)) for n in POSE_CHANNELS[1:]} == kept
    bpy.context.view_layer.update()
    after = world(any_camera)
    assert np.allclose(after[:3, 3], before[:3, 3] - before[:3, 2], atol=1e-5)  # along the constrained view
    if kind == "TRACK_TO":  # and still aimed by the constraint
        aim = np.array(aim_point().matrix_world.translation) - after[:3, 3]
        assert np.allclose(-after[:3, 2] / np.linalg.norm(after[:3, 2]), aim / np.linalg.norm(aim), atol=1e-5)


def test_startup_camera_with_a_renamed_track_to_names_it(capfd):
    camera = startup_camera()
    add_constraint(camera, "TRACK_TO").name = "Aim at cube"
    capfd.readouterr()
    step("LOOKAT", translate=(0.5, 0.0, 0.0))
    assert ("Warning: Camera 'Camera' has a Track To constraint 'Aim at cube' that overrides its rotation"
            in capfd.readouterr().out)


@pytest.mark.parametrize("kind, named", [("CHILD_OF", "a Child Of"), ("COPY_TRANSFORMS", "a Copy Transforms")])
def test_whole_transform_constraint_warns_and_leaves_the_camera(any_camera, kind, named, capfd):
    add_constraint(any_camera, kind)
    before = snapshot(any_camera)
    capfd.readouterr()
    for mode in MODES:
        assert bpy.ops.fixed_function.navigate_step(mode=mode, translate=(0.0, 0.0, -1.0)) == {"CANCELLED"}
        assert snapshot(any_camera) == before, mode
    assert (f"Warning: Camera '{any_camera.name}' has {named} constraint that overrides its whole transform"
            in capfd.readouterr().out)


def test_override_message_names_the_constraint_with_its_article(ff):
    from bl_ext.user_default.fixed_function.addon.navigation.state import RotationOverride
    assert RotationOverride("Cam", "Armature", "Armature", keeps_location=False).message().startswith(
        "Camera 'Cam' has an Armature constraint that overrides its whole transform")


@pytest.mark.parametrize("setup", ["disabled", "no influence", "no target", "copy location"])
def test_constraints_that_leave_the_rotation_alone_do_not_warn(any_camera, setup, capfd):
    con = any_camera.constraints.new("COPY_LOCATION" if setup == "copy location" else "TRACK_TO")
    if setup != "no target":
        con.target = aim_point()
    con.enabled = setup != "disabled"
    con.influence = 0.0 if setup == "no influence" else 1.0
    bpy.context.view_layer.update()
    rotation = tuple(any_camera.rotation_euler)
    capfd.readouterr()
    step("FLY", rotate=(0.0, 0.3, 0.0))
    assert "Warning" not in capfd.readouterr().out
    assert tuple(any_camera.rotation_euler) != rotation


# ---------------------------------------------------------------- modal path, with stand-in events
def test_session_cancel_restores_the_start_pose_exactly(camera):
    from bl_ext.user_default.fixed_function.addon.navigation.session import CANCEL, CameraTarget, NavigationSession
    channels = {n: tuple(getattr(camera, n)) for n in CameraTarget.CHANNELS}
    session = NavigationSession("FLY", CameraTarget(camera), now=0.0)
    session.handle(event("W"))
    session.handle(event("MOUSEMOVE", value="NOTHING", x=0, y=0))
    session.handle(event("MOUSEMOVE", value="NOTHING", x=30, y=12))
    for i in range(1, 20):
        session.tick(i / 60.0)
    assert tuple(camera.location) != channels["location"]
    assert session.handle(event("ESC")) == CANCEL
    assert {n: tuple(getattr(camera, n)) for n in CameraTarget.CHANNELS} == channels
    assert not any(k.startswith("ff_nav") for k in camera.keys())


@pytest.mark.parametrize("auto_key", [False, True])
def test_session_confirm_auto_keys_only_when_asked(scene, camera, auto_key):
    from bl_ext.user_default.fixed_function.addon.navigation.session import CONFIRM, CameraTarget, NavigationSession
    scene.tool_settings.use_keyframe_insert_auto = auto_key
    target = CameraTarget(camera)
    session = NavigationSession("LOOKAT", target, now=0.0)
    session.handle(event("D"))
    session.tick(0.5)
    assert session.handle(event("RET")) == CONFIRM
    target.confirm(scene)
    has_keys = camera.animation_data is not None and camera.animation_data.action is not None
    assert has_keys == auto_key


def stand_in_context(scene, calls):
    """What a 3D Viewport looking through the camera gives the operator;
    what it is asked to do goes to ``calls``."""
    wm = types.SimpleNamespace(event_timer_add=lambda *a, **k: "timer",
                               event_timer_remove=lambda t: calls.append(("timer removed", t)),
                               modal_handler_add=lambda op: calls.append("modal"))
    area = types.SimpleNamespace(header_text_set=lambda text: calls.append(("header", text)))
    return types.SimpleNamespace(region_data=types.SimpleNamespace(view_perspective="CAMERA"), scene=scene,
                                 window_manager=wm, area=area, window=None)


def test_modal_operator_code_with_stand_in_context(scene, camera):
    """The operator's own invoke/modal run on stand-ins for what a 3D
    Viewport gives it (headless Blender has no window or events)."""
    from bl_ext.user_default.fixed_function.addon.operators.navigate import FIXED_FUNCTION_OT_navigate as Op
    calls = []
    ctx = stand_in_context(scene, calls)
    start = world(camera)
    op = types.SimpleNamespace(mode="FLY")
    assert Op.invoke(op, ctx, event("MOUSEMOVE", "NOTHING")) == {"RUNNING_MODAL"}
    assert "modal" in calls and any(c[0] == "header" and "Fly" in c[1] for c in calls if isinstance(c, tuple))
    assert Op.modal(op, ctx, event("W")) == {"RUNNING_MODAL"}
    time.sleep(0.05)
    assert Op.modal(op, ctx, event("TIMER", "NOTHING")) == {"RUNNING_MODAL"}
    moved = world(camera)
    assert np.linalg.norm(moved[:3, 3] - start[:3, 3]) > 0.05  # flew forward for the elapsed time
    assert Op.modal(op, ctx, event("ESC")) == {"CANCELLED"}
    assert np.allclose(np.array([*camera.location]), start[:3, 3], atol=1e-6)
    assert ("timer removed", "timer") in calls and ("header", None) in calls
    Op.invoke(op, ctx, event("MOUSEMOVE", "NOTHING"))
    Op.modal(op, ctx, event("D"))
    time.sleep(0.02)
    Op.modal(op, ctx, event("TIMER", "NOTHING"))
    assert Op.modal(op, ctx, event("RET")) == {"FINISHED"}
    assert np.linalg.norm(world(camera)[:3, 3] - start[:3, 3]) > 0.01


@pytest.mark.parametrize("kind, label, keeps_location", [("TRACK_TO", "Track To", True),
                                                          ("CHILD_OF", "Child Of", False)])
def test_modal_operator_warns_on_a_constrained_camera(kind, label, keeps_location):
    """In the startup scene: a Track To camera flies with its location
    only; a Child Of camera is not navigated at all."""
    from bl_ext.user_default.fixed_function.addon.operators.navigate import FIXED_FUNCTION_OT_navigate as Op
    camera = startup_camera()
    add_constraint(camera, kind)
    calls, reports = [], []
    ctx = stand_in_context(bpy.context.scene, calls)
    op = types.SimpleNamespace(mode="FLY", report=lambda kinds, message: reports.append((kinds, message)))
    kept, location = {n: tuple(getattr(camera, n)) for n in POSE_CHANNELS[1:]}, tuple(camera.location)
    result = Op.invoke(op, ctx, event("MOUSEMOVE", "NOTHING"))
    assert reports == [({"WARNING"}, f"Camera 'Camera' has a {label} constraint that overrides its "
                        + ("rotation: navigation moves its location only" if keeps_location else
                           "whole transform: navigation leaves it unchanged (disable the constraint to navigate)"))]
    if not keeps_location:
        assert result == {"CANCELLED"} and "modal" not in calls
        return
    assert result == {"RUNNING_MODAL"}
    for key in ("W", "LEFT_ARROW"):
        Op.modal(op, ctx, event(key))
    time.sleep(0.05)
    Op.modal(op, ctx, event("TIMER", "NOTHING"))
    assert tuple(camera.location) != location
    assert {n: tuple(getattr(camera, n)) for n in POSE_CHANNELS[1:]} == kept
    assert Op.modal(op, ctx, event("ESC")) == {"CANCELLED"} and tuple(camera.location) == location


def test_session_on_a_viewport_view(ff):
    """Not looking through the camera, the session moves the viewport view:
    a stand-in RegionView3D with Blender's attribute names."""
    from mathutils import Quaternion, Vector
    from bl_ext.user_default.fixed_function.addon.navigation.session import CANCEL, NavigationSession, ViewTarget
    pose = Matrix.Translation((0.0, -5.0, 1.0)) @ Matrix.Rotation(1.3, 4, "X")
    rv3d = types.SimpleNamespace(view_matrix=pose.inverted(), view_location=Vector((0.0, 0.0, 0.0)),
                                 view_rotation=Quaternion((1.0, 0.0, 0.0, 0.0)), view_distance=5.0,
                                 as_pointer=lambda: 12345)
    session = NavigationSession("MOUSELOOK", ViewTarget(rv3d), now=0.0)
    session.handle(event("W"))
    session.tick(0.5)
    moved = np.array(rv3d.view_matrix.inverted(), float)
    expected = np.array(pose, float)[:3, 3] - np.array(pose, float)[:3, 2] * 2.0 * 0.5  # 2 units/s forward
    assert np.allclose(moved[:3, 3], expected, atol=1e-4) and orthonormal_error(moved) < 1e-5
    rv3d.view_location, rv3d.view_distance = Vector((9.0, 9.0, 9.0)), 1.0
    assert session.handle(event("ESC")) == CANCEL
    assert tuple(rv3d.view_location) == (0.0, 0.0, 0.0) and rv3d.view_distance == 5.0
