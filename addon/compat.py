"""What differs between the Blenders the extension supports, 4.5 LTS and
5.0 and later, decided here once from ``bpy.app.version`` (no feature
probing elsewhere): the EEVEE engine's identifier, the image format's
media type, a material's node tree, the multilayer EXR's names and layout,
and which images Cycles multiplies by their alpha as it loads them.
"""

from __future__ import annotations

import bpy

#: Blender 4.5 LTS (the oldest the manifest allows) rather than 5.0 or later.
BLENDER_4 = bpy.app.version < (5, 0, 0)

#: Which images' colour Cycles multiplies by their alpha as it loads them
#: (it then holds every associated image's colour times alpha, and divides
#: it out again where the Alpha output is read): before 5.2 every byte
#: image's, a premultiplied one's too, and no float image's (held as
#: stored); from 5.2 only straight images', byte and float alike.
CYCLES_ASSOCIATES_STRAIGHT_ONLY = bpy.app.version >= (5, 2, 0)

#: The EEVEE render engine's identifier.
EEVEE = "BLENDER_EEVEE_NEXT" if BLENDER_4 else "BLENDER_EEVEE"
#: The object index pass's name in a multilayer EXR.
OBJECT_INDEX_PASS = "IndexOB" if BLENDER_4 else "Object Index"
#: Whether a multilayer EXR can be written one part per pass; 4.5 always
#: writes one part with every pass as layer.pass.channel channels.
EXR_PARTS = not BLENDER_4
#: Where 4.5 sets a material's ``use_nodes`` to give it a node tree, so
#: that turning Fixed Function off takes it back.
USE_NODES_SET_PROP = "_ff_use_nodes_set"


def set_image_format(settings: bpy.types.ImageFormatSettings, file_format: str) -> None:
    """Set the output's file format: 5.0 first asks for the media type
    (an image, a multilayer image), 4.5 has the format alone."""
    if not BLENDER_4:
        settings.media_type = "MULTI_LAYER_IMAGE" if file_format == "OPEN_EXR_MULTILAYER" else "IMAGE"
    settings.file_format = file_format


def set_exr_interleave(settings: bpy.types.ImageFormatSettings, interleave: bool) -> None:
    """One EXR part holding every pass (``use_exr_interleave``, 5.0 and
    later), or one part per pass; 4.5 writes one part whatever is asked."""
    if EXR_PARTS:
        settings.use_exr_interleave = interleave


def new_material(name: str) -> bpy.types.Material:
    """A new material with its default node tree (Principled BSDF and
    Material Output), as 5.0 makes one; 4.5 makes none until asked."""
    material = bpy.data.materials.new(name)
    if BLENDER_4:
        material.use_nodes = True
    return material


def use_nodes(material: bpy.types.Material) -> None:
    """Give a material Fixed Function lights its node tree where it renders
    without one (4.5: ``use_nodes`` off), remembering that for
    :func:`restore_nodes`."""
    if BLENDER_4 and not material.use_nodes:
        material.use_nodes = True
        material[USE_NODES_SET_PROP] = True


def restore_nodes(material: bpy.types.Material) -> None:
    """Turn ``use_nodes`` off again where :func:`use_nodes` turned it on:
    the material renders as before it was enabled."""
    if material.pop(USE_NODES_SET_PROP, None) is not None and BLENDER_4:
        material.use_nodes = False
