"""Helpers of the sim tests: a Baxter IK for reaching named poses, bus probes, the service."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from support.router import running_service
from tandem.baxter import ARM_JOINTS, urdf_path
from tandem.bus import Bus
from tandem.messages import (
    TOPICS,
    BackendDescription,
    JointState,
    Pose,
    ServiceStatus,
    WorldObjects,
)

_MODEL = pin.buildModelFromUrdf(str(urdf_path()))


def wait_until(predicate: Callable[[], object], timeout_s: float = 10.0) -> bool:
    """Polls ``predicate`` every 10 ms until it holds or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)


def solve_ik(
    arm: str, pose: Pose, start: dict[str, float] | None = None, iterations: int = 500
) -> tuple[dict[str, float], float]:
    """Joint positions [rad] putting ``{arm}_gripper`` at ``pose``, within the URDF limits,
    by damped least squares; and the remaining error (translation [m] + rotation [rad])."""
    data = _MODEL.createData()
    frame = _MODEL.getFrameId(f"{arm}_gripper")
    qw, qx, qy, qz = pose[3:]
    target = pin.SE3(pin.Quaternion(qw, qx, qy, qz).toRotationMatrix(), np.array(pose[:3]))
    indices = [_MODEL.idx_vs[_MODEL.getJointId(name)] for name in ARM_JOINTS[arm]]
    q = pin.neutral(_MODEL)
    initial = start or dict(zip(ARM_JOINTS[arm], (0.0, -0.5, 0.0, 1.5, 0.0, 0.6, 0.0), strict=True))
    for name, index in zip(ARM_JOINTS[arm], indices, strict=True):
        q[index] = initial[name]
    error = np.full(6, np.inf)
    for _ in range(iterations):
        pin.framesForwardKinematics(_MODEL, data, q)
        error = pin.log6(data.oMf[frame].actInv(target)).vector
        if np.linalg.norm(error) < 1e-7:
            break
        jacobian = pin.computeFrameJacobian(_MODEL, data, q, frame, pin.LOCAL)[:, indices]
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-4 * np.eye(6), error)
        q[indices] += np.clip(step, -0.2, 0.2)
        q = np.clip(q, _MODEL.lowerPositionLimit, _MODEL.upperPositionLimit)
    solution = {name: float(q[index]) for name, index in zip(ARM_JOINTS[arm], indices, strict=True)}
    return solution, float(np.linalg.norm(error))


class Probe:
    """Listens to what a backend publishes and queries it."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.states: list[JointState] = []
        self.objects: list[WorldObjects] = []
        self._lock = threading.Lock()
        bus.subscribe(TOPICS.joint_state, self._on_state)
        bus.subscribe(TOPICS.world_objects, self._on_objects)

    def _on_state(self, state: JointState, key: str) -> None:
        with self._lock:
            self.states.append(state)

    def _on_objects(self, objects: WorldObjects, key: str) -> None:
        with self._lock:
            self.objects.append(objects)

    def latest(self) -> JointState:
        with self._lock:
            return self.states[-1]

    def latest_objects(self) -> WorldObjects:
        with self._lock:
            return self.objects[-1]

    def states_since(self, stamp: float) -> list[JointState]:
        with self._lock:
            return [state for state in self.states if state.stamp > stamp]

    def describe(self) -> BackendDescription:
        replies = self.bus.query(TOPICS.describe, 5.0)
        assert len(replies) == 1 and isinstance(replies[0][1], BackendDescription), replies
        return replies[0][1]

    def status(self) -> ServiceStatus:
        replies = self.bus.query(TOPICS.status, 5.0, service="sim")
        assert len(replies) == 1 and isinstance(replies[0][1], ServiceStatus), replies
        return replies[0][1]


def running_sim(router, *arguments: str):  # type: ignore[no-untyped-def]
    """``python -m tandem.sim ARGUMENTS`` until its liveliness token shows; stopped after."""
    return running_service(
        router, "sim", "-m", "tandem.sim", "--headless", *arguments, ready_s=60.0, stop_s=20.0
    )
