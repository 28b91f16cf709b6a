"""Per-vertex lighting, as the fixed-function pipeline lit (NumPy only).

OpenGL 2.1 lights vertices (section 2.14: lighting is part of vertex
processing), clamps each vertex colour, then interpolates the colours across
the primitive (``glShadeModel(GL_SMOOTH)``, Gouraud) or gives the whole
primitive the colour of its *provoking* vertex, the last one
(``GL_FLAT``).  Here a vertex is a face corner with its corner normal (split
normals are GL's split vertices) and a Blender face is the primitive: FLAT
takes the colour of the face's last corner, for triangles, quads and n-gons
alike.

The lit colour of a corner is :func:`oracle.shade` at the corner's
position and normal, the same equation and numbers the per-pixel path uses.
With two-sided lighting each corner has two colours, lit with its normal and
with the flipped one; a back-facing pixel interpolates the second, as GL
colours a back-facing polygon with the back colours of its vertices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from . import (Camera, Mesh, Shading, Surface, cast_camera_rays, fog, light_terms, shade, texture_environment,
               without_discarded)
from . import composite as oracle_composite


def separate_specular(material, scene) -> bool:
    """Whether vertices carry their specular sum apart: GL sums the primary
    and secondary colours per fragment, after interpolating each, so per
    vertex this changes the image even without a texture."""
    return scene.separate_specular and material.model != "LAMBERT"


@dataclass
class VertexMesh:
    """World-space loop triangles with what per-vertex lighting needs:
    ``corner_normals`` (T, 3, 3) are the corners' own (split) normals, not
    the triangle's; ``provoking_position`` and ``provoking_normal`` (T, 3)
    are those of the last corner of the face each triangle belongs to."""

    triangles: np.ndarray
    corner_normals: np.ndarray
    winding: np.ndarray
    material_index: np.ndarray
    provoking_position: np.ndarray
    provoking_normal: np.ndarray
    colours: np.ndarray | None = None          # (T, 3, 3) the corners' current colours (glColor)
    provoking_colour: np.ndarray | None = None  # (T, 3) the provoking corner's
    alphas: np.ndarray | None = None           # (T, 3) the corners' current colours' alpha (glColor4's)
    provoking_alpha: np.ndarray | None = None  # (T,) the provoking corner's

    def mesh(self, shade_models: Sequence[str] | None = None) -> Mesh:
        """The triangles as the per-pixel oracle casts rays at them, with
        the current colour and its alpha per corner, as GL carries the
        alpha to the fragment: interpolated (SMOOTH, and per pixel), the
        provoking corner's on every corner of a FLAT material's triangle
        (``shade_models``, by material), so it interpolates to that alpha."""
        alphas = self.alphas
        if alphas is not None and shade_models is not None and self.provoking_alpha is not None:
            flat = np.isin(self.material_index, [i for i, m in enumerate(shade_models) if m == "FLAT"])
            alphas = np.where(flat[:, None], np.asarray(self.provoking_alpha, float)[:, None], alphas)
        return Mesh(self.triangles, self.corner_normals, self.winding, self.material_index, self.colours, alphas)


@dataclass
class CornerColours:
    """The lit colours of vertices (N, 3) each: front and back, and their
    specular parts where GL_SEPARATE_SPECULAR_COLOR keeps them apart (zero
    otherwise); each clamped per vertex when the scene clamps."""

    front: np.ndarray
    back: np.ndarray
    front_specular: np.ndarray
    back_specular: np.ndarray
    ambiguous: np.ndarray


def corner_colours(position: np.ndarray, normal: np.ndarray, material,
                   lights: Sequence, scene, camera_matrix: np.ndarray,
                   colour: np.ndarray | None = None) -> CornerColours:
    """Front and back lit colours of vertices, and which vertices lie within
    ``DECISION_MARGIN`` of a switch; ``colour`` (N, 3) is each vertex's
    current colour (glColor).  One-sided lighting uses the front normal on
    back faces: the back colour is the front one."""
    position = np.asarray(position, float).reshape(-1, 3)
    normal = np.asarray(normal, float).reshape(-1, 3)
    separate = separate_specular(material, scene)
    clamp = (lambda c: np.clip(c, 0.0, 1.0)) if scene.clamp else (lambda c: c)

    def side(backfacing: bool):
        primary, secondary, ambiguous = light_terms(position, normal, np.full(len(position), backfacing), material,
                                                    lights, scene, camera_matrix, colour)
        if separate:
            return clamp(primary), clamp(secondary), ambiguous
        return clamp(primary + secondary), np.zeros_like(primary), ambiguous

    front, front_specular, ambiguous = side(False)
    if not scene.two_sided:
        return CornerColours(front, front, front_specular, front_specular, ambiguous)
    back, back_specular, back_ambiguous = side(True)
    return CornerColours(front, back, front_specular, back_specular, ambiguous | back_ambiguous)


def shade_vertex(vmesh: VertexMesh, triangle: np.ndarray, weights: np.ndarray, backfacing: np.ndarray,
                 shade_model: str, material, lights: Sequence,
                 scene, camera_matrix: np.ndarray, texture: np.ndarray | None = None) -> Shading:
    """Colour at points given by their loop ``triangle`` (N,) and barycentric
    ``weights`` (N, 3) over its corners: the corners' lit colours
    interpolated (SMOOTH) or the provoking corner's (FLAT), then through
    the texture environment with the point's ``texture`` (N, 4), as GL
    textures fragments.  A point is ambiguous where any corner it reads is."""
    triangle = np.asarray(triangle, int)
    back = np.asarray(backfacing, bool)
    if shade_model == "FLAT":
        colour = vmesh.provoking_colour[triangle] if vmesh.provoking_colour is not None else None
        c = corner_colours(vmesh.provoking_position[triangle], vmesh.provoking_normal[triangle], material, lights,
                           scene, camera_matrix, colour)
        primary = np.where(back[:, None], c.back, c.front)
        secondary = np.where(back[:, None], c.back_specular, c.front_specular)
        ambiguous = c.ambiguous
    else:
        corners = vmesh.triangles[triangle].reshape(-1, 3)
        normals = vmesh.corner_normals[triangle].reshape(-1, 3)
        colour = vmesh.colours[triangle].reshape(-1, 3) if vmesh.colours is not None else None
        c = corner_colours(corners, normals, material, lights, scene, camera_matrix, colour)
        back3 = np.repeat(back, 3)[:, None]
        w = np.asarray(weights, float)
        primary = np.einsum("nk,nkc->nc", w, np.where(back3, c.back, c.front).reshape(-1, 3, 3))
        secondary = np.einsum("nk,nkc->nc", w, np.where(back3, c.back_specular, c.front_specular).reshape(-1, 3, 3))
        ambiguous = c.ambiguous.reshape(-1, 3).any(axis=1)
    # fog per fragment: |z_eye| is linear in the position, so GL's per-vertex
    # coordinate interpolates to the fragment's own (the radial one is taken
    # per fragment too)
    points = np.einsum("nk,nkc->nc", np.asarray(weights, float), vmesh.triangles[triangle].reshape(-1, 3, 3))
    colour = texture_environment(primary, secondary, material.texture_mode, texture, scene)
    return Shading(colour=fog(colour, points, scene, camera_matrix), ambiguous=ambiguous)


def barycentric(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Barycentric weights (N, 3) of points (N, 3) in triangles (N, 3, 3),
    after projecting each point onto its triangle's plane."""
    t = np.asarray(triangles, float)
    p = np.asarray(points, float)
    e1, e2, d = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0], p - t[:, 0]
    d11, d12, d22 = (np.sum(e1 * e1, -1), np.sum(e1 * e2, -1), np.sum(e2 * e2, -1))
    dp1, dp2 = np.sum(d * e1, -1), np.sum(d * e2, -1)
    den = d11 * d22 - d12 * d12
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(den > 0, (d22 * dp1 - d12 * dp2) / np.where(den > 0, den, 1.0), 0.0)
        v = np.where(den > 0, (d11 * dp2 - d12 * dp1) / np.where(den > 0, den, 1.0), 0.0)
    return np.stack([1.0 - u - v, u, v], axis=-1)


def shade_surface(vmesh: VertexMesh, surface: Surface, materials: Sequence, shade_models: Sequence[str],
                  lights_per_material: Sequence, scene, camera_matrix: np.ndarray,
                  texture: np.ndarray | None = None) -> Shading:
    """Every hit point of ``surface`` (rays cast at ``vmesh.mesh()``) lit
    as its material is: from the corners (:func:`shade_vertex`) or per
    pixel (``oracle.shade``, with the interpolated current colour);
    misses black, a material slot of None black and ambiguous."""
    count = len(surface.hit)
    colour, ambiguous = np.zeros((count, 3)), np.zeros(count, bool)
    for index, material in enumerate(materials):
        sel = surface.hit & (surface.material_index == index)
        if not sel.any():
            continue
        if material is None:
            ambiguous |= sel
            continue
        tex = None if texture is None else texture[sel]
        if shade_models[index] == "PIXEL":
            shading = shade(surface.position[sel], surface.normal[sel], surface.backfacing[sel], material,
                            lights_per_material[index], scene, camera_matrix,
                            colour=None if surface.colour is None else surface.colour[sel], texture=tex)
        else:
            shading = shade_vertex(vmesh, surface.triangle[sel], surface.weights[sel], surface.backfacing[sel],
                                   shade_models[index], material, lights_per_material[index], scene, camera_matrix,
                                   texture=tex)
        colour[sel], ambiguous[sel] = shading.colour, shading.ambiguous
    return Shading(colour=colour, ambiguous=ambiguous)


def composite(vmesh: VertexMesh, camera: Camera, offsets: np.ndarray, materials: Sequence,
              shade_models: Sequence[str], lights_per_material: Sequence, scene,
              texture_at: Callable[[Surface], np.ndarray | None] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``oracle.composite`` lit per vertex: every surface along each ray
    back to front, opaque ones first, each lit from its corners (SMOOTH,
    FLAT) or per pixel, its alpha glColor's interpolated (the provoking
    corner's for FLAT) or the material's, through the texture environment
    (``texture_at``); the alpha test per point on the way.  The colour
    (N, 3), whether each ray hit anything and ambiguity (N,)."""
    def shade_at(surface: Surface, texture: np.ndarray | None) -> Shading:
        return shade_surface(vmesh, surface, materials, shade_models, lights_per_material, scene, camera.matrix,
                             texture)
    return oracle_composite(without_discarded(vmesh.mesh(shade_models), materials), camera, offsets, materials,
                            lights_per_material, scene, texture_at, shade=shade_at)


def blends(materials: Sequence) -> bool:
    """Whether any of ``materials`` blends (its image is a composite)."""
    return any(getattr(m, "blend", "OPAQUE") != "OPAQUE" for m in materials if m is not None)


def render(vmesh: VertexMesh, camera: Camera, materials: Sequence,
           shade_models: Sequence[str], lights_per_material: Sequence,
           scene, positions: np.ndarray | None = None, normals: np.ndarray | None = None,
           colour: np.ndarray | None = None, texture: np.ndarray | None = None) -> dict:
    """Per-vertex (or, for PIXEL materials, per-pixel) colours at the pixel
    centres: ``image`` (H, W, 3), ``hit``, ``ambiguous``, the loop triangle
    of each pixel, its barycentric weights, the ray's hit ``position`` and
    its ``material`` index (-1: none).  ``positions`` (H*W, 3), the
    render's own shading points where known, give the weights (the ray's
    triangle is kept): what the renderer interpolated, not the pixel centre;
    ``normals`` (front normals) likewise shade PIXEL materials, with the
    current ``colour`` (H*W, 3) the render read there; ``texture`` (H*W, 4)
    is each pixel's texture colour and alpha.  Where a material blends, the
    image is the surfaces composited back to front at the pixel centres
    (:func:`composite`, untextured: a render's texture input is its nearest
    surface's alone)."""
    surface = cast_camera_rays(without_discarded(vmesh.mesh(), materials), camera, np.array([[0.5, 0.5]]))
    hit = surface.hit
    if surface.triangle is None:  # no triangles at all
        surface.triangle, surface.weights = np.full(len(hit), -1), np.zeros((len(hit), 3))
    tri = np.where(hit, surface.triangle, 0)
    weights = surface.weights
    if positions is not None:
        weights = np.where(hit[:, None], barycentric(vmesh.triangles[tri], positions), weights)
    current = colour
    colour = np.zeros((len(hit), 3))
    ambiguous = np.zeros(len(hit), bool)
    for index, material in enumerate(materials):
        sel = hit & (surface.material_index == index)
        if not sel.any():
            continue
        if material is None:
            ambiguous |= sel
            continue
        model = shade_models[index]
        if model == "PIXEL":
            at = (surface.position if positions is None else positions)[sel]
            normal = (surface.normal if normals is None else normals)[sel]
            shading = shade(at, normal, surface.backfacing[sel], material,
                            lights_per_material[index], scene, camera.matrix,
                            colour=None if current is None else current[sel],
                            texture=None if texture is None else texture[sel])
        else:
            shading = shade_vertex(vmesh, tri[sel], weights[sel], surface.backfacing[sel], model, material,
                                   lights_per_material[index], scene, camera.matrix,
                                   texture=None if texture is None else texture[sel])
        colour[sel] = shading.colour
        ambiguous[sel] = shading.ambiguous
    if blends(materials):  # what is behind shows through: the surfaces composited at the pixel centres
        colour, _hit, behind = composite(vmesh, camera, np.array([[0.5, 0.5]]), materials, shade_models,
                                         lights_per_material, scene)
        ambiguous |= behind
    shape = (camera.height, camera.width)
    return {"image": colour.reshape(shape + (3,)), "hit": hit.reshape(shape), "ambiguous": ambiguous.reshape(shape),
            "triangle": np.where(hit, surface.triangle, -1).reshape(shape), "weights": weights.reshape(shape + (3,)),
            "position": surface.position.reshape(shape + (3,)),
            "material": np.where(hit, surface.material_index, -1).reshape(shape)}

