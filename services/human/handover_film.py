"""A short film of the robot handing a table leg to the person, for the docs.

``python -m tandem.human.handover_film --out docs/images/handover.gif`` runs ``tandem demo``
on the table task with leg 1's other ways made dear (h2, h3 and h5_human cost 10, as when the
robot's own ways are blocked), so the plan brings the leg to the middle pose and hands it to
the person (h1 + h4_human), who takes it, sets it in its slot and screws it in. The cell runs
on the kinematic backend on the wall clock, on a port of its own; a MuJoCo mirror of the table
cell, posed from the bus as ``tandem run recorder`` poses its own, is filmed from the handover
command until a few seconds after the person took the leg, cropped to the robot's left arm,
the middle pose and the person's hand. Needs offscreen rendering (``MUJOCO_GL=egl`` or
``osmesa``).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from tandem.bus import Bus
from tandem.config import BusConfig, loopback_cell
from tandem.launcher import tandem_command
from tandem.messages import (
    TOPICS,
    HumanHand,
    JointState,
    RobotCommand,
    RobotFeedback,
    WorldObjects,
)
from tandem.planner.shipped import SHIPPED_TASKS
from tandem.sim.mujoco_backend import MujocoBackend
from tandem.sim.render import Snapshotter
from tandem.sim.scene import load_scene

__all__ = ["film_handover", "main"]

DEAR_COST = 10.0
"""The cost given to leg 1's ways other than the handover to the person."""
FPS = 5.0
"""Frames a second, at most (each frame shows as long as it took: the wall clock's time)."""
AFTER_S = 4.0
"""Filmed after the handover succeeded [s]: the person's withdrawal with the leg."""
CROP = (120, 40, 480, 310)
"""The part of the recorder's 480 x 360 picture kept: the robot's left arm, the middle pose,
the legs' slots and the person's hand (left, top, right, bottom) [px]."""


def handover_task(directory: Path) -> Path:
    """The table task with h2, h3 and h5_human at :data:`DEAR_COST`, written into
    ``directory`` under the task's name (its motion file stays the person's)."""
    task = yaml.safe_load((SHIPPED_TASKS / "table.yaml").read_text())
    for hyperarc in task["hyperarcs"]:
        if hyperarc["name"] in ("h2", "h3", "h5_human"):
            hyperarc["cost"] = DEAR_COST
    path = directory / "table.yaml"
    path.write_text(yaml.safe_dump(task, sort_keys=False))
    return path


def film_handover(out: Path, timeout_s: float = 400.0) -> tuple[int, float]:
    """Films the handover into ``out`` (GIF); returns the frames and how long they last [s]."""
    with tempfile.TemporaryDirectory(prefix="tandem-handover-") as scratch:
        folder = Path(scratch)
        config, environment = loopback_cell(f"handover{os.getpid()}", folder / "state")
        film = _Film()
        stop = threading.Event()
        camera = threading.Thread(target=film.shoot, args=(config, stop), daemon=True)
        camera.start()
        command = [
            *tandem_command("demo", "--headless", "--json"),
            *("--task", str(handover_task(folder)), "--backend", "kinematic"),
            *("--human-sequence", "ScrewLeg1", "--log", str(folder / "cell.log")),
        ]
        try:
            result = subprocess.run(
                command, env=environment, capture_output=True, text=True, timeout=timeout_s
            )
        finally:
            stop.set()
            camera.join(timeout=30.0)
        if result.returncode != 0 or len(film.frames) < 2:
            raise SystemExit(
                f"the handover demo did not run through (exit {result.returncode}, "
                f"{len(film.frames)} frames): {result.stderr[-2000:]}"
            )
        return film.write(out), sum(film.durations_ms) / 1000.0


class _Film:
    """Frames of the cell as the bus shows it, from the handover command until
    :data:`AFTER_S` after it succeeded, at most :data:`FPS` a second."""

    def __init__(self) -> None:
        self.frames: list[np.ndarray] = []
        self.durations_ms: list[int] = []
        self.state: JointState | None = None
        self.objects: WorldObjects | None = None
        self.hand: HumanHand | None = None
        self.handover: str | None = None
        self.until = math.inf

    def shoot(self, config: BusConfig, stop: threading.Event) -> None:
        mirror = MujocoBackend(load_scene("table"))
        snapshotter = Snapshotter(mirror, width=480, height=360)
        try:
            with Bus("handover-film", config, connect_timeout_s=120.0) as bus:
                bus.subscribe(TOPICS.joint_state, lambda m, k: setattr(self, "state", m))
                bus.subscribe(TOPICS.world_objects, lambda m, k: setattr(self, "objects", m))
                bus.subscribe(TOPICS.human_hand, lambda m, k: setattr(self, "hand", m))
                bus.subscribe(TOPICS.robot_command, self._on_command)
                bus.subscribe(TOPICS.robot_feedback, self._on_feedback)
                last = None
                while not stop.wait(1.0 / FPS):
                    now = time.monotonic()
                    if self.handover is None or now > self.until:
                        continue
                    if self.state is None or self.objects is None:
                        continue
                    mirror.show(self.state, self.objects, self.hand)
                    self.frames.append(snapshotter.frame()[CROP[1] : CROP[3], CROP[0] : CROP[2]])
                    if last is not None:
                        self.durations_ms.append(round((now - last) * 1000))
                    last = now
        finally:
            snapshotter.close()

    def _on_command(self, command: RobotCommand, key: str) -> None:
        if command.command == "handover" and self.handover is None:
            self.handover = command.id

    def _on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        if feedback.id == self.handover and feedback.status == "succeeded":
            self.until = time.monotonic() + AFTER_S

    def write(self, out: Path) -> int:
        """Writes the frames as a GIF; returns how many."""
        from PIL import Image  # the renderer's dependency

        durations = [*self.durations_ms, self.durations_ms[-1] if self.durations_ms else 250]
        images = [Image.fromarray(frame) for frame in self.frames]
        out.parent.mkdir(parents=True, exist_ok=True)
        images[0].save(
            out, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True
        )
        return len(images)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tandem.human.handover_film")
    parser.add_argument("--out", type=Path, required=True, help="GIF file to write")
    arguments = parser.parse_args(argv)
    frames, seconds = film_handover(arguments.out)
    print(f"{arguments.out}: {frames} frames, {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
