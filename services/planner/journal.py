"""The planner's journal: every accepted event, on disk before it takes effect.

A journal is a JSON-lines file. Its first line is a header naming the task and the SHA-256 of
the task file it was written for; every further line is one record with a running ``seq``.
Records are appended, flushed and fsynced before the planner applies them, so a restarted
planner that replays the journal is exactly where the previous one was. A journal for another
task, or one with a malformed record, is an error naming the file and line; only a final line
cut short by a crash while it was being written (so never applied) is discarded, with a warning.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

FORMAT = "tandem-planner-journal"
VERSION = 1
RecordKind = Literal["gesture", "dispatch", "feedback", "cancel"]
KINDS: frozenset[str] = frozenset(("gesture", "dispatch", "feedback", "cancel"))

log = logging.getLogger("tandem.planner.journal")


class JournalError(ValueError):
    """A journal cannot be used; the message names the file and line."""


@dataclass(frozen=True)
class Record:
    """One journaled event.

    Attributes:
        seq: Position in the journal, from 1.
        kind: ``gesture`` (a human action recognised), ``dispatch`` (a robot command sent),
            ``feedback`` (a robot command finished) or ``cancel`` (a robot command withdrawn).
        data: The event's fields (see :class:`~tandem.planner.service.PlannerService`).
    """

    seq: int
    kind: RecordKind
    data: dict[str, Any]


def task_digest(path: Path) -> str:
    """SHA-256 of a task file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Journal:
    """An open journal: the records read at start, and an append handle.

    Use :meth:`open`, which checks the header (or writes a new one).
    """

    def __init__(self, path: Path, records: list[Record], handle: Any) -> None:
        self.path = path
        self.records = records
        self._handle = handle
        self.next_seq = (records[-1].seq if records else 0) + 1

    @classmethod
    def open(cls, path: Path, task: str, digest: str, fresh: bool = False) -> Journal:
        """Opens the journal at ``path`` for ``task``, creating it if needed.

        Args:
            path: Journal file.
            task: Task name, recorded in the header.
            digest: SHA-256 of the task file, recorded in the header.
            fresh: Set the existing journal aside (renamed with a ``.old`` suffix) and
                start over.

        Raises:
            JournalError: The journal is malformed or belongs to another task.
        """
        path.parent.mkdir(parents=True, exist_ok=True)
        if fresh and path.exists():
            path.replace(path.with_name(path.name + ".old"))
        header = {"format": FORMAT, "version": VERSION, "task": task, "task_sha256": digest}
        if not path.exists() or path.stat().st_size == 0:
            handle = path.open("a", encoding="utf-8")
            _write_line(handle, header)
            return cls(path, [], handle)
        records = list(_read(path, header))
        return cls(path, records, path.open("a", encoding="utf-8"))

    def append(self, kind: RecordKind, data: dict[str, Any]) -> Record:
        """Writes one record durably (flush and fsync) and returns it."""
        record = Record(self.next_seq, kind, data)
        _write_line(self._handle, {"seq": record.seq, "kind": kind, **data})
        self.records.append(record)
        self.next_seq += 1
        return record

    def close(self) -> None:
        self._handle.close()


def _write_line(handle: Any, data: dict[str, Any]) -> None:
    handle.write(json.dumps(data, separators=(",", ":"), allow_nan=False) + "\n")
    handle.flush()
    os.fsync(handle.fileno())


def _read(path: Path, expected: dict[str, Any]) -> Iterator[Record]:
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    elif lines:
        log.warning(
            "%s:%d: discarding a record cut short while it was written (it never took effect)",
            path,
            len(lines),
        )
        lines.pop()
        with path.open("r+b") as handle:
            handle.truncate(raw.rfind(b"\n") + 1)
    if not lines:
        raise JournalError(f"{path}:1: empty journal without a header")
    header = _parse(path, 1, lines[0])
    for key in ("format", "version"):
        if header.get(key) != expected[key]:
            raise JournalError(
                f"{path}:1: not a Tandem planner journal of version {VERSION} "
                f"({key} is {header.get(key)!r})"
            )
    for key in ("task", "task_sha256"):
        if header.get(key) != expected[key]:
            raise JournalError(
                f"{path}:1: written for task {header.get('task')!r} "
                f"(sha256 {str(header.get('task_sha256'))[:12]}), not for "
                f"{expected['task']!r} (sha256 {expected['task_sha256'][:12]}); "
                "start over with --fresh or point --journal elsewhere"
            )
    previous = 0
    for number, line in enumerate(lines[1:], start=2):
        data = _parse(path, number, line)
        seq = data.pop("seq", None)
        kind = data.pop("kind", None)
        if type(seq) is not int or seq != previous + 1:
            raise JournalError(f"{path}:{number}: seq {seq!r} does not follow {previous}")
        if kind not in KINDS:
            raise JournalError(f"{path}:{number}: unknown record kind {kind!r}")
        previous = seq
        yield Record(seq, kind, data)


def _parse(path: Path, number: int, line: bytes) -> dict[str, Any]:
    try:
        data = json.loads(line)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise JournalError(f"{path}:{number}: not JSON ({error})") from None
    if not isinstance(data, dict):
        raise JournalError(f"{path}:{number}: expected an object, got {type(data).__name__}")
    return data
