"""Fixtures shared by the suite."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from support.router import Router, free_port
from tandem.config import CONSOLE_PORT_VARIABLE

os.environ.setdefault(CONSOLE_PORT_VARIABLE, "0")  # every cell's console on a free port


@pytest.fixture
def router() -> Iterator[Router]:
    """A fresh router on a free port, with a prefix of its own."""
    instance = Router(free_port(), prefix=f"test{os.getpid()}")
    instance.start()
    yield instance
    instance.stop()
