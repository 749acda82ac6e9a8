"""Fixtures of the console's tests: a headless chromium and a router for the module."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import ExitStack
from typing import Any

import pytest

from support.bus import stop_services
from support.console import Cell, chromium_or_skip
from support.router import Router, free_port


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """A headless chromium for the module's tests."""
    executable = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(
            executable_path=executable, args=["--no-sandbox", "--disable-gpu"]
        )
        yield instance
        instance.close()


@pytest.fixture(scope="module")
def cell(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    """A router with nothing on it yet, for the module."""
    router = Router(free_port(), prefix=f"console{os.getpid()}{time.monotonic_ns() % 10**6}")
    router.start()
    instance = Cell(router, tmp_path_factory.mktemp("state"))
    with ExitStack() as stack:
        stack.callback(router.stop)
        stack.callback(lambda: stop_services(instance.processes.values()))
        yield instance
