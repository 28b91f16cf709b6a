"""Batch rendering with fixed-function lighting: the job behind
``blender -c fixed_function`` (shipped with the extension) and the
checkout's ``render.py`` (which adds example scenes and the oracle check
by subclassing :class:`Batch`).

Standard output carries only what a program reads (``--json -``,
``--list``, ``--help``): Blender writes its own lines from C to file
descriptor 1, so that descriptor points at standard error for the whole
job (``batch_process`` has the process's plumbing: output, signals,
progress).  Every failure is one line on standard error and an exit
status: 2 for a problem with the job (its input or output paths), 1 when
rendering failed, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence, TextIO

import bpy

from ..core import presets
from . import compat, material_setup, render_settings, scene_state, shading, sync
from .batch_process import (EXIT_INTERRUPTED, BlenderOutputToStderr, Cleaner, Interrupted, StopRequest, part_path,
                            peak_memory_mib, progress, remove_stale_parts, saved_lines, skipped_line)
from .engine import report as engine_report

FORMATS = {"png": ".png", "exr": ".exr"}
#: Extensions of image and movie formats the job does not write: an output
#: ending in one is refused (``-o q.jpg`` wrote ``q.jpg.png``); any other
#: ending is part of the name (``shot.010``).
OTHER_FORMATS = (".jpg", ".jpeg", ".tif", ".tiff", ".tga", ".bmp", ".webp", ".hdr", ".jp2", ".j2c", ".dpx",
                 ".cin", ".gif", ".avif", ".mp4", ".mkv", ".mov", ".avi", ".webm", ".ogv")
#: --engine: Blender's name for each (the Fixed Function engine reads the
#: settings itself: no sync per frame).
ENGINES = {"CYCLES": "CYCLES", "EEVEE": compat.EEVEE, "FIXED_FUNCTION": "FIXED_FUNCTION"}
#: Blender's frame range (MINAFRAME, MAXFRAME).
FRAME_LIMITS = (-1048574, 1048574)
EXIT_JOB, EXIT_FAILED = 2, 1


class BatchError(Exception):
    """One line for the user and the exit status: 2 for the job itself
    (input, output paths), 1 for a render or sync that failed."""

    def __init__(self, message: str, status: int = EXIT_JOB):
        super().__init__(message)
        self.status = status


# --------------------------------------------------------------------------
# Arguments


class _Parser(argparse.ArgumentParser):
    """Bad arguments are a :class:`BatchError`: one line, not usage text."""

    def error(self, message: str):
        raise BatchError(f"{message} (--help lists the options)")


#: The most samples --samples asks for: Cycles' limit, and the render
#: engine's (EEVEE's is larger), so every engine draws the number asked.
MAX_SAMPLES = 1 << 24


def _samples(text: str) -> int:
    if not re.fullmatch(r"\d+", text) or not 1 <= int(text) <= MAX_SAMPLES:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to {MAX_SAMPLES}, got {text!r}")
    return int(text)


def _resolution(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not match or not all(1 <= int(v) <= 65536 for v in match.groups()):
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT (1 to 65536 each), got {text!r}")
    return int(match[1]), int(match[2])


def _materials(text: str) -> str | list[str]:
    """'all', or the names of a comma-separated list (at least one)."""
    if text == "all":
        return text
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected 'all' or comma-separated material names, got {text!r}")
    return list(dict.fromkeys(names))


def _frame(text: str) -> int:
    if not re.fullmatch(r"-?\d+", text) or not FRAME_LIMITS[0] <= int(text) <= FRAME_LIMITS[1]:
        raise argparse.ArgumentTypeError(f"expected a frame from {FRAME_LIMITS[0]} to {FRAME_LIMITS[1]}, "
                                         f"got {text!r}")
    return int(text)


#: One item of --frames: a frame, or a range START-END (Blender's START..END too).
_FRAMES_ITEM = re.compile(r"\s*(-?\d+)\s*(?:(?:-|\.\.)\s*(-?\d+)\s*)?")
#: The most frames one job takes (a typo such as 1-10000000 is an error, not hours of frames).
MAX_FRAMES = 1 << 20


def parse_frames(text: str) -> list[int]:
    """--frames as render farms write it (Flamenco's frame chunks): a
    comma-separated list of frames and ranges, ``1-24``, ``7``,
    ``1-3,5``, ``1..3, 10`` (negative frames too: ``-2-0``); the frames
    in order, each once."""
    frames: set[int] = set()
    for item in text.split(","):
        match = _FRAMES_ITEM.fullmatch(item)
        if not match or (match[2] is not None and int(match[1]) > int(match[2])):
            raise argparse.ArgumentTypeError(f"expected frames such as 1-24, 7 or 1-3,5 (each range START <= END), "
                                             f"got {text!r}")
        first = _frame(match[1])
        last = first if match[2] is None else _frame(match[2])
        if len(frames) + last - first >= MAX_FRAMES:
            raise argparse.ArgumentTypeError(f"more than {MAX_FRAMES} frames in {text!r}")
        frames.update(range(first, last + 1))
    return sorted(frames)


def _join_values(argv: list[str]) -> list[str]:
    """``--frames -2-0`` as ``--frames=-2-0``: argparse takes a value
    starting with '-' for an option unless it reads as a plain number."""
    joined, rest = [], iter(argv)
    for arg in rest:
        if arg in ("--frames", "--frame"):
            value = next(rest, None)
            joined.append(arg if value is None else f"{arg}={value}")
        else:
            joined.append(arg)
    return joined


# --------------------------------------------------------------------------
# Paths


def frame_path(pattern: str, frame: int, extension: str, many: bool) -> Path:
    """The file of ``frame``: as in Blender, the last run of '#' in the file
    name becomes the frame number, zero-padded to its length
    (``f_####`` -> ``f_0012``, ``f_-0002``); a name without '#' gets
    ``_####`` before its extension for a frame range (``out/fixed.png`` ->
    ``out/fixed_0001.png``), and an empty name is the number alone.  The
    extension is added unless the name has it."""
    folder, name = os.path.split(pattern)
    if name.lower().endswith(extension):
        name = name[:-len(extension)]
    if not name:
        name = "####"
    elif many and "#" not in name:
        name += "_####"
    runs = list(re.finditer(r"#+", name))
    if runs:
        start, end = runs[-1].span()
        number = f"{'-' if frame < 0 else ''}{abs(frame):0{end - start}d}"
        name = name[:start] + number + name[end:]
    return Path(folder, name + extension)


def check_writable(path: Path, what: str) -> None:
    """Create ``path``'s folder and prove a file can be written there, so a
    job fails before it renders rather than after."""
    try:
        if path.is_dir():
            raise IsADirectoryError(21, "it is a folder")
        path.parent.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=path.parent, prefix=".ff-write-test-").close()
    except OSError as error:
        raise BatchError(f"cannot write {what} {path}: {error.strerror or error}") from None


def _write_text(path: Path, text: str) -> None:
    """Whole or not at all: a reader never sees half a summary."""
    part = part_path(path)
    try:
        part.write_text(text)
        os.replace(part, path)
    finally:
        with contextlib.suppress(OSError):
            part.unlink()


# --------------------------------------------------------------------------
# The job


def rendered_materials(scene: bpy.types.Scene) -> dict[str, bpy.types.Material]:
    """Every material the scene's rendering view layers render, by name:
    also those only instances and Geometry Nodes reach (the add-on's own
    account of what renders)."""
    found: dict[str, bpy.types.Material] = {}
    for layer in scene.view_layers:
        if layer.use:
            for material in scene_state.gather(scene, layer).users:
                found[material.name_full] = material
    return dict(sorted(found.items()))


class Batch:
    """The batch job.  Subclasses add scenes (:meth:`open_scene`), options
    (:meth:`add_arguments`), render settings (:meth:`configure`) and what a
    frame is (:meth:`render_frame`)."""

    prog = "blender -c fixed_function"
    name = "fixed_function"
    scene_help = ".blend file"
    list_help = "list the material presets"
    description = ("Render a .blend file with fixed-function lighting, by default with the fixed-function\n"
                   "render settings (one sample at pixel centres, no adaptive sampling, denoising or bounces,\n"
                   "persistent data, the Standard view transform); --keep-render-settings keeps the file's.")

    def __init__(self):
        self.summary: dict | None = None
        self.json_target: Path | str | None = None
        self.stdout: TextIO = sys.stdout
        self.partial: Path | None = None
        #: Removes the job's part files (and a subclass's temporary
        #: folders) when the process ends, even by SIGKILL.
        self.cleaner = Cleaner()
        self.frames: list[int] = []
        self.done = 0
        #: What the syncs reported the file cannot render right, each once
        #: (standard error and the JSON's ``warnings``).
        self.warnings: list[str] = []

    # -- hooks -------------------------------------------------------------

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Options beyond the shipped ones (none here)."""

    def listing(self) -> list[str]:
        """The lines ``--list`` prints."""
        return ["presets: " + ", ".join(presets.PRESETS)]

    def open_scene(self, name: str) -> bpy.types.Scene:
        """Open the .blend file ``name``; its scene."""
        path = Path(name)
        if path.suffix.lower() != ".blend":
            raise BatchError(f"not a .blend file: {name}")
        if not path.is_file():
            raise BatchError(f"no such file: {name}")
        try:
            bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
        except RuntimeError as error:
            raise BatchError(f"cannot open {name}: {_last_line(error)}") from None
        return bpy.context.scene

    def configure(self, scene: bpy.types.Scene, args: argparse.Namespace) -> None:
        """Render settings: the fixed-function ones unless the file's are kept."""
        if not args.keep_render_settings:
            render_settings.apply(scene, args.samples or 1)
        elif args.samples:
            scene.cycles.samples = scene.eevee.taa_render_samples = args.samples
            scene.fixed_function_render.samples = args.samples
        settings = scene.render.image_settings
        if args.format == "exr":
            compat.set_image_format(settings, "OPEN_EXR")
            settings.color_depth, settings.color_mode = "32", "RGBA"
        else:
            compat.set_image_format(settings, "PNG")
            settings.color_depth, settings.color_mode = "8", "RGBA"

    def summary_fields(self, scene: bpy.types.Scene, args: argparse.Namespace) -> dict:
        """What a subclass adds to the JSON summary (nothing here)."""
        return {}

    def render_frame(self, scene: bpy.types.Scene, frame: int, part: Path, args: argparse.Namespace) -> dict:
        """Render the current frame and write it to ``part`` (OSError when
        that fails); what the summary records of it."""
        start = time.perf_counter()
        try:
            bpy.ops.render.render(write_still=False, scene=scene.name)
        except RuntimeError as error:
            raise BatchError(f"frame {frame}: render failed: {_last_line(error)}", EXIT_FAILED) from None
        seconds = time.perf_counter() - start
        result = next(image for image in bpy.data.images if image.type == "RENDER_RESULT")
        try:
            result.save_render(filepath=str(part), scene=scene)
        except RuntimeError as error:
            raise OSError(_first_line(error)) from None
        return {"seconds": seconds}

    # -- the command -------------------------------------------------------

    def parser(self) -> argparse.ArgumentParser:
        """The options; a bad one is a BatchError (one line, exit 2)."""
        parser = _Parser(prog=self.prog, description=self.description,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
        parser.add_argument("scene", nargs="?", help=self.scene_help)
        parser.add_argument("--list", action="store_true", help=self.list_help)
        parser.add_argument("-o", "--output", default="out/render/frame_####",
                            help="output path pattern: the last run of '#' in the file name is the frame "
                                 "number; '//' is the .blend's folder (default %(default)s)")
        parser.add_argument("--format", choices=sorted(FORMATS),
                            help="png (8-bit) or exr (float, linear); default: the output's extension, else png")
        parser.add_argument("--materials", default="all", type=_materials,
                            help="'all' or comma-separated names of rendered materials: light only these with "
                                 "fixed-function lighting (the file's other materials keep their own shading "
                                 "for this render)")
        parser.add_argument("--convert-principled", action="store_true",
                            help="first set those materials' GL colours from their Principled BSDF")
        parser.add_argument("--preset", help="give those materials a classic OpenGL material (see --list)")
        parser.add_argument("--engine", choices=tuple(ENGINES), help="render engine (default: the file's; "
                                                                      "FIXED_FUNCTION draws with the GPU, no sync)")
        parser.add_argument("--resolution", type=_resolution, help="WIDTHxHEIGHT (default: the file's)")
        parser.add_argument("--samples", type=_samples,
                            help="samples per pixel (default 1: exactly GL, aliased like GL; more antialias)")
        parser.add_argument("--keep-render-settings", action="store_true",
                            help="keep the file's render settings instead of the fixed-function ones")
        parser.add_argument("--shading", choices=shading.MODES,
                            help="Cycles CPU shading system: auto (OSL where the measured rule says it is "
                                 "faster), svm, osl, or the file's; default auto, file with --keep-render-settings")
        frames = parser.add_mutually_exclusive_group()
        frames.add_argument("--frame", type=_frame, help="render this frame (default: the current frame)")
        frames.add_argument("--frames", type=parse_frames,
                            help="render these frames: START-END, or a comma-separated list of frames and ranges "
                                 "as render farms give them (1-3,5); negative allowed")
        parser.add_argument("--skip-existing", action="store_true", help="skip frames whose output exists")
        parser.add_argument("--json", metavar="PATH", help="write a JSON summary ('-' for standard output)")
        self.add_arguments(parser)
        return parser

    def main(self, argv: list[str], stdout: TextIO | None = None, pending: Sequence[int] = ()) -> int:
        """Run the command; the exit status.  ``stdout`` is the real standard
        output where the caller already pointed descriptor 1 at standard
        error; ``pending`` the signals it received before (see StopRequest)."""
        with contextlib.ExitStack() as stack:
            self.stdout = stdout or stack.enter_context(BlenderOutputToStderr())
            stack.enter_context(self.cleaner)
            self._clean_blender_tempdir()
            stop = stack.enter_context(StopRequest(pending, on_abort=self._abort))
            try:
                with contextlib.redirect_stdout(self.stdout):
                    args = self.parser().parse_args(_join_values(list(argv)))
                status = self.run(args, stop)
            except SystemExit as done:  # --help
                status = done.code if isinstance(done.code, int) else 0 if done.code is None else 1
            except BatchError as error:
                self._say(f"error: {error}")
                status = error.status
                self._record(error=str(error))
            except Interrupted:
                self._say(self._interrupted_line())
                status = EXIT_INTERRUPTED
                self._record(interrupted=True)
            except Exception as error:  # noqa: BLE001 - one line, never a traceback
                self._say(f"error: internal error: {type(error).__name__}: {error}")
                status = EXIT_FAILED
                self._record(error=f"{type(error).__name__}: {error}")
            status = self._write_summary() or status
            return status

    def run(self, args: argparse.Namespace, stop: StopRequest) -> int:
        """The job; its exit status, or a BatchError or Interrupted.  Every
        check that can fail on the job itself comes before the first frame."""
        if args.list:
            print("\n".join(self.listing()), file=self.stdout)
            return 0
        if not args.scene:
            raise BatchError("no scene given (a .blend file)")
        args.format = self._format(args)
        stop.check()
        scene = self.open_scene(args.scene)
        stop.check()
        if scene.camera is None:
            raise BatchError(f"scene {scene.name!r} has no camera")
        if scene.camera.type != "CAMERA":  # Blender 5.2.3 crashes rendering through one
            raise BatchError(f"scene {scene.name!r} has the {scene.camera.type.lower()} {scene.camera.name!r} as "
                             "its camera, not a camera object")
        # Paths as Blender means them: '//' is the .blend's folder.  Both are
        # proved writable before anything renders.
        pattern = bpy.path.abspath(args.output)
        extension = FORMATS[args.format]
        self.frames = args.frames or [args.frame if args.frame is not None else scene.frame_current]
        many = args.frames is not None  # numbered however many: a farm's one-frame chunk names its file as the rest
        if args.json and args.json != "-":
            target = Path(bpy.path.abspath(args.json))
            check_writable(target, "the JSON summary to")
            self._claim_folder(target.parent)
            self.json_target = target
        elif args.json:
            self.json_target = "-"
        first = frame_path(pattern, self.frames[0], extension, many)
        check_writable(first, "to")
        self._claim_folder(first.parent)
        materials, unconverted = self.prepare(scene, args)
        self.configure(scene, args)
        said: list[str] = []
        chosen = shading.choose(scene, args.shading or ("file" if args.keep_render_settings else "auto"), said)
        self._warn(said)
        stop.check()
        self.summary = {"scene": args.scene, "engine": scene.render.engine,
                        "materials": [m.name for m in materials],
                        "resolution": [scene.render.resolution_x * scene.render.resolution_percentage // 100,
                                       scene.render.resolution_y * scene.render.resolution_percentage // 100],
                        "render_settings": ("file" if args.keep_render_settings else "fixed-function"),
                        "settings": render_settings.settings_summary(scene),
                        **self.summary_fields(scene, args), "warnings": self.warnings, "frames": []}
        if scene.render.engine == "CYCLES":
            self.summary["shading"] = chosen
        if args.convert_principled:
            self.summary["not_converted"] = unconverted
        start = time.perf_counter()
        for frame in self.frames:
            stop.check()
            path = frame_path(pattern, frame, extension, many)
            if args.skip_existing and path.exists():
                self.summary["frames"].append({"frame": frame, "path": str(path), "skipped": True})
                self.done += 1
                sys.stderr.write(skipped_line(path))
                continue
            check_writable(path, f"frame {frame} to")
            scene.frame_set(frame)
            if scene.render.engine != ENGINES["FIXED_FUNCTION"]:  # the engine reads the settings itself
                report = sync.sync_scene(scene)
                if report.error is not None:
                    raise BatchError(f"frame {frame}: {report.error}", EXIT_FAILED)
                self._warn(report.messages)
            frame_start = time.perf_counter()
            entry = {"frame": frame, "path": str(path), **self._render_whole(scene, frame, path, args)}
            if scene.render.engine == ENGINES["FIXED_FUNCTION"]:  # what it did not draw, as the sync's lines
                self._warn(engine_report.last_report.problems)
            self.summary["frames"].append(entry)
            self.done += 1
            sys.stderr.write(saved_lines(path, time.perf_counter() - frame_start))
            sys.stderr.flush()
            if many:
                progress(self.done, len(self.frames), frame, entry["seconds"])
        self.summary["seconds"] = time.perf_counter() - start
        return 0

    def prepare(self, scene: bpy.types.Scene, args: argparse.Namespace) -> tuple[list, list[str]]:
        """Light the chosen materials with fixed-function lighting (after a
        preset or the Principled conversion), then one sync that also
        repairs damaged generated trees; the materials, and the names of
        those --convert-principled found no Principled BSDF in."""
        if not any(layer.use for layer in scene.view_layers):
            raise BatchError(f"scene {scene.name!r} has no view layer enabled for rendering")
        if args.engine:
            scene.render.engine = ENGINES[args.engine]
        if args.resolution:
            scene.render.resolution_x, scene.render.resolution_y = args.resolution
            scene.render.resolution_percentage = 100
        rendered = rendered_materials(scene)
        by_name = {**{m.name: m for m in rendered.values()}, **rendered}
        if args.materials == "all":
            materials = list(rendered.values())
        else:
            missing = [n for n in args.materials if n not in by_name]
            if missing:
                raise BatchError(f"no rendered material named {', '.join(map(repr, missing))} in scene "
                                 f"{scene.name!r}; materials: {', '.join(m.name for m in rendered.values()) or 'none'}")
            materials = list(dict.fromkeys(by_name[n] for n in args.materials))
        if args.preset:
            try:
                presets.preset(args.preset)
            except KeyError as error:
                raise BatchError(error.args[0]) from None
        # Only the named materials are lit: others the file lights are
        # turned off for this render, but for linked ones, which stay as
        # their library has them (and are listed as lit).
        others = [m for m in rendered.values() if m not in materials and m.fixed_function.enabled]
        turned_off = [m for m in others if sync.writable(m)]
        materials += [m for m in others if not sync.writable(m)]
        linked = [m.name_full for m in materials if not sync.writable(m)]
        if linked:
            self._say(f"note: linked from a library, lit as the library has them: {', '.join(map(repr, linked))}")
        if turned_off:
            self._say(f"note: not named in --materials, rendered with their own shading: "
                      f"{', '.join(repr(m.name) for m in turned_off)}")
        unconverted = []
        with sync.deferred(scene):
            for material in turned_off:
                material.fixed_function.enabled = False
            for material in materials:
                if not sync.writable(material):
                    continue
                if args.convert_principled:
                    conversion = material_setup.principled_conversion(material)
                    if conversion is None:
                        unconverted.append(material.name)
                    else:
                        material_setup.apply_conversion(material, conversion, scene)
                        for note in conversion.notes:
                            self._say(f"note: {material.name!r}: {note}")
                if args.preset:
                    material_setup.apply_preset(material, args.preset, scene)
                material.fixed_function.enabled = True
        if unconverted:
            self._say(f"note: no Principled BSDF in {', '.join(map(repr, unconverted))}: "
                      f"{'its' if len(unconverted) == 1 else 'their'} fixed-function colours are unchanged")
        report = sync.sync_scene(scene, verify=True)  # its messages come with each frame's sync, under the
        if report.error is not None:                   # shading system chosen for the render
            raise BatchError(report.error, EXIT_FAILED)
        return materials, unconverted

    # -- helpers -----------------------------------------------------------

    def _format(self, args: argparse.Namespace) -> str:
        """--format, else the output's extension, else png; a conflict is an error."""
        suffix = Path(args.output).suffix.lower()
        if suffix in OTHER_FORMATS:
            raise BatchError(f"--output {args.output}: {suffix} is not a format this job writes "
                             f"(it writes {' or '.join(FORMATS.values())})")
        implied = next((f for f, ext in FORMATS.items() if ext == suffix), None)
        if args.format and implied and args.format != implied:
            raise BatchError(f"--output {args.output} ends in {suffix} but --format is {args.format}")
        return args.format or implied or "png"

    def _render_whole(self, scene: bpy.types.Scene, frame: int, path: Path, args: argparse.Namespace) -> dict:
        """Render beside ``path`` and move the file into place: an interrupted
        or failed frame never leaves a file that --skip-existing would keep."""
        part = part_path(path).absolute()
        self.partial = part
        try:
            entry = self.render_frame(scene, frame, part, args)
            os.replace(part, path)
        except OSError as error:
            raise BatchError(f"cannot write frame {frame} to {path}: {error.strerror or error}") from None
        finally:
            self.partial = None
            with contextlib.suppress(OSError):
                part.unlink()
        return entry

    def _clean_blender_tempdir(self) -> None:
        """Blender's session folder (``blender_XXXXXX`` in the temporary
        folder) goes when Blender exits, but not when it is killed: the
        cleaner removes it then."""
        session = Path(bpy.app.tempdir)
        if session.name.startswith("blender_") and session.parent == Path(tempfile.gettempdir()):
            self.cleaner.add(session)

    def _claim_folder(self, folder: Path) -> None:
        """A folder the job writes into: part files that killed jobs of this
        machine left there go, and the cleaner takes care of the job's own."""
        remove_stale_parts(folder)
        self.cleaner.add_parts(folder)

    def _warn(self, messages: Sequence[str]) -> None:
        """Say each message a sync reported, once for the whole job."""
        for message in messages:
            if message not in self.warnings:
                self.warnings.append(message)
                self._say(f"warning: {message}")

    def _say(self, text: str) -> None:
        sys.stderr.write(f"{self.name}: {text}\n")
        sys.stderr.flush()

    def _interrupted_line(self) -> str:
        if not self.done and self.summary is None:
            return "interrupted before the first frame; nothing was written"
        return (f"interrupted after {self.done} of {len(self.frames)} frames; finished frames are kept "
                f"(rerun with --skip-existing to resume)")

    def _record(self, **fields) -> None:
        if self.summary is not None:
            self.summary.update(fields)

    def _write_summary(self) -> int:
        """Write the JSON summary where asked; a status if that failed."""
        if self.json_target is None or self.summary is None:
            return 0
        text = json.dumps({**self.summary, "peak_memory_mib": peak_memory_mib()}, indent=2)
        if self.json_target == "-":
            self.stdout.write(text + "\n")
            self.stdout.flush()
            return 0
        try:
            _write_text(Path(self.json_target), text + "\n")
        except OSError as error:
            self._say(f"error: cannot write the JSON summary to {self.json_target}: {error.strerror or error}")
            return EXIT_JOB
        return 0

    def _abort(self) -> None:
        """A second Ctrl-C: the frame being rendered is dropped, the rest kept."""
        if self.partial is not None:
            with contextlib.suppress(OSError):
                self.partial.unlink()
        self._record(interrupted=True)
        self._write_summary()
        self._say(self._interrupted_line())


def _first_line(error: Exception) -> str:
    """Blender's message without its 'Error: ' prefix."""
    lines = str(error).strip().splitlines()
    return lines[0].removeprefix("Error: ") if lines else type(error).__name__


def _last_line(error: Exception) -> str:
    lines = str(error).strip().splitlines()
    return lines[-1] if lines else type(error).__name__


def main(argv: list[str]) -> int:
    """``blender -c fixed_function ARGS``."""
    return Batch().main(argv)
