"""Numerical stress: every case renders through the add-on and is compared
with the float64 oracle at the render's own shading points.  Nothing may
come out NaN or Inf; each case states (and prints, with -s) its error.

The node trees run in float32.  At the render's own shading points they
match float64 to ~1e-6 everywhere here, far from the origin included.  What
float32 costs is the geometry: Cycles' hit points far from the origin are
float32 (spacing 2^-7 at 1e5), measured by the ray-cast cases below.
"""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS

def _scene(scene, offset=(0.0, 0.0, 0.0), size=1.0, light="POINT", light_offset=(1.37, -2.41, 1.53), segments=24,
           **light_props):
    """A sphere of radius ``size`` at ``offset`` lit by one light, the
    camera 5 sizes away; everything scales with ``size``.  Culling is off:
    these cases test arithmetic (culling has its own tests)."""
    scene.fixed_function.cull_threshold = 0.0
    o = np.array(offset, float)
    cam = scenes.add_camera(scene, location=tuple(o + (0.0, -5.0 * size, 0.0)), target=tuple(o))
    cam.data.clip_start, cam.data.clip_end = 0.01 * size, 100.0 * size
    mat = scenes.ff_material("M", specular=(1.0, 1.0, 1.0), shininess=24.0, diffuse=(0.8, 0.6, 0.4))
    sphere = scenes.add_sphere(scene, mat, location=tuple(o), radius=size, segments=segments, rings=segments // 2)
    scenes.add_light(scene, light, location=tuple(o + np.array(light_offset) * size), target=tuple(o),
                     **light_props)
    harness.configure_exact_render(scene, 32, 32)
    return sphere


def _measure(name, result, bound):
    print(f"stress {name:36s} max error {result['aov_max']:.2e} (bound {bound:.0e}), "
          f"ambiguous {result['ambiguous']}/{result['covered']}")
    assert result["finite"]
    assert result["covered"] > 50
    assert result["aov_max"] <= bound


# (name, scene arguments, bound on the max error)
CASES = [
    ("attenuation zero", dict(constant_attenuation=0.0), BOUNDS["CYCLES"]),
    ("attenuation 1e6 constant", dict(constant_attenuation=1e6, ambient=(1.0, 1.0, 1.0)), 1e-6),
    ("attenuation 1e6 linear", dict(linear_attenuation=1e6), 1e-6),
    ("attenuation 1e6 quadratic", dict(quadratic_attenuation=1e6, constant_attenuation=0.0), 1e-6),
    ("spot exponent 128", dict(light="SPOT", spot_size=math.radians(60), spot_exponent=128.0), BOUNDS["CYCLES"]),
    ("spot cutoff 0.5 deg (Blender's least)", dict(light="SPOT", spot_size=math.radians(1), spot_exponent=0.0),
     BOUNDS["CYCLES"]),
    ("spot cutoff 90", dict(light="SPOT", spot_size=math.pi, spot_exponent=2.0), BOUNDS["CYCLES"]),
    ("spot cutoff 180 (a point light)", dict(light="POINT"), BOUNDS["CYCLES"]),
    ("far 1e5", dict(offset=(1e5, 0.0, 0.0)), BOUNDS["CYCLES"]),
    ("far 1e5 in every axis", dict(offset=(1e5, -1e5, 1e5)), BOUNDS["CYCLES"]),
    ("far 1e7, scene 1e3 across", dict(offset=(1e7, 0.0, 0.0), size=1e3), BOUNDS["CYCLES"]),
    ("tiny 1e-5", dict(size=1e-5), BOUNDS["CYCLES"]),
]


@pytest.mark.parametrize("name, args, bound", CASES, ids=[c[0] for c in CASES])
def test_stress_case(scene, compare, name, args, bound):
    _scene(scene, **args)
    _measure(name, compare(scene, raycast=False), bound)


# Float32 against float64: the oracle casting its own rays in float64 from
# Blender's float32 scene data, against Cycles' float32 hit points.  Far
# from the origin the hit points themselves lose digits; the bound says how
# many (interior pixels, where sub-pixel jitter alone gives ~4e-4).
FAR = [("origin", (0.0, 0.0, 0.0), 1.0, BOUNDS["RAY_INTERIOR"]), ("1e3", (1e3, 0.0, 0.0), 1.0, BOUNDS["RAY_INTERIOR"]),
       ("1e5", (1e5, 0.0, 0.0), 1.0, 2e-2), ("1e7, scene 1e3 across", (1e7, 0.0, 0.0), 1e3, 3e-3)]


@pytest.mark.parametrize("name, offset, size, bound", FAR, ids=[c[0] for c in FAR])
def test_float32_loss_far_from_the_origin(scene, compare, name, offset, size, bound):
    _scene(scene, offset=offset, size=size)
    result = compare(scene)
    print(f"stress float32 vs float64, {name:22s} interior max {result['ray_interior_max']:.2e} "
          f"(bound {bound:.0e}); at the render's own points {result['aov_max']:.2e}")
    assert result["finite"] and result["interior_pixels"] > 50
    assert result["ray_interior_max"] <= bound
    assert result["aov_max"] <= BOUNDS["CYCLES"]  # the trees themselves lose nothing measurable


def test_non_uniform_scale_1e3(scene, compare):
    """A sphere squashed to a 2000 x 0.002 x 2 band: its normals come from
    the inverse transpose of a matrix with a 1e6 condition number."""
    sphere = _scene(scene, segments=32)
    sphere.scale = (1e3, 1e-3, 1.0)
    scene.camera.location = (0.0, -10.0, 0.0)
    _measure("non-uniform scale 1e3 : 1e-3 : 1", compare(scene, raycast=False), BOUNDS["CYCLES"])


def test_degenerate_faces_and_zero_normals(scene, compare):
    """A zero-area triangle, and a vertex whose faces face opposite ways
    (its smooth normal sums to zero)."""
    _scene(scene)
    mesh = bpy.data.meshes.new("Degenerate")
    verts = [(-1, 0, -1), (1, 0, -1), (0, 0, 1),      # a plain triangle facing the camera
             (2, 0, 0), (3, 0, 0), (4, 0, 0),          # collinear: zero area
             (-2, 0, 0), (-3, 0, 1), (-3, 0, -1), (-4, 0, 1), (-4, 0, -1)]
    faces = [(0, 1, 2), (3, 4, 5), (6, 7, 8), (6, 9, 10)[::-1], (6, 10, 9)]
    mesh.from_pydata(verts, [], faces)
    mesh.shade_smooth()
    obj = bpy.data.objects.new("Degenerate", mesh)
    mesh.materials.append(bpy.data.materials["M"])
    scene.collection.objects.link(obj)
    bpy.data.objects.remove(scene.objects["Sphere"])
    scene.camera.location = (0.0, -9.0, 0.0)
    _measure("degenerate faces, zero normals", compare(scene, raycast=False), BOUNDS["CYCLES"])


def _thousand_lights(scene, spread: float, attenuation: float, colour: float, kind: str) -> None:
    """999 more lights at height 3 over a square of half-side ``spread``,
    spots aimed straight down."""
    _scene(scene)
    rng = np.random.default_rng(9)
    for i in range(999):
        x, y = rng.uniform(-spread, spread, 2) if i else (0.3, -0.4)
        scenes.add_light(scene, kind, location=(x, y, 3.0), target=(x, y, 0.0), name=f"Many {i:03d}",
                         color=(colour,) * 3, quadratic_attenuation=attenuation,
                         **({"spot_size": math.radians(60)} if kind == "SPOT" else {}))
    scene.fixed_function.cull_threshold = 1.0 / 512.0


def _kept(scene) -> int:
    from bl_ext.user_default.fixed_function.nodes.material import light_node_count
    return light_node_count(bpy.data.materials["M"])


def test_a_thousand_street_lamps(scene, compare):
    """1,000 spots aimed down over a 400 x 400 area: the cone test culls
    every one whose cone misses the object."""
    _thousand_lights(scene, spread=200.0, attenuation=0.1, colour=1.0, kind="SPOT")
    result = compare(scene, raycast=False)
    print(f"stress 1000 street lamps: {_kept(scene)} kept by culling")
    assert 0 < _kept(scene) < 100
    result["aov_max"] = result["aov_max_all"]  # with 1,000 lights some n.l is always near 0
    _measure("1000 lights (street lamps)", result, 1.0 / 512.0)  # culling's own bound


def test_150_lights_in_one_material(scene, compare):
    """Past 32 lights a material chains them sequentially: without that,
    Cycles runs out of SVM stack and renders the material black."""
    _scene(scene)
    rng = np.random.default_rng(4)
    for i in range(149):
        x, y = rng.uniform(-8, 8, 2)
        scenes.add_light(scene, "POINT", location=(x, y, 3.0), name=f"Many {i:03d}", color=(0.004,) * 3,
                         quadratic_attenuation=0.05)
    result = compare(scene, raycast=False)
    assert result["unwritten_pixels"] == 0 and _kept(scene) == 150
    lit = result["image"][..., :3][result["image"][..., 3] > 0]
    assert 0.03 < np.median(lit) < 0.99
    _measure("150 lights in one material", result, BOUNDS["CYCLES"])


@pytest.mark.slow
def test_a_thousand_lights_nearly_all_kept(scene, compare, backend):
    """1,000 dim lights close by: culling keeps most, so one material holds
    hundreds of light nodes (minutes here: Blender's cost per node grows
    with the tree)."""
    if backend == "osl":
        pytest.skip("more lights than one OSL shader holds (osl.MAX_LIGHTS): the node tree renders, as in SVM")
    _thousand_lights(scene, spread=20.0, attenuation=0.05, colour=0.002, kind="POINT")
    result = compare(scene, raycast=False)
    lit = result["image"][..., :3][result["image"][..., 3] > 0]
    assert 0.03 < np.median(lit) < 0.99  # lit, and not all saturated by the clamp (which would hide errors)
    print(f"stress 1000 lights: {_kept(scene)} kept by culling, render {result['seconds']:.1f} s")
    assert _kept(scene) > 500
    result["aov_max"] = result["aov_max_all"]
    _measure("1000 lights (most kept)", result, 1.0 / 512.0)


FUZZ = [float("nan"), float("inf"), float("-inf"), -1.0, 0.0, 1e-30, 1e30, 3.7]
FLOAT_PROPS = {
    "material": ("shininess",),
    "light": ("constant_attenuation", "linear_attenuation", "quadratic_attenuation", "spot_exponent"),
    "scene": ("cull_threshold",),
}
COLOUR_PROPS = {"material": ("ambient", "diffuse", "specular", "emission"),
                "light": ("ambient", "diffuse", "specular"), "scene": ("global_ambient",)}


def test_property_fuzzing_never_breaks_a_render_or_a_file(scene, compare, tmp_path):
    _scene(scene, light="SPOT", spot_size=math.radians(70))
    scene.fixed_function.cull_threshold = 1.0 / 512.0
    owners = {"material": bpy.data.materials["M"].fixed_function,
              "light": scene.objects["Spot Light"].data.fixed_function, "scene": scene.fixed_function}
    rng = np.random.default_rng(13)
    for round_ in range(12):
        for kind, owner in owners.items():
            for name in FLOAT_PROPS[kind]:
                setattr(owner, name, FUZZ[rng.integers(len(FUZZ))])
            for name in COLOUR_PROPS[kind]:
                setattr(owner, name, tuple(FUZZ[i] for i in rng.integers(len(FUZZ), size=3)))
        result = compare(scene, raycast=False)
        assert result["finite"], round_
        # culling may drop a light: its bound, the threshold as read (fuzzed too: up to 1)
        from bl_ext.user_default.fixed_function.addon.scene_state import cull_threshold
        assert result["aov_max"] <= max(1.0 / 512.0, cull_threshold(scene)) + 1e-4, round_
    path = tmp_path / "fuzzed.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    mat = bpy.data.materials["M"]
    # OSL: one output per engine
    assert mat.fixed_function.enabled and any(n.name.startswith("FF Output") for n in mat.node_tree.nodes)
    assert bpy.ops.fixed_function.sync() == {"FINISHED"}
    image = harness.combined(harness.render_passes(bpy.context.scene, tmp_path / "after.exr")[0])
    assert np.isfinite(image).all()
