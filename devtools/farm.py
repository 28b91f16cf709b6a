"""A real Flamenco farm on this machine, for the farm tests and the farm
benchmark: one manager and its workers, all on 127.0.0.1, in a folder of
their own, driven through Flamenco's REST API.

The manager loads the project's job type (``farm/flamenco/*.js``) from the
``scripts/`` folder beside its executable, as a studio installs it; its
``{blender}`` variable is a wrapper that runs this checkout's render.py
through the bpy module for ``blender -q -c fixed_function ARGS`` (the
tests have no Blender binary). Every process is started here and stopped
by its PID; every wait is bounded.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Callable

from devtools import flamenco

ROOT = Path(__file__).resolve().parent.parent
JOB_TYPES = ROOT / "farm" / "flamenco"
JOB_TYPE = "fixed-function"  # Flamenco names a job type after its file, '_' as '-'

#: ``blender -q -c fixed_function ARGS`` through the bpy module: render.py ARGS.
WRAPPER = """#!/bin/sh
# Flamenco's {{blender}} for the tests: blender -q -c fixed_function ARGS as render.py ARGS.
[ "$1" = -q ] && shift
[ "$1" = -c ] && [ "$2" = fixed_function ] && shift 2
exec {python} {render} "$@"
"""

MANAGER_CONFIG = """_meta:
  version: 3
manager_name: Fixed Function test farm
database: flamenco-manager.sqlite
listen: 127.0.0.1:{port}
autodiscoverable: false
local_manager_storage_path: {storage}
shared_storage_path: {shared}
shaman:
  enabled: false
task_timeout: 10m0s
worker_timeout: 1m0s
blocklist_threshold: 3
task_fail_after_softfail_count: 3
variables:
  blender:
    values:
      - platform: all
        value: {blender}
  blenderArgs:
    values:
      - platform: all
        value: ""
"""

WORKER_CONFIG = """manager_url: http://127.0.0.1:{port}/
worker_name: {name}
task_types: [blender, misc]
"""


def animated_startup_blend(path: Path) -> Path:
    """Save Blender's startup scene, its "Material" lit with fixed-function
    lighting and the Cube turning over frames 1 to 24 (every frame
    differs), as ``path`` (the extension must be installed)."""
    import bpy
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    bpy.data.materials["Material"].fixed_function.enabled = True
    cube = bpy.data.objects["Cube"]
    scene.frame_start, scene.frame_end = 1, 24
    cube.rotation_euler = (0.0, 0.0, 0.0)
    cube.keyframe_insert("rotation_euler", frame=1)
    cube.rotation_euler = (0.0, 0.0, 3.0)
    cube.keyframe_insert("rotation_euler", frame=24)
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def free_port() -> int:
    """A TCP port on 127.0.0.1 nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_for(what: str, condition: Callable[[], object], timeout: float, interval: float = 0.1):
    """``condition()``'s first true value within ``timeout`` seconds, else
    TimeoutError naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what}: not within {timeout:.0f} s")
        time.sleep(interval)


def children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux: /proc), every thread's."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            found += [int(p) for p in (task / "children").read_text().split()]
    return found


def stop(process: subprocess.Popen, grace: float = 10.0) -> None:
    """SIGTERM, then SIGKILL after ``grace`` seconds; reaped."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=grace)


def kill_pid(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


class Worker:
    """A flamenco-worker process with its own folder and FLAMENCO_HOME."""

    def __init__(self, farm: Farm, name: str):
        self.name = name
        self.folder = farm.root / f"worker-{name}"
        self.folder.mkdir()
        (self.folder / "flamenco-worker.yaml").write_text(WORKER_CONFIG.format(port=farm.port, name=name))
        self.log = open(self.folder / "worker.log", "wb")
        self.process = subprocess.Popen(
            [str(farm.binaries / "flamenco-worker"), "-manager", farm.url],
            cwd=self.folder, env={**farm.env, "FLAMENCO_HOME": str(self.folder)},
            stdin=subprocess.DEVNULL, stdout=self.log, stderr=subprocess.STDOUT)
        self.renders: set[int] = set()  # render processes seen, to be stopped by PID

    def render_processes(self) -> list[int]:
        """The worker's running render processes (its child processes)."""
        found = children(self.process.pid) if self.process.poll() is None else []
        self.renders.update(found)
        return found

    def kill(self) -> list[int]:
        """SIGKILL the worker and its render processes, as a machine that
        fails does; their PIDs."""
        renders = self.render_processes()
        kill_pid(self.process.pid)
        for pid in renders:
            kill_pid(pid)
        self.process.wait(timeout=10)
        return renders

    def stop(self) -> None:
        self.render_processes()
        stop(self.process)
        for pid in self.renders:  # a worker stops its render with SIGKILL; any left is ended here
            kill_pid(pid)
        self.log.close()


class Farm:
    """A Flamenco manager and workers in ``root`` (a context manager: every
    process is stopped on leaving).  ``env`` is the workers' environment:
    their render processes' TMPDIR is ``root/tmp``, so a test can see what
    a killed render leaves."""

    def __init__(self, root: Path, binaries: Path | None = None, python: str = sys.executable):
        self.root = Path(root)
        self.binaries = binaries or flamenco.build()
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}/"
        self.tmp = self.root / "tmp"
        self.shared = self.root / "shared"
        self.env = {**{k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"},
                    "TMPDIR": str(self.tmp)}
        self.python = python
        self.workers: list[Worker] = []
        self.manager: subprocess.Popen | None = None

    # -- processes -----------------------------------------------------------

    def __enter__(self) -> Farm:
        for folder in (self.tmp, self.shared):
            folder.mkdir(parents=True, exist_ok=True)
        manager = self.root / "manager"
        (manager / "scripts").mkdir(parents=True)
        shutil.copy2(self.binaries / "flamenco-manager", manager)  # its job types are read beside it
        for script in JOB_TYPES.glob("*.js"):
            shutil.copy2(script, manager / "scripts")
        blender = self.root / "blender"
        blender.write_text(WRAPPER.format(python=shlex.quote(self.python), render=shlex.quote(str(ROOT / "render.py"))))
        blender.chmod(0o755)
        (manager / "flamenco-manager.yaml").write_text(MANAGER_CONFIG.format(
            port=self.port, storage=manager / "storage", shared=self.shared, blender=blender))
        self.manager_log = open(manager / "manager.log", "wb")
        self.manager = subprocess.Popen(
            [str(manager / "flamenco-manager")], cwd=manager,
            env={**self.env, "FLAMENCO_HOME": str(manager / "home")},
            stdin=subprocess.DEVNULL, stdout=self.manager_log, stderr=subprocess.STDOUT)
        try:
            wait_for("the manager answering", self._answers, timeout=60)
        except BaseException:
            self.__exit__()
            raise
        return self

    def _answers(self) -> bool:
        if self.manager.poll() is not None:
            raise RuntimeError(f"the manager exited ({self.manager.returncode}): "
                               f"{(self.root / 'manager' / 'manager.log').read_text()[-2000:]}")
        try:
            self.api("GET", "api/v3/version")
        except OSError:
            return False
        return True

    def add_worker(self, name: str) -> Worker:
        """Start a worker; returned once the manager knows it as awake."""
        worker = Worker(self, name)
        self.workers.append(worker)
        wait_for(f"worker {name} awake", lambda: self.worker_id(name), timeout=60)
        return worker

    def worker_id(self, name: str) -> str | None:
        """The manager's ID of the awake worker ``name``."""
        for worker in self.api("GET", "api/v3/worker-mgt/workers")["workers"]:
            if worker["name"] == name and worker["status"] == "awake":
                return worker["id"]
        return None

    def __exit__(self, *exc) -> None:
        for worker in self.workers:
            with contextlib.suppress(Exception):
                worker.stop()
        if self.manager is not None:
            stop(self.manager)
            self.manager_log.close()

    # -- the REST API ----------------------------------------------------------

    def api(self, method: str, path: str, body: dict | None = None):
        """A call of Flamenco's REST API; its JSON answer (None if empty), or
        its text (a task's log)."""
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, method=method,
                                         headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                text = response.read().decode()
                is_json = response.headers.get_content_type() == "application/json"
        except urllib.error.HTTPError as error:
            raise RuntimeError(f"{method} {path}: {error.code} {error.read().decode(errors='replace')}") from None
        if not is_json:
            return text
        return json.loads(text) if text.strip() else None

    def submit(self, name: str, settings: dict, job_type: str = JOB_TYPE) -> str:
        """Submit a job (``POST /api/v3/jobs``); its ID."""
        job = self.api("POST", "api/v3/jobs", {"name": name, "type": job_type, "priority": 50,
                                               "submitter_platform": "linux", "settings": settings})
        return job["id"]

    def job(self, job_id: str) -> dict:
        return self.api("GET", f"api/v3/jobs/{job_id}")

    def tasks(self, job_id: str) -> list[dict]:
        """The job's tasks, each with its status and worker (``GET /tasks/ID``)."""
        summaries = self.api("GET", f"api/v3/jobs/{job_id}/tasks")["tasks"]
        return [self.api("GET", f"api/v3/tasks/{task['id']}") for task in summaries]

    def wait_job(self, job_id: str, statuses: tuple[str, ...], timeout: float) -> dict:
        """The job once its status is one of ``statuses`` (failed is an error
        unless asked for)."""
        def reached():
            job = self.job(job_id)
            if job["status"] == "failed" and "failed" not in statuses:
                raise RuntimeError(f"job {job_id} failed: {job.get('activity')}\n{self.task_logs(job_id)}")
            return job if job["status"] in statuses else None
        return wait_for(f"job {job_id} {'/'.join(statuses)}", reached, timeout=timeout, interval=0.25)

    def task_logs(self, job_id: str) -> str:
        """The tail of each task's log (for a failure's message)."""
        lines = []
        for task in self.api("GET", f"api/v3/jobs/{job_id}/tasks")["tasks"]:
            with contextlib.suppress(RuntimeError):
                tail = self.api("GET", f"api/v3/tasks/{task['id']}/logtail")
                lines.append(f"--- {task['name']} ({task['status']}):\n{tail}")
        return "\n".join(lines)[-6000:]

    def cancel(self, job_id: str, reason: str = "cancelled by the test") -> None:
        self.api("POST", f"api/v3/jobs/{job_id}/setstatus", {"status": "cancel-requested", "reason": reason})

    def delete_worker(self, worker_id: str) -> None:
        """Delete a worker (what the web interface's Delete does): the
        manager requeues the tasks it was running."""
        self.api("DELETE", f"api/v3/worker-mgt/workers/{worker_id}")
