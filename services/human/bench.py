"""``tandem bench cooperation``: complete cooperations over a population of people never seen.

Each run is a ``tandem demo`` of its own (router, every service and the simulated person as
real processes on a port of their own) on the kinematic backend under simulated time, with a
held-out person of :mod:`tandem.human.population`. Who the person is decides, reproducibly
(:func:`plan_run`), the order they choose among the task's allowed ones (:data:`ORDERS`,
with :data:`ORDER_PREFERENCE`) and whether they make a mistake (:data:`MISTAKE_RATE`: HAR
reports a screwing they never made, once they are done, as a recogniser's insertion would).
Every person runs twice: with the adaptive planner, and with the fixed-order baseline (the
robot follows the cheapest plan found at the start, ``tandem demo --fixed-order``).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tandem.bus import Bus, NoReply
from tandem.config import BusConfig, loopback_cell
from tandem.inject import injected_gesture
from tandem.launcher import tandem_command
from tandem.messages import TOPICS, PlannerState
from tandem.services import HUMAN

from .errors import HumanError
from .population import HELD_OUT_START, is_held_out

__all__ = [
    "MISTAKE_RATE",
    "ORDERS",
    "ORDER_PREFERENCE",
    "RunPlan",
    "aggregate",
    "format_report",
    "plan_run",
    "plot_makespans",
    "run_benchmark",
]

ORDERS: dict[str, dict[str, str]] = {
    "screwing": {
        "driver-first": "PickUp,Screwing,PutDown",
        "screw-first": "PickUp@h5,PutDown,PickUp,Screwing,PutDown",
    },
    "table": {
        "robot-alone": "",
        "leg1-alone": "PickUpLeg1@h5_human,ScrewLeg1",
        "leg2-alone": "PickUpLeg2@h10_human,ScrewLeg2",
    },
}
"""The orders a person may choose, by task: their part, as ``tandem demo --human-sequence``.
In the screwing task the person drives the screw with the driver (the plan's expectation),
or first places the screw by hand (h5). In the table task the person leaves the assembly to
the robot (the plan's expectation), or connects leg 1 (h5_human) or leg 2 (h10_human) alone:
they take the leg as soon as its way is open (the tabletop in place; for leg 2, leg 1
connected), while the robot sets off for it, set it in its slot and screw it in by hand."""
ORDER_PREFERENCE: dict[str, dict[str, float]] = {
    "screwing": {"driver-first": 0.65, "screw-first": 0.35},
    "table": {"robot-alone": 0.5, "leg1-alone": 0.3, "leg2-alone": 0.2},
}
"""The share of persons who choose each order."""
MISTAKE_RATE = 0.25
"""The share of runs in which HAR reports a gesture the person never made."""
WRONG_GESTURE = "screwing"
RUN_TIMEOUT_S = 400.0


class RunPlan(NamedTuple):
    """What a person does in a run: the order chosen and whether a wrong gesture comes."""

    person: int
    task: str
    order: str
    sequence: str
    mistake: bool


def plan_run(person: int, task: str) -> RunPlan:
    """The order ``person`` chooses in ``task`` and whether their run has a mistake: drawn
    from the person's id, so the same person always does the same."""
    if task not in ORDERS:
        raise HumanError(f"--tasks: unknown task {task!r}; expected some of {', '.join(ORDERS)}")
    rng = np.random.default_rng([person, sorted(ORDERS).index(task), 22])
    names = list(ORDERS[task])
    weights = np.array([ORDER_PREFERENCE[task][name] for name in names])
    order = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    mistake = bool(rng.random() < MISTAKE_RATE)
    return RunPlan(person, task, order, ORDERS[task][order], mistake)


def run_benchmark(
    persons: range = range(HELD_OUT_START, HELD_OUT_START + 20),
    tasks: tuple[str, ...] = ("screwing", "table"),
    baseline: bool = True,
    plot: Path | None = None,
    workdir: Path | None = None,
) -> dict[str, Any]:
    """Runs every person of ``persons`` in every task, adaptive and (with ``baseline``)
    fixed-order; returns the runs and their aggregates, and draws them into ``plot`` (PNG)
    when given."""
    seen = [person for person in persons if not is_held_out(person)]
    if seen:
        raise HumanError(f"--persons: {seen[0]} is in HAR's training set; use held-out ids")
    plans = [plan_run(person, task) for task in tasks for person in persons]
    policies = ("adaptive", "fixed") if baseline else ("adaptive",)
    started = time.monotonic()
    runs = []
    with tempfile.TemporaryDirectory(prefix="tandem-cooperation-", dir=workdir) as scratch:
        for index, run in enumerate(plans):
            for policy in policies:
                directory = Path(scratch) / f"{index}-{policy}"
                runs.append(_run(run, policy, directory))
    wall_s = time.monotonic() - started
    report: dict[str, Any] = {
        "persons": f"{persons.start}-{persons.stop - 1}",
        "tasks": list(tasks),
        "runs": runs,
        "wall_s": wall_s,
        **aggregate([run for run in runs if run["policy"] == "adaptive"]),
    }
    fixed = [run for run in runs if run["policy"] == "fixed"]
    if fixed:
        report["baseline"] = aggregate(fixed)
        report["baseline_makespan_s_median"] = report["baseline"]["makespan_s_median"]
        report |= _paired(runs)
    if plot is not None:
        plot_makespans(runs, plot)
        report["plot"] = str(plot)
    return report


def _run(run: RunPlan, policy: str, directory: Path) -> dict[str, Any]:
    """One cooperation: ``tandem demo`` on a cell of its own, with the run's mistake."""
    directory.mkdir(parents=True)
    prefix = f"coop{os.getpid()}x{directory.name.replace('-', 'x')}"
    config, cell = loopback_cell(prefix, directory / "state")
    environment = dict(cell, TANDEM_LOG="WARNING")
    command = [
        *tandem_command("demo", "--headless", "--json", "--sim-time"),
        *("--backend", "kinematic", "--task", run.task, "--person", str(run.person)),
        *("--seed", str(run.person), "--human-sequence", run.sequence),
        *("--log", str(directory / "cell.log")),
        *(("--fixed-order",) if policy == "fixed" else ()),
    ]
    done = threading.Event()
    injected: list[float] = []
    if run.mistake:
        threading.Thread(
            target=_wrong_gesture, args=(config, run, done, injected), daemon=True
        ).start()
    started = time.monotonic()
    try:
        result = subprocess.run(
            command,
            env=environment,
            capture_output=True,
            text=True,
            timeout=RUN_TIMEOUT_S,
        )
        stdout, code = result.stdout, result.returncode
    except subprocess.TimeoutExpired as expired:
        stdout, code = str(expired.stdout or ""), -1
    finally:
        done.set()
    summary = json.loads(stdout) if stdout.strip().startswith("{") else {}
    return {
        "person": run.person,
        "task": run.task,
        "policy": policy,
        "order": run.order,
        "mistake": run.mistake,
        "wrong_gestures_injected": len(injected),
        "completed": bool(summary.get("solved")) and code == 0,
        "makespan_s": summary.get("makespan_s"),
        "human_idle_s": summary.get("human_idle_s"),
        "robot_idle_s": summary.get("robot_idle_s"),
        "har_misses": summary.get("har_misses"),
        "har_insertions": summary.get("har_insertions"),
        "null_episodes_s": summary.get("null_episodes_s", []),
        "ambiguous_episodes_s": summary.get("ambiguous_episodes_s", []),
        "stalls": summary.get("stalls", []),
        "plan_executed": summary.get("plan_executed", []),
        "realtime_factor": summary.get("realtime_factor"),
        "wall_s": time.monotonic() - started,
        "error": summary.get("error", "" if code == 0 else f"tandem demo exited with {code}"),
    }


def _wrong_gesture(
    config: BusConfig, run: RunPlan, done: threading.Event, injected: list[float]
) -> None:
    """Once the person's part is recognised and the plan's first hyperarc is done, HAR
    reports a :data:`WRONG_GESTURE` the person never made."""
    states: list[PlannerState] = []
    try:
        with Bus("cooperation-bench", config, connect_timeout_s=RUN_TIMEOUT_S) as bus:
            gestures = bus.publisher(TOPICS.gesture)
            bus.subscribe(TOPICS.planner_state, lambda state, key: states.append(state))
            while not done.wait(0.05):
                state = states[-1] if states else None
                if state is None or state.solved or not _part_done(bus):
                    continue
                if "done" in state.hyperarcs.values():
                    gestures.put(injected_gesture(WRONG_GESTURE, 0.9, "operator"))
                    injected.append(time.monotonic())
                    done.wait(0.1)  # let the sample leave before the session closes
                    return
    except Exception as error:  # the run goes on without its mistake; the report says so
        print(f"cooperation bench: no wrong gesture: {error}", file=sys.stderr)


def _part_done(bus: Bus) -> bool:
    """Whether the person has performed every entry of their sequence (each recognised, or
    tried its last time)."""
    try:
        health = bus.query_one(TOPICS.status, 0.5, service=HUMAN.name).health
    except NoReply:
        return False
    return health.get("performed") == health.get("entries")


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """``completion_rate``, ``stalls``, ``makespan_s_median`` and its IQR (over the completed
    runs), ``makespan_s_median_all_runs`` (over every run, one not completed counting as
    longer than any completed; None when half or more were not), and the median
    ``realtime_factor`` of ``runs``."""
    makespans = [run["makespan_s"] for run in runs if run["completed"]]
    factors = [run["realtime_factor"] for run in runs if run["realtime_factor"]]
    quartiles = np.percentile(makespans, [25, 75]).tolist() if makespans else [None, None]
    every = sorted(makespans) + [math.inf] * (len(runs) - len(makespans))
    median_all = statistics.median(every) if every else math.inf
    return {
        "runs_count": len(runs),
        "completion_rate": sum(run["completed"] for run in runs) / len(runs) if runs else 0.0,
        "stalls": sum(len(run["stalls"]) for run in runs),
        "makespan_s_median": statistics.median(makespans) if makespans else None,
        "makespan_s_iqr": quartiles,
        "makespan_s_median_all_runs": median_all if math.isfinite(median_all) else None,
        "realtime_factor": statistics.median(factors) if factors else None,
        "null_episodes": sum(len(run["null_episodes_s"]) for run in runs),
        "ambiguous_episodes": sum(len(run["ambiguous_episodes_s"]) for run in runs),
    }


def _paired(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The makespans of the runs that both policies completed (same person and task): the
    fair comparison, since the medians above are over different sets of completed runs."""
    completed = {
        (run["person"], run["task"], run["policy"]): run["makespan_s"]
        for run in runs
        if run["completed"]
    }
    pairs = [
        (makespan, completed[(person, task, "fixed")])
        for (person, task, policy), makespan in completed.items()
        if policy == "adaptive" and (person, task, "fixed") in completed
    ]
    return {
        "paired_runs": len(pairs),
        "paired_makespan_s_median": statistics.median(a for a, _ in pairs) if pairs else None,
        "paired_baseline_makespan_s_median": (
            statistics.median(b for _, b in pairs) if pairs else None
        ),
    }


def plot_makespans(runs: list[dict[str, Any]], path: Path) -> None:
    """Makespan per person, one panel per task: a marker per order, filled for the adaptive
    planner and hollow for the fixed-order baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({run["task"] for run in runs})
    figure, axes = plt.subplots(len(tasks), 1, figsize=(8, 3 * len(tasks)), squeeze=False)
    markers = ("o", "s", "^", "D")
    for axis, task in zip(axes[:, 0], tasks, strict=True):
        orders = sorted({run["order"] for run in runs if run["task"] == task})
        for marker, order in zip(markers, orders, strict=False):
            for policy, face in (("adaptive", None), ("fixed", "none")):
                chosen = [
                    run
                    for run in runs
                    if run["task"] == task
                    and run["order"] == order
                    and run["policy"] == policy
                    and run["completed"]
                ]
                if chosen:
                    axis.scatter(
                        [run["person"] for run in chosen],
                        [run["makespan_s"] for run in chosen],
                        marker=marker,
                        facecolors=face,
                        edgecolors="C0" if policy == "adaptive" else "C3",
                        color="C0" if policy == "adaptive" else "C3",
                        label=f"{order}, {policy}",
                    )
        axis.set_title(f"{task}: makespan per person (cell time)")
        axis.set_xlabel("person")
        axis.set_ylabel("makespan [s]")
        axis.legend(fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def format_report(report: dict[str, Any]) -> str:
    """The aggregates, for a person."""
    lines = [f"persons {report['persons']}, tasks {', '.join(report['tasks'])}"]
    for name, block in (("adaptive", report), ("fixed-order", report.get("baseline"))):
        if block is None:
            continue
        low, high = block["makespan_s_iqr"]
        lines.append(
            f"{name:<12} completed {block['completion_rate']:.0%} of {block['runs_count']}, "
            f"stalls {block['stalls']}, makespan median {_number(block['makespan_s_median'])} s "
            f"(IQR {_number(low)}-{_number(high)}), over every run "
            f"{_number(block['makespan_s_median_all_runs'])} s, "
            f"realtime factor {_number(block['realtime_factor'])}"
        )
    if "paired_runs" in report:
        lines.append(
            f"both completed {report['paired_runs']}: makespan median adaptive "
            f"{_number(report['paired_makespan_s_median'])} s, fixed-order "
            f"{_number(report['paired_baseline_makespan_s_median'])} s"
        )
    lines.append(f"wall time {report['wall_s']:.0f} s")
    return "\n".join(lines)


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"
