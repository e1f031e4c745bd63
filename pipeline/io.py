"""Atomic file writes and claims: an interrupted or failed write never leaves a partial file behind."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` when the block succeeds,
    delete it when the block raises (including KeyboardInterrupt)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _numbered(path: Path, k: int) -> Path:
    return path if k == 1 else path.with_name(f"{path.stem}-{k}{path.suffix}")


@contextlib.contextmanager
def claim_new(path: Path | str, *, directory: bool = False) -> Iterator[Path]:
    """Claim `path`, or the first free `name-2`, `name-3`... (keeping the suffix), and yield it.

    The claim is atomic (O_EXCL for a file, mkdir for a folder), so parallel runs never get
    the same name and nothing another run wrote is overwritten. A file claim is an empty
    placeholder for the caller to replace (e.g. through `atomic_path`). If the block raises,
    the claimed file or folder is removed: no half-written artifact stays behind.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = 1
    while True:
        candidate = _numbered(path, k)
        try:
            if directory:
                candidate.mkdir()
            else:
                os.close(os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            break
        except FileExistsError:
            k += 1
    try:
        yield candidate
    except BaseException:
        if directory:
            shutil.rmtree(candidate, ignore_errors=True)
        else:
            candidate.unlink(missing_ok=True)
        raise
