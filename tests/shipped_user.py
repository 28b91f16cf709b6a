"""A script user's process: the bpy module, the extension installed from
its zip as the README's headless snippet does, and nothing of this
checkout's tools (devtools, oracle) loaded.  Run by tests/test_shipped.py:

    python tests/shipped_user.py ZIP WORKDIR [--no-oslquery]

It saves Blender's startup scene with Fixed Function on its Material, runs
the shipped batch job (``blender -c fixed_function``'s) on it once with
``--shading osl`` and once with ``--shading svm``, and prints one JSON line:
each job's summary, whether the OSL run's material feeds Cycles from a
compiled Script node, and the largest difference between the two images.
``--no-oslquery`` makes ``import oslquery`` fail, as in a build without the
OSL compiler's Python module.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def main(package: Path, workdir: Path, no_oslquery: bool = False) -> dict:
    """The two jobs' summaries and what the OSL one built."""
    if no_oslquery:
        sys.modules["oslquery"] = None  # type: ignore[assignment] - import oslquery raises ImportError
    os.environ["BLENDER_USER_RESOURCES"] = str(workdir / "user")  # read when bpy is imported
    try:
        import OpenImageIO  # noqa: F401 - a script user may have PyPI's: it must stay the one imported
    except ImportError:
        pass
    import bpy
    import numpy as np

    result = bpy.ops.extensions.package_install_files(filepath=str(package), repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}, result
    from bl_ext.user_default.fixed_function.addon import batch
    bpy.ops.wm.read_homefile()
    bpy.data.materials["Material"].fixed_function.enabled = True
    blend = workdir / "job.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out: dict = {"loaded": sorted(m for m in sys.modules if m.split(".")[0] in ("devtools", "oracle", "tests"))}
    images = {}
    for shading in ("osl", "svm"):
        image, summary = workdir / f"{shading}.exr", workdir / f"{shading}.json"
        status = batch.main([str(blend), "--engine", "CYCLES", "--shading", shading, "--resolution", "48x48",
                             "-o", str(image), "--json", str(summary)])
        out[shading] = {"status": status, "summary": json.loads(summary.read_text())}
        tree = bpy.data.materials["Material"].node_tree
        surface = tree.get_output_node("CYCLES").inputs["Surface"].links
        source = surface[0].from_node if surface else None
        out[shading]["cycles_from"] = source.bl_idname if source else None
        out[shading]["compiled"] = bool(source and source.bl_idname == "ShaderNodeScript" and "Lit" in source.outputs)
        loaded = bpy.data.images.load(str(image))
        images[shading] = np.array(loaded.pixels[:], dtype=np.float64)
        bpy.data.images.remove(loaded)
    out["max_difference"] = float(np.abs(images["osl"] - images["svm"]).max())
    out["lit"] = float(images["svm"].reshape(-1, 4)[:, :3].max())
    out["OpenImageIO"] = getattr(sys.modules.get("OpenImageIO"), "__file__", None)
    return out


if __name__ == "__main__":
    result = main(Path(sys.argv[1]), Path(sys.argv[2]), no_oslquery="--no-oslquery" in sys.argv[3:])
    print("RESULT " + json.dumps(result), flush=True)
