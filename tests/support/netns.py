"""Two hosts on one machine: Linux network namespaces joined by a veth pair, a Zenoh router
in each (the backend's router connects to the controller's), and a link that can be cut.

Addresses are private to the namespaces (10.77.0.1 and 10.77.0.2 on the veth pair, each
namespace's own loopback for its services). The test process reaches each router through a
Unix socket of its own, which the cut does not touch, so it sees both sides all along.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

CONTROL_ADDRESS = "10.77.0.1"
BACKEND_ADDRESS = "10.77.0.2"
ROUTER_PORT = 7447


class PartitionUnavailable(RuntimeError):
    """Network namespaces cannot be made here (no root, no ``ip``, no netns support)."""


def _ip(*arguments: str) -> None:
    result = subprocess.run(["ip", *arguments], capture_output=True, text=True, timeout=10)
    if result.returncode != 0:
        raise PartitionUnavailable(f"ip {' '.join(arguments)}: {result.stderr.strip()}")


@dataclass
class Partition:
    """The namespaces ``control`` and ``backend`` and the veth pair between them."""

    control: str
    backend: str
    veth: tuple[str, str]
    directory: Path
    logs_dir: Path
    _log_files: list[Path] = field(default_factory=list)

    @classmethod
    def create(cls, name: str, logs_dir: Path) -> Partition:
        """Makes the namespaces and the link; raises :class:`PartitionUnavailable`."""
        if shutil.which("ip") is None:
            raise PartitionUnavailable("no `ip` command")
        suffix = name[-8:]
        partition = cls(
            f"{name}-c",
            f"{name}-b",
            (f"vc{suffix}", f"vb{suffix}"),
            Path(tempfile.mkdtemp(prefix="tnet")),
            logs_dir,
        )
        try:
            _ip("netns", "add", partition.control)
            _ip("netns", "add", partition.backend)
            _ip("link", "add", partition.veth[0], "type", "veth", "peer", "name", partition.veth[1])
            for namespace, veth, address in (
                (partition.control, partition.veth[0], CONTROL_ADDRESS),
                (partition.backend, partition.veth[1], BACKEND_ADDRESS),
            ):
                _ip("link", "set", veth, "netns", namespace)
                _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", veth)
                _ip("-n", namespace, "link", "set", veth, "up")
                _ip("-n", namespace, "link", "set", "lo", "up")
        except PartitionUnavailable:
            partition.destroy()
            raise
        return partition

    @property
    def local_endpoint(self) -> str:
        """The router of a service's own namespace."""
        return f"tcp/127.0.0.1:{ROUTER_PORT}"

    def probe_endpoint(self, namespace: str) -> str:
        """The Unix socket through which the test reaches ``namespace``'s router."""
        return f"unixsock-stream/{self.directory / namespace[-1]}.sock"

    def _router_config(self, namespace: str) -> Path:
        listen = [self.local_endpoint, self.probe_endpoint(namespace)]
        config: dict[str, object] = {
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"link": {"tx": {"lease": 1000, "keep_alive": 4}}},
        }
        if namespace == self.control:
            listen.append(f"tcp/{CONTROL_ADDRESS}:{ROUTER_PORT}")
        else:
            config["connect"] = {
                "endpoints": [f"tcp/{CONTROL_ADDRESS}:{ROUTER_PORT}"],
                "retry": {
                    "period_init_ms": 100,
                    "period_max_ms": 1000,
                    "period_increase_factor": 2,
                },
            }
        config["listen"] = {"endpoints": listen}
        path = self.directory / f"router-{namespace[-1]}.json5"
        path.write_text(json.dumps(config))
        return path

    def start_routers(self, env: dict[str, str]) -> list[subprocess.Popen[str]]:
        """A ``tandem router`` in each namespace (the backend's connects to the control's)."""
        routers = []
        for namespace in (self.control, self.backend):
            router_env = dict(env, ZENOH_CONFIG=str(self._router_config(namespace)))
            routers.append(
                self.spawn(namespace, router_env, sys.executable, "-m", "tandem", "router")
            )
        return routers

    def spawn(self, namespace: str, env: dict[str, str], *argv: str) -> subprocess.Popen[str]:
        """Runs ``argv`` in ``namespace``, its output in a log file of the test."""
        log = self.logs_dir / f"{namespace}-{len(self._log_files)}.log"
        self._log_files.append(log)
        with log.open("w") as output:
            return subprocess.Popen(
                ["ip", "netns", "exec", namespace, *argv],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=output,
                stderr=subprocess.STDOUT,
                text=True,
            )

    def cut(self) -> None:
        """Takes the link down (both ends lose carrier)."""
        _ip("-n", self.control, "link", "set", self.veth[0], "down")

    def mend(self) -> None:
        _ip("-n", self.control, "link", "set", self.veth[0], "up")

    def logs(self) -> str:
        """The end of every process's log, for failure messages."""
        return "\n".join(f"== {p.name}\n{p.read_text()[-2000:]}" for p in self._log_files)

    def destroy(self) -> None:
        """Removes the namespaces (and with them the veth pair) and the socket directory."""
        for namespace in (self.control, self.backend):
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True, timeout=10)
        shutil.rmtree(self.directory, ignore_errors=True)
