"""The extension is built with Blender's tool and installed from its zip into
a throw-away user folder before bpy is first imported, exactly as an
artist's Blender would load it."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402

WORKDIR = Path(tempfile.mkdtemp(prefix="ff-tests-"))
FF = harness.load_extension(WORKDIR)

import bpy  # noqa: E402

from devtools import scenes  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: EEVEE and long sweeps (run with -m slow)")


@pytest.fixture
def ff():
    return FF


@pytest.fixture
def scene():
    return harness.new_scene()


@pytest.fixture
def render(tmp_path):
    """render(scene) -> (passes, seconds), to a fresh EXR in tmp_path."""
    counter = iter(range(10_000))

    def _render(scene):
        return harness.render_passes(scene, tmp_path / f"render{next(counter)}.exr")

    return _render


AOVS = (("ff_position", "COLOR"), ("ff_normal", "COLOR"), ("ff_backfacing", "VALUE"))


def add_geometry_aovs(scene) -> None:
    """Write each pixel's shading position, Blender normal and backfacing flag
    as AOVs from every material, so the oracle can shade exactly the points
    the render shaded."""
    layer = scene.view_layers[0]
    for name, kind in AOVS:
        if name not in layer.aovs:
            aov = layer.aovs.add()
            aov.name, aov.type = name, kind
    for mat in {s.material for o in scene.objects for s in getattr(o, "material_slots", ()) if s.material}:
        tree = mat.node_tree
        for node in [n for n in tree.nodes if n.name.startswith("AOV ")]:
            tree.nodes.remove(node)
        geometry = tree.nodes.new("ShaderNodeNewGeometry")
        geometry.name = "AOV Geometry"
        for name, kind in AOVS:
            out = tree.nodes.new("ShaderNodeOutputAOV")
            out.name, out.aov_name = f"AOV {name}", name
            source = {"ff_position": "Position", "ff_normal": "Normal", "ff_backfacing": "Backfacing"}[name]
            tree.links.new(geometry.outputs[source], out.inputs["Color" if kind == "COLOR" else "Value"])


def aov_surface(passes: dict) -> "oracle.Surface":
    from bl_ext.user_default.fixed_function.core import oracle

    def get(name):
        return passes[next(k for k in passes if k.endswith(name))]

    combined = harness.combined(passes)
    hit = combined[..., 3].reshape(-1) > 0.5
    position = get("ff_position")[..., :3].reshape(-1, 3).astype(float)
    back = get("ff_backfacing")[..., 0].reshape(-1) > 0.5
    normal = get("ff_normal")[..., :3].reshape(-1, 3).astype(float)
    normal = np.where(back[:, None], -normal, normal)  # undo Blender's flip: front normal
    return oracle.Surface(hit=hit, position=position, normal=normal, backfacing=back & hit,
                          material_index=np.zeros(len(hit), int))


@pytest.fixture
def compare(render):
    """compare(scene) -> dict of errors of the add-on's render against the
    oracle: AOV-based (exact shading points) and ray-cast."""
    from bl_ext.user_default.fixed_function.addon import oracle_adapter
    from bl_ext.user_default.fixed_function.core import oracle

    def _compare(scene, raycast: bool = True):
        bpy.ops.fixed_function.sync()
        add_geometry_aovs(scene)
        passes, seconds = render(scene)
        image = harness.combined(passes)
        assert np.isfinite(image).all(), "render has NaN or Inf"
        ref_scene = oracle_adapter.oracle_scene(scene)
        surface = aov_surface(passes)
        material = next(m for m in ref_scene.materials if m is not None)
        shaded = oracle.shade_surface(surface, [material], [ref_scene.lights_per_material[
            ref_scene.materials.index(material)]], ref_scene.scene, ref_scene.camera.matrix)
        rgb = image[..., :3].reshape(-1, 3)
        aov_err = np.abs(rgb - shaded.colour).max(axis=-1)
        use = surface.hit & ~shaded.ambiguous
        result = {"image": image, "seconds": seconds, "covered": int(surface.hit.sum()),
                  "ambiguous": int((surface.hit & shaded.ambiguous).sum()),
                  "aov_max": float(aov_err[use].max()) if use.any() else 0.0}
        if raycast:
            ref, coverage, ambiguous = ref_scene.render()
            err = np.abs(image[..., :3] - ref).max(axis=-1)
            hit2d = surface.hit.reshape(coverage.shape)
            # interior: the pixel and its 8 neighbours all hit the same way
            pad = np.pad(hit2d, 1, constant_values=False)
            interior = np.ones_like(hit2d)
            for dy in (0, 1, 2):
                for dx in (0, 1, 2):
                    interior &= pad[dy:dy + hit2d.shape[0], dx:dx + hit2d.shape[1]]
            interior &= (coverage == 1) & ~ambiguous
            silhouette = hit2d ^ (coverage == 1) | (hit2d & ~interior)
            result["ray_interior_max"] = float(err[interior].max()) if interior.any() else 0.0
            result["ray_silhouette_max"] = float(err[silhouette].max()) if silhouette.any() else 0.0
            result["interior_pixels"] = int(interior.sum())
            result["reference"] = ref
        return result

    return _compare
