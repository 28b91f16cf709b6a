"""The batch command run as a separate process, as a user runs it: shared
by the tests of render.py, the shipped command and the docs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RENDER = [sys.executable, str(ROOT / "render.py")]


def render_interrupted_at(point: str) -> list[str]:
    """render.py's command line, run so that the job sends itself SIGINT at
    ``point`` of its start-up or run, or (``rendering``) says when each
    render begins: see ``devtools/interrupt.py``."""
    return [sys.executable, str(ROOT / "devtools" / "interrupt.py"), point, str(ROOT / "render.py")]


def run(*args, cwd, timeout=300, command=RENDER, env=None) -> subprocess.CompletedProcess:
    """``command ARGS`` (render.py by default) in ``cwd``, its output
    captured; the tests' own Blender user folder is not passed on."""
    env = {**{k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}, **(env or {})}
    return subprocess.run([*command, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def own_lines(stderr: str, prefix: str = "render.py:") -> list[str]:
    """The command's own messages (Blender's log lines and the progress bar
    left out)."""
    return [line for line in stderr.splitlines() if line.startswith(prefix)]


def read(path) -> np.ndarray:
    """An image file's pixels as float."""
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(str(path))
    return np.asarray(buf.get_pixels(oiio.FLOAT))


CLI_STUB = """
    # What `blender -c fixed_function ARGS` does, through the bpy module: the
    # extension installed from its zip (as `blender -c extension install-file`
    # would, beforehand), then the command it registered called with ARGS.
    import os, sys
    os.environ["BLENDER_USER_RESOURCES"] = sys.argv.pop(1)
    package = sys.argv.pop(1)
    import bpy
    commands, register = {}, bpy.utils.register_cli_command
    def recording(name, execute):
        commands[name] = execute
        return register(name, execute)
    bpy.utils.register_cli_command = recording
    null, stdout = os.open(os.devnull, os.O_WRONLY), os.dup(1)
    os.dup2(null, 1)
    bpy.ops.extensions.package_install_files(filepath=package, repo="user_default", enable_on_install=True)
    sys.stdout.flush()
    os.dup2(stdout, 1)
    status = commands["fixed_function"](sys.argv[1:])
    if bpy.app.version < (5, 0, 0):  # 4.5's bpy can hang in its exit handlers (devtools.harness.exit_process)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)
"""
