"""``tandem bench sim``: real-time factor of the MuJoCo work cell and joint-state rate.

Two measurements:

* the backend loop as the service runs it (a velocity command, 4 ms of physics at 1 kHz, a
  joint state) with every arm joint moving on a sine, in this process: its real-time factor,
  median over rounds, next to that of the bare physics (``mj_step`` alone). Each factor is
  given per wall second and per CPU second of this process (the second is what one core
  gives when others compete for it). The cell first settles for ``SETTLE_S`` of backend time,
  as it is when a run starts: the objects lie at rest on the table (MuJoCo lets them sleep);
* ``python -m tandem.sim`` paced at real time on a router of its own: joint states received
  per wall second, median over one-second windows.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import mujoco
import numpy as np

from tandem.bus import Bus
from tandem.config import BusConfig, free_port
from tandem.messages import TOPICS, JointCommand, JointState

from .kinematics import ARM_JOINT_NAMES
from .mujoco_backend import MujocoBackend
from .scene import load_scene

__all__ = ["format_report", "run_benchmark"]

TICK_S = 0.004
SETTLE_S = 2.0
AMPLITUDE_RAD_S = 0.3
PERIOD_S = 2.0


def run_benchmark(rounds: int = 5, round_s: float = 1.0, rate_s: float = 3.0) -> dict[str, Any]:
    """Runs both measurements; ``round_s`` of backend time per round, ``rate_s`` of wall time
    for the publish rate."""
    if rounds < 1 or not round_s > 0 or not rate_s >= 1.0:
        raise ValueError("rounds >= 1, round_s > 0 and rate_s >= 1 are needed")
    build_start = time.perf_counter()
    backend = MujocoBackend(load_scene())
    load_s = time.perf_counter() - build_start
    _loop_factor(backend, SETTLE_S)
    loop, physics = [], []
    for _ in range(rounds):
        loop.append(_loop_factor(backend, round_s))
        physics.append(_physics_factor(backend, round_s))
    rates = _publish_rates(rate_s)
    return {
        "realtime_factor": statistics.median(wall for wall, _ in loop),
        "cpu_realtime_factor": statistics.median(cpu for _, cpu in loop),
        "physics_realtime_factor": statistics.median(wall for wall, _ in physics),
        "physics_cpu_realtime_factor": statistics.median(cpu for _, cpu in physics),
        "awake_trees": int(backend.data.ntree_awake),
        "trees": int(backend.model.ntree),
        "joint_state_rate_hz": statistics.median(rates) if rates else 0.0,
        "timestep_s": backend.model.opt.timestep,
        "rounds": rounds,
        "round_s": round_s,
        "model_load_s": load_s,
        "bodies": int(backend.model.nbody),
        "geoms": int(backend.model.ngeom),
        "dofs": int(backend.model.nv),
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as lines of text."""
    return "\n".join(
        [
            f"MuJoCo work cell, {report['dofs']} dofs, {report['geoms']} geoms, "
            f"dt = {report['timestep_s'] * 1000:g} ms (model load {report['model_load_s']:.2f} s)",
            f"realtime_factor          {report['realtime_factor']:8.1f} x  "
            f"(service loop, arms moving; median of {report['rounds']}; "
            f"{report['cpu_realtime_factor']:.1f} x per CPU second)",
            f"physics_realtime_factor  {report['physics_realtime_factor']:8.1f} x  "
            f"(mj_step only; {report['physics_cpu_realtime_factor']:.1f} x per CPU second)",
            f"awake trees              {report['awake_trees']:8d} of {report['trees']} "
            "(the others are objects asleep at rest)",
            f"joint_state_rate_hz      {report['joint_state_rate_hz']:8.1f} Hz "
            "(received, real-time pacing)",
        ]
    )


def _command(backend: MujocoBackend) -> JointCommand:
    """Every joint swings about home by AMPLITUDE / omega (about 0.1 rad), clear of the
    table; the right arm mirrors the left."""
    speed = AMPLITUDE_RAD_S * math.cos(2 * math.pi * backend.time_s / PERIOD_S)
    half = len(ARM_JOINT_NAMES) // 2
    velocities = (speed,) * half + (-speed,) * half
    return JointCommand(stamp=backend.time_s, names=ARM_JOINT_NAMES, velocities=velocities)


def _loop_factor(backend: MujocoBackend, duration_s: float) -> tuple[float, float]:
    """(wall, CPU) real-time factors of the service loop over ``duration_s`` of backend time."""
    start_s, start, start_cpu = backend.time_s, time.perf_counter(), time.process_time()
    while backend.time_s - start_s < duration_s:
        backend.command(_command(backend))
        backend.step(TICK_S)
        backend.joint_state()
    simulated = backend.time_s - start_s
    return (
        simulated / (time.perf_counter() - start),
        simulated / (time.process_time() - start_cpu),
    )


def _physics_factor(backend: MujocoBackend, duration_s: float) -> tuple[float, float]:
    """(wall, CPU) real-time factors of ``mj_step`` alone over ``duration_s``."""
    backend.command(_command(backend))
    backend.step(0.0)
    steps = round(duration_s / backend.model.opt.timestep)
    start, start_cpu = time.perf_counter(), time.process_time()
    mujoco.mj_step(backend.model, backend.data, nstep=steps)
    simulated = steps * backend.model.opt.timestep
    return (
        simulated / (time.perf_counter() - start),
        simulated / (time.process_time() - start_cpu),
    )


def _publish_rates(duration_s: float) -> list[float]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(connect=(endpoint,), listen=(endpoint,), prefix=f"bench{os.getpid()}")
    environment = dict(
        os.environ,
        TANDEM_CONNECT=endpoint,
        TANDEM_LISTEN=endpoint,
        TANDEM_PREFIX=config.prefix,
        TANDEM_LOG="WARNING",
    )
    processes = [
        subprocess.Popen([sys.executable, "-m", "tandem", "router"], env=environment),
        subprocess.Popen(
            [sys.executable, "-m", "tandem.sim", "--backend", "mujoco", "--headless"],
            env=environment,
            stdin=subprocess.DEVNULL,
        ),
    ]
    arrivals: list[float] = []
    lock = threading.Lock()

    def on_state(state: JointState, key: str) -> None:
        with lock:
            arrivals.append(time.monotonic())

    try:
        with Bus("bench-sim", config) as bus:
            bus.subscribe(TOPICS.joint_state, on_state)
            deadline = time.monotonic() + 60.0
            while not arrivals and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(duration_s + 0.5)
    finally:
        for process in reversed(processes):
            process.terminate()
            process.wait(timeout=20)
    with lock:
        stamps = np.array(arrivals)
    if stamps.size < 2:
        return []
    start = stamps[0] + 0.5  # after start-up
    windows = int(stamps[-1] - start)
    return [
        float(np.count_nonzero((stamps >= start + i) & (stamps < start + i + 1)))
        for i in range(windows)
    ]
