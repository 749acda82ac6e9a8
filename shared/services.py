"""The services of a work cell: one source of truth for ``tandem up`` and ``compose.yaml``."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tandem.service import Service

DEFAULT_TASK = "screwing"
"""The task the planner loads unless told otherwise: a shipped task's name, or a file."""
DEFAULT_SECRETS = ".tandem/secrets"
SIM_TIME_STEP_S = 0.01
"""Under ``--sim-time``: the backend's step and the controller's period [s, cell time]."""


@dataclass(frozen=True)
class LaunchOptions:
    """What ``tandem up`` (or compose) was asked for.

    Attributes:
        task: The planner's task: a shipped task's name or a YAML file (relative to the
            current folder).
        headless: No viewer windows.
        fresh: Start the task over instead of resuming from the journals.
        backend: Robot backend the ``sim`` service runs (``mujoco`` or ``kinematic``).
        speed: Simulation speed relative to real time (``None``: real time).
        secure: TLS, a password per service and the router's access control
            (docs/security.md).
        secrets: Directory of the secure cell's certificates and passwords (made on first use).
        mtls: In a secure cell, services are known by their certificates (mutual TLS).
        scene: The sim's work cell: a shipped scene's name or a scene file (empty: the sim's
            default cell); ``tandem up`` and ``tandem demo`` pass the task's ``scene``.
        sim_time: Every service schedules on the simulated cell's time (``cell/clock``),
            which the backend moves in steps of :data:`SIM_TIME_STEP_S`, as fast as the
            slowest service allows or at ``speed``; the controller's period is the same step.
        person: A simulated person joins the cell (``tandem demo``): under ``sim_time`` the
            clock waits for it before it starts.
    """

    task: str = DEFAULT_TASK
    headless: bool = True
    fresh: bool = False
    backend: str = "mujoco"
    speed: float | None = None
    secure: bool = False
    secrets: str = DEFAULT_SECRETS
    mtls: bool = False
    scene: str = ""
    sim_time: bool = False
    person: bool = False


@dataclass(frozen=True)
class ServiceSpec:
    """How to start one service.

    Attributes:
        name: Service name, as in ``tandem run <name>`` and its liveliness token.
        summary: One line for listings.
        entry: ``module:Class`` of its :class:`~tandem.service.Service`, imported on use.
        arguments: The options of ``tandem run <name>`` for a launch.
    """

    name: str
    summary: str
    entry: str
    arguments: Callable[[LaunchOptions], tuple[str, ...]]

    def command(self, options: LaunchOptions) -> tuple[str, ...]:
        """The ``tandem`` command line (without the program name)."""
        clock = ("--sim-time",) if options.sim_time else ()
        return ("run", self.name, *clock, *self.arguments(options))

    def load(self) -> type[Service]:
        """Imports the service class."""
        module, _, attribute = self.entry.partition(":")
        return getattr(importlib.import_module(module), attribute)


def _planner_arguments(options: LaunchOptions) -> tuple[str, ...]:
    return ("--task", options.task, *(("--fresh",) if options.fresh else ()))


def _sim_arguments(options: LaunchOptions) -> tuple[str, ...]:
    speed = () if options.speed is None else ("--speed", f"{options.speed:g}")
    scene = ("--scene", options.scene) if options.scene else ()
    headless = ("--headless",) if options.headless else ()
    clock: tuple[str, ...] = ()
    if options.sim_time:
        awaited = "controller,human" if options.person else "controller"
        clock = ("--step", f"{SIM_TIME_STEP_S:g}", "--await", awaited)
    return ("--backend", options.backend, *scene, *speed, *headless, *clock)


def _controller_arguments(options: LaunchOptions) -> tuple[str, ...]:
    return ("--period", f"{SIM_TIME_STEP_S:g}") if options.sim_time else ()


def _console_arguments(options: LaunchOptions) -> tuple[str, ...]:
    if not options.secure:
        return ("--task", options.task)
    from tandem.security import CONSOLE_USERS_FILE

    return ("--task", options.task, "--login", f"{options.secrets}/{CONSOLE_USERS_FILE}")


BACKENDS = ("mujoco", "kinematic")

SERVICES: tuple[ServiceSpec, ...] = (
    ServiceSpec(
        "sim",
        "Baxter work cell: the robot backend (MuJoCo or kinematic)",
        "tandem.sim.service:SimService",
        _sim_arguments,
    ),
    ServiceSpec(
        "har",
        "gesture recognition from wrist accelerometers (GMM/GMR)",
        "tandem.har.service:HarService",
        lambda options: (),
    ),
    ServiceSpec(
        "controller",
        "task-priority controller of Baxter's two arms",
        "tandem.controller.service:ControllerService",
        _controller_arguments,
    ),
    ServiceSpec(
        "planner",
        "AND/OR cooperation planner",
        "tandem.planner.service:PlannerService",
        _planner_arguments,
    ),
    ServiceSpec(
        "console",
        "operator console: the cell in a browser, http://127.0.0.1:8080/",
        "tandem.console.service:ConsoleService",
        _console_arguments,
    ),
)


HUMAN = ServiceSpec(
    "human",
    "simulated human wearing the wrist IMU (started by `tandem demo`)",
    "tandem.human.service:HumanService",
    lambda options: ("--task", options.task),
)
RECORDER = ServiceSpec(
    "recorder",
    "films a run from the bus into a GIF (started by `tandem demo --record`)",
    "tandem.sim.recorder:RecorderService",
    lambda options: ("--scene", options.scene) if options.scene else (),
)
HELPERS = (HUMAN, RECORDER)
"""Run with ``tandem run`` too, but no part of the cell: ``tandem up`` does not start them."""


def service_names() -> tuple[str, ...]:
    """Names of everything ``tandem run`` can start: the cell's services, then the helpers."""
    return tuple(spec.name for spec in (*SERVICES, *HELPERS))


def find_service(name: str) -> ServiceSpec:
    """The spec of service ``name``; raises KeyError naming the known ones."""
    for spec in (*SERVICES, *HELPERS):
        if spec.name == name:
            return spec
    raise KeyError(f"unknown service {name!r}; known: {', '.join(service_names())}")
