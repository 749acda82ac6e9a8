"""The root of every Tandem exception.

Each area (the bus, the configuration, the messages, the launcher, each service) has one
subclass of :class:`TandemError`, and its finer errors derive from that one, so a caller can
catch one area, or everything Tandem raises on purpose. Errors that are about bad input also
derive from :class:`ValueError`, those about the running system from :class:`RuntimeError`.
Every message names what is wrong and where.
"""

from __future__ import annotations

__all__ = ["CONFIGURATION_EXIT", "TandemError"]

CONFIGURATION_EXIT = 2
"""Exit code of a command or service stopped by what it was given: a missing or bad file,
option or setting (``tandem up`` does not restart a service that exits with it)."""


class TandemError(Exception):
    """Base of every exception Tandem raises on purpose."""
