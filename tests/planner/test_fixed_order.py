"""The fixed-order baseline: a task cut to the cheapest plan found at the start."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.planner import Event, Planner, PlannerError, Result, find_task, load_task
from tandem.planner.fixed_order import cut_to_plan


@pytest.mark.parametrize("name", ["screwing", "table"])
def test_the_cut_task_has_only_the_initial_plan(tmp_path: Path, name: str) -> None:
    path = find_task(name)
    plan = cut_to_plan(path, tmp_path / "cut.yaml")
    assert plan == Planner(load_task(path)).state().plan
    cut = load_task(tmp_path / "cut.yaml")
    assert {arc.name for arc in cut.hyperarcs} == set(plan)
    assert Planner(cut).state().plan == plan
    assert Planner(cut).state().remaining_cost == Planner(load_task(path)).state().remaining_cost


def test_a_deviation_from_the_cut_plan_is_out_of_context(tmp_path: Path) -> None:
    cut_to_plan(find_task("screwing"), tmp_path / "cut.yaml")
    assert "h5" in {arc.name for arc in load_task(find_task("screwing")).hyperarcs}
    cut = load_task(tmp_path / "cut.yaml")
    assert "h5" not in {arc.name for arc in cut.hyperarcs}
    planner = Planner(cut)
    # the robot's h8; then the person puts the screw down first (h5): nothing expects it
    while not any(action.agent == "human" for action in planner.state().next):
        action = planner.state().next[0]
        planner.start(action)
        planner.apply(Event(action.agent, action.action, action.hyperarc))
    assert planner.apply(Event("human", "PickUp")).result == Result.APPLIED  # as h4's
    assert planner.apply(Event("human", "PutDown")).result == Result.OUT_OF_CONTEXT


def test_a_bad_task_is_refused_and_nothing_is_written(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\n")
    with pytest.raises(PlannerError):
        cut_to_plan(bad, tmp_path / "cut.yaml")
    assert not (tmp_path / "cut.yaml").exists()
