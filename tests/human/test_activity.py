"""Who was busy when in a run: idle times, episodes and stalls, from intervals."""

from __future__ import annotations

import pytest

from tandem.human.activity import STALL_S, Activity


def test_idle_times_count_from_the_first_action_to_solved() -> None:
    activity = Activity()
    activity.command_sent("a", 1.0)
    activity.command_ended("a", 4.0)
    activity.hand("PickUp", 3.0)
    activity.hand("", 6.0)
    activity.command_sent("b", 5.0)
    activity.command_ended("b", 9.0)
    activity.solved(9.0)
    metrics = activity.metrics(end_s=50.0)
    assert metrics["robot_idle_s"] == pytest.approx(8.0 - 7.0)  # busy 1-4 and 5-9
    assert metrics["human_idle_s"] == pytest.approx(8.0 - 3.0)  # busy 3-6
    assert metrics["stalls"] == []


def test_a_gap_with_nobody_acting_is_a_stall_only_past_its_limit() -> None:
    activity = Activity()
    activity.command_sent("a", 0.0)
    activity.command_ended("a", 2.0)
    activity.hand("Screwing", 2.0 + STALL_S + 1.0)  # 6 s with nobody acting
    activity.hand("", 10.0)
    activity.command_sent("b", 10.5)  # 0.5 s: no stall
    activity.command_ended("b", 12.0)
    activity.solved(12.0)
    stalls = activity.metrics(end_s=12.0)["stalls"]
    assert stalls == [{"at_s": 2.0, "duration_s": pytest.approx(STALL_S + 1.0)}]


def test_episodes_last_until_the_mode_changes_or_the_run_ends() -> None:
    activity = Activity()
    for at, mode in ((0.0, "normal"), (2.0, "ambiguous"), (3.5, "normal"), (5.0, "null")):
        activity.mode(mode, at)
    activity.mode("null", 6.0)  # the same mode again is no new episode
    metrics = activity.metrics(end_s=9.0)
    assert metrics["ambiguous_episodes_s"] == [pytest.approx(1.5)]
    assert metrics["null_episodes_s"] == [pytest.approx(4.0)]


def test_what_is_still_under_way_counts_as_busy_to_the_end() -> None:
    activity = Activity()
    activity.command_sent("a", 1.0)
    activity.hand("PutDown", 2.0)
    metrics = activity.metrics(end_s=5.0)  # never solved: the run ends at 5 s
    assert metrics["robot_idle_s"] == pytest.approx(0.0)
    assert metrics["human_idle_s"] == pytest.approx(1.0)
