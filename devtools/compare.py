"""Render a scene through the add-on and measure it against the oracle.

Two measures: *AOV* shades, in float64, exactly the points the render
shaded (its own position, normal and backfacing AOVs), so it isolates the
lighting trees; *ray-cast* lets the oracle find the points itself, which
adds sub-pixel sampling and tessellation effects, reported separately for
interior and silhouette pixels.

The AOV measure says what is the renderer and what the measurement: the
film stores the points to its own precision (EEVEE's is half float), so a
pixel whose n.l or spot cosine that precision cannot place on one side of
its switch is counted in a *band*, apart from the interior (the renderer)
and the silhouettes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import harness

AOVS = (("ff_position", "COLOR", "Position"), ("ff_normal", "COLOR", "Normal"),
        ("ff_backfacing", "COLOR", "Backfacing"), ("ff_material", "COLOR", None))

#: Low-order digits of the position and normal, ``fract(v * scale)``, written
#: beside them: a half-float film keeps 11 significant bits of a value, so a
#: position of magnitude 3 is known only to 3e-3, which near a spot cone's edge
#: or n.l = 0 decides the wrong side.  The fraction, itself stored to 11 bits,
#: gives the digits below; the coarse value picks the integer part, which is
#: safe while |v| * 2^-10 < 1 / (2 scale): |position| < 32, any unit normal.
FINE = {"ff_position": ("ff_position_fine", "Position", 16.0),
        "ff_normal": ("ff_normal_fine", "Normal", 64.0)}

HALF_EPS = 2.0 ** -10     # half float: 10 stored mantissa bits; within one ulp whether it rounds or truncates
FLOAT_EPS = 2.0 ** -23    # float32 film (Cycles)
TINY = 2.0 ** -24         # half float's subnormal spacing: the absolute floor of either
BAND_LIMIT = 0.05         # more of the covered pixels than this in the band: the measurement is too coarse
#: The bound a render must stay within at its own shading points, by engine:
#: Cycles' film is float32; EEVEE's keeps 11 significant bits (and llvmpipe
#: truncates to them), so its colour alone carries up to 1e-3 at 1.0, and
#: 2e-3 is twice what the film costs.  The main job and render.py --check
#: both hold renders to these; the Fixed Function engine draws in float32 as
#: Cycles shades.
BOUNDS = {"CYCLES": 1e-4, "EEVEE": 2e-3, "FIXED_FUNCTION": 1e-4}
#: A pixel's material number when several surfaces wrote the AOVs (the ray
#: passed through one) or the number is no material's.
SEVERAL = -2


#: The current colour (glColor) and the texture each pixel's material read,
#: for the oracle to take as inputs: from the generated tree's current-colour
#: node and from whatever feeds its Texture node.
INPUT_AOVS = ("ff_colour", "ff_texture", "ff_texture_alpha")


def _input_aovs(tree) -> None:
    slots = {n.get("_ff_slot"): n for n in tree.nodes
             if n.get("_ff_tag") == "generated" and isinstance(n.get("_ff_slot"), str)}
    sources = {}
    if "Colour" in slots:
        sources["ff_colour"] = slots["Colour"].outputs[0]
    texture = slots.get("Texture")
    if texture is not None:
        for aov, name in (("ff_texture", "Texture Color"), ("ff_texture_alpha", "Texture Alpha")):
            socket = texture.inputs.get(name)
            if socket is None:
                continue
            links = [link for link in socket.links if not link.is_muted]
            sources[aov] = links[0].from_socket if links else socket.default_value
        alpha = sources.get("ff_texture_alpha")
        if hasattr(alpha, "is_output"):  # through a float input, so Blender converts it as the texture's input does
            as_float = tree.nodes.new("ShaderNodeMath")
            as_float.name, as_float.operation = "AOV ff_texture_alpha float", "ADD"
            tree.links.new(alpha, as_float.inputs[0])
            as_float.inputs[1].default_value = 0.0
            sources["ff_texture_alpha"] = as_float.outputs[0]
    for aov in INPUT_AOVS:
        if aov not in sources:
            continue
        out = tree.nodes.new("ShaderNodeOutputAOV")
        out.name, out.aov_name = f"AOV {aov}", aov
        value = sources[aov]
        if hasattr(value, "is_output"):
            tree.links.new(value, out.inputs["Color"])
        else:
            out.inputs["Color"].default_value = tuple(value)[:4] if hasattr(value, "__len__") else (value,) * 3 + (1.0,)


def add_geometry_aovs(scene, material_order=None) -> None:
    """Write each pixel's shading position, Blender normal, backfacing flag
    and material number (its index in ``material_order`` + 1, for the
    oracle) as AOVs from every material of the scene, and the position's and
    normal's low-order digits (``FINE``) for a half-float film.  AOVs work in
    Cycles and EEVEE alike."""
    wanted = list(AOVS) + [(fine, "COLOR", None) for fine, _source, _scale in FINE.values()]
    wanted += [(name, "COLOR", None) for name in INPUT_AOVS]
    for layer in scene.view_layers:
        for name, kind, _source in wanted:
            if name not in layer.aovs:
                aov = layer.aovs.add()
                aov.name, aov.type = name, kind
    used = {s.material for o in scene.objects for s in getattr(o, "material_slots", ()) if s.material}
    used |= {m for m in material_order or () if m is not None}  # also those only evaluation assigns (Geometry Nodes)
    order = list(material_order) if material_order is not None else sorted(used, key=lambda m: m.name)
    for mat in used:
        tree = mat.node_tree
        if tree is None:  # renders Blender's default surface, which writes no AOV
            continue
        for node in [n for n in tree.nodes if n.name.startswith("AOV ")]:
            tree.nodes.remove(node)
        _black_stays_opaque(tree)
        geometry = tree.nodes.new("ShaderNodeNewGeometry")
        geometry.name = "AOV Geometry"
        for name, kind, source in AOVS:
            out = tree.nodes.new("ShaderNodeOutputAOV")
            out.name, out.aov_name = f"AOV {name}", name
            if source is None:
                number = float(order.index(mat) + 1) if mat in order else 0.0
                out.inputs["Color"].default_value = (number, number, number, 1.0)
            else:
                tree.links.new(geometry.outputs[source], out.inputs["Color" if kind == "COLOR" else "Value"])
        for fine, source, scale in FINE.values():
            scaled = tree.nodes.new("ShaderNodeVectorMath")
            scaled.name, scaled.operation = f"AOV {fine} scale", "SCALE"
            scaled.inputs["Scale"].default_value = scale  # a power of two: exact
            tree.links.new(geometry.outputs[source], scaled.inputs[0])
            fraction = tree.nodes.new("ShaderNodeVectorMath")
            fraction.name, fraction.operation = f"AOV {fine} fraction", "FRACTION"
            tree.links.new(scaled.outputs["Vector"], fraction.inputs[0])
            out = tree.nodes.new("ShaderNodeOutputAOV")
            out.name, out.aov_name = f"AOV {fine}", fine
            tree.links.new(fraction.outputs["Vector"], out.inputs["Color"])
        _input_aovs(tree)


def _black_stays_opaque(tree) -> None:
    """A generated Emission of constant black is folded away by Cycles; with
    AOV outputs left in the shader and no closure, Cycles then lets camera
    rays pass through the surface (it renders opaque black without them).
    Its colour is fed a zero Cycles cannot fold (1 - Is Camera Ray, exactly
    0 for the camera rays that shade it), so the comparison renders what
    the render does."""
    for node in tree.nodes:
        colour = node.inputs.get("Color") if node.bl_idname == "ShaderNodeEmission" else None
        if (colour is None or node.get("_ff_tag") != "generated" or colour.is_linked
                or any(colour.default_value[:3])):
            continue
        ray = tree.nodes.new("ShaderNodeLightPath")
        ray.name = "AOV black light path"
        zero = tree.nodes.new("ShaderNodeMath")
        zero.name, zero.operation = "AOV black zero", "SUBTRACT"
        zero.inputs[0].default_value = 1.0
        tree.links.new(ray.outputs["Is Camera Ray"], zero.inputs[1])
        tree.links.new(zero.outputs[0], colour)


def pass_named(passes: dict, name: str):
    return next((passes[k] for k in passes if k.endswith("." + name) or k == name), None)


def film_epsilon(passes: dict) -> float:
    """Relative precision of the film, read from the film itself: if every
    value of the colour and position passes is a half float (EEVEE's film),
    one half-float ulp; else one float32 ulp (Cycles).  A float32 film that
    happens to hold only half floats gets the wider band, never a narrower one."""
    values = [harness.combined(passes)[..., :3], pass_named(passes, "ff_position")[..., :3]]
    with np.errstate(over="ignore"):  # beyond half's range: not a half float
        half = all(np.array_equal(v, v.astype(np.float16).astype(np.float32)) for v in values)
    return HALF_EPS if half else FLOAT_EPS


def _vector(passes: dict, name: str, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """A vector AOV (N, 3) and a bound on each component's error (N, 3):
    the film's own, or, where the ``FINE`` digits are there and the coarse
    value pins their integer part, the digits' own (``scale`` times smaller)."""
    coarse = pass_named(passes, name)[..., :3].reshape(-1, 3).astype(float)
    error = np.abs(coarse) * eps + TINY
    fine_name, _source, scale = FINE.get(name, (None, None, None))
    fine_pass = pass_named(passes, fine_name) if fine_name else None
    if fine_pass is None or eps <= FLOAT_EPS:  # a float32 film has the digits already
        return coarse, error
    fine = fine_pass[..., :3].reshape(-1, 3).astype(float)
    # The film's rounding of the fraction, and the shader's own (float32) in
    # taking it: x - floor(x) is inexact for small negative x.
    fine_error = (np.abs(fine) * eps + FLOAT_EPS + TINY) / scale
    # The integer part of v * scale: the coarse value must be within half a
    # step of the truth, with the fine digits' error on top.
    usable = (error + fine_error) * scale < 0.5
    whole = np.rint(coarse * scale - fine)
    refined = (whole + fine) / scale
    better = usable & (fine_error < error)
    return np.where(better, refined, coarse), np.where(better, fine_error, error)


def material_numbers(passes: dict, count: int | None = None) -> np.ndarray:
    """Each pixel's material, its index in the comparison's order (N,): -1
    where no material wrote the AOV, ``SEVERAL`` where more than one surface
    did (the AOV's alpha counts the writers: a ray passed through one) or the
    number is none of the ``count`` materials'."""
    aov = pass_named(passes, "ff_material").reshape(-1, 4)
    value = np.nan_to_num(aov[:, 0], nan=-1.0, posinf=-1.0, neginf=-1.0)
    number = np.rint(value).astype(np.int64) - 1
    several = (aov[:, 3] > 1.5) | (number < -1) | ((number >= count) if count is not None else False)
    return np.where(several, SEVERAL, number)


def aov_surface(passes: dict, oracle, count: int | None = None):
    """The render's own shading points, with the material number each
    material wrote (``material_numbers``: of ``count`` materials)."""
    return aov_measurement(passes, oracle, count)[0]


def aov_measurement(passes: dict, oracle, count: int | None = None):
    """The render's own shading points (as ``aov_surface``), and bounds on
    the error the film put into each point's position and unit normal
    (vector lengths, (N,)), from the film's precision."""
    eps = film_epsilon(passes)
    hit = harness.combined(passes)[..., 3].reshape(-1) > 0.5
    position, dp = _vector(passes, "ff_position", eps)
    back = pass_named(passes, "ff_backfacing")[..., 0].reshape(-1) > 0.5
    normal, dn = _vector(passes, "ff_normal", eps)
    normal = np.where(back[:, None], -normal, normal)  # undo Blender's flip: front normal
    material_index = material_numbers(passes, count)
    surface = oracle.Surface(hit=hit, position=position, normal=normal, backfacing=back & hit,
                             material_index=material_index)
    # Normalising a unit vector with error e keeps e's part across it: the
    # direction moves by at most |e| (to first order; DECISION_MARGIN covers the rest).
    return surface, np.linalg.norm(dp, axis=-1), np.linalg.norm(dn, axis=-1)


def aov_inputs(passes: dict) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's current colour (N, 3) and texture colour and alpha
    (N, 4), as its material read them (zero where it read none)."""
    colour = pass_named(passes, "ff_colour")[..., :3].reshape(-1, 3).astype(float)
    texture = np.concatenate([pass_named(passes, "ff_texture")[..., :3].reshape(-1, 3),
                              pass_named(passes, "ff_texture_alpha")[..., :1].reshape(-1, 1)], axis=1).astype(float)
    return colour, texture


def switching_band(surface, dp: np.ndarray, dn: np.ndarray, materials, lights_per_material,
                   camera_matrix, oracle) -> np.ndarray:
    """Pixels the film cannot place on one side of a switching surface:
    n.l = 0 or a spot's cone, within what the position and normal errors
    (``dp``, ``dn``) can change them by (a light at distance d turns by at
    most dp / d) plus the oracle's own ``DECISION_MARGIN``."""
    band = np.zeros(len(surface.hit), bool)
    n = surface.normal / np.maximum(np.linalg.norm(surface.normal, axis=-1, keepdims=True), 1e-300)
    for index, material in enumerate(materials):
        sel = np.nonzero(surface.hit & (surface.material_index == index))[0]
        if material is None or not len(sel):
            continue
        p = surface.position[sel]
        for light in lights_per_material[index]:
            lpos, axis = oracle.light_frame(light, camera_matrix)
            if light.positional:
                to_light = lpos - p
                dist = np.linalg.norm(to_light, axis=-1)
                l = to_light / np.maximum(dist, 1e-300)[:, None]
                turn = dp[sel] / np.maximum(dist, 1e-300)
            else:
                l, turn = np.broadcast_to(axis, p.shape), 0.0
            ndl = np.sum(n[sel] * l, axis=-1)
            near = np.abs(ndl) < oracle.DECISION_MARGIN + dn[sel] + turn
            if light.kind == "SPOT":
                cos_angle = np.sum(l * axis, axis=-1)
                near |= np.abs(cos_angle - light.spot_cos_cutoff) < oracle.DECISION_MARGIN + turn
            band[sel[near]] = True
    return band


def interior_mask(hit: np.ndarray) -> np.ndarray:
    """Pixels whose 8 neighbours were hit too."""
    pad = np.pad(hit, 1, constant_values=False)
    inside = np.ones_like(hit)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            inside &= pad[dy:dy + hit.shape[0], dx:dx + hit.shape[1]]
    return inside


def silhouette_mask(hit: np.ndarray, material_index: np.ndarray) -> np.ndarray:
    """Covered pixels (2D) touching, among their 8 neighbours, a miss or
    another material: where a filter or a sample off the pixel centre would
    mix two surfaces."""
    h, w = hit.shape
    pad_hit = np.pad(hit, 1, constant_values=False)
    pad_mat = np.pad(material_index, 1, constant_values=-2)
    edge = np.zeros_like(hit)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            edge |= ~pad_hit[dy:dy + h, dx:dx + w] | (pad_mat[dy:dy + h, dx:dx + w] != material_index)
    return hit & edge


def _max(values: np.ndarray, mask: np.ndarray) -> float:
    return float(values[mask].max()) if mask.any() else 0.0


def aov_errors(image: np.ndarray, passes: dict, ref_scene, oracle, apart: np.ndarray | None = None,
               composited: np.ndarray | None = None) -> dict:
    """Error at the render's own shading points, split into what is the
    renderer and what is the measurement:

    * ``aov_interior_max``: unambiguous pixels away from silhouettes, the
      renderer's own error (plus the film's rounding of the colour);
    * ``aov_band_*``: pixels whose n.l or spot cosine the film's precision
      cannot place on one side of the switch (measurement; fraction of the
      covered pixels in ``aov_band_fraction``);
    * ``aov_silhouette_*``: unambiguous pixels touching a miss or another
      material, reported apart;
    * ``aov_max``: every unambiguous pixel (interior and silhouette).

    ``apart`` (N,) marks pixels left out and counted (``apart_pixels``): the
    check's, whose shading point lies on none of its own faces;
    ``composited`` (N,) pixels the caller compares otherwise (blended ones,
    with the oracle's composite), left out here and not counted."""
    surface, dp, dn = aov_measurement(passes, oracle, len(ref_scene.materials))
    colour, texture = aov_inputs(passes)
    shaded = oracle.shade_surface(surface, ref_scene.materials, ref_scene.lights_per_material,
                                  ref_scene.scene, ref_scene.camera.matrix, colour=colour, texture=texture)
    # Every covered pixel was written by some material; one that was not
    # means a shader failed to compile (Cycles renders it black, AOVs too).
    index = surface.material_index
    unwritten = int((surface.hit & (index == -1)).sum())
    several = surface.hit & (index == SEVERAL)
    if composited is not None:
        several &= ~composited
    # Pixels of materials without fixed-function lighting are left out (the
    # oracle marks them ambiguous), and so are those several surfaces wrote.
    ours = np.array([m is not None for m in ref_scene.materials] + [False], bool)
    lit = surface.hit & (index >= 0) & ours[np.where(index >= 0, index, len(ours) - 1)]
    if composited is not None:
        lit &= ~composited
    apart_pixels = int((lit & apart).sum()) if apart is not None else 0
    if apart is not None:
        lit &= ~apart
    band = lit & (shaded.ambiguous | switching_band(surface, dp, dn, ref_scene.materials,
                                                    ref_scene.lights_per_material, ref_scene.camera.matrix,
                                                    oracle))
    err = np.abs(image[..., :3].reshape(-1, 3) - shaded.colour).max(axis=-1)
    use = lit & ~band
    edge = silhouette_mask(surface.hit.reshape(image.shape[:2]),
                           surface.material_index.reshape(image.shape[:2])).reshape(-1)
    covered = int(surface.hit.sum())
    return {"unwritten_pixels": unwritten, "covered": covered, "several_pixels": int(several.sum()),
            "apart_pixels": apart_pixels, "error_image": np.where(use, err, 0.0),
            "compared_pixels": int(use.sum()), "compared_materials": sorted(set(index[use].tolist())),
            "ambiguous": int((surface.hit & (shaded.ambiguous | band)).sum()),
            "aov_max": _max(err, use), "aov_rms": float(np.sqrt(np.mean(err[use] ** 2))) if use.any() else 0.0,
            "aov_max_all": _max(err, surface.hit),
            "aov_interior_max": _max(err, use & ~edge), "aov_interior_pixels": int((use & ~edge).sum()),
            "aov_silhouette_max": _max(err, use & edge), "aov_silhouette_pixels": int((use & edge).sum()),
            "aov_band_max": _max(err, band), "aov_band_pixels": int(band.sum()),
            "aov_band_fraction": float(band.sum()) / max(covered, 1),
            "film_bits": int(round(-np.log2(film_epsilon(passes)))) + 1,
            "position_error_max": _max(dp, lit), "normal_error_max": _max(dn, lit)}


def _renders_osl(scene) -> bool:
    from bl_ext.user_default.fixed_function.nodes import osl
    return osl.shading_with_osl(scene)


def render_with_points(scene, path: Path, layer_name: str | None = None) -> tuple[dict, np.ndarray, float]:
    """Render: the passes with the shading points (AOVs), the colour and
    the seconds (of view layer ``layer_name`` only, when given).  Cycles writes
    no AOVs under OSL, so an OSL render's colour comes with the shading
    points of an SVM render of the same frame, synced for SVM after the OSL
    render (and back after it).  Rays at pixel centres do not depend on the
    shading system, and that is checked: the OSL render's Position pass
    must agree exactly with the SVM render's position AOV on every pixel it
    wrote."""
    import bpy
    if not _renders_osl(scene):
        passes, seconds = harness.render_passes(scene, path)
        passes = harness.layer_passes(passes, layer_name)
        return passes, harness.combined(passes), seconds
    layers = list(scene.view_layers)
    saved = [layer.use_pass_position for layer in layers]
    for layer in layers:
        layer.use_pass_position = True
    try:
        osl_passes, seconds = harness.render_passes(scene, path)
    finally:
        for layer, value in zip(layers, saved):
            layer.use_pass_position = value
    scene.cycles.shading_system = False
    try:
        bpy.ops.fixed_function.sync()
        passes, _ = harness.render_passes(scene, path.with_name(path.stem + "_points.exr"))
    finally:
        scene.cycles.shading_system = True
        bpy.ops.fixed_function.sync()
    osl_passes, passes = harness.layer_passes(osl_passes, layer_name), harness.layer_passes(passes, layer_name)
    # Where the tree's colour is constant black, SVM gives the surface no
    # closure: Cycles leaves its Position pass zero and lets the ray pass on
    # (alpha 0, the AOVs summed over both hits).  There the OSL colour must
    # be black; everywhere else the points must agree exactly.
    image, svm_alpha = harness.combined(osl_passes), harness.combined(passes)[..., 3]
    points, osl_points = pass_named(passes, "ff_position")[..., :3], pass_named(osl_passes, "Position")
    if osl_points is None:
        raise AssertionError("the OSL render has no Position pass")
    written = (image[..., 3] > 0.5) & (svm_alpha > 0.5) & (osl_points[..., :3] != 0.0).any(axis=-1)
    if not np.array_equal(points[written], osl_points[..., :3][written]):
        raise AssertionError("the OSL and SVM renders shaded different points: the AOVs cannot stand in")
    if np.abs(image[(image[..., 3] > 0.5) & (svm_alpha <= 0.5)][:, :3]).max(initial=0.0) > 0.0:
        raise AssertionError("the OSL render lit pixels the SVM render left without a closure")
    return passes, harness.combined(osl_passes), seconds


def compare_render(scene, path: Path, raycast: bool = True) -> dict:
    """Sync, render to ``path`` and compare.  Each pixel is shaded with the
    material that wrote it (an AOV, added in memory); materials without
    fixed-function lighting are left out."""
    import bpy
    from devtools import oracle_adapter
    import oracle

    bpy.ops.fixed_function.sync()
    ref_scene = oracle_adapter.oracle_scene(scene)
    add_geometry_aovs(scene, ref_scene.blender_materials)
    passes, image, seconds = render_with_points(scene, path)
    errors = aov_errors(image, passes, ref_scene, oracle)
    result = {"image": image, "seconds": seconds,
              "finite": bool(np.isfinite(image).all()) and errors["unwritten_pixels"] == 0, **errors}
    if raycast:
        ref, coverage, ambiguous = ref_scene.render()
        err = np.abs(image[..., :3] - ref).max(axis=-1)
        hit2d = image[..., 3] > 0.5
        interior = interior_mask(hit2d) & (coverage == 1) & ~ambiguous
        silhouette = (hit2d | (coverage > 0)) & ~interior
        result.update(
            ray_interior_max=float(err[interior].max()) if interior.any() else 0.0,
            ray_silhouette_max=float(err[silhouette].max()) if silhouette.any() else 0.0,
            interior_pixels=int(interior.sum()), silhouette_pixels=int(silhouette.sum()), reference=ref)
    return result
