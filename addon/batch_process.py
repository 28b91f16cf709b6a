"""The batch job's process: where standard output goes, Ctrl-C and
SIGTERM, the progress bar, the lines a render farm reads, files written
beside their place and what a killed job leaves, and peak memory
(``batch`` runs the job in it).

Blender writes its own lines from C to file descriptor 1, so for the job
that descriptor points at standard error and only what a program reads
goes to the real standard output.  A signal is noted, never raised inside
Blender: the job stops after the frame being rendered, a second signal at
once.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Callable, Sequence, TextIO

EXIT_INTERRUPTED = 130


class Interrupted(Exception):
    """Ctrl-C or SIGTERM, seen between two steps of the job."""


def _flush_c_streams() -> None:
    """Blender's C stdio buffers lines of its own: flush them to the
    descriptor they were written for before it is pointed elsewhere."""
    with contextlib.suppress(OSError, AttributeError, TypeError):
        ctypes.CDLL(None).fflush(None)


class BlenderOutputToStderr:
    """For the job, file descriptor 1 (where Blender's C code prints
    ``Saved:``, ``Info:``, ``STATUS ...``) is standard error; the stream
    returned by ``__enter__`` is the real standard output."""

    def __enter__(self) -> TextIO:
        sys.stdout.flush()
        _flush_c_streams()
        self._saved = os.dup(1)
        os.dup2(2, 1)
        self.stdout = os.fdopen(os.dup(self._saved), "w")
        return self.stdout

    def __exit__(self, *exc) -> None:
        self.stdout.close()
        sys.stdout.flush()
        _flush_c_streams()
        os.dup2(self._saved, 1)
        os.close(self._saved)


class StopRequest:
    """Ctrl-C or SIGTERM ends the job after the frame being rendered (kept
    whole), a second one at once (``on_abort`` runs, then exit 130).
    Without ``on_abort`` the signals are only noted, to be handed on
    (:meth:`signals`): render.py's start-up, before the extension that
    holds the job is installed, is one.

    The handlers only note the signal: a KeyboardInterrupt raised inside
    bpy's import or an operator is swallowed there or leaves Blender half
    set up.  Python runs handlers only between bytecodes of the main
    thread, which stays in Blender's C code for a whole render, so the
    wakeup socket also carries each signal at once to a watching thread.
    ``pending`` holds signals received before the job took over (read
    once its own handlers are in place, so none falls between).  The
    wakeup socket also counts the signals another handler swallows (Blender's
    extension installer puts in one of its own for SIGINT)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, pending: Sequence[int] = (), on_abort: Callable[[], None] | None = None):
        self.signal: int | None = None
        self.on_abort = on_abort
        self._pending = pending
        self._count = 0
        self._previous: dict = {}

    def _handle(self, signum: int, _frame) -> None:
        self.signal = signum

    def _watch(self) -> None:
        while self._reader.recv(1):
            self._count += 1
            self.signal = self.signal or signal.SIGINT
            if self._count >= 2 and self.on_abort is not None:
                self.on_abort()
                os._exit(EXIT_INTERRUPTED)

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal came."""
        if self.signal is not None:
            raise Interrupted

    def signals(self) -> list[int]:
        """The signals so far, those received before it and those another
        handler swallowed too: the ``pending`` of the one that takes over."""
        if self.signal is None:
            return []
        return [self.signal] * max(self._count, 1)

    def __enter__(self) -> StopRequest:
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        if self._pending:
            self.signal, self._count = self._pending[0], len(self._pending)
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="fixed-function-stop", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        signal.set_wakeup_fd(self._previous_fd)
        for sig, handler in self._previous.items():
            # None: a handler set outside Python (Blender's own, in the
            # blender binary), which Python cannot put back.
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        self._writer.close()  # the watcher's recv returns empty: it ends
        self._thread.join()
        self._reader.close()


def peak_memory_mib() -> float | None:
    """The process's peak resident memory so far (None where the platform
    does not say: ``resource`` is POSIX only)."""
    try:
        import resource
    except ImportError:
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return round(peak / (1024 * 1024 if sys.platform == "darwin" else 1024), 1)


def progress(done: int, total: int, frame: int, seconds: float, stream: TextIO | None = None) -> None:
    """A progress bar on standard error (redrawn in place on a terminal)."""
    stream = stream or sys.stderr
    width = 24
    filled = width * done // max(total, 1)
    end = "\n" if done == total or not stream.isatty() else "\r"
    stream.write(f"[{'#' * filled}{'-' * (width - filled)}] {done}/{total} frame {frame}: {seconds:.2f} s{end}")
    stream.flush()


# --------------------------------------------------------------------------
# What a render farm reads


def timecode(seconds: float) -> str:
    """A duration as Blender prints it (``MM:SS.hh``, ``HH:MM:SS.hh`` past
    an hour)."""
    hundredths = max(0, round(seconds * 100))
    hours, rest = divmod(hundredths, 360000)
    minutes, rest = divmod(rest, 6000)
    text = f"{minutes:02d}:{rest // 100:02d}.{rest % 100:02d}"
    return f"{hours:02d}:{text}" if hours else text


def saved_lines(path: Path, seconds: float) -> str:
    """Blender's lines for a frame written (``Saved: '...'``, ``Time: ...``),
    which render farm managers read: Flamenco takes the first for its
    last-rendered preview and the second for the task's progress."""
    return f"Saved: '{os.path.abspath(path)}'\nTime: {timecode(seconds)}\n"


def skipped_line(path: Path) -> str:
    """Blender's line for a frame --skip-existing keeps (a step of progress
    for Flamenco too)."""
    return f"Skipping existing frame '{os.path.abspath(path)}'\n"


# --------------------------------------------------------------------------
# Files written beside their place, and what a killed job leaves

#: Every file the job writes is first written as this, beside its place.
PART_PREFIX = ".ff-part-"
_PART = re.compile(re.escape(PART_PREFIX) + r"(?P<host>[^~]*)-(?P<pid>\d+)~")


def _own_prefix() -> str:
    return f"{PART_PREFIX}{socket.gethostname()}-{os.getpid()}~"


def part_path(path: Path) -> Path:
    """Where ``path`` is written before it is moved into place: in its own
    folder (one file system, so the move is atomic), hidden, named by
    machine and process, so that a leftover of a killed job can be told
    apart from the file of a job still running."""
    return path.with_name(_own_prefix() + path.name)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` of this machine runs (or may: no permission
    to ask counts as running)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_stale_parts(folder: Path) -> list[Path]:
    """Remove the part files that jobs of this machine which are no longer
    running left in ``folder`` (a machine that went down before its
    :class:`Cleaner` ran); the files removed."""
    host, removed = socket.gethostname(), list[Path]()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = _PART.match(entry.name)
        if match and match["host"] == host and not process_alive(int(match["pid"])):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


#: The cleaner: reads the paths to remove, one a line, until the job's end
#: of the pipe closes (however the job ended), then removes them; a path
#: ending in '/' stands for the part files of the job in that folder.
_CLEANER = r"""
prefix=$1; shift
while IFS= read -r line; do set -- "$@" "$line"; done
for path in "$@"; do
  case $path in
    */) for part in "$path$prefix"*; do [ -e "$part" ] && rm -f -- "$part"; done ;;
    *) rm -rf -- "$path" ;;
  esac
done
"""


class Cleaner:
    """A small process that removes what the job leaves the moment the job
    ends, however it ends: a render farm stops a task with SIGKILL
    (Flamenco does), which runs none of the job's own clean-up.  The job
    tells it each folder it writes frames to (:meth:`add_parts`) and each
    temporary path (:meth:`add`); when the job's process ends, the kernel
    closes the pipe and the cleaner removes them.  It runs in a session of
    its own, on no output of the job's, so neither a Ctrl-C to the job's
    process group nor a reader waiting for the job's output waits on it.
    Where there is no POSIX shell (Windows) there is no cleaner."""

    def __init__(self):
        self._process: subprocess.Popen | None = None
        self._sent: set[str] = set()

    def __enter__(self) -> Cleaner:
        if os.name == "posix":
            with contextlib.suppress(OSError):
                self._process = subprocess.Popen(
                    ["/bin/sh", "-c", _CLEANER, "fixed-function-cleaner", _own_prefix()],
                    stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                    start_new_session=True, text=True)
        return self

    def _send(self, line: str) -> None:
        stdin = self._process.stdin if self._process is not None else None
        if stdin is None or line in self._sent or "\n" in line:
            return
        self._sent.add(line)
        with contextlib.suppress(OSError, ValueError):
            stdin.write(line + "\n")
            stdin.flush()

    def add(self, path: Path) -> None:
        """Remove ``path`` (a file or a folder) when the job ends."""
        self._send(os.path.abspath(path).rstrip("/"))

    def add_parts(self, folder: Path) -> None:
        """Remove the job's part files in ``folder`` when the job ends."""
        self._send(os.path.abspath(folder).rstrip("/") + "/")

    def __exit__(self, *exc) -> None:
        """The job's own end: the cleaner removes what is left (the job's
        own clean-up ran: usually nothing) and ends."""
        if self._process is not None:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                self._process.stdin.close()  # type: ignore[union-attr]
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._process.wait(timeout=5)
            self._process = None
