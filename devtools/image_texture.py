"""An Image Texture as Cycles reads it, in float64 NumPy (tests and tools
only: not shipped): the oracle's texture input where the render engine
samples an image (``engine_check``).

Cycles' rules (``kernel/device/cpu/image.h``, ``kernel/svm/image.h``):
CLOSEST the texel under the point, LINEAR the four around it (x w - 0.5),
CUBIC the sixteen around it with cubic B-spline weights; outside the image
REPEAT wraps, EXTEND clamps to the edge, CLIP reads transparent black (the
closest texel only past [0, 1]) and MIRROR reflects.  A byte image in sRGB
is interpolated as stored and the result converted to linear.  Colour is
held times alpha (``scene/image.cpp``: all but data, channel packed and
alpha-ignored images) and divided by it again where the Alpha output is
read; Cycles multiplies it at load (a byte image's in bytes, rounded down)
for every byte image before Blender 5.2, and for straight images, byte or
float, from 5.2.
"""

from __future__ import annotations

import numpy as np


def texels(image) -> np.ndarray:
    """The image's texels (H, W, 4) as Cycles samples them, row 0 at the
    bottom: as stored (a byte image's sRGB values too, converted after
    sampling: ``sample``), the colour times its alpha where Cycles
    multiplies it at load (the Blender's own rule, which the render engine
    follows too: ``engine.textures.multiplied_at_load``), alpha 1 where the
    image's alpha is ignored; one magenta texel for an image without pixels."""
    from bl_ext.user_default.fixed_function.addon.engine.textures import multiplied_at_load
    width, height = image.size
    if width * height == 0 or len(image.pixels) != width * height * 4:
        return np.array([1.0, 0.0, 1.0, 1.0]).reshape(1, 1, 4)
    values = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(values)
    values = values.reshape(height, width, 4).astype(float)
    if multiplied_at_load(image) and image.is_float:
        values[..., :3] *= values[..., 3:]
    elif multiplied_at_load(image):
        stored = np.rint(values * 255.0)
        values[..., :3] = np.floor(stored[..., :3] * stored[..., 3:] / 255.0) / 255.0
    if image.alpha_mode == "NONE":
        values[..., 3] = 1.0
    return values


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Cycles' ``color_srgb_to_linear``."""
    return np.where(c < 0.04045, np.maximum(c, 0.0) / 12.92, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4)


def _wrap(p: np.ndarray, size: int, extension: str) -> np.ndarray:
    """Texel index along one axis, -1 where CLIP reads black."""
    if extension == "REPEAT":
        return np.mod(p, size)
    if extension == "EXTEND":
        return np.clip(p, 0, size - 1)
    if extension == "MIRROR":
        m = np.abs(p + (p < 0)) % (2 * size)
        return np.where(m >= size, 2 * size - m - 1, m)
    return np.where((p >= 0) & (p < size), p, -1)


def _fetch(values: np.ndarray, ix: np.ndarray, iy: np.ndarray, extension: str) -> np.ndarray:
    height, width = values.shape[:2]
    x, y = _wrap(ix, width, extension), _wrap(iy, height, extension)
    outside = (x < 0) | (y < 0)
    out = values[np.maximum(y, 0), np.maximum(x, 0)]
    out[outside] = 0.0
    return out


def _spline(t: np.ndarray) -> np.ndarray:
    return np.stack([(((-1 / 6) * t + 0.5) * t - 0.5) * t + 1 / 6, ((0.5 * t - 1.0) * t) * t + 2 / 3,
                     ((-0.5 * t + 0.5) * t + 0.5) * t + 1 / 6, (1 / 6) * t ** 3], axis=-1)


def sample(values: np.ndarray, uv: np.ndarray, interpolation: str, extension: str, srgb: bool,
           unassociate: bool = False) -> np.ndarray:
    """The texture (N, 4) at ``uv`` (N, 2) of texels ``values`` (H, W, 4),
    its colour divided by its alpha (unless 0 or 1) with ``unassociate``."""
    height, width = values.shape[:2]
    size = np.array([width, height], float)
    if interpolation == "CLOSEST":
        i = np.floor(uv * size).astype(np.int64)
        if extension == "CLIP":
            out = values[np.clip(i[:, 1], 0, height - 1), np.clip(i[:, 0], 0, width - 1)].copy()
            out[((uv < 0.0) | (uv > 1.0)).any(axis=1)] = 0.0
        else:
            out = _fetch(values, i[:, 0], i[:, 1], extension)
    else:
        x = uv * size - 0.5
        i = np.floor(x).astype(np.int64)
        t = x - np.floor(x)
        if interpolation == "LINEAR":
            u = np.stack([1.0 - t[:, 0], t[:, 0]], axis=-1)
            v = np.stack([1.0 - t[:, 1], t[:, 1]], axis=-1)
            first = 0
        else:
            u, v, first = _spline(t[:, 0]), _spline(t[:, 1]), -1
        out = np.zeros((len(uv), 4))
        for b in range(v.shape[1]):
            for a in range(u.shape[1]):
                out += (u[:, a] * v[:, b])[:, None] * _fetch(values, i[:, 0] + a + first, i[:, 1] + b + first,
                                                             extension)
    if unassociate:
        alpha = out[:, 3:]
        out[:, :3] = np.where((alpha != 0.0) & (alpha != 1.0), out[:, :3] / np.where(alpha == 0.0, 1.0, alpha),
                              out[:, :3])
    if srgb:
        out = np.concatenate([srgb_to_linear(out[:, :3]), out[:, 3:]], axis=1)
    return out
