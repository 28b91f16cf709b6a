"""Apply GL material parameters (a preset, a converted Principled BSDF) to a
Blender material's fixed-function settings."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import bpy

from ..core import presets
from ..core.lighting import MaterialParams
from ..nodes import texture
from ..nodes.material import RENDER_METHOD_PROP
from ..core.sockets import S


def apply_params(material: bpy.types.Material, params: MaterialParams,
                 scene: bpy.types.Scene | None = None) -> None:
    """Set the material's GL colours and texture mode; they sync once, together."""
    from . import sync
    scene = scene or bpy.context.scene
    ff = material.fixed_function
    with sync.deferred(scene, only=material):
        ff.model = params.model
        ff.ambient, ff.diffuse, ff.specular = params.ambient, params.diffuse, params.specular
        ff.emission = params.emission
        ff.shininess = params.shininess
        ff.texture_mode = params.texture_mode
        ff.alpha, ff.alpha_test, ff.alpha_reference = params.alpha, params.alpha_test, params.alpha_reference
        ff.blend = params.blend


def apply_preset(material: bpy.types.Material, name: str, scene: bpy.types.Scene | None = None) -> None:
    apply_params(material, replace(presets.preset(name), texture_mode=material.fixed_function.texture_mode), scene)


@dataclass
class Conversion:
    """A Principled BSDF read as a GL material: its parameters, what feeds
    its Base Color and Alpha (kept as the texture: node, output
    identifier), and a line for each input that could not be converted."""

    params: MaterialParams
    texture: dict[str, tuple[bpy.types.Node, str]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


#: How deep node groups are searched for a Principled BSDF.
MAX_GROUP_DEPTH = 8


@dataclass
class _Found:
    """A Principled BSDF and the group nodes, outermost first, whose trees
    lead from the material's tree to it."""

    bsdf: bpy.types.Node
    chain: tuple[bpy.types.Node, ...] = ()

    @property
    def where(self) -> str:
        return " > ".join(repr(node.node_tree.name) for node in self.chain)


@dataclass
class _Input:
    """One input of the Principled BSDF as the material sees it: the socket
    whose unlinked value applies (inside a group, its group node's input,
    followed out through Group Input nodes), what feeds it in the
    material's own tree, and whether a node inside a group feeds it (which
    the conversion cannot take as a texture)."""

    socket: bpy.types.NodeSocket
    link: bpy.types.NodeLink | None = None
    inside: bool = False

    @property
    def linked(self) -> bool:
        return self.link is not None or self.inside

    @property
    def value(self):
        return self.socket.default_value


def _source(link: bpy.types.NodeLink) -> tuple[bpy.types.Node, bpy.types.NodeSocket]:
    """The node and output a link comes from, through reroutes."""
    node, socket = link.from_node, link.from_socket
    while node.bl_idname == "NodeReroute" and node.inputs[0].is_linked:
        link = node.inputs[0].links[0]
        node, socket = link.from_node, link.from_socket
    return node, socket


def _resolve(socket: bpy.types.NodeSocket, chain: tuple[bpy.types.Node, ...]) -> _Input:
    """``socket`` of the Principled BSDF inside ``chain`` as the material
    sees it (``_Input``)."""
    depth = len(chain)
    while socket.is_linked:
        link = socket.links[0]
        node, output = _source(link)
        if node.bl_idname != "NodeGroupInput" or depth == 0:
            return _Input(socket, link if depth == 0 else None, inside=depth > 0)
        depth -= 1
        outer = next((i for i in chain[depth].inputs if i.identifier == output.identifier), None)
        if outer is None:
            return _Input(socket)
        socket = outer
    return _Input(socket)


def _feeding(socket: bpy.types.NodeSocket, chain: tuple, seen: set) -> _Found | None:
    """The Principled BSDF whose shader reaches ``socket`` directly or out of
    node groups (through their Group Output)."""
    if not socket.is_linked or len(chain) > MAX_GROUP_DEPTH:
        return None
    node, output = _source(socket.links[0])
    if node.bl_idname == "ShaderNodeBsdfPrincipled":
        return _Found(node, chain)
    if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None and node.node_tree not in seen:
        group_output = next((n for n in node.node_tree.nodes if n.bl_idname == "NodeGroupOutput"
                             and n.is_active_output), None)
        inner = next((i for i in group_output.inputs if i.identifier == output.identifier), None) \
            if group_output is not None else None
        if inner is not None:
            return _feeding(inner, chain + (node,), seen | {node.node_tree})
    return None


def _first(tree: bpy.types.NodeTree, chain: tuple, seen: set) -> _Found | None:
    """The first Principled BSDF in ``tree``, else in its groups, depth first."""
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeBsdfPrincipled":
            return _Found(node, chain)
    if len(chain) >= MAX_GROUP_DEPTH:
        return None
    for node in tree.nodes:
        group = node.node_tree if node.bl_idname == "ShaderNodeGroup" else None
        if group is not None and group not in seen:
            seen.add(group)
            found = _first(group, chain + (node,), seen)
            if found is not None:
                return found
    return None


def _principled(material: bpy.types.Material) -> _Found | None:
    """The Principled BSDF feeding the active output (also from inside node
    groups, at any depth: the glTF importer of Blender 2.8x made
    'glTF Metallic Roughness' groups), else the first in the tree or its
    groups."""
    tree = material.node_tree
    if tree is None:
        return None
    output = tree.get_output_node("ALL")
    if output is not None:
        found = _feeding(output.inputs["Surface"], (), set())
        if found is not None:
            return found
    return _first(tree, (), set())


def _rgb(value) -> tuple[float, float, float]:
    """A colour input's value (a float socket feeding a colour: grey)."""
    return tuple(value[:3]) if hasattr(value, "__len__") else (float(value),) * 3


def principled_conversion(material: bpy.types.Material) -> Conversion | None:
    """GL parameters from the material's Principled BSDF (``_principled``:
    also inside node groups), or None when it has none.  What is linked to
    Base Color in the material's tree, also into a group input that leads
    to it, becomes the texture (MODULATE over a white diffuse), with what is
    linked to Alpha as its alpha; other linked inputs contribute their
    unlinked values, and say so."""
    found = _principled(material)
    if found is None:
        return None
    inputs = {socket.name: _resolve(socket, found.chain) for socket in found.bsdf.inputs
              if socket.name in PRINCIPLED_INPUTS}
    base, alpha = inputs["Base Color"], inputs["Alpha"]
    specular, roughness = float(inputs["Specular IOR Level"].value), float(inputs["Roughness"].value)
    conversion = Conversion(presets.from_principled(_rgb(base.value), specular, roughness))
    alpha_source, alpha_value, cutoff = principled_alpha(alpha)
    if base.link is not None:
        node, socket, factor = _tinted(*_source(base.link))
        conversion.texture[S.TEXTURE_COLOR] = (node, socket.identifier)
        conversion.params = replace(presets.from_principled(factor, specular, roughness), texture_mode="MODULATE")
    if alpha_source is not None:  # the texture's alpha; with Modulate and white Texture Color where no colour is linked
        conversion.texture[S.TEXTURE_ALPHA] = (alpha_source[0], alpha_source[1].identifier)
        conversion.params = replace(conversion.params, texture_mode="MODULATE")
    conversion.params = replace(conversion.params, alpha=alpha_value)
    if cutoff is not None:
        conversion.params = replace(conversion.params, alpha_test="GEQUAL", alpha_reference=cutoff)
    elif material.get(RENDER_METHOD_PROP, getattr(material, "surface_render_method", "")) == "BLENDED" and \
            (alpha_source is not None or alpha_value < 1.0):
        # Blender's Blended render method (the glTF importer's alphaMode BLEND): GL's alpha blending
        conversion.params = replace(conversion.params, blend="ALPHA")
    notes = conversion.notes
    if found.chain:
        notes.append(f"its Principled BSDF is inside node group {found.where}")
    for name in ("Base Color", "Alpha"):
        if inputs[name].inside:
            notes.append(f"{name} is computed inside node group {found.where}: its unlinked value is used")
    for name in ("Roughness", "Specular IOR Level"):
        if inputs[name].linked:
            notes.append(f"{name} is linked: its unlinked value {float(inputs[name].value):.3g} is used")
    if cutoff is None and conversion.params.blend == "OPAQUE" and (alpha_source is not None or alpha_value < 1.0):
        notes.append("Alpha is brought over as the material's alpha: without an Alpha Test the surface "
                     "stays opaque (GL's blending is off)")
    for name in ("Transmission Weight", "Coat Weight", "Subsurface Weight", "Sheen Weight"):
        if name in inputs and (inputs[name].linked or float(inputs[name].value) > 0.0):
            notes.append(f"{name.replace(' Weight', '')} is not converted")
    if inputs["Metallic"].linked or float(inputs["Metallic"].value) > 0.0:
        notes.append("Metallic is not converted (GL has no metals: use a preset such as gold)")
    if inputs["Normal"].linked:
        notes.append("Normal is linked: normal maps are not converted")
    emission = inputs["Emission Color"]
    if float(inputs["Emission Strength"].value) > 0.0 and (emission.linked or any(_rgb(emission.value))):
        notes.append("Emission is not converted (set the fixed-function Emission)")
    return conversion


def principled_alpha(alpha: _Input) -> tuple[tuple[bpy.types.Node, bpy.types.NodeSocket] | None, float,
                                             float | None]:
    """What Principled's Alpha brings over: the node and output feeding it
    (the texture's alpha), the alpha as a number (the material's Alpha: 1
    where a texture gives it, else the unlinked value, or glTF's alpha
    factor) and the cutoff of an alpha clip, or None.  Blender's glTF
    importer makes alphaMode MASK as 1 - (alpha < cutoff) in two Math
    nodes ("Alpha Clip"), the alpha itself the texture's times the base
    colour factor's alpha (a Math Multiply, "Alpha Factor"): that is GL's
    alpha test Greater or Equal at the cutoff, on Af At."""
    if alpha.link is None:
        return None, min(max(float(alpha.value), 0.0), 1.0) if math.isfinite(float(alpha.value)) else 1.0, None
    node, socket = _source(alpha.link)
    cutoff = None
    clip = _math_input(node, "SUBTRACT", 1, constant=(0, 1.0))
    if clip is not None:
        less, _ = clip
        below = _math_input(less, "LESS_THAN", 0) if less is not None else None
        if below is not None and not less.inputs[1].is_linked:
            cutoff = min(max(float(less.inputs[1].default_value), 0.0), 1.0)
            node, socket = below
            if node is None:  # a constant under the clip
                return None, min(max(float(less.inputs[0].default_value), 0.0), 1.0), cutoff
    factor = 1.0
    scaled = _math_input(node, "MULTIPLY", 0)
    if scaled is not None and scaled[0] is not None and not node.inputs[1].is_linked:
        factor = min(max(float(node.inputs[1].default_value), 0.0), 1.0)
        node, socket = scaled
    return (node, socket), factor, cutoff


def _tinted(node: bpy.types.Node, socket: bpy.types.NodeSocket) -> tuple[bpy.types.Node, bpy.types.NodeSocket,
                                                                           tuple[float, float, float]]:
    """What feeds Base Color as GL's texture and material colour: an Image
    Texture's Color times a constant colour in a Mix node (Multiply, factor
    1, unclamped: Blender's glTF importer's base colour factor) is that
    texture, modulating the colour as the material's; anything else is
    the texture itself, over white."""
    white = (1.0, 1.0, 1.0)
    if node.bl_idname != "ShaderNodeMix" or node.data_type != "RGBA" or node.blend_type != "MULTIPLY" \
            or node.clamp_result:
        return node, socket, white
    by_id = {i.identifier: i for i in node.inputs}
    factor, first, second = (by_id[name] for name in ("Factor_Float", "A_Color", "B_Color"))
    if factor.is_linked or float(factor.default_value) != 1.0 or first.is_linked == second.is_linked:
        return node, socket, white
    image, constant = (first, second) if first.is_linked else (second, first)
    source, output = _source(image.links[0])
    if source.bl_idname != "ShaderNodeTexImage" or output.identifier != "Color":
        return node, socket, white
    red, green, blue = (float(c) for c in constant.default_value[:3])
    if not all(math.isfinite(c) for c in (red, green, blue)):
        return node, socket, white
    return source, output, (red, green, blue)


def _math_input(node: bpy.types.Node, operation: str, index: int, constant: tuple[int, float] | None = None):
    """For a Math node doing ``operation`` (with input ``constant[0]``
    unlinked and equal to ``constant[1]``): the node and output linked into
    its input ``index``, or (None, None) where that is unlinked; None for
    any other node."""
    if node.bl_idname != "ShaderNodeMath" or node.operation != operation or node.use_clamp:
        return None
    if constant is not None:
        socket = node.inputs[constant[0]]
        if socket.is_linked or float(socket.default_value) != constant[1]:
            return None
    target = node.inputs[index]
    return _source(target.links[0]) if target.is_linked else (None, None)


#: The Principled BSDF inputs the conversion reads.
PRINCIPLED_INPUTS = ("Base Color", "Alpha", "Roughness", "Specular IOR Level", "Metallic", "Normal",
                     "Transmission Weight", "Coat Weight", "Subsurface Weight", "Sheen Weight",
                     "Emission Color", "Emission Strength")


def apply_conversion(material: bpy.types.Material, conversion: Conversion,
                     scene: bpy.types.Scene | None = None) -> None:
    """Apply a conversion: its parameters, and its texture remembered on the
    artist's node (``nodes.texture``), so the generated Texture node is
    linked from it (and from nothing it was linked from before)."""
    if material.node_tree is not None:
        texture.remember(material, conversion.texture)
    apply_params(material, conversion.params, scene)
