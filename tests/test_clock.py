"""The cell's clock: wall and simulated time, and a service loop scheduled on either."""

from __future__ import annotations

import math
import threading
import time

import pytest

from tandem.clock import LOOK_AGAIN_S, ClockError, SimClock, WallClock


def test_a_simulated_clock_moves_only_when_told_and_only_forward() -> None:
    clock = SimClock()
    assert not clock.started and clock.now() == 0.0
    clock.advance(1.5)
    clock.advance(1.2)  # older: a restarted backend, ignored until it catches up
    assert clock.started and clock.now() == 1.5
    for bad in (math.nan, math.inf, -0.1):
        with pytest.raises(ClockError, match="finite and non-negative"):
            clock.advance(bad)
    assert clock.now() == 1.5


def test_a_deadline_is_reached_within_the_resolution_of_summed_steps() -> None:
    clock = SimClock()
    time_s = 0.0
    for _ in range(10):
        time_s += 0.01
    clock.advance(time_s)  # 0.09999999999999999
    assert time_s < 0.1 and clock.timeout(0.1) == 0.0
    assert clock.timeout(0.11) == LOOK_AGAIN_S


def test_wakes_come_when_the_time_does_in_deadline_order() -> None:
    clock = SimClock()
    woken: list[str] = []
    clock.wake_at(0.2, lambda: woken.append("b"))
    clock.wake_at(0.1, lambda: woken.append("a"))
    clock.advance(0.05)
    assert woken == []
    clock.advance(0.3)
    assert woken == ["a", "b"]
    clock.wake_at(0.25, lambda: woken.append("past"))  # already reached: at once
    assert woken == ["a", "b", "past"]


def test_sleeping_on_a_simulated_clock_ends_when_the_backend_says_so() -> None:
    clock = SimClock()
    halt = threading.Event()
    reached: list[bool] = []
    sleeper = threading.Thread(target=lambda: reached.append(clock.sleep_until(2.0, halt)))
    sleeper.start()
    clock.advance(1.0)
    time.sleep(0.1)
    assert sleeper.is_alive()  # 1 s of cell time is not 2, however long the wall waits
    clock.advance(2.0)
    sleeper.join(timeout=2.0)
    assert reached == [True]
    halt.set()
    assert clock.sleep_until(5.0, halt) is False  # halted: returns without the time


def test_the_wall_clock_is_the_monotonic_clock() -> None:
    clock = WallClock()
    before = time.monotonic()
    assert before <= clock.now() <= time.monotonic()
    assert clock.timeout(clock.now() - 1.0) == 0.0
    assert 0.0 < clock.timeout(clock.now() + 0.5) <= 0.5
    assert clock.sleep_until(clock.now() + 0.01, threading.Event()) is True
