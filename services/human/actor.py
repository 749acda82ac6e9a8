"""The person's body in time: performs motion primitives against what it sees, idles between.

An :class:`Actor` plans the palm (position and forearm roll) and the shoulder as minimum-jerk
tracks (:mod:`.trajectory`), a primitive at a time, each motion from where the hand is to
where the cell's live poses say the target is now; it waits, as a person watching the cell
would, until ``world/objects`` shows the grasp, the gripper's hold or the release. Between
actions it idles: fidgets, weight shifts, turns to look at the robot, and now and then a
non-task motion (scratching, reaching for something else). The library never reads the clock:
:meth:`Actor.step` takes ``now`` [s].
"""

from __future__ import annotations

import logging
import math
from bisect import bisect_right
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from .arm import ArmPose, arm_pose, reachable
from .cellview import HAND, CellView
from .errors import HumanError
from .motionfile import Primitive
from .population import PersonProfile
from .trajectory import Track

__all__ = [
    "GRASP_ABOVE_M",
    "HOLD_WAIT_S",
    "RECEIVE_WAIT_S",
    "Actor",
    "BodySamples",
    "Performance",
]

GRASP_ABOVE_M = 0.035
"""The palm closes this far above an object's origin (within the sim's reach of the hand)."""
GRASP_PAUSE_S = 0.3
"""The hand closing on an object, at nominal speed [s]."""
RELEASE_PAUSE_S = 0.2
"""The hand opening, at nominal speed [s]."""
CARRY_ROLL = 1.2
"""Supination of the hand carrying an object in front of the body, looking at it [rad]."""
PLACE_ROLL = -0.4
"""Pronation of the hand setting an object down [rad]."""
WITHDRAW_LIFT_M = 0.07
"""Lift of the hand withdrawing from what it let go of [m]."""
HOLD_WAIT_S = 2.0
"""How long the closed hand waits for ``world/objects`` to show it holds the object [s]."""
RECEIVE_WAIT_S = 60.0
"""How long the person waits for a gripper to bring, or take, an object in a handover [s]."""
HANDOVER_SETTLE_S = 1.0
"""How long the hand keeps still after the hold changed hands, before it withdraws [s]."""
MAX_LEAN_M = 0.25
"""Furthest the shoulder leans (or the person steps) towards a target out of reach [m]."""
PRESENT_ROLLS = np.linspace(-1.2, 1.2, 25)
"""The forearm rolls [rad] a hand presenting an object to the robot chooses among."""
PRESENT_RAISED = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
"""The elbow raises it chooses among."""
OVER_WORK = (0.12, 0.08, 0.42)
"""Where the shoulder goes to drive with a tool: above the work, towards the person and the
acting side (x, y times the side, z) [m], so the forearm points down along the tool."""
MAX_LEAN_OVER_M = 0.35
"""Furthest the person leans over the work [m]."""
CORRECTIONS = 3
"""Corrections of a reach whose target moved meanwhile."""
TARGET_TOLERANCE_M = 0.01
"""A target that moved less than this needs no correction [m]."""

log = logging.getLogger("tandem.human")

Grip = Literal["open", "closed"]
Step = Generator["Wait", bool | None, None]


@dataclass(frozen=True)
class Wait:
    """Resume at ``until`` [s], or earlier once ``condition`` holds (``until`` is then its
    deadline)."""

    until: float
    condition: Callable[[], bool] | None = None


class Performance(NamedTuple):
    """A primitive as performed: what it looked like and when.

    Attributes:
        action: The task action it belongs to.
        kind: The primitive (``take``, ``drive``...).
        gesture: The gesture it looks like, ``None`` for a handover's part.
        t_start: When the hand started moving for it [s].
        t_end: When it ended [s].
        core: For ``drive``: when the strokes began and ended [s] (what HAR models as
            screwing); ``None`` for the others.
    """

    action: str
    kind: str
    gesture: str | None
    t_start: float
    t_end: float
    core: tuple[float, float] | None = None


class BodySamples(NamedTuple):
    """The body at N instants.

    Attributes:
        arm: Wrist positions and frames, elbows.
        palm: Palm centres (N, 3) [m].
        grip: Grip at each instant.
        object: The object reached for or held at each instant.
        action: The action performed at each instant (empty between actions).
    """

    arm: ArmPose
    palm: np.ndarray
    grip: list[Grip]
    object: list[str | None]
    action: list[str]


@dataclass(frozen=True)
class _Pivot:
    """While ``t_start`` <= t <= ``t_end`` the forearm and hand turn rigidly about the line
    through ``point`` along ``axis`` by (roll - ``roll``), so the point (a tool's tip, a held
    screw) stays put."""

    t_start: float
    t_end: float
    point: np.ndarray
    axis: np.ndarray
    roll: float


class Actor:
    """A person's body, performing primitives in a cell it watches.

    Args:
        person: Who.
        view: What the person sees of the cell.
        seed: Seed of this run's variation (idling, jitter, tremor).
        start: Time the body starts at rest [s].
    """

    def __init__(self, person: PersonProfile, view: CellView, seed: int, start: float) -> None:
        self.person = person
        self.body = person.body
        self.style = person.style
        self.view = view
        self.rng = np.random.default_rng([person.id, seed, 0xAC7])
        self.shoulder = np.asarray(self.body.shoulder, dtype=float)
        side = self.body.side
        self.rest = reachable(
            self.body, self.shoulder, self.shoulder + np.array([-0.28, -0.06 * side, -0.33])
        )
        self.carry = reachable(
            self.body, self.shoulder, self.shoulder + np.array([-0.32, -0.04 * side, -0.22])
        )
        self.hand = Track(np.array([*self.rest, 0.0]), start)  # palm x, y, z [m], roll [rad]
        self.sway = Track(np.zeros(3), start)  # shoulder offset of the idle body [m]
        self.lean = Track(np.zeros(3), start)  # shoulder offset to reach far targets [m]
        self.raised = Track(np.zeros(1), start, lift_axis=0)  # elbow raised, in [0, 1]
        self.changes: list[tuple[float, Grip, str | None, str]] = [(start, "open", None, "")]
        self.pivots: list[_Pivot] = []
        self.performed: list[Performance] = []
        self.nontask: list[tuple[float, float]] = []  # non-task motions, (start, end) [s]
        self.held: str | None = None
        self.held_offset = np.array([0.0, 0.0, -GRASP_ABOVE_M])
        self.held_in_wrist: tuple[np.ndarray, np.ndarray] | None = None  # rotation, origin
        self.now = start
        self.action = ""
        self._steps: Step | None = None
        self._wait = Wait(start)
        self._pending: tuple[str, tuple[Primitive, ...]] | None = None
        self._core: tuple[float, float] | None = None
        self._acting = False
        self._next_sway = start + self._exponential(self.person.idling.shift_s)
        self._steady_until = start  # no weight shift nor look begins before this [s]
        self._next_look = start + self._exponential(self.person.idling.look_s)

    # --- what the caller asks ---------------------------------------------------------------

    def perform(self, action: str, primitives: tuple[Primitive, ...]) -> None:
        """Performs ``primitives`` as ``action`` once the hand is at a rest point."""
        if not primitives:
            raise HumanError(f"{action}: no primitives to perform")
        self._pending = (action, primitives)

    @property
    def busy(self) -> bool:
        """Whether an action is asked for or under way."""
        return self._pending is not None or self._acting

    def step(self, now: float) -> None:
        """Advances to ``now`` [s]: plans what comes next (never for times before ``now``)."""
        self.now = max(self.now, now)
        self._body_idle()
        for _ in range(100):
            if self._steps is None or (self._pending is not None and not self._acting):
                self._begin()
                continue
            wait = self._wait
            met = wait.condition is not None and wait.condition()
            if self.now < wait.until and not met:
                return
            self._advance(met)

    def sample(self, times: np.ndarray) -> BodySamples:
        """The body at ``times`` [s] (planned ones: up to the tracks' ends, then at rest)."""
        times = np.asarray(times, dtype=float)
        hand = self.hand.at(times)
        shoulder = self.shoulder + self.sway.at(times) + self.lean.at(times)
        palm = hand[:, :3]
        raised = self.raised.at(times)[:, 0]
        arm = arm_pose(self.body, shoulder, palm, hand[:, 3], raised)
        wrist, elbow = arm.wrist.copy(), arm.elbow.copy()
        for pivot in self.pivots:
            inside = (times >= pivot.t_start) & (times <= pivot.t_end)
            if not inside.any():
                continue
            angle = self.body.side * (hand[inside, 3] - pivot.roll)
            turn = Rotation.from_rotvec(angle[:, None] * pivot.axis)
            start = arm_pose(
                self.body,
                shoulder[inside],
                palm[inside],
                np.full(int(inside.sum()), pivot.roll),
                raised[inside],
            )
            wrist[inside] = pivot.point + turn.apply(start.wrist - pivot.point)
            elbow[inside] = pivot.point + turn.apply(start.elbow - pivot.point)
        palm = wrist + self.body.palm_offset * arm.rotation[:, :, 0]
        keys = [change[0] for change in self.changes]
        found = [self.changes[max(0, bisect_right(keys, t) - 1)] for t in times]
        return BodySamples(
            ArmPose(wrist, arm.rotation, elbow),
            palm,
            [change[1] for change in found],
            [change[2] for change in found],
            [change[3] for change in found],
        )

    def forget(self, before: float) -> None:
        """Drops what no sample at or after ``before`` [s] needs."""
        self.hand.forget(before)
        self.sway.forget(before)
        self.lean.forget(before)
        self.raised.forget(before)
        self.pivots = [pivot for pivot in self.pivots if pivot.t_end >= before]
        keep = max(0, bisect_right([c[0] for c in self.changes], before) - 1)
        del self.changes[:keep]

    # --- scheduling -------------------------------------------------------------------------

    def _begin(self) -> None:
        if self._pending is not None:
            action, primitives = self._pending
            self._pending = None
            self._acting = True
            self.action = action
            self._change()  # the hand says what it does from the start
            self._steps = self._action(action, primitives)
        else:
            self._steps = self._idle()
        self._advance(None)

    def _advance(self, value: bool | None) -> None:
        """Runs the current steps to their next wait (``value``: whether the last wait's
        condition held)."""
        assert self._steps is not None
        try:
            self._wait = self._steps.send(value)
        except HumanError as error:  # an object or seat the cell lacks: the action ends
            log.warning("%s: %s", self.action or "idling", error)
            self._steps.close()
            self._finish()
        except StopIteration:
            self._finish()

    def _finish(self) -> None:
        self._steps = None
        if self._acting:
            self._acting = False
            self.action = ""
            self._change()

    def _action(self, action: str, primitives: tuple[Primitive, ...]) -> Step:
        for primitive in primitives:
            start = max(self.now, self.hand.end_time)
            self._core = None
            yield from self._primitive(primitive)
            end = max(self.now, self.hand.end_time)
            yield Wait(end)
            kind, gesture = primitive.kind, primitive.gesture
            self.performed.append(Performance(action, kind, gesture, start, end, self._core))

    def _primitive(self, primitive: Primitive) -> Step:
        kind = primitive.kind
        if kind == "take":
            yield from self._take(primitive.object)
        elif kind == "place":
            yield from self._put(primitive.object, lambda: self.view.seat(primitive.seat or "")[0])
            if not primitive.keep:
                yield from self._let_go(primitive.object)
        elif kind == "return":
            yield from self._put(
                primitive.object, lambda: self.view.first_position(primitive.object)
            )
            yield from self._let_go(primitive.object)
        elif kind == "release":
            target = self.hand.end[:3] - [0.0, 0.0, 0.01]
            yield from self._move(target, 0.0, duration=0.35, roll=self.hand.end[3])
            yield from self._let_go(primitive.object)
        elif kind == "drive":
            yield from self._drive(primitive)
        elif kind == "receive":
            yield from self._receive(primitive.object)
        elif kind == "give":
            yield from self._give(primitive.object)

    # --- primitives -------------------------------------------------------------------------

    def _take(self, name: str) -> Step:
        self._change(object=name)
        yield from self._reach(
            lambda: self.view.position(name) + np.array([0.0, 0.0, GRASP_ABOVE_M])
        )
        self._change(grip="closed")
        yield Wait(self.now + GRASP_PAUSE_S / self.style.speed)  # the fingers close
        held = yield Wait(self.now + HOLD_WAIT_S, lambda: self.view.held_by(name) == HAND)
        if held:
            self._hold(name)
        else:
            log.info("%s: not held %.1f s after closing the hand", name, HOLD_WAIT_S)
        yield from self._move(self.carry, 0.03, roll=CARRY_ROLL * self.style.amplitude)

    def _hold(self, name: str) -> None:
        """The hand holds ``name`` from now on, as it lies in the hand now."""
        self.held = name
        self.held_offset = self.view.position(name) - self.hand.end[:3]
        wrist = self.sample(np.array([self.now])).arm
        rotation = wrist.rotation[0]
        self.held_in_wrist = (
            rotation.T @ self.view.rotation(name),
            rotation.T @ (self.view.position(name) - wrist.wrist[0]),
        )

    def _put(self, name: str, place: Callable[[], np.ndarray]) -> Step:
        """Carries ``name`` so that its origin comes to ``place()``."""
        offset = self.held_offset if self.held == name else np.array([0, 0, -GRASP_ABOVE_M])
        yield from self._reach(lambda: place() - offset, lift=0.05, roll=PLACE_ROLL)

    def _let_go(self, name: str | None) -> Step:
        """Opens the hand (waiting until ``name``, if it held one, is no longer held by it)
        and withdraws to rest."""
        self._change(grip="open")
        yield Wait(self.now + RELEASE_PAUSE_S / self.style.speed)  # the fingers open
        if name is not None:
            yield Wait(self.now + 1.0, lambda: self.view.held_by(name) != HAND)
        self.held, self.held_in_wrist = None, None
        self._change(object=None)
        yield from self._move(self.rest, WITHDRAW_LIFT_M, roll=0.0)

    def _drive(self, primitive: Primitive) -> Step:
        seat = primitive.object
        turned = self.view.seats[seat].object if seat in self.view.seats else None
        tool = primitive.tool
        if tool is not None and primitive.tip is not None and self.held == tool:
            # a tool is set on its work from a body at rest: a weight shift or a look under
            # way ends first, and none begins until the strokes are over (see _strokes; at
            # most a minute, should they never begin)
            self._steady_until = self.now + 60.0
            yield Wait(max(self.now, self.sway.end_time))
            tip = self._in_wrist(self.view.tool_point(tool, primitive.tip))
            over = self._seated(seat, turned) - self.shoulder
            over += np.array([OVER_WORK[0], OVER_WORK[1] * self.body.side, OVER_WORK[2]])
            lean = over * min(1.0, MAX_LEAN_OVER_M / max(float(np.linalg.norm(over)), 1e-9))
            yield from self._reach_point(tip, lambda: self._seated(seat, turned), lean)
        elif tool is None and primitive.handle is not None and turned is not None:
            yield from self._turn_by_hand(primitive, turned)
            return
        elif tool is None and self.held is not None:
            yield from self._put(self.held, lambda: self.view.seat(seat)[0])
        else:
            yield from self._reach(
                lambda: self._seated(seat, turned) + np.array([0, 0, GRASP_ABOVE_M])
            )
        held = self.held
        if tool is not None and tool == held and primitive.tip is not None:
            point = self.view.tool_point(tool, primitive.tip)
        elif held is not None:
            point = self.view.position(held)
        else:
            point = self.hand.end[:3]
        yield from self._strokes(primitive.strokes, point, turned)
        if tool is not None:
            yield from self._move(self.carry, 0.03, roll=CARRY_ROLL * self.style.amplitude)
        elif not primitive.keep:
            yield from self._let_go(held)

    def _turn_by_hand(self, primitive: Primitive, name: str) -> Step:
        """Takes seated ``name`` at the primitive's handle from above, leaning over it with the
        forearm pointing down along it (as with a tool), turns it in with up to ``strokes``
        strokes, and lets go (unless ``keep``)."""
        handle = primitive.handle or (0.0, 0.0, 0.0)
        self._change(object=name)
        over = self.view.tool_point(name, handle) - self.shoulder
        over += np.array([OVER_WORK[0], OVER_WORK[1] * self.body.side, OVER_WORK[2]])
        lean = over * min(1.0, MAX_LEAN_OVER_M / max(float(np.linalg.norm(over)), 1e-9))
        # the hand readies in front of the body, turned as when it holds a driver, and comes
        # down over the object from there: the strokes begin as a driver's do
        roll = CARRY_ROLL * self.style.amplitude
        yield from self._move(self.carry, 0.03, roll=roll)
        palm = np.array([self.body.palm_offset, 0.0, 0.0])  # in the wrist frame
        yield from self._reach_point(palm, lambda: self.view.tool_point(name, handle), lean, roll)
        self._change(grip="closed")
        yield Wait(self.now + GRASP_PAUSE_S / self.style.speed)  # the fingers close
        held = yield Wait(self.now + HOLD_WAIT_S, lambda: self.view.held_by(name) == HAND)
        if held:
            self.held = name
        else:
            log.info("%s: not held %.1f s after closing the hand", name, HOLD_WAIT_S)
        yield from self._strokes(primitive.strokes, self.view.tool_point(name, handle), name)
        if not primitive.keep:
            yield from self._let_go(name if held else None)

    def _receive(self, name: str) -> Step:
        self._change(object=name)
        ready = yield Wait(self.now + RECEIVE_WAIT_S, lambda: self._offered(name))
        if not ready:
            log.warning("%s: no gripper brought it within %.0f s", name, RECEIVE_WAIT_S)
            self._change(object=None)
            return
        side = np.array([0.025, 0.0, 0.02])  # from the person's side, clear of the fingers
        yield from self._reach(lambda: self.view.position(name) + side)
        self._change(grip="closed")
        held = yield Wait(self.now + RECEIVE_WAIT_S, lambda: self.view.held_by(name) == HAND)
        if not held:
            log.warning("%s: the gripper did not let go within %.0f s", name, RECEIVE_WAIT_S)
        self._hold(name)
        yield Wait(self.now + HANDOVER_SETTLE_S)
        yield from self._move(self.carry, 0.02, roll=0.3 * self.style.amplitude, slow=1.5)

    def _give(self, name: str) -> Step:
        self._change(object=name)
        palm, roll, raised = self._presentation(name)
        yield from self._move(palm, 0.03, roll=roll, raised=raised)
        taken = yield Wait(self.now + RECEIVE_WAIT_S, lambda: self.view.held_by_gripper(name))
        if not taken:
            log.warning("%s: no gripper took it within %.0f s", name, RECEIVE_WAIT_S)
            yield from self._move(self.carry, 0.02, roll=CARRY_ROLL * self.style.amplitude)
            return
        yield Wait(self.now + 0.3)
        yield from self._let_go(name)

    def _presentation(self, name: str) -> tuple[np.ndarray, float, float]:
        """How the hand presents held ``name`` to the robot: (palm [m], forearm roll [rad],
        elbow raised in [0, 1]). The object's grasp point nearest the robot's middle pose
        (the ``handover`` pose nearest the object, where the gripper waits) comes to that
        pose, leaning if need be, and the object is turned as near as the forearm's roll and
        the elbow allow to how it first lay (for a gripper coming from above, as from the
        table). In a cell without a middle pose or a grasp point: in front of the body."""
        local = self.view.grasp_points.get(name, ())
        middles = self.view.handover_points
        if not (local and middles and self.held == name and self.held_in_wrist is not None):
            ahead = np.array([-0.45, -0.12 * self.body.side, -0.18])
            return reachable(self.body, self.shoulder, self.shoulder + ahead), 0.2, 0.0
        here = self.view.position(name)
        middle = min(middles, key=lambda point: float(np.linalg.norm(point - here)))
        grasps = self.view.grasp_points_of(name)
        nearest = min(range(len(grasps)), key=lambda k: float(np.linalg.norm(grasps[k] - middle)))
        in_wrist, origin = self.held_in_wrist
        grasp = origin + in_wrist @ np.asarray(local[nearest], dtype=float)  # wrist frame
        rolls = np.repeat(PRESENT_ROLLS, len(PRESENT_RAISED))
        raised = np.tile(PRESENT_RAISED, len(PRESENT_ROLLS))
        palm = np.repeat(middle[None], len(rolls), axis=0)
        for _ in range(3):  # the palm such that the grasp point comes to the middle pose
            shoulder = np.array([self.shoulder + self._lean_for(p) for p in palm])
            pairs = zip(shoulder, palm, strict=True)
            palm = np.array([reachable(self.body, at, point) for at, point in pairs])
            arm = arm_pose(self.body, shoulder, palm, rolls, raised)
            points = arm.wrist + np.einsum("nij,j->ni", arm.rotation, grasp)
            palm = palm + (middle - points)
        up = in_wrist @ self.view.first_rotation(name)[2]  # its first vertical, in the wrist
        upright = np.einsum("nij,j->ni", arm.rotation, up)[:, 2]
        miss = np.linalg.norm(middle - points, axis=1)
        best = int(np.argmin(np.arccos(np.clip(upright, -1.0, 1.0)) + 10.0 * miss))
        return palm[best], float(rolls[best]), float(raised[best])

    def _strokes(self, strokes: int, point: np.ndarray, turned: str | None) -> Step:
        """Up to ``strokes`` turns of the forearm about the line through ``point`` along it,
        fewer once ``turned`` is driven fully in (as ``world/objects`` shows)."""
        start = max(self.now, self.hand.end_time)
        self._core = (start, start)
        axis = self.sample(np.array([start])).arm.rotation[0, :, 0]
        roll = float(self.hand.end[3])
        swing = math.radians(self.style.stroke_deg) * self.style.amplitude
        half = 0.5 / self.style.stroke_hz / self.style.speed
        palm = self.hand.end[:3]
        point = np.asarray(point, dtype=float)
        # each pivot starts where the one before ended: between two strokes (when the next
        # begins a sample later) the hand holds still about the same line, with no jump
        pivot_from = start
        for _ in range(strokes):
            time = max(self.now, self.hand.end_time)
            for angle in (swing, -0.3 * swing):  # a steady rhythm: amplitudes jitter only
                target = np.array([*palm, roll + self.body.side * angle * self._jitter()])
                time = self.hand.move(target, half, time)
            self.pivots.append(_Pivot(pivot_from, time, point, axis, roll))
            pivot_from = time
            yield Wait(time)
            if turned is not None and self._driven(turned):
                break
        begin = max(self.now, self.hand.end_time)
        time = self.hand.move(np.array([*palm, roll]), half, begin)
        self.pivots.append(_Pivot(pivot_from, time, point, axis, roll))
        self._core = (start, time)
        self._steady_until = time
        yield Wait(time)

    def _driven(self, name: str) -> bool:
        """Whether ``name`` is driven fully in."""
        return name in self.view.objects and self.view.objects[name].driven >= 1.0

    # --- idling -----------------------------------------------------------------------------

    def _idle(self) -> Step:
        idling = self.person.idling
        fidget_rate = 1.0 / idling.fidget_s
        other_rate = idling.nontask_per_min / 60.0
        wait = self._exponential(1.0 / (fidget_rate + other_rate))
        yield Wait(max(self.now, self.hand.end_time) + wait)
        if self.held is not None or self.rng.random() < fidget_rate / (fidget_rate + other_rate):
            yield from self._fidget()
            return
        start = max(self.now, self.hand.end_time)
        if self.rng.random() < 0.5:
            yield from self._scratch()
        else:
            yield from self._reach_elsewhere()
        self.nontask.append((start, max(self.now, self.hand.end_time)))

    def _fidget(self) -> Step:
        """A small motion of the hand away from where it is, and back."""
        size = self.person.idling.fidget_m
        here = self.hand.end
        away = here[:3] + self.rng.normal(0.0, size, 3)
        roll = float(here[3] + self.rng.normal(0.0, math.radians(self.person.idling.fidget_deg)))
        duration = float(self.rng.uniform(0.5, 1.2))
        yield from self._move(away, 0.0, duration=duration, roll=roll, exact=True)
        duration = float(self.rng.uniform(0.5, 1.2))
        yield from self._move(here[:3], 0.0, duration=duration, roll=float(here[3]), exact=True)

    def _scratch(self) -> Step:
        side = self.body.side
        spot = reachable(
            self.body, self.shoulder, self.shoulder + np.array([-0.18, -0.28 * side, -0.22])
        )
        yield from self._move(spot, 0.02, roll=0.4)
        time = max(self.now, self.hand.end_time)
        rate = float(self.rng.uniform(2.5, 4.0))
        for index in range(int(self.rng.integers(4, 8))):
            dy = 0.012 * (1 if index % 2 == 0 else -1)
            time = self.hand.move(np.array([*(spot + np.array([0, dy, 0])), 0.4]), 0.5 / rate, time)
        yield Wait(time)
        yield from self._move(self.rest, 0.02, roll=0.0)

    def _reach_elsewhere(self) -> Step:
        spot = np.array([self.rng.uniform(0.95, 1.12), self.rng.uniform(-0.3, 0.3), -0.15])
        yield from self._move(reachable(self.body, self.shoulder, spot), 0.04, roll=0.1)
        yield Wait(max(self.now, self.hand.end_time) + float(self.rng.uniform(0.2, 0.6)))
        yield from self._move(self.rest, 0.03, roll=0.0)

    def _body_idle(self) -> None:
        """Weight shifts and turns to look at the robot, any time (the shoulder moves) but
        while a tool is set on its work and turned."""
        idling = self.person.idling
        if self.now < self._steady_until:
            return
        if self.now >= self._next_sway:
            shift = np.array([0.3, 1.0, 0.1]) * self.rng.normal(0.0, idling.shift_m, 3)
            self.sway.move(shift, float(self.rng.uniform(0.8, 1.6)), self.now)
            self._next_sway = self.sway.end_time + self._exponential(idling.shift_s)
        if self.now >= self._next_look:
            # turning the shoulders about 10 degrees towards the robot, and back
            turn = math.radians(float(self.rng.uniform(5.0, 12.0))) * 0.19
            before = self.sway.end
            self.sway.move(before + np.array([0.0, -self.body.side * turn, 0.0]), 0.6, self.now)
            self.sway.hold(self.sway.end_time + float(self.rng.uniform(0.8, 2.0)))
            self.sway.move(before, 0.6, self.sway.end_time)
            self._next_look = self.sway.end_time + self._exponential(idling.look_s)

    # --- motion helpers ---------------------------------------------------------------------

    def _reach(
        self, target: Callable[[], np.ndarray], lift: float = 0.06, roll: float = 0.0
    ) -> Step:
        """Moves the palm to ``target()`` with the forearm rolled by ``roll`` [rad],
        correcting while the target moved."""
        goal = target()
        yield from self._move(goal, lift, roll=roll, exact=True)
        for _ in range(CORRECTIONS):
            now = target()
            if np.linalg.norm(now - goal) < TARGET_TOLERANCE_M:
                return
            goal = now
            yield from self._move(goal, 0.0, roll=roll, exact=True)

    def _reach_point(
        self,
        offset: np.ndarray,
        target: Callable[[], np.ndarray],
        lean: np.ndarray,
        roll: float | None = None,
    ) -> Step:
        """Moves the hand so that a point held in it, at ``offset`` in the wrist frame, comes
        to ``target()``, the shoulder leaning by ``lean`` [m], the forearm rolled by ``roll``
        [rad] (``None``: as it is)."""
        turn = float(self.hand.end[3]) if roll is None else roll
        for _ in range(CORRECTIONS + 1):
            goal = target()
            palm = self.hand.end[:3].copy()
            for _ in range(12):  # the wrist's frame changes with the palm: a fixed point
                shoulder = self.shoulder + lean
                arm = arm_pose(self.body, shoulder[None], palm[None], np.array([turn]), 1.0)
                point = arm.wrist[0] + arm.rotation[0] @ offset
                palm = palm + (goal - point)
            still = abs(turn - float(self.hand.end[3])) < 1e-6
            if still and np.linalg.norm(palm - self.hand.end[:3]) < TARGET_TOLERANCE_M:
                return
            yield from self._move(palm, 0.05, roll=turn, exact=True, lean=lean, raised=1.0)

    def _move(
        self,
        target: np.ndarray,
        lift: float,
        *,
        roll: float,
        duration: float | None = None,
        exact: bool = False,
        slow: float = 1.0,
        lean: np.ndarray | None = None,
        raised: float = 0.0,
    ) -> Step:
        """One minimum-jerk motion of the palm to ``target`` (with the person's tremor unless
        ``exact``), its duration from the distance and the person's speed."""
        start = max(self.now, self.hand.end_time)
        here = self.hand.end
        goal = np.asarray(target, dtype=float)
        if not exact:
            goal = goal + self.rng.normal(0.0, self.style.tremor_m, 3)
        if lean is None:
            lean = self._lean_for(goal)
        goal = reachable(self.body, self.shoulder + lean, goal)
        distance = float(np.linalg.norm(goal - here[:3]))
        if duration is None:
            duration = slow * (0.45 + 1.1 * distance) / self.style.speed * self._jitter()
        lift_m = lift * self.style.amplitude * self._jitter()
        end = self.hand.move(np.array([*goal, roll]), duration, start, lift=lift_m)
        if np.linalg.norm(lean - self.lean.end) > 1e-4:
            self.lean.move(lean, duration, start)
        if abs(raised - float(self.raised.end[0])) > 1e-4:
            self.raised.move(np.array([raised]), duration, start)
        yield Wait(end)

    def _lean_for(self, goal: np.ndarray) -> np.ndarray:
        """How far the shoulder leans towards ``goal`` [m] to bring it within reach (at most
        :data:`MAX_LEAN_M`)."""
        offset = goal - self.shoulder
        distance = float(np.linalg.norm(offset))
        beyond = distance - 0.9 * self.body.reach
        if beyond <= 0.0:
            return np.zeros(3)
        return offset / distance * min(beyond, MAX_LEAN_M)

    def _in_wrist(self, point: np.ndarray) -> np.ndarray:
        """``point`` [m, world] in the wrist frame of the hand's last keyframe."""
        palm = self.hand.end
        shoulder = self.shoulder + self.lean.end
        arm = arm_pose(self.body, shoulder[None], palm[None, :3], palm[None, 3], self.raised.end)
        return arm.rotation[0].T @ (point - arm.wrist[0])

    def _seated(self, seat: str, name: str | None) -> np.ndarray:
        """Where the object of ``seat`` is, if it is seated, else the seat."""
        seated = name is not None and name in self.view.objects
        if seated and self.view.objects[name or ""].attached_to is not None:
            return self.view.position(name or "")
        return self.view.seat(seat)[0]

    def _offered(self, name: str) -> bool:
        """Whether a gripper holds ``name`` within reach, leaning (by up to
        :data:`MAX_LEAN_M`) included: the robot may offer it at the edge of its own reach,
        short of the hand."""
        if not self.view.held_by_gripper(name):
            return False
        distance = float(np.linalg.norm(self.view.position(name) - self.shoulder))
        return distance < 0.95 * self.body.reach + MAX_LEAN_M

    def _change(
        self, grip: Grip | None = None, object: str | Literal["same"] | None = "same"
    ) -> None:
        time, last_grip, last_object, _ = self.changes[-1]
        when = max(self.now, self.hand.end_time)
        entry = (
            when,
            last_grip if grip is None else grip,
            last_object if object == "same" else object,
            self.action,
        )
        if when <= time:
            self.changes[-1] = (time, *entry[1:])
        else:
            self.changes.append(entry)

    def _jitter(self) -> float:
        return float(np.clip(self.rng.normal(1.0, self.style.jitter), 0.7, 1.3))

    def _exponential(self, mean: float) -> float:
        return float(self.rng.exponential(mean))
