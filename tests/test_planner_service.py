"""The planner service as a real process on a real router, driven like HAR and the controller."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from support.bus import Recorder, running_service, service_status, start_service
from support.fuzz import bad_payloads
from support.router import Router, wait_for
from tandem.bus import Bus
from tandem.messages import (
    TOPICS,
    FinalStatus,
    Gesture,
    PlannerState,
    RobotCommand,
    RobotFeedback,
)
from tandem.planner import find_task, load_task

TASK = find_task("screwing")
GESTURES = {name: meaning.gesture for name, meaning in load_task(TASK).actions.items()}


def planner_state(bus: Bus) -> PlannerState:
    """The planner's state, from the one planner answering."""
    replies = bus.query(TOPICS.planner_state_query, 2.0)
    assert len(replies) == 1 and isinstance(replies[0][1], PlannerState), replies
    return replies[0][1]


class Peers:
    """HAR and the controller as the planner sees them: gestures sent, every command
    acknowledged as a controller would, commands and planner states recorded."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.recorder = Recorder(bus, TOPICS.robot_command, TOPICS.planner_state)
        self.gestures = bus.publisher(TOPICS.gesture)
        self.feedback = bus.publisher(TOPICS.robot_feedback)
        self.seq = 0
        self.finished: set[str] = set()
        bus.subscribe(TOPICS.robot_command, self._acknowledge)

    def _acknowledge(self, command: RobotCommand, key: str) -> None:
        self.feedback.put(RobotFeedback(id=command.id, status="accepted"))

    @property
    def commands(self) -> list[RobotCommand]:
        """The robot commands sent so far, in order."""
        return self.recorder.messages(TOPICS.robot_command)

    def finish(
        self,
        command: RobotCommand,
        status: FinalStatus = "succeeded",
        reason: str = "",
    ) -> None:
        self.feedback.put(RobotFeedback(id=command.id, status=status, reason=reason))

    def gesture(self, label: str) -> None:
        self.seq += 1
        self.gestures.put(
            Gesture(label=label, confidence=0.95, t_start=0.0, t_end=1.0, wearer="w", seq=self.seq)
        )

    def state(self) -> PlannerState:
        return planner_state(self.bus)

    def run_to_completion(self, limit: int = 40) -> list[str]:
        """Acts every step the planner asks for (robot: succeed; human: gesture); returns what
        was done."""
        done: list[str] = []
        for _ in range(limit):
            state = self.state()
            if state.solved:
                return done
            pending = [c for c in self.commands if c.id not in self.finished]
            if pending:
                command = pending[0]
                self.finished.add(command.id)
                if not command.id.endswith("-stop"):  # a withdrawal: nothing to report
                    done.append(f"robot:{command.command}:{command.pose or command.object}")
                    self.finish(command)
            else:
                human = [a for a in state.next if a.agent == "human"]
                if not human:  # a command on its way: its state came first
                    assert wait_for(lambda: any(c.id not in self.finished for c in self.commands))
                    continue
                done.append(f"human:{human[0].action}")
                self.gesture(GESTURES[human[0].action])
            seq = state.seq
            wait_for(lambda seq=seq: self.state().seq > seq, 5.0, 0.02)
        raise AssertionError(f"not solved after {limit} steps: {self.state()}")


def running_planner(router: Router, journal: Path, *extra: str):
    """A planner process, alive on the bus; it must exit cleanly when stopped."""
    return running_service(
        router,
        "planner",
        *("-m", "tandem", "run", "planner", "--task", str(TASK), "--journal", str(journal)),
        *extra,
        clean_exit=True,
    )


@pytest.fixture
def cell(router: Router) -> Iterator[Peers]:
    with Bus("cell", router.config) as bus:
        yield Peers(bus)


def test_first_plan_and_first_robot_command(router: Router, cell: Peers, tmp_path: Path) -> None:
    with running_planner(router, tmp_path / "journal"):
        state = cell.state()
        assert state.plan == ("h8", "h4", "h2", "h1")
        assert state.remaining_cost == 23.0
        assert state.mode == "normal"
        assert wait_for(lambda: len(cell.commands) == 1)
        first = cell.commands[0]
        assert (first.command, first.arm, first.pose) == ("position", "left", "plate_approach")


def test_optimal_cooperation_runs_to_the_root(router: Router, cell: Peers, tmp_path: Path) -> None:
    with running_planner(router, tmp_path / "journal"):
        assert wait_for(lambda: len(cell.commands) == 1)
        done = cell.run_to_completion()
        state = cell.state()
        assert state.solved and state.remaining_cost == 0.0
        assert state.nodes["screwedPlate_finalPos"] == "solved"
        assert [h for h, label in state.hyperarcs.items() if label == "done"] == [
            "h1",
            "h2",
            "h4",
            "h8",
        ]
        assert any(step.startswith("human:") for step in done)
        status = service_status(cell.bus, "planner")
        assert status.errors == {}
        assert status.health["solved"] is True


def test_out_of_context_gesture_enters_null_mode(
    router: Router, cell: Peers, tmp_path: Path
) -> None:
    with running_planner(router, tmp_path / "journal"):
        assert wait_for(lambda: len(cell.commands) == 1)
        cell.gesture("screwing")  # nothing active expects screwing before the plate is placed
        assert wait_for(lambda: cell.state().mode == "null")
        noticed = time.monotonic()
        state = cell.state()
        assert "no active hyperarc expects it" in state.reason
        cell.finished.add(cell.commands[0].id)
        cell.finish(cell.commands[0])
        # the robot waits null_wait_s (3 s) for a gesture that explains it, then goes on
        assert not wait_for(lambda: len(cell.commands) > 1, 1.5)
        assert wait_for(lambda: len(cell.commands) > 1, 5.0)
        assert time.monotonic() - noticed >= 2.5
        assert cell.commands[1].pose == "plate_pregrasp"


def test_unknown_gesture_labels_are_counted_and_ignored(
    router: Router, cell: Peers, tmp_path: Path
) -> None:
    with running_planner(router, tmp_path / "journal"):
        before = cell.state()
        cell.gesture("wave_hello")
        assert wait_for(lambda: service_status(cell.bus, "planner").health["ignored_gestures"] == 1)
        after = cell.state()
        assert (after.mode, after.plan, after.nodes) == (before.mode, before.plan, before.nodes)


def test_sigkill_and_restart_resumes_from_the_journal(
    router: Router, cell: Peers, tmp_path: Path
) -> None:
    journal = tmp_path / "journal"
    with running_planner(router, journal) as planner:
        assert wait_for(lambda: len(cell.commands) == 1)
        for _ in range(3):  # three robot steps of h8
            command = cell.commands[-1]
            cell.finished.add(command.id)
            cell.finish(command)
            count = len(cell.commands)
            assert wait_for(lambda count=count: len(cell.commands) > count)
        before = cell.state()
        outstanding = cell.commands[-1]
        planner.send_signal(signal.SIGKILL)
        planner.wait()
    with running_planner(router, journal):
        after = cell.state()
        assert (after.nodes, after.hyperarcs, after.plan, after.mode, after.remaining_cost) == (
            before.nodes,
            before.hyperarcs,
            before.plan,
            before.mode,
            before.remaining_cost,
        )
        # the outstanding command is sent again under the same id, and its feedback counts
        assert wait_for(lambda: cell.commands[-1].id == outstanding.id and len(cell.commands) > 4)
        cell.run_to_completion()
        assert cell.state().solved
        ids = [c.id for c in cell.commands]
        assert len(ids) == len(set(ids)) + 1, ids  # only the outstanding one was sent twice


def test_fresh_starts_over(router: Router, cell: Peers, tmp_path: Path) -> None:
    journal = tmp_path / "journal"
    with running_planner(router, journal):
        assert wait_for(lambda: len(cell.commands) == 1)
        cell.finish(cell.commands[0])
        assert wait_for(lambda: len(cell.commands) == 2)
    with running_planner(router, journal, "--fresh"):
        assert cell.state().hyperarcs["h8"] == "active"
        assert (tmp_path / "journal.old").exists()
        assert wait_for(lambda: len(cell.commands) == 3)
        ids = [c.id for c in cell.commands]
        assert len(set(ids)) == 3, ids  # the run id in every command id: no id repeats


def test_an_operator_unblocks_an_arm_with_a_query(
    router: Router, cell: Peers, tmp_path: Path
) -> None:
    with running_planner(router, tmp_path / "journal"):
        for attempt in (1, 2):  # h8's first step is the left arm's: it fails twice
            assert wait_for(lambda attempt=attempt: len(cell.commands) == attempt, 5.0)
            cell.finish(cell.commands[-1], "failed", "collision")
        assert wait_for(lambda: cell.state().blocked != ())
        blocked = cell.state()
        assert [(b.agent, b.action, b.hyperarc) for b in blocked.blocked] == [
            ("left_arm", "Approach-Point-0", "h8")
        ]
        assert blocked.plan[0] == "h7" and blocked.hyperarcs["h8"] == "blocked"
        replies = cell.bus.query(TOPICS.planner_unblock, 2.0, agent="left_arm")
        assert len(replies) == 1 and isinstance(replies[0][1], PlannerState)
        assert wait_for(lambda: cell.state().blocked == ())
        assert cell.state().plan == ("h8", "h4", "h2", "h1")


def test_an_operator_pauses_resumes_and_starts_the_task_over(
    router: Router, cell: Peers, tmp_path: Path
) -> None:
    with running_planner(router, tmp_path / "journal"):
        assert wait_for(lambda: len(cell.commands) == 1)
        cell.finish(cell.commands[0])  # h8's first step done: the journal has a record
        assert wait_for(lambda: len(cell.commands) == 2)
        replies = cell.bus.query(TOPICS.planner_pause, 2.0)
        assert len(replies) == 1 and isinstance(replies[0][1], PlannerState)
        assert wait_for(lambda: cell.state().paused)
        cell.finish(cell.commands[1], "cancelled", "stopped by the console")
        time.sleep(1.5)  # past RESEND_S: nothing goes out while paused
        assert len(cell.commands) == 2
        cell.bus.query(TOPICS.planner_resume, 2.0)
        assert wait_for(lambda: not cell.state().paused and len(cell.commands) == 3)
        before = cell.state()
        cell.bus.query(TOPICS.planner_restart, 2.0)
        # the step in flight is stopped, and the new run dispatches the first step again
        assert wait_for(lambda: len(cell.commands) == 5)
        stop, first = cell.commands[3:5]
        assert (stop.id, stop.command) == (f"{cell.commands[2].id}-stop", "stop")
        assert (first.pose, first.command) == ("plate_approach", "position")
        assert wait_for(lambda: cell.state().run != before.run)
        assert cell.state().hyperarcs["h8"] == "active" and cell.state().seq > before.seq
        assert (tmp_path / "journal.old").exists()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json\n", "journal:1: not JSON"),
        ('{"format":"other","version":1}\n', "journal:1: not a Tandem planner journal"),
        (
            '{"format":"tandem-planner-journal","version":1,"task":"screwing",'
            '"task_sha256":"0000"}\n',
            "journal:1: written for task 'screwing' (sha256 0000), not for 'screwing'",
        ),
    ],
)
def test_bad_journal_is_a_clear_error(
    router: Router, tmp_path: Path, content: str, message: str
) -> None:
    journal = tmp_path / "journal"
    journal.write_text(content)
    process = start_service(
        router, ("-m", "tandem", "run", "planner", "--task", str(TASK), "--journal", str(journal))
    )
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 2
    assert message in stderr
    assert journal.read_text() == content  # left as it was


def test_bad_task_file_is_a_clear_error(router: Router, tmp_path: Path) -> None:
    task = tmp_path / "task.yaml"
    task.write_text("name: broken\nroot: missing\nnodes: []\nhyperarcs: []\n")
    process = start_service(router, ("-m", "tandem", "run", "planner", "--task", str(task)))
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 2
    assert str(task) in stderr


def test_unacknowledged_commands_are_sent_again(router: Router, tmp_path: Path) -> None:
    with running_planner(router, tmp_path / "journal"), Bus("silent", router.config) as bus:
        recorder = Recorder(bus, TOPICS.robot_command)
        assert wait_for(lambda: len(recorder.messages(TOPICS.robot_command)) >= 2, 5.0)
        commands = recorder.messages(TOPICS.robot_command)  # no "accepted": sent again
        assert commands[0] == commands[1]
        bus.publisher(TOPICS.robot_feedback).put(
            RobotFeedback(id=commands[0].id, status="accepted")
        )
        count = len(recorder.messages(TOPICS.robot_command))
        time.sleep(2.5)
        assert len(recorder.messages(TOPICS.robot_command)) == count  # acknowledged: no copies


def test_fuzzed_inputs_change_nothing(router: Router, cell: Peers, tmp_path: Path) -> None:
    journal = tmp_path / "journal"
    with running_planner(router, journal) as planner:
        assert wait_for(lambda: len(cell.commands) == 1)
        before = cell.state()
        records = journal.read_text()
        valid_gesture = Gesture(
            label="pick_up", confidence=0.9, t_start=0.0, t_end=1.0, wearer="w", seq=10**6
        )
        valid_feedback = RobotFeedback(id=cell.commands[0].id, status="succeeded")
        sent = 0
        with Bus("fuzzer", router.config) as bus:
            for topic, valid in (
                (TOPICS.gesture, valid_gesture),
                (TOPICS.robot_feedback, valid_feedback),
            ):
                raw = bus.session.declare_publisher(
                    bus.key(topic), congestion_control=zenoh.CongestionControl.BLOCK
                )
                for payload in bad_payloads(valid, seed=sent):
                    raw.put(payload)
                    sent += 1
                raw.undeclare()
            # queries with junk payloads and parameters are answered as usual
            for payload in (b"\xc1", b"", b"x" * 10_000):
                replies = list(
                    bus.session.get(bus.key(TOPICS.planner_state_query), payload=payload)
                )
                assert len(replies) == 1 and replies[0].ok is not None
        assert wait_for(
            lambda: sum(service_status(cell.bus, "planner").errors.values()) == sent, 20.0
        )
        after = cell.state()
        assert (after.nodes, after.hyperarcs, after.plan, after.mode) == (
            before.nodes,
            before.hyperarcs,
            before.plan,
            before.mode,
        )
        assert journal.read_text() == records  # nothing was accepted
        assert planner.poll() is None
        assert len(cell.commands) == 1
