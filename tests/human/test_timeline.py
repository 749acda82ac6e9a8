"""The demo's timeline: what it reports of the robot's commands whatever order it hears of
them in."""

from __future__ import annotations

from tandem.human.demo import Timeline
from tandem.messages import RobotCommand, RobotFeedback

KEY = "tandem/robot/feedback"


def test_feedback_heard_before_its_command_is_kept() -> None:
    """Feedback and commands come from different publishers: the controller's success can be
    heard before the planner's command it answers."""
    timeline = Timeline()
    timeline.on_feedback(RobotFeedback(id="c1", status="accepted"), KEY)
    timeline.on_feedback(RobotFeedback(id="c1", status="succeeded"), KEY)
    timeline.on_command(RobotCommand(id="c1", command="stop", arm="left"), KEY)
    timeline.on_command(RobotCommand(id="c2", command="grasp", arm="right", object="plate"), KEY)
    timeline.on_feedback(RobotFeedback(id="c2", status="failed", reason="no contact"), KEY)
    commands = timeline.summary(True, 1.0)["robot_commands"]
    assert commands == [
        {"command": "stop", "status": "succeeded"},
        {"command": "grasp", "status": "failed", "reason": "no contact"},
    ]
