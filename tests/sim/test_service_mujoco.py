"""The sim service with the MuJoCo backend, as a real process on a real router."""

from __future__ import annotations

import pytest
from sim_support import Probe, running_sim, wait_until

from tandem.bus import Bus
from tandem.messages import TOPICS, JointCommand

pytestmark = pytest.mark.slow


def test_mujoco_service_speaks_the_contract(router) -> None:
    with running_sim(router, "--backend", "mujoco", "--fast"), Bus("probe", router.config) as bus:
        probe = Probe(bus)
        assert wait_until(lambda: probe.states and probe.objects, 30.0)
        description = probe.describe()
        assert description.backend == "mujoco"
        assert "right/plate_pregrasp" in description.named_poses
        assert {item.name for item in probe.latest_objects().objects} == set(description.objects)
        start = probe.latest()
        index = start.names.index("left_w1")
        commands = bus.publisher(TOPICS.joint_command)
        commands.put(JointCommand(stamp=start.stamp, names=("left_w1",), velocities=(1.0,)))
        assert wait_until(lambda: probe.status().health["deadman_holds"] == 1, 20.0)
        moved = probe.latest()
        assert moved.positions[index] - start.positions[index] == pytest.approx(0.1, abs=0.02)
        commands.put(JointCommand(stamp=moved.stamp, names=("left_w1",), velocities=(9.0,)))
        assert wait_until(lambda: probe.status().health["rejected_commands"] == 1, 10.0)
        status = probe.status()
        assert "left_w1 velocity 9.0 rad/s exceeds the limit 4.0" in status.health["last_rejection"]
        assert status.health["backend"] == "mujoco"
        assert status.health["realtime_factor"] > 0


def test_real_time_pacing_keeps_stamps_near_the_wall_clock(router) -> None:
    with running_sim(router, "--backend", "kinematic"), Bus("probe", router.config) as bus:
        probe = Probe(bus)
        assert wait_until(lambda: probe.states, 30.0)
        first = probe.latest()
        import time

        time.sleep(1.0)
        elapsed = probe.latest().stamp - first.stamp
        assert 0.5 < elapsed < 1.5  # backend time follows the wall clock (loosely: shared CPU)
