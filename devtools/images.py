"""Writing renders for people to look at: linear float to 8-bit sRGB PNG,
or float EXR as it is."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def to_srgb(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve on [0, 1]-clamped linear RGB (alpha dropped)."""
    rgb = np.clip(linear[..., :3], 0.0, 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055).astype(np.float32)


def write_image(path: Path, pixels: np.ndarray, fmt: str = "png", srgb: bool = True) -> None:
    """PNG: 8-bit, sRGB-encoded unless ``srgb`` is False (already encoded),
    alpha kept when present; EXR: float, linear, unchanged."""
    import OpenImageIO as oiio
    if fmt == "exr":
        data = np.ascontiguousarray(pixels, np.float32)
    else:
        colour = to_srgb(pixels) if srgb else np.clip(pixels[..., :3], 0.0, 1.0).astype(np.float32)
        if pixels.shape[-1] == 4:
            colour = np.concatenate([colour, np.clip(pixels[..., 3:4], 0.0, 1.0).astype(np.float32)], axis=-1)
        data = np.ascontiguousarray(colour)
    buf = oiio.ImageBuf(data)
    if not buf.write(str(path), "float" if fmt == "exr" else "uint8"):
        raise IOError(f"cannot write {path}: {buf.geterror()}")
