"""One rule at every edge, in every backend.

Each case puts one point exactly on an edge of the lighting equation: a
spot's cone (cos = cos(cutoff): inside, as GL keeps it), n.l = 0 (no
diffuse, no highlight), shininess 0 (0^0 = 1) at a zero half vector (a
zero vector normalises to zero), and a light on the surface with every
attenuation coefficient zero (the floored denominator).  The expected
colour is worked out by hand in the case; every backend computes it from
the same inputs: the float64 oracle, the plan run in NumPy, the per-pixel
light group in Cycles' SVM, the light program as OSL, the per-vertex
Geometry Nodes light group, and the light program as GLSL (through Mesa).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

from core import codegen, lighting, plan
from core.sockets import S
from devtools import mesa_gl
from devtools import harness, scenes

ROOT = Path(__file__).resolve().parent.parent

LIGHT_AT_TOP = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 2.0), (0.0, 0.0, 0.0, 1.0))
SURFACE_LIGHT = ((1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 2.0), (0.0, 0.0, 1.0, 3.0), (0.0, 0.0, 0.0, 1.0))
CAMERA_BELOW = ((1.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0), (0.0, 0.0, -1.0, -5.0), (0.0, 0.0, 0.0, 1.0))

#: name: (material, light, point, normal, camera matrix, expected RGB)
CASES = {
    # A spot of cutoff 0 (cos 1) pointing straight at the point: exactly on its cone, so lit.
    "spot cone edge": (dict(diffuse=(0.4, 0.5, 0.6), ambient=(0.0, 0.0, 0.0)),
                       dict(kind="SPOT", spot_cutoff=0.0, spot_exponent=3.0, matrix=LIGHT_AT_TOP),
                       (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), None, (0.4, 0.5, 0.6)),
    "spot just outside its cone": (dict(diffuse=(0.4, 0.5, 0.6), ambient=(0.0, 0.0, 0.0)),
                                   dict(kind="SPOT", spot_cutoff=0.0, spot_exponent=3.0, matrix=LIGHT_AT_TOP),
                                   (0.001, 0.0, 0.0), (0.0, 0.0, 1.0), None, (0.0, 0.0, 0.0)),
    # The light grazes the surface: no diffuse, and no highlight though the
    # half vector meets the normal; the ambient term stays.
    "n.l = 0": (dict(diffuse=(0.8, 0.8, 0.8), specular=(1.0, 1.0, 1.0), shininess=5.0, ambient=(1.0, 1.0, 1.0)),
                dict(kind="POINT", ambient=(0.1, 0.2, 0.3), matrix=LIGHT_AT_TOP),
                (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), None, (0.1, 0.2, 0.3)),
    # Viewer opposite the light: l + v = 0, whose normalisation is zero, so
    # n.h = 0, and 0^0 = 1: the whole specular colour.
    "shininess 0 at a zero half vector": (dict(diffuse=(0.25, 0.25, 0.25), specular=(0.5, 0.25, 0.125),
                                               shininess=0.0, ambient=(0.0, 0.0, 0.0)),
                                          dict(kind="DIRECTIONAL", matrix=LIGHT_AT_TOP),
                                          (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), CAMERA_BELOW, (0.75, 0.5, 0.375)),
    # The light sits on the point (zero vector to it, zero distance) and
    # every attenuation coefficient is 0: the denominator floors at 1e-6.
    "light on the surface, no attenuation": (dict(diffuse=(1.0, 1.0, 1.0), ambient=(1.0, 1.0, 1.0)),
                                             dict(kind="POINT", ambient=(1e-7, 2e-7, 3e-7), constant_attenuation=0.0,
                                                  matrix=SURFACE_LIGHT),
                                             (1.0, 2.0, 3.0), (0.0, 0.0, 1.0), None, (0.1, 0.2, 0.3)),
}
CAMERA = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 5.0), (0.0, 0.0, 0.0, 1.0))


def _params(case):
    material_kw, light_kw, point, normal, camera, _expected = CASES[case]
    material = lighting.MaterialParams("M", **material_kw)
    light = lighting.LightParams("L", **light_kw)
    scene = lighting.SceneParams(global_ambient=(0.0, 0.0, 0.0))
    return material, light, scene, np.array(point, float), np.array(normal, float), \
        np.array(camera if camera is not None else CAMERA, float)


def _program_inputs(case):
    """The light's key and its light program's inputs at the case's point:
    numbers as the plan gives them, the light's frame, the surface."""
    material, light, scene, point, normal, camera = _params(case)
    key = lighting.material_key(material, [light], scene)
    (lk,) = key.lights
    inputs = {name: value for (holder, name), value in plan.numbers(key, material, [light], scene).items()
              if holder == "L0"}
    position, axis = lighting.light_frame(light, camera)
    view = camera[:3, 2] / np.linalg.norm(camera[:3, 2])
    inputs.update({S.POSITION: point, S.NORMAL: normal, S.LIGHT_POSITION: position, S.TO_LIGHT: axis,
                   S.AXIS: axis, S.VIEW: view, S.MIRROR: view - 2.0 * np.dot(normal, view) * normal,
                   S.COLOR: (0.0, 0.0, 0.0)})
    program = plan.light_program(lk)
    return lk, program, {i.name: tuple(np.atleast_1d(inputs[i.name]).tolist()) if i.type != "float"
                         else float(inputs[i.name]) for i in program.inputs}


def _oracle(case, tmp_path):
    import oracle
    material, light, scene, point, normal, camera = _params(case)
    return oracle.shade(point[None], normal[None], np.zeros(1, bool), material, [light], scene, camera).colour[0]


def _plan(case, tmp_path):
    _lk, program, inputs = _program_inputs(case)
    return plan.evaluate(program, {k: np.asarray(v)[None] if isinstance(v, tuple) else np.array([v])
                                   for k, v in inputs.items()})[0]


def _render_emission(scene, tree_builder, tmp_path):
    """One pixel of a plane whose material's emission ``tree_builder(mat)``
    links; its colour."""
    mat = scenes.new_material("Edge")
    tree_builder(mat)
    scenes.add_plane(scene, mat, size=4.0)
    scenes.add_camera(scene, location=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0))
    harness.configure_exact_render(scene, 1, 1)
    passes, _seconds = harness.render_passes(scene, tmp_path / "edge.exr")
    return harness.combined(passes)[0, 0, :3]


def _svm(case, tmp_path):
    from bl_ext.user_default.fixed_function.nodes.light_groups import ensure_light_group
    from bl_ext.user_default.fixed_function.nodes.tags import Groups
    lk, _program, inputs = _program_inputs(case)
    scene = harness.new_scene()

    def build(mat):
        tree = mat.node_tree
        group = tree.nodes.new("ShaderNodeGroup")
        group.node_tree = ensure_light_group(lk, Groups())
        for name, value in inputs.items():
            socket = group.inputs[name]
            socket.default_value = value + (1.0,) if isinstance(value, tuple) and len(socket.default_value) == 4 \
                else value
        emission = tree.nodes.new("ShaderNodeEmission")
        tree.links.new(group.outputs[0], emission.inputs["Color"])
        output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        tree.links.new(emission.outputs[0], output.inputs["Surface"])

    return _render_emission(scene, build, tmp_path)


def _text_literal(language, value, type_):
    return language.constant(value if isinstance(value, tuple) else float(value), type_)


def _osl(case, tmp_path):
    from bl_ext.user_default.fixed_function.nodes import osl
    _lk, program, inputs = _program_inputs(case)
    feeds = {i.name: _text_literal(codegen.OSL, inputs[i.name], i.type) for i in program.inputs}
    lines, outputs = codegen.emit(codegen.OSL, program, feeds)
    source = "\n".join([codegen.OSL_PRELUDE, "shader edge(output closure color Lit = 0)", "{", *lines,
                        f"    Lit = {outputs['Color']} * emission();", "}", ""])
    scene = harness.new_scene()

    def build(mat):
        tree = mat.node_tree
        script = tree.nodes.new("ShaderNodeScript")
        script.mode = "INTERNAL"
        script.script = bpy.data.texts.new("edge.osl")
        script.script.write(source)
        osl.compile_script(script)
        output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        tree.links.new(script.outputs["Lit"], output.inputs["Surface"])

    scene.cycles.shading_system = True
    return _render_emission(scene, build, tmp_path)


def _geometry_nodes(case, tmp_path):
    from bl_ext.user_default.fixed_function.nodes import vertex_lighting
    from bl_ext.user_default.fixed_function.nodes.tags import Groups
    lk, _program, inputs = _program_inputs(case)
    material, light, _scene, _point, _normal, _camera = _params(case)
    scene = harness.new_scene()
    mesh = bpy.data.meshes.new("Point")
    mesh.from_pydata([(0.0, 0.0, 0.0)], [], [])
    obj = bpy.data.objects.new("Point", mesh)
    scene.collection.objects.link(obj)
    tree, group_in, group_out = scenes.geometry_nodes_group("Edge")
    group = tree.nodes.new("GeometryNodeGroup")
    group.node_tree = vertex_lighting.signature_group(lk, False, Groups("GeometryNodeTree"))
    matrix = tree.nodes.new("FunctionNodeCombineMatrix")
    for row in range(4):
        for col in range(4):
            matrix.inputs[col * 4 + row].default_value = light.matrix[row][col]
    tree.links.new(matrix.outputs[0], group.inputs[vertex_lighting.MATRIX])
    for name, value in inputs.items():
        if name in group.inputs:
            socket = group.inputs[name]
            socket.default_value = value + (1.0,) if isinstance(value, tuple) and len(socket.default_value) == 4 \
                else value
    store = tree.nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT_COLOR", "POINT"
    store.inputs["Name"].default_value = "edge"
    tree.links.new(group_in.outputs[0], store.inputs["Geometry"])
    tree.links.new(group.outputs[0], store.inputs["Value"])
    tree.links.new(store.outputs[0], group_out.inputs[0])
    obj.modifiers.new("Edge", "NODES").node_group = tree
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph).to_mesh()
    colour = tuple(evaluated.attributes["edge"].data[0].color)[:3]
    obj.evaluated_get(depsgraph).to_mesh_clear()
    return np.array(colour)


def _glsl(case, tmp_path):
    reason = mesa_gl.available()
    if reason:
        pytest.skip(reason)
    _lk, program, inputs = _program_inputs(case)
    feeds = {i.name: _text_literal(codegen.GLSL, inputs[i.name], i.type) for i in program.inputs}
    lines, outputs = codegen.emit(codegen.GLSL, program, feeds)
    return _fragment_in_own_process(codegen.GLSL_PRELUDE, lines, outputs["Color"])


def _fragment_in_own_process(prelude: str, lines: list[str], result: str) -> np.ndarray:
    """``mesa_gl.run_fragment`` in a process of its own: OSMesa and the
    render engine's EGL context share Mesa's dispatch, and in a test process
    that drew with the engine a one-pixel draw once went to the wrong
    context (all zero)."""
    script = ("import json, sys; sys.path.insert(0, sys.argv[1]); from devtools import mesa_gl; "
              "print(json.dumps([float(v) for v in mesa_gl.run_fragment(*json.load(sys.stdin))]))")
    done = subprocess.run([sys.executable, "-c", script, str(ROOT)], input=json.dumps([prelude, lines, result]),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return np.array(json.loads(done.stdout.strip().splitlines()[-1]))


def _mesa(case, tmp_path):
    """Mesa's own fixed-function lighting (eye space: the case's camera is
    the identity there, so the cases' world is GL's eye space)."""
    reason = mesa_gl.available()
    if reason:
        pytest.skip(reason)
    if case == "light on the surface, no attenuation":
        pytest.skip("GL divides by the zero denominator; the floor is this project's documented value")
    if case == "spot cone edge":
        pytest.skip("Mesa leaves the exact cone edge out, where GL 2.1 keeps it in "
                    "(test_mesa_leaves_the_exact_cone_edge_out)")
    return _mesa_colour(case)


def _mesa_colour(case):
    material, light, scene, point, normal, _camera = _params(case)
    return mesa_gl.lit_colours(point[None], normal[None], material, [light], scene, extent=8.0)[0]


BACKENDS = {"mesa": _mesa, "oracle": _oracle, "plan": _plan, "svm": _svm, "osl": _osl,
            "geometry_nodes": _geometry_nodes, "glsl": _glsl}


@pytest.mark.parametrize("implementation", sorted(BACKENDS))
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_backend_keeps_the_same_rule_at_each_edge(ff, tmp_path, case, implementation):
    expected = np.array(CASES[case][-1])
    got = np.asarray(BACKENDS[implementation](case, tmp_path), float)
    assert np.all(np.isfinite(got)), got
    assert np.abs(got - expected).max() <= 1e-6, (case, implementation, got, expected)


def test_the_cases_sit_on_their_edges(ff):
    """The inputs really are on the edges (a case that missed its edge
    would prove nothing): n.l, the spot cosine and l + v exactly as meant."""
    _lk, _program, spot = _program_inputs("spot cone edge")
    to_light = np.subtract(spot[S.LIGHT_POSITION], spot[S.POSITION])
    assert float(np.dot(to_light / np.linalg.norm(to_light), spot[S.AXIS])) == spot[S.COS_CUTOFF] == 1.0
    _lk, _program, grazing = _program_inputs("n.l = 0")
    assert float(np.dot(grazing[S.NORMAL], np.subtract(grazing[S.LIGHT_POSITION], grazing[S.POSITION]))) == 0.0
    _lk, _program, opposite = _program_inputs("shininess 0 at a zero half vector")
    assert np.all(np.add(opposite[S.TO_LIGHT], opposite[S.VIEW]) == 0.0) and opposite[S.SHININESS] == 0.0
    _lk, _program, on = _program_inputs("light on the surface, no attenuation")
    assert on[S.LIGHT_POSITION] == on[S.POSITION] and on[S.CONSTANT] == 0.0
    assert math.isclose(lighting.ATTENUATION_FLOOR, 1e-6)


def test_mesa_leaves_the_exact_cone_edge_out(ff):
    """GL 2.1 (section 2.14.1) lights a point whose spot cosine equals
    cos(cutoff); Mesa's fixed-function program compares with SLT
    (cutoff < cos), so it leaves that point dark.  The backends here follow
    the specification; the Mesa comparisons count such points apart."""
    reason = mesa_gl.available()
    if reason:
        pytest.skip(reason)
    assert np.all(_mesa_colour("spot cone edge") == 0.0)
    assert np.abs(_oracle("spot cone edge", None) - CASES["spot cone edge"][-1]).max() <= 1e-12
