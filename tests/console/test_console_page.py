"""The console's page in a real browser, on a real cell: the kinematic backend, the
controller, the planner and the console as processes on a router, chromium on the page."""

from __future__ import annotations

import base64
import http.client
import json
import statistics
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import pytest

from support.console import Cell, shown
from support.router import wait_for
from tandem.bus import Bus
from tandem.controller import STOP_ACCELERATION_LIMIT
from tandem.messages import (
    TOPICS,
    Gesture,
    JointCommand,
    RobotCommand,
    RobotFeedback,
)

ZERO_RAD_S = 1e-3
"""A joint velocity this small [rad/s] counts as zero."""
STOP_TARGET_MS = 100.0
GESTURE_TARGET_MS = 200.0
FAST_RAD_S = 0.75
"""The stop is clicked while a joint moves faster than this [rad/s]: braking from a fast
motion is the case the target is for (the fastest joint reaches about 0.8 rad/s)."""
STILL_RAD_S = 0.01
"""Once stopped, no joint moves faster than this [rad/s] (the hold's corrections)."""


@pytest.fixture(scope="module")
def console(cell: Cell, tmp_path_factory: pytest.TempPathFactory) -> str:
    """The whole robot side of a cell, and a test cell's console on it; its address."""
    journal = tmp_path_factory.mktemp("planner") / "screwing.journal"
    cell.start("sim", "--backend", "kinematic", "--headless", wait=False)
    cell.start("controller", wait=False)
    cell.start("planner", "--journal", str(journal), "--fresh", wait=False)
    address = cell.console("--test-cell")
    cell.wait_alive("sim", "controller", "planner")
    cell.planner_journal = journal  # type: ignore[attr-defined]
    return address


@pytest.fixture(scope="module")
def bus(cell: Cell) -> Iterator[Bus]:
    with Bus("console-test", cell.router.config) as instance:
        yield instance


@pytest.fixture(scope="module")
def page(browser: Any, console: str) -> Iterator[Any]:
    """An operator's page, connected."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    instance = context.new_page()
    instance.goto(console + "/")
    assert shown(instance, "#connection.up"), instance.inner_text("#connection")
    yield instance
    context.close()


def reply_to(page: Any, address: str, text: str, query: str = "") -> dict[str, Any]:
    """The console's reply to ``text`` sent on a WebSocket of the page's own (from the page,
    so with its origin)."""
    script = """([url, text]) => new Promise((resolve, reject) => {
        const socket = new WebSocket(url);
        socket.onmessage = (message) => {
            const data = JSON.parse(message.data);
            if (data.hello) socket.send(text);
            if (data.reply) { socket.close(); resolve(data.reply); }
        };
        socket.onerror = () => reject(new Error("websocket failed"));
        setTimeout(() => reject(new Error("no reply")), 5000);
    })"""
    url = address.replace("http://", "ws://") + "/ws" + query
    return page.evaluate(script, [url, text])


def console_commands(bus: Bus) -> list[RobotCommand]:
    commands: list[RobotCommand] = []
    bus.subscribe(
        TOPICS.robot_command,
        lambda command, key: commands.append(command) if command.id.startswith("console") else 0,
    )
    return commands


def test_the_page_loads_with_the_planner_state_and_every_readout(page: Any, console: str) -> None:
    for readout in ("mode", "suggestion", "remaining-cost", "timeline", "graph", "services"):
        assert page.locator(f"#{readout}").count() == 1, readout
    assert page.locator("#estop").is_enabled()
    assert wait_for(lambda: page.inner_text("#remaining-cost") not in ("-", ""), 10.0)
    assert page.locator("#graph .arc").count() == 8  # the screwing task's hyperarcs
    assert shown(page, '#service-planner[data-alive="up"]')
    assert shown(page, '#service-controller[data-alive="up"]')
    started = time.monotonic()
    page.reload()
    assert shown(page, "#connection.up")
    timing = page.evaluate("JSON.stringify(performance.getEntriesByType('navigation')[0])")
    load_ms = json.loads(timing)["loadEventEnd"]
    live_s = time.monotonic() - started
    print(f"page load: {load_ms:.0f} ms (navigation timing); live after {live_s:.2f} s")


def test_a_gesture_on_the_bus_is_in_the_timeline_within_200_ms(page: Any, bus: Bus) -> None:
    publisher = bus.publisher(TOPICS.gesture)
    time.sleep(0.3)
    delays = []
    for index in range(30):
        label = f"wave{index}"  # no action of the task: the planner ignores it
        sent_ms = time.time() * 1000
        publisher.put(
            Gesture(
                label=label,
                confidence=0.8,
                t_start=0.0,
                t_end=0.0,
                wearer="tester",
                seq=index,
                source="test",
            )
        )
        entry = page.wait_for_selector(
            f'#timeline li.gesture:has-text("gesture {label} (0.80)")', timeout=5000
        )
        delays.append(float(entry.get_attribute("data-shown-at")) - sent_ms)
        time.sleep(0.05)
    delays.sort()
    median, p99 = statistics.median(delays), delays[int(0.99 * (len(delays) - 1))]
    print(f"bus to page: median {median:.1f} ms, p99 {p99:.1f} ms, max {delays[-1]:.1f} ms")
    assert delays[-1] <= GESTURE_TARGET_MS, delays


def test_malformed_messages_get_an_error_and_change_nothing(
    page: Any, console: str, bus: Bus
) -> None:
    commands = console_commands(bus)
    gestures: list[Gesture] = []
    bus.subscribe(TOPICS.gesture, lambda gesture, key: gestures.append(gesture))
    time.sleep(0.3)
    for text, error in [
        ("not json", "not JSON"),
        ('["stop"]', "expected a JSON object"),
        ('{"control": "explode"}', "control 'explode'"),
        ('{"control": "stop", "arm": "left"}', "unknown fields arm"),
        ('{"control": "inject", "label": "pick_up", "confidence": 7}', "confidence 7"),
    ]:
        reply = reply_to(page, console, text)
        assert reply["ok"] is False and error in reply["error"], (text, reply)
    time.sleep(0.5)
    assert commands == [] and gestures == []
    assert page.locator("#connection.up").count() == 1  # the page's own socket is untouched


def test_a_viewer_sees_the_page_and_its_controls_are_refused(
    browser: Any, console: str, bus: Bus
) -> None:
    commands = console_commands(bus)
    context = browser.new_context()
    viewer = context.new_page()
    viewer.goto(console + "/?role=viewer")
    assert shown(viewer, "#connection.up")
    assert viewer.inner_text("#role") == "viewer"
    assert viewer.locator("#estop").is_disabled()
    assert viewer.inner_text("#remaining-cost") not in ("-", "")
    reply = reply_to(viewer, console, '{"control": "stop"}', "?role=viewer")
    assert reply == {"ok": False, "error": "stop: refused, a viewer may not use the controls"}
    time.sleep(0.5)
    assert commands == []
    context.close()


def start_the_task_afresh(cell: Cell, bus: Bus) -> None:
    """The sim started anew (arms and objects where they begin) and the task over from its
    first steps (a plan restarted in the cell as the earlier steps left it begins with an
    arm that holds the plate)."""
    cell.stop("sim")
    cell.start("sim", "--backend", "kinematic", "--headless")
    bus.query_one(TOPICS.planner_restart, 5.0)


def run_of(command: RobotCommand) -> str:
    """The planner run a command is of (its id is TASK-RUN-N)."""
    return command.id.rsplit("-", 2)[1]


def test_the_stop_button_zeroes_the_joint_velocities_within_100_ms(
    page: Any, bus: Bus, cell: Cell
) -> None:
    """The click to the stop on the bus is the console's part; from there the controller
    brakes at its stop deceleration (``STOP_ACCELERATION_LIMIT``: 67 ms from 1 rad/s). The
    figures are printed."""
    velocities: list[tuple[float, float]] = []  # (arrival [s, epoch], largest |velocity|)

    def record(command: JointCommand, key: str) -> None:
        velocities.append((time.time(), max(map(abs, command.velocities), default=0.0)))

    bus.subscribe(TOPICS.joint_command, record)
    stops: list[float] = []  # arrivals of the console's stops [s, epoch]
    said: list[tuple[float, str]] = []  # commands and feedback, for a failure's message

    def on_command(command: RobotCommand, key: str) -> None:
        said.append((time.time(), f"{command.id} {command.command} {command.arm}"))
        if command.command == "stop":
            stops.append(time.time())

    bus.subscribe(TOPICS.robot_command, on_command)
    bus.subscribe(
        TOPICS.robot_feedback,
        lambda report, key: said.append(
            (time.time(), f"{report.id} {report.status} {report.reason}")
        ),
    )

    def moving() -> bool:  # in the middle of a fast motion, not at its end
        return bool(velocities) and velocities[-1][1] > FAST_RAD_S

    at_click = 0.0
    for _ in range(3):  # a click that came as a motion ended measures nothing: again
        if not wait_for(moving, 5.0, 0.002):  # the robot's steps are done, it waits
            start_the_task_afresh(cell, bus)
        assert wait_for(moving, 90.0, 0.002), "never moved"
        stops.clear()
        page.click("#estop")
        clicked = page.evaluate("window.tandemConsole.stopClickedAt") / 1000
        assert wait_for(lambda: stops, 5.0), "no stop on the bus"
        at_click = max((v for t, v in velocities if clicked - 0.05 < t < clicked), default=0.0)
        if at_click > 0.05:
            break
        page.click("#resume")
        assert wait_for(lambda: "paused" not in page.inner_text("#mode"), 5.0)
    assert at_click > 0.05, f"the robot was not moving at the click ({at_click:.3f} rad/s)"

    def first_zero() -> float | None:  # the first zero the stop made (it had reached the bus)
        return next((t for t, v in list(velocities) if t > stops[0] and v <= ZERO_RAD_S), None)

    assert wait_for(first_zero, 5.0), max(v for t, v in velocities if t > clicked)
    zero_at = first_zero()
    assert zero_at is not None
    latency_ms = (zero_at - clicked) * 1000
    to_bus_ms = (stops[0] - clicked) * 1000
    peak = max(v for t, v in velocities if clicked - 0.05 < t < zero_at)  # still speeding up?
    braking_ms = peak / STOP_ACCELERATION_LIMIT * 1000
    print(
        f"stop click to zero joint velocity: {latency_ms:.1f} ms (click to the stop on the bus "
        f"{to_bus_ms:.1f} ms; fastest joint at the click {at_click:.3f} rad/s, at most "
        f"{peak:.3f} rad/s: {braking_ms:.0f} ms of braking at {STOP_ACCELERATION_LIMIT:g} rad/s^2)"
    )
    assert latency_ms <= STOP_TARGET_MS, (
        f"{latency_ms:.1f} ms from the click to zero velocity: {to_bus_ms:.1f} ms to the bus, "
        f"{braking_ms:.0f} ms braking from {peak:.3f} rad/s"
    )
    assert shown(page, '#control-result:has-text("both arms stopped")')
    assert "paused" in page.inner_text("#mode")
    assert page.inner_text("#waiting") == "Paused by the operator"
    time.sleep(1.5)  # the planner sends nothing while paused: the arms stay still
    after = [(round(t - clicked, 3), v) for t, v in velocities if t > zero_at + 0.05]
    events = [(round(t - clicked, 3), text) for t, text in said if t > clicked - 1.0]
    assert max(v for _, v in after) <= STILL_RAD_S, (
        [a for a in after if a[1] > STILL_RAD_S][:5],
        events,
    )
    page.click("#resume")
    assert wait_for(lambda: "paused" not in page.inner_text("#mode"), 5.0)
    resumed = time.time()
    assert wait_for(lambda: any(t > resumed and v > 0.05 for t, v in list(velocities)), 20.0)


def screen_points(page: Any, selector: str) -> list[tuple[float, float]]:
    """The on-screen points [px of the view] of an SVG polyline."""
    text = page.get_attribute(selector, "points") or ""
    return [(float(x), float(y)) for x, y in (pair.split(",") for pair in text.split())]


def test_the_cell_view_shows_the_arms_moving_and_turns(page: Any) -> None:
    assert shown(page, "#cell #arm-left") and shown(page, "#cell #arm-right")
    assert page.locator("#cell polygon.table").count() == 1
    assert page.locator("#cell circle.object").count() >= 3  # the screwing cell's objects
    page.click("#view-above")
    first = screen_points(page, "#arm-right")
    assert len(first) == 10
    # seen from above, the robot's left arm (+y) is on the page's right, both below the robot
    left = screen_points(page, "#arm-left")
    assert statistics.mean(x for x, _ in left) > statistics.mean(x for x, _ in first)
    # the arms move again since the stop test resumed the planner; the view follows them
    assert wait_for(lambda: screen_points(page, "#arm-right") != first, 30.0)
    page.click("#view-side")
    side = screen_points(page, "#arm-right")
    page.locator("#cell").scroll_into_view_if_needed()
    box = page.locator("#cell").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + 100, box["y"] + 100)
    page.mouse.down()
    page.mouse.move(box["x"] + 180, box["y"] + 130, steps=4)
    page.mouse.up()
    assert screen_points(page, "#arm-right") != side  # the drag turned the camera
    page.click("#view-person")


def test_the_controls_pause_inject_unblock_and_start_over(
    page: Any, console: str, bus: Bus
) -> None:
    gestures: list[Gesture] = []
    bus.subscribe(TOPICS.gesture, lambda gesture, key: gestures.append(gesture))
    time.sleep(0.3)
    page.click("#pause")
    assert shown(page, '#control-result:has-text("planner paused")')
    assert wait_for(lambda: "paused" in page.inner_text("#mode"), 5.0)
    page.click("#resume")
    assert shown(page, '#control-result:has-text("planner resumed")')
    page.select_option("#inject-label", "screwing")
    page.click("#inject")
    assert wait_for(lambda: [g.label for g in gestures] == ["screwing"], 5.0)
    assert gestures[0].source == "console"
    assert shown(page, '#timeline li.gesture:has-text("gesture screwing (1.00) from console")')
    page.click("#unblock")  # nothing is blocked: refused, saying so
    assert shown(page, '#control-result:has-text("no agent is blocked")')
    reply = reply_to(
        page, page.url.split("/?")[0].rstrip("/"), '{"control": "unblock", "agent": "x"}'
    )
    assert reply["ok"] is False and "'x' is no robot agent (left_arm" in reply["error"], reply
    run = page.inner_text("#run")
    page.once("dialog", lambda dialog: dialog.accept())
    page.click("#restart")
    assert shown(page, '#control-result:has-text("the task starts over")')
    assert shown(page, '#timeline li.control:has-text("the task starts over")')
    assert wait_for(lambda: page.inner_text("#run") not in (run, "-"), 10.0)  # a new run
    assert wait_for(lambda: page.inner_text("#mode") == "normal", 10.0)


def test_a_failed_step_is_shown_blocked_and_the_operator_clears_it(
    page: Any, bus: Bus, cell: Cell
) -> None:
    sent: list[RobotCommand] = []  # the planner's commands, newest last

    def on_command(command: RobotCommand, key: str) -> None:
        if command.command != "stop":
            sent.append(command)

    bus.subscribe(TOPICS.robot_command, on_command)
    # the task's first step, a long move from where the arms begin: the failures said below
    # come before the controller's own answer, whatever the earlier tests left running
    earlier = {run_of(command) for command in list(sent)}
    start_the_task_afresh(cell, bus)

    def of_the_run() -> list[RobotCommand]:
        return [command for command in list(sent) if run_of(command) not in earlier]

    assert wait_for(of_the_run, 30.0), ("none sent in the new run", earlier, sent)
    # the controller's report that a step failed, as a slipping grasp would give, for the
    # step and then for its retry (the task's one retry per agent): the agent is blocked
    step = of_the_run()[0]

    def same(command: RobotCommand) -> bool:
        fields = ("command", "arm", "pose", "object")
        return all(getattr(command, name) == getattr(step, name) for name in fields)

    publisher = bus.publisher(TOPICS.robot_feedback)
    publisher.put(RobotFeedback(step.id, "failed", "the object slipped", time.monotonic()))

    def retry() -> RobotCommand | None:
        return next((c for c in list(sent) if c.id != step.id and same(c)), None)

    assert wait_for(retry, 30.0), ("no retry of", step, sent)
    again = retry()
    assert again is not None
    publisher.put(RobotFeedback(again.id, "failed", "the object slipped", time.monotonic()))
    # (has-text ignores case: the stuck text's "(blocked: ..." matches too)
    assert shown(page, '#waiting:has-text("Blocked: ")'), (step, page.inner_text("#waiting"))
    # "Blocked: ...; an operator must clear it" while another agent can take the step over,
    # "Stuck: ... (blocked: ...; an operator may clear a block)" when none can
    waiting = page.inner_text("#waiting")
    assert "an operator must clear it" in waiting or "an operator may clear a block" in waiting
    page.click("#unblock")
    assert shown(page, '#control-result:has-text("unblocked ")'), page.inner_text("#control-result")
    assert wait_for(lambda: "blocked" not in page.inner_text("#waiting").lower(), 10.0)
    assert shown(page, '#timeline li.control:has-text("unblocked ")')


def test_a_restarted_planner_is_shown_down_then_up(page: Any, cell: Cell) -> None:
    journal = cell.planner_journal  # type: ignore[attr-defined]
    cell.stop("planner")
    assert shown(page, '#service-planner[data-alive="down"]', 5.0)
    assert shown(page, '#timeline li.service:has-text("down")')
    cell.start("planner", "--journal", str(journal))
    assert shown(page, '#service-planner[data-alive="up"]', 30.0)
    assert wait_for(lambda: page.inner_text("#remaining-cost") not in ("-", ""), 10.0)


def test_other_origins_are_refused(console: str) -> None:
    request = urllib.request.Request(
        console + "/api/session", headers={"Origin": "http://elsewhere.example"}
    )
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=5)
    assert refused.value.code == 403

    def handshake(origin: str | None) -> int:
        """The status of a WebSocket handshake with ``origin``."""
        connection = http.client.HTTPConnection(console.removeprefix("http://"), timeout=5)
        headers = {
            "Upgrade": "websocket",
            "Connection": "Upgrade",
            "Sec-WebSocket-Key": base64.b64encode(b"0123456789abcdef").decode(),
            "Sec-WebSocket-Version": "13",
        } | ({"Origin": origin} if origin else {})
        connection.request("GET", "/ws", headers=headers)
        status = connection.getresponse().status
        connection.close()
        return status

    assert handshake("http://elsewhere.example") == 403
    assert handshake(None) == 403
    assert handshake(console) == 101
