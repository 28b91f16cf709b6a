"""Per-material lighting tree, generated from a :class:`MaterialKey`.

The generator emits only what the key asks for and tags every generated
node (``tags``); nodes whose inputs carry numbers also get a slot ("L3",
"Base"), so :func:`material_values` can list those numbers and a sync can
write them (only where they differ) without rebuilding.  Names are for
display only: a node of the artist's is never taken for a generated one,
whatever it is called.

The generated nodes sit in a frame beside the artist's own nodes and feed a
Material Output of their own, made active; the artist's output is left as it
was (tagged, so a rename does not lose it) and becomes active again when
fixed-function lighting is turned off.  A rebuild is built beside the tree
in use and swapped in only once complete: if building fails, the previous
tree stays.

A number whose source is animated (a keyframed colour, attenuation, spot
size...) is not written but *driven*: a driver with a simple expression (no
Python, so it runs with auto-run off) reads the material's and the light's
properties each frame, with the value at sync as the fallback where a path
cannot be read (the add-on disabled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import bpy

from ..core.lighting import (COLOR_MATERIAL, LightKey, LightParams, MaterialKey, MaterialParams,
                             SceneParams, base_colour, finite, light_products)
from . import osl
from .graph import Graph, holds, set_vector
from .light_instances import SEQUENTIAL_AFTER, LightSource, ensure_light_instance, light_tag
from .sockets import S
from .tags import ARTIST_OUTPUT, BUILDING, GENERATED, SLOT, TAG, Groups, tag_of
from .texture import add_texture_node, relink, remember_links, texture_node

PREFIX = "FF "
ENGINE_TARGETS = {"CYCLES", "EEVEE"}
KEY_PROP = "_ff_key"
VALUES_PROP = "_ff_values"
SHAPE_PROP = "_ff_shape"  # generated node and link counts at build: a damaged tree is rebuilt
EMISSION_SAMPLING_PROP = "_ff_emission_sampling"  # the artist's Cycles emission sampling, back on disable
RENDER_METHOD_PROP = "_ff_surface_render_method"  # the artist's EEVEE render method, back on disable
#: Material settings the generated lighting takes over, each with where the
#: artist's value is kept (once) until disable puts it back: a GL-lit
#: surface is not a light source (Cycles' emission sampling on an emissive,
#: non-constant material puts every triangle in its light tree: time spent
#: for nothing), and it is opaque with depth, as GL's is with blending off
#: (EEVEE's Blended method draws it unsorted, without depth or render passes).
TAKEN_SETTINGS = ((EMISSION_SAMPLING_PROP, "cycles", "emission_sampling", "NONE"),
                  (RENDER_METHOD_PROP, "", "surface_render_method", "DITHERED"))
BASE_SLOT = "Base"


@dataclass(frozen=True)
class Variable:
    """One driver variable: a property of an ID, or of the rendering scene
    (``id`` None: a Context Property)."""

    name: str
    id: bpy.types.ID | None
    path: str
    fallback: float

    def spec(self) -> tuple:
        """What the driver reads (the fallback, a value at sync, is not
        compared: it would change on every frame of an animation)."""
        return (self.name, self.id.name_full if self.id is not None else "", type(self.id).__name__, self.path)


@dataclass(frozen=True)
class Driven:
    """A number computed each frame from its sources; ``value`` is what it
    is at sync (the socket's own value, under the driver)."""

    expression: str
    variables: tuple[Variable, ...]
    value: float

    def spec(self) -> tuple:
        return (self.expression, tuple(v.spec() for v in self.variables))


Number = float | Driven
Values = dict[tuple[str, str], Number | tuple[Number, ...]]


def is_generated(node: bpy.types.Node) -> bool:
    return tag_of(node) == GENERATED


def generated_nodes(tree: bpy.types.NodeTree) -> list[bpy.types.Node]:
    return [n for n in tree.nodes if is_generated(n)]


def light_slot(index: int) -> str:
    return f"L{index}"


def light_nodes(material: bpy.types.Material) -> list[bpy.types.Node]:
    """The generated light nodes, in the key's order."""
    found = {}
    for node in material.node_tree.nodes:
        slot = node.get(SLOT)
        if is_generated(node) and isinstance(slot, str) and slot[:1] == "L" and slot[1:].isdigit():
            found[int(slot[1:])] = node
    return [found[i] for i in sorted(found)]


def light_node_count(material: bpy.types.Material) -> int:
    """How many lights the material's generated tree holds."""
    return len(light_nodes(material))


def build(material: bpy.types.Material, key: MaterialKey, sources: dict[str, LightSource], gated: set[str],
          groups: Groups, emit=None, use_osl: bool = False, values: Values | None = None,
          digest: str | None = None) -> int:
    """Replace the generated part of ``material``'s tree by one for ``key``;
    ``sources`` says where each of the key's lights comes from, ``gated``
    which of them need a view-layer gate.  ``emit`` builds the lighting
    nodes (the per-pixel lighting by default, which ``use_osl`` gives the
    OSL shader for Cycles too: ``osl``).  The constant ``values`` are
    written before the links are made, where each write costs Blender less
    (``write_values`` adds the drivers after; ``digest`` is the values'
    ``values_digest``); how many were written."""
    tree = material.node_tree
    g = Graph(tree, PREFIX, origin=_below_artist(tree), tag=BUILDING, deferred=True)
    try:
        frame = g.node("NodeFrame", "Frame")
        frame.label = "Fixed Function (generated by sync: edits here are replaced)"
        g.parent = frame
        if emit is not None:
            emit(g, key, sources, gated, groups)
        else:
            _emit(g, key, sources, gated, groups, use_osl)
        constants = {k: v for k, v in (values or {}).items() if not _driven(v)}
        written = _write_constants(tree, _slots(tree, BUILDING), constants)
        g.link_deferred()
    except Exception:
        _remove(tree, BUILDING)
        raise
    _remember_artist_output(tree)
    remember_links(material)
    _remove(tree, GENERATED)
    for node in tree.nodes:
        if tag_of(node) == BUILDING:
            node[TAG] = GENERATED
    for node, name in g.named:  # named once the old nodes are gone: no suffix to take off
        node.name = name
    texture = texture_node(tree)
    if texture is not None:
        relink(material, texture)
    outputs = {n.target: n for n in generated_nodes(tree) if n.bl_idname == "ShaderNodeOutputMaterial"}
    outputs[_primary_target(tree)].is_active_output = True
    _take_settings(material)
    material[KEY_PROP] = build_digest(material, key, sources, gated, use_osl)
    material[SHAPE_PROP] = list(_shape(tree))
    if values is not None and len(constants) == len(values):
        material[VALUES_PROP] = digest or values_digest(values)  # every number is in: nothing left to write
    elif VALUES_PROP in material:
        del material[VALUES_PROP]  # the new sockets hold the constants only
    return written


def build_digest(material: bpy.types.Material, key: MaterialKey, sources: dict[str, LightSource],
                 gated: set[str], use_osl: bool = False) -> str:
    """What a tree was built for: the key, the lights' groups (gated,
    placed, toggled...), and which engines the artist's own outputs contest
    (they decide which generated outputs exist)."""
    sequential = len(key.lights) > SEQUENTIAL_AFTER
    primary, secondary = chains(key)
    lights = [light_tag(sources[lk.name], lk, sequential, lk.name in gated) for _slot, lk in primary + secondary]
    return key.digest() + repr(lights) + repr(_contested(material.node_tree)) + ("|OSL" if use_osl else "")


def _shape(tree: bpy.types.NodeTree) -> tuple[int, int]:
    nodes = generated_nodes(tree)
    links = sum(1 for link in tree.links if is_generated(link.from_node) and is_generated(link.to_node))
    return len(nodes), links


def intact(material: bpy.types.Material, groups: Groups) -> bool:
    """Whether the generated tree is as built: its nodes and links all there,
    its generated output active for the engines it took over, and every
    group it uses intact (``Groups.intact``)."""
    tree = material.node_tree
    if tree is None or list(_shape(tree)) != list(material.get(SHAPE_PROP, ())):
        return False
    for node in generated_nodes(tree):
        if node.bl_idname == "ShaderNodeGroup" and (node.node_tree is None or not groups.intact(node.node_tree)):
            return False
    output = tree.get_output_node(_primary_target(tree))
    return output is not None and is_generated(output)


def _primary_target(tree: bpy.types.NodeTree) -> str:
    """The output target the generated outputs are checked and activated by:
    one per engine where the artist's outputs contest them or the OSL shader
    feeds Cycles apart, else one for all."""
    contested = _contested(tree)
    if contested:
        return contested[0]
    return "CYCLES" if any(n.get(SLOT) == osl.SCRIPT_SLOT for n in generated_nodes(tree)) else "ALL"


#: The light input each tracked material colour (glColorMaterial) feeds.
TRACKED_INPUTS = {"ambient": S.AMBIENT, "diffuse": S.DIFFUSE, "specular": S.SPECULAR}
COLOUR_SLOT = "Colour"


def chains(key: MaterialKey) -> tuple[list[tuple[str, LightKey]], list[tuple[str, LightKey]]]:
    """The light nodes a tree for ``key`` holds, by slot: one chain, or,
    with separate specular, the lights' ambient and diffuse terms in one
    and their specular terms in a second (summed apart, added after the
    texture)."""
    if not key.separate_specular:
        return [(light_slot(i), lk) for i, lk in enumerate(key.lights)], []
    primary = [(light_slot(i), replace(lk, specular=False, model="")) for i, lk in enumerate(key.lights)
               if lk.ambient or lk.diffuse]
    secondary = [(f"S{i}", replace(lk, ambient=False, diffuse=False)) for i, lk in enumerate(key.lights)
                 if lk.specular]
    return primary, secondary


def tracked_slot(slot: str, term: str) -> str:
    """The slot of the node multiplying the current colour by a light's
    ``term`` colour (glColorMaterial)."""
    return f"{slot} {term}"


def _emit(g: Graph, key: MaterialKey, sources: dict[str, LightSource], gated: set[str], groups: Groups,
          use_osl: bool = False) -> None:
    geometry = g.node("ShaderNodeNewGeometry", "Geometry")
    position = geometry.outputs["Position"]
    normal = None
    if key.needs_normal:
        normal = geometry.outputs["Normal"]
        if not key.two_sided:
            # Blender flips the normal toward the viewer on back faces; GL's
            # one-sided lighting uses the front normal there.
            normal = g.vmath("SCALE", normal, scale=g.math("MULTIPLY_ADD", geometry.outputs["Backfacing"], -2.0, 1.0),
                             name="Front Normal")
    view = None
    if key.needs_view:
        if key.local_viewer:
            eye = g.transform((0.0, 0.0, 0.0), "POINT", "CAMERA", "WORLD")
            view = g.vmath("NORMALIZE", g.vmath("SUBTRACT", eye, position), name="View")
        else:
            view = g.vmath("NORMALIZE", g.transform((0.0, 0.0, -1.0), "VECTOR", "CAMERA", "WORLD"), name="View")
    mirror = g.vmath("REFLECT", g.vmath("SCALE", view, scale=-1.0), normal) if key.model == "PHONG" else None
    tracked = COLOR_MATERIAL.get(key.color_material, ())
    current = _current_colour(g, key.colour_source) if tracked else None

    sequential = len(key.lights) > SEQUENTIAL_AFTER
    lights = []  # the light nodes in the key's order (the OSL shader reads their frames)

    def chain(entries) -> bpy.types.NodeSocket | None:
        total = None
        for slot, lk in entries:
            group = ensure_light_instance(sources[lk.name], lk, groups, sequential, lk.name in gated)
            node = g.group(group, slot, slot=slot)
            for name, source in ((S.COLOR, total), (S.POSITION, position), (S.NORMAL, normal), (S.VIEW, view),
                                 (S.MIRROR, mirror)):
                if source is not None and name in node.inputs:
                    g.feed(node.inputs[name], source)
            lights.append(node)
            for term in tracked:
                if term in TRACKED_INPUTS and TRACKED_INPUTS[term] in node.inputs:
                    g.feed(node.inputs[TRACKED_INPUTS[term]],
                           g.vmath("MULTIPLY", current, slot=tracked_slot(slot, term)))
            total = node.outputs[S.COLOR]
        return total

    primary, secondary = chains(key)
    total = chain(primary)
    if key.base:
        if {"ambient", "emission"} & set(tracked):
            base = g.vmath("MULTIPLY_ADD", current, name=BASE_SLOT, slot=BASE_SLOT)
            total = base if total is None else g.vmath("ADD", total, base)
        else:
            total = g.vmath("ADD", total, name=BASE_SLOT, slot=BASE_SLOT)
    clamp = g.clamp01 if key.clamp else (lambda c: c)
    if key.texture != "NONE":
        texture = add_texture_node(g, key.texture, groups)
        g.feed(texture.inputs[S.COLOR], clamp(total) if total is not None else (0.0, 0.0, 0.0, 1.0))
        total = texture.outputs[S.COLOR]
        specular = chain(secondary)
        if specular is not None:
            total = g.vmath("ADD", total, clamp(specular))
    emission = g.node("ShaderNodeEmission", "Emission")
    emission.inputs["Strength"].default_value = 1.0
    if total is not None:
        g.feed(emission.inputs["Color"], clamp(total))
    else:
        emission.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    # Blender picks, per engine, an output of that exact target over an ALL
    # one, then the active one, then the first.  Only one output per tree is
    # active, so where the artist has engine outputs we add one per engine and
    # make active the one the artist's outputs would contest.
    # With the OSL shader, Cycles gets its own output and EEVEE the tree's.
    script = None
    if use_osl:
        script = osl.emit_script(g, key, lights, [lk.name in gated or sources[lk.name].toggles for lk in key.lights],
                                 BASE_SLOT)
    contested = _contested(g.tree)
    for target in ["ALL"] if not contested and script is None else sorted(ENGINE_TARGETS):
        output = g.node("ShaderNodeOutputMaterial", "Output" if target == "ALL" else f"Output {target}")
        output.target = target
        surface = script.outputs[osl.OUTPUT] if script is not None and target == "CYCLES" else emission.outputs[0]
        g.tree.links.new(surface, output.inputs["Surface"])


def _current_colour(g: Graph, source: str) -> bpy.types.NodeSocket:
    """The current colour (glColor), clamped to [0, 1] (which also keeps a
    NaN in a colour attribute out of the lighting): a colour attribute by
    name ("" reads the mesh's default colour attribute, as Blender's Color
    Attribute node does), or the object's colour."""
    name = source.partition(":")[2]
    if source == "OBJECT":
        node = g.node("ShaderNodeAttribute", "Object Colour", attribute_type="OBJECT", attribute_name="color")
    elif name:
        # By name through an Attribute node: a Color Attribute node naming
        # an attribute that is not a colour one (a UV map) crashes Cycles.
        node = g.node("ShaderNodeAttribute", "Colour Attribute", attribute_type="GEOMETRY", attribute_name=name)
    else:
        node = g.node("ShaderNodeVertexColor", "Colour Attribute")
    return g.clamp01(node.outputs["Color"], name="Current Colour", slot=COLOUR_SLOT)


def _artist_outputs(tree: bpy.types.NodeTree) -> dict[str, list[bpy.types.Node]]:
    outputs: dict[str, list[bpy.types.Node]] = {}
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeOutputMaterial" and tag_of(node) not in (GENERATED, BUILDING):
            outputs.setdefault(node.target, []).append(node)
    return outputs


def _contested(tree: bpy.types.NodeTree) -> list[str]:
    """The engines for which the artist has an output of that exact target
    (Blender prefers it there over any other)."""
    return sorted(_artist_outputs(tree).keys() & ENGINE_TARGETS)


def _below_artist(tree: bpy.types.NodeTree) -> tuple[float, float]:
    """Where the generated nodes start: below the artist's nodes, so neither
    hides the other."""
    own = [n for n in tree.nodes if n.parent is None and tag_of(n) is None]
    left = min((n.location.x for n in own), default=0.0)
    bottom = min((n.location.y - n.dimensions.y for n in own), default=0.0)
    return (left, bottom - 400.0)


def _remember_artist_output(tree: bpy.types.NodeTree) -> None:
    """Tag the artist's active output, once, before the generated outputs
    take over (a tag survives the artist renaming it)."""
    artist = [n for nodes in _artist_outputs(tree).values() for n in nodes]
    if any(ARTIST_OUTPUT in n for n in artist):
        return
    active = next((n for n in artist if n.is_active_output), None)
    if active is not None:
        active[ARTIST_OUTPUT] = True


def _remove(tree: bpy.types.NodeTree, tag: str) -> None:
    for node in [n for n in tree.nodes if tag_of(n) == tag]:
        tree.nodes.remove(node)


# --------------------------------------------------------------------------
# Numbers


def _rgba(c) -> tuple:
    return (c[0], c[1], c[2], 1.0)


def _product(terms: Sequence[tuple[bpy.types.ID, str, float]], channel: int) -> Driven:
    """The product of ``(id, property path, default)`` terms, one channel."""
    names = "abcdefgh"
    variables = []
    for name, (owner, path, default) in zip(names, terms):
        index = "" if channel < 0 else f"[{channel}]"
        current = owner.path_resolve(path)
        current = current[channel] if channel >= 0 else current
        variables.append(Variable(name, owner, path + index, finite(current, default)))
    return Driven("*".join(names[:len(variables)]), tuple(variables), math.prod(v.fallback for v in variables))


def material_values(key: MaterialKey, material: MaterialParams, lights: Sequence[LightParams],
                    scene: SceneParams, blender_material: bpy.types.Material,
                    sources: dict[str, LightSource]) -> Values:
    """The numbers the generated tree for ``key`` carries, by (slot, input).
    Numbers with animated sources are :class:`Driven` (which needs the
    Blender material and the lights' ``sources``)."""
    values: Values = {}
    by_name = {light.name: light for light in lights}
    mat_animated = set(material.animated)
    tracked = COLOR_MATERIAL.get(key.color_material, ())
    if key.base:
        values.update(_base_values(material, scene, blender_material, tracked))
    primary, secondary = chains(key)
    for slot, lk in primary + secondary:
        light = by_name[lk.name]
        prod = light_products(material, light)
        animated = mat_animated | set(light.animated)
        data = sources[lk.name].obj.data if animated else None

        def colour(term: str, product, socket: str) -> None:
            if term in tracked:  # the current colour times the light's colour, per point
                if term == "specular" and material.model == "LAMBERT":
                    values[(tracked_slot(slot, term), 1)] = (0.0, 0.0, 0.0)  # no highlight, whatever the colour
                elif term not in light.animated:
                    values[(tracked_slot(slot, term), 1)] = tuple(getattr(light, term))
                else:
                    values[(tracked_slot(slot, term), 1)] = tuple(
                        _product(((data, f"fixed_function.{term}", 0.0), (data, "color", 1.0)), c) for c in range(3))
            elif term not in animated:
                values[(slot, socket)] = _rgba(product)
            else:
                terms = ((blender_material, f"fixed_function.{term}", 0.0), (data, f"fixed_function.{term}", 0.0),
                         (data, "color", 1.0))
                values[(slot, socket)] = tuple(_product(terms, c) for c in range(3)) + (1.0,)

        def number(owner, path: str, value: float, animated_term: str):
            return _product(((owner, path, value),), -1) if animated_term in animated else float(value)

        if lk.diffuse:
            colour("diffuse", prod.diffuse, S.DIFFUSE)
        if lk.specular:
            values[(slot, S.SHININESS)] = number(blender_material, "fixed_function.shininess", material.shininess,
                                                 "shininess")
            colour("specular", prod.specular, S.SPECULAR)
        if lk.ambient:
            colour("ambient", prod.ambient, S.AMBIENT)
        if lk.attenuation:
            values[(slot, S.CONSTANT)] = number(data, "fixed_function.constant_attenuation",
                                                light.constant_attenuation, "attenuation")
            values[(slot, S.LINEAR)] = number(data, "fixed_function.linear_attenuation",
                                              light.linear_attenuation, "attenuation")
            values[(slot, S.QUADRATIC)] = number(data, "fixed_function.quadratic_attenuation",
                                                 light.quadratic_attenuation, "attenuation")
        if lk.spot:
            if "spot" in animated:
                values[(slot, S.COS_CUTOFF)] = Driven("cos(min(s/2,1.5707963267948966))", (
                    Variable("s", data, "spot_size", light.spot_cutoff * 2.0),), light.spot_cos_cutoff)
            else:
                values[(slot, S.COS_CUTOFF)] = float(light.spot_cos_cutoff)
            values[(slot, S.EXPONENT)] = number(data, "fixed_function.spot_exponent", light.spot_exponent, "spot")
    return values


def _base_values(material: MaterialParams, scene: SceneParams, blender_material: bpy.types.Material,
                 tracked: tuple[str, ...]) -> Values:
    """Emission plus the material's share of the global ambient; where the
    current colour is the ambient or the emission colour, the factor and
    the addend that multiply and add it (``current * a + b``)."""
    driven = scene.ambient_varies or bool({"ambient", "emission"} & set(material.animated))

    def var(name: str, channel: int) -> Variable:
        if name == "g":
            return Variable("g", None, f"fixed_function.global_ambient[{channel}]", scene.global_ambient[channel])
        term = {"e": "emission", "a": "ambient"}[name]
        return Variable(name, blender_material, f"fixed_function.{term}[{channel}]", getattr(material, term)[channel])

    def channels(expression: str, value) -> tuple:
        if not driven:
            return tuple(value)
        names = sorted(set(expression) & {"e", "a", "g"})
        return tuple(Driven(expression, tuple(var(n, c) for n in names), value[c]) for c in range(3))

    if "ambient" in tracked:
        return {(BASE_SLOT, 1): channels("g", scene.global_ambient), (BASE_SLOT, 2): channels("e", material.emission)}
    if "emission" in tracked:
        share = tuple(a * g for a, g in zip(material.ambient, scene.global_ambient))
        return {(BASE_SLOT, 1): (1.0, 1.0, 1.0), (BASE_SLOT, 2): channels("a*g", share)}
    return {(BASE_SLOT, 1): channels("e+a*g", base_colour(material, scene))}


def _spec(value) -> object:
    if isinstance(value, Driven):
        return value.spec()
    if isinstance(value, tuple):
        return tuple(_spec(v) for v in value)
    return value


def _slots(tree: bpy.types.NodeTree, tag: str = GENERATED) -> dict[str, bpy.types.Node]:
    """The tree's nodes with ``tag`` that carry numbers, by slot."""
    return {n.get(SLOT): n for n in tree.nodes if tag_of(n) == tag and isinstance(n.get(SLOT), str)}


def _sockets(slots: dict[str, bpy.types.Node], slot: str, index) -> list[bpy.types.NodeSocket]:
    """The sockets a number goes to: its node's input, and the OSL
    shader's parameter for it, which reads the same number."""
    sockets = [slots[slot].inputs[index]]
    script = slots.get(osl.SCRIPT_SLOT)
    if script is not None:
        sockets.append(script.inputs[osl.param(slot, index)])
    return sockets


def _driven(value) -> bool:
    return any(isinstance(v, Driven) for v in (value if isinstance(value, tuple) else (value,)))


def values_digest(values: Values) -> str:
    """What ``write_values`` compares with the values last written."""
    return repr(sorted((k, _spec(v)) for k, v in values.items()))


def write_values(material: bpy.types.Material, values: Values, digest: str | None = None) -> int:
    """Write the numbers that differ and set up the drivers that are
    missing; returns how many were written.  A digest of the last values
    written (``values_digest``, given or computed) skips the socket reads
    when nothing changed (a no-op sync then costs no RNA access per socket)."""
    digest = digest or values_digest(values)
    if material.get(VALUES_PROP) == digest:
        return 0
    tree = material.node_tree
    slots = _slots(tree)
    written = 0
    for (slot, index), value in values.items():
        for socket in _sockets(slots, slot, index):
            written += write_number(tree, socket, value)
    if written:
        tree.update_tag()  # vectors and colours were written in place (set_vector): the tree and
        material.update_tag()  # the material, whose evaluated copy renders, are told once
    material[VALUES_PROP] = digest
    return written


def _write_constants(tree: bpy.types.NodeTree, slots: dict[str, bpy.types.Node], constants: Values) -> int:
    """Write numbers that are constants, with no driver to set; how many
    were written."""
    written = 0
    for (slot, index), value in constants.items():
        for socket in _sockets(slots, slot, index):
            written += write_number(tree, socket, value, drivers=False)
    return written


def write_number(tree: bpy.types.NodeTree, socket: bpy.types.NodeSocket, value, drivers: bool = True) -> int:
    """One number of ``material_values`` into ``socket`` where it differs
    (a vector or colour in place: ``set_vector``, the caller tags the tree
    for update), and its drivers set up or removed (``drivers``); how many
    were written.  An RGB fills a colour socket's alpha with 1, a colour
    goes into a vector socket as its RGB."""
    channels = value if isinstance(value, tuple) else (value,)
    current = socket.default_value
    if isinstance(value, tuple):
        size = len(current)
        channels = channels[:size] + (1.0,) * (size - len(channels))
    constant = tuple(v.value if isinstance(v, Driven) else v for v in channels)
    written = 0
    if isinstance(value, tuple):
        if not holds(current, constant):
            set_vector(socket, constant)
            written += not _driven(value)  # under a driver: what it shows, not a change
    elif not holds(current, constant[0]):
        socket.default_value = constant[0]
        written += not _driven(value)
    if drivers:
        for channel, number in enumerate(channels):
            written += _set_driver(tree, socket, channel if isinstance(value, tuple) else -1, number)
    return written


def _set_driver(tree: bpy.types.NodeTree, socket: bpy.types.NodeSocket, index: int, number: Number) -> int:
    """Make the socket channel driven by ``number`` (a :class:`Driven`) or
    not driven (a constant); 1 if anything changed."""
    if tree.animation_data is None and not isinstance(number, Driven):
        return 0  # no driver in the tree, none wanted
    path = socket.path_from_id("default_value")
    drivers = tree.animation_data.drivers if tree.animation_data is not None else None
    existing = drivers.find(path, index=max(index, 0)) if drivers is not None else None
    if not isinstance(number, Driven):
        if existing is None:
            return 0
        socket.driver_remove("default_value", index)
        return 1
    if existing is not None and _driver_spec(existing.driver) == number.spec():
        return 0
    if existing is not None:
        socket.driver_remove("default_value", index)
    curve = socket.driver_add("default_value", index)
    while curve.keyframe_points:  # see light_instances._keyless_driver
        curve.keyframe_points.remove(curve.keyframe_points[0], fast=True)
    driver = curve.driver
    driver.type = "SCRIPTED"
    for variable in number.variables:
        var = driver.variables.new()
        var.name = variable.name
        target = var.targets[0]
        if variable.id is None:
            var.type = "CONTEXT_PROP"
            target.context_property = "ACTIVE_SCENE"
        else:
            var.type = "SINGLE_PROP"
            target.id_type = _ID_TYPES[type(variable.id).__name__]
            target.id = variable.id
        target.data_path = variable.path
        target.use_fallback_value = True
        target.fallback_value = variable.fallback
    driver.expression = number.expression
    return 1


_ID_TYPES = {"Material": "MATERIAL", "Scene": "SCENE"}
_ID_TYPES.update({name: "LIGHT" for name in ("PointLight", "SpotLight", "SunLight", "AreaLight", "Light")})


def _driver_spec(driver: bpy.types.Driver) -> tuple:
    return (driver.expression, tuple(
        (v.name, v.targets[0].id.name_full if v.type == "SINGLE_PROP" and v.targets[0].id is not None else "",
         type(v.targets[0].id).__name__ if v.type == "SINGLE_PROP" else "NoneType", v.targets[0].data_path)
        for v in driver.variables))


def restore(material: bpy.types.Material) -> None:
    """Take the generated nodes out and make the artist's output active
    again (the one tagged when the generated one took over)."""
    tree = material.node_tree
    if tree is None:
        return
    remember_links(material)  # a texture linked in comes back when the lighting is turned on again
    _remove(tree, GENERATED)
    _remove(tree, BUILDING)
    for node in tree.nodes:
        if ARTIST_OUTPUT in node:
            if node.bl_idname == "ShaderNodeOutputMaterial":
                node.is_active_output = True
            del node[ARTIST_OUTPUT]
    _restore_settings(material)
    for prop in (KEY_PROP, VALUES_PROP, SHAPE_PROP, osl.NODE_TREE_ONLY):
        if prop in material:
            del material[prop]


def _take_settings(material: bpy.types.Material) -> None:
    """Give the material the settings the generated lighting needs
    (``TAKEN_SETTINGS``), keeping the artist's values, once."""
    for prop, owner, name, wanted in TAKEN_SETTINGS:
        holder = getattr(material, owner) if owner else material
        if prop not in material:
            material[prop] = getattr(holder, name)
        if getattr(holder, name) != wanted:
            setattr(holder, name, wanted)


def _restore_settings(material: bpy.types.Material) -> None:
    """Put the artist's values of ``TAKEN_SETTINGS`` back (an edited kept
    value is not the artist's: the setting is left as it is)."""
    for prop, owner, name, _wanted in TAKEN_SETTINGS:
        holder = getattr(material, owner) if owner else material
        saved = material.get(prop)
        if prop in material:
            del material[prop]
        if isinstance(saved, str) and saved in holder.bl_rna.properties[name].enum_items.keys():
            setattr(holder, name, saved)


def shadowed_engines(material: bpy.types.Material) -> list[str]:
    """Engines for which an artist's output still wins over the generated
    one (a material with separate Cycles and EEVEE outputs of its own)."""
    if not has_generated(material):
        return []
    tree = material.node_tree
    return [t for t in sorted(ENGINE_TARGETS)
            if tree.get_output_node(t) is None or not is_generated(tree.get_output_node(t))]


def has_generated(material: bpy.types.Material) -> bool:
    """Whether the add-on manages this material's tree (a node merely
    carrying a copied tag, in a material never enabled, does not count)."""
    tree = material.node_tree
    return tree is not None and KEY_PROP in material and any(is_generated(n) for n in tree.nodes)
