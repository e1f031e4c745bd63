"""Publishing files and folders so that a reader never sees a partial or mixed output.

Everything a stage writes goes through `publish`: the content is written to a hidden temporary
beside the target (`.<name>.<pid>.<token>.tmp`), flushed to disk, given the umask's mode, and
only then moved into place in one rename:

- `replace` (the default): the target is replaced whole. A folder is swapped with the old one
  in one atomic exchange (Linux `renameat2(RENAME_EXCHANGE)`), so a model folder holds the old
  pair or the new pair, never a mix.
- `exclusive=True`: the first free name of `name`, `name-2`, `name-3`... (suffix kept) is taken,
  atomically and without a placeholder: nothing another run wrote is overwritten and no empty
  file is ever visible.

If the block raises (KeyboardInterrupt and SIGTERM included) the temporary is removed and the
previous output is untouched. Temporaries left by a killed process (its pid no longer alive, or
older than a day) are removed by the next publish into the same folder.

`_commit` is the one place where anything becomes visible: the fault-injection tests make it
fail on its n-th call.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import os
import secrets
import shutil
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import UserError

RENAME_NOREPLACE = 1
RENAME_EXCHANGE = 2
_AT_FDCWD = -100
DISK_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}  # a full, over-quota or read-only disk
STALE_AFTER_S = 24 * 3600  # a temporary of unknown owner this old is abandoned


def _libc_renameat2():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn


_RENAMEAT2 = _libc_renameat2()


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """Rename with `flags`; False when the platform or filesystem cannot (caller falls back)."""
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


def file_mode() -> int:
    """The mode a new file gets under the current umask (0666 minus the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def dir_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def _numbered(path: Path, k: int) -> Path:
    return path if k == 1 else path.with_name(f"{path.stem}-{k}{path.suffix}")


HOST = socket.gethostname().replace(".", "_").replace("-", "_") or "host"


def temp_name(path: Path) -> Path:
    """`.<name>.<host>-<pid>.<token>.tmp` beside `path`: its writer can be told dead or alive."""
    return path.with_name(f".{path.name}.{HOST}-{os.getpid()}.{secrets.token_hex(4)}.tmp")


def _owner(name: str) -> tuple[str, int] | None:
    """(host, pid) of a temporary's name, None if it has no parseable owner."""
    parts = name[1:-4].rsplit(".", 2)
    if len(parts) != 3 or "-" not in parts[1]:
        return None
    host, _, pid = parts[1].rpartition("-")
    return (host, int(pid)) if pid.isdigit() else None


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(folder: Path | str) -> list[Path]:
    """Remove the temporaries of dead writers in `folder`: this host's whose pid is gone, and
    any (another host's on a shared disk, or of unknown owner) older than a day."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        name = entry.name
        if not (name.startswith(".") and name.endswith(".tmp")):
            continue
        owner = _owner(name)
        try:
            age_s = time.time() - entry.lstat().st_mtime
        except FileNotFoundError:
            continue
        dead_here = owner is not None and owner[0] == HOST and owner[1] != os.getpid() and not pid_alive(owner[1])
        if dead_here or age_s > STALE_AFTER_S:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def _fsync(path: Path) -> None:
    if path.is_dir():
        for child in path.rglob("*"):
            if child.is_file():
                _fsync(child)
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _set_modes(path: Path) -> None:
    if path.is_dir():
        os.chmod(path, dir_mode())
        for child in path.rglob("*"):
            os.chmod(child, dir_mode() if child.is_dir() else file_mode())
    else:
        os.chmod(path, file_mode())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _commit(tmp: Path, target: Path, *, exclusive: bool) -> bool:
    """Make `tmp` visible as `target` in one step. exclusive: False if `target` exists
    (nothing changed); else replace it (a folder by atomic exchange). Returns True when done."""
    if exclusive:
        if tmp.is_dir():
            try:
                if _renameat2(tmp, target, RENAME_NOREPLACE):
                    return True
            except FileExistsError:
                return False
            if target.exists():
                return False
            try:
                os.mkdir(target)  # fallback: claim, then rename onto the empty folder (POSIX allows it)
            except FileExistsError:
                return False
            os.rename(tmp, target)
            return True
        try:
            os.link(tmp, target)  # fails if target exists: an atomic, placeholder-free claim
        except FileExistsError:
            return False
        tmp.unlink()
        return True
    if tmp.is_dir() and target.is_dir():
        old = tmp  # after the exchange, tmp's name holds the old folder
        if not _renameat2(tmp, target, RENAME_EXCHANGE):
            old = temp_name(target)
            os.rename(target, old)  # fallback: a short window where target is missing
            try:
                os.rename(tmp, target)
            except BaseException:
                os.rename(old, target)  # put the previous folder back
                raise
        _remove(old)
        return True
    if tmp.is_dir() and target.exists():
        raise IsADirectoryError(f"{target}: exists and is not a folder; cannot replace it with one")
    os.replace(tmp, target)
    return True


@dataclass
class Publication:
    """`tmp` is where the block writes; `path` is where it became visible (after the block)."""

    tmp: Path
    path: Path | None = None


@contextlib.contextmanager
def publish(path: Path | str, *, directory: bool = False, exclusive: bool = False) -> Iterator[Publication]:
    """Write into `out.tmp` (a file path to create, or an existing empty folder); on success it
    becomes `out.path` in one rename. See the module docstring for the two modes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(path.parent)
    tmp = temp_name(path)
    if directory:
        tmp.mkdir()
    out = Publication(tmp)
    try:
        yield out
        if not tmp.exists():
            raise FileNotFoundError(f"{tmp}: nothing was written for {path}")
        _set_modes(tmp)
        _fsync(tmp)
        k = 1
        while not _commit(tmp, _numbered(path, k) if exclusive else path, exclusive=exclusive):
            k += 1
        out.path = _numbered(path, k) if exclusive else path
    except OSError as e:
        _remove(tmp)
        if e.errno in DISK_ERRORS:  # the disk, not the code: one line naming what could not be written
            raise OutputError(f"{path}: not written, {os.strerror(e.errno).lower()}; the previous {path.name} (if any) is kept") from e
        raise
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary file path; it replaces `path` when the block succeeds."""
    with publish(path) as out:
        yield out.tmp


def write_text_atomic(path: Path | str, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def check_writable_dir(folder: Path | str, key: str) -> Path:
    """Create `folder` if needed and prove a file can be published in it (as root, permission
    bits do not tell: a real probe does). Raises OSError naming `key` and the folder."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{key}: {folder} is a file, expected a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = temp_name(folder / ".write-probe")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise OutputError(f"{key}: cannot write in {folder}: {e.strerror or e}") from None
    return folder


def target_parent(key: str, target: Path | str, *, folder: bool) -> Path:
    """The folder a published `target` (a `folder`, or a file) goes in, after refusing, before
    any work, a target that already exists as the other kind (it could never be replaced)."""
    target = Path(target)
    if target.exists() and target.is_dir() != folder:
        found, wanted = ("a file", "a folder") if folder else ("a folder", "a file")
        raise OutputError(f"{key}: {target} is {found}, expected {wanted} (or nothing) there; move it or choose another {key}")
    return target.parent


class OutputError(UserError, RuntimeError):
    """An output location cannot be written; names the config key and the folder."""


class FolderInUse(OutputError):
    """Another live process owns the output folder (`claim`)."""


def claim(folder: Path | str, key: str):
    """Own `folder` for as long as the returned handle is open (close it to release): a second
    live process claiming it is refused, naming the folder and the owner. The lock file sits
    beside the folder (`.<name>.owner`), so the folder's content (a model pair DVC hashes) is
    untouched; the lock dies with its process, so a killed owner never blocks the next run."""
    import fcntl

    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    fh = open(folder.parent / f".{folder.name}.owner", "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        owner = fh.read().strip() or "another process"
        fh.close()
        raise FolderInUse(f"{key}: {folder} is in use by a running {owner}; wait for it to end or choose another folder") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"process {os.getpid()} on {HOST}")
    fh.flush()
    return fh
