#!/usr/bin/env python3
"""Sets up a local environment and runs the main jobs; needs only Python 3.11+ and pip.

    python3 dev.py demo    # create .venv if needed, install Tandem, run the screwing demo
    python3 dev.py test    # the same set-up, then lint and the whole test suite (as root,
                           # chromium is installed with apt-get for the browser tests)

Both are idempotent: the environment is (re)installed only when pyproject.toml changed, or
files were added to or removed from the package. The install is editable in setuptools'
strict mode: a tree of links to the sources (``build/__editable__.*``) on the path, which
editors and type checkers resolve like any installed package, and where every edit of a
source file is seen at once.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / "bin"
STAMP = VENV / ".tandem-installed"


def install_digest() -> str:
    """SHA-256 of ``pyproject.toml`` and of the names of the package's files: what the link
    tree of a strict editable install depends on."""
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes())
    for folder in ("shared", "services"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(ROOT)).encode() + b"\n")
    return digest.hexdigest()


def setup() -> None:
    """Creates ``.venv`` and installs the project with its test extras, when needed."""
    if sys.version_info < (3, 11):  # noqa: UP036 (runs under any python3, before the venv)
        sys.exit(f"Tandem needs Python 3.11 or newer, not {sys.version.split()[0]}")
    wanted = install_digest()
    if STAMP.exists() and STAMP.read_text() == wanted:
        return
    if not (BIN / "python").exists():
        print("creating .venv", flush=True)
        venv.create(VENV, with_pip=True)
    pip = [str(BIN / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
    print("installing Tandem and its dependencies into .venv", flush=True)
    strict = ["--config-settings", "editable_mode=strict"]
    subprocess.run([*pip, *strict, "-e", f"{ROOT}[test]"], check=True)
    STAMP.write_text(wanted)


def ensure_chromium() -> None:
    """Installs Debian's ``chromium`` for the console's browser tests when it is missing and
    this process may (root, with apt-get: a CI machine); otherwise those tests say why they
    cannot run."""
    if shutil.which("chromium") or not shutil.which("apt-get") or os.geteuid() != 0:
        return
    print("installing chromium for the browser tests (apt-get)", flush=True)
    environment = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-q"], check=True, env=environment)
    subprocess.run(
        ["apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium"],
        check=True,
        env=environment,
    )


def run(*command: str) -> None:
    """Runs a command from .venv/bin; exits with its code when it fails."""
    result = subprocess.run([str(BIN / command[0]), *command[1:]], cwd=ROOT)
    if result.returncode != 0:
        sys.exit(result.returncode)


def main() -> None:
    job = sys.argv[1] if len(sys.argv) > 1 else ""
    if job not in ("setup", "demo", "test"):
        sys.exit(__doc__)
    setup()
    if job == "demo":
        run("tandem", "demo", *sys.argv[2:])
    elif job == "test":
        os.environ.setdefault("MUJOCO_GL", "egl")
        run("ruff", "check", ".")
        run("ruff", "format", "--check", ".")
        run("mypy")
        run("tandem", "compose", "--check")
        ensure_chromium()
        run("python", "-m", "pytest", *sys.argv[2:])


if __name__ == "__main__":
    main()
