"""``tandem bench loop``: the live control loop's period while reach-checked commands arrive.

A cell of its own on loopback (``tandem router``, the kinematic sim and the controller as
processes, on the wall clock) runs its 500 Hz loop through alternating phases: ``idle`` (no
command) and ``commands`` (a ``position`` command every :data:`COMMAND_EVERY_S`, the arms in
turn, cycling through the backend's named poses, each superseding the arm's last: every one is
checked for reach off the control thread before it runs). At the end of each
:data:`WINDOW_S` the controller's health is read: ``period_us_median`` and ``period_us_p99``
of its latest 1000 periods (wall time from one step's start to the next's), ``rate_hz`` and
``overruns``.

Per phase it reports the windows' figures (median and worst of the p99s, the lowest rate, the
overruns), the commands sent and the feedback they had. Targets (issue 19, "keeps 500 Hz"),
fixed before the first measurement: with commands arriving, every window's rate is at least
:data:`MIN_RATE_HZ` and its p99 period under two periods (:data:`MAX_P99_US`: no step skips
a period in 99 of 100).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

from tandem.baxter import ARMS
from tandem.bus import Bus
from tandem.config import loopback_cell
from tandem.launcher import tandem_command
from tandem.messages import TOPICS, RobotCommand, RobotFeedback
from tandem.status import first_status

from .errors import ControllerError
from .service import DEFAULT_PERIOD_S

__all__ = [
    "COMMAND_EVERY_S",
    "MAX_P99_US",
    "MIN_RATE_HZ",
    "PHASES",
    "WINDOW_S",
    "format_report",
    "run_benchmark",
]

PERIOD_US = DEFAULT_PERIOD_S * 1e6
"""The controller's default period [us]."""
WINDOW_S = 2.0
"""How long each window lasts [s]: the 1000 periods the controller's health is over."""
WINDOWS_PER_PHASE = 3
ROUNDS = 2
"""Each phase runs this many times, alternating, so that a change of load hits both alike."""
PHASES = ("idle", "commands")
COMMAND_EVERY_S = 0.25
"""A new ``position`` command this often while commands arrive [s]."""
MIN_RATE_HZ = 495.0
MAX_P99_US = 2 * PERIOD_US
READY_TIMEOUT_S = 60.0


def run_benchmark(rounds: int = ROUNDS, windows: int = WINDOWS_PER_PHASE) -> dict[str, Any]:
    """Starts the cell, runs ``rounds`` of both phases of ``windows`` windows each, stops it;
    the report of the module's docstring."""
    if rounds < 1 or windows < 1:
        raise ControllerError(f"rounds {rounds} and windows {windows}: need at least 1 each")
    with tempfile.TemporaryDirectory(prefix="tandem-bench-loop-") as scratch:
        prefix = f"benchloop{os.getpid()}"
        config, environment = loopback_cell(prefix, Path(scratch) / "state")
        environment["TANDEM_LOG"] = "WARNING"
        processes = [
            subprocess.Popen(tandem_command(*arguments), env=environment, stdin=subprocess.DEVNULL)
            for arguments in (
                ("router",),
                ("run", "sim", "--backend", "kinematic", "--headless"),
                ("run", "controller"),
            )
        ]
        try:
            with Bus("bench-loop", config) as bus:
                return _measure(bus, rounds, windows)
        finally:
            for process in reversed(processes):
                process.terminate()
            for process in processes:
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


class _Commands:
    """Sends a ``position`` command every :data:`COMMAND_EVERY_S` between :meth:`start` and
    :meth:`stop`, and counts the feedback of the commands it sent."""

    def __init__(self, bus: Bus, poses: dict[str, list[str]]) -> None:
        self.publisher = bus.publisher(TOPICS.robot_command)
        self.poses = poses
        self.sent = 0
        self.feedback: Counter[str] = Counter()
        self.sending = threading.Event()
        self.stopped = threading.Event()
        self._lock = threading.Lock()  # sending and its count
        self._feedback_lock = threading.Lock()  # never held across a put
        bus.subscribe(TOPICS.robot_feedback, self._on_feedback)
        self._thread = threading.Thread(target=self._send, name="bench-commands", daemon=True)
        self._thread.start()

    def _on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        if feedback.id.startswith("loop-"):
            with self._feedback_lock:
                self.feedback[feedback.status] += 1

    def counts(self) -> dict[str, int]:
        with self._feedback_lock:
            return dict(self.feedback)

    def start(self) -> int:
        """Starts sending; returns how many were sent before."""
        with self._lock:
            self.sending.set()
            return self.sent

    def stop(self) -> int:
        """Stops sending; returns how many were sent in all."""
        with self._lock:
            self.sending.clear()
            return self.sent

    def _send(self) -> None:
        while not self.stopped.is_set():
            if not self.sending.wait(0.1):
                continue
            with self._lock:
                if not self.sending.is_set():
                    continue
                arm = ARMS[self.sent % len(ARMS)]
                names = self.poses[arm]
                pose = names[(self.sent // len(ARMS)) % len(names)]
                command = {"id": f"loop-{self.sent}", "command": "position", "arm": arm}
                self.publisher.put(RobotCommand.from_dict({**command, "pose": pose}))
                self.sent += 1
            self.stopped.wait(COMMAND_EVERY_S)


def _controller_health(bus: Bus) -> dict[str, Any] | None:
    status = first_status(bus, "controller")
    return None if status is None else dict(status.health)


def _named_poses(bus: Bus) -> dict[str, list[str]]:
    """Per arm, the pose names its ``position`` command may name (``arm/name`` entries and
    the arm-less ones)."""
    described = bus.query_one(TOPICS.describe, timeout_s=5.0)
    poses: dict[str, list[str]] = {arm: [] for arm in ARMS}
    for name in sorted(described.named_poses):
        arm, _, pose = name.rpartition("/")
        for each in ARMS if not arm else (arm,):
            if each in poses and pose not in poses[each]:
                poses[each].append(pose)
    if not all(poses.values()):
        raise ControllerError(f"the backend names no pose for some arm: {poses}")
    return poses


def _wait_ready(bus: Bus) -> None:
    """Until the controller steps at its rate over a whole window."""
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        health = _controller_health(bus)
        if health and (health.get("rate_hz") or 0.0) > 0.0 and health.get("period_us_p99"):
            return
        time.sleep(0.5)
    raise ControllerError(f"the controller did not step within {READY_TIMEOUT_S:g} s")


def _measure(bus: Bus, rounds: int, windows: int) -> dict[str, Any]:
    _wait_ready(bus)
    commands = _Commands(bus, _named_poses(bus))
    time.sleep(WINDOW_S)  # a whole window of steady stepping before the first
    figures: dict[str, list[dict[str, float]]] = {phase: [] for phase in PHASES}
    sent = dict.fromkeys(PHASES, 0)
    try:
        for _ in range(rounds):
            for phase in PHASES:
                first_sent = commands.start() if phase == "commands" else commands.sent
                before = _controller_health(bus) or {}
                for _ in range(windows):
                    time.sleep(WINDOW_S)
                    health = _controller_health(bus) or {}
                    figures[phase].append(
                        {
                            "period_us_median": float(health.get("period_us_median") or 0.0),
                            "period_us_p99": float(health.get("period_us_p99") or 0.0),
                            "rate_hz": float(health.get("rate_hz") or 0.0),
                            "overruns": float(health.get("overruns") or 0.0)
                            - float(before.get("overruns") or 0.0),
                        }
                    )
                    before = health
                sent[phase] += commands.stop() - first_sent
                time.sleep(COMMAND_EVERY_S)  # the last command's check is not in the next phase
    finally:
        commands.stopped.set()
    report: dict[str, Any] = {
        "period_us": PERIOD_US,
        "window_s": WINDOW_S,
        "command_every_s": COMMAND_EVERY_S,
        "targets": {"rate_hz_min": MIN_RATE_HZ, "period_us_p99_max": MAX_P99_US},
        "phases": {},
    }
    for phase in PHASES:
        windows_figures = figures[phase]
        p99 = [window["period_us_p99"] for window in windows_figures]
        report["phases"][phase] = {
            "windows": len(windows_figures),
            "period_us_median": statistics.median(w["period_us_median"] for w in windows_figures),
            "period_us_p99_median": statistics.median(p99),
            "period_us_p99_worst": max(p99),
            "rate_hz_lowest": min(w["rate_hz"] for w in windows_figures),
            "overruns": sum(w["overruns"] for w in windows_figures),
            "commands_sent": sent[phase],
        }
    report["feedback"] = commands.counts()
    loaded = report["phases"]["commands"]
    report["met"] = (
        loaded["rate_hz_lowest"] >= MIN_RATE_HZ and loaded["period_us_p99_worst"] < MAX_P99_US
    )
    return report


def format_report(report: dict[str, Any]) -> str:
    """The report as a table a person reads."""
    lines = [
        f"control period {report['period_us']:.0f} us; windows of {report['window_s']:g} s;"
        f" a command every {report['command_every_s']:g} s in 'commands'",
        f"{'phase':<10} {'windows':>7} {'median us':>10} {'p99 us':>8} {'worst p99':>10}"
        f" {'lowest Hz':>10} {'overruns':>9} {'sent':>5}",
    ]
    for phase, figures in report["phases"].items():
        lines.append(
            f"{phase:<10} {figures['windows']:>7} {figures['period_us_median']:>10.0f}"
            f" {figures['period_us_p99_median']:>8.0f} {figures['period_us_p99_worst']:>10.0f}"
            f" {figures['rate_hz_lowest']:>10.1f} {figures['overruns']:>9.0f}"
            f" {figures['commands_sent']:>5}"
        )
    counts = sorted(report["feedback"].items())
    feedback = ", ".join(f"{status} {count}" for status, count in counts)
    lines.append(f"feedback of the commands: {feedback or 'none'}")
    lines.append(f"targets met: {'yes' if report['met'] else 'no'}")
    return "\n".join(lines)
