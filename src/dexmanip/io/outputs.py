"""Writing outputs: atomically, never over an input, never over a user's file, one run per folder.

- :func:`atomic_write` and :func:`atomic_writer` (from :mod:`dexmanip.io.atomic`) write one file through a
  temporary file renamed over the target when complete, and replace only a regular file.
- :func:`safe_name` turns user data (a grasp or sweep name) into one file-name component.
- :class:`OutputDir` claims a folder for one run: an exclusive lock, a manifest of the files the run wrote
  (``.dexmanip-manifest.json``, see :mod:`dexmanip.io.manifest`: the digest of each file, recorded after it is
  written, with ``complete: true`` only after a clean finish), protection of files it did not write, and
  removal of the previous run's files that this run did not write again. Nothing is written or removed
  through a symlink that leads out of the folder.

Every refusal or failure is one :class:`~dexmanip.errors.OutputError` line naming the path and the reason.
The lock uses ``fcntl.flock`` (POSIX); where ``fcntl`` is missing the folder is not locked.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import unicodedata
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal

from ..errors import OutputError
from .atomic import TMP_SUFFIX, atomic_write, atomic_writer, check_target, os_reason, same_file
from .manifest import (
    MANIFEST_NAME,
    Manifest,
    Record,
    check_relative,
    contained,
    file_record,
    is_complete,
    manifest_text,
    read_manifest,
)

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "LOCK_NAME",
    "MANIFEST_NAME",
    "SAFE_NAME_MAX_BYTES",
    "Manifest",
    "OutputDir",
    "atomic_write",
    "atomic_writer",
    "is_complete",
    "read_manifest",
    "safe_name",
]

StrPath = str | os.PathLike[str]

LOCK_NAME = ".dexmanip.lock"
"""Lock file of a claimed output folder (it stays; the lock is the ``flock`` on it, released on exit)."""
SAFE_NAME_MAX_BYTES = 96
"""Longest :func:`safe_name` result, in UTF-8 bytes (room for suffixes within the usual 255-byte limit)."""


# ---------------------------------------------------------------------- names
_WINDOWS_RESERVED = frozenset(
    ["CON", "PRN", "AUX", "NUL"] + [f"COM{i}" for i in range(1, 10)] + [f"LPT{i}" for i in range(1, 10)]
)


def safe_name(text: str, *, fallback: str = "unnamed", max_bytes: int = SAFE_NAME_MAX_BYTES) -> str:
    r"""A file-name component made from user data (a grasp or sweep name), the same for the same input.

    The rules, in order: Unicode NFKC normalisation; every character that is not a letter, a digit, ``-``,
    ``_`` or ``.`` becomes ``_`` (path separators, spaces, control characters, ...); runs of ``.`` become one
    ``.`` (so no ``..``) and runs of ``_`` one ``_``; ``.``, ``_`` and ``-`` are stripped from both ends (no
    hidden files, no option-like names); Windows device names (``CON``, ``NUL``, ...) get a leading ``_``; a
    result longer than ``max_bytes`` UTF-8 bytes is cut and ends in ``-`` and 8 hex digits of the SHA-256 of
    ``text`` (so that long names stay distinct); an empty result is ``fallback``.

    Distinct inputs can give the same name (``"a/b"`` and ``"a b"`` both give ``"a_b"``); a caller that needs
    distinct files checks for that.

    Parameters
    ----------
    text
        The user's name.
    fallback
        The result when nothing usable is left (it is not itself checked).
    max_bytes
        Longest result in UTF-8 bytes (at least 16).

    Returns
    -------
    str
        A non-empty name without path separators, ``..``, a leading dot or control characters.

    Examples
    --------
    >>> safe_name("../../x"), safe_name("/abs/path"), safe_name(".hidden"), safe_name("\x00")
    ('x', 'abs_path', 'hidden', 'unnamed')
    """
    if max_bytes < 16:
        raise ValueError(f"max_bytes must be at least 16, got {max_bytes}")
    name = unicodedata.normalize("NFKC", str(text))
    name = "".join(c if (c.isalnum() and c.isprintable()) or c in "-_." else "_" for c in name)
    name = re.sub(r"\.{2,}", ".", name)
    name = re.sub(r"_{2,}", "_", name)
    name = name.strip("._-")
    if not name:
        return fallback
    if name.split(".")[0].upper() in _WINDOWS_RESERVED:
        name = "_" + name
    if len(name.encode("utf-8")) > max_bytes:
        digest = hashlib.sha256(str(text).encode("utf-8", "surrogatepass")).hexdigest()[:8]
        head = name.encode("utf-8")[: max_bytes - 9].decode("utf-8", "ignore").rstrip("._-")
        name = f"{head}-{digest}"
    return name


# ---------------------------------------------------------------------- one run's folder
class OutputDir:
    """An output folder claimed by one run: locked, its files recorded, other files protected.

    Use as a context manager::

        with OutputDir("out/sweep1", inputs=[sweep_file]) as out:
            out.write("summary.yaml", text)
            with out.writer("candidates.parquet") as f:
                ...  # stream into f
            path = out.path(safe_name(grasp_name) + "_top01.yaml")

    On entry the folder is created (with parents) if needed, locked (a second run gets an
    :class:`~dexmanip.errors.OutputError`), the previous run's manifest is read, leftover temporary files of
    an interrupted write are removed, and a new manifest with ``complete: false`` is written. Every file is
    written atomically and recorded in the manifest (its size and SHA-256) *after* it is written, so that a
    record always describes what dexmanip wrote.

    A file that already exists may be overwritten only if it is a regular file and this run wrote it, or the
    previous run's manifest records it and its content is unchanged since (same size and SHA-256), or
    ``force`` is true; any other file is the user's, and so is a name the manifest lists without a valid
    record (``null``). A symlink, device, FIFO or folder is never replaced, even with ``force``, and nothing is
    written or removed through a symlinked subfolder that leads out of the folder. On a clean exit the
    previous run's files that this run did not write again are removed (unless they were changed since, are
    inputs of this run or lie outside the folder: those are kept and left out of the manifest, i.e. become the
    user's), and the manifest says ``complete: true``. If the block raises, the manifest says
    ``complete: false`` and lists what was written so far and the previous files still there.

    Parameters
    ----------
    path
        The folder.
    inputs
        Files this run reads; none of them is ever written over or removed.
    force
        Overwrite regular files in the folder that dexmanip did not write (the user asked for it), and
        replace another run's results.
    run
        What this run is (``"sweep NAME"``, ``"study NAME"``): a folder holding the results of another
        run is refused without ``force`` (a rerun of the same replaces its own files).
    """

    def __init__(self, path: StrPath, *, inputs: Iterable[StrPath] = (), force: bool = False, run: str = "") -> None:
        self.root = Path(path)
        self.inputs = tuple(Path(p) for p in inputs)
        self.force = force
        self.run = run
        self._lock_fd: int | None = None
        self._previous: Manifest | None = None
        self._owned: dict[str, Record | None] = {}
        self._stale: dict[str, Record | None] = {}
        self._written: dict[str, Record] = {}

    def __repr__(self) -> str:
        state = "claimed" if self._lock_fd is not None else "not claimed"
        return f"OutputDir({os.fspath(self.root)!r}, {state}, {len(self._written)} files written)"

    # ------------------------------------------------------------------ claim and release
    def __enter__(self) -> OutputDir:
        if self._lock_fd is not None:
            raise OutputError(self.root, "this OutputDir is already open")
        for inp in self.inputs:
            if same_file(self.root, inp):
                raise OutputError(self.root, f"it is an input of this run ({os.fspath(inp)}); choose another folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(self.root, "it exists and is not a folder; choose a folder for the outputs") from None
        except OSError as exc:
            raise OutputError(self.root, os_reason(exc)) from None
        if not self.root.is_dir():
            raise OutputError(self.root, "it exists and is not a folder; choose a folder for the outputs")
        self._lock()
        try:
            self._previous = read_manifest(self.root)
            before = self._previous
            if before is not None and before.run and self.run and before.run != self.run and not self.force:
                kept = [n for n in before.files if os.path.lexists(self.root / n)]
                if kept:
                    raise OutputError(
                        self.root,
                        f"it holds the results of another run ({before.run}: {len(kept)} files); choose another "
                        "folder, or pass --force to replace them",
                    )
            self._owned = before.records if before is not None else {}
            self._stale = {name: rec for name, rec in self._owned.items() if os.path.lexists(self.root / name)}
            self._written = {}
            self._remove_temporaries()
            self._save(complete=False)
        except BaseException:
            self._unlock()
            raise
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> Literal[False]:
        try:
            if exc_type is None:
                self._finish()
            else:
                with contextlib.suppress(OutputError):  # never hide the error that ended the run
                    self._save(complete=False)
        finally:
            self._unlock()
        return False

    def _lock(self) -> None:
        # O_NOFOLLOW: a symlink planted as the lock file must not make us truncate the file it points to
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(self.root / LOCK_NAME, flags, 0o644)
        except OSError as exc:
            reason = "it is a symlink; remove it" if exc.errno == errno.ELOOP else os_reason(exc)
            raise OutputError(self.root / LOCK_NAME, reason) from None
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.read(fd, 32).decode("ascii", "replace").strip()
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputError(self.root, f"the folder cannot be locked: {os_reason(exc)}") from None
                pid = holder if holder.isdigit() else "unknown"
                raise OutputError(
                    self.root,
                    f"folder {os.fspath(self.root)} is in use by another dexmanip run (pid {pid}); "
                    "wait for it to finish or choose another folder",
                ) from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        except OSError as exc:
            os.close(fd)
            raise OutputError(self.root / LOCK_NAME, os_reason(exc)) from None
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the last descriptor releases the flock
            self._lock_fd = None

    def _remove_temporaries(self) -> None:
        """Remove temporary files that a killed write left at the top of the folder."""
        for leftover in self.root.glob(f".*{TMP_SUFFIX}"):
            with contextlib.suppress(OSError):
                leftover.unlink()

    # ------------------------------------------------------------------ what the run sees
    @property
    def previous(self) -> Manifest | None:
        """The previous run's manifest, as read on entry (``None`` if there was none)."""
        return self._previous

    @property
    def written(self) -> tuple[str, ...]:
        """Names this run has written, in order."""
        return tuple(self._written)

    def path(self, name: str | os.PathLike[str]) -> Path:
        """The path of output ``name`` inside the folder, refusing names that would leave it.

        ``name`` is a relative POSIX path (subfolders allowed) without ``..``, empty parts, parts that start
        with a dot, backslashes or control characters; make it from user data with :func:`safe_name`. A symlink
        inside the folder that leads out of it is refused too.

        Raises
        ------
        OutputError
            For a name that is absolute, leaves the folder, or is not a plain name.
        """
        rel = check_relative(name, self.root)
        target = contained(self.root, rel)
        if target is None:
            raise OutputError(self.root / rel, "the path leads out of the output folder through a symlink")
        return target

    # ------------------------------------------------------------------ writing
    def write(self, name: str | os.PathLike[str], data: bytes | str) -> Path:
        """Write output ``name`` atomically (bytes, or str as UTF-8) and record it; see the class docstring.

        Returns
        -------
        pathlib.Path
            Where it was written.

        Raises
        ------
        OutputError
            If the name leaves the folder, the file is an input, is not a regular file, is the user's (without
            ``force``), or the write fails (the previous file is then intact).
        """
        payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
        rel, target = self._prepare(name)
        atomic_write(target, payload, inputs=self.inputs, owned=True)
        self._record(rel, Record.of_bytes(payload))
        return target

    @contextlib.contextmanager
    def writer(self, name: str | os.PathLike[str], mode: Literal["wb", "w"] = "wb") -> Iterator[IO[Any]]:
        """Stream output ``name`` atomically (see :func:`atomic_writer`) and record it.

        If the block raises (or is interrupted, or the disk fills up), the previous file of that name is intact
        and the exception propagates (a failed write as an :class:`~dexmanip.errors.OutputError` naming the
        file).
        """
        rel, target = self._prepare(name)
        with atomic_writer(target, inputs=self.inputs, owned=True, mode=mode) as file:
            yield file
        rec = file_record(target)
        if rec is None:  # replaced by something else in the instant since: not ours
            raise OutputError(target, "it was replaced by another program while dexmanip wrote it")
        self._record(rel, rec)

    def owns(self, name: str | os.PathLike[str]) -> bool:
        """Whether output ``name`` is dexmanip's: written by this run, or recorded by the previous run and unchanged.

        Only a regular file inside the folder (after following symlinks) whose size and SHA-256 match its
        record is owned; a name listed without a valid record (``null``) never is.

        Raises
        ------
        OutputError
            For a name that is absolute, leaves the folder, or is not a plain name (see :meth:`path`).
        """
        rel = check_relative(name, self.root)
        return self._is_ours(rel)

    def remove(self, name: str | os.PathLike[str]) -> bool:
        """Remove output ``name`` if it is dexmanip's (:meth:`owns`), or, with ``force``, any regular file there.

        Nothing is removed through a symlink that leads out of the folder, nor an input of this run, nor
        anything but a regular file; the name leaves the manifest.

        Returns
        -------
        bool
            Whether a file was removed.
        """
        if self._lock_fd is None:
            raise OutputError(self.root, "the OutputDir is not open; use it in a `with` block")
        rel = check_relative(name, self.root)
        path = contained(self.root, rel)
        if path is None or any(same_file(path, inp) for inp in self.inputs):
            return False
        if not (self._is_ours(rel) or (self.force and file_record(path) is not None)):
            return False
        try:
            path.unlink()
        except FileNotFoundError:
            return False
        except OSError as exc:
            raise OutputError(path, f"it cannot be removed: {os_reason(exc)}") from None
        self._stale.pop(rel, None)
        self._written.pop(rel, None)
        self._save(complete=False)
        return True

    def check_writable(self, names: Iterable[str | os.PathLike[str]]) -> None:
        """Refuse now, before anything is written, if any of ``names`` could not be written (see :meth:`write`).

        A run that knows its outputs checks them all first, so that a refusal leaves the folder as it was.
        """
        for name in names:
            self._check(name)

    def _check(self, name: str | os.PathLike[str]) -> tuple[str, Path]:
        if self._lock_fd is None:
            raise OutputError(self.root, "the OutputDir is not open; use it in a `with` block")
        target = self.path(name)
        rel = target.relative_to(self.root).as_posix()
        check_target(target, self.inputs, force=True, owned=True, need_folder=False)  # inputs, special files
        if os.path.lexists(target) and not self.force and not self._is_ours(rel):
            if self._owned.get(rel) is not None:
                why = "it was changed since dexmanip wrote it"
            else:
                why = "it exists and was not written by dexmanip into this folder"
            raise OutputError(target, f"{why}; pass --force (force=True) to overwrite it, or choose another folder")
        return rel, target

    def _prepare(self, name: str | os.PathLike[str]) -> tuple[str, Path]:
        rel, target = self._check(name)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(target, os_reason(exc)) from None
        return rel, self.path(rel)  # checked again once the subfolders exist

    def _record(self, rel: str, rec: Record) -> None:
        """Record ``rel`` as this run's, once it is written (its previous record, if stale, is replaced)."""
        self._stale.pop(rel, None)
        self._written[rel] = rec
        self._save(complete=False)

    def _is_ours(self, rel: str) -> bool:
        if rel in self._written:
            return self._unchanged(rel, self._written[rel])
        return self._unchanged(rel, self._owned.get(rel))

    def _unchanged(self, rel: str, rec: Record | None) -> bool:
        """Whether ``rel`` is a regular file inside the folder whose content is ``rec`` (never for ``None``)."""
        if rec is None:
            return False
        path = contained(self.root, rel)
        return path is not None and file_record(path) == rec

    def _finish(self) -> None:
        for rel, rec in list(self._stale.items()):
            path = contained(self.root, rel)
            if path is None or any(same_file(path, inp) for inp in self.inputs):
                continue  # outside the folder, or an input of this run: never removed; it becomes the user's
            if self._unchanged(rel, rec):
                try:
                    path.unlink()
                except FileNotFoundError:
                    pass
                except OSError as exc:
                    raise OutputError(path, f"the previous run's file cannot be removed: {os_reason(exc)}") from None
        self._stale.clear()
        self._save(complete=True)

    def _save(self, *, complete: bool) -> None:
        text = manifest_text(complete=complete, run=self.run, files=self._written, stale=self._stale)
        atomic_write(self.root / MANIFEST_NAME, text, owned=True)
