"""``tandem record``: the bus into an MCAP file, until stopped (SIGINT, SIGTERM) or for a
duration.

Zenoh's callbacks only stamp each sample with the wall clock and put it on a queue (they
never block); one thread takes them off and writes them (:class:`~tandem.mcaplog.writer.
LogWriter`), flushing every complete chunk to the operating system. At the end the recorder
reports what it wrote per key, what it lost (received but not written: none, by design) and
what it missed: for each key, the messages its publishers counted between two status queries
(one after subscribing, one before leaving; ``tandem status``) that it did not record.
"""

from __future__ import annotations

import logging
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.mcaplog.channels import KeyFilter, topic_of
from tandem.mcaplog.foxglove import FoxgloveChannels
from tandem.mcaplog.robotscene import robot_scene
from tandem.mcaplog.writer import CHUNK_SIZE, LogWriter
from tandem.messages import TOPICS, ServiceStatus

GRACE_S = 0.3
"""How long the recorder keeps listening after its last status query [s]: what was published
before it is still on its way."""
STATUS_TIMEOUT_S = 1.0
WATCH_S = 0.5
"""How often the recorder checks that its writer still runs [s]."""

log = logging.getLogger("tandem.mcaplog.recorder")

Sample = tuple[int, str, bytes]
"""(log time [ns, Unix epoch], relative key, payload)."""


@dataclass
class Published:
    """The publishers' counters of the keys a query saw, summed over the services."""

    counts: dict[str, int]

    @classmethod
    def query(cls, bus: Bus) -> Published:
        counts: dict[str, int] = {}
        for _, reply in bus.query(TOPICS.status, STATUS_TIMEOUT_S, service="*"):
            if isinstance(reply, ServiceStatus):
                for key, count in reply.published.items():
                    relative = bus.relative(key)
                    counts[relative] = counts.get(relative, 0) + count
        return cls(counts)


def _counted_exactly(key: str) -> bool:
    """Whether a key's published counter counts only its puts: ``planner/state`` also counts
    the planner's answers to queries on the same key, which are no puts."""
    found = topic_of(key)
    if found is None:
        return False
    return not any(topic.kind == "query" and topic.key == found[0].key for topic in TOPICS.all())


class McapRecorder:
    """Records the keys ``patterns`` select (all when empty) into ``path``.

    Args:
        bus: The bus to listen on.
        path: The MCAP file to write.
        patterns: Key expressions relative to the prefix.
        foxglove: Whether to write the Foxglove channels too.
        chunk_size: Uncompressed chunk size [bytes].
    """

    def __init__(
        self,
        bus: Bus,
        path: Path,
        patterns: list[str],
        foxglove: bool = True,
        chunk_size: int = CHUNK_SIZE,
    ) -> None:
        self.bus = bus
        self.filter = KeyFilter(patterns)
        self.writer = LogWriter(path, chunk_size, FoxgloveChannels() if foxglove else None)
        self._received: list[int] = []
        self.max_backlog = 0
        self._queue: queue.SimpleQueue[Sample | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name="mcap-writer", daemon=True)
        self._failure: BaseException | None = None

    def start(self) -> None:
        """Starts the writer thread, then subscribes."""
        self._thread.start()
        patterns = self.filter.patterns or ("**",)
        for index, pattern in enumerate(patterns):
            earlier = KeyFilter(patterns[:index]) if index else None
            self.bus.tap(pattern, self._receiver(index, earlier))

    @property
    def received(self) -> int:
        """Samples the subscriptions received."""
        return sum(self._received)

    def _receiver(self, index: int, earlier: KeyFilter | None) -> Callable[[str, bytes], None]:
        put = self._queue.put
        clock = time.time_ns
        received = self._received
        received.append(0)

        def on_sample(key: str, payload: bytes) -> None:
            if earlier is not None and earlier.selects(key):
                return  # an earlier pattern's subscription has it
            received[index] += 1  # one subscription's callbacks are serial
            put((clock(), key, payload))

        return on_sample

    def _write(self) -> None:
        get = self._queue.get
        try:
            while True:
                sample = get()
                backlog = self._queue.qsize()
                if backlog > self.max_backlog:
                    self.max_backlog = backlog
                if sample is None:
                    return
                self.writer.add(sample[1], sample[2], sample[0])
                if backlog == 0:
                    self.writer.flush()
        except BaseException as error:  # the report says the file is incomplete
            self._failure = error
            log.exception("writing %s failed", self.writer.path)

    def writing(self) -> bool:
        """Whether the writer thread runs (it stops on a failure: a full disk, ...)."""
        return self._thread.is_alive()

    def finish(self, metadata: dict[str, str]) -> None:
        """Writes what is still queued, then the summary and footer (call after the bus is
        closed: nothing comes in any more)."""
        self._queue.put(None)
        self._thread.join()
        if self._failure is not None:
            raise self._failure
        self.writer.close(metadata)


def record(
    config: BusConfig,
    path: Path,
    patterns: list[str],
    duration_s: float | None,
    foxglove: bool = True,
) -> dict[str, Any]:
    """Records until SIGINT or SIGTERM, or for ``duration_s`` [s], with the Foxglove
    channels unless not ``foxglove``; returns the report."""
    KeyFilter(patterns)  # bad patterns are refused before the bus is opened
    if foxglove:
        robot_scene()  # Baxter's meshes (2 s) before the bus opens, not while the cell talks
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    print(f"joining the cell at {', '.join(config.connect)}", file=sys.stderr, flush=True)
    bus = Bus("record", config)
    try:
        recorder = McapRecorder(bus, path, patterns, foxglove)
        recorder.start()
        selected = " ".join(patterns) or "**"
        print(f"recording {selected} into {path}", file=sys.stderr, flush=True)
        started_wall, started_cpu = time.monotonic(), time.process_time()
        before = Published.query(bus)
        deadline = None if duration_s is None else started_wall + duration_s
        while not stop.is_set() and recorder.writing():
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                break
            stop.wait(WATCH_S if left is None else min(WATCH_S, left))
        after = Published.query(bus)
        time.sleep(GRACE_S)
    finally:
        bus.close()
    wall_s, cpu_s = time.monotonic() - started_wall, time.process_time() - started_cpu
    recorder.finish({"prefix": config.prefix, "patterns": " ".join(patterns)})
    return _report(recorder, before, after, wall_s, cpu_s)


def _report(
    recorder: McapRecorder, before: Published, after: Published, wall_s: float, cpu_s: float
) -> dict[str, Any]:
    counts = recorder.writer.counts
    keys: dict[str, dict[str, int | None]] = {}
    for key in sorted(set(counts.written) | set(after.counts)):
        if not recorder.filter.selects(key) or topic_of(key) is None:
            continue
        recorded = counts.written.get(key, 0)
        published = after.counts.get(key, 0) - before.counts.get(key, 0)
        exact = _counted_exactly(key) and key in after.counts
        keys[key] = {
            "recorded": recorded,
            "published_between_queries": published if exact else None,
            "missed": max(0, published - recorded) if exact else None,
        }
    handled = sum(counts.written.values()) + sum(counts.invalid.values())
    handled += sum(counts.unknown.values())
    size = recorder.writer.path.stat().st_size
    return {
        "file": str(recorder.writer.path),
        "wall_s": wall_s,
        "messages": sum(counts.written.values()),
        "bytes": size,
        "bytes_per_minute": size / wall_s * 60.0 if wall_s > 0 else 0.0,
        "cpu_s": cpu_s,
        "cpu_share": cpu_s / wall_s if wall_s > 0 else 0.0,
        "lost": recorder.received - handled,
        "missed": sum(entry["missed"] or 0 for entry in keys.values()),
        "max_backlog": recorder.max_backlog,
        "keys": keys,
        "invalid": counts.invalid,
        "last_invalid": counts.last_invalid,
        "unknown": counts.unknown,
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as a person reads it."""
    lines = [
        f"{report['file']}: {report['messages']} messages in {report['wall_s']:.1f} s, "
        f"{report['bytes'] / 1e6:.2f} MB ({report['bytes_per_minute'] / 1e6:.2f} MB/min), "
        f"CPU {100 * report['cpu_share']:.1f} % of a core",
        f"lost {report['lost']}, missed {report['missed']} (against the publishers' counters), "
        f"largest backlog {report['max_backlog']}",
    ]
    for key, entry in report["keys"].items():
        published = entry["published_between_queries"]
        versus = "" if published is None else f" ({published} published between the queries)"
        lines.append(f"  {key:<28} {entry['recorded']:>8}{versus}")
    for key, count in report["invalid"].items():
        lines.append(f"  {key:<28} {count:>8} invalid, left out")
    if report["last_invalid"]:
        lines.append(f"  last invalid: {report['last_invalid']}")
    return "\n".join(lines)
