"""Disk full and read-only checkpoint directory during uploads and activations.

Real file systems where the machine allows it: the checkpoint directory is a small tmpfs mounted
for the test (disk full = ENOSPC), then remounted read-only (EROFS; unlike chmod, root cannot
write through it). A second variant, labelled SIMULATED, always runs: `server.checkpoints.tempfile.mkstemp`
monkeypatched to raise the OSError (the only variant where the machine cannot mount, e.g. CI
not running as root).
Either way: the upload answers 507 (full) or 503 (read-only), leaves no partial file, the active
checkpoint keeps serving inference throughout, and uploads work again once the disk recovers.
"""

from __future__ import annotations

import errno
import shutil
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from protocol import InferenceReply, KeySpace, encode
from robot_client.request_stream import make_request, wait_for_server
from tests.support.queries import query
from tests.support.servers import auth

KEYS = KeySpace()
TMPFS_SLACK = 256 * 1024  # beyond the one checkpoint it holds: room for ACTIVE and little else


def _mount(*args: str) -> bool:
    return subprocess.run(["mount", *args], capture_output=True, timeout=10).returncode == 0


class Disk:
    """The checkpoint directory's file system, made full / read-only / healthy on demand."""

    def __init__(self, directory: Path, real: bool, monkeypatch: pytest.MonkeyPatch) -> None:
        self.directory, self.real, self._mp = directory, real, monkeypatch

    def _fail_writes(self, code: int) -> None:
        import server.checkpoints as checkpoints

        def refuse(*_args: Any, **_kwargs: Any) -> Any:
            raise OSError(code, f"SIMULATED {errno.errorcode[code]}")

        self._mp.setattr(checkpoints.tempfile, "mkstemp", refuse)

    def read_only(self) -> None:
        if self.real:
            assert _mount("-o", "remount,ro", str(self.directory))
        else:
            self._fail_writes(errno.EROFS)

    def healthy(self) -> None:
        if self.real:
            assert _mount("-o", "remount,rw", str(self.directory))
        else:
            self._mp.undo()

    def fill(self) -> None:
        """Real: nothing to do (the tmpfs is nearly full already). Simulated: ENOSPC on write."""
        if not self.real:
            self._fail_writes(errno.ENOSPC)


@pytest.fixture(params=["tmpfs", "simulated"])
def disk(
    request: pytest.FixtureRequest,
    tmp_path: Path,
    tiny_checkpoints: tuple[Path, Path],
    monkeypatch: pytest.MonkeyPatch,
) -> Iterator[Disk]:
    directory = tmp_path / f"small-{uuid.uuid4().hex[:6]}"
    directory.mkdir()
    size = tiny_checkpoints[0].stat().st_size + TMPFS_SLACK
    real = False
    if request.param == "tmpfs":
        real = shutil.which("mount") is not None and _mount(
            "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(directory)
        )
        if not real:
            pytest.skip("cannot mount a tmpfs here (not root?): the SIMULATED variant covers it")
    try:
        shutil.copy(tiny_checkpoints[0], directory / "a.onnx")
        yield Disk(directory, real, monkeypatch)
    finally:
        if real:
            subprocess.run(["umount", "-l", str(directory)], capture_output=True, timeout=10)


def _serving(session: Any) -> bool:
    replies = query(session, KEYS.infer("disk-robot"), encode(make_request("disk-robot")), 5.0)
    return len(replies) == 1 and isinstance(replies[0], InferenceReply)


def test_disk_full_and_read_only_during_upload(
    disk: Disk, server_factory: Any, robot_session: Any, report: Any
) -> None:
    live = server_factory(ckpt_dir=disk.directory, max_upload_mb=4.0)
    wait_for_server(robot_session, KEYS)
    active = live.context.registry.active.checkpoint_id
    payload = b"\x01" * (2 * TMPFS_SLACK)  # more than the tmpfs has left
    statuses: dict[str, int] = {}
    with httpx.Client(base_url=live.http_url, timeout=60) as http:

        def upload(name: str, data: bytes = payload) -> int:
            files = {"file": (name, data)}
            return http.post("/checkpoints", files=files, headers=auth()).status_code

        disk.fill()
        statuses["full_upload"] = upload("big.onnx")
        assert _serving(robot_session)
        if not disk.real:
            disk.healthy()  # end the simulated ENOSPC before simulating EROFS
        disk.read_only()
        statuses["ro_upload"] = upload("small.onnx", b"\x01" * 1024)
        statuses["ro_activate"] = http.post(
            "/checkpoints/a.onnx/activate", headers=auth()
        ).status_code
        statuses["ro_list"] = http.get("/checkpoints").status_code
        assert _serving(robot_session)
        disk.healthy()
        statuses["recovered_upload"] = upload("small.onnx", b"\x01" * 1024)
        names = sorted(p.name for p in disk.directory.iterdir())
    assert statuses == {
        "full_upload": 507,
        "ro_upload": 503,
        "ro_activate": 503,
        "ro_list": 200,
        "recovered_upload": 201,
    }, statuses
    assert not [n for n in names if n.endswith(".part")], f"a partial upload was left: {names}"
    assert "big.onnx" not in names
    assert live.context.registry.active.checkpoint_id == active
    assert _serving(robot_session)
    report.add(f"fault_storage_{'tmpfs' if disk.real else 'SIMULATED'}", **statuses)
