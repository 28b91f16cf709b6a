"""Batch-render .blend files or example scenes with fixed-function lighting.

    python render.py SCENE [options]

SCENE is a .blend file or an example name (--list shows them).  The
extension is built from this checkout and installed into a throw-away
user folder first, so nothing of the machine's Blender setup is touched.

Output: --output is a path pattern; '#' runs become the zero-padded frame
number (out/frame_####.png), and a pattern without '#' gets _#### added for
frame ranges.  Finished frames are kept when a run is interrupted;
--skip-existing resumes.  Errors print one line and exit with status 2
(130 when interrupted).
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples"))

FORMATS = {"png": ".png", "exr": ".exr"}


class BatchError(Exception):
    """A problem with the job itself: one line for the user, exit status 2."""


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="render.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", nargs="?", help=".blend file or example scene name")
    parser.add_argument("--list", action="store_true", help="list example scenes and material presets")
    parser.add_argument("-o", "--output", default="out/render/frame_####", help="output path pattern")
    parser.add_argument("--format", choices=sorted(FORMATS), default="png",
                        help="png (8-bit sRGB) or exr (float, linear)")
    parser.add_argument("--materials", default="all",
                        help="'all' or comma-separated material names to light with fixed-function lighting")
    parser.add_argument("--convert-principled", action="store_true",
                        help="first set those materials' GL colours from their Principled BSDF")
    parser.add_argument("--preset", help="give those materials a classic OpenGL material (see --list)")
    parser.add_argument("--engine", choices=("CYCLES", "EEVEE"), help="render engine (default: the file's)")
    parser.add_argument("--resolution", type=_resolution, help="WIDTHxHEIGHT (default: the file's)")
    parser.add_argument("--samples", type=int, help="samples per pixel (default: the file's)")
    frames = parser.add_mutually_exclusive_group()
    frames.add_argument("--frame", type=int, help="render this frame (default: the current frame)")
    frames.add_argument("--frames", type=_frame_range, help="render frames START-END")
    parser.add_argument("--skip-existing", action="store_true", help="skip frames whose output exists")
    parser.add_argument("--check", action="store_true",
                        help="compare each frame with the float64 oracle and print its max and RMS error "
                             "(renders with the comparison settings: 1 sample at pixel centres)")
    parser.add_argument("--json", metavar="PATH", help="write a JSON summary ('-' for standard output)")
    return parser.parse_args(argv)


def _resolution(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}")
    return int(match[1]), int(match[2])


def _frame_range(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(-?\d+)-(-?\d+)", text)
    if not match or int(match[1]) > int(match[2]):
        raise argparse.ArgumentTypeError(f"expected START-END, got {text!r}")
    return int(match[1]), int(match[2])


def output_path(pattern: str, frame: int, extension: str, many: bool) -> Path:
    if "#" not in pattern and many:
        pattern += "_####"
    path = re.sub(r"#+", lambda m: f"{frame:0{len(m.group())}d}", pattern)
    return Path(path if path.endswith(extension) else path + extension)


def check_writable(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path.parent, prefix=".ff-write-test-", delete=True)
        probe.close()
    except OSError as error:
        raise BatchError(f"cannot write to {path.parent}: {error.strerror or error}") from None


def progress(done: int, total: int, frame: int, seconds: float, stream=sys.stderr) -> None:
    width = 24
    filled = width * done // max(total, 1)
    end = "\n" if done == total or not stream.isatty() else "\r"
    stream.write(f"[{'#' * filled}{'-' * (width - filled)}] {done}/{total} frame {frame}: {seconds:.2f} s{end}")
    stream.flush()


def load_scene(name: str):
    """Open a .blend file or build an example scene; returns the scene."""
    import bpy
    from devtools import harness
    if name.endswith(".blend"):
        path = Path(name)
        if not path.is_file():
            raise BatchError(f"no such file: {name}")
        try:
            bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
        except RuntimeError as error:
            raise BatchError(f"cannot open {name}: {str(error).strip().splitlines()[-1]}") from None
        return bpy.context.scene
    import scenes as examples
    if name not in examples.SCENES:
        raise BatchError(f"unknown example {name!r}; examples: {', '.join(examples.SCENES)}")
    scene = harness.new_scene()
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = 256, 256
    examples.SCENES[name](scene)
    return scene


def choose_materials(scene, names: str) -> list:
    used = {s.material for o in scene.objects for s in getattr(o, "material_slots", ()) if s.material}
    if names == "all":
        return sorted(used, key=lambda m: m.name)
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    by_name = {m.name: m for m in used}
    missing = [n for n in wanted if n not in by_name]
    if missing:
        raise BatchError(f"no material named {', '.join(map(repr, missing))} in scene {scene.name!r}; "
                         f"materials: {', '.join(sorted(by_name)) or 'none'}")
    return [by_name[n] for n in wanted]


def prepare(scene, args) -> list:
    from bl_ext.user_default.fixed_function.addon import material_setup
    from bl_ext.user_default.fixed_function.core import presets
    if scene.camera is None:
        raise BatchError(f"scene {scene.name!r} has no camera")
    materials = choose_materials(scene, args.materials)
    if args.preset:
        try:
            presets.preset(args.preset)
        except KeyError as error:
            raise BatchError(error.args[0]) from None
    for material in materials:
        if args.convert_principled:
            params = material_setup.principled_params(material)
            if params is not None:
                material_setup.apply_params(material, params)
        if args.preset:
            material_setup.apply_preset(material, args.preset)
        material.fixed_function.enabled = True
    if args.engine:
        scene.render.engine = "CYCLES" if args.engine == "CYCLES" else "BLENDER_EEVEE"
    if args.resolution:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100
    if args.samples:
        scene.cycles.samples = scene.eevee.taa_render_samples = args.samples
    if args.check:
        from devtools import harness
        harness.configure_exact_render(scene, scene.render.resolution_x * scene.render.resolution_percentage // 100,
                                       scene.render.resolution_y * scene.render.resolution_percentage // 100,
                                       engine="EEVEE" if scene.render.engine != "CYCLES" else "CYCLES")
    return materials


def render_frame(scene, path: Path, fmt: str, check: bool, workdir: Path) -> dict:
    import bpy
    from devtools import harness
    if check:
        from devtools.compare import compare_render
        result = compare_render(scene, workdir / "check.exr", raycast=False)
        write_image(path, result["image"], fmt)
        return {"seconds": result["seconds"], "max_error": result["aov_max"], "rms_error": result["aov_rms"],
                "ambiguous_pixels": result["ambiguous"], "finite": result["finite"]}
    bpy.ops.fixed_function.sync()
    settings = scene.render.image_settings
    if fmt == "exr":
        settings.media_type = "IMAGE"
        settings.file_format, settings.color_depth = "OPEN_EXR", "32"
    else:
        settings.media_type = "IMAGE"
        settings.file_format, settings.color_depth, settings.color_mode = "PNG", "8", "RGBA"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return {"seconds": time.perf_counter() - start}


def write_image(path: Path, pixels, fmt: str) -> None:
    from devtools import images
    try:
        images.write_image(path, pixels, fmt)
    except IOError as error:
        raise BatchError(str(error)) from None


def run(args) -> tuple[int, dict]:
    extension = FORMATS[args.format]
    frames = list(range(args.frames[0], args.frames[1] + 1)) if args.frames else None
    many = frames is not None and len(frames) > 1
    first = output_path(args.output, frames[0] if frames else 0, extension, many)
    check_writable(first)
    if args.scene and args.scene.endswith(".blend") and not Path(args.scene).is_file():
        raise BatchError(f"no such file: {args.scene}")
    from devtools import harness
    workdir = Path(tempfile.mkdtemp(prefix="ff-batch-"))
    harness.load_extension(workdir)
    if args.list:
        import scenes as examples
        from bl_ext.user_default.fixed_function.core.presets import PRESETS
        print("examples:", ", ".join(examples.SCENES))
        print("presets:", ", ".join(PRESETS))
        return 0, {}
    if not args.scene:
        raise BatchError("no scene given (a .blend file or an example name; --list shows them)")
    scene = load_scene(args.scene)
    materials = prepare(scene, args)
    if frames is None:
        frames = [args.frame if args.frame is not None else scene.frame_current]
    summary = {"scene": args.scene, "engine": scene.render.engine, "materials": [m.name for m in materials],
               "resolution": [scene.render.resolution_x, scene.render.resolution_y], "frames": []}
    done = 0
    stop = StopRequest()
    with stop:
        for frame in frames:
            if stop.signal is not None:
                break
            path = output_path(args.output, frame, extension, many)
            if args.skip_existing and path.exists():
                summary["frames"].append({"frame": frame, "path": str(path), "skipped": True})
                done += 1
                continue
            scene.frame_set(frame)
            entry = {"frame": frame, "path": str(path), **render_frame(scene, path, args.format, args.check, workdir)}
            summary["frames"].append(entry)
            done += 1
            if args.check:
                print(f"frame {frame}: max error {entry['max_error']:.2e}, RMS {entry['rms_error']:.2e}", flush=True)
            if len(frames) > 1:
                progress(done, len(frames), frame, entry["seconds"])
    if stop.signal is not None and done < len(frames):
        summary["interrupted"] = True
        sys.stderr.write(f"\ninterrupted after {done} of {len(frames)} frames; finished frames are kept "
                         f"(rerun with --skip-existing to resume)\n")
        return 130, summary
    return 0, summary


class StopRequest:
    """Ctrl-C or SIGTERM ends the job after the frame being rendered (a
    KeyboardInterrupt raised inside Blender's render callback is swallowed
    there, so the signal only sets a flag checked between frames)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signal = None
        self._previous = {}

    def _handle(self, signum, _frame):
        self.signal = signum

    def __enter__(self):
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        status, summary = run(args)
    except BatchError as error:
        sys.stderr.write(f"render.py: error: {error}\n")
        return 2
    if args.json and summary:
        text = json.dumps(summary, indent=2)
        if args.json == "-":
            print(text)
        else:
            try:
                Path(args.json).write_text(text + "\n")
            except OSError as error:
                sys.stderr.write(f"render.py: error: cannot write {args.json}: {error.strerror}\n")
                return 2
    return status


if __name__ == "__main__":
    sys.exit(main())
