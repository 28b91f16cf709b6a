"""Leave out lights that cannot matter to an object, with an error bound.

For a light and a material, the light's contribution anywhere on an object
is at most ``att_max * spot_max * max_channel(A + D + S)`` (the colour
products; n.l and the specular power are at most 1), where ``att_max`` and
``spot_max`` are taken at the point of the object's bounding sphere nearest
the light and nearest the cone's axis.  A colour that follows glColor is
taken at its largest (white); a texture in [0, 1] only scales, replaces or
adds to the lit colour, so the bound holds through it.  Lights are culled cheapest first
while the *sum* of their bounds stays below the threshold, so the error of
leaving them out stays below it on every pixel (clamping only shrinks it).
Animated lights and camera-space lights are never culled: the bound holds
for one placement only.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Sequence

import numpy as np

from .lighting import ATTENUATION_FLOOR, LightParams, MaterialParams, light_frame, light_products

#: Half an 8-bit sRGB step at black, in linear terms (0.5 / 255 / 12.92):
#: culling keeps every pixel within it of the unculled image.
DEFAULT_THRESHOLD = 1.5e-4


def attenuation_bound(light: LightParams, distance: float) -> float:
    if not light.attenuated:
        return 1.0
    d = max(distance, 0.0)
    den = light.constant_attenuation + light.linear_attenuation * d + light.quadratic_attenuation * d * d
    return 1.0 / max(den, ATTENUATION_FLOOR)


def spot_bound(light: LightParams, to_centre: Sequence[float], radius: float, axis: Sequence[float]) -> float:
    """Largest spot factor over a sphere; ``axis`` is the light's unit +Z
    (the spot shines along -axis)."""
    if light.kind != "SPOT":
        return 1.0
    dist = math.sqrt(sum(c * c for c in to_centre))
    if dist <= radius:
        return 1.0  # the light is inside the sphere
    cos_centre = -sum(c * a for c, a in zip(to_centre, axis)) / dist
    angle = math.acos(max(-1.0, min(1.0, cos_centre)))
    nearest = max(0.0, angle - math.asin(min(1.0, radius / dist)))
    if nearest > min(light.spot_cutoff, math.pi / 2):
        return 0.0
    return math.cos(nearest) ** light.spot_exponent if light.spot_exponent > 0.0 else 1.0


class PlacedLight:
    """A light with its world position and axis worked out once per sync."""

    __slots__ = ("light", "position", "axis")

    def __init__(self, light: LightParams, camera_matrix: np.ndarray | None):
        self.light = light
        position, axis = light_frame(light, camera_matrix)
        self.position, self.axis = tuple(position.tolist()), tuple(axis.tolist())


def place(lights: Sequence[LightParams], camera_matrix: np.ndarray | None) -> list[PlacedLight]:
    return [PlacedLight(light, camera_matrix) for light in lights]


@lru_cache(maxsize=4096)
def colour_bound(material: MaterialParams, light: LightParams) -> float:
    """The largest channel of the light's colour products with the
    material (its tracked colours at their largest): the same for every
    object, so worked out once."""
    products = light_products(material.at_most(), light)
    return max(a + d + s for a, d, s in zip(products.ambient, products.diffuse, products.specular))


def contribution_bound(material: MaterialParams, placed: PlacedLight, centre: Sequence[float],
                       radius: float) -> float:
    light = placed.light
    if light.space == "CAMERA" or light.animated:
        return math.inf  # moves with the camera, or changes over time without a sync: never culled
    colour = colour_bound(material, light)
    if colour == 0.0 or not light.positional:
        return colour
    to_centre = tuple(c - p for c, p in zip(centre, placed.position))
    distance = math.sqrt(sum(c * c for c in to_centre)) - radius
    return colour * attenuation_bound(light, distance) * spot_bound(light, to_centre, radius, placed.axis)


def kept_lights(material: MaterialParams, placed: Sequence[PlacedLight], centre: Sequence[float], radius: float,
                threshold: float) -> list[LightParams]:
    """The lights to keep for one object, in their original order."""
    if threshold <= 0.0:
        return [p.light for p in placed]
    bounds = [contribution_bound(material, p, centre, radius) for p in placed]
    culled, spent = set(), 0.0
    for index in sorted(range(len(placed)), key=bounds.__getitem__):
        if spent + bounds[index] >= threshold:
            break
        spent += bounds[index]
        culled.add(index)
    return [p.light for i, p in enumerate(placed) if i not in culled]
