"""The render engine measured against its references (tests, tools and the
benchmark only: not shipped).

* PIXEL against the float64 oracle at the pixel centres (the oracle's rays
  are the raster's pixel centres: ``core.projection``);
* SMOOTH and FLAT against Mesa's own fixed-function pipeline drawing the
  same faces with the same state (``mesa_pipeline``);
* any figure against the same figure through the node path in Cycles.

Each splits the covered pixels into *interior* ones, where both images
see the same surface and the bound holds, and *edge* ones, counted apart:
silhouettes (a miss or another surface among the 8 neighbours, or the two
depths disagreeing), and for GL_FLAT a face's edge.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import compare, harness, image_texture, oracle_adapter

ENGINE = "FIXED_FUNCTION"


def render(scene, path: Path) -> tuple[np.ndarray, dict, float]:
    """Render ``scene`` with the engine: the Combined image (H, W, 4, row 0
    at the top), every pass, and the seconds."""
    scene.render.engine = ENGINE
    for layer in scene.view_layers:
        layer.use_pass_z = True
    passes, seconds = harness.render_passes(scene, path)
    return harness.combined(passes), passes, seconds


def depth_pass(passes: dict) -> np.ndarray:
    return next(v for k, v in passes.items() if k.endswith("Depth"))[..., 0]


def _neighbours_equal(values: np.ndarray, fill) -> np.ndarray:
    """Pixels whose 8 neighbours hold the same value as they do."""
    h, w = values.shape
    padded = np.pad(values, 1, constant_values=fill)
    same = np.ones(values.shape, bool)
    for dy in range(3):
        for dx in range(3):
            same &= padded[dy:dy + h, dx:dx + w] == values
    return same


def oracle_errors(scene, image: np.ndarray, passes: dict, offsets: np.ndarray | None = None) -> dict:
    """``image`` against the oracle at the pixel centres (or the mean over
    sub-pixel ``offsets`` from them, x right and y up, the engine's
    samples).  Materials without fixed-function lighting are left out,
    unless ``default_materials`` says what they draw as (see
    :func:`with_default_materials`)."""
    import oracle
    reference = oracle_adapter.oracle_scene(scene)
    return _against(reference, scene, image, passes, offsets, oracle)


def with_default_materials(scene, image: np.ndarray, passes: dict) -> dict:
    """As :func:`oracle_errors`, with every material that has no
    fixed-function lighting (and every object without a material) given
    GL's default material with its Viewport Display colour as the diffuse
    colour: what the engine promises to draw for it."""
    import oracle
    from bl_ext.user_default.fixed_function.core.lighting import MaterialParams
    reference = oracle_adapter.oracle_scene(scene)
    lights = reference.lights_per_material[0] if reference.lights_per_material else []
    for index, material in enumerate(reference.blender_materials):
        if reference.materials[index] is None:
            colour = tuple(material.diffuse_color[:3]) if material is not None else (0.8, 0.8, 0.8)
            reference.materials[index] = MaterialParams(f"default {index}", diffuse=colour)
            reference.lights_per_material[index] = lights
    return _against(reference, scene, image, passes, None, oracle)


def _against(reference, scene, image, passes, offsets, oracle) -> dict:
    camera = reference.camera
    centre = np.array([[0.5, 0.5]])
    grid = centre if offsets is None else np.stack([0.5 + offsets[:, 0], 0.5 - offsets[:, 1]], axis=1)
    surface = oracle.cast_past_discarded(oracle.without_discarded(reference.mesh, reference.materials), camera, grid,
                                         reference.materials, lambda s: texture_input(reference, s))
    shading = oracle.shade_surface(surface, reference.materials, reference.lights_per_material, reference.scene,
                                   camera.matrix, texture=texture_input(reference, surface))
    shape = (len(grid), camera.height, camera.width)
    colour = shading.colour.reshape(shape + (3,)).mean(axis=0)
    coverage = surface.hit.reshape(shape).mean(axis=0)
    ambiguous = shading.ambiguous.reshape(shape).any(axis=0)
    first = slice(0, camera.height * camera.width)
    material = np.where(surface.hit[first], surface.material_index[first], -1).reshape(shape[1:])
    to_camera = np.linalg.inv(camera.matrix)
    points = surface.position[first] @ to_camera[:3, :3].T + to_camera[:3, 3]
    oracle_depth = np.where(surface.hit[first], -points[:, 2], np.inf).reshape(shape[1:])
    hit = image[..., 3] > 0.5
    same_surface = np.abs(depth_pass(passes) - oracle_depth) <= 1e-4 * np.maximum(np.abs(oracle_depth), 1.0)
    interior = (hit & (coverage == 1) & compare.interior_mask(hit) & _neighbours_equal(material, -2)
                & same_surface & ~ambiguous)
    if offsets is not None:  # antialiased: a pixel is interior when every sample saw it covered
        interior = hit & (coverage == 1) & compare.interior_mask(coverage == 1) & ~ambiguous
    err = np.abs(image[..., :3] - colour).max(axis=-1)
    covered = hit | (coverage > 0)
    return {"max": float(err[interior].max(initial=0.0)), "interior": int(interior.sum()),
            "rms": _rms(err[interior]), "materials": _names(reference.blender_materials, material[interior]),
            "edge": int((covered & ~interior & ~ambiguous).sum()),
            "edge_max": float(err[covered & ~interior].max(initial=0.0)), "ambiguous": int((covered & ambiguous).sum()),
            "coverage_differs": int(((coverage == 1) != hit)[compare.interior_mask(coverage == 1)].sum()),
            "finite": bool(np.isfinite(image).all()), "reference": colour, "coverage": coverage}


def texture_input(reference: oracle_adapter.OracleScene, surface) -> np.ndarray | None:
    """The texture colour and alpha (N, 4) at each point of ``surface`` (the
    oracle's rays through ``reference``), as the engine samples it
    (``image_texture``: the material's image at the point's interpolated
    texture coordinates); white and opaque where a material reads none (the
    texture's default), None where no material reads one."""
    if not any(t is not None for t in reference.textures or ()):
        return None
    texture = np.ones((len(surface.hit), 4))
    weights = np.nan_to_num(surface.weights) if surface.weights is not None else None
    for index, source in enumerate(reference.textures):
        sel = surface.hit & (surface.material_index == index)
        if source is None or not sel.any():
            continue
        corners = reference.coordinates[surface.triangle[sel]]  # (n, 3, 2)
        uv = np.einsum("nc,ncd->nd", weights[sel], corners)
        image = source.image
        srgb = not image.is_float and image.colorspace_settings.name == "sRGB"
        values = image_texture.sample(image_texture.texels(image), uv, source.key.interpolation,
                                      source.key.extension, srgb, source.key.unassociate)
        if source.key.colour:
            texture[sel, :3] = values[:, :3]
        if source.key.alpha:
            texture[sel, 3] = values[:, 3]
    return texture


def clip_range(scene) -> tuple[float, float]:
    """The camera's near and far clip distances as the engine draws them
    (``engine.camera.camera_view``)."""
    data = scene.camera.data
    near, far = max(float(data.clip_start), 1e-6), float(data.clip_end)
    return near, far if far > near else near * 2.0


def check_frame(scene, image: np.ndarray, passes: dict, layer=None) -> dict:
    """``render.py --check`` with the engine: every covered pixel against
    the oracle on the faces that may show there (``fragments``: the check's
    own rasterisation of the final render's triangles by GL's rules), per
    pixel or per vertex as each material is lit.  A pixel where several
    faces may show (an edge, a crease, a snapped vertex, coincident faces)
    is compared with each and its error is the nearest one's: never a
    failure for the rasteriser's choice, never left out.  Set apart and
    counted: pixels of materials without fixed-function lighting (or that
    the engine draws untextured), pixels whose every matching face is at a
    switch of the lighting.  Coverage is the check's own too: a pixel drawn
    where no face may show, or left empty where one surely does, is
    counted (``coverage_differs``), and fails the frame.  The bound applies
    to each pixel's error beyond what its float32 positions can change
    (``excess``; ``FLOAT32_REACH``).  ``passes`` is the render's, read for
    nothing (the check takes no geometry from the renderer it verifies):
    kept so that callers hand over the render as they have it."""
    import oracle

    from . import fragments, vertex_adapter
    pixel, vertex = vertex_adapter.render_references(scene, layer)
    untextured = untextured_materials(pixel)
    notes = [f"material {name!r}: the engine draws it untextured ({why}), the node path textured: not compared"
             for name, why in untextured.items()]
    linked = _light_linked(scene, pixel)
    notes += [f"material {name!r}: light linking keeps {', '.join(map(repr, lights))} from some of its objects, "
              "which the oracle lights: not compared" for name, lights in linked.items()]
    left_out = {*untextured, *linked}
    for index, material in enumerate(pixel.blender_materials):
        if material is not None and material.name in left_out:
            pixel.materials[index] = None  # left out, as a material without fixed-function lighting
    camera = pixel.camera
    # a material whose every fragment the alpha test discards draws nothing: not a face that may show
    frags = fragments.rasterise(oracle.without_discarded(pixel.mesh, pixel.materials).triangles, camera,
                                *clip_range(scene))
    surface = fragments.surface(pixel.mesh, frags)
    texture = texture_input(pixel, surface)
    plain = np.array([m is None for m in pixel.materials] + [True], bool)[surface.material_index]
    vertex_of = None
    if vertex is not None:
        vertex_of = np.full(len(pixel.mesh.triangles), -1)
        mapped = vertex.oracle_triangle >= 0
        vertex_of[vertex.oracle_triangle[mapped]] = np.nonzero(mapped)[0]
    colour, ambiguous, no_corners = _shade(pixel, vertex, vertex_of, frags, surface, texture)
    # GL computes in float32: a position is known to a few ulps of its
    # distance from the origin (and the eye's), which near a light is
    # visible far from the origin.  Each fragment's colour may be off by
    # what moving its point (or its corners) by that much changes.
    eye = float(np.linalg.norm(np.asarray(camera.matrix, float)[:3, 3]))
    slack = np.zeros(len(colour))
    for axis in range(3):
        moved, _, _ = _shade(pixel, vertex, vertex_of, frags, surface, texture, axis, eye)
        slack += np.abs(np.nan_to_num(moved - colour, nan=0.0, posinf=0.0, neginf=0.0)).max(axis=-1)
    plain |= no_corners
    # A holdout's face hides what is behind it and shows nothing: a pixel
    # it surely covers is to be empty, and no colour is compared on it.
    holdout = np.zeros(len(colour), bool) if pixel.holdout is None else pixel.holdout[frags.triangle]
    plain &= ~holdout
    count = camera.width * camera.height
    flat = image.reshape(count, -1)
    covered = flat[:, 3] > 0.5
    err = np.abs(flat[frags.pixel, :3] - colour).max(axis=-1)
    err = np.where(np.isfinite(err), err, np.inf)
    excess = err - slack  # what is beyond the float32 geometry's reach
    usable = ~plain & ~ambiguous & ~holdout
    best = np.full(count, np.inf)
    np.minimum.at(best, frags.pixel[usable], excess[usable])

    def any_of(mask):
        return np.bincount(frags.pixel[mask], minlength=count) > 0
    candidates = np.bincount(frags.pixel[~holdout], minlength=count)
    with_plain, with_ambiguous = any_of(plain), any_of(ambiguous & ~plain)
    usable_any = any_of(usable)
    bound = compare.BOUNDS[ENGINE]
    matched = covered & usable_any & (best <= bound)
    other = covered & ~matched & with_plain
    switch = covered & ~matched & ~other & with_ambiguous
    compared = covered & usable_any & ~other & ~switch
    drawn_on_nothing = covered & (candidates == 0)
    left_empty = ~covered & any_of(frags.sure & ~holdout)
    chosen = usable & (excess == best[frags.pixel]) & compared[frags.pixel]
    raw = np.full(count, np.inf)
    np.minimum.at(raw, frags.pixel[chosen], err[chosen])  # the chosen face's own error
    room = np.zeros(count)
    np.maximum.at(room, frags.pixel[chosen], slack[chosen])
    # A pixel whose nearest surface blends shows everything along its ray:
    # compared with the oracle's composite, its coverage with it too.
    blending = np.array([m is not None and getattr(m, "blend", "OPAQUE") != "OPAQUE" for m in pixel.materials]
                        + [False], bool)[surface.material_index] & ~holdout
    blended = any_of(blending)
    if blended.any():
        note = _blended_apart(pixel)
        if note is not None:
            notes.append(f"{int(blended.sum())} pixels whose nearest surface blends, {note}: not compared")
            compared, other = compared & ~blended, other | blended
        else:
            composite_err, composite_ambiguous = composite_errors(pixel, flat, vertex, vertex_of)
            compared = (compared & ~blended) | (blended & ~composite_ambiguous)
            switch = (switch & ~blended) | (blended & composite_ambiguous)
            other &= ~blended
            raw = np.where(blended, composite_err, raw)
            best = np.where(blended, composite_err, best)
            room[blended] = 0.0
        drawn_on_nothing &= ~blended
        left_empty &= ~blended
    several = compared & (candidates > 1)
    errors = raw[compared]
    return {"max": float(errors.max(initial=0.0)), "rms": _rms(errors), "compared": int(compared.sum()),
            "blended": int((compared & blended).sum()),
            "excess": float(np.maximum(best[compared], 0.0).max(initial=0.0)),
            "float32_slack": float(room[compared].max(initial=0.0)),
            "interior": int((compared & ~several).sum()), "edge": int(several.sum()),
            "materials": _names(pixel.blender_materials, surface.material_index[chosen]),
            "other": int(other.sum()), "ambiguous": int(switch.sum()),
            "no_corners": int((covered & any_of(no_corners) & ~compared).sum()),
            "coverage_differs": int(drawn_on_nothing.sum() + left_empty.sum()),
            "drawn_on_nothing": int(drawn_on_nothing.sum()), "left_empty": int(left_empty.sum()),
            "finite": bool(np.isfinite(image).all()), "notes": notes,
            "error_image": np.where(compared, raw, 0.0).reshape(camera.height, camera.width)}


#: Where a blended pixel's composite is taken: the pixel centre and four
#: points ``fragments.MARGIN`` from it (a layer's edge may lie between:
#: the rasteriser may draw either side, as for the nearest surface).
def _composite_offsets() -> np.ndarray:
    from .fragments import MARGIN
    return np.array([[0.5, 0.5], [0.5 - MARGIN, 0.5], [0.5 + MARGIN, 0.5], [0.5, 0.5 - MARGIN],
                     [0.5, 0.5 + MARGIN]])


def composite_errors(pixel: oracle_adapter.OracleScene, flat: np.ndarray, vertex=None,
                     vertex_of: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's colour error (N,) against the oracle's composite of every
    surface along its ray back to front (``oracle.composite``, over the
    comparison's black background), the least of the points
    ``_composite_offsets`` gives, and whether every one of them is
    ambiguous (N,).  ``flat`` is the image (N, 4), row 0 at the top.  With
    the per-vertex oracle's scene ``vertex`` (and ``vertex_of``, its
    triangle of each of ``pixel``'s), a material lit per vertex is shaded
    from its corners at each layer's hits."""
    import oracle
    offsets = _composite_offsets()
    shade = None if vertex is None or vertex_of is None else _layer_shading(pixel, vertex, vertex_of)
    mesh = pixel.mesh if shade is None else _provoking_alphas(pixel, vertex, vertex_of)
    colour, _hit, ambiguous = oracle.composite(oracle.without_discarded(mesh, pixel.materials), pixel.camera,
                                               offsets, pixel.materials, pixel.lights_per_material, pixel.scene,
                                               lambda s: texture_input(pixel, s), shade=shade)
    count = len(flat)
    err = np.abs(flat[None, :, :3] - colour.reshape(len(offsets), count, 3)).max(axis=-1)
    err = np.where(np.isfinite(err) & ~ambiguous.reshape(len(offsets), count), err, np.inf)
    best = err.min(axis=0)
    return best, ~np.isfinite(best)


def _layer_shading(pixel: oracle_adapter.OracleScene, vertex, vertex_of: np.ndarray):
    """The composite's shading of one layer: per pixel, and a material lit
    per vertex from its corners (``oracle.vertex.shade_vertex``) at the
    ray's hit, with its perspective-correct weights, as GL interpolates."""
    import oracle
    from oracle import vertex as vertex_oracle

    def shade(surface, texture):
        shading = oracle.shade_surface(surface, pixel.materials, pixel.lights_per_material, pixel.scene,
                                       pixel.camera.matrix, texture=texture)
        for index, model in enumerate(vertex.shade_models):
            material = pixel.materials[index]
            sel = np.nonzero(surface.hit & (surface.material_index == index))[0]
            if model == "PIXEL" or material is None or not len(sel):
                continue
            triangle = vertex_of[surface.triangle[sel]]
            shading.ambiguous[sel[triangle < 0]] = True  # no corners of it (not a mesh)
            sel, triangle = sel[triangle >= 0], triangle[triangle >= 0]
            lit = vertex_oracle.shade_vertex(vertex.mesh, triangle, surface.weights[sel], surface.backfacing[sel],
                                             model, material, pixel.lights_per_material[index], pixel.scene,
                                             pixel.camera.matrix, texture=None if texture is None else texture[sel])
            shading.colour[sel], shading.ambiguous[sel] = lit.colour, lit.ambiguous
        return shading
    return shade


def _provoking_alphas(pixel: oracle_adapter.OracleScene, vertex, vertex_of: np.ndarray):
    """``pixel``'s mesh with glColor4's alpha on a FLAT material's triangles
    its face's last corner's (``vertex.mesh.mesh``: GL's provoking vertex),
    on each of their corners, so the alpha interpolates to it."""
    from dataclasses import replace
    if pixel.mesh.alphas is None:
        return pixel.mesh
    corners = vertex.mesh.mesh(vertex.shade_models).alphas
    if corners is None:
        return pixel.mesh
    alphas = np.array(pixel.mesh.alphas, float)
    flat = np.isin(np.asarray(pixel.mesh.material_index), [i for i, m in enumerate(vertex.shade_models) if m == "FLAT"])
    mapped = flat & (vertex_of >= 0)
    alphas[mapped] = corners[vertex_of[mapped]]
    return replace(pixel.mesh, alphas=alphas)


def _blended_apart(pixel: oracle_adapter.OracleScene) -> str | None:
    """Why a frame's blended pixels cannot be compared with the composite
    (None where they can): the composite has no holdouts."""
    if pixel.holdout is not None and pixel.holdout.any():
        return "in a frame with a holdout (the oracle's composite has none)"
    return None


#: A float32 position's error, relative to its distance from the origin
#: or the eye's, whichever is farther: four ulps (2^-24 each) of the
#: transforms and interpolation, along each axis.
FLOAT32_REACH = 2.0 ** -22


def _shade(pixel, vertex, vertex_of, frags, surface, texture, axis: int | None = None, eye: float = 0.0):
    """The oracle's colour (F, 3) and ambiguity (F,) at every fragment, per
    pixel or from the corners per vertex as its material is lit, and the
    fragments of a vertex-lit material on geometry without corners (F,).
    With ``axis``, every point and corner moved along that world axis by
    its float32 reach (``FLOAT32_REACH``)."""
    import oracle
    from dataclasses import replace
    from oracle import vertex as vertex_oracle
    camera = pixel.camera
    if axis is not None:
        shift = np.zeros(3)
        shift[axis] = 1.0
        reach = FLOAT32_REACH * np.maximum(np.linalg.norm(surface.position, axis=-1), eye)
        surface = replace(surface, position=surface.position + reach[:, None] * shift)
    shading = oracle.shade_surface(surface, pixel.materials, pixel.lights_per_material, pixel.scene, camera.matrix,
                                   texture=texture)
    colour, ambiguous = shading.colour, shading.ambiguous
    no_corners = np.zeros(len(colour), bool)
    if vertex is None:
        return colour, ambiguous, no_corners
    mesh = vertex.mesh
    if axis is not None:
        reach = FLOAT32_REACH * np.maximum(np.linalg.norm(mesh.triangles, axis=-1), eye)
        corners = mesh.triangles + reach[..., None] * shift
        last = mesh.provoking_position
        last = last + (FLOAT32_REACH * np.maximum(np.linalg.norm(last, axis=-1), eye))[:, None] * shift
        mesh = replace(mesh, triangles=corners, provoking_position=last)
    for index, model in enumerate(vertex.shade_models):
        material = pixel.materials[index]
        sel = np.nonzero(surface.material_index == index)[0]
        if model == "PIXEL" or material is None or not len(sel):
            continue
        triangle = vertex_of[frags.triangle[sel]]
        no_corners[sel[triangle < 0]] = True  # not a mesh: the per-vertex oracle has no corners of it
        sel, triangle = sel[triangle >= 0], triangle[triangle >= 0]
        lit = vertex_oracle.shade_vertex(mesh, triangle, frags.weights[sel], surface.backfacing[sel], model,
                                         material, pixel.lights_per_material[index], pixel.scene, camera.matrix,
                                         texture=None if texture is None else texture[sel])
        colour[sel], ambiguous[sel] = lit.colour, lit.ambiguous
    return colour, ambiguous, no_corners


def untextured_materials(reference: oracle_adapter.OracleScene) -> dict[str, str]:
    """The fixed-function materials whose texture the engine cannot draw
    (it draws them untextured, its report says why), by name: the node
    path textures them, so no oracle stands for the engine's image there."""
    from bl_ext.user_default.fixed_function.addon.engine import textures
    found = {}
    for index, material in enumerate(reference.blender_materials):
        if material is None or reference.materials[index] is None or material.fixed_function.texture_mode == "NONE":
            continue
        _source, why = textures.texture_source(material)
        if why is not None:
            found[material.name] = why
    return found


def _light_linked(scene, reference: oracle_adapter.OracleScene) -> dict[str, list[str]]:
    """The fixed-function materials on objects some light does not light
    by light linking (which the engine follows and the oracle does not):
    every one where a light's receiver collection includes objects (it
    lights only those), else those on the objects it excludes; by name,
    with the lights."""
    lights = [o for o in scene.objects if o.type == "LIGHT" and getattr(o, "light_linking", None) is not None
              and o.light_linking.receiver_collection is not None]
    found: dict[str, list[str]] = {}
    for light in lights:
        collection = light.light_linking.receiver_collection
        states = [e.light_linking.link_state for e in (*collection.collection_objects, *collection.collection_children)]
        if not states:
            continue
        if "INCLUDE" in states:
            users = [m for m in reference.blender_materials if m is not None]
        else:
            users = [slot.material for obj in collection.all_objects for slot in obj.material_slots
                     if slot.material is not None]
        for material in users:
            if material.name not in found or light.name not in found[material.name]:
                found.setdefault(material.name, []).append(light.name)
    return {name: sorted(names) for name, names in found.items()}


def _rms(errors: np.ndarray) -> float | None:
    """The RMS of the compared pixels' errors, None where none was compared."""
    return float(np.sqrt(np.mean(np.square(errors)))) if errors.size else None


def _names(materials: list, indices: np.ndarray) -> list[str]:
    """The names of the materials whose pixels were compared."""
    return sorted({materials[i].name for i in np.unique(indices) if i >= 0 and materials[i] is not None})


def mesa_errors(scene, image: np.ndarray, context) -> dict:
    """``image`` (SMOOTH or FLAT materials) against Mesa's fixed-function
    pipeline, on :func:`mesa_reference`'s interior pixels that the image
    covers too."""
    reference = mesa_reference(scene, context)
    mesa, hit, switching = reference["mesa"], reference["hit"], reference["switching"]
    interior = reference["interior"] & (image[..., 3] > 0.5)
    err = np.abs(image[..., :3] - mesa[..., :3]).max(axis=-1)
    return {"max": float(err[interior].max(initial=0.0)), "interior": int(interior.sum()),
            "edge": int((hit & ~interior & ~switching).sum()), "switching": int((hit & switching).sum()),
            "edge_max": float(err[hit & ~interior].max(initial=0.0)),
            "coverage_differs": int((hit != (image[..., 3] > 0.5)).sum()), "mesa_seconds": reference["seconds"],
            "mesa": mesa}


def mesa_reference(scene, context) -> dict:
    """Mesa's fixed-function pipeline drawing ``scene`` (``mesa``, H x W x
    4), the pixels it covers (``hit``), and its *interior* pixels: those
    whose 8 neighbours Mesa drew with the same face (GL_FLAT) or object
    (GL_SMOOTH); a pixel of a primitive with a vertex on a switch (n.l = 0,
    a spot's cone: Mesa leaves the exact cone edge dark) is counted apart
    (``switching``).  In a blended frame a pixel is interior where every
    layer (``mesa_pipeline.layers``: the opaque surfaces, each blended
    object) has that around it too."""
    from . import mesa_pipeline, vertex_adapter
    reference = mesa_pipeline.mesa_scene(scene)
    mesa, ids, primitives, seconds = mesa_pipeline.render(context, reference)
    vertex = vertex_adapter.vertex_scene(scene)
    near = [vertex.corner_reference(c).ambiguous for c in vertex.corners]  # by object, corner by corner
    first_corner, counts = [], {}
    for face in reference.faces:  # faces are in corner order, object by object
        first_corner.append(counts.get(face.obj, 0))
        counts[face.obj] = first_corner[-1] + len(face.positions)
    owner, switching = [], []
    for number, (index, triangle) in enumerate(primitives):
        face = reference.faces[index]
        corners = near[face.obj][first_corner[index]:first_corner[index] + len(face.positions)]
        owner.append(number if triangle is None else -3 - face.obj)  # a GL_FLAT face, or the object
        switching.append(bool(corners.any() if triangle is None else corners[face.triangles[triangle]].any()))
    owner_of, switching_of = np.array(owner + [-1]), np.array(switching + [False])
    region = owner_of[ids]  # a face for GL_FLAT, the object for GL_SMOOTH
    hit = ids >= 0  # a blend leaves Mesa's alpha as its factors make it
    interior = hit & _neighbours_equal(region, -2) & ~switching_of[ids]
    if any(mesa_pipeline.blends(m) for m in reference.materials):  # no edge of any surface behind either
        for layer in mesa_pipeline.layers(context, reference):
            interior &= _neighbours_equal(owner_of[layer], -2) & ~switching_of[layer]
    return {"mesa": mesa, "hit": hit, "interior": interior, "switching": hit & switching_of[ids],
            "seconds": seconds}


#: Cycles' one sample lies within half its box filter (0.01 pixel) of the
#: pixel centre: within this of it.
CYCLES_OFFSET = 0.005 * np.sqrt(2.0)
#: GL_FLAT faces are one colour each: a neighbour further apart is another face.
FLAT_JUMP = 2e-5


def cycles_errors(scene, workdir: Path, jump: float | None = None) -> dict:
    """The engine's image against the node path's in Cycles (synced), both
    with the comparison settings.  Cycles samples within 0.005 pixel of the
    centre, so a pixel's bound is 1e-4 plus the culling threshold plus how
    much the colour changes over that box (its largest difference to a
    neighbour times the box's half diagonal, and a little more).  Edge
    pixels: a miss or another object among the 8 neighbours (Cycles'
    object index); a switch of the lighting (n.l = 0, a spot's cone) within
    the box (the oracle's surface at the centres says where); with GL_FLAT
    materials a neighbour apart (a face's edge), and any neighbour more than
    ``jump`` apart (a texel's edge, for Closest interpolation)."""
    import bpy
    from bl_ext.user_default.fixed_function.addon import compat, scene_state
    objects = [o for o in scene.objects if o.type not in ("LIGHT", "CAMERA")]
    for number, obj in enumerate(objects):
        obj.pass_index = number + 1
    for layer in scene.view_layers:
        layer.use_pass_object_index = True
    engine = scene.render.engine
    bpy.ops.fixed_function.sync()
    cycles_passes, cycles_seconds = harness.render_passes(scene, workdir / "cycles.exr")
    image, passes, seconds = render(scene, workdir / "engine.exr")
    scene.render.engine = engine
    cycles = harness.combined(cycles_passes)
    index = next(v for k, v in cycles_passes.items() if k.endswith(compat.OBJECT_INDEX_PASS))[..., 0]
    hit = (cycles[..., 3] > 0.5) & (image[..., 3] > 0.5)
    gradient = _neighbour_difference(image[..., :3])
    jumps = np.maximum(gradient, _neighbour_difference(cycles[..., :3]))
    interior = hit & compare.interior_mask(cycles[..., 3] > 0.5) & compare.interior_mask(image[..., 3] > 0.5) \
        & _neighbours_equal(np.rint(index), -1) & ~_switching(scene)
    if any(m.fixed_function.enabled and m.fixed_function.shade_model == "FLAT" for m in bpy.data.materials):
        jump = FLAT_JUMP if jump is None else min(jump, FLAT_JUMP)
    if jump is not None:
        interior &= jumps <= jump
    err = np.abs(image[..., :3] - cycles[..., :3]).max(axis=-1)
    bound = 1e-4 + scene_state.cull_threshold(scene) + (CYCLES_OFFSET + 5e-4) * gradient
    return {"max": float(err[interior].max(initial=0.0)), "over_bound": int((interior & (err > bound)).sum()),
            "interior": int(interior.sum()), "edge": int((hit & ~interior).sum()),
            "excess": float((err - bound)[interior].max(initial=-1.0)),
            "coverage_differs": int(((cycles[..., 3] > 0.5) != (image[..., 3] > 0.5)).sum()),
            "cycles_seconds": cycles_seconds, "seconds": seconds, "image": image, "cycles": cycles}


def _switching(scene) -> np.ndarray:
    """Pixels whose n.l or spot cosine (for some light, at the oracle's
    point under the pixel centre) is within the change over Cycles' sample
    box (its difference to the neighbours' times the box's reach) of its
    switch: 0, or the cone's cutoff."""
    import oracle
    reference = oracle_adapter.oracle_scene(scene)
    camera = reference.camera
    surface = oracle.cast_camera_rays(reference.mesh, camera, np.array([[0.5, 0.5]]))
    shape = (camera.height, camera.width)
    near = np.zeros(shape, bool)
    lights = {light.name: light for group in reference.lights_per_material for light in group}
    for light in lights.values():
        position, axis = oracle.light_frame(light, camera.matrix)
        to_light = position - surface.position if light.positional else np.broadcast_to(axis, surface.position.shape)
        l = oracle.normalize(to_light)
        values = [(np.sum(surface.normal * l, axis=-1), 0.0)]
        if light.kind == "SPOT":
            values.append((np.sum(l * axis, axis=-1), light.spot_cos_cutoff))
        for value, switch in values:
            field = np.where(surface.hit, value, np.nan).reshape(shape)
            change = np.nan_to_num(_neighbour_difference(field[..., None]), nan=np.inf)
            near |= np.abs(field - switch) <= (CYCLES_OFFSET + 5e-4) * change + oracle.DECISION_MARGIN
    return near


def _neighbour_difference(image: np.ndarray) -> np.ndarray:
    """Each pixel's largest channel difference to its 8 neighbours."""
    h, w = image.shape[:2]
    padded = np.pad(image, ((1, 1), (1, 1), (0, 0)), mode="edge")
    largest = np.zeros((h, w))
    for dy in range(3):
        for dx in range(3):
            largest = np.maximum(largest, np.abs(padded[dy:dy + h, dx:dx + w] - image).max(axis=-1))
    return largest
