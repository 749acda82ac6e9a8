"""Task files: loading, every kind of problem (with its place), the vocabulary."""

from __future__ import annotations

import copy
import textwrap
from pathlib import Path

import pytest

from tandem.planner import (
    AgentKind,
    Command,
    TaskError,
    check_task,
    load_task,
    task_from_dict,
    task_from_yaml,
)

MINIMAL = {
    "name": "minimal",
    "root": "ab",
    "nodes": [{"name": "a", "solved": True}, {"name": "b", "solved": True}, {"name": "ab"}],
    "hyperarcs": [
        {
            "name": "join",
            "parent": "ab",
            "children": ["a", "b"],
            "cost": 2,
            "actions": [{"action": "Join", "agent": "robot"}],
        }
    ],
}


def problems_of(data: dict) -> list[tuple[str, str]]:
    with pytest.raises(TaskError) as caught:
        task_from_dict(data)
    return [(problem.path, problem.message) for problem in caught.value.problems]


def edited(**changes) -> dict:
    data = copy.deepcopy(MINIMAL)
    data.update(changes)
    return data


def test_minimal_task_loads_with_defaults():
    task = task_from_dict(MINIMAL)
    hyperarc = task.hyperarcs[0]
    assert (hyperarc.sequential, hyperarc.retries, hyperarc.cost) == (True, 1, 2.0)
    assert task.nodes[2].cost == 0.0 and not task.nodes[2].solved
    assert task.agents["robot"].kind == AgentKind.ROBOT  # inferred without an agents section


def test_every_fixture_loads(fixture_task):
    for path in sorted(Path(__file__).parent.joinpath("fixtures").glob("*.yaml")):
        assert check_task(path) == [], path.name
        assert fixture_task(path.stem).description


def test_shipped_screwing_task(screwing, fixture_task):
    """tasks/screwing.yaml is the paper's graph (as converted) plus a vocabulary."""
    converted = fixture_task("screwing_darvish2017")
    assert screwing.nodes == converted.nodes
    assert screwing.hyperarcs == converted.hyperarcs
    commands = {"initialise", "stop", "position", "grasp", "leave", "handover", "hold"}
    for hyperarc in screwing.hyperarcs:
        for step in hyperarc.steps:
            for agent in step.agents:
                if screwing.kind(agent) == AgentKind.ROBOT:
                    command = screwing.command(agent, step.action)
                    assert command is not None and command.name in commands
                    assert command.parameters["arm"] in {"left", "right", "both"}
                else:
                    assert screwing.gesture(step.action) in {"pick_up", "put_down", "screwing"}
    assert screwing.command("right_arm", "Grasp") == Command(
        "grasp", {"arm": "right", "object": "plate"}
    )
    assert screwing.agents["both_arms"].resources == {"both_arms", "left_arm", "right_arm"}


@pytest.mark.parametrize(
    ("changes", "path", "message"),
    [
        ({"root": "nowhere"}, "root", "unknown node 'nowhere'"),
        ({"colour": "red"}, "colour", "unknown key 'colour'"),
        ({"name": 3}, "name", "non-empty name"),
        ({"nodes": None}, "nodes", "missing"),
        (
            {
                "nodes": [
                    {"name": "a", "solved": True},
                    {"name": "a"},
                    {"name": "b", "solved": True},
                    {"name": "ab"},
                ]
            },
            "nodes[1].name",
            "duplicate node name 'a'",
        ),
        (
            {
                "nodes": [
                    {"name": "a", "solved": True},
                    {"name": "b", "solved": True},
                    {"name": "ab", "cost": -1},
                ]
            },
            "nodes[2].cost",
            "not negative",
        ),
        (
            {
                "nodes": [
                    {"name": "a", "solved": True},
                    {"name": "b", "solved": True},
                    {"name": "ab", "cost": float("nan")},
                ]
            },
            "nodes[2].cost",
            "finite",
        ),
        (
            {
                "nodes": [
                    {"name": "a", "solved": "yes"},
                    {"name": "b", "solved": True},
                    {"name": "ab"},
                ]
            },
            "nodes[0].solved",
            "true or false",
        ),
        (
            {
                "nodes": [
                    {"name": "a", "solved": True},
                    {"name": "b", "solved": True},
                    {"name": "ab", "weight": 1},
                ]
            },
            "nodes[2].weight",
            "unknown key",
        ),
    ],
)
def test_top_level_and_node_problems(changes, path, message):
    found = problems_of(edited(**changes))
    assert any(p == path and message in m for p, m in found), found


def hyperarc_problems(**changes) -> list[tuple[str, str]]:
    data = copy.deepcopy(MINIMAL)
    data["hyperarcs"][0].update(changes)
    return problems_of(data)


@pytest.mark.parametrize(
    ("changes", "path", "message"),
    [
        ({"parent": "zz"}, "hyperarcs[0].parent", "unknown node 'zz'"),
        ({"children": ["a", "zz"]}, "hyperarcs[0].children[1]", "unknown node 'zz'"),
        ({"children": ["a", "a"]}, "hyperarcs[0].children[1]", "listed twice"),
        ({"children": []}, "hyperarcs[0].children", "non-empty list"),
        ({"parent": "a"}, "hyperarcs[0].parent", "marked solved"),
        ({"cost": "cheap"}, "hyperarcs[0].cost", "must be a number"),
        ({"cost": -0.5}, "hyperarcs[0].cost", "not negative"),
        ({"sequential": 1}, "hyperarcs[0].sequential", "true or false"),
        ({"retries": -1}, "hyperarcs[0].retries", "whole number"),
        ({"retries": 1.5}, "hyperarcs[0].retries", "whole number"),
        ({"actions": []}, "hyperarcs[0].actions", "at least one action"),
        ({"actions": ["Join"]}, "hyperarcs[0].actions[0]", "must be a mapping"),
        ({"actions": [{"action": "Join"}]}, "hyperarcs[0].actions[0].agent", "missing"),
        (
            {"actions": [{"action": "Join", "agent": []}]},
            "hyperarcs[0].actions[0].agent",
            "non-empty list",
        ),
        (
            {"actions": [{"action": "Join", "agent": "robot", "speed": 2}]},
            "hyperarcs[0].actions[0].speed",
            "unknown key",
        ),
        ({"weight": 2}, "hyperarcs[0].weight", "unknown key"),
    ],
)
def test_hyperarc_problems(changes, path, message):
    found = hyperarc_problems(**changes)
    assert any(p == path and message in m for p, m in found), found


def test_duplicate_hyperarc_name():
    data = copy.deepcopy(MINIMAL)
    data["hyperarcs"].append(copy.deepcopy(data["hyperarcs"][0]))
    assert ("hyperarcs[1].name", "duplicate hyperarc name 'join'") in problems_of(data)


def test_cycle_is_reported_at_a_hyperarc_on_it():
    data = edited(
        nodes=[{"name": "a", "solved": True}, {"name": "x"}, {"name": "y"}, {"name": "r"}],
        root="r",
    )
    step = [{"action": "Go", "agent": "robot"}]
    data["hyperarcs"] = [
        {"name": "r1", "parent": "r", "children": ["x"], "actions": step},
        {"name": "x1", "parent": "x", "children": ["y"], "actions": step},
        {"name": "y1", "parent": "y", "children": ["x", "a"], "actions": step},
    ]
    assert ("hyperarcs[1]", "cycle through nodes x, y") in problems_of(data)
    data["hyperarcs"][1]["children"] = ["x"]
    assert any("own child" in m for p, m in problems_of(data) if p == "hyperarcs[1].children[0]")


def test_root_the_leaves_cannot_reach():
    data = edited(nodes=[{"name": "a", "solved": True}, {"name": "b"}, {"name": "ab"}])
    data["hyperarcs"].append(
        {
            "name": "loop",
            "parent": "b",
            "children": ["ab"],
            "actions": [{"action": "X", "agent": "robot"}],
        }
    )
    found = problems_of(data)
    assert any(p == "hyperarcs[0]" and "cycle" in m for p, m in found)
    data["hyperarcs"].pop()
    found = problems_of(data)
    assert ("root", "root 'ab' cannot be solved from the solved nodes") in found
    assert any(p == "nodes[1]" and "no hyperarc leads to it" in m for p, m in found)


def test_unknown_agents_and_actions_when_declared():
    data = edited(
        agents={
            "human": {"kind": "human"},
            "arm": {"kind": "robot", "arm": "left"},
            "both": {"kind": "robot", "uses": ["arm", "ghost"]},
            "odd": {"kind": "alien"},
        },
        actions={
            "Place": {"command": "position", "pose": "p"},
            "Wave": {},
            "Nod": {"gesture": "nod", "pose": "x"},
        },
    )
    data["hyperarcs"][0]["actions"] = [
        {"action": "Join", "agent": "arm"},
        {"action": "Place", "agent": ["arm", "nobody"]},
        {"action": "Nod", "agent": "arm"},
        {"action": "Place", "agent": "human"},
    ]
    found = problems_of(data)
    expected = [
        ("agents.odd.kind", "must be human or robot"),
        ("agents.both.uses[1]", "unknown agent 'ghost'"),
        ("actions.Wave", "needs a gesture"),
        ("actions.Nod.pose", "unknown key"),
        ("hyperarcs[0].actions[0].action", "unknown action 'Join'"),
        ("hyperarcs[0].actions[1].agent[1]", "unknown agent 'nobody'"),
        ("hyperarcs[0].actions[2]", "has no command"),
        ("hyperarcs[0].actions[3]", "has no gesture"),
    ]
    for path, message in expected:
        assert any(p == path and message in m for p, m in found), (path, found)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_file_problems_carry_file_and_line(tmp_path):
    path = write(
        tmp_path,
        """\
        name: broken
        root: ab
        nodes:
          - {name: a, solved: true}
          - {name: b, solved: true}
          - {name: ab}
        hyperarcs:
          - name: join
            parent: ab
            children: [a, zz]
            cost: -3
            actions:
              - {action: Join, agent: robot}
        """,
    )
    problems = check_task(path)
    located = {(p.path, p.line) for p in problems}
    assert ("hyperarcs[0].children[1]", 10) in located
    assert ("hyperarcs[0].cost", 11) in located
    children = next(p for p in problems if p.path == "hyperarcs[0].children[1]")
    assert str(children) == f"{path}:10: hyperarcs[0].children[1]: unknown node 'zz'"
    with pytest.raises(TaskError) as caught:
        load_task(path)
    assert len(caught.value.problems) == len(problems) >= 2


def test_yaml_syntax_and_duplicate_keys(tmp_path):
    problems = check_task(write(tmp_path, "name: x\nnodes: [a, b\n"))
    assert len(problems) == 1 and "not valid YAML" in problems[0].message
    assert problems[0].line is not None
    duplicated = textwrap.dedent(
        """\
        name: minimal
        root: ab
        root: ab
        nodes: [{name: a, solved: true}, {name: b, solved: true}, {name: ab}]
        hyperarcs: [{name: j, parent: ab, children: [a, b], actions: [{action: J, agent: r}]}]
        """
    )
    problems = check_task(write(tmp_path, duplicated))
    assert [(p.path, p.line, p.message) for p in problems] == [
        ("root", 3, "key given more than once")
    ]
    missing = check_task(tmp_path / "absent.yaml")
    assert len(missing) == 1 and "cannot read" in missing[0].message


def test_not_a_mapping(tmp_path):
    assert "must be a mapping" in check_task(write(tmp_path, "- 1\n- 2\n"))[0].message


def test_the_documented_example_is_valid():
    text = (Path(__file__).parents[2] / "docs" / "task-format.md").read_text()
    example = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    task = task_from_yaml(example, "docs/task-format.md")
    assert task.hyperarcs[1].retries == 2 and not task.hyperarcs[1].sequential
    assert task.command("left_arm", "Grasp") == Command("grasp", {"arm": "left", "object": "plate"})


def test_an_empty_graph_cannot_solve_its_root():
    data = {"name": "empty", "root": "missing", "nodes": [], "hyperarcs": []}
    assert problems_of(data) == [("root", "root 'missing' cannot be solved from the solved nodes")]
