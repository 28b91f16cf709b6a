"""One small node group per light and lighting signature: the light's
transform, brought in by drivers, feeding the shared signature group.

Drivers (the average of one property, no Python expression, so renders work
with auto-run scripts off) read the light's matrix, so moving a light
updates every material with no sync.  A light in a collection instance is
placed by its instancers' matrices, driven too (instancer x offset x ...
x light).  A light that only evaluation makes (a Geometry Nodes instance)
has no property a driver could read: its matrix is written at sync.  A
light whose hide_render is animated is multiplied by 1 - hide_render.  A
CAMERA-space light's matrix is read in the render camera's frame through
Vector Transform nodes: shader camera space is Blender's camera space with
Z flipped, hence the (1, 1, -1) scale.

A *gated* light renders in some of the view layers that use a material and
not in others (a material shared by two scenes, a collection excluded from
one view layer): its contribution is multiplied by a gate that a driver
reads from the rendering view layer (``view_layer["_ff_gates"][uid]``).

Each light has its own groups, found by tag and light (``tags``), built
only for lights some material keeps, so adding a light rebuilds nothing
else and a thousand mostly culled lights cost little.
"""

from __future__ import annotations

import bpy

from ..core.identity import LightSource
from ..core.lighting import LightKey
from .drivers import keyless_driver
from .graph import Graph, holds, new_group
from .groups import VERSION
from .light_groups import ensure_light_group, signature_inputs
from ..core.sockets import S
from .tags import HOLDER, UID, Groups

FLIP_Z = (1.0, 1.0, -1.0)
INTERNAL = {S.LIGHT_POSITION, S.TO_LIGHT, S.AXIS, S.GATE}  # fed inside, from the light's matrix and gate
GATE = S.GATE  # output of a gated or toggled light's group: 1 where it renders
GATES_PROP = "_ff_gates"  # on view layers: {uid: 1.0 where the light renders, 0.0 where it does not}

#: Chains of more lights than this evaluate each light only after the one
#: before it.  Cycles' SVM compiler emits every node as soon as its inputs
#: are ready, so each light's chain-independent part would be computed up
#: front and held on its 255-float stack until the chain reaches it: past
#: ~60 lights in one material the shader is "too big" and renders black.
SEQUENTIAL_AFTER = 32


def light_tag(source: LightSource, key: LightKey, sequential: bool, gated: bool) -> str:
    """What the light's group is, with the owner (the light) its identity:
    the instancers by their full names, one each (a display form such as
    "A / B" could be one instancer or two), stable across save and reload."""
    flags = ("Seq" if sequential else "") + ("Gate" if gated else "") + ("Vis" if source.toggles else "")
    placed = "Placed" if source.matrix is not None else ""
    where = repr(tuple(o.name_full for o in source.chain)) if source.chain else source.instance
    return f"light:{key.code}|{key.space}|{flags}|{placed}|{where}"


def ensure_light_instance(source: LightSource, key: LightKey, groups: Groups, sequential: bool = False,
                          gated: bool = False) -> bpy.types.NodeTree:
    """The light's group for ``key``.  ``sequential`` makes its surface
    inputs depend on the incoming colour (adding colour - colour, exactly
    zero, which Cycles does not fold away), so that Cycles evaluates the
    lights one after another."""
    obj = source.obj
    tag = light_tag(source, key, sequential, gated)

    targets = {obj, *source.chain}

    def valid(tree: bpy.types.NodeTree) -> bool:
        drivers = tree.animation_data.drivers if tree.animation_data is not None else ()
        wanted = (0 if source.matrix is not None else 6) + 12 * len(source.chain)
        return all(v.targets[0].id in targets for fc in drivers for v in fc.driver.variables
                   if v.type == "SINGLE_PROP") and len(drivers) >= wanted

    tree = groups.build(tag, VERSION, lambda: _build(source, key, groups, sequential, gated, tag),
                        owner=obj, valid=valid)
    _write_placement(tree, source)
    return tree


def frame_outputs(source: LightSource, key: LightKey, gated: bool) -> list[tuple[str, str]]:
    """The group's outputs: the colour with the light added, and the light's
    world-space frame (and gate) as the OSL backend reads them."""
    outputs = [(S.COLOR, "NodeSocketColor")]
    outputs.append((S.LIGHT_POSITION, "NodeSocketVector") if key.positional else (S.TO_LIGHT, "NodeSocketVector"))
    if key.spot:
        outputs.append((S.AXIS, "NodeSocketVector"))
    if gated or source.toggles:
        outputs.append((GATE, "NodeSocketFloat"))
    return outputs


def instance_name(source: LightSource, key: LightKey) -> str:
    """A display name: "FF <light>: <signature>" (Blender shortens or
    suffixes it as it needs; nothing looks groups up by name)."""
    return f"FF {source.obj.name}: {key.code}"


def _build(source: LightSource, key: LightKey, groups: Groups, sequential: bool, gated: bool,
           tag: str) -> bpy.types.NodeTree:
    with_gate = gated or source.toggles
    shared = ensure_light_group(key, groups, with_gate)
    inputs = [item for item in signature_inputs(key, with_gate) if item[0] not in INTERNAL]
    tree, g, gi, go = new_group(instance_name(source, key), inputs, frame_outputs(source, key, gated))
    if source.matrix is None:
        position, z_axis = _driven_vector(g, source.obj, 3), _driven_vector(g, source.obj, 2)
    else:
        position, z_axis = (g.node("ShaderNodeCombineXYZ", f"matrix col {c}", holder=f"col {c}").outputs[0]
                            for c in (3, 2))
    for level in reversed(range(len(source.chain))):  # innermost instancer first
        position, z_axis = _placed_by(g, source.chain[level], level, position, z_axis)
    axis = g.vmath("NORMALIZE", z_axis)
    if key.space == "CAMERA":
        position = g.transform(g.vmath("MULTIPLY", position, FLIP_Z), "POINT", "CAMERA", "WORLD")
        axis = g.vmath("NORMALIZE", g.transform(g.vmath("MULTIPLY", axis, FLIP_Z), "VECTOR", "CAMERA", "WORLD"))
    node = g.group(shared, "Lighting")
    colour_in = gi.outputs[S.COLOR]
    zero = g.vmath("SUBTRACT", colour_in, colour_in) if sequential else None
    for socket in gi.outputs:
        if socket.name and socket.name in node.inputs:
            source_socket = socket
            if zero is not None and socket.name in (S.POSITION, S.NORMAL):
                source_socket = g.vmath("ADD", socket, zero)
            g.feed(node.inputs[socket.name], source_socket)
    frame = {S.LIGHT_POSITION: position} if key.positional else {S.TO_LIGHT: axis}
    if key.spot:
        frame[S.AXIS] = axis
    for name, socket in frame.items():
        g.feed(node.inputs[name], socket)
        g.feed(go.inputs[name], socket)  # the light's frame, for the OSL shader
    if with_gate:  # the light's term times its gate: the incoming colour where it does not render
        if gated:
            tree[UID] = groups.uid_for(tag, source.obj)
        gate = g.node("ShaderNodeValue", "Gate")
        _gate_driver(gate, tree[UID] if gated else None, source.obj if source.toggles else None)
        g.feed(node.inputs[S.GATE], gate.outputs[0])
        g.feed(go.inputs[GATE], gate.outputs[0])
    g.feed(go.inputs[S.COLOR], node.outputs[S.COLOR])
    return tree


def _gate_driver(node: bpy.types.Node, uid: str | None, toggled: bpy.types.Object | None) -> None:
    """1 where the light renders: the rendering view layer's gate (``uid``),
    times 1 - hide_render of ``toggled`` (a simple expression: no Python)."""
    curve = keyless_driver(node.outputs[0])
    driver = curve.driver
    if uid is not None:
        var = driver.variables.new()
        var.name, var.type = "g", "CONTEXT_PROP"
        var.targets[0].context_property = "ACTIVE_VIEW_LAYER"
        var.targets[0].data_path = f'["{GATES_PROP}"]["{uid}"]'
        var.targets[0].use_fallback_value = True
        var.targets[0].fallback_value = 0.0  # a view layer never synced: the light is off there
    if toggled is not None:
        var = driver.variables.new()
        var.name, var.type = "h", "SINGLE_PROP"
        var.targets[0].id = toggled
        var.targets[0].data_path = "hide_render"
        driver.type = "SCRIPTED"
        driver.expression = "g*(1-h)" if uid is not None else "1-h"


def _placed_by(g: Graph, instancer: bpy.types.Object, level: int, position, z_axis):
    """Position and axis as an instancer places them: M (p - offset) and
    M z, with M its driven matrix and the offset its collection's."""
    columns = [_driven_vector(g, instancer, c) for c in range(4)]
    offset = g.node("ShaderNodeCombineXYZ", f"offset {level}", holder=f"offset {level}").outputs[0]

    def apply(vector, origin):
        xyz = g.node("ShaderNodeSeparateXYZ")
        g.feed(xyz.inputs[0], vector)
        out = g.vmath("MULTIPLY_ADD", columns[0], xyz.outputs[0], c=origin) if origin is not None else \
            g.vmath("SCALE", columns[0], scale=xyz.outputs[0])
        out = g.vmath("MULTIPLY_ADD", columns[1], xyz.outputs[1], c=out)
        return g.vmath("MULTIPLY_ADD", columns[2], xyz.outputs[2], c=out)

    return apply(g.vmath("SUBTRACT", position, offset), columns[3]), apply(z_axis, None)


def _driven_vector(g: Graph, obj: bpy.types.Object, column: int) -> bpy.types.NodeSocket:
    node = g.node("ShaderNodeCombineXYZ", f"matrix col {column}")
    for row in range(3):
        var = keyless_driver(node.inputs[row]).driver.variables.new()
        var.type = "SINGLE_PROP"
        var.targets[0].id = obj
        var.targets[0].data_path = f"matrix_world[{column}][{row}]"
    return node.outputs[0]


def _write_placement(tree: bpy.types.NodeTree, source: LightSource) -> None:
    """The numbers placing a light that drivers cannot: an instanced
    light's matrix columns and each instancer's collection offset (written
    only where they differ, so an unchanged sync changes nothing)."""
    vectors = {f"offset {level}": tuple(instancer.instance_collection.instance_offset)
               for level, instancer in enumerate(source.chain)}
    if source.matrix is not None:
        vectors.update({f"col {c}": tuple(source.matrix[row][c] for row in range(3)) for c in (2, 3)})
    if not vectors:
        return
    for node in tree.nodes:
        holder = node.get(HOLDER)
        if not isinstance(holder, str) or holder not in vectors:
            continue
        for axis, value in enumerate(vectors[holder]):
            if not holds(node.inputs[axis].default_value, value):
                node.inputs[axis].default_value = value
