"""Build, install and drive the extension the way an artist's Blender does.

``load_extension()`` must run before anything imports bpy: it points
BLENDER_USER_RESOURCES at a throw-away folder, builds the zip with
Blender's own extension tool, installs it from that zip and returns the
installed module (``bl_ext.user_default.fixed_function``).
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
MODULE = "bl_ext.user_default.fixed_function"


def extension_tool() -> Path:
    """Blender's extension tool inside the installed bpy module, found
    without importing bpy (BLENDER_USER_RESOURCES must be set first): the
    module keeps its scripts in one version folder (``bpy/5.0/``,
    ``bpy/5.2/``); should there be several, the installed distribution's
    major.minor picks it."""
    import importlib.metadata
    import importlib.util
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise RuntimeError("the bpy module is not installed (pip install -r requirements.txt)")
    package = Path(spec.origin).parent
    tool = Path("scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
    found = sorted(package.glob(f"[0-9]*.[0-9]*/{tool.as_posix()}"))
    if len(found) == 1:
        return found[0]
    try:
        version = ".".join(importlib.metadata.version("bpy").split(".")[:2])
    except importlib.metadata.PackageNotFoundError:
        version = None
    if version is not None and (package / version / tool).is_file():
        return package / version / tool
    raise RuntimeError(f"no single version folder with {tool} in {package} "
                       f"(found {[str(p.relative_to(package)) for p in found]}, distribution {version})")


def run_extension_tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(extension_tool()), *args], capture_output=True, text=True)


def build_zip(output_dir: Path) -> Path:
    output_dir.mkdir(parents=True, exist_ok=True)
    result = run_extension_tool("build", "--source-dir", str(ROOT), "--output-dir", str(output_dir))
    if result.returncode != 0:
        raise RuntimeError(f"extension build failed:\n{result.stdout}\n{result.stderr}")
    zips = sorted(output_dir.glob("fixed_function-*.zip"))
    if not zips:
        raise RuntimeError(f"extension build wrote no zip:\n{result.stdout}")
    return zips[-1]


def load_extension(workdir: Path | None = None):
    """Build, install and enable the extension in a fresh user folder."""
    if "bpy" in sys.modules and MODULE in sys.modules:
        return sys.modules[MODULE]
    workdir = Path(workdir or tempfile.mkdtemp(prefix="ff-user-"))
    if "bpy" in sys.modules and "BLENDER_USER_RESOURCES" not in os.environ:
        raise RuntimeError("load_extension() must run before bpy is imported")
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(workdir / "user"))
    install_zip(build_zip(workdir / "dist"), MODULE)
    return importlib.import_module(MODULE)


def install_zip(package: Path, module: str) -> None:
    """Install and enable an extension's zip; RuntimeError unless ``module``
    is then enabled: Blender 4.5 returns {'FINISHED'} for a package it
    refused (a manifest's ``blender_version_min`` above it), printing why
    only, so a failed install would be seen later, as a failed import."""
    import bpy
    try:
        result = bpy.ops.extensions.package_install_files(filepath=str(package), repo="user_default",
                                                          enable_on_install=True)
    except RuntimeError as error:
        result = str(error).strip()
    if result != {"FINISHED"} or module not in bpy.context.preferences.addons:
        raise RuntimeError(f"installing {package.name} on Blender {bpy.app.version_string} failed: "
                           f"{result}, {module} not enabled (Blender's message is above)")


def exit_process(status: int) -> None:
    """End a process that imported bpy with ``status``.  Blender 4.5's bpy
    module can hang in its exit handlers (its file-closing thread and its
    global state wait on each other), so there the process ends without
    them, its output flushed first; later Blenders exit as usual."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and bpy.app.version < (5, 0, 0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


def new_scene():
    """An empty file (installed extensions stay enabled)."""
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


def configure_exact_render(scene, width: int, height: int, engine: str = "CYCLES", samples: int = 1) -> None:
    """The add-on's own fixed-function render settings (no adaptive
    sampling, denoising or bounces, Standard view, High Quality Normals),
    with what the oracle comparison adds: the box filter of 0.01 px at any
    sample count (callers spreading samples widen it themselves), each
    render reading the scene afresh, transparent film, black world and
    plain linear float output."""
    import bpy
    from bl_ext.user_default.fixed_function.addon import compat, render_settings
    scene.render.engine = "CYCLES" if engine == "CYCLES" else compat.EEVEE
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.cycles.device = "CPU"
    render_settings.apply(scene, samples)
    scene.cycles.filter_width = render_settings.CENTRE_FILTER_WIDTH
    scene.render.filter_size = 0.0
    scene.render.use_persistent_data = False
    scene.render.film_transparent = True  # alpha 0 exactly where nothing was hit
    if scene.world is None:
        scene.world = bpy.data.worlds.new("Black")
    scene.world.color = (0.0, 0.0, 0.0)
    settings = scene.render.image_settings
    compat.set_image_format(settings, "OPEN_EXR_MULTILAYER")
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"


#: The order of a pass's channels, whatever order a file stores them in.
CHANNEL_ORDER = {name: index for index, name in enumerate("RGBAXYZWUV")}


def read_exr_passes(path: Path) -> dict[str, np.ndarray]:
    """Every pass of a multilayer EXR, by layer.pass name, as float arrays
    (H, W, C) with row 0 at the top.  Both layouts Blender writes: one part
    per pass (the default), and one part holding every pass as channels
    named layer.pass.channel (``use_exr_interleave``, which files saved by
    Blender before 5.0 have on)."""
    import OpenImageIO as oiio
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise IOError(f"cannot open {path}: {oiio.geterror()}")
    passes = {}
    try:
        sub = 0
        while image.seek_subimage(sub, 0):
            spec = image.spec()
            pixels = np.asarray(image.read_image(sub, 0, 0, spec.nchannels, "float"))
            pixels = pixels.reshape(spec.height, spec.width, spec.nchannels)
            name = spec.get_string_attribute("name")
            if name:
                passes[name] = pixels
            else:
                passes.update(_split_channels(pixels, list(spec.channelnames)))
            sub += 1
    finally:
        image.close()
    return passes


def _split_channels(pixels: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """One part's channels grouped into passes by their layer.pass prefix
    (a name without a dot is a pass of its own), each in RGBA / XYZW order."""
    grouped: dict[str, list[tuple[int, int]]] = {}
    for index, name in enumerate(names):
        prefix, dot, channel = name.rpartition(".")
        key = prefix if dot else name
        grouped.setdefault(key, []).append((CHANNEL_ORDER.get(channel, len(CHANNEL_ORDER)), index))
    return {key: pixels[..., [index for _order, index in sorted(channels)]] for key, channels in grouped.items()}


def render_passes(scene, path: Path) -> tuple[dict[str, np.ndarray], float]:
    """Render ``scene`` to a multilayer EXR at ``path``; passes and seconds.
    With a pixel aspect other than 1 the passes go into one part of the
    file: Blender 5.0 writes one part per pass with clashing pixel aspect
    attributes, and OpenEXR refuses that file (the render fails)."""
    import bpy
    from bl_ext.user_default.fixed_function.addon import compat
    render = scene.render
    if render.pixel_aspect_x != render.pixel_aspect_y:
        compat.set_exr_interleave(render.image_settings, True)
    render.filepath = str(path)
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    seconds = time.perf_counter() - start
    return read_exr_passes(path), seconds


def layer_passes(passes: dict[str, np.ndarray], layer: str | None) -> dict[str, np.ndarray]:
    """The passes of view layer ``layer`` (all of them for None)."""
    return passes if layer is None else {k: v for k, v in passes.items() if k.startswith(layer + ".")}


def combined(passes: dict[str, np.ndarray]) -> np.ndarray:
    key = next(k for k in passes if k.endswith("Combined"))
    return passes[key]
