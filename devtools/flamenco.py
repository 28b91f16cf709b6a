"""Build (or reuse) a real Flamenco manager and worker for the farm tests.

Flamenco's source lives beside the repository (``../shared/vendor/flamenco``,
read only in CI). Its binaries are built once into a cache folder outside the
repository, keyed by a hash of the source tree, and reused while that source
is unchanged: the manager's first build takes minutes on 2 cores. Nothing of
Flamenco is committed to this repository.

Run as a script it prints the folder holding ``flamenco-manager`` and
``flamenco-worker``::

    .venv/bin/python devtools/flamenco.py
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SOURCE = REPO.parent / "shared" / "vendor" / "flamenco"
VERSION = "3.9-beta1"
LDFLAGS = (
    f"-X projects.blender.org/studio/flamenco/internal/appinfo.ApplicationVersion={VERSION}"
    " -X projects.blender.org/studio/flamenco/internal/appinfo.ReleaseCycle=beta"
)
BINARIES = ("flamenco-manager", "flamenco-worker")


def source_dir() -> Path:
    """Flamenco's source: FF_FLAMENCO_SOURCE, else ``../shared/vendor/flamenco``
    beside this repository, else beside the local repository this one was
    cloned from (``.ci/run`` tests a clone in a temporary folder)."""
    if os.environ.get("FF_FLAMENCO_SOURCE"):
        return Path(os.environ["FF_FLAMENCO_SOURCE"])
    if (SOURCE / "go.mod").is_file():
        return SOURCE
    origin = subprocess.run(["git", "-C", str(REPO), "config", "--get", "remote.origin.url"],
                            capture_output=True, text=True).stdout.strip()
    if origin and Path(origin).is_dir():
        beside_origin = Path(origin).resolve().parent / "shared" / "vendor" / "flamenco"
        if (beside_origin / "go.mod").is_file():
            return beside_origin
    return SOURCE


def source_hash(source: Path) -> str:
    """A hash of every file's path and content, so a changed source builds anew."""
    digest = hashlib.sha256()
    for path in sorted(p for p in source.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(source)).encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_dir(source: Path) -> Path:
    """Where this source's binaries are kept: outside the repository."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "fixed-function" / "flamenco" / source_hash(source)


def built(folder: Path) -> bool:
    """True when both binaries are there (they are moved in only once complete)."""
    return all((folder / name).is_file() for name in BINARIES)


def build(source: Path | None = None, log=sys.stderr) -> Path:
    """Return the folder with both binaries, building them when not cached."""
    source = source or source_dir()
    if not (source / "go.mod").is_file():
        raise FileNotFoundError(f"Flamenco's source is not at {source} (see its SOURCE.md)")
    folder = cache_dir(source)
    if built(folder):
        return folder
    if shutil.which("go") is None:
        raise FileNotFoundError("the Go toolchain ('go') is needed to build Flamenco")
    folder.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, CGO_ENABLED="0", GOFLAGS="-buildvcs=false")
    # Built into a temporary sibling, moved in whole: a killed build leaves no half cache.
    staging = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=folder.parent))
    try:
        subprocess.run(["go", "mod", "download"], cwd=source, env=env, check=True, stdout=log, stderr=log)
        for name in BINARIES:
            subprocess.run(
                ["go", "build", "-ldflags", LDFLAGS, "-o", str(staging / name), f"./cmd/{name}"],
                cwd=source, env=env, check=True, stdout=log, stderr=log,
            )
        try:
            staging.rename(folder)
        except OSError:
            if not built(folder):  # another build won the race: keep its result
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, help="Flamenco's source tree")
    args = parser.parse_args(argv)
    print(build(args.source))
    return 0


if __name__ == "__main__":
    sys.exit(main())
