"""Each reusable node group on its own: a plane whose pixels feed the group
different inputs (built from the shading position), rendered by Cycles and
compared with the GL formula evaluated in float64 at the same points."""

import numpy as np
import pytest

import bpy
from devtools.compare import add_geometry_aovs, aov_surface
from devtools import harness, scenes

LIGHT = np.array([0.4, -0.3, 1.5])
AXIS = np.array([0.1, 0.2, -1.0]) / np.linalg.norm([0.1, 0.2, -1.0])
VIEW = np.array([-0.2, 0.3, 1.0]) / np.linalg.norm([-0.2, 0.3, 1.0])
DIRECTION = np.array([0.5, -0.2, 0.8]) / np.linalg.norm([0.5, -0.2, 0.8])


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def normal_of(p):
    """The varying normal fed to the lighting groups: tilted by position."""
    return unit(np.stack([p[:, 0], p[:, 1], np.ones(len(p))], axis=-1))


def _plane_scene(scene):
    cam = scenes.add_camera(scene, location=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2.0
    mat = scenes.new_material("Probe")
    scenes.add_plane(scene, mat, size=2.0)
    harness.configure_exact_render(scene, 24, 24)
    return mat


def _wire(mat, group_name, inputs, output):
    """Emission colour = group output; inputs from constants or from the
    position-derived vectors 'P', 'N' (tilted normal), 'L' (to LIGHT)."""
    from bl_ext.user_default.fixed_function.nodes.graph import Graph
    from bl_ext.user_default.fixed_function.nodes.groups import ensure_group
    tree = mat.node_tree
    g = Graph(tree)
    p = g.node("ShaderNodeNewGeometry").outputs["Position"]
    sources = {
        "P": p,
        "N": g.vmath("NORMALIZE", g.vmath("ADD", g.vmath("MULTIPLY", p, (1.0, 1.0, 0.0)), (0.0, 0.0, 1.0))),
        "L": g.vmath("NORMALIZE", g.vmath("SUBTRACT", tuple(LIGHT), p)),
        "D": g.vmath("LENGTH", g.vmath("SUBTRACT", tuple(LIGHT), p)),
    }
    node = g.group(ensure_group(group_name), "probe",
                   **{k: sources.get(v, v) if isinstance(v, str) else v for k, v in inputs.items()})
    colour = node.outputs[output]
    if colour.type == "VECTOR":  # map [-1, 1] to [0, 1]: emission stays positive
        colour = g.vmath("ADD", g.vmath("SCALE", colour, scale=0.5), (0.5, 0.5, 0.5))
    emission = g.node("ShaderNodeEmission")
    g.feed(emission.inputs["Color"], colour)
    output_node = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], output_node.inputs["Surface"])


def _render(scene, render):
    add_geometry_aovs(scene)
    passes, _ = render(scene)
    import oracle
    surface = aov_surface(passes, oracle)
    image = harness.combined(passes)[..., :3].reshape(-1, 3)
    assert surface.hit.all()
    return surface.position, image


def _spec_inputs(colour=(0.9, 0.6, 0.3, 1.0)):
    return {"Normal": "N", "Direction": tuple(DIRECTION), "View": tuple(VIEW), "Shininess": 16.0, "Color": colour}


def _blinn(p):
    n = normal_of(p)
    ndl = n @ DIRECTION
    h = unit(DIRECTION + VIEW)
    return np.where(ndl > 0, np.maximum(n @ h, 0) ** 16.0, 0.0)[:, None] * [0.9, 0.6, 0.3]


def _phong(p):
    n = normal_of(p)
    ndl = n @ DIRECTION
    r = 2 * ndl[:, None] * n - DIRECTION
    return np.where(ndl > 0, np.maximum(r @ VIEW, 0) ** 16.0, 0.0)[:, None] * [0.9, 0.6, 0.3]


def _attenuation(kc, kl, kq):
    def expected(p):
        d = np.linalg.norm(LIGHT - p, axis=-1)
        return np.repeat((1.0 / np.maximum(kc + kl * d + kq * d * d, 1e-6))[:, None], 3, axis=1)
    return expected


def _spot(p):
    l = unit(LIGHT - p)
    c = -(l @ AXIS)
    f = np.where(c >= 0.98, np.maximum(c, 0) ** 4.0, 0.0)
    return np.repeat(f[:, None], 3, axis=1)


CASES = {
    "light vector": ("FF Light Vector", {"Position": "P", "Light Position": tuple(LIGHT)}, "Direction",
                     lambda p: 0.5 * unit(LIGHT - p) + 0.5),
    "light distance": ("FF Light Vector", {"Position": "P", "Light Position": tuple(LIGHT)}, "Distance",
                       lambda p: np.repeat(np.linalg.norm(LIGHT - p, axis=-1)[:, None], 3, axis=1)),
    "attenuation": ("FF Attenuation", {"Distance": "D", "Constant": 0.3, "Linear": 0.4, "Quadratic": 0.5},
                    "Factor", _attenuation(0.3, 0.4, 0.5)),
    "attenuation all zero": ("FF Attenuation", {"Distance": "D", "Constant": 0.0, "Linear": 0.0, "Quadratic": 0.0},
                             "Factor", _attenuation(0.0, 0.0, 0.0)),
    "spotlight": ("FF Spotlight", {"Direction": "L", "Spot Direction": tuple(AXIS), "Cos Cutoff": 0.98,
                                   "Exponent": 4.0}, "Factor", _spot),
    "lambert": ("FF Lambert", {"Normal": "N", "Direction": tuple(DIRECTION), "Color": (0.2, 0.7, 1.0, 1.0)},
                "Color", lambda p: np.maximum(normal_of(p) @ DIRECTION, 0)[:, None] * [0.2, 0.7, 1.0]),
    "phong": ("FF Phong", _spec_inputs(), "Color", _phong),
    "blinn-phong": ("FF Blinn-Phong", _spec_inputs(), "Color", _blinn),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_group_matches_formula(scene, render, case):
    group, inputs, output, expected = CASES[case]
    mat = _plane_scene(scene)
    _wire(mat, group, inputs, output)
    position, image = _render(scene, render)
    want = expected(position)
    err = np.abs(image - want)
    if case == "spotlight":  # cone edge: float32 and float64 may disagree on the side
        c = -(unit(LIGHT - position) @ AXIS)
        err = err[np.abs(c - 0.98) > 1e-5]
    assert np.isfinite(image).all()
    assert err.max() <= 2e-5 * max(1.0, np.abs(want).max()), (case, err.max())
    assert np.ptp(want) > 0.01 or case == "attenuation all zero", "inputs must vary across the plane"


def test_groups_are_created_once_and_reused(ff):
    from bl_ext.user_default.fixed_function.nodes.groups import BUILDERS, ensure_group
    from bl_ext.user_default.fixed_function.nodes.tags import VERSION_PROP
    harness.new_scene()
    first = {name: ensure_group(name) for name in BUILDERS}
    count = len(bpy.data.node_groups)
    again = {name: ensure_group(name) for name in BUILDERS}
    assert all(first[n] == again[n] for n in BUILDERS)
    assert len(bpy.data.node_groups) == count
    # an outdated group is replaced everywhere it is used, then removed
    tree = first["FF Lambert"]
    mat = scenes.new_material("User")
    node = mat.node_tree.nodes.new("ShaderNodeGroup")
    node.node_tree = tree
    tree[VERSION_PROP] = 0
    rebuilt = ensure_group("FF Lambert")
    assert rebuilt[VERSION_PROP] != 0 and node.node_tree == rebuilt and len(bpy.data.node_groups) == count


def test_an_artists_group_with_the_same_name_is_left_alone(ff):
    """Groups are found by tag: one of the artist's called "FF Lambert" is
    neither used nor changed."""
    from bl_ext.user_default.fixed_function.nodes.groups import ensure_group
    harness.new_scene()
    own = bpy.data.node_groups.new("FF Lambert", "ShaderNodeTree")
    own.nodes.new("ShaderNodeMath").name = "mine"
    ours = ensure_group("FF Lambert")
    assert ours != own and [n.name for n in own.nodes] == ["mine"] and own.name == "FF Lambert"
    assert ensure_group("FF Lambert") == ours
