"""Fixtures for trainer tests: a tiny synthetic dataset in sim/'s zarr replay-buffer layout."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.datasets import synthetic_episodes, write_replay_zarr


@pytest.fixture(scope="session")
def synthetic_zarr(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("data") / "synthetic.zarr"
    return write_replay_zarr(path, synthetic_episodes())
