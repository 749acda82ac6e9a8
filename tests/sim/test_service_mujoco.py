"""The sim service with the MuJoCo backend, as a real process on a real router."""

from __future__ import annotations

import pytest
from sim_support import running_sim

from support.bus import Recorder, describe, service_status
from support.router import wait_for
from tandem.bus import Bus
from tandem.messages import TOPICS, JointCommand

pytestmark = pytest.mark.slow


def test_mujoco_service_speaks_the_contract(router) -> None:
    with running_sim(router, "--backend", "mujoco", "--fast"), Bus("probe", router.config) as bus:
        probe = Recorder(bus, TOPICS.joint_state, TOPICS.world_objects)
        assert wait_for(
            lambda: probe.heard_all(),
            30.0,
        )
        description = describe(probe.bus)
        assert description.backend == "mujoco"
        assert "right/plate_pregrasp" in description.named_poses
        assert {item.name for item in probe.latest(TOPICS.world_objects).objects} == set(
            description.objects
        )
        start = probe.latest(TOPICS.joint_state)
        index = start.names.index("left_w1")
        commands = bus.publisher(TOPICS.joint_command)
        commands.put(JointCommand(stamp=start.stamp, names=("left_w1",), velocities=(1.0,)))
        assert wait_for(lambda: service_status(probe.bus, "sim").health["deadman_holds"] == 1, 20.0)
        moved = probe.latest(TOPICS.joint_state)
        assert moved.positions[index] - start.positions[index] == pytest.approx(0.1, abs=0.02)
        commands.put(JointCommand(stamp=moved.stamp, names=("left_w1",), velocities=(9.0,)))
        assert wait_for(
            lambda: service_status(probe.bus, "sim").health["rejected_commands"] == 1, 10.0
        )
        report = service_status(probe.bus, "sim")
        assert "left_w1 velocity 9.0 rad/s exceeds the limit 4.0" in report.health["last_rejection"]
        assert report.health["backend"] == "mujoco"
        assert report.health["realtime_factor"] > 0


def test_real_time_pacing_keeps_stamps_near_the_wall_clock(router) -> None:
    with running_sim(router, "--backend", "kinematic"), Bus("probe", router.config) as bus:
        probe = Recorder(bus, TOPICS.joint_state, TOPICS.world_objects)
        assert wait_for(lambda: probe.messages(TOPICS.joint_state), 30.0)
        first = probe.latest(TOPICS.joint_state)
        import time

        time.sleep(1.0)
        elapsed = probe.latest(TOPICS.joint_state).stamp - first.stamp
        assert 0.5 < elapsed < 1.5  # backend time follows the wall clock (loosely: shared CPU)
