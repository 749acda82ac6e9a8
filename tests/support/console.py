"""Test helpers of the console: Debian's chromium, and a cell of service processes.

The browser is the machine's ``chromium`` (``python3 dev.py test`` installs it as root);
Playwright's own browser download is never used. Without a chromium the browser tests are
skipped saying so, except under CI (``CI`` set), where they fail instead.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from support.bus import await_alive, start_service, stop_services
from support.router import Router, free_port, wait_for, wait_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def chromium_or_skip() -> str:
    if CHROMIUM is None:
        reason = "no chromium on this machine: `apt-get install chromium` (dev.py does, as root)"
        if os.environ.get("CI"):
            pytest.fail(reason)
        pytest.skip(reason)
    return CHROMIUM


class Cell:
    """A router and service processes on it, started and stopped by the test."""

    def __init__(self, router: Router, state: Path) -> None:
        self.router = router
        self.env = dict(router.env, TANDEM_STATE_DIR=str(state))
        self.processes: dict[str, subprocess.Popen[str]] = {}

    def start(
        self, name: str, *options: str, wait: bool = True, key: str = ""
    ) -> subprocess.Popen[str]:
        """``tandem run NAME OPTIONS`` until its liveliness token shows; known to
        :meth:`stop` as ``key`` (default: its name)."""
        process = start_service(self.env, ("-m", "tandem", "run", name, *options), quiet=True)
        self.processes[key or name] = process
        if wait:
            await_alive(self.router, process, name, ready_s=90.0)
        return process

    def wait_alive(self, *names: str) -> None:
        """Waits for the liveliness of each of ``names`` (started without waiting)."""
        for name in names:
            await_alive(self.router, self.processes[name], name, ready_s=120.0)

    def stop(self, key: str) -> None:
        stop_services([self.processes.pop(key)])

    def console(self, *options: str, port: int | None = None) -> str:
        """Starts a console with ``options`` on ``port`` (default: a free one), known to
        :meth:`stop` as ``console:PORT``; returns its address."""
        port = port or free_port()
        options = ("--port", str(port), "--status-period", "0.3", *options)
        self.start("console", *options, key=f"console:{port}")
        wait_port(port)
        return f"http://127.0.0.1:{port}"


def shown(page: Any, selector: str, timeout_s: float = 10.0) -> bool:
    """Whether ``selector`` matches on the page within ``timeout_s`` [s]."""
    return wait_for(lambda: page.locator(selector).count() > 0, timeout_s, 0.02)
