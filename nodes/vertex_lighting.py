"""Per-vertex lighting (GL_SMOOTH, GL_FLAT): the object's side, a
generated Geometry Nodes modifier that lights every corner.

A material whose shade model is SMOOTH or FLAT does not light pixels: its
generated shader tree (``vertex_material``) reads the lit colour of each
face corner from colour attributes, which Cycles and EEVEE interpolate
across each triangle.  The colours come from a generated node group on a
Geometry Nodes modifier added last to each mesh object using such a
material:

* positions and corner normals are the mesh's after the object's own
  modifiers (split normals: sharp edges, flat faces and custom normals are
  GL's split vertices), brought to world space by the object's matrix
  (Self Object, the inverse transpose for normals);
* each light's matrix comes live from Object Info (a light reached through
  an instance: its matrix at sync), the viewer from Active Camera, so moving
  lights or the camera needs no sync;
* the GL equation per corner, with the numbers of the per-pixel path
  (``light_products``, ``base_colour``, the attenuation floor, the spot
  cutoff), clamped per corner when the scene clamps, as GL clamps each
  vertex colour before interpolation;
* SMOOTH lights each smooth, unsplit vertex once, in the point domain, and
  copies its colour to its corners; split corners are lit each on its own;
* FLAT lights only each face's last corner, GL's provoking vertex of a
  triangle or quad (an n-gon too takes its last corner, where GL's polygon
  would take its first vertex), and copies its colour to the face's other
  corners; where the fragment's alpha is a colour attribute's (glColor4's),
  the front colour's alpha carries that corner's, so the face has one;
* one Store Named Attribute per material, selected by Material Selection, so
  an object's materials of different shade models each get their own.

The group is tagged (``tags``) with the structure it was built for (not its
numbers): objects lit alike (the same materials, lights, slots and colour
attribute: linked duplicates, say) share one group, and a number change (a
colour in the panel) is written into the group's number nodes, found by
their holder (``write_numbers``), not rebuilt.  The modifier is found by its
group's tag, never by name, and the artist's modifiers, their order and
settings are left as they are.  Lights that cannot reach an object are
culled for that object alone.  The light signature groups the modifier
groups use are found and adopted through ``tags.Groups``, as the
per-pixel light groups are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import bpy

from ..core.identity import LightSource
from ..core.lighting import (LightKey, LightParams, MaterialKey, MaterialParams, SceneParams, ShadeModel,
                             separate_specular)
from ..core.plan import SIDES, VERTEX, VERTEX_SPECULAR, MaterialProgram, Stage, light_program, reads_current_alpha
from ..core.sockets import S
from . import drivers
from .emit import SOCKET_TYPES, emit_outputs, interface
from .graph import Graph, Number
from .tags import HOLDER, NODES, TAG, VERSION_PROP, Groups, tag_of
from .vertex_material import BACK, BACK_SPECULAR, FRONT, FRONT_SPECULAR

TREE_TAG = "vertex_lighting"
VERSION = 7  # 7: a FLAT material's last corner's glColor4 alpha in its colour's (rebuilds groups saved by 6)
MATRIX = "Matrix"  # a signature group's input: the light's world matrix
MODIFIER_NAME = "FF Vertex Lighting"
DIGEST_PROP = "_ff_vertex_digest"  # what the group was built for: structure only, no numbers
VALUES_PROP = "_ff_vertex_values"  # the numbers last written into it
DEFAULT_ATTRIBUTE_PROP = "_ff_default_attribute"  # the mesh's default colour attribute when built


@dataclass
class Shared:
    """What the objects lit by one material with the same lights share,
    computed once a sync: the numbers (``Entry.values``), their digest, and
    the part of a group's structure they fix."""

    numbers: dict
    numbers_digest: str
    structure: str


@dataclass(frozen=True)
class Entry:
    """One material of an object lit per vertex: its key (which terms,
    which lights, for this object), numbers, lights and where they come from."""

    material: bpy.types.Material
    shade_model: ShadeModel
    key: MaterialKey
    params: MaterialParams
    scene: SceneParams
    lights: tuple[LightParams, ...]
    sources: tuple[LightSource, ...]
    #: the programs the corners are lit by, as the sync's plan hands them:
    #: the VERTEX stage and, with the specular sums apart, VERTEX_SPECULAR
    #: (``core.plan.material_program`` of :attr:`lit_key`)
    programs: tuple[MaterialProgram, ...] = field(compare=False)
    #: the colour attribute the current colour (glColor) is read from, by
    #: name (the mesh's default one resolved at sync), where it is tracked
    attribute: str = ""
    #: the object's material slots linked to the object rather than the mesh
    #: (``object_slots``: {slot index: material}) and its slot count: those
    #: faces render the object's material whatever the mesh holds
    object_slots: tuple = ()
    slot_count: int = 0
    #: the material the object's last slot renders: also that of faces
    #: whose material index is past the last slot, as Blender renders them
    last_slot: str = ""
    #: the mesh's default colour attribute (the group is shared only by
    #: objects whose meshes have the same), and the object whose colour the
    #: current colour is (its group reads it through drivers: its own)
    default_attribute: str = ""
    colour_object: str = ""
    #: what objects sharing the material and its lights share (``share``),
    #: where the sync computed it already
    shared: Shared | None = field(default=None, compare=False)

    @property
    def separate(self) -> bool:
        """The corners carry their specular sums apart (separate specular)."""
        return separate_specular(self.params, self.scene)

    @property
    def lit_key(self) -> MaterialKey:
        """The key the corners are lit by (:func:`lit_key`): its programs'."""
        return self.programs[0].key

    def values(self) -> drivers.Values:
        """The numbers the corners are lit with, by (holder, input), as
        ``drivers.material_numbers`` gives the per-pixel tree's."""
        if self.shared is not None:
            return self.shared.numbers
        sources = {light.name: source for light, source in zip(self.lights, self.sources)}
        return drivers.material_numbers(self.lit_key, self.params, self.lights, self.scene, self.material, sources)

    def share(self) -> Shared:
        """What objects lit by this entry's material and lights share."""
        numbers = self.values()
        return Shared(numbers, drivers.digest(numbers), self._lighting())

    def _lighting(self) -> str:
        return repr((self.material.name_full, self.shade_model, self.lit_key.digest(),
                     tuple((s.obj.name_full, s.instance, None if _live(s) else light.matrix)
                           for light, s in zip(self.lights, self.sources))))

    def numbers_digest(self) -> str:
        """``drivers.digest`` of the numbers."""
        return (self.shared or self.share()).numbers_digest

    def structure(self) -> tuple:
        """What the group's nodes depend on, as plain values (its numbers
        are written into it: ``write_numbers``): the key, which lights from
        where, the matrices written at sync (not those Object Info reads
        live), the colour attribute and the slots."""
        return (self.shared.structure if self.shared is not None else self._lighting(), self.attribute,
                self.object_slots, self.slot_count, self.last_slot, self.default_attribute, self.colour_object)


def lit_key(key: MaterialKey, separate: bool) -> MaterialKey:
    """The key the corners of a material with ``key`` are lit by: with the
    specular sums apart where separate specular asks (``separate``: per
    vertex that matters even without a texture)."""
    return replace(key, separate_specular=separate)


def stages(key: MaterialKey) -> tuple[Stage, ...]:
    """The stages the corners of a lit key are lit in."""
    lit: tuple[Stage, ...] = (VERTEX, VERTEX_SPECULAR)
    return lit[:1 + key.separate_specular]


def _live(source: LightSource) -> bool:
    """Whether the light's own matrix places it (Object Info reads it)."""
    return source.matrix is None and not source.chain


# --------------------------------------------------------------------------
# The object's side: light every corner


def _matrix_constant(g: Graph, matrix) -> bpy.types.NodeSocket:
    node = g.node("FunctionNodeCombineMatrix")
    for row in range(4):
        for col in range(4):
            node.inputs[col * 4 + row].default_value = float(matrix[row][col])
    return node.outputs[0]


def _object_transform(g: Graph, obj_socket_or_id) -> bpy.types.Node:
    info = g.node("GeometryNodeObjectInfo", transform_space="ORIGINAL")
    g.feed(info.inputs["Object"], obj_socket_or_id)
    return info


def _transform_point(g: Graph, vector, matrix):
    node = g.node("FunctionNodeTransformPoint")
    g.feed(node.inputs[0], vector)
    g.feed(node.inputs[1], matrix)
    return node.outputs[0]


def _transform_direction(g: Graph, vector, matrix):
    node = g.node("FunctionNodeTransformDirection")
    g.feed(node.inputs[0], vector)
    g.feed(node.inputs[1], matrix)
    return node.outputs[0]


class _Frame:
    """The world-space surface and viewer, shared by every material."""

    def __init__(self, g: Graph):
        self.g = g
        self_info = _object_transform(g, g.node("GeometryNodeSelfObject").outputs[0])
        matrix = self_info.outputs["Transform"]
        self.position = _transform_point(g, g.node("GeometryNodeInputPosition").outputs[0], matrix)
        normal_node = g.node("GeometryNodeInputNormal")
        if hasattr(normal_node, "legacy_corner_normals"):
            normal_node.legacy_corner_normals = False
        invert = g.node("FunctionNodeInvertMatrix")
        g.feed(invert.inputs[0], matrix)
        transpose = g.node("FunctionNodeTransposeMatrix")
        g.feed(transpose.inputs[0], invert.outputs[0])
        self.normal = g.vmath("NORMALIZE", _transform_direction(g, normal_node.outputs["Normal"], transpose.outputs[0]))
        self.camera = _object_transform(g, g.node("GeometryNodeInputActiveCamera").outputs[0])


def _light_matrix(g: Graph, frame: _Frame, light: LightParams, source: LightSource):
    if _live(source):
        matrix = _object_transform(g, source.obj).outputs["Transform"]
    else:
        matrix = _matrix_constant(g, light.matrix)  # placed by instances: written at sync
    if light.space == "CAMERA":
        product = g.node("FunctionNodeMatrixMultiply")
        g.feed(product.inputs[0], frame.camera.outputs["Transform"])
        g.feed(product.inputs[1], matrix)
        matrix = product.outputs[0]
    return matrix


def signature_tag(lk: LightKey, two_sided: bool) -> str:
    return f"vertex_light:{lk.signature.code}|{'two' if two_sided else 'one'}-sided"


def signature_group(lk: LightKey, two_sided: bool, groups: Groups) -> bpy.types.NodeTree:
    """The shared group lighting corners for one light signature (found by
    its tag in ``groups``, the file's Geometry Nodes groups; built once per
    file): the plan's light program (``core.plan``, both sides with
    two-sided lighting), the light placed by its matrix."""
    return groups.build(signature_tag(lk, two_sided), VERSION, lambda: _build_signature_group(lk, two_sided))


def _build_signature_group(lk: LightKey, two_sided: bool) -> bpy.types.NodeTree:
    program = light_program(lk, sides=1 + two_sided)
    tree = bpy.data.node_groups.new(f"FF Vertex Light {lk.signature.code}" + (" Two-Sided" if two_sided else ""),
                                    "GeometryNodeTree")
    try:
        for name, _value, type_ in program.outputs:
            tree.interface.new_socket(name, in_out="OUTPUT", socket_type=SOCKET_TYPES[type_])
        frame = {S.LIGHT_POSITION, S.TO_LIGHT, S.AXIS}
        for name, kind, default in interface(program, skip=frame) + [(MATRIX, "NodeSocketMatrix", None)]:
            item = tree.interface.new_socket(name, in_out="INPUT", socket_type=kind)
            if default is not None:
                item.default_value = default
        g = Graph(tree)
        gi, go = g.node("NodeGroupInput"), g.node("NodeGroupOutput")
        feeds = {socket.name: socket for socket in gi.outputs if socket.name}
        matrix = feeds[MATRIX]
        if lk.positional:
            feeds[S.LIGHT_POSITION] = _transform_point(g, (0.0, 0.0, 0.0), matrix)
        if lk.spot or not lk.positional:
            feeds[S.AXIS] = feeds[S.TO_LIGHT] = g.vmath("NORMALIZE", _transform_direction(g, (0.0, 0.0, 1.0), matrix))
        for name, socket in emit_outputs(g, program, feeds).items():
            g.feed(go.inputs[name], socket)
    except Exception:
        bpy.data.node_groups.remove(tree)
        raise
    return tree


def _last_corner(g: Graph):
    """The index of the last corner of each corner's face."""
    index = g.node("GeometryNodeInputIndex").outputs[0]
    face = g.node("GeometryNodeFaceOfCorner")
    g.feed(face.inputs[0], index)
    corners = g.node("GeometryNodeCornersOfFace")
    g.feed(corners.inputs["Face Index"], face.outputs["Face Index"])
    first = g.math("SUBTRACT", index, face.outputs["Index in Face"])
    return g.math("SUBTRACT", g.math("ADD", first, corners.outputs["Total"]), 1.0)


def _current_colour(g: Graph, entry: Entry, obj: bpy.types.Object):
    """The current colour (glColor) at each corner, clamped to [0, 1]: the
    colour attribute (a point attribute is read at its corners), or the
    object's colour through drivers (so keyframes on it need no sync)."""
    if entry.params.color_source == "OBJECT":
        node = g.node("ShaderNodeCombineXYZ")
        for channel in range(3):
            var = drivers.keyless_driver(node.inputs[channel]).driver.variables.new()
            var.type = "SINGLE_PROP"
            var.targets[0].id = obj
            var.targets[0].data_path = f"color[{channel}]"
        colour = node.outputs[0]
    else:
        node = g.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_COLOR")
        node.inputs["Name"].default_value = entry.attribute
        colour = node.outputs["Attribute"]
    return g.clamp01(_nan_to_one(g, colour))


def provoking_alpha(entry: Entry) -> bool:
    """Whether the front colour's alpha carries glColor4's alpha of each
    face's last corner: a FLAT material whose fragment alpha is a colour
    attribute's (GL gives the whole face its provoking vertex's, where an
    attribute read by the shader would interpolate the corners')."""
    return entry.shade_model == "FLAT" and entry.params.color_source != "OBJECT" and reads_current_alpha(entry.key)


def _attribute_alpha(g: Graph, name: str):
    """The colour attribute's alpha at each corner, a NaN read as 1 and
    clamped to [0, 1], as the per-pixel trees clamp glColor's alpha."""
    node = g.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_COLOR")
    node.inputs["Name"].default_value = name
    separate = g.node("FunctionNodeSeparateColor")
    g.feed(separate.inputs[0], node.outputs["Attribute"])
    alpha = separate.outputs["Alpha"]
    number = g.node("FunctionNodeCompare", data_type="FLOAT", operation="GREATER_EQUAL")
    g.feed(number.inputs["A"], alpha)
    g.feed(number.inputs["B"], alpha)
    switch = g.node("GeometryNodeSwitch", input_type="FLOAT")
    g.feed(switch.inputs["Switch"], number.outputs[0])
    switch.inputs["False"].default_value = 1.0
    g.feed(switch.inputs["True"], alpha)
    return g.clamp01_float(switch.outputs[0])


def _with_alpha(g: Graph, colour, alpha):
    """A colour field of ``colour``'s channels and ``alpha``."""
    separate = g.node("ShaderNodeSeparateXYZ")
    g.feed(separate.inputs[0], colour)
    combine = g.node("FunctionNodeCombineColor")
    for channel in range(3):
        g.feed(combine.inputs[channel], separate.outputs[channel])
    g.feed(combine.inputs["Alpha"], alpha)
    return combine.outputs[0]


def _nan_to_one(g: Graph, vector):
    """Each NaN channel as 1, as the per-pixel trees' clamp takes it (a
    Switch, not arithmetic, which would carry the NaN).  The test is
    ``value >= value``, false for a NaN only: Compare's Equal measures
    |a - b| <= epsilon, which an infinity fails too (-Inf would read 1)."""
    separate = g.node("ShaderNodeSeparateXYZ")
    g.feed(separate.inputs[0], vector)
    combine = g.node("ShaderNodeCombineXYZ")
    for channel in range(3):
        value = separate.outputs[channel]
        number = g.node("FunctionNodeCompare", data_type="FLOAT", operation="GREATER_EQUAL")
        g.feed(number.inputs["A"], value)
        g.feed(number.inputs["B"], value)
        switch = g.node("GeometryNodeSwitch", input_type="FLOAT")
        g.feed(switch.inputs["Switch"], number.outputs[0])
        switch.inputs["False"].default_value = 1.0
        g.feed(switch.inputs["True"], value)
        g.feed(combine.inputs[channel], switch.outputs[0])
    return combine.outputs[0]


def _entry_colours(g: Graph, frame: _Frame, entry: Entry, obj: bpy.types.Object, prefix: str,
                   groups: Groups) -> list:
    """The corner colour fields of one material: the plan's VERTEX stage
    (front and, with two-sided lighting, back colours, clamped per corner
    when the scene clamps) and, where the specular sums are apart, its
    VERTEX_SPECULAR stage.  Each light call is a signature group node; the
    numbers are left to :func:`write_numbers`, in nodes tagged with their
    holder after ``prefix``."""
    key = entry.lit_key
    sides = 1 + key.two_sided
    by_name = {light.name: (light, source) for light, source in zip(entry.lights, entry.sources)}
    surface = {S.POSITION: frame.position, S.NORMAL: frame.normal, S.EYE: frame.camera.outputs["Location"],
               S.VIEW_AXIS: _transform_direction(g, (0.0, 0.0, 1.0), frame.camera.outputs["Transform"])}
    if entry.params.tracked:
        surface[S.CURRENT_COLOR] = _current_colour(g, entry, obj)
    totals: list[Any] = []
    for program in entry.programs:
        calls = {call.out: call for call in program.lights}
        feeds = dict(surface)
        feeds.update({i.name: Number(prefix + i.number[0], i.number[1])
                      for i in program.program.inputs if i.role == "number" and i.number is not None})

        def call(g: Graph, op, resolved: dict, calls=calls) -> dict:
            light_call = calls[op.out]
            light, source = by_name[light_call.light]
            node = g.node("GeometryNodeGroup", holder=prefix + light_call.holder)
            node.node_tree = signature_group(light_call.key, key.two_sided, groups)
            g.feed(node.inputs[MATRIX], _light_matrix(g, frame, light, source))
            for name, value in resolved.items():
                if name in node.inputs and not isinstance(value, (tuple, float, int)):
                    g.feed(node.inputs[name], value)
            return {name: node.outputs[name] for name in SIDES[:sides]}

        totals += emit_outputs(g, program.program, feeds, call).values()
    return [_field(g, total) for total in totals]


def _field(g: Graph, value):
    """A colour field as a socket: a number (a colour with no light) in a
    node of its own, a constant (black) as itself."""
    if isinstance(value, Number):
        carrier = g.node("ShaderNodeVectorMath", holder=value.holder, operation="ADD")
        return carrier.outputs[0]
    return value


def write_numbers(tree: bpy.types.NodeTree, entries: Sequence[Entry]) -> int:
    """Write each entry's numbers (``drivers.material_numbers``) into the
    modifier group's tagged nodes: constants where they differ, drivers
    where they are animated (a number whose source is animated follows it
    each frame with no sync); how many changed.  A digest of the numbers
    last written skips a group whose numbers are unchanged."""
    digest = repr([entry.numbers_digest() for entry in entries])
    if tree.get(VALUES_PROP) == digest:
        return 0
    holders: dict[str, list] = {}
    for node in tree.nodes:
        if isinstance(node.get(HOLDER), str):
            holders.setdefault(node[HOLDER], []).append(node)  # both sides' nodes, with two-sided lighting
    written = 0
    for index, entry in enumerate(entries):
        for (holder, name), value in entry.values().items():
            for node in holders.get(f"{index}:{holder}", ()):
                written += drivers.write(tree, node.inputs[name], value)
    if written:
        tree.update_tag()  # vectors were written in place (graph.set_vector): the objects re-evaluate
    tree[VALUES_PROP] = digest
    return written


def _names(entry: Entry) -> tuple[str, ...]:
    """The corner attributes an entry writes, in ``_entry_colours``' order."""
    sides = 1 + entry.key.two_sided
    names = (FRONT, BACK)[:sides]
    return names + (FRONT_SPECULAR, BACK_SPECULAR)[:sides] if entry.separate else names


TEMPORARY = "ff_vertex_point_"  # + the index of the colour: a vertex's colour before it is copied to its corners


def _same_at_vertex(g: Graph, field, data_type: str = "FLOAT_VECTOR"):
    """Whether a corner's value of ``field`` is its vertex's (exactly)."""
    at_vertex = g.node("GeometryNodeFieldOnDomain", domain="POINT", data_type=data_type)
    g.feed(at_vertex.inputs[0], field)
    same = g.node("FunctionNodeCompare", data_type="VECTOR", mode="ELEMENT", operation="EQUAL")
    a, b = [socket for socket in same.inputs if socket.enabled and socket.name in ("A", "B")]  # 5.0 keeps every type's
    g.feed(a, field)
    g.feed(b, at_vertex.outputs[0])
    same.inputs["Epsilon"].default_value = 0.0
    return same.outputs[0]


def _shared_vertices(g: Graph, geometry, selected, names, colours, entry: Entry | None = None):
    """SMOOTH: a corner whose normal is its vertex's (a smooth, unsplit
    vertex) has the colour of the vertex, so the colours are lit once per
    vertex, in the point domain (the same fields there read the vertex's
    position and normal), and copied to those corners; the other corners,
    split by sharp edges, flat faces or custom normals, are lit each on
    its own.  With a current colour from a colour attribute (``entry``),
    a corner is shared only where its colour is its vertex's too (a corner
    attribute may give one vertex several glColors: GL's split vertices).
    Returns the geometry with the shared corners written, their split
    corners' colours, and the selection of those."""
    normal = g.node("GeometryNodeInputNormal")
    if hasattr(normal, "legacy_corner_normals"):
        normal.legacy_corner_normals = False
    same = _same_at_vertex(g, normal.outputs["Normal"])
    if entry is not None and entry.params.color_source != "OBJECT":
        attribute = g.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_COLOR")
        attribute.inputs["Name"].default_value = entry.attribute
        both = g.node("FunctionNodeBooleanMath", operation="AND")
        g.feed(both.inputs[0], same)
        g.feed(both.inputs[1], _same_at_vertex(g, attribute.outputs["Attribute"], "FLOAT_COLOR"))
        same = both.outputs[0]
    shared = g.node("FunctionNodeBooleanMath", operation="AND")
    g.feed(shared.inputs[0], selected)
    g.feed(shared.inputs[1], same)
    split = g.node("FunctionNodeBooleanMath", operation="NIMPLY")  # selected and not the same
    g.feed(split.inputs[0], selected)
    g.feed(split.inputs[1], same)
    for index, (name, colour) in enumerate(zip(names, colours)):
        temporary = f"{TEMPORARY}{index}"
        geometry = _store(g, geometry, None, temporary, colour, domain="POINT")
        stored = g.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_COLOR")
        stored.inputs["Name"].default_value = temporary
        geometry = _store(g, geometry, shared.outputs[0], name, stored.outputs["Attribute"])
    return geometry, colours, split.outputs[0]


def _store(g: Graph, geometry, selection, name: str, colour, domain: str = "CORNER"):
    store = g.node("GeometryNodeStoreNamedAttribute", data_type="FLOAT_COLOR", domain=domain)
    g.feed(store.inputs["Geometry"], geometry)
    g.feed(store.inputs["Selection"], selection)
    store.inputs["Name"].default_value = name
    g.feed(store.inputs["Value"], colour)
    return store.outputs[0]


def _selection(g: Graph, entry: Entry):
    """The faces that render ``entry``'s material: those whose material it
    is in the mesh, and those whose index is past the last slot where the
    last slot renders it (Blender renders them with the last slot's
    material), but for slots linked to the object, which render the
    object's material there (Material Selection sees only the mesh's)."""
    selection = g.node("GeometryNodeMaterialSelection")
    selection.inputs[0].default_value = entry.material
    selected = selection.outputs[0]
    material_index = g.node("GeometryNodeInputMaterialIndex").outputs[0] if entry.slot_count else None
    if material_index is not None and entry.last_slot == entry.material.name_full:
        past = g.node("FunctionNodeBooleanMath", operation="OR")
        g.feed(past.inputs[0], selected)
        g.feed(past.inputs[1], g.math("GREATER_THAN", material_index, entry.slot_count - 0.5))
        selected = past.outputs[0]
    if not entry.object_slots:
        return selected
    index = g.math("MINIMUM", material_index, float(entry.slot_count - 1))

    def any_of(slots):
        found = None
        for slot in slots:
            match = g.math("COMPARE", index, float(slot), 0.0)
            found = match if found is None else g.math("MAXIMUM", found, match)
        return found

    overridden = any_of(slot for slot, _material in entry.object_slots)
    own = any_of(slot for slot, material in entry.object_slots if material == entry.material.name_full)
    keep = g.node("FunctionNodeBooleanMath", operation="NIMPLY")  # the mesh's material, not overridden
    g.feed(keep.inputs[0], selected)
    g.feed(keep.inputs[1], overridden)
    if own is None:
        return keep.outputs[0]
    both = g.node("FunctionNodeBooleanMath", operation="OR")
    g.feed(both.inputs[0], keep.outputs[0])
    g.feed(both.inputs[1], own)
    return both.outputs[0]


def build_group(obj: bpy.types.Object, entries: Sequence[Entry], groups: Groups) -> bpy.types.NodeTree:
    """A new modifier group lighting ``obj``'s corners for ``entries`` (its
    signature groups from ``groups``)."""
    tree = bpy.data.node_groups.new(f"FF Vertex Lighting {obj.name}", "GeometryNodeTree")
    try:
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        tree.is_modifier = True
        g = Graph(tree)
        group_in, group_out = g.node("NodeGroupInput"), g.node("NodeGroupOutput")
        geometry = group_in.outputs[0]
        frame = _Frame(g)
        for index, entry in enumerate(entries):
            selected = _selection(g, entry)
            colours = _entry_colours(g, frame, entry, obj, f"{index}:", groups)
            names = _names(entry)
            if entry.shade_model == "FLAT":
                # Light the provoking corners only (one a face), then copy
                # each face's to its other corners.
                if provoking_alpha(entry):
                    colours[0] = _with_alpha(g, colours[0], _attribute_alpha(g, entry.attribute))
                last = _last_corner(g)
                provoking = g.node("FunctionNodeBooleanMath", operation="AND")
                g.feed(provoking.inputs[0], selected)
                g.feed(provoking.inputs[1], g.math("COMPARE", g.node("GeometryNodeInputIndex").outputs[0], last, 0.0))
                for name, colour in zip(names, colours):
                    geometry = _store(g, geometry, provoking.outputs[0], name, colour)
                colours = []
                for name in names:
                    stored = g.node("GeometryNodeInputNamedAttribute", data_type="FLOAT_COLOR")
                    stored.inputs["Name"].default_value = name
                    at = g.node("GeometryNodeFieldAtIndex", domain="CORNER", data_type="FLOAT_COLOR")
                    g.feed(at.inputs["Index"], last)
                    g.feed(at.inputs["Value"], stored.outputs["Attribute"])
                    colours.append(at.outputs[0])
            else:
                geometry, colours, selected = _shared_vertices(g, geometry, selected, names, colours,
                                                               entry if entry.params.tracked else None)
            for name, colour in zip(names, colours):
                geometry = _store(g, geometry, selected, name, colour)
        for name in (f"{TEMPORARY}{index}" for index in range(4)):
            if any(n.bl_idname == "GeometryNodeStoreNamedAttribute" and n.inputs["Name"].default_value == name
                   for n in tree.nodes):
                remove = g.node("GeometryNodeRemoveAttribute")
                g.feed(remove.inputs["Geometry"], geometry)
                remove.inputs["Name"].default_value = name
                geometry = remove.outputs[0]
        g.feed(group_out.inputs[0], geometry)
    except Exception:
        bpy.data.node_groups.remove(tree)
        raise
    tree[TAG] = TREE_TAG
    tree[VERSION_PROP] = VERSION
    tree[NODES] = len(tree.nodes)
    return tree


# --------------------------------------------------------------------------
# Modifiers


def is_generated_group(tree: bpy.types.NodeTree | None) -> bool:
    """A generated modifier group (of the objects lit alike)."""
    return tree is not None and tag_of(tree) == TREE_TAG


def generated_modifiers(obj: bpy.types.Object) -> list[bpy.types.Modifier]:
    """The object's generated vertex-lighting modifiers (found by their
    group's tag)."""
    return [m for m in getattr(obj, "modifiers", ()) if m.type == "NODES" and is_generated_group(m.node_group)]


def digest(entries: Sequence[Entry]) -> str:
    """What a group is built for: the entries' structure (``Entry.structure``)."""
    return repr((VERSION, [e.structure() for e in entries]))


def _usable(tree: bpy.types.NodeTree | None, wanted: str, verify: bool) -> bool:
    """Whether ``tree`` is a generated group built for the structure digest
    ``wanted`` (and, with ``verify``, intact; else with its own node count)."""
    return (tree is not None and is_generated_group(tree) and tree.library is None and tree.get(DIGEST_PROP) == wanted
            and (intact(tree) if verify else tree.get(NODES) == len(tree.nodes)))


def intact(tree: bpy.types.NodeTree) -> bool:
    """Whether a generated modifier group and the signature groups it uses
    still have the nodes they were built with."""
    return tree.get(VERSION_PROP) == VERSION and tree.get(NODES) == len(tree.nodes) and all(
        node.node_tree is not None and node.node_tree.get(NODES) == len(node.node_tree.nodes)
        for node in tree.nodes if node.bl_idname == "GeometryNodeGroup")


def default_attribute(obj: bpy.types.Object) -> str:
    """The mesh's default colour attribute, by name ("" for none): what a
    material reading the colour attribute with no name reads."""
    return (obj.data.color_attributes.default_color_name or "") if obj.type == "MESH" else ""


def ensure(objects: Sequence[bpy.types.Object], entries: Sequence[Entry], groups: Groups,
           verify: bool = True) -> tuple[int, int]:
    """Give ``objects``, whose corners ``entries`` light alike (the same
    structure digest, so the same numbers), one up-to-date modifier group:
    one that some of them already use if it was built for that structure,
    else a new one (built first, so a failed build leaves the previous
    ones); its numbers written once.  How many objects' modifiers changed,
    and how many numbers were written."""
    wanted = digest(entries)
    found = [generated_modifiers(obj) for obj in objects]
    tree = next((mods[0].node_group for mods in found if mods and _usable(mods[0].node_group, wanted, verify)),
                None)
    if tree is None:
        tree = build_group(objects[0], entries, groups)
        tree[DIGEST_PROP] = wanted
        tree[DEFAULT_ATTRIBUTE_PROP] = default_attribute(objects[0])
    written = write_numbers(tree, entries)
    changed = sum(_attach(obj, mods, tree) for obj, mods in zip(objects, found))
    return changed, written


def _attach(obj: bpy.types.Object, mods: list[bpy.types.Modifier], tree: bpy.types.NodeTree) -> bool:
    """Make ``tree`` the group of the object's one generated modifier, last
    (after a modifier pinned last, pinned too) and on for render; whether
    anything changed.  A group no object uses any more is left to the
    sync's ``tags.Groups.remove_unused``."""
    if (len(mods) == 1 and mods[0].node_group == tree and obj.modifiers[-1] == mods[0]
            and mods[0].show_render and mods[0].show_viewport):
        return False
    modifier = mods[0] if mods else obj.modifiers.new(MODIFIER_NAME, "NODES")
    for extra in mods[1:]:
        obj.modifiers.remove(extra)
    old = modifier.node_group
    if old != tree:
        modifier.node_group = tree
    modifier.show_render = modifier.show_viewport = True
    if any(m.use_pin_to_last for m in obj.modifiers if m != modifier):
        modifier.use_pin_to_last = True  # after a modifier pinned last (Smooth by Angle): pinned too, then moved
    index = list(obj.modifiers).index(modifier)
    if index != len(obj.modifiers) - 1:
        obj.modifiers.move(index, len(obj.modifiers) - 1)
    return True


def remove(obj: bpy.types.Object) -> bool:
    """Take the generated modifier off ``obj`` (its group, once unused, goes
    with the sync's ``tags.Groups.remove_unused``)."""
    mods = generated_modifiers(obj)
    for modifier in mods:
        obj.modifiers.remove(modifier)
    return bool(mods)
