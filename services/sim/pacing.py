"""How much backend time to simulate per loop turn: real time, scaled, or as fast as possible."""

from __future__ import annotations

__all__ = ["Pacer"]


class Pacer:
    """Maps the wall clock to backend time.

    Args:
        speed: Backend seconds per wall second; ``None`` runs as fast as possible, advancing
            ``step_s`` per turn.
        step_s: Backend time per turn when running as fast as possible [s].
        max_lag_s: When the backend falls further behind than this [wall s], the lag is
            dropped rather than caught up (the run slows down instead of stalling).
    """

    def __init__(
        self, speed: float | None = 1.0, *, step_s: float = 0.004, max_lag_s: float = 0.1
    ) -> None:
        if speed is not None and not speed > 0:
            raise ValueError(f"speed must be positive, got {speed}")
        if not step_s > 0 or not max_lag_s > 0:
            raise ValueError("step_s and max_lag_s must be positive")
        self.speed = speed
        self.step_s = step_s
        self.max_lag_s = max_lag_s
        self.lag_drops = 0
        self._start_wall_s: float | None = None
        self._advanced_s = 0.0

    def due(self, wall_s: float) -> float:
        """Backend time to advance now [s], given the wall clock ``wall_s`` [s, monotonic]."""
        if self.speed is None:
            return self.step_s
        if self._start_wall_s is None:
            self._start_wall_s = wall_s
        due = (wall_s - self._start_wall_s) * self.speed - self._advanced_s
        limit = self.max_lag_s * self.speed
        if due > limit:
            self.lag_drops += 1
            self._start_wall_s += (due - limit) / self.speed
            due = limit
        due = max(due, 0.0)
        self._advanced_s += due
        return due
