"""The console's errors."""

from __future__ import annotations

from tandem.errors import TandemError


class ConsoleError(TandemError):
    """Root of the console's errors."""


class ControlError(ConsoleError, ValueError):
    """A message from the page is malformed, unknown, or not allowed to its sender."""


class LoginError(ConsoleError, ValueError):
    """A login or a session is refused (wrong password, expired, unknown)."""
