"""The lighting plan against the oracle, with no Blender.

Every backend is emitted from ``core.plan``; here the plan itself, run by
its NumPy primitive table, is measured against the float64 oracle (written
apart, in ``oracle/``): per pixel for every model, viewer, sidedness,
texture mode, colour-material mode and separate specular, and per vertex
for the colours a vertex carries (front, back, specular sums apart).
"""

from __future__ import annotations

import itertools
from dataclasses import replace
import math

import numpy as np
import pytest

import oracle
from core import plan
from core.lighting import (MODELS, LightParams, MaterialParams, SceneParams, light_frame, material_key,
                           separate_specular)
from core.sockets import S
from oracle import vertex

COUNT = 500
CAMERA = np.array([[1.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, -8.0], [0.0, 1.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0]])


def _lights(rng) -> list[LightParams]:
    lights = []
    for index, kind in enumerate(("POINT", "SPOT", "DIRECTIONAL", "SPOT", "POINT")):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        x = np.cross(axis, (0.3, 0.5, 0.7))
        x /= np.linalg.norm(x)
        matrix = np.eye(4)
        matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3] = x, np.cross(axis, x), axis, rng.normal(size=3) * 3
        lights.append(LightParams(
            name=f"l{index}", kind=kind, space="CAMERA" if index == 4 else "WORLD", ambient=(0.05, 0.1, 0.02),
            diffuse=tuple(rng.random(3)), specular=tuple(rng.random(3)), constant_attenuation=0.5,
            linear_attenuation=0.1 * index, quadratic_attenuation=0.05, spot_cutoff=0.6 if kind == "SPOT" else math.pi,
            spot_exponent=3.0 * (index % 2) if kind == "SPOT" else 0.0, matrix=tuple(map(tuple, matrix))))
    return lights


def _inputs(key, material, lights, scene, points, normals, colour=None, texture=None) -> dict:
    """The program's inputs as a renderer supplies them: the surface, the
    lights' frames, and the plan's numbers."""
    inputs = {plan.number_input(*k): v for k, v in plan.numbers(key, material, lights, scene).items()}
    inputs.update({S.POSITION: points, S.NORMAL: normals, S.EYE: CAMERA[:3, 3], S.VIEW_AXIS: CAMERA[:3, 2]})
    if colour is not None:
        inputs[S.CURRENT_COLOR] = colour
    if texture is not None:
        inputs[S.TEXTURE_COLOR], inputs[S.TEXTURE_ALPHA] = texture[:, :3], texture[:, 3]
    by_name = {light.name: light for light in lights}
    for stage in (plan.SHADE, plan.VERTEX, plan.VERTEX_SPECULAR):
        for call in plan.material_program(key, stage).lights:
            position, axis = light_frame(by_name[call.light], CAMERA)
            inputs[plan.number_input(call.holder, S.LIGHT_POSITION)] = position
            inputs[plan.number_input(call.holder, S.TO_LIGHT)] = axis
            inputs[plan.number_input(call.holder, S.AXIS)] = axis
    return inputs


@pytest.mark.parametrize("model, local, two_sided", list(itertools.product(MODELS, (False, True), (False, True))))
def test_each_pixel_as_the_oracle_shades_it(model, local, two_sided):
    rng = np.random.default_rng(7)
    lights = _lights(rng)
    points, normals = rng.normal(size=(COUNT, 3)), rng.normal(size=(COUNT, 3))
    back = rng.random(COUNT) < 0.3
    colour, texture = rng.random((COUNT, 3)), rng.random((COUNT, 4))
    worst = 0.0
    for texture_mode, separate, colour_material in itertools.product(
            ("NONE", "MODULATE", "REPLACE", "DECAL", "ADD"), (False, True),
            ("NONE", "AMBIENT_AND_DIFFUSE", "SPECULAR", "EMISSION")):
        material = MaterialParams("m", model=model, ambient=(0.2, 0.3, 0.1), diffuse=(0.7, 0.5, 0.4),
                                  specular=(0.9, 0.8, 0.7), emission=(0.05, 0.0, 0.1), shininess=17.0,
                                  texture_mode=texture_mode, color_material=colour_material)
        scene = SceneParams(local_viewer=local, two_sided=two_sided, separate_specular=separate)
        key = material_key(material, lights, scene)
        unit = oracle.normalize(normals)
        lit_normals = np.where(back[:, None], -unit, unit) if two_sided else unit
        got = plan.evaluate(plan.material_program(key).program,
                            _inputs(key, material, lights, scene, points, lit_normals, colour, texture))
        expected = oracle.shade(points, normals, back, material, lights, scene, CAMERA, colour=colour,
                                texture=texture if texture_mode != "NONE" else None).colour
        worst = max(worst, float(np.abs(got - expected).max()))
    assert worst <= 1e-12


@pytest.mark.parametrize("model, local, two_sided", list(itertools.product(MODELS, (False, True), (False, True))))
def test_each_vertex_as_the_oracle_lights_it(model, local, two_sided):
    rng = np.random.default_rng(11)
    lights = _lights(rng)
    points, normals = rng.normal(size=(COUNT, 3)), rng.normal(size=(COUNT, 3))
    colour = rng.random((COUNT, 3))
    for separate, colour_material in itertools.product((False, True), ("NONE", "DIFFUSE", "AMBIENT")):
        material = MaterialParams("m", model=model, ambient=(0.2, 0.3, 0.1), diffuse=(0.7, 0.5, 0.4),
                                  specular=(0.9, 0.8, 0.7), emission=(0.05, 0.0, 0.1), shininess=17.0,
                                  color_material=colour_material)
        scene = SceneParams(local_viewer=local, two_sided=two_sided, separate_specular=separate)
        key = material_key(material, lights, scene)
        key = replace(key, separate_specular=separate_specular(material, scene))
        expected = vertex.corner_colours(points, normals, material, lights, scene, CAMERA, colour)
        inputs = _inputs(key, material, lights, scene, points, oracle.normalize(normals), colour)
        sides = 1 + two_sided
        stages = [(plan.VERTEX, (expected.front, expected.back))]
        if key.separate_specular:
            stages.append((plan.VERTEX_SPECULAR, (expected.front_specular, expected.back_specular)))
        for stage, wanted in stages:
            got = plan.evaluate_outputs(plan.material_program(key, stage, sides=sides).program, inputs)
            for side, expect in zip(got.values(), wanted):
                assert np.abs(side - expect).max() <= 1e-12, (stage, separate, colour_material)


def test_the_oracle_states_the_floor_the_add_on_uses():
    from core.lighting import ATTENUATION_FLOOR
    assert oracle.ATTENUATION_FLOOR == ATTENUATION_FLOOR


def test_a_program_holds_only_the_terms_its_key_needs():
    """A matte material under a sun computes no power, no view and no
    distance; a light that adds nothing is not in the program at all."""
    sun = LightParams("sun", kind="DIRECTIONAL", specular=(0.0, 0.0, 0.0))
    dark = LightParams("dark", kind="POINT", ambient=(0.0, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0),
                       specular=(0.0, 0.0, 0.0))
    key = material_key(MaterialParams("m"), [sun, dark], SceneParams())
    program = plan.material_program(key)
    assert [call.light for call in program.lights] == ["sun"]
    prims = {op.prim for call in program.lights for op in call.program.ops} | {op.prim for op in program.program.ops}
    assert not prims & {"pow", "length", "normalize", "reflect"}, prims
    assert S.VIEW_AXIS not in {i.name for i in program.program.inputs}


def test_a_light_is_its_pointers_shown_and_ordered_by_its_label():
    """Two lights whose labels read alike are two lights; a light keeps its
    identity through a rename; lights sort by label (stable across save
    and reload, where pointers change), and a key shows the label, so the
    digests stored in a file hold no pointer."""
    from core.identity import LightId
    one = LightId(123456781, (123456787,), name="Lamp", where="A / B")
    two = LightId(123456782, (123456785, 123456786), name="Lamp", where="A / B")
    assert one != two and len({one, two}) == 2 and one.label == two.label == str(two) == "Lamp @ A / B"
    assert LightId(123456781, (123456787,), name="Renamed") == one
    assert sorted([LightId(9, name="Key"), LightId(3, name="Fill"), two, one]) == [LightId(3), LightId(9), one, two]
    key = material_key(MaterialParams("m"), [LightParams(two), LightParams(LightId(3, name="Fill"))], SceneParams())
    assert [lk.name for lk in key.lights] == [two, LightId(3)]
    assert "'Lamp @ A / B'" in key.digest() and "12345678" not in key.digest()


def _blender_like(values: dict) -> dict:
    """Stand-ins for the material, light, scene and light object whose
    properties (by owner and path) hold ``values``."""
    from types import SimpleNamespace
    owners: dict = {}
    for prop, value in values.items():
        target = owners.setdefault(prop.owner, SimpleNamespace(fixed_function=SimpleNamespace()))
        *parents, leaf = prop.path.split(".")
        for parent in parents:
            target = getattr(target, parent)
        setattr(target, leaf, value)
    return owners


@pytest.mark.parametrize("color_material", ["NONE", "AMBIENT", "EMISSION", "AMBIENT_AND_DIFFUSE"])
@pytest.mark.parametrize("fog", ["LINEAR", "EXP2"])
def test_a_numbers_driver_computes_what_the_sync_writes(color_material, fog):
    """Each number as a driver computes it (its simple expression, run
    here as Python runs it, every property a variable) and as the sync
    computes it (the parameters read from the properties as scene_state
    reads them, then ``plan.numbers``) is the same float, for random
    property values: negative ones, NaN, equal fog start and end."""
    from core import expression
    rng = np.random.default_rng(7)
    lights = [LightParams("Spot", kind="SPOT", linear_attenuation=0.5, ambient=(0.1, 0.1, 0.1)),
              LightParams("Sun", kind="DIRECTIONAL", ambient=(0.2, 0.1, 0.0))]
    base = MaterialParams("M", specular=(0.5, 0.5, 0.5), alpha_test="GREATER", color_material=color_material)
    key = material_key(base, lights, SceneParams(fog_mode=fog, global_ambient=(0.1, 0.2, 0.3)))
    every = [p for table in expression.FIELDS.values() for expr in table.values() for p in expression.props(expr)]
    functions = {"min": min, "max": max, "cos": math.cos}
    checked = 0
    for trial in range(20):
        raw = {prop: tuple(float(v) for v in rng.uniform(-0.5, 3.0, prop.size)) if prop.size > 1
               else float(rng.choice([0.0, 1.0, 2.5, -0.5, math.nan])) if trial % 2 else float(rng.uniform(-1.0, 4.0))
               for prop in every}
        data = _blender_like(raw)

        def fields(owner: str, names=None, **ids):
            names = tuple(expression.FIELDS[owner] if names is None else names)
            return expression.properties_function(owner, names)(**ids)
        material = replace(base, **fields("material", material=data["material"]))
        scene = SceneParams(fog_mode=fog, **fields("scene", scene=data["scene"]))
        placed = [replace(light, **fields("light", None if light.kind == "SPOT" else [
            n for n in expression.FIELDS["light"] if not n.startswith("spot")], light=data["light"],
            visibility=data["visibility"])) for light in lights]
        written = plan.numbers(key, material, placed, scene)
        for where, number in plan.number_expressions(key).items():
            expanded = expression.expand(number.expr)
            reads = expression.props(expanded)
            names = {prop: f"v{i}" for i, prop in enumerate(reads)}
            value = written[where]
            for channel in range(3) if isinstance(value, tuple) else (-1,):
                text = expression.driver_text(expanded, names, channel)
                variables = {names[p]: raw[p][channel] if p.size > 1 else raw[p] for p in reads}
                if any(math.isnan(v) for v in variables.values()):
                    continue  # a driver reads NaN as it is; the sync reads it as the default
                driven = eval(text, {"__builtins__": {}, **functions}, variables)
                assert driven == (value[channel] if channel >= 0 else value), (where, text, variables)
                checked += 1
    assert checked > 200


def test_the_architecture_page_quotes_the_spot_cutoff_as_the_plan_states_it():
    """docs/dev/architecture.md gives the spot's cutoff cosine as the plan
    states it, its field and its driver: the texts the code makes."""
    from pathlib import Path

    from core import expression
    from core.lighting import LightKey, MaterialKey
    page = " ".join((Path(__file__).parent.parent / "docs" / "dev" / "architecture.md").read_text().split())
    spot = LightKey("Spot", "SPOT", "WORLD", False, False, True, False)
    key = MaterialKey("LAMBERT", False, False, True, False, (spot,))
    number = plan.number_expressions(key)[("L0", S.COS_CUTOFF)]
    expanded = expression.expand(number.expr)
    names = {prop: "abcd"[i] for i, prop in enumerate(expression.props(expanded))}
    for text in (expression.text(number.expr), expression.text(expression.FIELDS["light"]["spot_cutoff"]),
                 expression.driver_text(expanded, names)):
        assert f"`{text}`" in page
