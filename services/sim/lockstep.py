"""When a simulated cell's clock may move on: as fast as the slowest service allows.

Under ``--sim-time`` the backend is the cell's clock, and it waits for the services whose
output it consumes. Each is a participant known by the stamps of what it sends: the
controller by its joint commands' (the joint state each was computed from), the simulated
person by its hand poses'. A participant holds the clock at ``T`` while it is due: while
``T - stamp`` reaches its allowed lag. The controller's lag is its own period, learned from
its stamps, plus the command delay (:mod:`.command_delay`): with no delay the backend steps
on no state the controller has not answered, with one step of delay it takes the step while
the controller answers the state before. The person's lag is :data:`PERSON_LAG_S`. A
participant the backend has not heard from for :data:`PARTICIPANT_TIMEOUT_S` of wall time no
longer holds the clock (it is reported, and joins again when it speaks); ``awaited``
participants hold the clock at its start until they are first heard. Nothing here reads a
clock: times are given.
"""

from __future__ import annotations

from dataclasses import dataclass

from tandem.clock import RESOLUTION_S

from .errors import BackendError

__all__ = [
    "CONTROLLER",
    "PARTICIPANTS",
    "PARTICIPANT_TIMEOUT_S",
    "PERSON",
    "PERSON_LAG_S",
    "Lockstep",
]

CONTROLLER = "controller"
PERSON = "human"
PARTICIPANTS = (CONTROLLER, PERSON)
PERSON_LAG_S = 0.1
"""How far the person's newest hand pose may be behind the clock [s, cell time]. The
simulated person's poses trail its clock by 30 ms and come every 20 ms (50 Hz), so the
newest is up to 60 ms old when the next is due (with the person's 10 ms tick); the lag
stays well under the controller's 0.2 s staleness limit of a hand pose."""
PARTICIPANT_TIMEOUT_S = 2.0
"""A participant silent for this long [s, wall] no longer holds the clock."""


@dataclass
class _Participant:
    lag_s: float | None  # None: learned from the stamps' intervals
    stamp: float | None = None
    interval_s: float | None = None
    heard_at: float | None = None  # wall [s]
    holding: bool = True


class Lockstep:
    """The participants a simulated cell's clock waits for.

    Args:
        step_s: The backend's step [s]: the least lag a participant is allowed.
        awaited: Participants the clock waits for before it starts.
        command_delay_s: How long after its state a joint command acts [s, cell time]: the
            clock runs that much further ahead of the controller's answers.
    """

    def __init__(
        self, step_s: float, awaited: tuple[str, ...] = (), command_delay_s: float = 0.0
    ) -> None:
        unknown = sorted(set(awaited) - set(PARTICIPANTS))
        if unknown:
            raise BackendError(
                f"--await {','.join(unknown)}: expected some of {', '.join(PARTICIPANTS)}"
            )
        if not step_s > 0:
            raise BackendError(f"step must be positive, got {step_s}")
        if not command_delay_s >= 0:
            raise BackendError(f"command delay must be >= 0 s, got {command_delay_s}")
        self.step_s = step_s
        self.command_delay_s = command_delay_s
        self.awaited = set(awaited)
        self._participants = {CONTROLLER: _Participant(None), PERSON: _Participant(PERSON_LAG_S)}
        self.holds = 0
        """Times the clock waited for a participant."""
        self.dropped: list[str] = []
        """Participants that stopped holding the clock, newest last."""

    def heard(self, name: str, stamp: float, wall_s: float) -> None:
        """Participant ``name`` sent something computed at cell time ``stamp`` [s], received
        at wall time ``wall_s`` [s]."""
        participant = self._participants[name]
        if not participant.holding:  # back after a silence: its period is learned afresh
            participant.interval_s = None
        elif participant.stamp is not None and stamp > participant.stamp:
            interval = stamp - participant.stamp
            if participant.interval_s is None or interval < participant.interval_s:
                participant.interval_s = interval
        if participant.stamp is None or stamp > participant.stamp:
            participant.stamp = stamp
        participant.heard_at = wall_s
        participant.holding = True
        self.awaited.discard(name)

    def waiting_for(self, time_s: float, wall_s: float) -> str | None:
        """The participant the clock must wait for at cell time ``time_s`` [s] and wall time
        ``wall_s`` [s], or None when it may step."""
        if self.awaited:
            return sorted(self.awaited)[0]
        for name, participant in self._participants.items():
            if participant.stamp is None or participant.heard_at is None or not participant.holding:
                continue
            if wall_s - participant.heard_at > PARTICIPANT_TIMEOUT_S:
                participant.holding = False
                self.dropped.append(name)
                continue
            lag = participant.lag_s
            if lag is None:
                period = max(self.step_s, participant.interval_s or self.step_s)
                lag = period + self.command_delay_s
            if time_s - participant.stamp >= lag - RESOLUTION_S:
                self.holds += 1
                return name
        return None

    def health(self) -> dict[str, str | float | bool | None]:
        """The command delay, the participants' newest stamps, whether they hold the clock, the
        holds and who stopped holding it (in order)."""
        fields: dict[str, str | float | bool | None] = {
            "lockstep_holds": float(self.holds),
            "lockstep_command_delay_s": self.command_delay_s,
            "lockstep_dropped": ",".join(self.dropped),
        }
        for name, participant in self._participants.items():
            fields[f"lockstep_{name}_s"] = participant.stamp
            fields[f"lockstep_{name}_holding"] = (
                participant.holding and participant.stamp is not None
            )
        fields["lockstep_awaiting"] = ",".join(sorted(self.awaited))
        return fields
