"""``make lint``: ruff on the whole checkout, and mypy on the shipped code
(addon/, core/, nodes/ and the extension's ``__init__.py``), both as
configured in pyproject.toml, with the versions of requirements-dev.txt.

    .venv/lint/bin/python devtools/lint.py

mypy reads the shipped code as the package Blender loads it (its relative
imports climb to the extension's root), so it is given a temporary folder
where the checkout is named ``fixed_function``; its messages are printed
with the checkout's own paths.  Exit status 1 if either finds anything.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "fixed_function"
#: What mypy checks: the code the zip ships.
SHIPPED = ("__init__.py", "addon", "core", "nodes")


def ruff() -> int:
    command = [sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", str(ROOT)]
    return subprocess.run(command, cwd=ROOT).returncode


def mypy() -> int:
    with tempfile.TemporaryDirectory(prefix="ff-lint-") as folder:
        (Path(folder) / PACKAGE).symlink_to(ROOT, target_is_directory=True)
        result = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
                                 "--cache-dir", str(Path(folder) / "cache"),
                                 *(f"{PACKAGE}/{path}" for path in SHIPPED)],
                                cwd=folder, capture_output=True, text=True)
    sys.stdout.write(result.stdout.replace(f"{PACKAGE}/", ""))
    sys.stderr.write(result.stderr)
    return result.returncode


def main() -> int:
    statuses = {"ruff": ruff(), "mypy": mypy()}
    failed = [name for name, status in statuses.items() if status]
    print(f"lint: {'failed: ' + ', '.join(failed) if failed else 'ruff and mypy found nothing'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
