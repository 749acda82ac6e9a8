"""The services of a work cell: one source of truth for ``tandem up`` and ``compose.yaml``."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tandem.service import Service

DEFAULT_TASK = "tasks/screwing.yaml"


@dataclass(frozen=True)
class LaunchOptions:
    """What ``tandem up`` (or compose) was asked for.

    Attributes:
        task: Task file the planner loads (relative to the project root).
        headless: No viewer windows.
        fresh: Start the task over instead of resuming from the journals.
    """

    task: str = DEFAULT_TASK
    headless: bool = True
    fresh: bool = False


@dataclass(frozen=True)
class ServiceSpec:
    """How to start one service.

    Attributes:
        name: Service name, as in ``tandem run <name>`` and its liveliness token.
        summary: One line for listings.
        entry: ``module:Class`` of its :class:`~tandem.service.Service`, imported on use.
        arguments: The options of ``tandem run <name>`` for a launch.
        profile: Compose profile that enables it (``None``: always on).
    """

    name: str
    summary: str
    entry: str
    arguments: Callable[[LaunchOptions], tuple[str, ...]]
    profile: str | None = None

    def command(self, options: LaunchOptions) -> tuple[str, ...]:
        """The ``tandem`` command line (without the program name)."""
        return ("run", self.name, *self.arguments(options))

    def load(self) -> type[Service]:
        """Imports the service class."""
        module, _, attribute = self.entry.partition(":")
        return getattr(importlib.import_module(module), attribute)


def _planner_arguments(options: LaunchOptions) -> tuple[str, ...]:
    return ("--task", options.task, *(("--fresh",) if options.fresh else ()))


SERVICES: tuple[ServiceSpec, ...] = (
    ServiceSpec(
        "planner",
        "AND/OR cooperation planner",
        "tandem.planner.service:PlannerService",
        _planner_arguments,
    ),
)


def service_names() -> tuple[str, ...]:
    """Names of every registered service, in start order."""
    return tuple(spec.name for spec in SERVICES)


def find_service(name: str) -> ServiceSpec:
    """The spec of service ``name``; raises KeyError naming the known ones."""
    for spec in SERVICES:
        if spec.name == name:
            return spec
    raise KeyError(f"unknown service {name!r}; known: {', '.join(service_names())}")
