"""A console that asks for a login, in a real browser: roles, wrong passwords, sessions that
expire, and a page that outlives a restart of the console itself."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from support.console import Cell, shown
from support.router import free_port, wait_for
from tandem.console.sessions import password_file

SESSION_S = 4.0


@pytest.fixture(scope="module")
def users(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("secrets") / "console-users.txt"


@pytest.fixture(scope="module")
def console(cell: Cell, users: Path) -> str:
    """A console with logins (its users file made on first use) on an empty cell."""
    return cell.console("--login", str(users), "--session-s", str(SESSION_S))


def log_in(page: Any, user: str, password: str) -> None:
    page.fill("#login-user", user)
    page.fill("#login-password", password)
    page.click("#login-submit")


def test_the_page_asks_for_a_login_and_refuses_a_wrong_password(
    browser: Any, console: str, users: Path
) -> None:
    page = browser.new_page()
    page.goto(console + "/")
    assert shown(page, "#login:visible")
    assert page.locator("#console").is_hidden()
    log_in(page, "operator", "not the password")
    assert shown(page, '#login-error:has-text("wrong user name or password")')
    assert page.locator("#console").is_hidden()
    # the WebSocket is refused too, not just the page
    code = page.evaluate(
        """(url) => new Promise((resolve) => {
            const socket = new WebSocket(url);
            socket.onclose = (event) => resolve(event.code);
        })""",
        console.replace("http://", "ws://") + "/ws",
    )
    assert code == 1006  # the handshake was answered 401
    page.close()


def test_a_viewer_cannot_press_the_controls_and_an_operator_can(
    browser: Any, console: str, users: Path
) -> None:
    viewer = browser.new_context().new_page()
    viewer.goto(console + "/")
    log_in(viewer, "viewer", password_file(users, "viewer").read_text().strip())
    assert shown(viewer, "#connection.up")
    assert viewer.inner_text("#role") == "viewer"
    assert viewer.locator("#estop").is_disabled() and viewer.locator("#pause").is_disabled()
    viewer.evaluate("document.querySelector('#pause').disabled = false")  # forced: still refused
    viewer.click("#pause")
    assert shown(viewer, '#control-result:has-text("a viewer may not use the controls")')
    operator = browser.new_context().new_page()
    operator.goto(console + "/")
    log_in(operator, "operator", password_file(users, "operator").read_text().strip())
    assert shown(operator, "#connection.up")
    assert operator.locator("#estop").is_enabled()
    operator.click("#pause")  # allowed; no planner on this cell answers
    assert shown(operator, '#control-result:has-text("planner/pause: no valid reply")')


def test_a_session_expires_and_the_page_asks_again(browser: Any, console: str, users: Path) -> None:
    page = browser.new_page()
    page.goto(console + "/")
    log_in(page, "operator", password_file(users, "operator").read_text().strip())
    assert shown(page, "#connection.up")
    logged_in = time.monotonic()
    assert shown(page, "#login:visible", SESSION_S + 5.0)
    assert time.monotonic() - logged_in >= SESSION_S - 1.0
    page.close()


def test_the_page_reconnects_after_the_console_restarts(browser: Any, cell: Cell) -> None:
    port = free_port()
    address = cell.console(port=port)
    page = browser.new_page()
    page.goto(address + "/")
    assert shown(page, "#connection.up")
    assert page.evaluate("window.tandemConsole.connections") == 1
    cell.stop(f"console:{port}")
    assert shown(page, "#connection.down", 10.0)
    assert "reconnecting" in page.inner_text("#connection") or "unreachable" in page.inner_text(
        "#connection"
    )
    cell.console(port=port)
    assert wait_for(lambda: page.evaluate("window.tandemConsole.connections") == 2, 30.0)
    assert shown(page, "#connection.up")
    assert shown(page, '#service-console[data-alive="up"]')
    page.close()
