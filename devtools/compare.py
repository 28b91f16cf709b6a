"""Render a scene through the add-on and measure it against the oracle.

Two measures: *AOV* shades, in float64, exactly the points the render
shaded (its own position, normal and backfacing AOVs), so it isolates the
lighting trees; *ray-cast* lets the oracle find the points itself, which
adds sub-pixel sampling and tessellation effects, reported separately for
interior and silhouette pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import harness

AOVS = (("ff_position", "COLOR", "Position"), ("ff_normal", "COLOR", "Normal"),
        ("ff_backfacing", "VALUE", "Backfacing"), ("ff_material", "VALUE", None))


def add_geometry_aovs(scene, material_order=None) -> None:
    """Write each pixel's shading position, Blender normal, backfacing flag
    and material number (its index in ``material_order`` + 1, for the
    oracle) as AOVs from every material of the scene.  AOVs work in Cycles
    and EEVEE alike."""
    layer = scene.view_layers[0]
    for name, kind, _source in AOVS:
        if name not in layer.aovs:
            aov = layer.aovs.add()
            aov.name, aov.type = name, kind
    used = {s.material for o in scene.objects for s in getattr(o, "material_slots", ()) if s.material}
    order = list(material_order) if material_order is not None else sorted(used, key=lambda m: m.name)
    for mat in used:
        tree = mat.node_tree
        for node in [n for n in tree.nodes if n.name.startswith("AOV ")]:
            tree.nodes.remove(node)
        geometry = tree.nodes.new("ShaderNodeNewGeometry")
        geometry.name = "AOV Geometry"
        for name, kind, source in AOVS:
            out = tree.nodes.new("ShaderNodeOutputAOV")
            out.name, out.aov_name = f"AOV {name}", name
            if source is None:
                out.inputs["Value"].default_value = float(order.index(mat) + 1) if mat in order else 0.0
            else:
                tree.links.new(geometry.outputs[source], out.inputs["Color" if kind == "COLOR" else "Value"])


def aov_surface(passes: dict, oracle):
    """The render's own shading points, with the material number each
    material wrote (minus one: -1 where none did)."""
    def get(name):
        return passes[next(k for k in passes if k.endswith(name))]

    hit = harness.combined(passes)[..., 3].reshape(-1) > 0.5
    position = get("ff_position")[..., :3].reshape(-1, 3).astype(float)
    back = get("ff_backfacing")[..., 0].reshape(-1) > 0.5
    normal = get("ff_normal")[..., :3].reshape(-1, 3).astype(float)
    normal = np.where(back[:, None], -normal, normal)  # undo Blender's flip: front normal
    material_index = np.rint(get("ff_material")[..., 0].reshape(-1)).astype(int) - 1
    return oracle.Surface(hit=hit, position=position, normal=normal, backfacing=back & hit,
                          material_index=material_index)


def interior_mask(hit: np.ndarray) -> np.ndarray:
    """Pixels whose 8 neighbours were hit too."""
    pad = np.pad(hit, 1, constant_values=False)
    inside = np.ones_like(hit)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            inside &= pad[dy:dy + hit.shape[0], dx:dx + hit.shape[1]]
    return inside


def compare_render(scene, path: Path, raycast: bool = True) -> dict:
    """Sync, render to ``path`` and compare.  Each pixel is shaded with the
    material that wrote it (an AOV, added in memory); materials without
    fixed-function lighting are left out."""
    import bpy
    from bl_ext.user_default.fixed_function.addon import oracle_adapter
    from bl_ext.user_default.fixed_function.core import oracle

    bpy.ops.fixed_function.sync()
    ref_scene = oracle_adapter.oracle_scene(scene)
    add_geometry_aovs(scene, ref_scene.blender_materials)
    passes, seconds = harness.render_passes(scene, path)
    image = harness.combined(passes)
    surface = aov_surface(passes, oracle)
    shaded = oracle.shade_surface(surface, ref_scene.materials, ref_scene.lights_per_material,
                                  ref_scene.scene, ref_scene.camera.matrix)
    # Every covered pixel was written by some material; one that was not
    # means a shader failed to compile (Cycles renders it black, AOVs too).
    unwritten = int((surface.hit & (surface.material_index < 0)).sum())
    aov_err = np.abs(image[..., :3].reshape(-1, 3) - shaded.colour).max(axis=-1)
    use = surface.hit & ~shaded.ambiguous
    result_rms = float(np.sqrt(np.mean(aov_err[use] ** 2))) if use.any() else 0.0
    result = {"image": image, "seconds": seconds, "finite": bool(np.isfinite(image).all()) and unwritten == 0,
              "unwritten_pixels": unwritten,
              "covered": int(surface.hit.sum()), "ambiguous": int((surface.hit & shaded.ambiguous).sum()),
              "aov_max": float(aov_err[use].max()) if use.any() else 0.0, "aov_rms": result_rms,
              "aov_max_all": float(aov_err[surface.hit].max()) if surface.hit.any() else 0.0}
    if raycast:
        ref, coverage, ambiguous = ref_scene.render()
        err = np.abs(image[..., :3] - ref).max(axis=-1)
        hit2d = surface.hit.reshape(coverage.shape)
        interior = interior_mask(hit2d) & (coverage == 1) & ~ambiguous
        silhouette = (hit2d | (coverage > 0)) & ~interior
        result.update(
            ray_interior_max=float(err[interior].max()) if interior.any() else 0.0,
            ray_silhouette_max=float(err[silhouette].max()) if silhouette.any() else 0.0,
            interior_pixels=int(interior.sum()), silhouette_pixels=int(silhouette.sum()), reference=ref)
    return result
