"""Fixtures of the sim tests: a compiled-model cache of the session's own."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest


@pytest.fixture(scope="session", autouse=True)
def model_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """An empty cache for this session (as on a fresh machine), seen by spawned processes."""
    path = str(tmp_path_factory.mktemp("tandem-cache"))
    previous = os.environ.get("TANDEM_CACHE_DIR")
    os.environ["TANDEM_CACHE_DIR"] = path
    yield path
    if previous is None:
        del os.environ["TANDEM_CACHE_DIR"]
    else:
        os.environ["TANDEM_CACHE_DIR"] = previous
