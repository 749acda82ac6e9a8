"""The launcher, the status and inject tools, and compose, with real processes."""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from support.bus import ECHO, probe_status, running_service
from support.router import ROOT, Router, free_port, wait_for
from tandem.bus import Bus, BusError
from tandem.cli import task_scene
from tandem.compose import check_compose, compose_document
from tandem.config import BusConfig
from tandem.launcher import LAUNCHER, Supervisor, cell_supervisor, tandem_command
from tandem.messages import TOPICS, ImuBatch
from tandem.planner import find_task
from tandem.recordings import Recording, write_native
from tandem.services import RECORDER, SERVICES, LaunchOptions, find_service
from tandem.status import NO_LAUNCHER, NOT_LAUNCHED, collect_status, format_status

LAUNCH_SCRIPT = """
import sys
from tandem.config import BusConfig
from tandem.launcher import Supervisor, tandem_command
supervisor = Supervisor(
    tandem_command("router"),
    [("echo", (sys.executable, {echo!r}))],
    BusConfig.from_env(),
    restarts={{"echo": (sys.executable, {echo!r}, "--started-as", "restart")}},
)
import signal
signal.signal(signal.SIGINT, lambda *_: supervisor.stop())
signal.signal(signal.SIGTERM, lambda *_: supervisor.stop())
sys.exit(supervisor.run())
"""


def alive_pids(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        alive.append(pid)
    return alive


@pytest.fixture
def launched():
    """A supervisor (router + echo service) in its own process, on a free port."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    prefix = f"launch{os.getpid()}"
    env = dict(os.environ, TANDEM_CONNECT=endpoint, TANDEM_LISTEN=endpoint, TANDEM_PREFIX=prefix)
    script = LAUNCH_SCRIPT.format(echo=ECHO)
    process = subprocess.Popen(
        [sys.executable, "-c", script],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    config = BusConfig(connect=(endpoint,), prefix=prefix)
    assert wait_for(lambda: probe_status(config, "echo") is not None, 20.0), "cell did not come up"
    yield process, config
    if process.poll() is None:
        process.kill()
        process.wait()


def test_crashed_service_is_restarted(launched) -> None:
    process, config = launched
    first = probe_status(config, "echo")
    assert first is not None
    os.kill(first.pid, signal.SIGKILL)
    assert first.health["started_as"] == "first"
    assert wait_for(
        lambda: (status := probe_status(config, "echo")) is not None and status.pid != first.pid,
        10.0,
    ), "echo was not restarted"
    restarted = probe_status(config, "echo")
    assert restarted is not None and restarted.health["started_as"] == "restart"
    process.send_signal(signal.SIGINT)
    output = process.communicate(timeout=10)[0]
    assert "echo exited (signal SIGKILL); restarting in 0.5 s" in output
    assert re.search(r"^echo +\| .* echo ready", output, re.M)  # logs carry the service name


def test_ctrl_c_stops_everything_quickly(launched) -> None:
    process, config = launched
    status = probe_status(config, "echo")
    assert status is not None
    started = time.monotonic()
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=6) == 0
    assert time.monotonic() - started < 5.0
    assert alive_pids([status.pid]) == []
    output = process.communicate()[0]
    assert output.rstrip().endswith("all stopped")


def test_status_reports_alive_services(launched) -> None:
    _, config = launched
    env = dict(os.environ, TANDEM_CONNECT=config.connect[0], TANDEM_PREFIX=config.prefix)
    result = subprocess.run(
        [*tandem_command("status", "--json")], env=env, capture_output=True, text=True, timeout=30
    )
    assert result.returncode == 0, result.stderr
    services = {entry["name"]: entry for entry in json.loads(result.stdout)["services"]}
    assert services["echo"]["alive"] is True
    assert services["echo"]["uptime_s"] > 0
    for spec in SERVICES:  # registered but not started here
        assert services[spec.name]["alive"] is False
        assert services[spec.name]["absent_because"] == f"launcher: {NOT_LAUNCHED}"
    assert services[LAUNCHER]["alive"] is True
    assert services[LAUNCHER]["health"]["echo"].startswith("running, pid ")


def test_status_without_a_launcher_says_so(router: Router) -> None:
    report = collect_status(router.config)
    assert {entry["name"] for entry in report["services"]} == {spec.name for spec in SERVICES}
    assert all(entry["absent_because"] == NO_LAUNCHER for entry in report["services"])
    assert f"planner      absent  ({NO_LAUNCHER})" in format_status(report).splitlines()


def test_status_shows_a_service_the_launcher_restarts() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(connect=(endpoint,), listen=(endpoint,), prefix=f"restarts{os.getpid()}")
    router_env = {"TANDEM_LISTEN": endpoint, "TANDEM_PREFIX": config.prefix}
    output = io.StringIO()
    supervisor = Supervisor(
        tandem_command("router"),
        [("failing", (sys.executable, "-c", "import sys; sys.exit(1)"))],
        config,
        output,
        {"router": router_env},
    )
    thread = threading.Thread(target=supervisor.run, daemon=True)
    thread.start()
    reports: list[dict] = []

    def restarting() -> bool:
        try:
            report = collect_status(config, 0.5)
        except BusError:  # the router is not up yet
            return False
        entry = next((e for e in report["services"] if e["name"] == "failing"), None)
        reports.append(report)
        return entry is not None and entry["absent_because"].startswith(
            "launcher: restarting (exited with code 1, "
        )

    try:
        assert wait_for(restarting, 30.0), output.getvalue()
    finally:
        supervisor.stop()
        thread.join(timeout=15)
    line = next(line for line in format_status(reports[-1]).splitlines() if "failing" in line)
    assert re.fullmatch(
        r"failing +absent +\(launcher: restarting \(exited with code 1, \d+ restarts so far\)\)",
        line,
    )
    assert "failing exited (code 1); restarting in 0.5 s" in output.getvalue()
    assert supervisor.status().health["failing"] == "stopped: the cell was stopped"


def test_inject_gesture_reaches_subscribers(router: Router) -> None:
    with running_service(router, "echo", ECHO):
        assert wait_for(lambda: probe_status(router.config, "echo") is not None, 15.0)
        result = subprocess.run(
            [*tandem_command("inject", "gesture", "screwing", "--confidence", "0.8")],
            env=router.env,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert result.returncode == 0, result.stderr
        assert wait_for(
            lambda: (
                (status := probe_status(router.config, "echo")) is not None
                and status.health["seen"] == 1
            )
        )


def test_inject_gesture_rejects_bad_confidence(router: Router) -> None:
    result = subprocess.run(
        [*tandem_command("inject", "gesture", "pick_up", "--confidence", "nan")],
        env=router.env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "Gesture.confidence: must be a finite number >= 0.0" in result.stdout


def test_inject_imu_streams_a_recording(router: Router, tmp_path: Path) -> None:
    stamps = np.arange(100) / 200.0
    acceleration = np.column_stack([np.sin(stamps), np.cos(stamps), np.full(100, 9.81)])
    path = tmp_path / "trial.csv"
    write_native(path, Recording(stamps, acceleration, {"wearer": "w1"}))
    batches: list[ImuBatch] = []
    with Bus("test", router.config) as bus:
        bus.subscribe(TOPICS.imu, lambda message, key: batches.append(message), wearer="w1")
        result = subprocess.run(
            [*tandem_command("inject", "imu", str(path), "--wearer", "w1")],
            env=router.env,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert result.returncode == 0, result.stderr
        assert wait_for(lambda: sum(len(batch.stamps) for batch in batches) == 100)
    received = np.array([a for batch in batches for a in batch.acceleration])
    np.testing.assert_allclose(received, acceleration, atol=1e-4)
    assert [batch.seq for batch in batches] == list(range(len(batches)))


def test_a_fresh_cell_starts_over_once() -> None:
    supervisor = cell_supervisor(LaunchOptions(fresh=True), BusConfig())
    planner = next(child for child in supervisor.services if child.name == "planner")
    assert "--fresh" in planner.argv
    assert planner.restart_argv is not None and "--fresh" not in planner.restart_argv
    resumed = cell_supervisor(LaunchOptions(), BusConfig())
    assert all(child.restart_argv is None for child in resumed.services)


def test_compose_file_matches_the_registry() -> None:
    path = ROOT / "compose.yaml"
    assert check_compose(path) == []
    document = yaml.safe_load(path.read_text())
    options = LaunchOptions(headless=True)
    for spec in SERVICES:
        service = document["services"][spec.name]
        assert service["command"] == ["tandem", *spec.command(options)]
        assert service["environment"]["TANDEM_CONNECT"] == "tcp/router:7447"
    kinematic = document["services"]["sim-kinematic"]
    assert kinematic["profiles"] == ["kinematic"]
    assert kinematic["command"] == [
        "tandem",
        *find_service("sim").command(LaunchOptions(headless=True, backend="kinematic")),
    ]
    assert document["services"]["router"]["image"].startswith("eclipse/zenoh:1.10.")
    assert "inject" in document["services"]["inject"]["profiles"]


def test_compose_check_reports_drift(tmp_path: Path) -> None:
    document = compose_document()
    document["services"][SERVICES[0].name]["command"] = ["tandem", "run", "something-else"]
    path = tmp_path / "compose.yaml"
    path.write_text(yaml.safe_dump(document))
    assert check_compose(path) == [
        f"service {SERVICES[0].name!r} differs from the registry (run `tandem compose`)"
    ]


def test_up_refuses_a_busy_port(router: Router) -> None:
    result = subprocess.run(
        [*tandem_command("up", "--duration", "1")],
        env=router.env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 1
    assert f"something already listens on {router.endpoint}" in result.stderr


def test_the_task_names_the_scene_the_sim_and_the_recorder_run(tmp_path: Path) -> None:
    shipped = find_task("screwing").read_text()
    task = tmp_path / "task.yaml"
    task.write_text(shipped.replace("\nagents:", "\nscene: workcell\nagents:", 1))
    assert task_scene(str(task)) == "workcell"
    assert task_scene("screwing") == ""  # names none: the sim's default cell
    assert task_scene(str(tmp_path / "missing.yaml")) == ""  # the planner reports it
    options = LaunchOptions(headless=True, backend="kinematic", scene="workcell")
    sim = find_service("sim").command(options)
    assert sim == ("run", "sim", "--backend", "kinematic", "--scene", "workcell", "--headless")
    assert RECORDER.command(options) == ("run", "recorder", "--scene", "workcell")
    assert "--scene" not in find_service("sim").command(LaunchOptions())


def test_the_cell_starts_the_console_with_the_task_and_a_login_when_secure() -> None:
    supervisor = cell_supervisor(LaunchOptions(task="my-task.yaml"), BusConfig())
    console = next(child for child in supervisor.services if child.name == "console")
    assert console.argv[-4:] == ("run", "console", "--task", "my-task.yaml")
    secure = find_service("console").command(LaunchOptions(secure=True, secrets="s"))
    assert secure == ("run", "console", "--task", "screwing", "--login", "s/console-users.txt")
