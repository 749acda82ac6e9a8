"""Offscreen pictures of the MuJoCo cell: PNG snapshots and GIF recordings.

Needs an OpenGL backend without a display: ``MUJOCO_GL=egl`` (the package's default when
there is no display and the variable is unset) or ``MUJOCO_GL=osmesa`` (Debian package
``libosmesa6``). MuJoCo reads the variable when it is imported. Shadows are off: a 640 x 480
frame then takes about 0.15 s on a CPU.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import BackendError
from .mujoco_backend import MujocoBackend

__all__ = ["CAMERA", "GifRecorder", "RenderError", "Snapshotter", "save_png"]

CAMERA = "cell"


class RenderError(BackendError):
    """No OpenGL backend works here, or a picture cannot be written."""


class Snapshotter:
    """Renders the backend's current state from a named camera.

    Args:
        backend: The MuJoCo backend to look at.
        width: Image width [px].
        height: Image height [px].
        camera: Camera name in the model.
        shadows: Render shadows (several times slower on a CPU).

    Raises:
        RenderError: No OpenGL context can be created (names ``MUJOCO_GL``).
    """

    def __init__(
        self,
        backend: MujocoBackend,
        width: int = 640,
        height: int = 480,
        camera: str = CAMERA,
        shadows: bool = False,
    ) -> None:
        import mujoco

        if width <= 0 or height <= 0:
            raise ValueError(f"image size {width} x {height} must be positive")
        if camera not in [backend.model.camera(i).name for i in range(backend.model.ncam)]:
            raise ValueError(f"unknown camera {camera!r}")
        self.backend = backend
        self.camera = camera
        try:
            self._renderer = mujoco.Renderer(backend.model, height, width)
        except Exception as error:  # MuJoCo raises whatever the GL loader raised
            raise RenderError(
                f"no OpenGL with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
                f"{type(error).__name__}: {error} (try egl, or osmesa with libosmesa6)"
            ) from error
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows

    def frame(self) -> np.ndarray:
        """The current picture, (height, width, 3) uint8 RGB."""
        self._renderer.update_scene(self.backend.data, camera=self.camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()


def save_png(frame: np.ndarray, path: str | Path) -> Path:
    """Writes an RGB frame as PNG; raises RenderError when it cannot."""
    from PIL import Image

    target = Path(path)
    try:
        Image.fromarray(frame).save(target, format="PNG")
    except (OSError, ValueError) as error:
        raise RenderError(f"{target}: cannot write the PNG: {error}") from error
    return target


class GifRecorder:
    """Collects frames and writes them as an animated GIF at ``fps`` frames per second."""

    def __init__(self, path: str | Path, fps: float = 10.0) -> None:
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.path = Path(path)
        self.fps = fps
        self.frames: list[np.ndarray] = []

    def add(self, frame: np.ndarray) -> None:
        self.frames.append(frame)

    def write(self) -> Path:
        """Writes the GIF; raises RenderError without frames or when it cannot write."""
        from PIL import Image

        if not self.frames:
            raise RenderError(f"{self.path}: no frames recorded")
        images = [Image.fromarray(frame) for frame in self.frames]
        try:
            images[0].save(
                self.path,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                duration=round(1000 / self.fps),
                loop=0,
            )
        except (OSError, ValueError) as error:
            raise RenderError(f"{self.path}: cannot write the GIF: {error}") from error
        return self.path
