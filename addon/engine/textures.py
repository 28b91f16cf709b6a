"""The texture a material's texture environment reads, as the engine draws it.

The artist links an Image Texture node into the generated Texture node's
inputs (``nodes.texture``); the links are remembered on the artist's node,
so the engine finds the texture whether or not a sync has built the
generated node: the live links where the generated node exists, else the
records.  It draws an image texture with flat projection whose vector is
unlinked (the UV map Blender renders), a UV Map node, or a Texture
Coordinate node's UV, Generated or Object output; its colour through the
Texture Color input and its alpha through Texture Alpha.  Anything else
(a procedural texture, a Mapping node between) is one line in the report
and the texture's default: white and opaque, the lit colour as it is.

Images are uploaded as float textures and sampled by the program itself
(``core.raster.texture_functions``) with the node's interpolation and
extension, as Cycles reads them: a byte image in sRGB as stored, the
sampled value converted to linear (Cycles interpolates such an image's
bytes), anything else in linear colour.  An image without pixels reads
magenta, Cycles' colour for a missing image.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import gpu
import numpy as np

from .. import compat
from ...core.plan import TEXTURE_ALPHA_MODES, texture_program
from ...core.raster import TextureKey
from ...core.sockets import S
from ..scene_state import texture_feeds, through_reroutes

INTERPOLATION = {"Closest": "CLOSEST", "Linear": "LINEAR", "Cubic": "CUBIC", "Smart": "CUBIC"}
MISSING = (1.0, 0.0, 1.0, 1.0)
#: Colour spaces whose values are taken as they are (data, or already linear).
AS_IS = ("Non-Color", "Linear Rec.709", "Linear CIE-XYZ E", "Linear CIE-XYZ D65", "Linear FilmLight E-Gamut",
         "Linear Rec.2020", "Linear DCI-P3 D65", "ACEScg", "ACES2065-1", "Raw", "Generic Data")


@dataclass(frozen=True)
class TextureSource:
    """An image the engine samples for a material: the image, how it is
    read, and where its coordinates come from (``meshes.Coordinates``)."""

    image: bpy.types.Image
    key: TextureKey
    coordinates: tuple


def texture_source(material: bpy.types.Material) -> tuple[TextureSource | None, str | None]:
    """What ``material`` (an original) textures with, or None and why not
    (None and None: nothing is linked, the texture's default applies
    silently, as in the node path)."""
    feeds = texture_feeds(material)
    colour, alpha = feeds.get(S.TEXTURE_COLOR), feeds.get(S.TEXTURE_ALPHA)
    if colour is None and alpha is None:
        return None, None
    nodes = {feed[0] for feed in (colour, alpha) if feed is not None}
    if len(nodes) != 1:
        return None, "its texture inputs are fed by different nodes"
    (node,) = nodes
    if node.bl_idname != "ShaderNodeTexImage" or node.mute:
        return None, f"its texture is a {'muted ' if node.mute else ''}{node.bl_label} node, not an Image Texture"
    if colour is not None and colour[1] != "Color" or alpha is not None and alpha[1] != "Alpha":
        return None, "its texture inputs are not the Image Texture's Color and Alpha outputs"
    if node.image is None:
        return None, "its Image Texture has no image"
    if node.projection != "FLAT":
        return None, f"its Image Texture uses {node.projection.title()} projection (Flat is drawn)"
    coordinates, why = _coordinates(node.inputs["Vector"])
    if coordinates is None:
        return None, why
    tests_alpha = material.fixed_function.alpha_test not in ("NONE", "NEVER", "ALWAYS")
    mode = material.fixed_function.texture_mode
    reads_alpha = alpha is not None and any(item.name == S.TEXTURE_ALPHA for item in
                                            texture_program(mode, tests_alpha and mode in TEXTURE_ALPHA_MODES).inputs)
    key = TextureKey(INTERPOLATION.get(node.interpolation, "LINEAR"), node.extension, alpha is not None,
                     colour is not None, stored_as_srgb(node.image), reads_alpha and associated(node.image))
    return TextureSource(node.image, key, coordinates), None


def _coordinates(vector: bpy.types.NodeSocket) -> tuple[tuple | None, str | None]:
    links = [l for l in vector.links if not l.is_muted]
    if not links:
        return ("UV", ""), None
    node, output = through_reroutes(links[0])
    if node.bl_idname == "ShaderNodeUVMap" and not node.mute:
        return ("UV", node.uv_map), None
    if node.bl_idname == "ShaderNodeTexCoord" and not node.mute:
        if output == "UV":
            return ("UV", ""), None
        if output == "Generated":
            return ("GENERATED",), None
        if output == "Object" and node.object is None:
            return ("OBJECT",), None
    return None, f"its Image Texture's vector comes from a {node.bl_label} node's {output} output"


class TextureCache:
    """Images on the GPU by name, uploaded again only when the depsgraph
    says the image changed and its pixels differ."""

    def __init__(self):
        self.textures: dict[str, tuple[np.ndarray, gpu.types.GPUTexture]] = {}
        self.uploads = 0

    def get(self, image: bpy.types.Image, flagged: bool) -> tuple[gpu.types.GPUTexture, str | None]:
        """The texture of ``image`` and a line for the report if it has no
        pixels (it reads magenta then)."""
        cached = self.textures.get(image.name_full)
        if cached is not None and not flagged:
            return cached[1], None
        pixels, problem = image_pixels(image)
        if cached is not None and cached[0].shape == pixels.shape and np.array_equal(cached[0], pixels):
            return cached[1], problem
        height, width = pixels.shape[:2]
        data = gpu.types.Buffer("FLOAT", width * height * 4, np.ascontiguousarray(pixels, np.float32).ravel())
        texture = gpu.types.GPUTexture((width, height), format="RGBA32F", data=data)
        self.textures[image.name_full] = (pixels, texture)
        self.uploads += 1
        return texture, problem


def associated(image: bpy.types.Image) -> bool:
    """Whether Cycles keeps the image's colour multiplied by its alpha
    (``scene/image.cpp``, ``image_associate_alpha``): all but data, channel
    packed and alpha-ignored images.  Those ``multiplied_at_load`` are
    multiplied at upload (``image_pixels``), the others' pixels are held so
    already; the alpha is divided out again where the texture environment
    reads the Alpha output (``TextureKey.unassociate``)."""
    return not (image.colorspace_settings.is_data or image.alpha_mode in ("CHANNEL_PACKED", "NONE"))


def multiplied_at_load(image: bpy.types.Image) -> bool:
    """Whether Cycles multiplies an associated image's colour by its alpha
    as it loads it: every byte image before Blender 5.2, a premultiplied
    one too, and no float image; from 5.2 the straight ones, byte or float
    (``compat.CYCLES_ASSOCIATES_STRAIGHT_ONLY``)."""
    if compat.CYCLES_ASSOCIATES_STRAIGHT_ONLY:
        return associated(image) and image.alpha_mode == "STRAIGHT"
    return associated(image) and not image.is_float


def stored_as_srgb(image: bpy.types.Image) -> bool:
    """Whether Cycles keeps the image's texels as sRGB bytes and converts
    what it samples (a byte image in sRGB): the engine samples them as
    stored too, and converts in the program (``TextureKey.srgb``)."""
    return not image.is_float and image.colorspace_settings.name == "sRGB"


def image_pixels(image: bpy.types.Image) -> tuple[np.ndarray, str | None]:
    """The image's texels (H, W, 4), row 0 at the bottom, as Cycles holds
    them: as stored for a byte image in sRGB (``stored_as_srgb``), else in
    linear colour; the colour multiplied by its alpha where Cycles does so
    at load (``multiplied_at_load``: a byte image's in bytes, rounded down,
    as ``BlenderImageLoader`` does); alpha 1 where the image's alpha is
    ignored; a magenta texel and why when it has none."""
    width, height = image.size
    count = width * height * 4
    if count == 0 or len(image.pixels) != count:
        return np.array(MISSING, np.float32).reshape(1, 1, 4), f"image {image.name!r} has no pixels: drawn magenta"
    pixels = np.empty(count, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(height, width, 4)
    space = image.colorspace_settings.name
    if multiplied_at_load(image):
        pixels[..., :3] = pixels[..., :3] * pixels[..., 3:] if image.is_float else associate_bytes(pixels)
    if image.alpha_mode == "NONE":
        pixels[..., 3] = 1.0
    problem = None
    if not image.is_float and space not in AS_IS and space != "sRGB":
        problem = f"image {image.name!r} is in {space}: read as it is stored"
    return pixels, problem


def associate_bytes(pixels: np.ndarray) -> np.ndarray:
    """A byte image's colour (H, W, 3) times its alpha, in bytes rounded
    down (Cycles' ``(c * a) / 255``), from its texels as floats (H, W, 4)."""
    stored = np.rint(pixels * 255.0).astype(np.int32)
    return ((stored[..., :3] * stored[..., 3:]) // 255).astype(np.float32) / np.float32(255.0)
