"""Where reach checks run: off the control thread in a worker process (the service), or at
once on the caller's thread (in-process simulations on simulated time).

A :class:`ReachJob` is a list of checks, each an arm, a target and the arm's joints, and a
rule: ``first``, stop at the first reachable target (alternatives, best first), or not
``first``, stop at the first unreachable one (every target needed). Its
:class:`ReachAnswer` gives the :class:`~tandem.controller.reach.Reach` of each check done,
in order. :meth:`ReachWorker.submit` never waits; :meth:`ReachWorker.poll` returns the
answers that are ready, never waiting either.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .daqp_solver import DaqpSolver
from .dual_arm import DEFAULT_GAINS, DualArmGains
from .reach import Reach, ReachChecker

__all__ = [
    "InlineReach",
    "ProcessReach",
    "ReachAnswer",
    "ReachCheck",
    "ReachJob",
    "ReachWorker",
    "run_checks",
]

log = logging.getLogger("tandem.controller")

READY_TICKET = -1
"""The ticket of the answer the child sends once it can check (no job has it)."""

CHILD_NICENESS = 10
"""The worker process's niceness. The job written to it wakes it, and at the control
process's priority the kernel often gave it the control thread's core at once, for its whole
check (command steps of 1.6-7 ms wall on the loaded machine, against 0.8-1.0 ms at 10)."""


class ReachCheck(NamedTuple):
    """One target to check.

    Attributes:
        arm: ``left`` or ``right``.
        target: 4 x 4 homogeneous placement of the gripper frame in the world [m].
        q: The arm's seven joints to start from [rad].
    """

    arm: str
    target: np.ndarray
    q: np.ndarray


class ReachJob(NamedTuple):
    """Checks answered together.

    Attributes:
        ticket: The submitter's number for the job (answers carry it).
        checks: The targets, in order.
        first: Stop at the first reachable target (alternatives); else at the first
            unreachable one (every target needed).
        table_height: World z of the cell's table top [m].
    """

    ticket: int
    checks: tuple[ReachCheck, ...]
    first: bool
    table_height: float


class ReachAnswer(NamedTuple):
    """What a job found.

    Attributes:
        ticket: The job's ticket.
        reaches: The outcome of each check done, in order (it stopped at the last one).
        error: Why the job could not be checked (the worker died); empty when it was.
    """

    ticket: int
    reaches: tuple[Reach, ...]
    error: str = ""


def run_checks(checker: ReachChecker, job: ReachJob) -> ReachAnswer:
    """The job's checks on ``checker`` (over the job's table), in order, stopping as its rule
    says."""
    reaches = []
    for check in job.checks:
        target = pin.SE3(np.asarray(check.target, dtype=float))
        reach = checker.check(check.arm, target, check.q, job.table_height)
        reaches.append(reach)
        if reach.reachable == job.first:
            break
    return ReachAnswer(job.ticket, tuple(reaches))


class ReachWorker(ABC):
    """Runs reach jobs for the commander."""

    @abstractmethod
    def submit(self, job: ReachJob) -> None:
        """Queues ``job``; never waits for it."""

    @abstractmethod
    def poll(self) -> list[ReachAnswer]:
        """The answers ready now, in the order of their jobs; never waits."""

    def close(self) -> None:
        """Releases what the worker holds (nothing by default)."""


class InlineReach(ReachWorker):
    """Checks each job on the caller's thread as it is submitted; :meth:`poll` then returns
    its answer. For in-process simulations on simulated time (the tests, ``tandem bench
    safety``): a worker's wall-clock delay would make their runs irreproducible. The
    service uses :class:`ProcessReach`.

    Args:
        gains: The live hierarchy's tuning.
    """

    def __init__(self, gains: DualArmGains = DEFAULT_GAINS) -> None:
        self.checker = ReachChecker(DaqpSolver(), 0.0, gains=gains)  # each job gives its table
        self._ready: list[ReachAnswer] = []

    def submit(self, job: ReachJob) -> None:
        self._ready.append(run_checks(self.checker, job))

    def poll(self) -> list[ReachAnswer]:
        ready, self._ready = self._ready, []
        return ready


class ProcessReach(ReachWorker):
    """Checks jobs in a child process (``python -m tandem.controller.reach_child``, started
    at once), so the control thread neither runs them nor waits for the interpreter lock
    while they run. Jobs go down one pipe and answers come up another, in order. A child
    that died answers its outstanding jobs with an error, and the next job starts a new one.
    The child ends when its pipe closes (this process closed the worker, or died). Start it
    early (the service does, before it asks for the backend): its imports take a second or
    more, and commands wait for it.

    Args:
        gains: The live hierarchy's tuning.
    """

    def __init__(self, gains: DualArmGains = DEFAULT_GAINS) -> None:
        self.gains = gains
        self._outstanding: list[int] = []
        self._buffered: list[ReachAnswer] = []
        self._jobs: Connection | None = None
        self._answers: Connection | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self.restarts = -1
        self.ready = False
        self._start()

    def _start(self) -> None:
        jobs_read, jobs_write = os.pipe()
        answers_read, answers_write = os.pipe()
        command = [sys.executable, "-m", "tandem.controller.reach_child"]
        command += [str(jobs_read), str(answers_write)]
        command += [repr(value) for value in self.gains]
        try:
            self._process = subprocess.Popen(command, pass_fds=(jobs_read, answers_write))
        finally:
            os.close(jobs_read)  # the child's ends: it sees the end of the pipe when ours closes
            os.close(answers_write)
        self._jobs = Connection(jobs_write, readable=False)
        self._answers = Connection(answers_read, writable=False)
        self.restarts += 1
        self.ready = False

    def wait_ready(self, timeout_s: float) -> bool:
        """Waits up to ``timeout_s`` [s] for the child to have built its checker (before the
        control loop starts, not in it); whether it has."""
        deadline = time.monotonic() + timeout_s
        connection = self._answers
        while not self.ready and connection is not None:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._process is None or self._process.poll() is not None:
                break
            try:
                if connection.poll(min(remaining, 0.1)):
                    self._take(connection.recv())
            except (EOFError, OSError):
                break
        return self.ready

    def _take(self, answer: ReachAnswer) -> ReachAnswer | None:
        """``answer`` as received: the child's ready message is noted (None), others kept."""
        if answer.ticket == READY_TICKET:
            self.ready = True
            return None
        self._outstanding.remove(answer.ticket)
        return answer

    @property
    def pending(self) -> int:
        """Jobs submitted and not answered yet."""
        return len(self._outstanding)

    @property
    def pid(self) -> int | None:
        """The child's process id (None while none runs)."""
        return None if self._process is None else self._process.pid

    def submit(self, job: ReachJob) -> None:
        self._check_alive()
        assert self._jobs is not None
        with contextlib.suppress(OSError):  # the child died since (a broken pipe): see poll
            self._jobs.send(job)
        self._outstanding.append(job.ticket)

    def poll(self) -> list[ReachAnswer]:
        answers, self._buffered = self._buffered, []
        connection = self._answers
        try:
            while (
                connection is not None
                and (self._outstanding or not self.ready)
                and connection.poll()
            ):
                answer = self._take(connection.recv())
                if answer is not None:
                    answers.append(answer)
        except (EOFError, OSError):
            pass
        if self._outstanding:
            self._check_alive()
            answers += self._buffered
            self._buffered = []
        return answers

    def _check_alive(self) -> None:
        """A child that died: its outstanding jobs are answered with the error, and a new
        child starts."""
        process = self._process
        if process is not None and process.poll() is None:
            return
        code = None if process is None else process.returncode
        error = f"the reach worker process ended (exit code {code})"
        if self._outstanding:
            log.error("%s; %d checks unanswered", error, len(self._outstanding))
        self._buffered += [ReachAnswer(ticket, (), error) for ticket in self._outstanding]
        self._outstanding = []
        self.close()
        self._start()

    def close(self) -> None:
        for connection in (self._jobs, self._answers):
            if connection is not None:
                connection.close()
        self._jobs = self._answers = None
        process, self._process = self._process, None
        if process is not None:
            try:
                process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=1.0)


def serve(jobs: Connection, answers: Connection, checker: ReachChecker) -> None:
    """The child process of :class:`ProcessReach`: answers jobs until the pipe closes."""
    while True:
        try:
            job = jobs.recv()
        except (EOFError, OSError):
            return
        answers.send(run_checks(checker, job))


def main(arguments: Sequence[str]) -> None:
    """``python -m tandem.controller.reach_child JOBS_FD ANSWERS_FD GAINS...``"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the controller, which ends us
    os.nice(CHILD_NICENESS)
    jobs_fd, answers_fd, *gains = arguments
    gains_given = DualArmGains(*(float(g) for g in gains))
    checker = ReachChecker(DaqpSolver(), 0.0, gains=gains_given)  # each job gives its table
    jobs = Connection(int(jobs_fd), writable=False)
    answers = Connection(int(answers_fd), readable=False)
    answers.send(ReachAnswer(READY_TICKET, ()))
    serve(jobs, answers, checker)
