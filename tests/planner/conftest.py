"""Shared fixtures of the planner tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.planner import Task, find_task, load_task

FIXTURES = Path(__file__).parent / "fixtures"
REPO = Path(__file__).parents[2]
SHARED_DATA = REPO.parent / "shared" / "data" / "andor"


@pytest.fixture(scope="session")
def screwing() -> Task:
    """The shipped screwing task (with its vocabulary)."""
    return load_task(find_task("screwing"))


@pytest.fixture(scope="session")
def fixture_task():
    """Loads a converted task by file stem."""
    cache: dict[str, Task] = {}

    def load(stem: str) -> Task:
        if stem not in cache:
            cache[stem] = load_task(FIXTURES / f"{stem}.yaml")
        return cache[stem]

    return load


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The literature data sets (skips where the shared folder is absent)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"{SHARED_DATA} is not here")
    return SHARED_DATA
