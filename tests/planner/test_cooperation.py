"""The cooperation library without a bus: a real journal on disk, the screwing task, and
the time given explicitly."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from tandem.messages import FeedbackStatus, Gesture, RobotCommand, RobotFeedback
from tandem.planner import (
    CancelRecord,
    ClearRecord,
    Cooperation,
    DispatchRecord,
    FeedbackRecord,
    GestureRecord,
    Journal,
    JournalError,
    PlannerError,
    Publication,
    find_task,
    load_task,
)
from tandem.planner.cooperation import RESEND_S, RETRY_DELAY_S, UNAVAILABLE
from tandem.planner.journal import VERSION, task_digest

TASK = find_task("screwing")
GESTURES = {name: meaning.gesture for name, meaning in load_task(TASK).actions.items()}
RUN = "0c0ffee0"
"""The run id of the journals these tests create."""
FIRST = RobotCommand(id=f"screwing-{RUN}-1", command="position", arm="left", pose="plate_approach")


def open_journal(path: Path, run: str | None = RUN) -> Journal:
    return Journal.open(path, "screwing", task_digest(TASK), run=run)


def cooperation(path: Path) -> Cooperation:
    return Cooperation(load_task(TASK), open_journal(path), first_state_seq=1000)


def gesture(action: str, seq: int, wearer: str = "w") -> Gesture:
    label = GESTURES[action]
    assert label is not None
    return Gesture(label=label, confidence=0.9, t_start=0.0, t_end=1.0, wearer=wearer, seq=seq)


def finished(
    command: RobotCommand, status: FeedbackStatus = "succeeded", reason: str = ""
) -> RobotFeedback:
    return RobotFeedback(id=command.id, status=status, reason=reason)


@pytest.fixture
def started(tmp_path: Path) -> tuple[Cooperation, Publication]:
    """A cooperation that has published its first state and its first command at t = 0."""
    instance = cooperation(tmp_path / "journal")
    return instance, instance.begin(0.0)


def test_begin_dispatches_the_first_robot_step(started) -> None:
    instance, publication = started
    assert publication.commands == (FIRST,)
    assert publication.state is not None and publication.suggestion is not None
    assert publication.state.plan == ("h8", "h4", "h2", "h1")
    assert publication.state.remaining_cost == 23.0
    assert publication.state.seq == publication.suggestion.seq == 1001
    assert publication.suggestion.text == "the robot is working"
    assert instance.journal.records == [
        DispatchRecord(1, FIRST.id, "left_arm", "Approach-Point-0", "h8", FIRST)
    ]


def test_unacknowledged_commands_are_sent_again_after_resend_s(started) -> None:
    instance, _ = started
    assert instance.tick(RESEND_S * 0.9) == Publication()
    assert instance.tick(RESEND_S * 1.1) == Publication((FIRST,))
    assert instance.tick(RESEND_S * 1.5) == Publication()  # counted from the last send
    assert instance.tick(RESEND_S * 2.2) == Publication((FIRST,))
    assert instance.on_feedback(finished(FIRST, "accepted"), 3.0) == Publication()
    assert instance.tick(100.0) == Publication()  # acknowledged: no more copies
    assert len(instance.journal.records) == 1  # sending again journals nothing


def test_pause_while_a_robot_service_is_gone_and_resume(started) -> None:
    instance, _ = started
    instance.on_feedback(finished(FIRST, "accepted"), 0.1)
    assert instance.on_alive("har", False, 0.2) == Publication()  # not a robot service
    instance.on_alive("sim", True, 0.2)
    instance.on_alive("controller", True, 0.2)
    assert not instance.paused
    assert instance.on_alive("controller", False, 1.0) == Publication()
    assert instance.paused and instance.missing == ["controller"]
    assert instance.tick(10.0) == Publication()  # nothing goes out while paused
    # the step finishes meanwhile: applied and published, but the next one waits
    during = instance.on_feedback(finished(FIRST), 11.0)
    assert during.commands == () and during.state is not None
    assert during.state.hyperarcs["h8"] == "active"
    assert instance.on_alive("controller", True, 12.0).commands[0].id == f"screwing-{RUN}-3"
    health = instance.health()
    assert (health["paused"], health["pauses"], health["paused_for"]) == (False, 1.0, "")


def test_an_operator_pause_holds_every_robot_command_until_resumed(started) -> None:
    instance, _ = started
    paused = instance.on_pause(0.5)
    assert paused.commands == () and paused.state is not None and paused.state.paused
    assert instance.on_pause(0.6) == Publication()  # paused already
    # the operator's stop cancelled the step: it is withdrawn and not offered again
    during = instance.on_feedback(finished(FIRST, "cancelled", "stopped by console"), 1.0)
    assert during.commands == () and during.state is not None
    assert instance.tick(5.0) == Publication()  # nothing is sent again while paused
    assert instance.health()["operator_paused"] is True
    resumed = instance.on_resume(6.0)
    assert resumed.state is not None and not resumed.state.paused
    assert [(c.command, c.pose) for c in resumed.commands] == [("position", "plate_approach")]
    assert instance.on_resume(6.1) == Publication()  # not paused


def test_the_state_has_the_finished_steps_of_each_hyperarc_under_way(started) -> None:
    instance, publication = started
    assert publication.state is not None and publication.state.progress == {}
    done = instance.on_feedback(finished(FIRST), 1.0)
    assert done.state is not None and done.state.progress == {"h8": (0,)}


def test_stops_in_flight_stop_each_command_sent(started) -> None:
    instance, _ = started
    assert instance.stops_in_flight() == (
        RobotCommand(id=f"{FIRST.id}-stop", command="stop", arm="left"),
    )


def test_commands_in_flight_are_sent_again_on_resume(started) -> None:
    instance, _ = started
    instance.on_feedback(finished(FIRST, "accepted"), 0.1)
    instance.on_alive("controller", True, 0.2)
    instance.on_alive("controller", False, 0.3)
    assert instance.tick(5.0) == Publication()
    resumed = instance.on_alive("controller", True, 6.0)
    assert resumed.commands == (FIRST,)  # may have been lost with the controller
    assert resumed.state is not None
    assert instance.tick(6.0 + RESEND_S * 1.1) == Publication((FIRST,))  # not acknowledged


def test_a_failed_step_is_offered_again_after_the_retry_delay(started) -> None:
    instance, _ = started
    failed = instance.on_feedback(finished(FIRST, "failed", "timeout"), 10.0)
    assert failed.commands == () and failed.state is not None
    assert instance.tick(10.0 + RETRY_DELAY_S * 0.9) == Publication()
    again = instance.tick(10.0 + RETRY_DELAY_S * 1.1)
    assert [(c.id, c.command, c.pose) for c in again.commands] == [
        (f"screwing-{RUN}-3", "position", "plate_approach")
    ]
    assert instance.journal.records[1] == FeedbackRecord(2, FIRST.id, "failed", "timeout")


def test_a_step_failed_for_an_unavailable_robot_is_withdrawn(started) -> None:
    instance, _ = started
    reason = f"{UNAVAILABLE} (60 ms old; limit 50 ms)"
    for attempt in range(3):  # as often as it happens: no retry used up
        command = instance.journal.records[-1]
        assert isinstance(command, DispatchRecord)
        instance.on_feedback(finished(command.command, "failed", reason), 10.0 * attempt)
        assert instance.journal.records[-1] == FeedbackRecord(
            command.seq + 1, command.id, "failed", reason, withdrawn=True
        )
        again = instance.tick(10.0 * attempt + RETRY_DELAY_S * 1.1)
        assert [c.pose for c in again.commands] == ["plate_approach"]
    assert instance.state_message.hyperarcs["h8"] == "active"


def test_repeated_and_unknown_gestures_change_nothing(started) -> None:
    instance, _ = started
    applied = instance.on_gesture(gesture("PickUp", 5), 1.0)
    assert applied.state is not None and applied.state.plan[0] == "h7"
    records = list(instance.journal.records)
    assert instance.on_gesture(gesture("PickUp", 5), 2.0) == Publication()
    assert instance.on_gesture(gesture("PickUp", 4), 2.0) == Publication()
    assert instance.journal.records == records
    unknown = Gesture(label="wave", confidence=0.9, t_start=0.0, t_end=1.0, wearer="w", seq=6)
    assert instance.on_gesture(unknown, 2.0) == Publication()
    assert instance.health()["ignored_gestures"] == 1.0
    # another wearer's stream counts on its own
    other = instance.on_gesture(gesture("ScrewingInitial", 1, wearer="other"), 3.0)
    assert other.state is not None and len(instance.journal.records) == len(records) + 1


def test_a_change_of_context_stops_the_robot(started) -> None:
    instance, _ = started
    changed = instance.on_gesture(gesture("PickUp", 1), 1.0)  # fits h7 only: h8 is dropped
    assert changed.commands == (
        RobotCommand(id=f"screwing-{RUN}-1-stop", command="stop", arm="left"),
    )
    assert changed.state is not None and changed.state.plan == ("h7", "h6", "h3", "h2", "h1")
    assert changed.suggestion is not None
    assert changed.suggestion.text == (
        "the robot stopped (left), holding what it holds; your turn: ScrewingInitial"
    )
    assert instance.journal.records[1:] == [
        GestureRecord(2, GESTURES["PickUp"], "human", "har/w", 1, 0.9),
        CancelRecord(3, FIRST.id),
    ]
    assert instance.on_feedback(finished(FIRST, "cancelled"), 2.0) == Publication()  # not ours


def test_replay_from_the_journal_resumes_where_it_was(tmp_path: Path) -> None:
    journal = tmp_path / "journal"
    first = cooperation(journal)
    command = first.begin(0.0).commands[0]
    for step in range(3):  # the three robot steps of h8
        first.on_feedback(finished(command), float(step))
        dispatch = first.journal.records[-1]
        assert isinstance(dispatch, DispatchRecord)
        command = dispatch.command
    first.journal.close()
    second = cooperation(journal)
    assert second.journal.records == first.journal.records
    for field in ("nodes", "hyperarcs", "plan", "mode", "remaining_cost", "next"):
        assert getattr(second.state_message, field) == getattr(first.state_message, field)
    assert second.state_message.seq == 1000  # a restart counts states from its own start
    assert second.in_flight.keys() == first.in_flight.keys() == {command.id}
    assert second.begin(100.0).commands == ()  # the outstanding one is in flight already
    assert second.tick(100.0) == Publication((command,))  # never acknowledged: sent again


def test_a_task_without_a_human_is_refused(tmp_path: Path) -> None:
    task = load_task(TASK)
    robots = {n: a for n, a in task.agents.items() if a.kind == "robot"}
    with pytest.raises(PlannerError, match="no human agent"):
        Cooperation(
            replace(task, agents=robots),
            open_journal(tmp_path / "journal"),
            first_state_seq=0,
        )


# --- the journal on disk ----------------------------------------------------------------------

V1_BODY = """\
{"seq":1,"kind":"dispatch","id":"screwing-1","agent":"left_arm","action":"Approach-Point-0",\
"hyperarc":"h8","command":{"id":"screwing-1","command":"position","arm":"left","object":null,\
"pose":"plate_approach","target":null,"timeout_s":null}}
{"seq":2,"kind":"feedback","id":"screwing-1","status":"failed","reason":"joint state stale",\
"withdrawn":true}
{"seq":3,"kind":"dispatch","id":"screwing-3","agent":"left_arm","action":"Approach-Point-0",\
"hyperarc":"h8","command":{"id":"screwing-3","command":"position","arm":"left","object":null,\
"pose":"plate_approach","target":null,"timeout_s":null}}
{"seq":4,"kind":"gesture","label":"pick_up","agent":"human","stream":"har/w","gesture_seq":7}
{"seq":5,"kind":"cancel","id":"screwing-3"}
"""
"""Records as the planner wrote them before they were typed (version 1)."""


def v1_header(version: int = 1) -> str:
    return (
        f'{{"format":"tandem-planner-journal","version":{version},"task":"screwing",'
        f'"task_sha256":"{task_digest(TASK)}"}}\n'
    )


def test_a_version_1_journal_is_read_and_replayed(tmp_path: Path) -> None:
    path = tmp_path / "journal"
    path.write_text(v1_header() + V1_BODY)
    journal = open_journal(path)
    assert journal.run == ""  # written before run ids: new commands are <task>-<seq>
    first = RobotCommand(id="screwing-1", command="position", arm="left", pose="plate_approach")
    second = RobotCommand(id="screwing-3", command="position", arm="left", pose="plate_approach")
    assert journal.records == [
        DispatchRecord(1, first.id, "left_arm", "Approach-Point-0", "h8", first),
        FeedbackRecord(2, first.id, "failed", "joint state stale", withdrawn=True),
        DispatchRecord(3, second.id, "left_arm", "Approach-Point-0", "h8", second),
        GestureRecord(4, "pick_up", "human", "har/w", 7),
        CancelRecord(5, second.id),
    ]
    replayed = Cooperation(load_task(TASK), journal, first_state_seq=0)
    assert replayed.state_message.plan[0] == "h7" and replayed.in_flight == {}
    assert replayed.last_gesture_seq == {"har/w": 7}
    assert replayed.begin(0.0).commands == ()  # the stop was sent before the restart
    journal.close()


def test_records_are_written_back_as_they_were_read(tmp_path: Path) -> None:
    path = tmp_path / "journal"
    journal = open_journal(path)
    command = FIRST
    records = [
        DispatchRecord(1, command.id, "left_arm", "Approach-Point-0", "h8", command),
        FeedbackRecord(2, command.id, "failed", "joint state stale", withdrawn=True),
        GestureRecord(3, "pick_up", "human", "har/w", 7, confidence=0.25),
        CancelRecord(4, command.id),
        ClearRecord(5, "left_arm"),
    ]
    for record in records:
        journal.append(record)
    journal.close()
    again = open_journal(path)
    assert again.records == records and again.run == RUN
    again.close()
    rewritten = open_journal(tmp_path / "again")
    for record in records:
        rewritten.append(record)
    rewritten.close()
    assert (tmp_path / "again").read_text() == path.read_text()


def test_every_new_journal_has_its_own_run_in_its_command_ids(tmp_path: Path) -> None:
    """Ids never repeat across runs: after --fresh, a new run id (a controller that caches
    an old id does not replay its old report)."""
    ids = []
    for fresh in (False, True):
        journal = Journal.open(tmp_path / "journal", "screwing", task_digest(TASK), fresh=fresh)
        ids.append(Cooperation(load_task(TASK), journal, 0).begin(0.0).commands[0].id)
        journal.close()
    assert ids[0] != ids[1] and all(i.startswith("screwing-") and i.endswith("-1") for i in ids)


def test_another_version_is_refused_naming_both(tmp_path: Path) -> None:
    path = tmp_path / "journal"
    path.write_text(v1_header(version=2))
    with pytest.raises(JournalError) as raised:
        open_journal(path)
    assert str(raised.value) == (
        f"{path}:1: a Tandem planner journal of version 2; "
        f"this planner reads version {VERSION} only"
    )


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (
            '{"seq":1,"kind":"gesture","label":"pick_up","agent":"human","stream":"har/w"}',
            "journal:2: gesture record: 'gesture_seq' is missing",
        ),
        (
            '{"seq":1,"kind":"gesture","label":3,"agent":"human","stream":"s","gesture_seq":1}',
            "journal:2: gesture record: 'label' must be text, not 3",
        ),
        (
            '{"seq":1,"kind":"feedback","id":"x","status":"running","reason":""}',
            "journal:2: feedback record: 'status' must be succeeded, failed or cancelled",
        ),
        (
            '{"seq":1,"kind":"cancel","id":"x","extra":1}',
            "journal:2: cancel record: unknown fields 'extra'",
        ),
        (
            '{"seq":1,"kind":"dispatch","id":"x","agent":"a","action":"b","hyperarc":"h",'
            '"command":{"id":"x","command":"dance","arm":"left"}}',
            "journal:2: dispatch record: ",
        ),
        ('{"seq":1,"kind":"launch","id":"x"}', "journal:2: unknown record kind 'launch'"),
    ],
)
def test_a_malformed_record_names_the_file_and_line(
    tmp_path: Path, line: str, message: str
) -> None:
    path = tmp_path / "journal"
    path.write_text(v1_header() + line + "\n")
    with pytest.raises(JournalError, match="^" + str(path)) as raised:
        open_journal(path)
    assert message in str(raised.value)


def test_feedback_for_no_command_in_flight_does_not_fit(tmp_path: Path) -> None:
    path = tmp_path / "journal"
    path.write_text(
        v1_header() + '{"seq":1,"kind":"feedback","id":"ghost","status":"succeeded","reason":""}\n'
    )
    with pytest.raises(JournalError, match="record 1 \\(feedback\\) does not fit the task"):
        cooperation(path)


def test_a_handover_command_carries_its_direction(tmp_path: Path) -> None:
    task_file = tmp_path / "handover.yaml"
    task_file.write_text(
        "name: handover\n"
        "root: taken\n"
        "agents:\n"
        "  human: {kind: human}\n"
        "  left_arm: {kind: robot, arm: left}\n"
        "actions:\n"
        "  PickUp: {gesture: pick_up}\n"
        "  TakeLeg: {command: handover, object: leg1, direction: from_human}\n"
        "nodes:\n"
        "  - {name: taken}\n"
        "  - {name: held}\n"
        "  - {name: start, solved: true}\n"
        "hyperarcs:\n"
        "  - name: h1\n"
        "    parent: taken\n"
        "    children: [held]\n"
        "    actions: [{action: TakeLeg, agent: left_arm}]\n"
        "  - name: h2\n"
        "    parent: held\n"
        "    children: [start]\n"
        "    actions: [{action: PickUp, agent: human}]\n"
    )
    task = load_task(task_file)
    journal = Journal.open(tmp_path / "journal", "handover", task_digest(task_file), run=RUN)
    instance = Cooperation(task, journal, first_state_seq=0)
    instance.begin(0.0)
    label = task.actions["PickUp"].gesture
    assert label is not None
    publication = instance.on_gesture(
        Gesture(label=label, confidence=0.9, t_start=0.0, t_end=1.0, wearer="w", seq=1), 1.0
    )
    (command,) = publication.commands
    assert (command.command, command.arm, command.object, command.direction) == (
        "handover",
        "left",
        "leg1",
        "from_human",
    )
