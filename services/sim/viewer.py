"""The interactive MuJoCo viewer, opened only where a display exists.

``mujoco.viewer.launch_passive`` ends the process without a catchable error when there is no
display, so :func:`open_viewer` checks ``DISPLAY`` (or ``WAYLAND_DISPLAY``) first.
"""

from __future__ import annotations

import logging
import os
import time
from typing import TYPE_CHECKING

from .backend import Backend

if TYPE_CHECKING:
    from .mujoco_backend import MujocoBackend

__all__ = ["SYNC_PERIOD_S", "Viewer", "display_available", "open_viewer"]

log = logging.getLogger("tandem.sim")

SYNC_PERIOD_S = 1 / 60


def display_available() -> bool:
    """Whether a window can be opened (``DISPLAY`` or ``WAYLAND_DISPLAY`` is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Viewer:
    """A passive viewer window on a MuJoCo backend, refreshed at most 60 times a second."""

    def __init__(self, backend: MujocoBackend) -> None:
        import mujoco.viewer

        self.backend = backend
        self._handle = mujoco.viewer.launch_passive(backend.model, backend.data)
        self._last_sync_s = 0.0

    def sync(self) -> bool:
        """Shows the current state; False once the window was closed."""
        if not self._handle.is_running():
            return False
        now = time.monotonic()
        if now - self._last_sync_s >= SYNC_PERIOD_S:
            self._last_sync_s = now
            self._handle.sync()
        return True


def open_viewer(backend: Backend) -> Viewer | None:
    """A viewer on ``backend``, or None (logged) without a display or a MuJoCo model."""
    from .mujoco_backend import MujocoBackend  # not at the top: mujoco loads only when used

    if not isinstance(backend, MujocoBackend):
        log.info("the %s backend has nothing to show in a viewer", backend.name)
        return None
    if not display_available():
        log.warning("no DISPLAY: running headless")
        return None
    return Viewer(backend)
