"""Motion files: the shipped one fits its task; a bad one is refused naming every problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.human import MotionFileError, Primitive, find_motions, load_motions, motions_from_dict
from tandem.planner import find_task, load_task

TASK = load_task(find_task("screwing"))


def test_the_screwing_motions_give_every_human_action_of_every_hyperarc() -> None:
    motions = load_motions(find_motions(TASK), TASK)
    assert motions.motion("PutDown", "h5") == (Primitive("place", "screw", seat="plate_hole"),)
    assert motions.motion("PutDown", "h2") == (Primitive("return", "screwdriver"),)
    drive = motions.motion("Screwing", "h3")[0]
    assert (drive.kind, drive.object, drive.tool, drive.strokes) == (
        "drive",
        "plate_hole",
        "screwdriver",
        40,  # up to: the person stops once the screw is driven fully in
    )
    assert motions.motion("Screwing", "h4")[0].strokes == 5  # nothing in the hole to drive
    assert drive.tip == (0.0, 0.0, 0.109)
    assert drive.gesture == "screwing"
    assert motions.motion("PickUp") == (Primitive("take", "screw"),)  # out of context
    assert motions.names() == ({"screw", "screwdriver"}, {"plate_hole"})


def test_a_bad_motion_file_names_each_problem() -> None:
    data = {
        "task": "other",
        "extra": 1,
        "actions": {"Grasp": [{"take": "plate"}]},
        "hyperarcs": {
            "h9": {},
            "h5": {
                "PickUp": [{"tak": "screw"}],
                "PutDown": [{"place": "screw"}],
            },
            "h3": {"PickUp": [{"take": "screwdriver"}], "Screwing": [{"drive": "x", "strokes": 0}]},
            "h4": {
                "PickUp": [{"take": "screwdriver"}],
                "Screwing": [{"drive": "x", "tool": "screwdriver", "handle": [0, 0, 0.1]}],
            },
            "h2": {"PutDown": [{"drive": "x", "handle": [0, 0]}]},
        },
    }
    with pytest.raises(MotionFileError) as raised:
        motions_from_dict(data, TASK, "bad.yaml")
    lines = str(raised.value).splitlines()
    expected = [
        "bad.yaml: extra: unknown key",
        "bad.yaml: task: 'other' is not the task's name",
        "bad.yaml: actions.Grasp: not a human action of the task",
        "bad.yaml: hyperarcs.h9: not a hyperarc of the task",
        "bad.yaml: hyperarcs.h5.PickUp[0]: expected a mapping with one of take",
        "bad.yaml: hyperarcs.h5.PutDown[0]: place needs seat",
        "bad.yaml: hyperarcs.h3.Screwing[0].strokes: must be in [1, 50], got 0",
        "bad.yaml: hyperarcs.h4.Screwing[0].handle: a handle is for driving by hand",
        "bad.yaml: hyperarcs.h2.PutDown[0].handle: expected [x, y, z] within 1 m, got [0, 0]",
        "bad.yaml: hyperarcs.h7: no motion for its human action ScrewingInitial",
    ]
    for start in expected:
        assert any(line.startswith(start) for line in lines), (start, lines)


def test_a_missing_or_broken_file_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(MotionFileError, match="cannot read"):
        load_motions(tmp_path / "none.yaml", TASK)
    broken = tmp_path / "broken.yaml"
    broken.write_text("task: screwing\nactions: [\n")
    with pytest.raises(MotionFileError, match=r"broken.yaml:\d+: not valid YAML"):
        load_motions(broken, TASK)


def test_a_robots_action_may_ask_the_persons_part_of_a_handover_only() -> None:
    data = {
        "task": "screwing",
        "actions": {name: [{"take": "screw"}] for name in ("PickUp", "PutDown", "Screwing")}
        | {"ScrewingInitial": [{"drive": "plate_hole"}]},
        "hyperarcs": {
            "h1": {"UnGrasp": [{"receive": "plate"}]},
            "h8": {"Grasp": [{"take": "plate"}]},
        },
    }
    with pytest.raises(MotionFileError, match=r"hyperarcs.h8.Grasp: a robot's action takes"):
        motions_from_dict(data, TASK, "robot.yaml")
    del data["hyperarcs"]["h8"]  # type: ignore[attr-defined]
    read = motions_from_dict(data, TASK, "robot.yaml")
    assert read.robot == {("h1", "UnGrasp"): (Primitive("receive", "plate"),)}
    assert "plate" in read.names()[0]
