"""Apply GL material parameters (a preset, a converted Principled BSDF) to a
Blender material's fixed-function settings."""

from __future__ import annotations

import bpy

from ..core import presets
from ..core.lighting import MaterialParams


def apply_params(material: bpy.types.Material, params: MaterialParams,
                 scene: bpy.types.Scene | None = None) -> None:
    """Set the material's GL colours; they sync once, together."""
    from . import sync
    scene = scene or bpy.context.scene
    ff = material.fixed_function
    with sync.deferred(scene, only=material):
        ff.model = params.model
        ff.ambient, ff.diffuse, ff.specular = params.ambient, params.diffuse, params.specular
        ff.emission = params.emission
        ff.shininess = params.shininess


def apply_preset(material: bpy.types.Material, name: str, scene: bpy.types.Scene | None = None) -> None:
    apply_params(material, presets.preset(name), scene)


def principled_params(material: bpy.types.Material) -> MaterialParams | None:
    """GL parameters from the material's Principled BSDF (the one feeding its
    active output, else the first), or None when it has none.  Linked
    inputs (textures) contribute their unlinked default values."""
    tree = material.node_tree
    if tree is None:
        return None
    output = tree.get_output_node("ALL")
    bsdf = None
    if output is not None and output.inputs["Surface"].is_linked:
        source = output.inputs["Surface"].links[0].from_node
        bsdf = source if source.bl_idname == "ShaderNodeBsdfPrincipled" else None
    bsdf = bsdf or next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)
    if bsdf is None:
        return None
    return presets.from_principled(bsdf.inputs["Base Color"].default_value,
                                   bsdf.inputs["Specular IOR Level"].default_value,
                                   bsdf.inputs["Roughness"].default_value)
