"""The console's library without a bus or a browser: the model fed with messages and the
time, the graph's layout, the page's controls and the logins."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import numpy as np
import pytest

from tandem.baxter import ARM_JOINTS
from tandem.console.controls import parse_control
from tandem.console.errors import ConsoleError, ControlError, LoginError
from tandem.console.graph_layout import layout_task
from tandem.console.model import ConsoleModel, waiting_reason
from tandem.console.sessions import Sessions, load_users, make_users, password_file
from tandem.controller import RobotModel
from tandem.messages import (
    BackendDescription,
    Gesture,
    HumanHand,
    JointState,
    NextAction,
    ObjectPose,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    ServiceStatus,
    Suggestion,
    WorldObjects,
)
from tandem.planner import find_task, load_task

TASK = load_task(find_task("screwing"))


def state(seq: int, **fields: object) -> PlannerState:
    values: dict[str, object] = dict(
        task="screwing",
        seq=seq,
        solved=False,
        mode="normal",
        remaining_cost=23.0,
        plan=("h8", "h4", "h2", "h1"),
        next=(NextAction("left_arm", "Approach-Point-0", "h8", started=True),),
        hypotheses=1,
        nodes={"plate_initialPos": "solved"},
        hyperarcs={"h8": "active"},
        run="r1",
    )
    values.update(fields)
    return PlannerState(**values)  # type: ignore[arg-type]


def pick_up(wait_s: float = 0.0) -> NextAction:
    return NextAction("human", "PickUp", "h4", wait_s=wait_s)


@pytest.fixture
def model() -> ConsoleModel:
    return ConsoleModel(("sim", "planner"), layout_task(TASK), started=100.0)


def test_a_state_updates_the_page_and_marks_mode_changes_and_steps(model) -> None:
    first = model.on_state(state(1), 100.5)
    assert first[0]["type"] == "state" and first[0]["mode"] == "normal"
    assert first[0]["suggestion"] == "Robot: Approach-Point-0 (left_arm)"
    assert [(u["kind"], u["text"], u["t"]) for u in first[1:]] == [("mode", "mode normal", 0.5)]
    assert model.on_state(state(1), 101.0) == []  # not newer
    assert model.on_state(state(2, progress={"h8": (0, 1)}), 101.5)[0]["progress"] == {"h8": 2}
    later = model.on_state(
        state(3, mode="ambiguous", reason="pick_up fits h4 or h5", hyperarcs={"h8": "done"}), 102.0
    )
    assert [u["text"] for u in later if u["type"] == "event"] == [
        "mode ambiguous: pick_up fits h4 or h5",
        "h8 done",
    ]
    solved = model.on_state(state(4, solved=True, remaining_cost=0.0, next=()), 103.0)
    assert solved[0]["suggestion"] == "Task solved" and solved[0]["waiting"] == ""
    assert "task solved" in [u.get("text") for u in solved]
    # a new run (the task started over) counts from its own seq
    assert model.on_state(state(1, run="r2"), 104.0)[0]["run"] == "r2"


def test_why_the_robot_waits(model) -> None:
    assert waiting_reason(None, None).startswith("No planner state yet")
    suggestion = Suggestion(seq=1, actions=(pick_up(),), text="your turn: PickUp")
    assert waiting_reason(state(1, paused=True), suggestion) == "Paused by the operator"
    null = state(1, mode="null", next=(NextAction("left_arm", "Grasp", "h8", wait_s=2.6),))
    unexpected = Suggestion(seq=1, actions=(), text="", unexpected="PutDown was not expected")
    assert waiting_reason(null, unexpected) == "Not expected now: PutDown. Waiting 3 s"
    both = Suggestion(seq=1, actions=(pick_up(), NextAction("human", "PutDown", "h5")), text="")
    assert waiting_reason(state(1, mode="ambiguous", next=()), both) == (
        "Which branch? PickUp or PutDown"
    )
    blocked = state(1, blocked=(NextAction("left_arm", "Grasp", "h8"),))
    assert waiting_reason(blocked, None) == (
        "Blocked: Grasp by left_arm (h8); an operator must clear it"
    )
    assert waiting_reason(state(1, mode="stuck", reason="no way"), None) == "Stuck: no way"
    assert waiting_reason(state(1, next=(pick_up(),)), suggestion) == "Waiting for you: PickUp"
    update = model.on_suggestion(suggestion, 100.0)[0]
    assert update["suggestion"] == "Your turn: PickUp"


def test_the_timeline_has_gestures_commands_feedback_and_services(model) -> None:
    gesture = Gesture(label="pick_up", confidence=0.87, t_start=0, t_end=1, wearer="w", seq=1)
    command = RobotCommand(id="c1", command="position", arm="left", pose="plate_approach")
    texts = [
        model.on_gesture(gesture, 101.0)[0]["text"],
        model.on_command(command, 101.1)[0]["text"],
        *[u["text"] for u in model.on_feedback(RobotFeedback(id="c1", status="running"), 101.2)],
        model.on_feedback(RobotFeedback(id="c1", status="failed", reason="stale"), 101.3)[0][
            "text"
        ],
        model.on_alive("controller", True, 101.4)[1]["text"],
    ]
    assert texts == [
        "gesture pick_up (0.87)",
        "position left plate_approach",
        "position failed: stale",
        "up",
    ]
    assert model.on_command(command, 102.0) == []  # sent again: shown once
    seqs = [entry["seq"] for entry in model.timeline]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


def test_services_rows_from_liveliness_and_status(model) -> None:
    assert [row["name"] for row in model.services.values()] == ["sim", "planner"]
    assert model.on_alive("planner", True, 101.0)[0]["service"]["alive"] is True
    assert model.on_alive("planner", True, 101.5) == []  # no change
    status = ServiceStatus(
        service="planner",
        pid=7,
        uptime_s=12.34,
        received={},
        published={},
        errors={"a": 2, "b": 1},
        last_error="a: bad",
        health={"mode": "normal", "paused": False},
    )
    row = model.on_status(status, 102.0)[0]["service"]
    assert (row["errors"], row["last_error"], row["uptime_s"]) == (3, "a: bad", 12.3)
    down = model.on_alive("planner", False, 103.0)
    assert down[0]["service"]["alive"] is False and down[1]["text"] == "down"
    # the launcher answers its status but has no liveliness token: up while it answers
    launcher = model.on_status(msgspec.structs.replace(status, service="launcher"), 104.0)[0][
        "service"
    ]
    assert launcher["alive"] is True
    assert model.on_tick(106.0) == []
    assert model.on_tick(107.5)[0]["service"] | {"alive": False} == launcher | {"alive": False}
    assert model.services["launcher"]["alive"] is False
    assert model.services["planner"]["alive"] is False  # liveliness decides for the others


def test_the_cell_view_is_sent_at_most_five_times_a_second(model) -> None:
    objects = WorldObjects(
        stamp=0.0, objects=(ObjectPose("plate", (0.6, -0.3, 0.8), (1.0, 0.0, 0.0, 0.0)),)
    )
    sent = [bool(model.on_objects(objects, 100.0 + k * 0.05)) for k in range(10)]
    assert sent == [True, False, False, False, True, False, False, False, True, False]
    hand = HumanHand(
        stamp=0.0,
        person="person-1",
        wrist=(1.1, 0.1, 0.9, 1.0, 0.0, 0.0, 0.0),
        elbow=(1.3, 0.15, 0.9),
        palm_offset=0.08,
        hand_radius=0.05,
        forearm_radius=0.04,
        grip="closed",
        action="PickUp",
    )
    update = model.on_hand(hand, 100.65)  # with the objects, in the same period
    assert update[0]["objects"][0]["name"] == "plate"
    assert (update[0]["hand"]["x"], update[0]["hand"]["grip"]) == (1.1, "closed")


def test_the_cell_view_has_the_arms_where_the_joint_states_put_them(model) -> None:
    joints = ARM_JOINTS["left"] + ARM_JOINTS["right"]
    positions = np.random.default_rng(3).uniform(-0.8, 0.8, len(joints))
    joint_state = JointState(
        stamp=0.0, names=joints, positions=tuple(positions), velocities=(0.0,) * len(joints)
    )
    assert model.on_joint_state(joint_state, 100.0)[0]["robot"] is not None
    robot = model.snapshot()[2]["robot"]
    reference = RobotModel(joints)  # the controller's model of the same URDF
    reference.update(positions)
    for arm in ("left", "right"):
        assert len(robot[arm]) == 10 and len(robot[f"{arm}_fingers"]) == 2
        for link, point in ((f"{arm}_lower_elbow", robot[arm][4]), (f"{arm}_wrist", robot[arm][7])):
            expected = reference.frame_pose(link).translation
            np.testing.assert_allclose(point, expected, atol=1e-4)
    moved = msgspec.structs.replace(joint_state, positions=tuple(positions + 0.3))  # same period:
    assert model.on_joint_state(moved, 100.1) == []  # kept, not yet worked out
    update = model.on_joint_state(moved, 100.25)[0]
    assert update["robot"]["left"][7] != robot["left"][7]
    assert update["table_height"] is None
    description = BackendDescription(
        backend="kinematic",
        joints=(),
        grippers=(),
        frames=(),
        objects=(),
        named_poses={},
        table_height=-0.2,
    )
    assert model.on_description(description)[0]["table_height"] == -0.2


def test_the_snapshot_is_json_and_holds_everything(model) -> None:
    model.on_state(state(1), 100.1)
    model.on_alive("sim", True, 100.2)
    snapshot = model.snapshot()
    assert [u["type"] for u in snapshot[:3]] == ["graph", "state", "cell"]
    assert json.loads(json.dumps(snapshot)) == snapshot
    assert sum(u["type"] == "event" for u in snapshot) == len(model.timeline) == 2


def test_the_graph_layout_puts_the_root_on_top_and_every_arc_below_its_parent() -> None:
    layout = layout_task(TASK)
    assert layout.nodes[TASK.root][1] == 0.0
    assert max(y for _, y in layout.nodes.values()) == 1.0
    for arc in TASK.hyperarcs:
        parent_y = layout.nodes[arc.parent][1]
        arc_y = layout.arc_positions[arc.name][1]
        assert all(parent_y < arc_y < layout.nodes[child][1] for child in arc.children)
    assert len(set(layout.arc_positions.values())) == len(TASK.hyperarcs)  # no two on one spot
    drawn = layout.as_dict()
    assert {arc["name"] for arc in drawn["hyperarcs"]} == {arc.name for arc in TASK.hyperarcs}


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("not json", "not JSON"),
        ("[1, 2]", "expected a JSON object, got list"),
        ('{"control": "fly"}', "control 'fly': expected one of stop, pause"),
        ('{"control": "stop", "arm": "left"}', "stop: unknown fields arm"),
        ('{"control": "unblock", "agent": "a/b"}', "agent 'a/b': expected an agent's name"),
        ('{"control": "inject", "label": "pick_up", "confidence": 2}', "confidence 2"),
        ('{"control": "inject", "label": "pick_up", "confidence": NaN}', "confidence nan"),
        ('{"control": "inject", "label": ""}', "label '': expected a gesture label"),
        ('{"control": "stop", "request": 5}', "request: expected a string"),
        ("x" * 5000, "at most 4096"),
    ],
)
def test_a_malformed_control_is_refused_saying_what(text: str, error: str) -> None:
    with pytest.raises(ControlError, match=None) as raised:
        parse_control(text, "operator", test_cell=True)
    assert error in str(raised.value)


def test_controls_by_role_and_cell() -> None:
    stop = parse_control('{"control": "stop", "request": "7"}', "operator", test_cell=False)
    assert (stop.name, stop.request) == ("stop", "7")
    with pytest.raises(ControlError, match="a viewer may not use the controls"):
        parse_control('{"control": "stop"}', "viewer", test_cell=True)
    with pytest.raises(ControlError, match="not a test cell"):
        parse_control('{"control": "inject", "label": "pick_up"}', "operator", test_cell=False)
    inject = parse_control(
        '{"control": "inject", "label": "pick_up", "confidence": 0.5}', "operator", True
    )
    assert (inject.label, inject.confidence) == ("pick_up", 0.5)


def test_logins_roles_and_expiry(tmp_path: Path) -> None:
    users = tmp_path / "console-users.txt"
    make_users(users)
    assert users.stat().st_mode & 0o777 == 0o600
    password = password_file(users, "operator").read_text().strip()
    sessions = Sessions(load_users(users), lifetime_s=10.0)
    with pytest.raises(LoginError, match="wrong user name or password"):
        sessions.login("operator", password + "x", 0.0)
    with pytest.raises(LoginError, match="wrong user name or password"):
        sessions.login("nobody", password, 0.0)
    token, login = sessions.login("operator", password, 0.0)
    assert login.role == "operator" and sessions.check(token, 9.9).user == "operator"
    with pytest.raises(LoginError, match="expired"):
        sessions.check(token, 10.0)
    with pytest.raises(LoginError, match="not logged in"):
        sessions.check(token, 10.0)  # gone
    viewer = password_file(users, "viewer").read_text().strip()
    assert sessions.login("viewer", viewer, 0.0)[1].role == "viewer"


def test_a_bad_users_file_is_named_with_its_line(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("# users\nalice:admin:00:00\n")
    with pytest.raises(ConsoleError, match=r"users.txt:2: role 'admin'"):
        load_users(users)
    users.write_text("alice:operator\n")
    with pytest.raises(ConsoleError, match=r"users.txt:1: expected name:role:salt:key"):
        load_users(users)
    with pytest.raises(ConsoleError, match="cannot read the users file"):
        load_users(tmp_path / "missing.txt")
