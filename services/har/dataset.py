"""Labelled recordings on disk: one folder per gesture, one recording per file (text, MCAP,
ROS 1 bag) or per ROS 2 bag (a folder with ``metadata.yaml``)."""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from tandem.recordings import Recording, RecordingError, read_recording

from .errors import DatasetError

__all__ = ["Example", "held_still", "load_dataset", "wearer_of"]

RECORDING_SUFFIXES = (".txt", ".csv", ".mcap", ".bag")
BAG_METADATA = "metadata.yaml"
TEXT_SUFFIXES = (".txt", ".csv")
_WHARF_VOLUNTEER = re.compile(r"-([mf]\d+)(?:_\d+)?$")


class Example(NamedTuple):
    """One labelled recording.

    Attributes:
        label: Gesture (the folder's name).
        wearer: Who performed it (native ``wearer`` metadata, or the WHARF volunteer code
            of the file name, or ``unknown``).
        path: The file.
        recording: Its samples.
    """

    label: str
    wearer: str
    path: Path
    recording: Recording


def wearer_of(path: Path, recording: Recording) -> str:
    """The wearer of a recording: its ``wearer`` metadata, else the WHARF volunteer code at
    the end of the file name (``...-f1.txt``), else ``unknown``."""
    if recording.metadata.get("wearer"):
        return recording.metadata["wearer"]
    match = _WHARF_VOLUNTEER.search(path.stem)
    return match.group(1) if match else "unknown"


def held_still(recording: Recording, window_s: float) -> Recording:
    """``recording`` if it lasts at least ``window_s`` [s], else padded to that length with
    its first and last sample held still (half the missing length each side, at its rate),
    so that it fills one window of the recogniser."""
    lead_s = max(0.0, window_s - float(recording.stamps[-1] - recording.stamps[0])) / 2.0
    period = 1.0 / recording.rate_hz
    lead = np.arange(1, round(lead_s / period) + 1) * period
    if not len(lead):
        return recording
    stamps = np.concatenate((recording.stamps[0] - lead[::-1], recording.stamps))
    acceleration = recording.acceleration
    return Recording(
        np.concatenate((stamps, recording.stamps[-1] + lead)),
        np.concatenate(
            (
                np.repeat(acceleration[:1], len(lead), axis=0),
                acceleration,
                np.repeat(acceleration[-1:], len(lead), axis=0),
            )
        ),
        dict(recording.metadata),
    )


def load_dataset(
    root: str | Path,
    classes: Sequence[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    topic: str | None = None,
) -> list[Example]:
    """Reads every recording (``*.txt``, ``*.csv``, ``*.mcap``, ``*.bag``, ROS 2 bags'
    folders) of the class folders of ``root``.

    Args:
        root: Folder with one sub-folder per gesture; sub-folders without recordings are
            skipped (unless named in ``classes``).
        classes: The gestures to read (default: every folder holding recordings).
        progress: Called with (files read, files in all) after each file.
        topic: The IMU topic of the MCAP files and bags (needed for those with several).
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    folders = {
        folder.name: recordings
        for folder in sorted(root.iterdir())
        if folder.is_dir() and (recordings := _recordings(folder))
    }
    if classes is None:
        chosen = sorted(folders)
    else:
        chosen = list(classes)
        missing = [name for name in chosen if name not in folders]
        if missing:
            raise DatasetError(
                f"{root}: no recordings for {', '.join(missing)}; "
                f"classes there: {', '.join(sorted(folders)) or 'none'}"
            )
    if not chosen:
        raise DatasetError(f"{root}: no class folder holds recordings")
    files = [(label, path) for label in chosen for path in folders[label]]
    examples = []
    for count, (label, path) in enumerate(files, start=1):
        try:
            recording = read_recording(path, None if path.suffix in TEXT_SUFFIXES else topic)
        except RecordingError as error:
            raise DatasetError(str(error)) from error
        examples.append(Example(label, wearer_of(path, recording), path, recording))
        if progress is not None:
            progress(count, len(files))
    return examples


def _recordings(folder: Path) -> list[Path]:
    return sorted(
        path
        for path in folder.iterdir()
        if (path.is_file() and path.suffix in RECORDING_SUFFIXES)
        or (path.is_dir() and (path / BAG_METADATA).is_file())
    )
