"""Unit tests of the checkpoint registry: atomic uploads, names, activation, persistence."""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.checkpoints import CheckpointRegistry
from server.engine import EngineConfig
from server.errors import (
    BadCheckpointName,
    CheckpointError,
    CheckpointExists,
    CheckpointNotFound,
    StorageError,
    UploadTooLarge,
)
from tests.support.onnx_models import build_checkpoint, default_metadata

FAST = EngineConfig(warmup_runs=0)


def _files(directory: Path) -> set[str]:
    return {p.name for p in directory.iterdir()}


def test_list_describes_every_checkpoint(ckpt_dir: Path) -> None:
    (ckpt_dir / "junk.onnx").write_bytes(b"junk")
    # Hostile metadata that once escaped the validation (OverflowError) and broke every listing.
    hostile = {**default_metadata(), "pd_gains": {"kp": 10**400, "kd": 1.0}}
    build_checkpoint(ckpt_dir / "hostile.onnx", metadata=hostile)
    registry = CheckpointRegistry(ckpt_dir, FAST)
    infos = {i.name: i for i in registry.list()}
    assert set(infos) == {"a.onnx", "b.onnx", "junk.onnx", "hostile.onnx"}
    assert "pd_gains" in infos["hostile.onnx"].metadata["invalid"]
    assert infos["a.onnx"].metadata["history"] == 4
    assert infos["a.onnx"].checkpoint_id != infos["b.onnx"].checkpoint_id
    assert "invalid" in infos["junk.onnx"].metadata
    assert not any(i.active for i in infos.values())


def test_upload_is_atomic_and_refuses_overwrite(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    data = (ckpt_dir / "a.onnx").read_bytes()
    info = registry.upload("c.onnx", [data[:100], data[100:]])
    assert (ckpt_dir / "c.onnx").read_bytes() == data and info.size_bytes == len(data)
    with pytest.raises(CheckpointExists):
        registry.upload("c.onnx", [data])


def test_failed_upload_leaves_nothing(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST, max_upload_bytes=1000)
    before = _files(ckpt_dir)
    with pytest.raises(UploadTooLarge):
        registry.upload("big.onnx", [b"x" * 600, b"x" * 600])

    def broken() -> Iterator[bytes]:
        yield b"x" * 10
        raise ConnectionError("client went away")

    with pytest.raises(ConnectionError):
        registry.upload("half.onnx", broken())
    assert _files(ckpt_dir) == before


@pytest.mark.parametrize(
    ("err", "full"), [(errno.ENOSPC, True), (errno.EROFS, False), (errno.EACCES, False)]
)
def test_storage_errors_are_clear(
    ckpt_dir: Path, monkeypatch: pytest.MonkeyPatch, err: int, full: bool
) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    before = _files(ckpt_dir)

    def fail(*_: object) -> None:
        raise OSError(err, os.strerror(err))

    monkeypatch.setattr("server.checkpoints.os.replace", fail)
    monkeypatch.setattr("server.checkpoints.os.link", fail)  # how uploads place a new name
    with pytest.raises(StorageError) as info:
        registry.upload("c.onnx", [b"data"])
    assert info.value.full is full
    assert _files(ckpt_dir) == before


@pytest.mark.parametrize(
    "name",
    [
        "../a.onnx",
        "/etc/passwd.onnx",
        "sub/a.onnx",
        ".hidden.onnx",
        "a.txt",
        "a.onnx/",
        "",
        "a" * 200 + ".onnx",
        "a\x00.onnx",
    ],
)
def test_bad_names_refused(ckpt_dir: Path, name: str) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    with pytest.raises(BadCheckpointName):
        registry.upload(name, [b"x"])
    with pytest.raises(BadCheckpointName):
        registry.activate(name)


def test_symlink_out_of_the_directory_refused(ckpt_dir: Path, tmp_path: Path) -> None:
    outside = build_checkpoint(tmp_path / "outside.onnx")
    (ckpt_dir / "link.onnx").symlink_to(outside)
    registry = CheckpointRegistry(ckpt_dir, FAST)
    with pytest.raises(BadCheckpointName):
        registry.activate("link.onnx")


def test_bad_candidate_keeps_old_active(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    registry.activate("a.onnx")
    old = registry.active
    (ckpt_dir / "corrupt.onnx").write_bytes((ckpt_dir / "b.onnx").read_bytes()[:-50])
    build_checkpoint(ckpt_dir / "h6.onnx", history=6, graph_history=5)
    for name in ("corrupt.onnx", "h6.onnx"):
        with pytest.raises(CheckpointError):
            registry.activate(name)
        assert registry.active is old
    with pytest.raises(CheckpointNotFound):
        registry.activate("missing.onnx")
    assert registry.persisted() == ("a.onnx", registry.active.checkpoint_id)


def test_active_survives_restart(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    registry.restore("a.onnx")
    registry.activate("b.onnx")
    again = CheckpointRegistry(ckpt_dir, FAST)
    again.restore("a.onnx")  # the persisted choice wins over the start-up default
    assert again.active is not None and again.active.name == "b.onnx"
    assert {i.name for i in again.list() if i.active} == {"b.onnx"}


def test_restore_skips_broken_record_and_imports_path(ckpt_dir: Path, tmp_path: Path) -> None:
    (ckpt_dir / "ACTIVE").write_text("{not json")
    external = build_checkpoint(tmp_path / "ext.onnx", seed=5)
    registry = CheckpointRegistry(ckpt_dir, FAST)
    registry.restore(str(external))
    assert registry.active is not None and registry.active.name == "ext.onnx"
    assert (ckpt_dir / "ext.onnx").read_bytes() == external.read_bytes()
    with pytest.raises(CheckpointNotFound):
        CheckpointRegistry(tmp_path / "empty", FAST).restore("nope.onnx")


def test_import_of_a_different_file_with_a_taken_name(ckpt_dir: Path, tmp_path: Path) -> None:
    other = build_checkpoint(
        tmp_path / "a.onnx", seed=9
    )  # same name as ckpt_dir/a.onnx, new content
    registry = CheckpointRegistry(ckpt_dir, FAST)
    name = registry.import_file(other)
    assert (
        name != "a.onnx"
        and name.startswith("a-")
        and (ckpt_dir / name).read_bytes() == other.read_bytes()
    )
    assert registry.import_file(other) == name  # idempotent
    assert registry.import_file(ckpt_dir / "b.onnx") == "b.onnx"


def test_read_only_directory_still_serves_at_start_up(
    ckpt_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A checkpoint directory the server cannot write (compose's ./checkpoints owned by the host
    user, not the container's uid) must not stop start-up: the start-up checkpoint serves, and
    only changes are refused."""

    def denied(*_: object) -> None:
        raise OSError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr("server.checkpoints.os.replace", denied)
    monkeypatch.setattr("server.checkpoints.os.link", denied)
    registry = CheckpointRegistry(ckpt_dir, FAST)
    registry.restore("a.onnx")
    assert registry.active is not None and registry.active.name == "a.onnx"
    assert registry.persisted() is None
    with pytest.raises(StorageError):
        registry.activate("b.onnx")  # a change that would not survive a restart is refused
    assert registry.active.name == "a.onnx"
    with pytest.raises(StorageError):
        registry.upload("c.onnx", [b"data"])
