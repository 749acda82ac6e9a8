"""The compiled work cell, cached on disk (``mj_saveModel``) so that a start takes 0.1 s
instead of seconds of mesh decoding.

The cache lives in ``$TANDEM_CACHE_DIR``, else ``$XDG_CACHE_HOME/tandem``, else
``~/.cache/tandem``. An entry is keyed by the versions of MuJoCo, example-robot-data and
Pinocchio, the scene file's bytes and the source of the model builders, so any change
rebuilds it.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from importlib import metadata
from pathlib import Path

import mujoco

from . import baxter_model, workcell
from .scene import Scene

__all__ = ["cache_dir", "cache_key", "load_workcell_model"]

log = logging.getLogger("tandem.sim")

PACKAGES = ("mujoco", "example-robot-data", "pin")


def cache_dir() -> Path:
    """Where compiled models are kept."""
    explicit = os.environ.get("TANDEM_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "tandem"


def cache_key(scene: Scene) -> str:
    """Hex digest of everything the compiled model depends on."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        digest.update(f"{package}=={metadata.version(package)};".encode())
    digest.update(scene.source.read_bytes())
    for module in (baxter_model, workcell):
        digest.update(Path(str(module.__file__)).read_bytes())
    return digest.hexdigest()


def load_workcell_model(scene: Scene, *, use_cache: bool = True) -> mujoco.MjModel:
    """The compiled cell of ``scene``, from the cache when it holds it (stored there after a
    build; an unwritable cache only costs the next start its build time)."""
    path = cache_dir() / f"workcell-{cache_key(scene)[:24]}.mjb"
    if use_cache and path.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(path))
        except ValueError as error:
            log.warning("%s: unreadable cached model, rebuilding: %s", path, error)
    model = workcell.workcell_spec(scene).compile()
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
                temporary = Path(tmp.name)
            mujoco.mj_saveModel(model, str(temporary), None)
            temporary.replace(path)
        except OSError as error:
            log.warning("cannot cache the compiled model in %s: %s", path.parent, error)
    return model
