"""The batch job's process: where standard output goes, Ctrl-C and
SIGTERM, the progress bar and peak memory (``batch`` runs the job in it).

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
import signal
import socket
import sys
import threading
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

    The handlers only note the signal: a KeyboardInterrupt raised inside
    bpy's import or an operator is swallowed there or leaves Blender half
    set up.  Python runs handlers only between bytecodes of the main
    thread, which stays in Blender's C code for a whole render, so the
    wakeup socket also carries each signal at once to a watching thread.
    ``pending`` holds signals received before the job took over (read
    once its own handlers are in place, so none falls between)."""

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
            if self._count >= 2:
                if self.on_abort is not None:
                    self.on_abort()
                os._exit(EXIT_INTERRUPTED)

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal came."""
        if self.signal is not None:
            raise Interrupted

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
