"""Reading the files a user gives (text, JSON) with errors that name them, and atomic file
writes: a killed process never leaves a half-written file behind."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "read_text",
    "read_json",
    "json_text",
    "write_bytes_atomic",
    "write_text_atomic",
    "seal",
    "unseal",
    "DamagedFileError",
    "FolderLockedError",
    "lock_folder",
]

_SEAL = b"elevnav-sha256:"


def read_text(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of a user's file, or a ValueError naming it (missing, unreadable, not
    UTF-8)."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"cannot read {what} {path}: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise ValueError(
            f"{what} {path} is not UTF-8 text (byte {err.start}: {err.reason})"
        ) from None


def read_json(path: str | Path, what: str = "file") -> Any:
    """The JSON in a user's file (`read_text`), or a ValueError naming it (invalid, or nested
    too deeply to read)."""
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{what} {path} is not valid JSON: {err}") from None
    except RecursionError:
        raise ValueError(f"{what} {path} nests its JSON too deeply to read") from None


class DamagedFileError(ValueError):
    """A file's content does not match the hash written with it."""


class FolderLockedError(RuntimeError):
    """Another process holds the folder's lock."""


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write `data` to `path` via a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes the file private; give it the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _finite(value: Any) -> Any:
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def json_text(data: Any, indent: int | None = 2) -> str:
    """`data` as strict JSON text (with a final newline): a number that is not finite (a mean
    over no episodes, say) is written `null`, never the `NaN` JSON does not have."""
    return json.dumps(_finite(data), indent=indent, allow_nan=False) + "\n"


def write_text_atomic(path: Path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def seal(data: bytes) -> bytes:
    """`data` behind a header line holding its SHA-256, for `unseal` to check."""
    return _SEAL + hashlib.sha256(data).hexdigest().encode() + b"\n" + data


def unseal(raw: bytes, name: str | Path) -> bytes:
    """The data of a `seal`ed file, or DamagedFileError naming `name` when it is truncated,
    edited or not sealed at all."""
    head, sep, data = raw.partition(b"\n")
    if not head.startswith(_SEAL) or not sep:
        raise DamagedFileError(
            f"{name} is not an elevnav file with a checksum (empty, truncated or of another kind)"
        )
    if hashlib.sha256(data).hexdigest().encode() != head[len(_SEAL) :]:
        raise DamagedFileError(
            f"{name} is damaged: its content does not match its SHA-256 (truncated or edited)"
        )
    return data


@contextlib.contextmanager
def lock_folder(folder: Path, what: str = "run") -> Iterator[None]:
    """Hold an exclusive lock on `folder` (its file `lock`, holding this process's id) while
    the block runs; FolderLockedError at once if another process holds it. The lock is the
    kernel's (flock): it goes with the process however that ends."""
    path = Path(folder) / "lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = Path(path).read_text().strip() or "?"
            raise FolderLockedError(
                f"{folder} is in use by another {what} (process {other})"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)
