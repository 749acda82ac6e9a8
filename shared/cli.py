"""The ``tandem`` command line."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from tandem.config import BusConfig
from tandem.errors import CONFIGURATION_EXIT, TandemError
from tandem.services import (
    BACKENDS,
    DEFAULT_SECRETS,
    DEFAULT_TASK,
    LaunchOptions,
    find_service,
    service_names,
)


def _router(arguments: argparse.Namespace) -> int:
    from tandem.router import run_router
    from tandem.service import configure_logging

    configure_logging()
    return run_router(BusConfig.from_env())


def _run(arguments: argparse.Namespace) -> int:
    from tandem.service import run_service

    return run_service(find_service(arguments.service).load(), arguments.options)


def _console(argv: list[str]) -> int:
    """``tandem console``: ``tandem run console``; with ``--secure``, as the console of a
    secure cell: its own credentials from the secrets directory, and the page behind a login
    (``<secrets>/console-users.txt`` unless ``--login`` names another)."""
    from tandem.service import run_service

    secure = argparse.ArgumentParser(add_help=False)
    _add_secure_options(secure, "join a secure cell")
    arguments, options = secure.parse_known_args(argv)
    if arguments.secure:
        from tandem.security import Secrets, secure_cell

        cell = secure_cell(BusConfig.from_env(), Path(arguments.secrets), arguments.mtls)
        os.environ.update(cell.environment("console"))
        if "--login" not in options:
            users = Secrets(Path(arguments.secrets)).console_users
            options = [*options, "--login", str(users)]
    return run_service(find_service("console").load(), options)


def task_scene(task: str) -> str:
    """The ``scene`` a task file names (a shipped task's name or a path), for
    :attr:`~tandem.services.LaunchOptions.scene`; empty when it names none or cannot be read
    (the planner then reports the task file's problem)."""
    from tandem.planner import find_task, load_task

    try:
        return load_task(find_task(task)).scene
    except TandemError:
        return ""


def _up(arguments: argparse.Namespace) -> int:
    from tandem.launcher import LaunchError, up

    options = LaunchOptions(
        task=arguments.task,
        scene=task_scene(arguments.task),
        headless=arguments.headless,
        fresh=arguments.fresh,
        backend=arguments.backend,
        speed=arguments.speed,
        secure=arguments.secure,
        secrets=arguments.secrets,
        mtls=arguments.mtls,
        sim_time=arguments.sim_time,
    )
    try:
        return up(options, BusConfig.from_env(), arguments.duration)
    except LaunchError as error:
        print(f"tandem up: {error}", file=sys.stderr)
        return 1


def _demo(arguments: argparse.Namespace) -> int:
    from tandem.human.demo import DemoError, print_summary, run_demo

    options = LaunchOptions(
        task=arguments.task,
        scene=task_scene(arguments.task),
        headless=arguments.headless,
        fresh=True,
        backend=arguments.backend,
        speed=arguments.speed,
        secure=arguments.secure,
        secrets=arguments.secrets,
        mtls=arguments.mtls,
        sim_time=arguments.sim_time,
        person=True,
    )
    timeline = sys.stderr if arguments.json else sys.stdout
    try:
        summary = run_demo(
            options,
            BusConfig.from_env(),
            arguments.human_sequence,
            arguments.timeout,
            Path(arguments.log),
            timeline,
            Path(arguments.record) if arguments.record else None,
            person=arguments.person,
            seed=arguments.seed,
            fixed_order=arguments.fixed_order,
        )
    except DemoError as error:
        print(f"tandem demo: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print_summary(summary, arguments.json, sys.stdout)
    return 0 if summary["solved"] else 1


def _client_config(arguments: argparse.Namespace, principal: str) -> BusConfig:
    """The bus configuration of a tool, as ``principal`` of a secure cell with ``--secure``."""
    config = BusConfig.from_env()
    if not arguments.secure:
        return config
    from tandem.security import secure_cell

    return secure_cell(config, Path(arguments.secrets), arguments.mtls).config(principal)


def _status(arguments: argparse.Namespace) -> int:
    from tandem.status import collect_status, format_status

    report = collect_status(_client_config(arguments, "observer"), arguments.timeout)
    print(json.dumps(report, indent=2) if arguments.json else format_status(report))
    return 0


def _inject_gesture(arguments: argparse.Namespace) -> int:
    from tandem.inject import inject_gesture

    return inject_gesture(
        _client_config(arguments, "har"), arguments.label, arguments.confidence, arguments.wearer
    )


def _inject_imu(arguments: argparse.Namespace) -> int:
    from tandem.inject import inject_imu

    return inject_imu(
        _client_config(arguments, "human"),
        arguments.file,
        arguments.rate,
        arguments.wearer,
        arguments.topic,
    )


def _record(arguments: argparse.Namespace) -> int:
    from tandem.mcaplog.recorder import format_report, record

    report = record(
        BusConfig.from_env(),
        Path(arguments.file),
        arguments.keys or [],
        arguments.duration,
        not arguments.no_foxglove,
    )
    print(json.dumps(report, indent=2) if arguments.json else format_report(report))
    return 0 if report["lost"] == 0 and report["missed"] == 0 else 1


def _replay(arguments: argparse.Namespace) -> int:
    from tandem.mcaplog.replay import format_replay, replay

    report = replay(
        BusConfig.from_env(),
        Path(arguments.file),
        arguments.keys or [],
        arguments.speed,
        arguments.loop,
    )
    print(json.dumps(report, indent=2) if arguments.json else format_replay(report))
    return 0


def _foxglove(arguments: argparse.Namespace) -> int:
    from tandem.mcaplog.live import serve

    report = serve(
        _client_config(arguments, "foxglove"),
        arguments.host,
        arguments.port,
        arguments.keys or [],
        not arguments.no_foxglove,
    )
    print(json.dumps(report, indent=2))
    return 0


SERVICE_BENCHMARKS = {
    "planner": ("tandem.planner.bench", "load, plan and update times vs graph size"),
    "controller": ("tandem.controller.bench", "step time, convergence, failures vs pink"),
    "safety": ("tandem.controller.bench_safety", "the controller's tasks beside a scripted person"),
    "loop": ("tandem.controller.bench_loop", "the live loop's period while commands arrive"),
    "har": ("tandem.har.bench", "cost per sample and event metrics, held-out persons"),
    "gravity": ("tandem.har.gravity_lag", "lag of the HAR gravity estimate on simulated persons"),
    "sim": ("tandem.sim.bench", "real-time factor of the MuJoCo work cell"),
}
"""``tandem bench NAME``: the module whose ``run_benchmark()`` and ``format_report()`` run it."""


def _bench_service(arguments: argparse.Namespace) -> int:
    module = importlib.import_module(SERVICE_BENCHMARKS[arguments.what][0])
    report = module.run_benchmark()
    print(json.dumps(report, indent=2) if arguments.json else module.format_report(report))
    return 0


def _bench_bus(arguments: argparse.Namespace) -> int:
    from tandem.bench.bus import format_report, run_bus_benchmark

    report = run_bus_benchmark(arguments.count, arguments.size)
    print(json.dumps(report, indent=2) if arguments.json else format_report(report))
    return 0


def _bench_cooperation(arguments: argparse.Namespace) -> int:
    from tandem.har.cli import parse_persons
    from tandem.human.bench import format_report, run_benchmark

    try:
        report = run_benchmark(
            parse_persons(arguments.persons),
            tuple(task for task in arguments.tasks.split(",") if task),
            baseline=not arguments.no_baseline,
            plot=Path(arguments.plot) if arguments.plot else None,
        )
    except TandemError as error:
        print(f"tandem bench cooperation: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(json.dumps(report, indent=2) if arguments.json else format_report(report))
    return 0


def _certs(arguments: argparse.Namespace) -> int:
    from tandem.acl import PRINCIPALS
    from tandem.certs import make_secrets
    from tandem.console.sessions import make_users

    secrets = make_secrets(
        Path(arguments.out), [principal.name for principal in PRINCIPALS], arguments.force
    )
    if arguments.force or not secrets.console_users.exists():
        make_users(secrets.console_users)
    print(f"{secrets.directory}: a CA, the router's certificate, and for each principal")
    print("a certificate and a password:")
    for principal in PRINCIPALS:
        print(f"  {principal.name:<11} {principal.summary}")
    print(f"and the console page's logins, {secrets.console_users.name} (an operator and a viewer)")
    return 0


def _compose(arguments: argparse.Namespace) -> int:
    from tandem.compose import check_compose, write_compose

    if arguments.check:
        problems = check_compose(arguments.file)
        for problem in problems:
            print(f"{arguments.file}: {_one_line(problem)}", file=sys.stderr)
        return 1 if problems else 0
    write_compose(arguments.file, arguments.secure, arguments.secrets)
    return 0


def _add_backend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default="mujoco", help="robot backend")
    parser.add_argument(
        "--speed",
        type=float,
        help="simulation speed relative to real time (default 1; with --sim-time: as fast as"
        " the services allow)",
    )
    parser.add_argument(
        "--sim-time",
        action="store_true",
        help="every service runs on the simulated cell's time (cell/clock), not the wall clock",
    )


def _add_secure_options(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--secure", action="store_true", help=f"{what} (TLS, passwords, access control)"
    )
    parser.add_argument(
        "--secrets", default=DEFAULT_SECRETS, help="certificates and passwords (`tandem certs`)"
    )
    parser.add_argument(
        "--mtls", action="store_true", help="with --secure: principals known by certificate"
    )


SERVICE_COMMANDS = {"graph": "tandem.planner.cli", "har": "tandem.har.cli", "sim": "tandem.sim.cli"}
"""The commands a service's library registers, by name: the module whose ``register`` adds it."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``tandem``: of ``command`` alone when it is one of
    :data:`SERVICE_COMMANDS`, of the spine's commands alone when it is one of them, and of every
    command otherwise (help, a mistyped command). So a service's ``tandem run`` does not import
    HAR's training, and ``tandem graph`` imports only the planner's modules."""
    parser = argparse.ArgumentParser(
        prog="tandem", description="Adaptive human-robot cooperation for assembly."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    if command in SERVICE_COMMANDS:
        importlib.import_module(SERVICE_COMMANDS[command]).register(commands)
        return parser
    _register_spine_commands(commands)
    if command not in commands.choices:  # help, or a mistyped command: all of them
        for module in SERVICE_COMMANDS.values():
            importlib.import_module(module).register(commands)
    return parser


def _register_spine_commands(commands: argparse._SubParsersAction) -> None:
    """The commands of the spine: running, launching, inspecting and benchmarking the cell."""
    router = commands.add_parser("router", help="run a Zenoh router for the cell")
    router.set_defaults(handler=_router)

    run = commands.add_parser("run", help="run one service in the foreground")
    run.add_argument("service", choices=service_names())
    run.add_argument("options", nargs=argparse.REMAINDER, help="the service's own options")
    run.set_defaults(handler=_run)

    # `tandem console ...` is `tandem run console ...` (main), listed here for the help
    commands.add_parser(
        "console", help="the operator console alone (`tandem console --help`; --secure)"
    )

    up = commands.add_parser("up", help="start the router and every service")
    up.add_argument(
        "--task", default=DEFAULT_TASK, help="the planner's task: a shipped name or a file"
    )
    up.add_argument("--headless", action="store_true", help="no viewer windows")
    up.add_argument("--fresh", action="store_true", help="start the task over")
    _add_backend_options(up)
    up.add_argument("--duration", type=float, help="stop after this many seconds")
    _add_secure_options(up, "a secure cell")
    up.set_defaults(handler=_up)

    demo = commands.add_parser("demo", help="the screwing cooperation with a simulated human")
    demo.add_argument(
        "--task", default=DEFAULT_TASK, help="the planner's task: a shipped name or a file"
    )
    demo.add_argument("--headless", action="store_true", help="no viewer windows")
    _add_backend_options(demo)
    demo.add_argument(
        "--human-sequence",
        help="human actions to perform, comma-separated; !Name acts without waiting "
        "(default: the human's part of the optimal plan)",
    )
    demo.add_argument(
        "--person",
        type=int,
        help="the simulated person's id (default: a person held out of HAR's training; "
        "docs/human.md)",
    )
    demo.add_argument("--seed", type=int, default=0, help="seed of the person's variation")
    demo.add_argument(
        "--fixed-order",
        action="store_true",
        help="a baseline: the robot follows the cheapest plan found at the start, whatever "
        "the person does",
    )
    demo.add_argument("--json", action="store_true", help="print the summary as JSON")
    demo.add_argument("--timeout", type=float, default=600.0, help="give up after [s]")
    demo.add_argument("--log", default="var/demo/cell.log", help="where the services log")
    demo.add_argument("--record", help="film the run into this GIF file")
    _add_secure_options(demo, "a secure cell")
    demo.set_defaults(handler=_demo)

    status = commands.add_parser("status", help="which services are alive, and their status")
    status.add_argument("--json", action="store_true")
    status.add_argument("--timeout", type=float, default=1.0, help="query timeout [s]")
    _add_secure_options(status, "join a secure cell as the observer")
    status.set_defaults(handler=_status)

    inject = commands.add_parser("inject", help="test publishers").add_subparsers(
        dest="what", required=True, metavar="WHAT"
    )
    gesture = inject.add_parser("gesture", help="publish one recognised gesture")
    gesture.add_argument("label")
    gesture.add_argument("--confidence", type=float, default=1.0)
    gesture.add_argument("--wearer", default="injector")
    _add_secure_options(gesture, "join a secure cell as har")
    gesture.set_defaults(handler=_inject_gesture)
    imu = inject.add_parser(
        "imu", help="stream an accelerometer recording (text, MCAP, or a ROS 2 bag's folder)"
    )
    imu.add_argument("file")
    imu.add_argument(
        "--topic", help="the IMU topic of an MCAP file or ROS 2 bag (needed if it has several)"
    )
    imu.add_argument("--rate", type=float, help="sample rate [Hz] (default: the file's)")
    imu.add_argument("--wearer", default="injector")
    _add_secure_options(imu, "join a secure cell as the wearable (human)")
    imu.set_defaults(handler=_inject_imu)

    record = commands.add_parser("record", help="record the bus into an MCAP file")
    record.add_argument("file", help="the MCAP file to write (replaced if it exists)")
    record.add_argument(
        "--keys", nargs="+", metavar="PATTERN", help="key expressions to record (default: all)"
    )
    record.add_argument("--duration", type=float, help="stop after this many seconds")
    record.add_argument(
        "--no-foxglove", action="store_true", help="only the bus, without the Foxglove channels"
    )
    record.add_argument("--json", action="store_true", help="print the report as JSON")
    record.set_defaults(handler=_record)

    replay = commands.add_parser("replay", help="publish an MCAP recording again")
    replay.add_argument("file", help="a recording of `tandem record`")
    replay.add_argument(
        "--keys",
        nargs="+",
        metavar="PATTERN",
        help="key expressions to replay (default: all but robot commands, which only a "
        "pattern naming their key replays)",
    )
    replay.add_argument("--speed", type=float, default=1.0, help="times the recorded pace")
    replay.add_argument("--loop", action="store_true", help="start over at the end, until stopped")
    replay.add_argument("--json", action="store_true", help="print the report as JSON")
    replay.set_defaults(handler=_replay)

    live = commands.add_parser(
        "foxglove", help="a live Foxglove WebSocket server with the recording's channels"
    )
    live.add_argument("--host", default="127.0.0.1", help="address to listen on")
    live.add_argument("--port", type=int, default=8765, help="port (0: any free one)")
    live.add_argument(
        "--keys", nargs="+", metavar="PATTERN", help="key expressions to bridge (default: all)"
    )
    live.add_argument(
        "--no-foxglove",
        action="store_true",
        help="only the bus's channels, without foxglove/transforms, scene and log",
    )
    _add_secure_options(live, "join a secure cell as the bridge (principal foxglove)")
    live.set_defaults(handler=_foxglove)

    bench = commands.add_parser("bench", help="benchmarks").add_subparsers(
        dest="what", required=True, metavar="WHAT"
    )
    bench_bus = bench.add_parser("bus", help="latency and throughput through the router")
    bench_bus.add_argument("--json", action="store_true")
    bench_bus.add_argument("--count", type=int, default=100_000, help="throughput messages")
    bench_bus.add_argument("--size", type=int, default=200, help="message size [bytes]")
    bench_bus.set_defaults(handler=_bench_bus)
    cooperation = bench.add_parser(
        "cooperation", help="complete cooperations over held-out persons, against a baseline"
    )
    cooperation.add_argument("--persons", default="1000-1019", help="held-out person ids, A-B")
    cooperation.add_argument("--tasks", default="screwing,table", help="comma-separated")
    cooperation.add_argument(
        "--no-baseline", action="store_true", help="skip the fixed-order baseline's runs"
    )
    cooperation.add_argument("--plot", help="draw the makespans into this PNG")
    cooperation.add_argument("--json", action="store_true")
    cooperation.set_defaults(handler=_bench_cooperation)
    for name, (_, summary) in SERVICE_BENCHMARKS.items():
        service_bench = bench.add_parser(name, help=summary)
        service_bench.add_argument("--json", action="store_true")
        service_bench.set_defaults(handler=_bench_service)

    certs = commands.add_parser(
        "certs", help="make the CA, certificates and passwords of a secure cell"
    )
    certs.add_argument("--out", default=DEFAULT_SECRETS, help="directory to write them to")
    certs.add_argument("--force", action="store_true", help="replace existing secrets")
    certs.set_defaults(handler=_certs)

    compose = commands.add_parser("compose", help="write or check compose.yaml")
    compose.add_argument("--file", default="compose.yaml")
    compose.add_argument("--check", action="store_true", help="compare instead of writing")
    compose.add_argument(
        "--secure",
        action="store_true",
        help="write the override for a secure cell instead (e.g. --file compose.secure.yaml)",
    )
    compose.add_argument(
        "--secrets", default=DEFAULT_SECRETS, help="with --secure: the host's secrets directory"
    )
    compose.set_defaults(handler=_compose)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tandem``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["console"]:
        try:
            return _console(argv[1:])
        except (TandemError, OSError) as error:
            print(f"tandem console: {_one_line(error)}", file=sys.stderr)
            return CONFIGURATION_EXIT
    arguments = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        return arguments.handler(arguments)
    except (TandemError, OSError) as error:  # a bad or missing file, a bad setting
        print(f"tandem {arguments.command}: {_one_line(error)}", file=sys.stderr)
        return CONFIGURATION_EXIT
    except KeyboardInterrupt:
        return 130


def run() -> None:
    """The ``tandem`` command: :func:`main`, then the process ends at once with its code.

    Every command has closed its sessions and joined its threads by then. Ending without the
    interpreter's finalisation keeps a native thread (Zenoh's, MuJoCo's) that still calls into
    Python from aborting the process after a run that succeeded (exit code -6, seen on the
    demo)."""
    code = main()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more to say
            stream.flush()
    os._exit(code)


def _one_line(error: BaseException | str) -> str:
    """An error's message on one line (an OSError with the file it is about)."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        return f"{error.filename}: {error.strerror}"
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return "; ".join(lines) or type(error).__name__
