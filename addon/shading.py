"""SVM or OSL: which Cycles shading system renders a scene faster.

On the CPU, Cycles renders the generated lighting either through its SVM
(the node tree, every node interpreted per pixel) or with Open Shading
Language (one generated shader per material, ``nodes/osl.py``).  OSL pays
at the start of every render, where it compiles its shaders (the material's
and one per Blender light), and wins per pixel.  Measured here with
``bench/run.py`` (Cycles CPU, 2 cores): a render starts about 0.03 s +
0.018 s a light later with OSL; a pixel costs about 0.17 us + 0.147 us a
light in SVM and 0.3 us + 0.019 us a light in OSL.  OSL is then faster where
pixels x samples x (0.128 lights - 0.13) us exceeds 0.03 s + 0.018 s x
lights, which the rule rounds to pixels x samples x (lights - 1) >= 150,000
x (lights + 2): from about 720 x 720 at two lights, 440 x 440 at eight, 390 x
390 at 64 (lights: the most any fixed-function material of the scene holds).
"""

from __future__ import annotations

import bpy

from ..nodes import material as material_tree
from ..nodes import osl

PIXELS = 150_000  # OSL where pixels x samples x (lights - 1) >= PIXELS x (lights + 2)
MODES = ("auto", "svm", "osl", "file")


def most_lights(scene: bpy.types.Scene) -> int:
    """The most lights any fixed-function material the scene's objects use holds."""
    used = {slot.material for obj in scene.objects for slot in getattr(obj, "material_slots", ()) if slot.material}
    return max((material_tree.light_node_count(m) for m in used if material_tree.has_generated(m)), default=0)


def pixel_samples(scene: bpy.types.Scene) -> int:
    render = scene.render
    scale = render.resolution_percentage  # in whole numbers, as Blender sizes its result
    return (render.resolution_x * scale // 100) * (render.resolution_y * scale // 100) * max(1, scene.cycles.samples)


def osl_faster(scene: bpy.types.Scene) -> bool:
    """Whether the measured rule says OSL renders this scene faster (Cycles
    on the CPU only: a GPU renders with SVM)."""
    if scene.render.engine != "CYCLES" or scene.cycles.device != "CPU":
        return False
    lights = most_lights(scene)
    return pixel_samples(scene) * (lights - 1) >= PIXELS * (lights + 2)


def choose(scene: bpy.types.Scene, mode: str = "auto", said: list[str] | None = None) -> str:
    """Set the scene's shading system by ``mode`` (auto: the rule; file:
    as it is); 'OSL' or 'SVM', what Cycles will use.  Sync afterwards.
    Where OSL is wanted but its shader cannot be compiled here, SVM: Cycles
    would otherwise compile the node trees as OSL, node by node, slower
    than either backend; why goes to ``said``."""
    if mode == "auto" and scene.render.engine == "CYCLES":
        scene.cycles.shading_system = osl_faster(scene)
    elif mode in ("svm", "osl"):
        scene.cycles.shading_system = mode == "osl"
    if osl.shading_with_osl(scene) and osl.unavailable():
        scene.cycles.shading_system = False
        if said is not None:
            said.append(f"Cycles renders with SVM, not OSL: the OSL shader cannot be compiled here "
                        f"({osl.unavailable()})")
    return "OSL" if osl.shading_with_osl(scene) else "SVM"


def advice(scene: bpy.types.Scene) -> str | None:
    """One line for the scene panel: what renders the lighting, and where
    the other shading system would be faster by the rule."""
    if scene.render.engine != "CYCLES":
        return None
    faster = osl_faster(scene)
    if osl.shading_with_osl(scene):
        if osl.unavailable():
            return (f"OSL: the shader cannot be compiled here ({osl.unavailable()}); node trees render, "
                    "slower than with SVM")
        return "Cycles renders one generated OSL shader per material" + (
            "" if faster else " (SVM would be faster for this scene)")
    if faster:
        return f"Open Shading Language would render this faster ({most_lights(scene)} lights a material)"
    return None
