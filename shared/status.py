"""``tandem status``: which services are alive, what they say about themselves, and, for
those absent, why: what the launcher of ``tandem up`` says about them (``launcher/status``)."""

from __future__ import annotations

from typing import Any

from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.launcher import LAUNCHER
from tandem.messages import TOPICS, ServiceStatus
from tandem.services import SERVICES

NO_LAUNCHER = "no launcher answered"
NOT_LAUNCHED = "not one of its services"


def first_status(bus: Bus, service: str, timeout_s: float = 1.0) -> ServiceStatus | None:
    """The first status ``service`` answers on ``bus``, or None when none comes within
    ``timeout_s`` [s]."""
    replies = bus.query(TOPICS.status, timeout_s, service=service)
    return next((reply for _, reply in replies if isinstance(reply, ServiceStatus)), None)


def collect_status(config: BusConfig, timeout_s: float = 1.0) -> dict[str, Any]:
    """``{"services": [{"name", "alive", ...status fields}]}`` for every known or alive one;
    an absent one has ``absent_because``: the launcher's word on it, or why there is none."""
    with Bus("status", config, connect_timeout_s=timeout_s) as bus:
        alive = set(bus.alive(timeout_s)) - {"status"}
        replies: dict[str, dict[str, Any]] = {}
        for key, reply in bus.query(TOPICS.status, timeout_s, service="*"):
            name = bus.relative(key).split("/", 1)[0]
            if isinstance(reply, ServiceStatus):
                replies[name] = reply.to_dict()
            else:
                replies[name] = {"error": str(reply)}
    launcher = replies.get(LAUNCHER, {}).get("health")
    if launcher is not None:
        alive.add(LAUNCHER)  # it has no liveliness token: its answer is its sign of life
    services = []
    launched = set() if launcher is None else set(launcher)
    for name in sorted({spec.name for spec in SERVICES} | launched | alive | replies.keys()):
        entry: dict[str, Any] = {"name": name, "alive": name in alive}
        entry.update(
            {key: value for key, value in replies.get(name, {}).items() if key != "service"}
        )
        if name not in alive:
            entry["absent_because"] = (
                NO_LAUNCHER if launcher is None else f"launcher: {launcher.get(name, NOT_LAUNCHED)}"
            )
        services.append(entry)
    return {"services": services}


def format_status(report: dict[str, Any]) -> str:
    """A table a person reads: one line per service."""
    lines = []
    for entry in report["services"]:
        state = "alive" if entry["alive"] else "absent"
        details = ""
        if "uptime_s" in entry:
            received = sum(entry["received"].values())
            errors = sum(entry["errors"].values())
            details = f"up {entry['uptime_s']:.1f} s, {received} received, {errors} errors"
            if entry["last_error"]:
                details += f" (last: {entry['last_error']})"
        if "absent_because" in entry:
            details = f"({entry['absent_because']})"
        lines.append(f"{entry['name']:<12} {state:<7} {details}".rstrip())
    return "\n".join(lines)
