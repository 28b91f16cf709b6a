"""One small node group per light and lighting signature: the light's
transform, brought in by drivers, feeding the shared signature group.

Drivers (the average of one property, no Python expression, so renders work
with auto-run scripts off) read the light's matrix, so moving a light
updates every material with no sync.  A CAMERA-space light's matrix is read
in the render camera's frame through Vector Transform nodes: shader camera
space is Blender's camera space with Z flipped, hence the (1, 1, -1) scale.

Each light has its own groups, built only for lights some material keeps,
so adding a light rebuilds nothing else and a thousand mostly culled lights
cost little.
"""

from __future__ import annotations

import hashlib

import bpy

from ..core.lighting import LightKey
from .graph import Graph, new_group
from .groups import VERSION, VERSION_PROP
from .light_groups import Signature, ensure_light_group

LIGHT_PROP = "ff_light"
FLIP_Z = (1.0, 1.0, -1.0)
INTERNAL = {"Light Position", "To Light", "Spot Direction"}  # fed inside, from the drivers


#: Chains of more lights than this evaluate each light only after the one
#: before it.  Cycles' SVM compiler emits every node as soon as its inputs
#: are ready, so each light's chain-independent part would be computed up
#: front and held on its 255-float stack until the chain reaches it: past
#: ~60 lights in one material the shader is "too big" and renders black.
SEQUENTIAL_AFTER = 32


def instance_name(light_name: str, signature: Signature, space: str, sequential: bool = False) -> str:
    """'FF <light> <signature>' within Blender's 63 bytes; long names get a
    hash so two lights never share a group."""
    code = signature.name[len("FF Light "):] + (" Cam" if space == "CAMERA" else "") + (" Seq" if sequential else "")
    name = light_name
    if len(name.encode()) + len(code) > 56:
        name = name[:24] + "~" + hashlib.sha1(light_name.encode()).hexdigest()[:6]
    return f"FF {name} {code}"


def _driven_vector(g: Graph, obj: bpy.types.Object, column: int) -> bpy.types.NodeSocket:
    node = g.node("ShaderNodeCombineXYZ", f"matrix col {column}")
    for row in range(3):
        curve = node.inputs[row].driver_add("default_value")
        # A new driver curve maps its value through two Bezier keys, (0, 0)
        # and (1, 1): that costs an ulp and zeroes values near +1e-5.  With
        # no keys the driver's value passes through exactly.
        while curve.keyframe_points:
            curve.keyframe_points.remove(curve.keyframe_points[0], fast=True)
        driver = curve.driver
        driver.type = "AVERAGE"
        var = driver.variables.new()
        var.type = "SINGLE_PROP"
        var.targets[0].id = obj
        var.targets[0].data_path = f"matrix_world[{column}][{row}]"
    return node.outputs[0]


def ensure_light_instance(obj: bpy.types.Object, light: LightKey, model: str,
                          sequential: bool = False) -> bpy.types.NodeTree:
    """The light's group for this signature.  ``sequential`` makes its
    surface inputs depend on the incoming colour (adding colour - colour,
    exactly zero, which Cycles does not fold away), so that Cycles
    evaluates the lights one after another."""
    signature = Signature.of(light, model)
    name = instance_name(obj.name, signature, light.space, sequential)
    tree = bpy.data.node_groups.get(name)
    if (tree is not None and tree.get(VERSION_PROP) == VERSION and tree.get(LIGHT_PROP) == obj.name
            and tree.animation_data is not None and all(fc.driver.variables[0].targets[0].id == obj
                                                        for fc in tree.animation_data.drivers)):
        return tree
    if tree is not None and tree.animation_data is not None:
        tree.animation_data_clear()
    shared = ensure_light_group(signature)
    inputs = [item for item in signature.inputs() if item[0] not in INTERNAL]
    tree, g, gi, go = new_group(name, inputs, [("Color", "NodeSocketColor")], tree)
    position = _driven_vector(g, obj, 3)
    axis = g.vmath("NORMALIZE", _driven_vector(g, obj, 2))
    if light.space == "CAMERA":
        position = g.transform(g.vmath("MULTIPLY", position, FLIP_Z), "POINT", "CAMERA", "WORLD")
        axis = g.vmath("NORMALIZE", g.transform(g.vmath("MULTIPLY", axis, FLIP_Z), "VECTOR", "CAMERA", "WORLD"))
    node = g.group(shared, "Lighting")
    zero = g.vmath("SUBTRACT", gi.outputs["Color"], gi.outputs["Color"]) if sequential else None
    for socket in gi.outputs:
        if socket.name and socket.name in node.inputs:
            source = socket
            if zero is not None and socket.name in ("Position", "Normal"):
                source = g.vmath("ADD", socket, zero)
            g.feed(node.inputs[socket.name], source)
    if signature.positional:
        g.feed(node.inputs["Light Position"], position)
    else:
        g.feed(node.inputs["To Light"], axis)
    if signature.spot:
        g.feed(node.inputs["Spot Direction"], g.vmath("SCALE", axis, scale=-1.0))
    g.feed(go.inputs["Color"], node.outputs["Color"])
    tree.name = name
    tree[VERSION_PROP] = VERSION
    tree[LIGHT_PROP] = obj.name
    return tree
