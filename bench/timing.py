"""The benchmark's scenes and timing, shared by ``run.py`` and
``shade_models.py``: each measured render beside a render of its floor (the
same scene with one constant Emission material) in the same process, as a
ratio to it, and the float64 oracle's reference image of a scene.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np

from devtools import harness

REFERENCE_GRID = 8  # oracle sub-samples per pixel axis


class Bench:
    def __init__(self, repeats: int, workdir: Path):
        import bpy
        self.bpy = bpy
        self.repeats = repeats
        self.workdir = workdir
        self._references: dict = {}
        self._count = 0

    # ----------------------------------------------------------- scenes
    def scene(self, lights: int = 8, resolution: int = 128, model: str = "BLINN_PHONG", spp: int = 1,
              engine: str = "CYCLES", culling: float = 0.0, far_lights: bool = False, specular: float = 0.8,
              specialize: bool = True, animated: bool = False, osl: bool = False):
        from devtools import scenes
        bpy = self.bpy
        scene = harness.new_scene()
        scene.fixed_function.cull_threshold = culling
        scene.fixed_function.specialize = specialize
        scenes.add_camera(scene, location=(0.0, -7.0, 2.5), target=(0.0, 0.0, 0.2), lens=40)
        mat = scenes.ff_material("Bench", model=model, diffuse=(0.7, 0.5, 0.3), specular=(specular,) * 3,
                                 shininess=32.0)
        scenes.add_sphere(scene, mat, location=(0.0, 0.0, 0.5), segments=32, rings=16)
        scenes.add_plane(scene, mat, location=(0.0, 0.0, -0.5), size=6.0, subdivisions=4)
        rng = np.random.default_rng(1)
        for i in range(lights):
            angle = 2 * math.pi * i / lights
            radius = rng.uniform(6.0, 60.0) if far_lights else 3.0
            colour = tuple(rng.uniform(0.3, 1.0, 3) / max(1.0, lights / 4.0))
            scenes.add_light(scene, "POINT", location=(radius * math.cos(angle), radius * math.sin(angle), 2.5),
                             name=f"L{i:02d}", color=colour, quadratic_attenuation=0.05 if not far_lights else 0.5,
                             ambient=(0.05, 0.05, 0.05))
        if animated:  # keyframes on every number the lighting reads: all of them driven
            for frame in (1, 10):
                for path in ("diffuse", "specular", "shininess", "ambient"):
                    mat.fixed_function.keyframe_insert(path, frame=frame)
                for obj in scene.objects:
                    if obj.type == "LIGHT":
                        obj.data.keyframe_insert("color", frame=frame)
                        obj.data.fixed_function.keyframe_insert("quadratic_attenuation", frame=frame)
        harness.configure_exact_render(scene, resolution, resolution, engine=engine, samples=spp)
        if spp > 1:  # anti-aliasing: samples spread over the whole pixel
            scene.cycles.filter_width = 1.0
            scene.render.filter_size = 1.0
        scene.eevee.taa_render_samples = spp
        scene.cycles.shading_system = osl
        start = time.perf_counter()
        bpy.ops.fixed_function.sync()
        self.sync_seconds = time.perf_counter() - start  # the first sync: builds (and compiles) everything
        return scene

    def reference(self, scene, key) -> np.ndarray:
        if key not in self._references:
            from devtools import oracle_adapter
            self._references[key] = oracle_adapter.oracle_scene(scene).render(REFERENCE_GRID)[0]
        return self._references[key]

    # ----------------------------------------------------------- timing
    def _render(self, scene) -> tuple[np.ndarray, float]:
        self._count += 1
        passes, seconds = harness.render_passes(scene, self.workdir / f"r{self._count % 8}.exr")
        return harness.combined(passes), seconds

    def _with_floor_material(self, scene):
        bpy = self.bpy
        floor = bpy.data.materials.get("Floor") or bpy.data.materials.new("Floor")
        tree = floor.node_tree
        tree.nodes.clear()
        emission = tree.nodes.new("ShaderNodeEmission")
        emission.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
        out = tree.nodes.new("ShaderNodeOutputMaterial")
        tree.links.new(emission.outputs[0], out.inputs["Surface"])
        saved = [(slot, slot.material) for o in scene.objects for slot in getattr(o, "material_slots", ())]
        return floor, saved

    def timed(self, scene, first_is_compile: bool = False, keep_times: bool = False) -> dict:
        """Median seconds of the scene and of its floor, interleaved."""
        floor, saved = self._with_floor_material(scene)
        times, floor_times, image = [], [], None
        warm = {}
        for phase in ("scene", "floor"):  # first renders compile shaders: timed apart
            self._set_floor(saved, floor, phase == "floor")
            image_i, seconds = self._render(scene)
            warm[phase] = seconds
            if phase == "scene":
                image = image_i
        for _ in range(self.repeats):
            self._set_floor(saved, floor, False)
            times.append(self._render(scene)[1])
            self._set_floor(saved, floor, True)
            floor_times.append(self._render(scene)[1])
        self._set_floor(saved, floor, False)
        median, floor_median = statistics.median(times), statistics.median(floor_times)
        result = {"seconds": median, "floor_seconds": floor_median, "ratio": median / floor_median, "image": image}
        if keep_times:  # every timed render, in order: bench/check.py takes the fastest of each
            result.update(times=times, floor_times=floor_times)
        if first_is_compile:
            result["compile_seconds"] = max(0.0, warm["scene"] - median)
            result["floor_compile_seconds"] = max(0.0, warm["floor"] - floor_median)
        return result

    @staticmethod
    def _set_floor(saved, floor, on: bool) -> None:
        for slot, material in saved:
            slot.material = floor if on else material

    def measure(self, label: str, group: str, ref_key, **scene_args) -> dict:
        scene = self.scene(**scene_args)
        timing = self.timed(scene, first_is_compile=scene_args.get("engine") == "EEVEE")
        reference = self.reference(scene, ref_key)
        err = np.abs(timing.pop("image")[..., :3] - reference)
        row = {"label": label, "group": group, **scene_args, **timing,
               "max_error": float(err.max()), "rms_error": float(np.sqrt(np.mean(err ** 2)))}
        print(f"  {group:12s} {label:28s} ratio {row['ratio']:6.3f}  max {row['max_error']:.2e}  "
              f"rms {row['rms_error']:.2e}", flush=True)
        return row


def ring_lit_sphere(scene, tessellation: tuple[int, int], lights: int, shade_model: str = "PIXEL"):
    """The benchmarks' sphere ("Bench": Blinn-Phong with a sharp highlight,
    the hardest case for Gouraud) lit by ``lights`` point lights on a ring
    around it (L00, L01, ...: the same colours for the same count); the
    sphere object."""
    from devtools import scenes
    material = scenes.ff_material("Bench", model="BLINN_PHONG", diffuse=(0.7, 0.5, 0.3), specular=(0.8,) * 3,
                                  shininess=32.0, shade_model=shade_model)
    sphere = scenes.add_sphere(scene, material, segments=tessellation[0], rings=tessellation[1])
    rng = np.random.default_rng(1)
    for i in range(lights):
        angle = 2.0 * math.pi * i / lights
        colour = tuple(rng.uniform(0.3, 1.0, 3) / max(1.0, lights / 4.0))
        scenes.add_light(scene, "POINT", location=(3.0 * math.cos(angle), 3.0 * math.sin(angle) - 1.0, 2.0),
                         name=f"L{i:02d}", color=colour, quadratic_attenuation=0.05, ambient=(0.05, 0.05, 0.05))
    return sphere


def many_materials_scene(count: int = 100, lights: int = 8):
    """The sync benchmark's scene: ``count`` spheres, each with its own
    fixed-function material (M000, M001, ...), and ``lights`` point, spot
    and sun lights, every material built before the lights came (so a sync
    rebuilds them all)."""
    from devtools import scenes
    scene = harness.new_scene()
    scene.fixed_function.cull_threshold = 0.0
    scenes.add_camera(scene, location=(0.0, -40.0, 5.0))
    for i in range(count):
        mat = scenes.ff_material(f"M{i:03d}", specular=(0.5, 0.5, 0.5), shininess=float(i + 1))
        scenes.add_sphere(scene, mat, location=((i % 10) * 2.5 - 11.0, 0.0, (i // 10) * 2.5 - 11.0),
                          segments=8, rings=4, name=f"S{i:03d}")
    for i in range(lights):
        scenes.add_light(scene, ("POINT", "SPOT", "SUN")[i % 3], location=(i * 3.0 - 10.0, -8.0, 6.0),
                         name=f"L{i}", quadratic_attenuation=0.01)
    return scene
