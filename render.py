"""Batch-render .blend files or example scenes with fixed-function lighting,
from this checkout.

    python render.py SCENE [options]

SCENE is a .blend file or an example name (--list shows them).  The
extension is built from this checkout and installed into a user folder of
its own (in ~/.cache/fixed-function/render-py, or $FF_RENDER_CACHE), once
for each version of the extension's files, so nothing of the machine's
Blender setup is touched and a render farm's worker pays the install once.
The job itself is the shipped command's (``blender -c fixed_function``,
addon/batch.py); this wrapper adds the example scenes and --check, which
compares each frame with the float64 oracle of oracle/ (not shipped).

Frames render with the fixed-function settings (one sample at pixel
centres, no adaptive sampling, denoising or bounces, persistent data, the
Standard view transform) unless --keep-render-settings.  Standard output
carries only what programs read (--json -, --list); every failure is one
line on standard error and status 2 (the job), 1 (a render, or a frame
--check finds not finite or over its bound) or 130 (interrupted).
"""

from __future__ import annotations

try:  # before anything else: from here on a Ctrl-C or SIGTERM is the job's, noted, never raised
    _FIRST: list[int] = []  # signals before the start-up's StopRequest takes over (_early_stop)
    import _signal  # built in: nothing is loaded before the handlers are in
    import os  # loaded with the interpreter
    if __name__ == "__main__":
        for _sig in (_signal.SIGINT, _signal.SIGTERM):
            _signal.signal(_sig, lambda signum, _frame: _FIRST.append(signum))
        if hasattr(_signal, "pthread_sigmask"):  # a signal that came, blocked, before the process ran comes now
            _signal.pthread_sigmask(_signal.SIG_UNBLOCK, {_signal.SIGINT, _signal.SIGTERM})
except KeyboardInterrupt:  # a Ctrl-C before the handlers went in
    _FIRST.append(2)

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent


def _early_stop(received: list[int]):
    """Ctrl-C and SIGTERM from the first lines on, until the job takes over,
    through the job's own mechanism, ``addon/batch_process.StopRequest``
    (loaded from this checkout: the extension is not installed yet, and
    that module needs no Blender), without its abort: noted, never raised
    (a KeyboardInterrupt inside bpy's import crashes it), those that
    Blender's extension installer swallows counted too, and handed to the
    job (``signals()``).  ``received`` holds those noted before (the first
    lines' own handler).  Entered for the rest of the process."""
    spec = importlib.util.spec_from_file_location("_fixed_function_batch_process",
                                                  ROOT / "addon" / "batch_process.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.StopRequest(received).__enter__()


if __name__ == "__main__":
    EARLY = _early_stop(_FIRST)

import contextlib  # noqa: E402
import hashlib  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import uuid  # noqa: E402

USAGE = __doc__
def _point_stdout_at(fd: int) -> None:
    """Descriptor 1, where Blender prints from C, now writes to ``fd``."""
    sys.stdout.flush()
    os.dup2(fd, 1)


def _render_py(batch, harness, workdir: Path):
    """The shipped job with the checkout's example scenes and --check
    (whose comparison renders go to ``workdir``)."""
    import scenes as examples
    from bl_ext.user_default.fixed_function.core.presets import PRESETS
    from devtools import check, compare, engine_check, images

    class RenderPy(batch.Batch):
        prog = name = "render.py"
        description = USAGE
        scene_help = ".blend file or example scene name"
        list_help = "list the example scenes and material presets"

        def __init__(self):
            super().__init__()
            self.workdir = workdir
            self.unchecked: str | None = None  # why the frames are not compared

        def add_arguments(self, parser):
            parser.add_argument("--check", action="store_true",
                                help="compare each frame with the float64 oracle and print its max and RMS "
                                     "error (renders with the comparison settings: 1 sample at pixel centres); "
                                     "exit status 1 if any frame is not finite or misses the bound (1e-4 "
                                     "Cycles and the Fixed Function engine, 2e-3 EEVEE)")

        def listing(self):
            return ["examples: " + ", ".join(examples.SCENES), "presets: " + ", ".join(PRESETS)]

        def open_scene(self, name):
            if name.endswith(".blend") or Path(name).suffix or os.sep in name:  # a file: the job's own errors
                return super().open_scene(name)
            if name not in examples.SCENES:
                raise batch.BatchError(f"unknown example {name!r}; examples: {', '.join(examples.SCENES)}")
            scene = harness.new_scene()
            scene.render.engine = "CYCLES"
            scene.render.resolution_x, scene.render.resolution_y = 256, 256
            examples.SCENES[name](scene)
            return scene

        def run(self, args, stop):
            if args.check and args.keep_render_settings:
                raise batch.BatchError("--check renders with its own settings: leave out --keep-render-settings")
            if args.check and (args.samples or 1) > 1:
                raise batch.BatchError("--check renders one sample at pixel centres: "
                                       f"leave out --samples {args.samples}")
            status = super().run(args, stop)
            frames = (self.summary or {}).get("frames", ())
            bad = [f["frame"] for f in frames if f.get("finite") is False]
            if bad:
                raise batch.BatchError("not finite (NaN or Inf, or a material that wrote none of its pixels) in "
                                       f"frame{'s' if len(bad) > 1 else ''} {', '.join(map(str, bad))}",
                                       batch.EXIT_FAILED)
            over = [f for f in frames if f.get("within_bound") is False]
            if over:
                worst = max(f["max_error"] for f in over)
                numbers = ", ".join(str(f["frame"]) for f in over)
                raise batch.BatchError(f"frame{'s' if len(over) > 1 else ''} {numbers} "
                                       f"{'miss' if len(over) > 1 else 'misses'} the bound "
                                       f"{self.summary['check']['bound']:.0e} "
                                       f"(max error {worst:.2e})", batch.EXIT_FAILED)
            return status

        def _check_engine_frame(self, scene, frame, part, args):
            """A frame of the Fixed Function engine against the oracle on the
            faces the check's own rasterisation says may show at each pixel
            (the per-vertex oracle where a material is lit per vertex)."""
            image, passes, seconds = engine_check.render(scene, self.workdir / "check.exr")
            errors = engine_check.check_frame(scene, image, passes, check.compared_layer(scene))
            images.write_image(part, image, args.format)
            bound = compare.BOUNDS[engine_check.ENGINE]
            for note in errors["notes"]:
                self._say(f"note: frame {frame}: {note}")
            notes = []
            if errors["other"]:
                notes.append(f"{errors['other']} pixels of materials without fixed-function lighting, not compared")
            if errors["ambiguous"]:
                notes.append(f"{errors['ambiguous']} pixels at a switch of the lighting (n.l = 0, a spot's cone), "
                             "not compared")
            if errors["no_corners"]:
                notes.append(f"{errors['no_corners']} pixels of geometry the per-vertex oracle has no corners of "
                             "(not a mesh), not compared")
            if errors["coverage_differs"]:
                notes.append(f"COVERAGE: {errors['drawn_on_nothing']} pixels drawn where no face may show, "
                             f"{errors['left_empty']} left empty where a face surely shows")
            entry = {"seconds": seconds, "compared_pixels": errors["compared"],
                     "compared_materials": errors["materials"], "interior_pixels": errors["interior"],
                     "edge_pixels": errors["edge"], "other_pixels": errors["other"],
                     "ambiguous_pixels": errors["ambiguous"], "coverage_differs": errors["coverage_differs"],
                     "finite": errors["finite"]}
            if errors["notes"] or notes:
                entry["not_compared"] = [*errors["notes"], *notes]
            if not errors["compared"] and not errors["coverage_differs"]:  # no error to bound
                line = "nothing compared (no covered pixel of a fixed-function material)"
                sys.stderr.write(f"frame {frame}: {'; '.join([line, *notes])}\n")
                return {**entry, "max_error": None, "rms_error": None}
            within = errors["excess"] <= bound and not errors["coverage_differs"]
            materials = errors["materials"]
            reach = ""
            if errors["max"] > errors["excess"]:  # some of it the float32 precision of positions far from the origin
                reach = (f", {errors['excess']:.2e} beyond what float32 positions can change "
                         f"(up to {errors['float32_slack']:.1e})")
            line = (f"max error {errors['max']:.2e}, RMS {errors['rms'] or 0.0:.2e}{reach} "
                    f"({'within' if within else 'OVER'} the bound {bound:.0e}) over {errors['compared']} pixels "
                    f"of {len(materials)} material{'s' if len(materials) != 1 else ''} "
                    f"({errors['edge']} of them where several faces may show, each compared)")
            sys.stderr.write(f"frame {frame}: {'; '.join([line, *notes])}\n")
            return {**entry, "max_error": errors["max"], "rms_error": errors["rms"], "within_bound": within,
                    "beyond_float32": errors["excess"]}

        def _abort(self):
            super()._abort()
            shutil.rmtree(workdir.parent, ignore_errors=True)  # the process ends at once: nothing else removes it

        def configure(self, scene, args):
            super().configure(scene, args)
            if not args.check:
                return
            self.unchecked = check.unchecked(scene)
            if self.unchecked is not None:
                self._say(f"note: --check: {self.unchecked}")
            else:
                check.configure(scene)

        def summary_fields(self, scene, args):
            if not args.check:
                return {}
            return {"check": {"bound": compare.BOUNDS.get(check.engine(scene)), "not_checked": self.unchecked}}

        def render_frame(self, scene, frame, part, args):
            if not args.check or self.unchecked is not None:
                entry = super().render_frame(scene, frame, part, args)
                return {**entry, "compared_pixels": 0} if args.check else entry
            if check.engine(scene) == engine_check.ENGINE:  # at the pixel centres the engine draws
                return self._check_engine_frame(scene, frame, part, args)
            try:
                result = check.check_frame(scene, self.workdir)
            except check.RenderFailed as error:
                raise batch.BatchError(f"frame {frame}: render failed: {error}", batch.EXIT_FAILED) from None
            except Exception as error:  # noqa: BLE001 - named and left out, never an internal error
                reason = str(error) if isinstance(error, check.NotCompared) else f"{type(error).__name__}: {error}"
                self._say(f"note: frame {frame}: not compared: {reason}")
                return {**super().render_frame(scene, frame, part, args), "compared_pixels": 0,
                        "comparison_failed": reason}
            images.write_image(part, result.image, args.format)
            entry = {"seconds": result.seconds, **result.entry}
            bound = compare.BOUNDS[check.engine(scene)]
            notes = list(result.notes)
            if entry["other_pixels"]:
                notes.append(f"{entry['other_pixels']} pixels of materials without fixed-function lighting, "
                             "not compared")
            if not entry["finite"] and not any(n.startswith("NOT FINITE") for n in notes):
                notes.append("NOT FINITE (NaN or Inf in the image)")
            if entry["max_error"] is None:
                line = "nothing compared (no covered pixel of a fixed-function material)"
            else:
                entry["within_bound"] = entry["max_error"] <= bound
                materials = entry["compared_materials"]
                line = (f"max error {entry['max_error']:.2e}, RMS {entry['rms_error']:.2e} "
                        f"({'within' if entry['within_bound'] else 'OVER'} the bound {bound:.0e}) over "
                        f"{entry['compared_pixels']} pixels of {len(materials)} material"
                        f"{'s' if len(materials) != 1 else ''}")
            sys.stderr.write(f"frame {frame}: {'; '.join([line, *notes])}\n")
            if notes:
                entry["not_compared"] = notes
            return entry

    return RenderPy()


#: What the extension's zip is built from (the manifest's paths_exclude_pattern leaves out the rest).
SHIPPED = ("__init__.py", "blender_manifest.toml", "addon", "core", "nodes")


def _shipped_key() -> str:
    """The extension's version as installed: its files, Python's and bpy's
    versions; a change in any is a fresh install."""
    import importlib.metadata
    digest = hashlib.sha256(f"{sys.version}\0".encode())
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        digest.update(importlib.metadata.version("bpy").encode())
    for name in SHIPPED:
        top = ROOT / name
        files = [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file()
                                                   and "__pycache__" not in p.parts and p.suffix != ".pyc")
        for path in files:
            digest.update(f"\0{path.relative_to(ROOT).as_posix()}\0".encode() + path.read_bytes())
    return digest.hexdigest()[:16]


def cache_folder() -> Path:
    """Where the installed extensions are kept: $FF_RENDER_CACHE, else
    fixed-function/render-py in the user's cache folder."""
    if os.environ.get("FF_RENDER_CACHE"):
        return Path(os.environ["FF_RENDER_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fixed-function" / "render-py"


def _install_once(harness, workdir: Path):
    """Install the extension from this checkout's zip into the cached user
    folder of its version, or enable the one installed there; the open lock
    file, held (shared) while the job runs so that no other run removes the
    folder.  The first run of a version installs under an exclusive lock (a
    second one waits, then uses it); a run killed while installing leaves
    no mark of a finished install, so the next one installs afresh.
    Folders of other versions no running job holds are removed.  Without
    file locks (Windows) every run installs into its own ``workdir``."""
    try:
        import fcntl
    except ImportError:
        os.environ["BLENDER_USER_RESOURCES"] = str(workdir / "user")
        harness.load_extension(workdir)
        return None
    cache, key = cache_folder(), _shipped_key()
    cache.mkdir(parents=True, exist_ok=True)
    folder = cache / key
    lock = open(cache / f"{key}.lock", "a")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        os.environ["BLENDER_USER_RESOURCES"] = str(folder / "user")
        if (folder / ".installed").is_file():
            import bpy  # noqa: F401 - Blender reads the user folder here
            import addon_utils
            if addon_utils.enable(harness.MODULE, default_set=True, handle_error=lambda _error: None) is None:
                raise RuntimeError(f"enabling the installed extension in {folder} failed")
        else:
            shutil.rmtree(folder, ignore_errors=True)
            harness.load_extension(folder)
            shutil.rmtree(folder / "dist", ignore_errors=True)
            (folder / ".installed").touch()
        fcntl.flock(lock, fcntl.LOCK_SH)
    except BaseException:
        lock.close()
        raise
    for other in cache.glob("*.lock"):
        if other.stem != key:
            with open(other, "a") as held, contextlib.suppress(OSError):
                fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # no running job holds that version
                shutil.rmtree(cache / other.stem, ignore_errors=True)
    return lock


def main(argv: list[str] | None = None, early=None) -> int:
    """Install the extension from this checkout (once per version, see
    :func:`_install_once`), then run the job; the exit status.  ``early``
    records the signals that come before the job's own handlers (made here
    when not given: a caller should make it first thing).  Standard output
    carries only what programs read: the install's chatter is dropped, and
    Blender's lines go to standard error.  The job's temporary folder
    (see :func:`_own_temporary_folder`) is removed when it ends."""
    early = early or _early_stop([])
    workdir, cleaner = _own_temporary_folder()
    try:
        return _install_and_run(sys.argv[1:] if argv is None else argv, early, workdir)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
        if cleaner is not None:
            cleaner.stdin.close()
            with contextlib.suppress(subprocess.TimeoutExpired):
                cleaner.wait(timeout=10)


def _own_temporary_folder() -> tuple[Path, subprocess.Popen | None]:
    """A folder for everything temporary of the job (--check's renders,
    and, as TMPDIR points into it, Blender's session folder and whatever
    else writes temporary files), and a process that removes it the moment
    the job ends, however it ends: a render farm stops a task with SIGKILL,
    which runs none of the job's own clean-up, and may do so while it
    starts.  The cleaner waits for the end of its standard input, which
    the kernel closes when the job's process ends."""
    workdir = Path(tempfile.gettempdir()) / f"ff-batch-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    cleaner = None
    if os.name == "posix":
        cleaner = subprocess.Popen(["/bin/sh", "-c", 'cat >/dev/null 2>&1; rm -rf -- "$1"', "fixed-function-cleaner",
                                    str(workdir)], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, start_new_session=True)
    workdir.mkdir(mode=0o700)
    os.environ["TMPDIR"] = str(workdir)
    tempfile.tempdir = None  # read again from TMPDIR
    return workdir, cleaner


def _install_and_run(argv: list[str], early, workdir: Path) -> int:
    stdout = os.fdopen(os.dup(1), "w")
    with open(os.devnull, "w") as null:
        _point_stdout_at(null.fileno())
    sys.path[:0] = [str(ROOT), str(ROOT / "examples")]
    try:
        from devtools import harness
        lock = _install_once(harness, workdir)  # noqa: F841 - held until the process ends
        from bl_ext.user_default.fixed_function.addon import batch
        (workdir / "check").mkdir()
        job = _render_py(batch, harness, workdir / "check")
    except Exception as error:  # noqa: BLE001 - one line, never a traceback
        if early.signals():
            sys.stderr.write("render.py: interrupted before the first frame; nothing was written\n")
            return 130
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        sys.stderr.write(f"render.py: error: cannot install the extension from this checkout: {first}\n")
        return 1
    finally:
        _point_stdout_at(2)
    return job.main(argv, stdout=stdout, pending=early.signals())


if __name__ == "__main__":
    from devtools.harness import exit_process
    exit_process(main(early=EARLY))
