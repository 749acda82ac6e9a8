"""``tandem bench bus``: one-way latency and throughput between two processes via a router.

Plain zenoh-python (raw bytes) and the Tandem bus (typed, validated msgpack) are measured side
by side in one run, alternating, on a router of their own; the report gives medians over the
rounds and the ratio of the two. Besides messages per wall second, it gives the CPU time each
side's process spends per message (all its threads), which other load on the machine
disturbs less. Run as a module, this file is the receiving process.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from tandem.bus import Bus
from tandem.config import BusConfig, free_port
from tandem.messages import TOPICS, BenchProbe

IMPLEMENTATIONS = ("zenoh", "tandem")
LATENCY_MESSAGES = 2000
LATENCY_RATE_HZ = 1000.0
ROUNDS = 5
IDLE_END_S = 1.0
_HEADER = struct.Struct("<QQ")


def _probe(size: int) -> BenchProbe:
    """A probe whose encoded size is ``size`` bytes (or as close as the framing allows)."""
    base = len(BenchProbe(seq=2**40, sent_ns=2**62, filler="").encode())
    return BenchProbe(seq=0, sent_ns=0, filler="x" * max(0, size - base - 1))


class _Sender:
    def __init__(self, implementation: str, config: BusConfig, size: int) -> None:
        self.implementation = implementation
        self.bus = Bus("bench-sender", config)
        if implementation == "zenoh":
            self._raw = self.bus.session.declare_publisher(
                self.bus.key(TOPICS.bench), congestion_control=zenoh.CongestionControl.BLOCK
            )
            self._filler = b"x" * max(0, size - _HEADER.size)
        else:
            self._typed = self.bus.publisher(TOPICS.bench)
            self._template = _probe(size)

    def matched(self) -> bool:
        if self.implementation == "zenoh":
            status = self._raw.matching_status
            return bool(status.matching)  # type: ignore[attr-defined]  # zenoh's stub types it bool
        return self._typed.matched()

    def send(self, seq: int) -> None:
        if self.implementation == "zenoh":
            self._raw.put(_HEADER.pack(seq, time.monotonic_ns()) + self._filler)
        else:
            self._typed.put(
                BenchProbe(seq=seq, sent_ns=time.monotonic_ns(), filler=self._template.filler)
            )

    def close(self) -> None:
        self.bus.close()


def _receive(implementation: str, expected: int) -> dict[str, Any]:
    """Receiving side: collects one-way delays until ``expected`` messages or idleness."""
    delays: list[int] = []
    first_ns = last_ns = 0
    first_cpu = last_cpu = 0.0
    done = threading.Event()

    def record(sent_ns: int) -> None:
        nonlocal first_ns, last_ns, first_cpu, last_cpu
        now = time.monotonic_ns()
        if not delays:
            first_ns, first_cpu = now, time.process_time()
        elif len(delays) == expected - 1:
            last_cpu = time.process_time()
        last_ns = now
        delays.append(now - sent_ns)
        if len(delays) >= expected:
            done.set()

    with Bus("bench-receiver", BusConfig.from_env()) as bus:
        if implementation == "zenoh":
            bus.session.declare_subscriber(
                bus.key(TOPICS.bench),
                lambda sample: record(_HEADER.unpack_from(sample.payload.to_bytes())[1]),
            )
        else:
            bus.subscribe(TOPICS.bench, lambda message, key: record(message.sent_ns))
        print("ready", flush=True)
        count = -1
        while not done.wait(IDLE_END_S) and len(delays) != count:
            count = len(delays)
    delays.sort()
    elapsed_s = (last_ns - first_ns) / 1e9
    return {
        "received": len(delays),
        "latency_ms_median": delays[len(delays) // 2] / 1e6 if delays else None,
        "latency_ms_p99": delays[int(len(delays) * 0.99)] / 1e6 if delays else None,
        "msgs_per_s": (len(delays) - 1) / elapsed_s if elapsed_s > 0 else None,
        "receiver_cpu_us": (last_cpu - first_cpu) / (expected - 1) * 1e6 if last_cpu else None,
    }


@contextmanager
def _router(config: BusConfig) -> Iterator[None]:
    environment = dict(os.environ, TANDEM_LISTEN=config.listen[0], TANDEM_LOG="WARNING")
    router = subprocess.Popen(
        [sys.executable, "-m", "tandem", "router"], env=environment, stdin=subprocess.DEVNULL
    )
    try:
        yield
    finally:
        router.terminate()
        router.wait(timeout=10)


def _measure(implementation: str, config: BusConfig, phase: str, count: int, size: int) -> dict:
    environment = dict(os.environ, TANDEM_CONNECT=config.connect[0], TANDEM_LOG="WARNING")
    receiver = subprocess.Popen(
        [sys.executable, "-m", "tandem.bench.bus", implementation, str(count)],
        env=environment,
        stdout=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    assert receiver.stdout is not None
    if receiver.stdout.readline().strip() != "ready":
        raise RuntimeError("the receiving process did not start")
    sender = _Sender(implementation, config, size)
    try:
        deadline = time.monotonic() + 5.0
        while not sender.matched() and time.monotonic() < deadline:
            time.sleep(0.01)
        period = 1.0 / LATENCY_RATE_HZ
        start, start_cpu = time.monotonic(), time.process_time()
        for seq in range(count):
            if phase == "latency":
                delay = start + seq * period - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            sender.send(seq)
        sending_s, sending_cpu_s = time.monotonic() - start, time.process_time() - start_cpu
        output = receiver.communicate(timeout=60)[0]
    finally:
        sender.close()
    return json.loads(output) | {
        "send_us_per_msg": sending_s / count * 1e6,
        "sender_cpu_us": sending_cpu_s / count * 1e6,
    }


def run_bus_benchmark(count: int = 100_000, size: int = 200, rounds: int = ROUNDS) -> dict:
    """Latency and throughput of plain zenoh-python and of the Tandem bus, side by side."""
    port = free_port()
    config = BusConfig(connect=(f"tcp/127.0.0.1:{port}",), listen=(f"tcp/127.0.0.1:{port}",))
    results: dict[str, dict[str, list[float]]] = {
        name: {
            "latency_ms_median": [],
            "latency_ms_p99": [],
            "msgs_per_s": [],
            "send_us": [],
            "sender_cpu_us": [],
            "receiver_cpu_us": [],
        }
        for name in IMPLEMENTATIONS
    }
    with _router(config):
        for _ in range(rounds):
            for implementation in IMPLEMENTATIONS:
                latency = _measure(implementation, config, "latency", LATENCY_MESSAGES, size)
                throughput = _measure(implementation, config, "throughput", count, size)
                table = results[implementation]
                table["latency_ms_median"].append(latency["latency_ms_median"])
                table["latency_ms_p99"].append(latency["latency_ms_p99"])
                table["msgs_per_s"].append(throughput["msgs_per_s"])
                table["send_us"].append(throughput["send_us_per_msg"])
                table["sender_cpu_us"].append(throughput["sender_cpu_us"])
                if throughput["receiver_cpu_us"] is not None:
                    table["receiver_cpu_us"].append(throughput["receiver_cpu_us"])
    report: dict[str, Any] = {"message_bytes": size, "rounds": rounds, "messages": count}
    for implementation, table in results.items():
        report[implementation] = {
            name: statistics.median(values) if values else None for name, values in table.items()
        }
    report["latency_ratio"] = (
        report["tandem"]["latency_ms_median"] / report["zenoh"]["latency_ms_median"]
    )
    report["throughput_ratio"] = report["zenoh"]["msgs_per_s"] / report["tandem"]["msgs_per_s"]
    for side in ("sender_cpu_us", "receiver_cpu_us"):
        raw, typed = report["zenoh"][side], report["tandem"][side]
        report[f"{side.removesuffix('_us')}_ratio"] = typed / raw if raw and typed else None
    return report


def format_report(report: dict) -> str:
    """The report as a few lines for a person."""
    lines = [f"{report['message_bytes']}-byte messages, median of {report['rounds']} rounds"]
    for implementation in IMPLEMENTATIONS:
        figures = report[implementation]
        lines.append(
            f"{implementation:<7} latency median {figures['latency_ms_median']:.3f} ms, "
            f"p99 {figures['latency_ms_p99']:.3f} ms, {figures['msgs_per_s']:,.0f} msg/s "
            f"(sender {figures['send_us']:.1f} us/msg; CPU per message: "
            f"sender {_figure(figures['sender_cpu_us'])} us, "
            f"receiver {_figure(figures['receiver_cpu_us'])} us)"
        )
    lines.append(
        f"tandem/zenoh: latency x{report['latency_ratio']:.2f}, "
        f"throughput x{report['throughput_ratio']:.2f} slower; CPU per message: sender "
        f"x{_figure(report['sender_cpu_ratio'])}, receiver x{_figure(report['receiver_cpu_ratio'])}"
    )
    return "\n".join(lines)


def _figure(value: float | None) -> str:
    return "?" if value is None else f"{value:.2f}"


def _receiver_main() -> None:
    parser = argparse.ArgumentParser(description="receiving side of tandem bench bus")
    parser.add_argument("implementation", choices=IMPLEMENTATIONS)
    parser.add_argument("count", type=int)
    arguments = parser.parse_args()
    print(json.dumps(_receive(arguments.implementation, arguments.count)), flush=True)


if __name__ == "__main__":
    _receiver_main()
