#!/usr/bin/env python3
"""Set up and run dualcrane from a fresh clone with nothing but Python 3.11 and git.

    python3 dev.py run [ARGS...]   # create .venv, install, run `dualcrane run ARGS` (default scenario)
    python3 dev.py test [ARGS...]  # create .venv, install with test extras, run pytest ARGS
    python3 dev.py paper [ARGS...] # the full reproduction of the dissertation's tables
    python3 dev.py shell CMD...    # any command inside the environment

The virtual environment lives in .venv next to this file (override with DUALCRANE_VENV);
the project is installed in editable mode, so code changes need no reinstall.
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("DUALCRANE_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".dualcrane-installed"


def ensure_env() -> None:
    if sys.version_info < (3, 11):
        sys.exit(f"dev.py: Python >= 3.11 is required, this is {sys.version.split()[0]}")
    if not PY.exists():
        print(f"dev.py: creating virtual environment {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    pyproject = ROOT / "pyproject.toml"
    if not STAMP.exists() or STAMP.stat().st_mtime < pyproject.stat().st_mtime:
        print("dev.py: installing dualcrane and its dependencies", flush=True)
        subprocess.run([str(PY), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
        subprocess.run([str(PY), "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]"], check=True)
        STAMP.write_text("ok\n")


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    cmd, rest = argv[0], argv[1:]
    ensure_env()
    env = dict(os.environ, MPLBACKEND="Agg")
    if cmd == "run":
        full = [str(BIN / "dualcrane"), "run", *rest]
    elif cmd == "paper":
        full = [str(BIN / "dualcrane"), "paper", *rest]
    elif cmd == "test":
        full = [str(PY), "-m", "pytest", *rest]
    elif cmd == "shell":
        full = rest
    else:
        sys.exit(f"dev.py: unknown command {cmd!r} (run, test, paper, shell)")
    return subprocess.run(full, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
