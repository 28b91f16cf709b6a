"""Apply GL material parameters (a preset, a converted Principled BSDF) to a
Blender material's fixed-function settings."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import bpy

from ..core import presets
from ..core.lighting import MaterialParams
from ..nodes import texture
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


def _principled(material: bpy.types.Material) -> bpy.types.Node | None:
    """The Principled BSDF feeding the active output, else the first."""
    tree = material.node_tree
    if tree is None:
        return None
    output = tree.get_output_node("ALL")
    if output is not None and output.inputs["Surface"].is_linked:
        source = output.inputs["Surface"].links[0].from_node
        if source.bl_idname == "ShaderNodeBsdfPrincipled":
            return source
    return next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)


def principled_conversion(material: bpy.types.Material) -> Conversion | None:
    """GL parameters from the material's Principled BSDF, or None when it
    has none.  What is linked to Base Color becomes the texture (MODULATE
    over a white diffuse), with what is linked to Alpha as its alpha; other
    linked inputs contribute their unlinked values, and say so."""
    bsdf = _principled(material)
    if bsdf is None:
        return None
    inputs = bsdf.inputs
    base = inputs["Base Color"]
    params = presets.from_principled(base.default_value, inputs["Specular IOR Level"].default_value,
                                     inputs["Roughness"].default_value)
    conversion = Conversion(params)
    if base.is_linked:
        link = base.links[0]
        conversion.texture[S.TEXTURE_COLOR] = (link.from_node, link.from_socket.identifier)
        if inputs["Alpha"].is_linked:
            alpha = inputs["Alpha"].links[0]
            conversion.texture[S.TEXTURE_ALPHA] = (alpha.from_node, alpha.from_socket.identifier)
        white = presets.from_principled((1.0, 1.0, 1.0), inputs["Specular IOR Level"].default_value,
                                        inputs["Roughness"].default_value)
        conversion.params = replace(white, texture_mode="MODULATE")
    for name in ("Roughness", "Specular IOR Level"):
        if inputs[name].is_linked:
            conversion.notes.append(f"{name} is linked: its unlinked value {inputs[name].default_value:.3g} is used")
    alpha = inputs["Alpha"]
    if alpha.is_linked and not base.is_linked:
        conversion.notes.append("Alpha is linked but Base Color is not: the alpha is not converted")
    elif alpha.is_linked:
        conversion.notes.append("Alpha becomes the texture's alpha, which acts through Decal only: with "
                                "Modulate the surface stays opaque (GL's blending is off)")
    elif alpha.default_value < 1.0:
        conversion.notes.append(f"Alpha {alpha.default_value:.3g} is not converted: the surface stays opaque "
                                "(GL's blending is off)")
    for name in ("Transmission Weight", "Coat Weight", "Subsurface Weight", "Sheen Weight"):
        if name in inputs and (inputs[name].is_linked or inputs[name].default_value > 0.0):
            conversion.notes.append(f"{name.replace(' Weight', '')} is not converted")
    if inputs["Metallic"].is_linked or inputs["Metallic"].default_value > 0.0:
        conversion.notes.append("Metallic is not converted (GL has no metals: use a preset such as gold)")
    if inputs["Normal"].is_linked:
        conversion.notes.append("Normal is linked: normal maps are not converted")
    emission = inputs["Emission Color"]
    if inputs["Emission Strength"].default_value > 0.0 and (emission.is_linked or any(emission.default_value[:3])):
        conversion.notes.append("Emission is not converted (set the fixed-function Emission)")
    return conversion


def apply_conversion(material: bpy.types.Material, conversion: Conversion,
                     scene: bpy.types.Scene | None = None) -> None:
    """Apply a conversion: its parameters, and its texture remembered on the
    artist's node (``nodes.texture``), so the generated Texture node is
    linked from it (and from nothing it was linked from before)."""
    if material.node_tree is not None:
        texture.remember(material, conversion.texture)
    apply_params(material, conversion.params, scene)
