"""Wrist accelerometer recordings on disk.

Two text formats are read here (documented in ``docs/har.md``), and the ecosystem's files by
:mod:`tandem.mcaplog.imu` (MCAP files, ROS 2 bags):

- WHARF text: three integer columns in 0..63 per line, sampled at 32 Hz, coded as
  ``a = -14.709 + code / 63 * 29.418`` [m/s^2] (Bruno, Mastrogiovanni, Sgorbissa, RO-MAN 2014).
- Tandem native CSV: optional ``# key: value`` metadata lines, a ``t,ax,ay,az`` header, then one
  sample per line with its time [s] and acceleration [m/s^2], at any (even irregular) rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tandem.errors import TandemError

WHARF_RATE_HZ = 32.0
WHARF_OFFSET = -14.709
WHARF_SCALE = 29.418 / 63.0
NATIVE_HEADER = "t,ax,ay,az"


class RecordingError(TandemError, ValueError):
    """A recording file cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class Recording:
    """A stream of timestamped accelerations.

    Attributes:
        stamps: Sample times [s], strictly increasing, shape (N,).
        acceleration: Accelerations [m/s^2], shape (N, 3).
        metadata: Free-form ``key: value`` pairs (wearer, label, ...).
    """

    stamps: np.ndarray
    acceleration: np.ndarray
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        """Mean sample rate [Hz]."""
        if len(self.stamps) < 2:
            return WHARF_RATE_HZ
        return (len(self.stamps) - 1) / float(self.stamps[-1] - self.stamps[0])


def read_recording(path: str | Path, topic: str | None = None) -> Recording:
    """Reads a recording: an MCAP file or a ROS 2 bag's folder (its IMU ``topic``, needed
    only when it has several; :mod:`tandem.mcaplog.imu`), else a WHARF or native text
    recording, detected from its first data line."""
    from tandem.mcaplog.imu import is_imu_file, read_imu_file  # it builds on Recording

    path = Path(path)
    if is_imu_file(path):
        return read_imu_file(path, topic)
    if topic is not None:
        raise RecordingError(f"{path}: a text recording, without topics (topic {topic!r})")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise RecordingError(f"{path}: cannot read ({error})") from error
    lines = text.splitlines()
    first = next((line.strip() for line in lines if line.strip()), "")
    if first.startswith("#") or first.replace(" ", "") == NATIVE_HEADER:
        return _read_native(path, lines)
    return _read_wharf(path, lines)


def _read_wharf(path: Path, lines: list[str]) -> Recording:
    codes = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 3 or not all(part.isdigit() for part in parts):
            raise RecordingError(f"{path}:{number}: expected three integer codes, got {line!r}")
        values = [int(part) for part in parts]
        if not all(0 <= value <= 63 for value in values):
            raise RecordingError(f"{path}:{number}: codes must be in 0..63, got {line!r}")
        codes.append(values)
    if not codes:
        raise RecordingError(f"{path}: no samples")
    acceleration = WHARF_OFFSET + np.asarray(codes, dtype=float) * WHARF_SCALE
    stamps = np.arange(len(codes), dtype=float) / WHARF_RATE_HZ
    return Recording(stamps, acceleration, {"format": "wharf"})


def _read_native(path: Path, lines: list[str]) -> Recording:
    metadata: dict[str, str] = {"format": "native"}
    rows: list[list[float]] = []
    header_seen = False
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, _, value = stripped[1:].partition(":")
            metadata[key.strip()] = value.strip()
            continue
        if not header_seen:
            if stripped.replace(" ", "") != NATIVE_HEADER:
                raise RecordingError(f"{path}:{number}: expected the header {NATIVE_HEADER!r}")
            header_seen = True
            continue
        parts = stripped.split(",")
        try:
            values = [float(part) for part in parts]
        except ValueError:
            values = []
        if len(values) != 4 or not all(math.isfinite(value) for value in values):
            raise RecordingError(f"{path}:{number}: expected four finite numbers, got {line!r}")
        if rows and values[0] <= rows[-1][0]:
            raise RecordingError(f"{path}:{number}: time {values[0]} does not increase")
        rows.append(values)
    if not rows:
        raise RecordingError(f"{path}: no samples")
    data = np.asarray(rows)
    return Recording(data[:, 0].copy(), data[:, 1:].copy(), metadata)


def write_native(path: str | Path, recording: Recording) -> None:
    """Writes ``recording`` in the native CSV format."""
    lines = [f"# {key}: {value}" for key, value in recording.metadata.items() if key != "format"]
    lines.append(NATIVE_HEADER)
    lines.extend(
        f"{t:.6f},{a[0]:.5f},{a[1]:.5f},{a[2]:.5f}"
        for t, a in zip(recording.stamps, recording.acceleration, strict=True)
    )
    Path(path).write_text("\n".join(lines) + "\n")
