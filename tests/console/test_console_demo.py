"""The console's page follows a whole demo run live (``tandem demo``, kinematic backend): the
cell's own console, started with the cell, watched in chromium from the start to the end.

With ``TANDEM_CONSOLE_SCREENSHOT=PATH`` the page is also saved to PATH while the person has
their turn (the README's screenshot). The console's CPU share over the run is printed, from
its ``/proc/<pid>/stat``."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from support.console import chromium_or_skip
from support.demo import run_demo
from support.router import free_port, wait_for, wait_port
from tandem.bus import Bus
from tandem.config import CONSOLE_PORT_VARIABLE, BusConfig
from tandem.status import first_status


def cpu_seconds(pid: int) -> float:
    """User and system time of process ``pid`` so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
def test_the_page_follows_a_demo_run_live(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    executable = chromium_or_skip()
    port = free_port()
    monkeypatch.setenv(CONSOLE_PORT_VARIABLE, str(port))  # the demo's cell's console
    screenshot = os.environ.get("TANDEM_CONSOLE_SCREENSHOT")
    seen: dict[str, Any] = {}
    done = threading.Event()

    def watch(config: BusConfig) -> None:
        from playwright.sync_api import sync_playwright

        try:
            wait_port(port, 240.0)
            with Bus("console-watch", config) as bus:
                assert wait_for(lambda: first_status(bus, "console", 1.0) is not None, 60.0)
                status = first_status(bus, "console", 2.0)
            assert status is not None
            started, cpu_before = time.monotonic(), cpu_seconds(status.pid)
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(
                    executable_path=executable, args=["--no-sandbox", "--disable-gpu"]
                )
                page = browser.new_page(viewport={"width": 1400, "height": 1100})
                page.goto(f"http://127.0.0.1:{port}/")
                page.wait_for_selector("#connection.up", timeout=30_000)
                shot = False
                while page.inner_text("#suggestion") != "Task solved":
                    if screenshot and not shot and "Your turn" in page.inner_text("#suggestion"):
                        page.wait_for_timeout(1500)  # the timeline fills a little
                        page.screenshot(path=screenshot, full_page=True)
                        shot = True
                    if time.monotonic() - started > 300:
                        break
                    page.wait_for_timeout(100)
                wall = time.monotonic() - started
                seen["cpu_share"] = (cpu_seconds(status.pid) - cpu_before) / wall
                seen["changes"] = page.evaluate("window.tandemConsole.changes")
                seen["cost"] = page.inner_text("#remaining-cost")
                seen["timeline"] = page.inner_text("#timeline")
                browser.close()
            print(f"console CPU over {wall:.0f} s of the demo: {100 * seen['cpu_share']:.1f} %")
        except Exception as error:  # reported by the test, on its own thread
            seen["error"] = repr(error)
        finally:
            done.set()

    code, summary, log = run_demo(tmp_path, "--backend", "kinematic", during=watch)
    assert done.wait(60.0)
    assert code == 0, log[-4000:]
    assert "error" not in seen, seen.get("error")
    changes = seen["changes"]

    def values(readout: str) -> list[str]:
        return [change["text"] for change in changes if change["id"] == readout]

    modes = values("mode")
    assert modes[-1] == "normal" and "ambiguous" in modes, modes
    costs = [float(text) for text in values("remaining-cost")]
    assert costs[0] <= 23.0 and costs[-1] == 0.0 and len(set(costs)) >= 4, costs
    assert costs == sorted(costs, reverse=True), costs  # the task only ever gets closer
    suggestions = values("suggestion")
    assert any(text.startswith("Your turn: PickUp") for text in suggestions), suggestions
    assert any(text.startswith("Robot: ") for text in suggestions), suggestions
    assert suggestions[-1] == "Task solved"
    assert "gesture pick_up" in seen["timeline"] and "h1 done" in seen["timeline"]
    assert summary["solved"] is True
