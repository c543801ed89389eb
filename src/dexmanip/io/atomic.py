"""Writing one file atomically: a temporary file in the target's folder, renamed over the target when complete.

:func:`atomic_write` and :func:`atomic_writer` write into a temporary file in the target's folder, ``fsync`` it
and rename it over the target only when everything was written: an interrupted or failed write (an
exception, Ctrl-C, a full disk, a file-size limit) leaves the previous file as it was and no partial file.
They refuse a target that is the same file as one of the run's inputs (also through a symlink, a hard link or
another spelling of the path), anything at the target that is not a regular file (a folder, a symlink, a
device, a FIFO, a socket: with or without ``force``), and an existing file unless the caller passes ``force``
(the user said so) or ``owned`` (the caller knows the file is its own output, as
:class:`~dexmanip.io.outputs.OutputDir` does).

Every refusal or failure is one :class:`~dexmanip.errors.OutputError` line naming the path and the reason.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, Literal

from ..errors import OutputError

__all__ = ["TMP_SUFFIX", "atomic_write", "atomic_writer", "check_target", "os_reason", "same_file"]

StrPath = str | os.PathLike[str]

TMP_SUFFIX = ".dexmanip-tmp"
"""Suffix of the temporary files (``.<name>.<random>.dexmanip-tmp``) that become outputs when complete."""

# errors of the write itself (not of the caller's own reading): one OutputError line naming the file
_WRITE_ERRNOS = frozenset(
    code
    for code in (
        errno.ENOSPC,
        errno.EFBIG,
        getattr(errno, "EDQUOT", None),
        errno.EIO,
        errno.EROFS,
        errno.EACCES,
        errno.EPERM,
    )
    if code is not None
)


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # once, at import: os.umask can only be read by setting it


def os_reason(exc: OSError) -> str:
    """The reason of a failed file operation, in words (for an :class:`~dexmanip.errors.OutputError`)."""
    if exc.errno == errno.ENOENT:
        return "the folder does not exist"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.EROFS:
        return "the file system is read-only"
    if exc.errno == errno.ENOSPC:
        return "no space left on the device; the previous file (if any) is intact"
    if exc.errno == errno.EFBIG:
        return "the file is too large (file system or the process's file-size limit); the previous file is intact"
    if exc.errno == getattr(errno, "EDQUOT", None):
        return "the disk quota is exceeded; the previous file (if any) is intact"
    return exc.strerror or type(exc).__name__


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are one file (also through a symlink or a hard link; where missing, one path)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # one of them is missing: compare where they would be
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symlink (it is not followed)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_target(
    path: StrPath, inputs: Iterable[StrPath], force: bool, owned: bool, *, need_folder: bool = True
) -> Path:
    """Raise :class:`~dexmanip.errors.OutputError` unless ``path`` may be written (see :func:`atomic_write`).

    Only a regular file is ever replaced, whatever ``force`` and ``owned`` say.
    """
    target = Path(path)
    for inp in inputs:
        if same_file(target, Path(inp)):
            raise OutputError(target, f"it is an input of this run ({os.fspath(inp)}); choose another output")
    try:
        mode: int | None = os.lstat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise OutputError(target, os_reason(exc)) from None
    if mode is not None and stat.S_ISDIR(mode):
        raise OutputError(target, "it is a folder; give a file name")
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputError(
            target, f"it is {_kind(mode)}; dexmanip replaces only regular files: remove it or choose another name"
        )
    if mode is not None and not (force or owned):
        raise OutputError(target, "the file exists; pass --force (force=True) to overwrite it, or choose another name")
    if need_folder and not target.parent.is_dir():
        raise OutputError(target, f"the folder {os.fspath(target.parent)} does not exist")
    return target


def _final_mode(target: Path) -> int:
    try:
        return target.stat().st_mode & 0o777  # a replaced file keeps its permissions (not setuid/setgid)
    except OSError:
        return 0o666 & ~_UMASK


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system can sync a folder; the data is synced already
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_writer(
    path: StrPath,
    *,
    inputs: Iterable[StrPath] = (),
    force: bool = False,
    owned: bool = False,
    mode: Literal["wb", "w"] = "wb",
) -> Iterator[IO[Any]]:
    """Stream into ``path`` atomically: a temporary file in the same folder, renamed over ``path`` on success.

    Parameters
    ----------
    path
        The file to write. Only a regular file (or nothing) may be there: a symlink, a folder, a device, a
        FIFO or a socket at ``path`` is refused, with or without ``force``.
    inputs
        Files this run reads; writing over any of them is refused, even with ``force``.
    force
        Overwrite an existing regular file (the user asked for it).
    owned
        Overwrite an existing regular file because it is the caller's own earlier output
        (:class:`~dexmanip.io.outputs.OutputDir` decides this from its manifest).
    mode
        ``"wb"`` (bytes) or ``"w"`` (UTF-8 text, no newline translation, as :mod:`csv` wants).

    Yields
    ------
    IO
        The open temporary file. It may be closed in the block, or handed to a writer that leaves it open
        (``pyarrow.parquet.ParquetWriter(f, schema)``); close such a writer inside the block, best as a nested
        ``with``, so that an exception does not leave it to close later into a file that is gone.

    Raises
    ------
    OutputError
        Before anything is written, if ``path`` is an input, not a regular file, an existing file without
        ``force`` or ``owned``, or in a missing folder; if the temporary file cannot be created, synced or
        renamed (no permission, read-only or full file system); and if a write inside the block fails for lack
        of room (``ENOSPC``, ``EFBIG`` past a file-size limit, ``EDQUOT``), an I/O error or a permission: the
        temporary file is removed and ``path`` is untouched. Any other exception raised inside the block
        (including ``KeyboardInterrupt``) also removes the temporary file, leaves ``path`` untouched, and
        propagates as it is.

    Examples
    --------
    >>> import pyarrow as pa, pyarrow.parquet as pq                      # doctest: +SKIP
    >>> with atomic_writer("out/table.parquet") as f, pq.ParquetWriter(f, schema) as writer:  # doctest: +SKIP
    ...     for batch in batches:
    ...         writer.write_batch(batch)
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
    target = check_target(path, inputs, force, owned)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:60]}.", suffix=TMP_SUFFIX)
    except OSError as exc:
        raise OutputError(target, os_reason(exc)) from None
    tmp = Path(tmp_name)
    committed = False
    try:
        file: IO[Any] = os.fdopen(fd, "wb") if mode == "wb" else os.fdopen(fd, "w", encoding="utf-8", newline="")
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    try:
        try:
            yield file
        except OSError as exc:
            if exc.errno not in _WRITE_ERRNOS:
                raise
            raise OutputError(target, os_reason(exc)) from None
        try:
            if file.closed:  # closed in the block: reopen to sync what it wrote
                sync_fd = os.open(tmp, os.O_RDONLY)
                try:
                    os.fsync(sync_fd)
                finally:
                    os.close(sync_fd)
            else:
                file.flush()
                os.fsync(file.fileno())
                file.close()
            os.chmod(tmp, _final_mode(target))
            check_target(target, inputs, force, owned)  # nothing but a regular file was put there meanwhile
            os.replace(tmp, target)
        except OSError as exc:
            raise OutputError(target, os_reason(exc)) from None
        committed = True
        _fsync_dir(target.parent)
    finally:
        if not committed:
            with contextlib.suppress(OSError):
                file.close()
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)


def atomic_write(
    path: StrPath,
    data: bytes | str,
    *,
    inputs: Iterable[StrPath] = (),
    force: bool = False,
    owned: bool = False,
) -> Path:
    """Write ``data`` (bytes, or str as UTF-8) to ``path`` atomically; see :func:`atomic_writer`.

    Parameters
    ----------
    path
        The file to write.
    data
        The whole content.
    inputs
        Files this run reads; writing over any of them is refused, even with ``force``.
    force
        Overwrite an existing regular file (the user asked for it).
    owned
        Overwrite an existing regular file that is the caller's own earlier output.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputError
        As :func:`atomic_writer`, and if writing fails (e.g. the disk is full); the previous file is intact.
    """
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    target = Path(path)
    with atomic_writer(target, inputs=inputs, force=force, owned=owned, mode="wb") as file:
        try:
            file.write(payload)
        except OSError as exc:
            raise OutputError(target, os_reason(exc)) from None
    return target
