"""SVM or OSL: which Cycles shading system renders a scene faster.

On the CPU, Cycles renders the generated lighting either through its SVM
(the node tree, every node interpreted per pixel) or with Open Shading
Language (one generated shader per material, ``nodes/osl.py``).  OSL costs
more to start and more per pixel for the surface alone, and less per light:
measured here at 512 x 512 (bench/run.py), a pixel-light costs about 145 ns
in SVM and 72 ns in OSL, a pixel 330 ns and 460 ns, and an OSL render about
0.04 s more to start.  So OSL pays where pixels x samples x (lights - 2) is
large; the rule takes it from one million (lights: the most any
fixed-function material of the scene holds).
"""

from __future__ import annotations

import bpy

from ..nodes import material as material_tree
from ..nodes import osl

PIXEL_LIGHTS = 1_000_000  # pixels x samples x (lights - 2) from which OSL renders faster
MODES = ("auto", "svm", "osl", "file")


def most_lights(scene: bpy.types.Scene) -> int:
    """The most lights any fixed-function material the scene's objects use holds."""
    used = {slot.material for obj in scene.objects for slot in getattr(obj, "material_slots", ()) if slot.material}
    return max((material_tree.light_node_count(m) for m in used if material_tree.has_generated(m)), default=0)


def pixel_samples(scene: bpy.types.Scene) -> int:
    render = scene.render
    scale = render.resolution_percentage / 100.0
    return int(render.resolution_x * scale) * int(render.resolution_y * scale) * max(1, scene.cycles.samples)


def osl_faster(scene: bpy.types.Scene) -> bool:
    """Whether the measured rule says OSL renders this scene faster (Cycles
    on the CPU only: a GPU renders with SVM)."""
    if scene.render.engine != "CYCLES" or scene.cycles.device != "CPU":
        return False
    return pixel_samples(scene) * (most_lights(scene) - 2) >= PIXEL_LIGHTS


def choose(scene: bpy.types.Scene, mode: str = "auto") -> str:
    """Set the scene's shading system by ``mode`` (auto: the rule; file:
    as it is); 'OSL' or 'SVM', what Cycles will use.  Sync afterwards."""
    if mode == "auto" and scene.render.engine == "CYCLES":
        scene.cycles.shading_system = osl_faster(scene)
    elif mode in ("svm", "osl"):
        scene.cycles.shading_system = mode == "osl"
    return "OSL" if osl.shading_with_osl(scene) else "SVM"


def advice(scene: bpy.types.Scene) -> str | None:
    """One line for the scene panel: what renders the lighting, and where
    the other shading system would be faster by the rule."""
    if scene.render.engine != "CYCLES":
        return None
    faster = osl_faster(scene)
    if osl.shading_with_osl(scene):
        if osl.unavailable():
            return f"OSL: the shader cannot be compiled here ({osl.unavailable()}); node trees render"
        return "Cycles renders one generated OSL shader per material" + (
            "" if faster else " (SVM would be faster for this scene)")
    if faster:
        return f"Open Shading Language would render this faster ({most_lights(scene)} lights a material)"
    return None
