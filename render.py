"""Batch-render .blend files or example scenes with fixed-function lighting,
from this checkout.

    python render.py SCENE [options]

SCENE is a .blend file or an example name (--list shows them).  The
extension is built from this checkout and installed into a throw-away
user folder first, so nothing of the machine's Blender setup is touched.
The job itself is the shipped command's (``blender -c fixed_function``,
addon/batch.py); this wrapper adds the example scenes and --check, which
compares each frame with the float64 oracle of devtools/ (not shipped).

Frames render with the fixed-function settings (one sample at pixel
centres, no adaptive sampling, denoising or bounces, persistent data, the
Standard view transform) unless --keep-render-settings.  Standard output
carries only what programs read (--json -, --list); every failure is one
line on standard error and status 2 (the job), 1 (a render, or a frame
--check finds not finite) or 130 (interrupted).
"""

from __future__ import annotations

import contextlib
import signal
import socket


class _EarlySignals:
    """Ctrl-C and SIGTERM from the first line on, until the job takes over:
    noted, never raised (a KeyboardInterrupt inside bpy's import crashes
    it).  Blender's extension installer swaps in a SIGINT handler of its own
    that swallows the signal, so each one is also counted from the wakeup
    socket, which Python's C-level handler writes whatever handler runs."""

    def __init__(self):
        self.received: list[int] = []
        self._woken: list[int] = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda signum, _frame: self.received.append(signum))
        self._reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._writer = writer  # kept open: the wakeup fd must stay valid
        signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)

    def signals(self) -> list[int]:
        """Every signal so far, those swallowed by another handler too."""
        self._reader.setblocking(False)
        with contextlib.suppress(BlockingIOError):
            self._woken.extend(self._reader.recv(4096))
        missing = len(self._woken) - len(self.received)
        if missing > 0:
            self.received.extend(self._woken[-missing:])
        return self.received


if __name__ == "__main__":
    EARLY = _EarlySignals()

import os  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent
USAGE = __doc__


def _point_stdout_at(fd: int) -> None:
    """Descriptor 1, where Blender prints from C, now writes to ``fd``."""
    sys.stdout.flush()
    os.dup2(fd, 1)


def _render_py(batch, harness):
    """The shipped job with the checkout's example scenes and --check."""
    import numpy as np

    import scenes as examples
    from bl_ext.user_default.fixed_function.core import oracle
    from bl_ext.user_default.fixed_function.core.presets import PRESETS
    from devtools import compare, engine_check, images, oracle_adapter

    class RenderPy(batch.Batch):
        prog = name = "render.py"
        description = USAGE
        scene_help = ".blend file or example scene name"
        list_help = "list the example scenes and material presets"

        def __init__(self):
            super().__init__()
            self.workdir = Path(tempfile.mkdtemp(prefix="ff-batch-"))

        def add_arguments(self, parser):
            parser.add_argument("--check", action="store_true",
                                help="compare each frame with the float64 oracle and print its max and RMS "
                                     "error (renders with the comparison settings: 1 sample at pixel centres); "
                                     "exit status 1 if any frame is not finite")

        def listing(self):
            return ["examples: " + ", ".join(examples.SCENES), "presets: " + ", ".join(PRESETS)]

        def open_scene(self, name):
            if name.endswith(".blend"):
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
            status = super().run(args, stop)
            bad = [f["frame"] for f in (self.summary or {}).get("frames", ()) if f.get("finite") is False]
            if bad:
                raise batch.BatchError(f"not finite (NaN or Inf, or covered pixels no material wrote) in frame"
                                       f"{'s' if len(bad) > 1 else ''} {', '.join(map(str, bad))}",
                                       batch.EXIT_FAILED)
            return status

        def configure(self, scene, args):
            super().configure(scene, args)
            if args.check:
                scale = scene.render.resolution_percentage
                engine = scene.render.engine
                harness.configure_exact_render(scene, scene.render.resolution_x * scale // 100,
                                               scene.render.resolution_y * scale // 100,
                                               engine="CYCLES" if scene.render.engine == "CYCLES" else "EEVEE")
                if engine == engine_check.ENGINE:
                    scene.render.engine = engine

        def render_frame(self, scene, frame, part, args):
            if not args.check:
                return super().render_frame(scene, frame, part, args)
            if scene.render.engine == engine_check.ENGINE:  # at the pixel centres the engine draws
                image, passes, seconds = engine_check.render(scene, self.workdir / "check.exr")
                errors = engine_check.check_frame(scene, image, passes)
                images.write_image(part, image, args.format)
                sys.stderr.write(f"frame {frame}: max error {errors['max']:.2e} over {errors['interior']} interior "
                                 f"pixels ({errors['edge']} edge pixels apart)\n")
                return {"seconds": seconds, "max_error": errors["max"], "interior_pixels": errors["interior"],
                        "edge_pixels": errors["edge"], "finite": errors["finite"]}
            reference = oracle_adapter.oracle_scene(scene)
            compare.add_geometry_aovs(scene, reference.blender_materials)
            try:
                # under OSL: its colour at an SVM render's shading points (compare.render_with_points)
                passes, image, seconds = compare.render_with_points(scene, self.workdir / "check.exr")
            except RuntimeError as error:
                raise batch.BatchError(f"frame {frame}: render failed: {error}", batch.EXIT_FAILED) from None
            _assign_unmaterialled(passes, reference)
            errors = compare.aov_errors(image, passes, reference, oracle)
            if any(m is not None and m.fixed_function.enabled and m.fixed_function.shade_model != "PIXEL"
                   for m in reference.blender_materials):  # lit per vertex: against the per-vertex oracle
                from devtools import vertex_adapter
                vertex = vertex_adapter.render_errors(vertex_adapter.vertex_scene(scene), passes)
                errors.update(aov_max=vertex["render_max"], aov_rms=vertex["render_rms"])
            other = _other_pixels(passes, reference)
            finite = bool(np.isfinite(image).all()) and errors["unwritten_pixels"] == 0
            images.write_image(part, image, args.format)
            note = f"; {other} pixels of materials without fixed-function lighting, not compared" if other else ""
            if not finite:
                note += f"; NOT FINITE ({errors['unwritten_pixels']} covered pixels no material wrote)"
            sys.stderr.write(f"frame {frame}: max error {errors['aov_max']:.2e}, RMS {errors['aov_rms']:.2e}{note}\n")
            return {"seconds": seconds, "max_error": errors["aov_max"], "rms_error": errors["aov_rms"],
                    "ambiguous_pixels": errors["ambiguous"], "other_pixels": other,
                    "unwritten_pixels": errors["unwritten_pixels"], "finite": finite}

    def _material_pass(passes):
        return next(v for k, v in passes.items() if k.endswith("ff_material"))

    def _assign_unmaterialled(passes, reference):
        """Objects without a material render Blender's default surface, which
        writes no AOV: their pixels (where the oracle's ray through the pixel
        centre, or a neighbour's, meets such an object) are given the entry of
        ``None`` so the comparison counts them apart, not as a failed shader."""
        slots = [i for i, m in enumerate(reference.blender_materials) if m is None]
        if not slots:
            return
        camera = reference.camera
        centre = oracle.cast_camera_rays(reference.mesh, camera, np.array([[0.5, 0.5]]))
        bare = (centre.hit & (centre.material_index == slots[0])).reshape(camera.height, camera.width)
        padded = np.pad(bare, 1)
        near = np.zeros_like(bare)
        for dy in range(3):
            for dx in range(3):
                near |= padded[dy:dy + camera.height, dx:dx + camera.width]
        material = _material_pass(passes)[..., 0]
        hit = harness.combined(passes)[..., 3] > 0.5
        material[hit & (np.rint(material) == 0) & near] = slots[0] + 1

    def _other_pixels(passes, reference) -> int:
        index = np.rint(_material_pass(passes)[..., 0]).astype(int) - 1
        hit = harness.combined(passes)[..., 3] > 0.5
        plain = np.array([m is None for m in reference.materials] + [False])
        return int((hit & (index >= 0) & plain[np.where(index >= 0, index, -1)]).sum())

    return RenderPy()


def main(early: _EarlySignals, argv: list[str] | None = None) -> int:
    """Install the extension from this checkout, then run the job; the exit
    status.  Standard output carries only what programs read: the install's
    chatter is dropped, and Blender's lines go to standard error."""
    stdout = os.fdopen(os.dup(1), "w")
    with open(os.devnull, "w") as null:
        _point_stdout_at(null.fileno())
    sys.path[:0] = [str(ROOT), str(ROOT / "examples")]
    try:
        from devtools import harness
        harness.load_extension(Path(tempfile.mkdtemp(prefix="ff-batch-")))
        from bl_ext.user_default.fixed_function.addon import batch
        job = _render_py(batch, harness)
    except Exception as error:  # noqa: BLE001 - one line, never a traceback
        if early.signals():
            sys.stderr.write("render.py: interrupted before the first frame; nothing was written\n")
            return 130
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        sys.stderr.write(f"render.py: error: cannot install the extension from this checkout: {first}\n")
        return 1
    finally:
        _point_stdout_at(2)
    return job.main(sys.argv[1:] if argv is None else argv, stdout=stdout, pending=early.signals())


if __name__ == "__main__":
    sys.exit(main(EARLY))
