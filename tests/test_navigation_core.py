"""Navigation's bpy-free side (``core/navigation``, no Blender): the five
controllers over long random sequences in float32, what the package
imports, and the event translator's timing and speed modifiers.  The
modes against the NumPy oracle, through the real operator, are in
``test_navigation.py``."""

import ast

import numpy as np
import pytest

from conftest import ROOT, orthonormal_error, stand_in_event as event
from core.navigation import Motion, NavState, controller_for
from core.navigation.events import CANCEL, CONFIRM, EventTranslator, Speeds


def _float32(matrix):
    """A pose as Blender keeps it between steps: its float32 Matrix."""
    return np.asarray(matrix, np.float32).astype(float)


@pytest.mark.parametrize("steps", [10_000, pytest.param(100_000, marks=pytest.mark.slow)])
@pytest.mark.parametrize("mode", ["FLY", "ROLLING_BALL", "MOUSELOOK", "ROTATE_TRANSLATE", "LOOKAT"])
def test_random_steps_stay_orthonormal_in_float32(mode, steps):
    """Every pose goes through float32 between steps, as through Blender's
    Matrix (10,000 steps a mode by default, 100,000 in the slow tier)."""
    controller, state = controller_for(mode), NavState(target=np.zeros(3))
    c, s = np.cos(1.2), np.sin(1.2)
    matrix = _float32([[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, -8.0], [0.0, s, c, 1.0], [0.0, 0.0, 0.0, 1.0]])
    rng = np.random.default_rng(11)
    rotate, translate = rng.normal(0, 0.05, (steps, 3)), rng.normal(0, 0.05, (steps, 3))
    mouse = rng.normal(0, 8.0, (steps, 2))
    worst = 0.0
    for i in range(steps):
        motion = Motion(rotate=tuple(rotate[i]), translate=tuple(translate[i]), mouse=tuple(mouse[i]),
                        target=tuple(translate[i] * 0.1))
        matrix = _float32(controller.step(matrix, motion, state))
        if i % 1000 == 0:
            worst = max(worst, orthonormal_error(matrix))
    worst = max(worst, orthonormal_error(matrix))
    assert np.isfinite(matrix).all() and worst < 1e-5, worst


def test_core_navigation_imports_no_blender_module():
    """The controllers must run without Blender (scripts, other hosts): no
    bpy, mathutils or bmesh, and nothing from the add-on's bpy side."""
    files = sorted((ROOT / "core" / "navigation").glob("*.py"))
    assert {f.name for f in files} >= {"__init__.py", "controllers.py", "events.py", "math3d.py"}
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                roots = {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                assert node.level <= 2, f"{path.name} imports from outside core: {ast.unparse(node)}"
                roots = {(node.module or "").split(".")[0]} if node.level == 0 else set()
            else:
                continue
            assert not roots & {"bpy", "mathutils", "bmesh", "gpu"}, f"{path.name}: {ast.unparse(node)}"


def test_held_keys_move_by_elapsed_time_not_frame_rate():
    totals = []
    for ticks in (1, 10, 37):
        t = EventTranslator("FLY")
        t.handle(event("W"))
        totals.append(sum(t.tick(0.5 / ticks).translate[2] for _ in range(ticks)))
    assert totals == pytest.approx([-Speeds().move * 0.5] * 3)


def test_speed_modifiers_wheel_and_release():
    t = EventTranslator("MOUSELOOK")
    t.handle(event("D"))
    base = t.tick(1.0).translate[0]
    t.handle(event("MOUSEMOVE", value="NOTHING", shift=True))
    assert t.tick(1.0).translate[0] == pytest.approx(base * 4)
    t.handle(event("MOUSEMOVE", value="NOTHING", alt=True))
    assert t.tick(1.0).translate[0] == pytest.approx(base * 0.25)
    t.handle(event("WHEELUPMOUSE"))
    t.handle(event("MOUSEMOVE", value="NOTHING"))
    assert t.tick(1.0).translate[0] == pytest.approx(base * 1.25)
    t.handle(event("D", "RELEASE"))
    assert t.tick(1.0).translate == (0.0, 0.0, 0.0)
    t.handle(event("MOUSEMOVE", value="NOTHING", x=10, y=10))
    t.handle(event("MOUSEMOVE", value="NOTHING", x=25, y=4))
    assert t.tick(0.1).mouse == (25.0, 4.0)  # from the last known position, (0, 0)
    assert t.handle(event("ESC")) == CANCEL and t.handle(event("RIGHTMOUSE")) == CANCEL
    assert t.handle(event("RET")) == CONFIRM and t.handle(event("LEFTMOUSE")) == CONFIRM
    assert "Mouse look" in t.header()
