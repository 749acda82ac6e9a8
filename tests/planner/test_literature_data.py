"""The converted fixtures against the shared literature data sets and their expected optima.

Skipped where the shared data folder is absent; the planner tests themselves use only the
fixtures in the repository.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from planner_bruteforce import all_completions

from tandem.planner import Event, Planner

AGENT_NAMES = {
    "Human": "human",
    "LeftArm": "left_arm",
    "RightArm": "right_arm",
    "LeftArm+RightArm": "both_arms",
}
CONVERSIONS = {
    "screwing_task_darvish2017.json": "screwing_darvish2017",
    "table_assembly_2legs_darvish_tro2021.json": "table_2legs_darvish2021",
    "demello_sanderson_4part.json": "demello_sanderson_4part",
    "ikea_chair_uhtp_additive.json": "ikea_chair_uhtp",
    "probe_or_sibling_and_shared_leaf.json": "probe_shared_leaf",
}
# Scenario ids of the data sets, each turned into a test in test_planner.py.
SCENARIO_TESTS = {
    "human_follows": "test_human_follows_after_h8",
    "human_deviates_h5": "test_human_deviates_to_h5",
    "human_starts_h7": "test_human_starts_h7",
    "null_mode": "test_null_mode",
}


def initial_trees(task):
    solved = np.array([n.solved for n in task.nodes])
    return all_completions(
        task, solved, np.zeros(len(task.nodes), bool), np.zeros(len(task.hyperarcs), bool)
    )


def names(task, hyperarcs) -> set[str]:
    return {task.hyperarcs[h].name for h in hyperarcs}


@pytest.mark.parametrize(("source", "stem"), sorted(CONVERSIONS.items()))
def test_fixture_is_the_data_set_verbatim(shared_data, fixture_task, source, stem):
    data = json.loads((shared_data / source).read_text())
    task = fixture_task(stem)
    assert task.root == data["root"]
    assert [(n.name, n.cost, n.solved) for n in task.nodes] == [
        (n["name"], n["cost"], n["initially_solved"]) for n in data["nodes"]
    ]
    for hyperarc, original in zip(task.hyperarcs, data["hyperarcs"], strict=True):
        assert (hyperarc.name, hyperarc.parent, list(hyperarc.children), hyperarc.cost) == (
            original["name"],
            original["parent"],
            original["children"],
            original["cost"],
        )
        assert hyperarc.sequential == original.get("sequential", True)
        if original["actions"]:
            assert [(s.action, s.agents) for s in hyperarc.steps] == [
                (a["name"], (AGENT_NAMES.get(a["agent"], a["agent"]),)) for a in original["actions"]
            ]


@pytest.mark.parametrize(("source", "stem"), sorted(CONVERSIONS.items()))
def test_expected_optimum(shared_data, fixture_task, source, stem):
    expected = json.loads((shared_data / source).read_text())["expected"]
    task = fixture_task(stem)
    state = Planner(task).state()
    assert state.remaining_cost == expected["optimal_cost"]
    trees = initial_trees(task)
    assert min(cost for cost, _ in trees) == expected["optimal_cost"]
    single = expected.get("optimal_hyperarcs") or expected.get("optimal_hyperarcs_consistent")
    optima = [set(tree) for tree in expected.get("optimal_solution_trees", [])]
    if single:
        optima.append(set(single))
    if optima:
        assert set(state.plan) in optima
    if "number_of_solution_trees" in expected:
        assert len(trees) == expected["number_of_solution_trees"]
    if "all_costs_sorted" in expected:
        assert sorted(cost for cost, _ in trees) == expected["all_costs_sorted"]
    if "all_solution_trees" in expected:
        assert sorted((cost, sorted(names(task, tree))) for cost, tree in trees) == sorted(
            (t["cost"], sorted(t["hyperarcs"])) for t in expected["all_solution_trees"]
        )
    if "number_of_optimal_solution_trees" in expected:
        optimal = [tree for cost, tree in trees if cost == expected["optimal_cost"]]
        assert len(optimal) == expected["number_of_optimal_solution_trees"]


def test_probe_expectations(shared_data, fixture_task):
    expected = json.loads((shared_data / "probe_or_sibling_and_shared_leaf.json").read_text())[
        "expected"
    ]
    task = fixture_task("probe_shared_leaf")
    trees = {frozenset(names(task, tree)) for _, tree in initial_trees(task)}
    assert frozenset(expected["naive_tree_semantics_also_cost_2"]) not in trees  # b used twice
    planner = Planner(task)
    planner.apply(Event("human", "hP2"))
    state = planner.state()
    after = expected["after_hP2_done"]
    assert state.remaining_cost == after["correct_remaining_cost"]
    assert state.plan[0] == after["correct_next"]
    assert state.hyperarcs["hP1"] == "inactive"


def test_every_scenario_has_a_test(shared_data):
    data = json.loads((shared_data / "screwing_task_darvish2017.json").read_text())
    import test_planner

    ids = {scenario["id"] for scenario in data["expected"]["scenarios"]}
    assert ids == set(SCENARIO_TESTS)
    assert all(hasattr(test_planner, name) for name in SCENARIO_TESTS.values())
