"""One node group per scene that delivers every light's transform.

Each light's position and axis reach the group through drivers (average of
one property, no Python expression, so renders work with auto-run scripts
off).  Moving a light therefore updates every material with no sync.  A
CAMERA-space light's matrix is read in the render camera's frame through
Vector Transform nodes: shader camera space is Blender's camera space with
Z flipped, hence the (1, 1, -1) scale.
"""

from __future__ import annotations

from typing import Sequence

import bpy

from ..core.lighting import LightParams
from .graph import Graph, new_group

KEY_PROP = "ff_key"
SCENE_PROP = "ff_scene"

V = "NodeSocketVector"
FLIP_Z = (1.0, 1.0, -1.0)


def group_name(scene: bpy.types.Scene) -> str:
    return f"FF Lights {scene.name}"


def output_names(light: LightParams, slot: int) -> dict[str, str]:
    """Which outputs the group has for the scene's light number ``slot``, by
    role (slots, not light names, keep names within Blender's 63 bytes)."""
    names = {}
    if light.positional:
        names["position"] = f"L{slot} Position"
    else:
        names["to_light"] = f"L{slot} To Light"
    if light.kind == "SPOT":
        names["spot_direction"] = f"L{slot} Spot Direction"
    return names


def _scene_key(lights: Sequence[LightParams]) -> str:
    return repr(tuple((light.name, light.kind, light.space) for light in lights))


def _driven_vector(g: Graph, obj: bpy.types.Object, column: int, label: str) -> bpy.types.NodeSocket:
    node = g.node("ShaderNodeCombineXYZ", label)
    for row in range(3):
        driver = node.inputs[row].driver_add("default_value").driver
        driver.type = "AVERAGE"
        var = driver.variables.new()
        var.type = "SINGLE_PROP"
        var.targets[0].id = obj
        var.targets[0].data_path = f"matrix_world[{column}][{row}]"
    return node.outputs[0]


def ensure_scene_lights(scene: bpy.types.Scene, lights: Sequence[LightParams],
                        objects: dict[str, bpy.types.Object]) -> tuple[bpy.types.NodeTree, bool]:
    """The scene's light group, rebuilt only when its set of lights changed.
    Returns the tree and whether it was rebuilt."""
    key = _scene_key(lights)
    tree = bpy.data.node_groups.get(group_name(scene))
    if tree is not None and tree.get(KEY_PROP) == key and tree.get(SCENE_PROP) == scene.name:
        return tree, False
    if tree is not None and tree.animation_data is not None:
        tree.animation_data_clear()
    outputs = [(name, V) for slot, light in enumerate(lights) for name in output_names(light, slot).values()]
    tree, g, _gi, go = new_group(group_name(scene), [], outputs, tree)
    for slot, light in enumerate(lights):
        obj = objects[light.name]
        names = output_names(light, slot)
        position = _driven_vector(g, obj, 3, f"L{slot} matrix col 3")
        axis = g.vmath("NORMALIZE", _driven_vector(g, obj, 2, f"L{slot} matrix col 2"))
        if light.space == "CAMERA":
            position = g.transform(g.vmath("MULTIPLY", position, FLIP_Z), "POINT", "CAMERA", "WORLD")
            axis = g.vmath("NORMALIZE", g.transform(g.vmath("MULTIPLY", axis, FLIP_Z), "VECTOR", "CAMERA", "WORLD"))
        if "position" in names:
            g.feed(go.inputs[names["position"]], position)
        if "to_light" in names:
            g.feed(go.inputs[names["to_light"]], axis)
        if "spot_direction" in names:
            g.feed(go.inputs[names["spot_direction"]], g.vmath("SCALE", axis, scale=-1.0))
    tree[KEY_PROP] = key
    tree[SCENE_PROP] = scene.name
    return tree, True
