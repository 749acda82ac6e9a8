"""Tandem run from a folder outside the checkout: the shipped task, scene and models are found
through the package, and a bad or missing file is one line and exit code 2, never a
traceback; ``tandem up`` stops the cell on a service's configuration error."""

from __future__ import annotations

import io
import socket
import subprocess
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest

import tandem.har
import tandem.planner
import tandem.sim
from support.demo import run_demo
from support.router import ROOT, Router, free_port
from tandem.config import BusConfig
from tandem.errors import CONFIGURATION_EXIT
from tandem.har import DEFAULT_MODELS
from tandem.launcher import Supervisor, tandem_command
from tandem.planner import find_task
from tandem.sim.scene import DEFAULT_SCENE


def run_tandem(
    cwd: Path, *arguments: str, env: dict[str, str] | None = None, timeout_s: float = 60
):
    return subprocess.run(
        [*tandem_command(*arguments)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_the_shipped_files_are_package_data(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]
    for package, path in [
        (tandem.planner, find_task("screwing")),
        (tandem.sim, DEFAULT_SCENE),
        (tandem.har, DEFAULT_MODELS),
    ]:
        assert path.is_absolute() and path.is_file(), path
        inside = path.relative_to(Path(package.__file__).parent).as_posix()
        assert any(fnmatch(inside, glob) for glob in package_data[package.__name__]), inside
    assert find_task("mine.yaml") == Path("mine.yaml")  # the user's paths stay relative


def test_graph_check_finds_the_shipped_task(tmp_path: Path) -> None:
    result = run_tandem(tmp_path, "graph", "check", "screwing")
    assert result.returncode == 0, result.stderr
    assert "OK: 'screwing'" in result.stdout


@pytest.mark.parametrize(
    "arguments",
    [
        ("graph", "check", "missing.yaml"),
        ("graph", "plan", "screwing", "--events", "missing.yaml"),
        ("graph", "plan", "screwing", "--events", "bad.yaml"),
        ("graph", "check", "bad.yaml"),
        ("demo", "--task", "missing.yaml"),
        ("demo", "--task", "bad.yaml"),
        ("inject", "imu", "missing.csv"),
        ("har", "evaluate", "missing.npz", "."),
        ("sim", "render", "--out", "x.png", "--scene", "missing.yaml"),
        ("sim", "render", "--out", "x.png", "--scene", "bad.yaml"),
        ("compose", "--file", "no/such/folder/compose.yaml"),
    ],
)
def test_a_bad_or_missing_file_is_one_line_and_exit_code_2(
    tmp_path: Path, arguments: tuple[str, ...]
) -> None:
    (tmp_path / "bad.yaml").write_text("nodes: [unclosed\n")
    result = run_tandem(tmp_path, *arguments)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = (result.stdout + result.stderr).strip().splitlines()
    assert len(lines) == 1, lines
    assert arguments[-1].split("/")[0] in lines[0] or "bad.yaml" in lines[0]


def test_a_service_with_a_missing_file_exits_with_one_error_line(
    router: Router, tmp_path: Path
) -> None:
    result = run_tandem(
        tmp_path, "run", "human", "--task", "missing.yaml", "--sequence", "PickUp", env=router.env
    )
    assert result.returncode == CONFIGURATION_EXIT
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if " ERROR " in line]
    assert len(errors) == 1 and "human: missing.yaml: cannot read the file" in errors[0]


def test_a_configuration_error_stops_the_cell_without_restarts(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    monkeypatch.setenv("TANDEM_CONNECT", endpoint)
    monkeypatch.setenv("TANDEM_LISTEN", endpoint)
    monkeypatch.setenv("TANDEM_PREFIX", "outside")
    output = io.StringIO()
    supervisor = Supervisor(
        tandem_command("router"),
        [("human", tandem_command("run", "human", "--task", "missing.yaml", "--sequence", "x"))],
        BusConfig.from_env(),
        output,
    )
    assert supervisor.run(duration_s=60.0) == CONFIGURATION_EXIT
    log = output.getvalue()
    assert log.count("started human") == 1, log
    assert "restarting in" not in log
    assert supervisor.failure == (
        "human exited with a configuration error: human: missing.yaml: cannot read the file: "
        "[Errno 2] No such file or directory: 'missing.yaml'"
    )
    assert f"launcher | {supervisor.failure}; not restarting it, stopping the cell" in log
    assert supervisor.status().health["human"] == (
        "stopped: configuration error (exit code 2): "
        + supervisor.failure.removeprefix("human exited with a configuration error: ")
    )


def test_a_service_that_cannot_have_its_port_names_it_to_the_launcher(
    tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    monkeypatch.setenv("TANDEM_CONNECT", endpoint)
    monkeypatch.setenv("TANDEM_LISTEN", endpoint)
    monkeypatch.setenv("TANDEM_PREFIX", "outsideport")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        supervisor = Supervisor(
            tandem_command("router"),
            [("console", tandem_command("run", "console", "--port", str(port)))],
            BusConfig.from_env(),
            io.StringIO(),
        )
        assert supervisor.run(duration_s=60.0) == CONFIGURATION_EXIT
    assert supervisor.failure.startswith(
        f"console exited with a configuration error: console: cannot serve on "
        f"http://127.0.0.1:{port}: "
    ), supervisor.failure


@pytest.mark.slow
def test_up_stops_the_cell_on_a_missing_task_file(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = Router(free_port(), "unused").env | {
        "TANDEM_CONNECT": endpoint,
        "TANDEM_LISTEN": endpoint,
        "TANDEM_PREFIX": "outsideup",
        "TANDEM_STATE_DIR": str(tmp_path / "state"),
    }
    result = run_tandem(
        tmp_path,
        "up",
        "--task",
        "missing.yaml",
        "--backend",
        "kinematic",
        "--headless",
        env=env,
        timeout_s=180,
    )
    assert result.returncode == 2, result.stdout[-3000:]
    assert result.stdout.count("started planner") == 1, result.stdout[-3000:]
    assert "tandem up: planner exited with a configuration error: planner: missing.yaml" in (
        result.stderr
    )
    assert "all stopped" in result.stdout


@pytest.mark.slow
def test_the_demo_runs_from_another_folder(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code, summary, log = run_demo(tmp_path, "--backend", "kinematic", cwd=elsewhere)
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["plan_executed"] == ["h8", "h4", "h2", "h1"]
