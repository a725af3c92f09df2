"""The checkpoint registry: one directory of `.onnx` files, one active engine.

- `list()` reads each file's hash and metadata without building a session (cached by size/mtime).
- `upload()` streams into a temp file in the same directory, fsyncs, then links it into place
  (`os.link` fails if the name exists, so of two uploads of one name only one wins), so a reader
  sees the whole file or none; any failure removes the temp file.
- `activate()` first tries the candidate in a child process under memory and time limits
  (`server.checkpoint_probe`: no external data, operator allow-list, latency budget), then builds
  and fully validates a new `InferenceEngine` from the same bytes *before* swapping the active
  reference under a lock. Workers read `active` once per batch, so requests in flight finish on the
  old engine; a bad candidate raises `CheckpointError` and the old engine keeps serving.
- The active name and id are persisted in `ACTIVE` (written atomically) and restored by
  `restore()` only while the file still has that id.
- Names must match `NAME_PATTERN` in full (`fullmatch`: a trailing newline is not a name).
"""

from __future__ import annotations

import json
import logging
import os
import re
import tempfile
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol.messages import CheckpointInfo
from server.checkpoint_probe import ProbeConfig, probe_checkpoint
from server.engine import EngineConfig, InferenceEngine, checkpoint_id_of
from server.errors import (
    BadCheckpointName,
    CheckpointError,
    CheckpointExists,
    CheckpointNotFound,
    StorageError,
    UploadTooLarge,
)
from server.metadata import parse_metadata, read_metadata_props

logger = logging.getLogger(__name__)

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,100}\.onnx")  # always `fullmatch`
ACTIVE_FILE = "ACTIVE"
DEFAULT_MAX_UPLOAD_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True)
class ActiveModel:
    """What the workers serve with: the engine and the registry's record of it."""

    name: str
    engine: InferenceEngine

    @property
    def checkpoint_id(self) -> str:
        return self.engine.checkpoint_id


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _unlink_quietly(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:
        logger.exception("could not remove temporary file %s", path.name)


class _SourceFailed(Exception):
    def __init__(self, error: OSError) -> None:
        super().__init__(str(error))
        self.error = error


def write_atomic(
    directory: Path,
    name: str,
    chunks: Iterable[bytes],
    max_bytes: int | None = None,
    *,
    exclusive: bool = False,
) -> int:
    """Write `chunks` to directory/name atomically (temp file, fsync, os.replace); return the size.
    `exclusive`: put it in place with `os.link`, which fails if the name exists, so two writers of
    one new name cannot both succeed (CheckpointExists for the second)."""
    tmp: Path | None = None
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".part")
        tmp = Path(tmp_name)
        size = 0
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; checkpoints are not secrets
        with os.fdopen(fd, "wb") as out:
            source = iter(chunks)
            while True:
                try:
                    chunk = next(source)
                except StopIteration:
                    break
                except OSError as exc:  # the sender's failure, not the directory's
                    raise _SourceFailed(exc) from exc
                size += len(chunk)
                if max_bytes is not None and size > max_bytes:
                    raise UploadTooLarge(f"upload exceeds the limit of {max_bytes} bytes")
                out.write(chunk)
            out.flush()
            os.fsync(out.fileno())
        if exclusive:
            try:
                os.link(tmp, directory / name)
            except FileExistsError:
                raise CheckpointExists(
                    f"a checkpoint named {name!r} exists; upload under a new name"
                ) from None
        else:
            os.replace(tmp, directory / name)
            tmp = None
        _fsync_dir(directory)
        return size
    except OSError as exc:
        raise StorageError.from_os_error(exc, f"cannot write {name}") from exc
    except _SourceFailed as exc:
        raise exc.error from None
    finally:
        if tmp is not None:
            _unlink_quietly(tmp)


class CheckpointRegistry:
    """Checkpoints in `directory` and the one being served."""

    def __init__(
        self,
        directory: str | Path,
        engine_config: EngineConfig | None = None,
        max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
        on_activate: Callable[[ActiveModel], None] | None = None,
        probe_config: ProbeConfig | None = None,
    ) -> None:
        self.directory = Path(directory).resolve()
        self.engine_config = engine_config or EngineConfig()
        self.probe_config = probe_config or ProbeConfig()
        self.max_upload_bytes = max_upload_bytes
        self.on_activate = on_activate
        self._active: ActiveModel | None = None
        self._swap_lock = threading.Lock()  # guards the reference swap
        self._activate_lock = threading.Lock()  # one activation (load + validate) at a time
        self._info_cache: dict[str, tuple[tuple[int, int], str, dict[str, Any]]] = {}
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StorageError.from_os_error(exc, f"cannot create {self.directory}") from exc

    # Names ----------------------------------------------------------------------------------

    def path_of(self, name: str) -> Path:
        """The file for `name`, refusing names that break the rule or leave the directory."""
        if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
            raise BadCheckpointName(
                f"checkpoint names must match {NAME_PATTERN.pattern}. Got {name!r:.120}."
            )
        path = (self.directory / name).resolve()
        if path.parent != self.directory:
            raise BadCheckpointName(f"checkpoint name {name!r} escapes the checkpoint directory")
        return path

    # Reading --------------------------------------------------------------------------------

    @property
    def active(self) -> ActiveModel | None:
        """The model serving now (read once per batch; never None after a successful activate)."""
        return self._active

    def _describe(self, path: Path) -> tuple[str, dict[str, Any]]:
        stat = path.stat()
        key = (stat.st_size, stat.st_mtime_ns)
        cached = self._info_cache.get(path.name)
        if cached and cached[0] == key:
            return cached[1], cached[2]
        data = path.read_bytes()
        try:
            metadata: dict[str, Any] = parse_metadata(read_metadata_props(data)).to_dict()
        except CheckpointError as exc:
            metadata = {"invalid": exc.reason}
        info = (key, checkpoint_id_of(data), metadata)
        self._info_cache[path.name] = info
        return info[1], info[2]

    def info(self, name: str) -> CheckpointInfo:
        path = self.path_of(name)
        if not path.is_file():
            raise CheckpointNotFound(f"no checkpoint named {name!r}")
        try:
            checkpoint_id, metadata = self._describe(path)
            size = path.stat().st_size
        except OSError as exc:
            raise CheckpointNotFound(f"cannot read {name!r}: {exc.strerror or exc}") from exc
        active = self._active
        is_active = (
            active is not None and active.name == name and active.checkpoint_id == checkpoint_id
        )
        return CheckpointInfo(name, checkpoint_id, size, metadata, active=is_active)

    def list(self) -> list[CheckpointInfo]:
        """Every checkpoint in the directory, sorted by name."""
        infos = []
        for path in sorted(self.directory.glob("*.onnx")):
            if NAME_PATTERN.fullmatch(path.name) and path.is_file():
                try:
                    infos.append(self.info(path.name))
                except CheckpointNotFound:
                    continue  # removed while listing
        return infos

    # Writing --------------------------------------------------------------------------------

    def upload(self, name: str, chunks: Iterable[bytes]) -> CheckpointInfo:
        """Store a new checkpoint atomically. It is validated only when activated."""
        path = self.path_of(name)
        if path.exists():
            raise CheckpointExists(f"a checkpoint named {name!r} exists; upload under a new name")
        size = write_atomic(self.directory, name, chunks, self.max_upload_bytes, exclusive=True)
        logger.info("stored checkpoint %s (%d bytes)", name, size)
        return self.info(name)

    def import_file(self, source: str | Path) -> str:
        """Copy a checkpoint from outside the directory in; return its name there. The same name
        is kept unless a different file already has it, then `<stem>-<id>.onnx` is used."""
        source = Path(source).resolve()
        try:
            data = source.read_bytes()
        except OSError as exc:
            raise CheckpointNotFound(f"cannot read {source}: {exc.strerror or exc}") from exc
        name = source.name
        target = self.path_of(name)
        if source == target:
            return name
        if target.exists() and checkpoint_id_of(target.read_bytes()) != checkpoint_id_of(data):
            name = f"{source.stem[:80]}-{checkpoint_id_of(data)[:8]}.onnx"
            target = self.path_of(name)
        if not target.exists():
            write_atomic(self.directory, name, [data])
            logger.info("imported %s as %s", source, name)
        return name

    def activate(
        self, name: str, expect_id: str | None = None, *, must_persist: bool = True
    ) -> CheckpointInfo:
        """Try `name` in a child process, validate it fully, persist it as active, then swap it
        in. With `expect_id`, refuse a file whose id differs. The old one keeps serving if
        anything fails (CheckpointError, CheckpointNotFound, StorageError).

        `must_persist=False` (start-up only) swaps in even when ACTIVE cannot be written: a
        read-only checkpoint directory then still serves, and only changes are refused (503)."""
        path = self.path_of(name)
        with self._activate_lock:
            try:
                data = path.read_bytes()
            except FileNotFoundError:
                raise CheckpointNotFound(f"no checkpoint named {name!r}") from None
            except OSError as exc:
                raise CheckpointNotFound(f"cannot read {name!r}: {exc.strerror or exc}") from exc
            if expect_id is not None and checkpoint_id_of(data) != expect_id:
                raise CheckpointError(
                    f"{name} has id {checkpoint_id_of(data)}; {ACTIVE_FILE} recorded {expect_id}"
                )
            probe_checkpoint(data, self.probe_config)
            engine = InferenceEngine.from_bytes(data, self.engine_config, name=name)
            record = json.dumps({"name": name, "checkpoint_id": engine.checkpoint_id}).encode()
            try:
                write_atomic(self.directory, ACTIVE_FILE, [record])
            except StorageError as exc:
                if must_persist:
                    raise
                logger.warning("serving %s without recording it in %s: %s", name, ACTIVE_FILE, exc)
            model = ActiveModel(name, engine)
            with self._swap_lock:
                old, self._active = self._active, model
            logger.info(
                "active checkpoint is now %s (%s), was %s",
                name,
                engine.checkpoint_id,
                f"{old.name} ({old.checkpoint_id})" if old else "none",
            )
        if self.on_activate is not None:
            self.on_activate(model)
        return self.info(name)

    def persisted(self) -> tuple[str, str | None] | None:
        """The (name, checkpoint id) recorded in ACTIVE, if any and readable."""
        try:
            record = json.loads((self.directory / ACTIVE_FILE).read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            logger.error("ignoring unreadable %s record: %s", ACTIVE_FILE, exc)
            return None
        if not isinstance(record, dict) or not isinstance(record.get("name"), str):
            return None
        checkpoint_id = record.get("checkpoint_id")
        return record["name"], checkpoint_id if isinstance(checkpoint_id, str) else None

    def restore(self, fallback: str | Path | None = None) -> ActiveModel | None:
        """At start-up: activate the persisted checkpoint, else `fallback` (a name in the directory
        or a path to import). A bad persisted record is logged and skipped; a bad fallback raises."""
        persisted = self.persisted()
        if persisted is not None:
            name, checkpoint_id = persisted
            try:
                self.activate(name, expect_id=checkpoint_id, must_persist=False)
                return self._active
            except (CheckpointError, CheckpointNotFound, BadCheckpointName, StorageError) as exc:
                logger.error("persisted checkpoint %r is not usable: %s", name, exc)
        if fallback is None or str(fallback) == "":
            return self._active
        fallback = str(fallback)
        if NAME_PATTERN.fullmatch(fallback) and (self.directory / fallback).is_file():
            name = fallback
        elif Path(fallback).is_file():
            name = self.import_file(fallback)
        else:
            raise CheckpointNotFound(
                f"--checkpoint {fallback!r} is neither a file nor a name in {self.directory}"
            )
        self.activate(name, must_persist=False)
        return self._active
