"""The root of every Tandem exception.

Each area (the bus, the configuration, the messages, the launcher, each service) has one
subclass of :class:`TandemError`, and its finer errors derive from that one, so a caller can
catch one area, or everything Tandem raises on purpose. Errors that are about bad input also
derive from :class:`ValueError`, those about the running system from :class:`RuntimeError`.
Every message names what is wrong and where.
"""

from __future__ import annotations

__all__ = ["TandemError"]


class TandemError(Exception):
    """Base of every exception Tandem raises on purpose."""
