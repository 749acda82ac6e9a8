"""``tandem bench cooperation``: who does what, and one whole run of each policy."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.human.bench import ORDERS, aggregate, plan_run, run_benchmark
from tandem.human.errors import HumanError

PERSONS = range(1000, 1020)


def test_a_person_always_makes_the_same_choices() -> None:
    for person in PERSONS:
        assert plan_run(person, "screwing") == plan_run(person, "screwing")
    orders = {plan_run(person, "screwing").order for person in PERSONS}
    assert orders == set(ORDERS["screwing"])  # the population holds both orders
    assert {plan_run(person, "table").order for person in PERSONS} == set(ORDERS["table"])
    assert any(plan_run(person, task).mistake for person in PERSONS for task in ORDERS)


def test_unknown_tasks_and_training_persons_are_refused() -> None:
    with pytest.raises(HumanError, match="unknown task 'dance'"):
        plan_run(1000, "dance")
    with pytest.raises(HumanError, match="12 is in HAR's training set"):
        run_benchmark(range(12, 13), ("screwing",))


def test_a_run_not_completed_counts_as_longer_than_any_completed_in_the_median_of_all() -> None:
    def run(makespan: float | None) -> dict:
        return {
            "completed": makespan is not None,
            "makespan_s": makespan,
            "realtime_factor": 4.0,
            "stalls": [],
            "null_episodes_s": [],
            "ambiguous_episodes_s": [],
        }

    three = aggregate([run(30.0), run(None), run(10.0)])
    assert three["makespan_s_median"] == 20.0  # the completed ones
    assert three["makespan_s_median_all_runs"] == 30.0  # 10, 30, unfinished
    assert aggregate([run(10.0), run(None), run(None)])["makespan_s_median_all_runs"] is None


@pytest.mark.slow
def test_a_driver_first_person_completes_with_either_policy(tmp_path: Path) -> None:
    person = next(p for p in PERSONS if plan_run(p, "screwing").order == "driver-first")
    plot = tmp_path / "makespans.png"
    report = run_benchmark(range(person, person + 1), ("screwing",), plot=plot, workdir=tmp_path)
    adaptive, fixed = report["runs"]
    for run in (adaptive, fixed):
        assert run["completed"], run
        assert run["plan_executed"] == ["h8", "h4", "h2", "h1"], run
        assert run["makespan_s"] > 0 and run["realtime_factor"] > 0
        assert 0 <= run["robot_idle_s"] < run["makespan_s"]
        assert 0 <= run["human_idle_s"] < run["makespan_s"]
        assert run["har_misses"] == 0 and run["stalls"] == [], run
    assert report["completion_rate"] == 1.0 and report["baseline"]["completion_rate"] == 1.0
    assert report["baseline_makespan_s_median"] == fixed["makespan_s"]
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_a_person_who_connects_a_table_leg_does_so_with_the_adaptive_planner_only(
    tmp_path: Path,
) -> None:
    """The adaptive planner leaves leg 1 to the person who takes it as soon as its way is
    open; the fixed plan has the robot connect both legs, the person's way never opens."""
    person = next(
        p
        for p in PERSONS
        if plan_run(p, "table").order == "leg1-alone" and not plan_run(p, "table").mistake
    )
    report = run_benchmark(range(person, person + 1), ("table",), workdir=tmp_path)
    adaptive, fixed = report["runs"]
    assert adaptive["completed"] and fixed["completed"], report["runs"]
    assert adaptive["plan_executed"] == ["h0", "h5_human", "h7", "h31"], adaptive
    assert fixed["plan_executed"] == ["h0", "h2", "h7", "h31"], fixed
    assert adaptive["har_misses"] == 0 and adaptive["har_insertions"] == 0, adaptive
    # the person worked for several seconds with the adaptive planner only
    assert adaptive["human_idle_s"] < fixed["human_idle_s"] - 5.0, report["runs"]
