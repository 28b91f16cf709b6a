"""``render.py --check`` on files as users have them: Blender's startup
scene, files in the EXR layout older Blenders write, imported glTF, frames
with nothing to compare, engines and cameras the oracle has no model of,
frames over the bound, and the OSL backend measured on its own image.
Each runs render.py as a process, as a user does."""

import json
import math
import sys
import textwrap

import bpy
import numpy as np
import pytest

from conftest import ROOT
from devtools import harness
from test_batch import own_lines, read, run


def _startup(engine="CYCLES", size=(48, 36)):
    """Blender's startup scene (Cube, Light, Camera, "Material"), with the
    startup Material lit by fixed-function lighting."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y = size
    material = bpy.data.materials["Material"]
    material.fixed_function.specular, material.fixed_function.shininess = (1.0, 1.0, 1.0), 12.0
    material.fixed_function.enabled = True
    return scene


def _save(tmp_path, name):
    path = tmp_path / name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _checked(tmp_path, path, *args):
    result = run(path, "--check", "-o", tmp_path / "out" / "f.exr", "--json", "-", *args, cwd=tmp_path)
    assert "internal error" not in result.stderr and "Traceback" not in result.stderr, result.stderr
    summary = json.loads(result.stdout) if result.stdout.strip() else None
    return result, summary


# --------------------------------------------------------------------------
# Older files: the single-part EXR layout


def test_both_exr_layouts_read_the_same_passes(tmp_path):
    """A multilayer EXR as one part per pass (5.0's default) and as one part
    of layer.pass.channel channels (``use_exr_interleave``, on in files saved
    by older Blenders) read into the same passes."""
    scene = _startup()
    from devtools import compare
    compare.add_geometry_aovs(scene)
    harness.configure_exact_render(scene, 24, 18)
    layouts = {}
    for interleaved in (False, True):
        scene.render.image_settings.use_exr_interleave = interleaved
        layouts[interleaved], _ = harness.render_passes(scene, tmp_path / f"layout_{interleaved}.exr")
    assert sorted(layouts[True]) == sorted(layouts[False]) and "ViewLayer.Combined" in layouts[True]
    for name, pixels in layouts[False].items():
        assert np.array_equal(layouts[True][name], pixels), name
    assert layouts[True]["ViewLayer.Combined"][..., 3].max() == 1.0  # the cube covers pixels
