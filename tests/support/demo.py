"""Test helper: ``tandem demo`` as a process on a router of its own."""

from __future__ import annotations

import json
import os
import subprocess
import threading
from collections.abc import Callable
from pathlib import Path

from tandem.config import BusConfig, loopback_cell
from tandem.human import DEMO_PERSON
from tandem.launcher import tandem_command

PIPELINE_PERSON = str(DEMO_PERSON)
"""The person of the end-to-end demo tests: the demo's own, held out of the shipped HAR
model's training (docs/human.md)."""


def run_demo(
    tmp_path: Path,
    *arguments: str,
    timeout_s: float = 400.0,
    cwd: Path | None = None,
    during: Callable[[BusConfig], None] | None = None,
    sim_time: bool = True,
) -> tuple[int, dict, str]:
    """Runs ``tandem demo --headless --json --person PIPELINE_PERSON ARGUMENTS`` with its log in
    ``tmp_path`` (from the folder ``cwd``, by default this one), under simulated time unless
    told (``--sim-time``: the cell runs as fast as its services allow), and ``during(config)``
    in a thread meanwhile, ``config`` the cell's bus; returns the exit code, the JSON summary
    (empty if none) and the log (stderr and the cell's)."""
    config, env = loopback_cell(f"demo{os.getpid()}", tmp_path / "state")
    env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    if during is not None:
        threading.Thread(target=during, args=(config,), daemon=True).start()
    result = subprocess.run(
        [
            *tandem_command("demo", "--headless", "--json"),
            "--log",
            str(tmp_path / "cell.log"),
            "--person",
            PIPELINE_PERSON,
            *(("--sim-time",) if sim_time else ()),
            *arguments,
        ],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    summary = json.loads(result.stdout) if result.stdout.strip().startswith("{") else {}
    cell_log = tmp_path / "cell.log"
    log = result.stderr + (cell_log.read_text() if cell_log.exists() else "")
    return result.returncode, summary, log
