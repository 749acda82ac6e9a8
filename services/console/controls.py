"""What the page may ask of the console, checked before anything is done.

A control is one JSON object from the page's WebSocket: ``{"control": NAME, ...}`` with an
optional ``"request"`` (any short string, echoed in the reply). :func:`parse_control` turns
it into a :class:`Control` or raises :class:`~.errors.ControlError` saying what is wrong;
nothing is done for a message it refuses.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from .errors import ControlError

ROLES = ("operator", "viewer")
"""An operator may use the controls; a viewer only sees the page."""
CONTROLS = ("stop", "pause", "resume", "restart", "unblock", "inject")
"""``stop``: both arms stop and the planner pauses; ``pause``/``resume``: the planner;
``restart``: the task starts over; ``unblock``: an agent's blocked steps are cleared
(``agent``, empty for every agent); ``inject``: a gesture (``label``, ``confidence``), in a
test cell only."""
MAX_MESSAGE = 4096
"""Longest message accepted from the page [characters]."""
_FIELDS = {
    "stop": set(),
    "pause": set(),
    "resume": set(),
    "restart": set(),
    "unblock": {"agent"},
    "inject": {"label", "confidence"},
}


@dataclass(frozen=True)
class Control:
    """One checked request from the page.

    Attributes:
        name: One of :data:`CONTROLS`.
        request: The page's id for it, echoed in the reply.
        agent: For ``unblock``: the agent (empty: every agent).
        label: For ``inject``: the gesture's label.
        confidence: For ``inject``: its confidence in [0, 1].
    """

    name: str
    request: str = ""
    agent: str = ""
    label: str = ""
    confidence: float = 1.0


def parse_control(text: str, role: str, test_cell: bool) -> Control:
    """The control in ``text`` from a page of ``role``; raises ControlError when it is not
    JSON, not an object, names an unknown control or field, has a bad value, or is not
    allowed (a viewer's control, an injection outside a test cell)."""
    if len(text) > MAX_MESSAGE:
        raise ControlError(f"message of {len(text)} characters: at most {MAX_MESSAGE}")
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ControlError(f"not JSON: {error}") from None
    if not isinstance(data, dict):
        raise ControlError(f"expected a JSON object, got {type(data).__name__}")
    name = data.get("control")
    if name not in CONTROLS:
        raise ControlError(f"control {name!r}: expected one of {', '.join(CONTROLS)}")
    request = data.get("request", "")
    if not isinstance(request, str) or len(request) > 64:
        raise ControlError("request: expected a string of at most 64 characters")
    unknown = set(data) - {"control", "request"} - _FIELDS[name]
    if unknown:
        raise ControlError(f"{name}: unknown fields {', '.join(sorted(unknown))}")
    if role != "operator":
        raise ControlError(f"{name}: refused, a {role} may not use the controls")
    agent = data.get("agent", "")
    if not isinstance(agent, str) or any(mark in agent for mark in "/*$?#"):
        raise ControlError(f"agent {agent!r}: expected an agent's name")
    label = data.get("label", "")
    if name == "inject":
        if not test_cell:
            raise ControlError("inject: refused, this is not a test cell (--test-cell)")
        if not isinstance(label, str) or not label or len(label) > 64:
            raise ControlError(f"label {label!r}: expected a gesture label")
    confidence = data.get("confidence", 1.0)
    if (
        isinstance(confidence, bool)
        or not isinstance(confidence, int | float)
        or not math.isfinite(confidence)
        or not 0.0 <= confidence <= 1.0
    ):
        raise ControlError(f"confidence {confidence!r}: expected a number in [0, 1]")
    return Control(name, request, agent, label, float(confidence))
