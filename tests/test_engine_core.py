"""The render engine's bpy-free parts (``core/``, no Blender): the program
cache key, the uniform layout, the lights' frames, the vertex streams, the
projection of a render region, the sample pattern and the lens.  The
projection against Blender's own camera matrix needs Blender: it is in
``test_engine_settings.py``."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from core import lighting, plan, projection, raster, streams, uniforms


def _lights(count, kind="SPOT", prefix="L", space="WORLD"):
    rng = np.random.default_rng(count)
    return [lighting.LightParams(f"{prefix}{i:03d}", kind=kind, space=space, ambient=(0.1, 0.1, 0.1),
                                 quadratic_attenuation=0.1, spot_cutoff=0.6, spot_exponent=4.0,
                                 matrix=tuple(map(tuple, _matrix(rng)))) for i in range(count)]


def _matrix(rng):
    m = np.eye(4)
    q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
    m[:3, :3], m[:3, 3] = q, rng.uniform(-3, 3, 3)
    return m


def _material(**kw):
    return lighting.MaterialParams("M", specular=(0.5, 0.5, 0.5), shininess=20.0, **kw)


def test_programs_are_cached_by_structure_not_by_light():
    """Two materials whose lights differ only in name, place and space
    share one program (Mesa's cache by state key); a term switched on is
    another program."""
    scene = lighting.SceneParams()
    a = lighting.material_key(_material(color_material="DIFFUSE", color_attribute="Col"), _lights(3), scene)
    b = lighting.material_key(_material(color_material="DIFFUSE", color_attribute="Paint"),
                              _lights(3, prefix="Other", space="CAMERA"), scene)
    assert a != b
    assert plan.structural_key(a) == plan.structural_key(b)
    assert raster.DrawKey.of(a, "SMOOTH") == raster.DrawKey.of(b, "SMOOTH")
    assert plan.material_program(a).program == plan.material_program(plan.structural_key(a)).program
    assert raster.program_source(raster.DrawKey.of(a, "PIXEL")).fragment == \
        raster.program_source(raster.DrawKey.of(b, "PIXEL")).fragment
    brighter = lighting.material_key(_material(color_material="DIFFUSE", emission=(0.1, 0.0, 0.0)), _lights(3), scene)
    assert raster.DrawKey.of(brighter, "SMOOTH") == raster.DrawKey.of(a, "SMOOTH")  # a number, not a term
    matte = lighting.material_key(_material(color_material="DIFFUSE", model="LAMBERT"), _lights(3), scene)
    assert raster.DrawKey.of(matte, "SMOOTH") != raster.DrawKey.of(a, "SMOOTH")  # no specular term


def _read(layout, data, name):
    """What the GLSL expression of ``name`` reads from the packed block."""
    match = re.fullmatch(r"b\[(\d+)\]\.([xyzw]+)", layout.expression(name, "b"))
    row, lanes = int(match[1]), match[2]
    return data[row, ["xyzw".index(c) for c in lanes]]


@pytest.mark.parametrize("shading", ["PIXEL", "SMOOTH", "FLAT"])
def test_every_number_has_its_own_place_in_the_block(shading):
    scene = lighting.SceneParams(two_sided=True, separate_specular=True, local_viewer=True)
    material = _material(color_material="AMBIENT_AND_DIFFUSE", texture_mode="MODULATE", emission=(0.1, 0.2, 0.3))
    lights = _lights(5) + _lights(3, "POINT", "P") + _lights(2, "DIRECTIONAL", "D")
    key = lighting.material_key(material, lights, scene)
    source = raster.program_source(raster.DrawKey.of(key, shading, separate=True))
    inputs = {item.name: item for stage in source.stages for item in stage.program.inputs
              if item.role in ("number", "frame")}
    rng = np.random.default_rng(0)
    values = {name: float(rng.uniform(1, 2)) if item.type == "float" else tuple(rng.uniform(1, 2, 3))
              for name, item in inputs.items()}
    data = source.layout.pack(values)
    lanes = [(row, lane + k) for row, lane, count in source.layout.places.values() for k in range(count)]
    assert len(lanes) == len(set(lanes)), "two inputs share a lane"
    for name, value in values.items():
        assert np.allclose(_read(source.layout, data, name), value, rtol=1e-7), name
    assert np.count_nonzero(data) == sum(1 if inputs[n].type == "float" else 3 for n in values)
    assert source.layout.rows < 8 * len(lights)  # floats share rows with vectors


def test_frames_are_the_lights_places():
    """Each slot's frame inputs (the separate specular sums' slots too)
    are the light's world frame, a CAMERA light read in the camera's."""
    rng = np.random.default_rng(4)
    camera = _matrix(rng)
    lights = _lights(2) + _lights(1, "DIRECTIONAL", "D", space="CAMERA") + _lights(1, "POINT", "P")
    scene = lighting.SceneParams(separate_specular=True)
    key = lighting.material_key(_material(texture_mode="DECAL"), lights, scene)
    frames = plan.frames(key, lights, camera)
    program = plan.material_program(key)
    wanted = {item.number for item in program.program.inputs if item.role == "frame"}
    assert set(frames) == wanted and any(slot.startswith("S") for slot, _n in wanted)
    for (slot, name), value in frames.items():
        light = lights[int(slot[1:])]
        position, axis = lighting.light_frame(light, camera)
        assert np.allclose(value, position if name == "Light Position" else axis, atol=1e-12), (slot, name)


def test_a_program_holds_a_defined_number_of_lights():
    """Past one uniform block the lights after the last that fits are left
    out (the caller reports it); what fits compiles, one more does not."""
    lights = _lights(400)
    key = lighting.material_key(_material(), lights, lighting.SceneParams())
    held = raster.fitting_lights(key, "PIXEL")
    assert 64 < held < 400
    source = raster.program_source(raster.DrawKey.of(_with_lights(key, held), "PIXEL"))
    assert source.layout.rows <= uniforms.MAX_ROWS
    with pytest.raises(raster.TooManyNumbers):
        raster.program_source(raster.DrawKey.of(_with_lights(key, held + 1), "PIXEL"))
    assert raster.fitting_lights(_with_lights(key, 64), "SMOOTH") == 64


def _with_lights(key, count):
    import dataclasses
    return dataclasses.replace(key, lights=key.lights[:count])


def _random_mesh(rng, faces=40, smooth=0.6):
    """Faces of 3 to 6 corners over shared vertices, with random split
    normals, colours and UVs at some corners."""
    sizes = rng.integers(3, 7, faces)
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    corners = int(sizes.sum())
    verts = rng.integers(0, corners // 2, corners)
    normals = rng.normal(size=(corners, 3)).astype(np.float32)
    shared = rng.random(corners) < 0.7  # most corners take their vertex's first normal: one vertex
    first = {}
    for c in range(corners):
        first.setdefault(verts[c], c)
        if shared[c]:
            normals[c] = normals[first[verts[c]]]
    colours = rng.random((corners, 4)).astype(np.float32)
    colours[shared] = colours[[first[v] for v in verts[shared]]]
    triangles, triangle_faces = [], []
    for f, (s, n) in enumerate(zip(starts, sizes)):
        for k in range(1, n - 1):
            triangles.append((s, s + k, s + k + 1))
            triangle_faces.append(f)
    return streams.MeshArrays(rng.normal(size=(corners // 2, 3)).astype(np.float32), verts, normals, starts, sizes,
                              rng.random(faces) < smooth, rng.integers(0, 3, faces), np.array(triangles),
                              np.array(triangle_faces), colours, rng.random((corners, 2)).astype(np.float32))


@pytest.mark.parametrize("kind", ["PIXEL", "SMOOTH"])
def test_a_stream_draws_every_corner_as_it_is(kind):
    """Each triangle corner reads back its own position, normal, colour and
    UV (a flat face's PIXEL normal: its triangle's), corners equal in all
    are one vertex, and the slots' ranges hold their triangles."""
    mesh = _random_mesh(np.random.default_rng(1))
    result = streams.stream(mesh, kind, slots=2)
    tri = result.indices.astype(int)
    faces = np.concatenate([np.full(count, slot) for slot, (first, count) in sorted(result.ranges.items())])
    order = np.argsort(np.minimum(mesh.face_materials[mesh.triangle_faces], 1), kind="stable")
    loops = mesh.triangles[order]
    assert np.array_equal(faces, np.minimum(mesh.face_materials[mesh.triangle_faces][order], 1))
    attributes = result.attributes
    assert np.array_equal(attributes[raster.POSITION][tri], mesh.positions[mesh.corner_verts[loops]])
    assert np.array_equal(attributes[raster.COLOUR][tri], mesh.colours[loops])
    assert np.array_equal(attributes[raster.UV][tri], mesh.uvs[loops])
    expected = mesh.corner_normals[loops].copy()
    if kind == "PIXEL":
        flat = ~mesh.face_smooth[mesh.triangle_faces[order]]
        p = mesh.positions[mesh.corner_verts[loops[flat]]].astype(float)
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        expected[flat] = (n / np.linalg.norm(n, axis=1, keepdims=True))[:, None, :]
    assert np.allclose(attributes[raster.NORMAL][tri], expected, atol=1e-6)
    rows = {(int(v), *np.concatenate([n, c, u]).tobytes().hex().split())
            for v, n, c, u in zip(mesh.corner_verts[loops].ravel(), attributes[raster.NORMAL][tri].reshape(-1, 3),
                                  mesh.colours[loops].reshape(-1, 4), mesh.uvs[loops].reshape(-1, 2))}
    assert result.vertex_count == len(rows) < 3 * len(loops)


def test_a_flat_face_lights_every_corner_with_its_last():
    """GL_FLAT: triangles, quads and n-gons all carry the last corner's
    position, normal and colour on every corner (whichever provokes)."""
    mesh = _random_mesh(np.random.default_rng(2))
    result = streams.stream(mesh, "FLAT", slots=3)
    last = mesh.face_starts + mesh.face_sizes - 1
    face = np.repeat(np.arange(len(mesh.face_sizes)), mesh.face_sizes)
    attributes = result.attributes
    assert np.array_equal(attributes[raster.POSITION], mesh.positions[mesh.corner_verts])
    assert np.array_equal(attributes[raster.LIGHT_POSITION], mesh.positions[mesh.corner_verts[last[face]]])
    assert np.array_equal(attributes[raster.LIGHT_NORMAL], mesh.corner_normals[last[face]])
    assert np.array_equal(attributes[raster.LIGHT_COLOUR], mesh.colours[last[face]])
    assert set(mesh.face_sizes) >= {3, 4, 5, 6}


def test_a_triangle_with_a_non_finite_corner_is_left_out():
    mesh = _random_mesh(np.random.default_rng(3))
    mesh.positions[mesh.corner_verts[mesh.triangles[0, 1]]] = np.nan
    result = streams.stream(mesh, "SMOOTH", slots=1)
    bad = np.isnan(mesh.positions[mesh.corner_verts[mesh.triangles]]).any(axis=(1, 2))
    assert len(result.indices) == (~bad).sum() > 0
    assert np.isfinite(result.attributes["ff_position"][result.indices]).all()


def test_one_sample_is_the_pixel_centre_more_fill_the_pixel():
    assert np.array_equal(projection.sample_offsets(1), [[0.0, 0.0]])
    for count in (4, 16, 64):
        offsets = projection.sample_offsets(count)
        assert offsets.shape == (count, 2) and np.all(np.abs(offsets) < 0.5)
        assert len({tuple(o) for o in offsets}) == count
        assert np.all(np.abs(offsets.mean(axis=0)) < 1.5 / count)  # evenly spread: centred
        for axis in range(2):  # every quarter of the pixel gets its share
            counts = np.histogram(offsets[:, axis], bins=4, range=(-0.5, 0.5))[0]
            assert counts.min() >= count // 4 - 1
    m = np.eye(4)
    shifted = projection.jittered(m, (0.25, -0.5), 100, 50)
    assert np.allclose(shifted @ [0.005, -0.02, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0])
    assert math.isclose(np.linalg.det(shifted), 1.0)


def test_a_regions_projection_puts_the_frames_pixel_centres_on_its_own():
    """``core.projection.region``: the whole frame's pixel (i, j) centre is
    the region's pixel (i - x, j - y) centre."""
    full, (x, y, width, height) = (40, 30), (7, 3, 20, 15)
    matrix = projection.region(np.eye(4), x, y, width, height, *full)
    for i, j in ((7, 3), (26, 17), (12, 9)):
        centre = [2.0 * (i + 0.5) / full[0] - 1.0, 2.0 * (j + 0.5) / full[1] - 1.0, 0.0, 1.0]
        expected = [2.0 * (i - x + 0.5) / width - 1.0, 2.0 * (j - y + 0.5) / height - 1.0, 0.0, 1.0]
        assert np.allclose(matrix @ centre, expected)
    assert np.array_equal(projection.region(np.eye(4), 0, 0, *full, *full), np.eye(4))


def test_lens_points_fill_the_aperture_and_keep_the_focal_plane():
    """One sample looks through the lens's centre; more spread evenly over
    the unit disk, or over a regular polygon of that many blades inscribed
    in it (Cycles' bokeh), squeezed in x by the ratio.  Seen from any lens point, a
    point on the focal plane projects where the pinhole camera puts it."""
    assert np.array_equal(projection.lens_points(1), [[0.0, 0.0]])
    disk = projection.lens_points(256)
    radius = np.hypot(*disk.T)
    assert np.all(radius <= 1.0) and len({tuple(p) for p in disk}) == 256
    assert np.all(np.abs(disk.mean(axis=0)) < 0.02) and abs(np.mean(radius <= np.sqrt(0.5)) - 0.5) < 0.05
    hexagon = projection.lens_points(256, blades=6, rotation=0.3)
    angle = np.arctan2(hexagon[:, 1], hexagon[:, 0]) - 0.3  # an edge's middle at the rotation, corners beside
    edge = np.cos(math.pi / 6) / np.cos(((angle + math.pi / 6) % (math.pi / 3)) - math.pi / 6)  # its boundary
    assert np.all(np.hypot(*hexagon.T) <= edge + 1e-9) and np.hypot(*hexagon.T).max() > 0.9
    squeezed = projection.lens_points(64, ratio=2.0)
    assert np.allclose(squeezed[:, 0] * 2.0, projection.lens_points(64)[:, 0])
    p = projection.projection([(0.5, 0.3, -1.0), (0.5, -0.3, -1.0), (-0.5, -0.3, -1.0), (-0.5, 0.3, -1.0)],
                              False, 0.1, 100.0)
    for point in ((0.2, -0.1, -5.0, 1.0), (-1.0, 0.4, -5.0, 1.0)):
        pinhole = p @ point
        for lens in disk[:8] * 0.3:
            seen = projection.through_lens(p, lens, 5.0) @ point
            assert np.allclose(seen[:2] / seen[3], pinhole[:2] / pinhole[3]) and np.isclose(seen[3], pinhole[3])
    near = projection.through_lens(p, (0.3, 0.0), 5.0) @ (0.0, 0.0, -1.0, 1.0)
    assert near[0] / near[3] < 0.0  # nearer than the focus: seen from the right, it moves left


def test_normal_matrix_and_affine_inverse_are_numpys_without_lapack():
    """The closed-form inverses every frame uses (per object, the camera):
    numpy's own on sheared, scaled and mirrored transforms; None for a
    singular or non-finite one, as before."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = np.eye(4)
        m[:3, :] = rng.normal(size=(3, 4)) * rng.uniform(0.01, 100.0)
        assert np.allclose(projection.normal_matrix(m), np.linalg.inv(m[:3, :3]).T, rtol=1e-9, atol=0.0)
        assert np.allclose(projection.affine_inverse(m) @ m, np.eye(4), atol=1e-9)
        assert math.isclose(projection.determinant(m), np.linalg.det(m[:3, :3]), rel_tol=1e-9)
    assert projection.normal_matrix(np.diag([1.0, 0.0, 1.0, 1.0])) is None
    assert projection.normal_matrix(np.diag([1.0, math.nan, 1.0, 1.0])) is None
