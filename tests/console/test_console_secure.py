"""``tandem console --secure`` in a secure cell: the console joins the router enforcing the ACL
with its own credentials, and its page asks for a login from the secrets directory."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from support.bus import stop_services
from support.console import shown
from support.router import free_port, wait_port
from tandem.config import BusConfig
from tandem.console.sessions import password_file
from tandem.launcher import die_with_parent
from tandem.security import secure_cell


@pytest.fixture
def secure_console(tmp_path: Path) -> Iterator[str]:
    """A secure router, and ``tandem console --secure`` on it; the console's address."""
    port, web = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    base = BusConfig(connect=(endpoint,), listen=(endpoint,), prefix=f"secure{os.getpid()}")
    secrets = tmp_path / "secrets"
    cell = secure_cell(base, secrets)
    environment = dict(os.environ, TANDEM_CONNECT=endpoint, TANDEM_LISTEN=endpoint)
    environment["TANDEM_PREFIX"] = base.prefix
    router = subprocess.Popen(
        [sys.executable, "-m", "tandem", "router"],
        env=environment | cell.environment("router"),
        stdin=subprocess.DEVNULL,
        preexec_fn=die_with_parent,
    )
    command = ("console", "--secure", "--secrets", str(secrets), "--port", str(web))
    console = subprocess.Popen(
        [sys.executable, "-m", "tandem", *command],
        env=environment,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_port(port)
        wait_port(web, 60.0)
        yield f"http://127.0.0.1:{web}"
    finally:
        stop_services([console, router])


def test_the_console_of_a_secure_cell_joins_with_its_credentials_behind_a_login(
    browser: Any, secure_console: str, tmp_path: Path
) -> None:
    users = tmp_path / "secrets" / "console-users.txt"
    page = browser.new_page()
    page.goto(secure_console + "/")
    assert shown(page, "#login:visible")
    page.fill("#login-user", "operator")
    page.fill("#login-password", password_file(users, "operator").read_text().strip())
    page.click("#login-submit")
    assert shown(page, "#connection.up")
    # its own liveliness token came back through the router: the ACL let it in as `console`
    assert shown(page, '#service-console[data-alive="up"]', 20.0)
    page.close()
