"""Run render.py as a user does, with SIGINT sent to the job by itself at
one named point of its start-up or run, or with a line on standard error
the moment a frame's render begins: the tests of Ctrl-C
(``tests/test_batch.py``) reach each moment without timing, and render.py
carries no test hook.

    python devtools/interrupt.py POINT render.py ARGS...
    python devtools/interrupt.py rendering render.py ARGS...

The points are found from outside render.py, by the calls it and Blender
make: ``start`` before render.py's first signal handlers go in (its first
lines), ``handlers`` once they are in (its wakeup descriptor set),
``bpy`` before bpy's import, ``install`` inside the extension's install,
as soon as Blender's installer has put in its own SIGINT handler (which
swallows the signal), ``installed`` after it (the install's shared lock
taken), ``open`` after the job opened the file, ``frame`` after the first
frame.  ``rendering`` writes :data:`RENDERING_LINE` to standard error when
each render begins, so a test can signal inside a long frame without
guessing how long start-up takes.
"""

from __future__ import annotations

import _signal
import importlib.abc
import os
import runpy
import signal
import sys
from typing import Callable

#: What ``rendering`` writes to standard error as a frame's render begins.
RENDERING_LINE = "FF_TEST rendering\n"
#: The batch job's module, as the installed extension names it.
BATCH = "bl_ext.user_default.fixed_function.addon.batch"
POINTS = ("start", "handlers", "bpy", "install", "installed", "open", "frame")


def _interrupt() -> None:
    os.kill(os.getpid(), signal.SIGINT)


def _once(owner, name: str, before: bool = False, when: Callable[..., bool] = lambda *args: True) -> None:
    """Interrupt at the first call of ``owner.name`` for which ``when`` holds
    (before the call or after it), then leave the original in place."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        if not when(*args):
            return original(*args, **kwargs)
        setattr(owner, name, original)
        if before:
            _interrupt()
            (lambda: None)()  # a Python call: the KeyboardInterrupt is raised here, before the original runs
        result = original(*args, **kwargs)
        if not before:
            _interrupt()
        return result

    setattr(owner, name, wrapper)


class _AfterImport(importlib.abc.MetaPathFinder):
    """Calls ``then(module)`` once the module ``name`` has been executed."""

    def __init__(self, name: str, then: Callable) -> None:
        self.name, self.then = name, then

    def find_spec(self, fullname, path, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        for finder in sys.meta_path:
            spec = finder.find_spec(fullname, path, target) if hasattr(finder, "find_spec") else None
            if spec is not None:
                break
        else:
            return None
        execute = spec.loader.exec_module

        def exec_module(module):
            execute(module)
            self.then(module)

        spec.loader.exec_module = exec_module
        return spec


def _on_import(name: str) -> Callable[[str, tuple], None]:
    def hook(event: str, args: tuple) -> None:
        if event == "import" and args[0] == name and not hook.done:
            hook.done = True
            _interrupt()
    hook.done = False
    return hook


def _say_when_rendering(batch) -> None:
    original = batch.Batch.open_scene

    def open_scene(self, name):
        scene = original(self, name)
        import bpy
        bpy.app.handlers.render_init.append(lambda *_args: os.write(2, RENDERING_LINE.encode()))
        return scene

    batch.Batch.open_scene = open_scene


def arm(point: str) -> None:
    """Put in what interrupts the job at ``point`` (or says when it renders)."""
    if point == "start":
        _once(_signal, "signal", before=True)
    elif point == "handlers":
        _once(signal, "set_wakeup_fd")
    elif point == "bpy":
        sys.addaudithook(_on_import("bpy"))
    elif point == "install":
        _once(signal, "signal", when=lambda signum, handler: signum == signal.SIGINT and
              getattr(handler, "__qualname__", "").startswith("CheckSIGINT_Context"))
    elif point == "installed":
        import fcntl
        _once(fcntl, "flock", when=lambda _file, operation: operation == fcntl.LOCK_SH)
    elif point in ("open", "frame"):
        method = "open_scene" if point == "open" else "render_frame"
        sys.meta_path.insert(0, _AfterImport(BATCH, lambda batch: _once(batch.Batch, method)))
    elif point == "rendering":
        sys.meta_path.insert(0, _AfterImport(BATCH, _say_when_rendering))
    else:
        raise SystemExit(f"interrupt.py: unknown point {point!r}: {', '.join(POINTS)} or rendering")


if __name__ == "__main__":
    point, script = sys.argv[1], sys.argv[2]
    sys.argv = sys.argv[2:]
    sys.path[0] = os.path.dirname(os.path.abspath(script))
    arm(point)
    runpy.run_path(script, run_name="__main__")
