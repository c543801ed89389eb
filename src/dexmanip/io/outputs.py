"""Writing outputs: atomically, never over an input, never over a user's file, one run per folder.

- :func:`atomic_write` and :func:`atomic_writer` write into a temporary file in the target's folder, ``fsync``
  it and rename it over the target only when everything was written: an interrupted write (an exception,
  Ctrl-C) leaves the previous file as it was and no partial file. They refuse a target that is the same file
  as one of the run's inputs (also through a symlink, a hard link or another spelling of the path), and an
  existing file unless the caller passes ``force`` (the user said so) or ``owned`` (the caller knows the file
  is its own output, as :class:`OutputDir` does).
- :func:`safe_name` turns user data (a grasp or sweep name) into one file-name component.
- :class:`OutputDir` claims a folder for one run: an exclusive lock, a manifest of the files the run wrote
  (``.dexmanip-manifest.json``, with ``complete: true`` only after a clean finish), protection of files it did
  not write, and removal of the previous run's files that this run did not write again.

Every refusal or failure is one :class:`~dexmanip.errors.OutputError` line naming the path and the reason.
The lock uses ``fcntl.flock`` (POSIX); where ``fcntl`` is missing the folder is not locked.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import tempfile
import unicodedata
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal

from ..errors import InputFileError, OutputError
from ..untrusted import read_text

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
MANIFEST_NAME = ".dexmanip-manifest.json"
"""Manifest of a claimed output folder: the files the last run wrote and whether it finished."""
SAFE_NAME_MAX_BYTES = 96
"""Longest :func:`safe_name` result, in UTF-8 bytes (room for suffixes within the usual 255-byte limit)."""

_TMP_SUFFIX = ".dexmanip-tmp"
_MANIFEST_FORMAT = "dexmanip-output-manifest"
_MANIFEST_MAX_BYTES = 8 * 1024 * 1024


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # once, at import: os.umask can only be read by setting it


# ---------------------------------------------------------------------- single files
def _os_reason(exc: OSError) -> str:
    if exc.errno == errno.ENOENT:
        return "the folder does not exist"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.EROFS:
        return "the file system is read-only"
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    return exc.strerror or type(exc).__name__


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # one of them is missing: compare where they would be
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def _check_target(
    path: StrPath, inputs: Iterable[StrPath], force: bool, owned: bool, *, need_folder: bool = True
) -> Path:
    """Raise :class:`OutputError` unless ``path`` may be written (see :func:`atomic_write`)."""
    target = Path(path)
    for inp in inputs:
        if _same_file(target, Path(inp)):
            raise OutputError(target, f"it is an input of this run ({os.fspath(inp)}); choose another output")
    if target.is_dir():
        raise OutputError(target, "it is a folder; give a file name")
    if os.path.lexists(target) and not (force or owned):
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
        The file to write. A symlink at ``path`` is replaced by the new file (the file it pointed to is left
        alone).
    inputs
        Files this run reads; writing over any of them is refused, even with ``force``.
    force
        Overwrite an existing file (the user asked for it).
    owned
        Overwrite an existing file because it is the caller's own earlier output (:class:`OutputDir` decides
        this from its manifest).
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
        Before anything is written, if ``path`` is an input, a folder, an existing file without ``force`` or
        ``owned``, or in a missing folder; and if the temporary file cannot be created, synced or renamed (no
        permission, read-only or full file system). An exception raised inside the block (including
        ``KeyboardInterrupt``) removes the temporary file, leaves ``path`` untouched, and propagates as it is.

    Examples
    --------
    >>> import pyarrow as pa, pyarrow.parquet as pq                      # doctest: +SKIP
    >>> with atomic_writer("out/table.parquet") as f, pq.ParquetWriter(f, schema) as writer:  # doctest: +SKIP
    ...     for batch in batches:
    ...         writer.write_batch(batch)
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
    target = _check_target(path, inputs, force, owned)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:60]}.", suffix=_TMP_SUFFIX)
    except OSError as exc:
        raise OutputError(target, _os_reason(exc)) from None
    tmp = Path(tmp_name)
    committed = False
    try:
        file: IO[Any] = os.fdopen(fd, "wb") if mode == "wb" else os.fdopen(fd, "w", encoding="utf-8", newline="")
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    try:
        yield file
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
            os.replace(tmp, target)
        except OSError as exc:
            raise OutputError(target, _os_reason(exc)) from None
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
        Overwrite an existing file (the user asked for it).
    owned
        Overwrite an existing file that is the caller's own earlier output.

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
            raise OutputError(target, _os_reason(exc)) from None
    return target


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


def _check_relative(name: str | os.PathLike[str], folder: Path) -> str:
    """``name`` as a relative POSIX path inside ``folder``, or :class:`OutputError` saying why not."""
    text = os.fspath(name)
    where = folder / text if text else folder

    def refuse(why: str) -> OutputError:
        return OutputError(
            where, f"the output name {text!r} {why}; make names from user data with dexmanip.io.outputs.safe_name"
        )

    if not text:
        raise refuse("is empty")
    if any(not c.isprintable() for c in text) or "\\" in text:
        raise refuse("has control characters or a backslash")
    if text.startswith("/") or os.path.isabs(text):
        raise refuse("is an absolute path, not a name inside the folder")
    parts = text.split("/")
    for part in parts:
        if part in ("", ".", ".."):
            raise refuse("leaves the output folder or has an empty part")
        if part.startswith("."):
            raise refuse("starts with a dot (reserved for dexmanip's own files)")
        if len(part.encode("utf-8")) > 255:
            raise refuse("has a part longer than 255 bytes")
    return "/".join(parts)


# ---------------------------------------------------------------------- the manifest
@dataclass(frozen=True)
class _Record:
    size: int
    sha256: str


def _record(path: Path) -> _Record:
    digest = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
            size += len(chunk)
    return _Record(size, digest.hexdigest())


def _parse_records(raw: object, folder: Path) -> dict[str, _Record | None]:
    out: dict[str, _Record | None] = {}
    if not isinstance(raw, dict):
        return out
    for name, rec in raw.items():
        try:
            rel = _check_relative(name, folder) if isinstance(name, str) else None
        except OutputError:
            rel = None  # a manifest entry that would leave the folder is never trusted
        if rel is None:
            continue
        if rec is None:
            out[rel] = None
        elif (
            isinstance(rec, dict)
            and isinstance(rec.get("size"), int)
            and isinstance(rec.get("sha256"), str)
            and not isinstance(rec.get("size"), bool)
        ):
            out[rel] = _Record(rec["size"], rec["sha256"])
    return out


@dataclass(frozen=True)
class Manifest:
    """What a run recorded about an output folder (``.dexmanip-manifest.json``).

    Attributes
    ----------
    complete
        ``True`` only if the run finished without an error.
    files
        The files the run wrote (relative POSIX paths), in the order written; while a run is going or after it
        failed, also a file it was about to write.
    stale
        Files of earlier runs still in the folder that the run had not yet replaced or removed (empty when
        ``complete``).
    pid
        Process id of the run.
    updated
        When the manifest was written (UTC, ISO 8601).
    run
        What wrote the folder (``"sweep paper_s1_contacts"``), or ``""`` when the manifest does not say.
    """

    complete: bool
    files: tuple[str, ...]
    stale: tuple[str, ...]
    pid: int | None
    updated: str
    run: str = ""
    _records: dict[str, _Record | None] = field(default_factory=dict, repr=False, compare=False)


def read_manifest(folder: StrPath) -> Manifest | None:
    """The manifest of an output folder, or ``None`` if there is none or it cannot be read as one.

    Entries naming a path outside the folder are dropped.
    """
    root = Path(folder)
    try:
        text = read_text(root / MANIFEST_NAME, what="output manifest", kind="data", max_bytes=_MANIFEST_MAX_BYTES)
        data = json.loads(text)
    except (InputFileError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("format") != _MANIFEST_FORMAT:
        return None
    files = _parse_records(data.get("files"), root)
    stale = _parse_records(data.get("stale"), root)
    pid = data.get("pid")
    return Manifest(
        complete=data.get("complete") is True,
        files=tuple(files),
        stale=tuple(stale),
        pid=pid if isinstance(pid, int) and not isinstance(pid, bool) else None,
        updated=str(data.get("updated", "")),
        run=str(data.get("run", "")),
        _records={**stale, **files},
    )


def is_complete(folder: StrPath) -> bool:
    """Whether the last run into ``folder`` finished cleanly and its files are there with the sizes it wrote.

    ``False`` for a folder without a (readable) manifest, a run that failed or is still going, or a listed
    file that is missing or has another size. Contents are not hashed.
    """
    manifest = read_manifest(folder)
    if manifest is None or not manifest.complete:
        return False
    root = Path(folder)
    for name in manifest.files:
        rec = manifest._records.get(name)
        try:
            size = (root / name).stat().st_size
        except OSError:
            return False
        if rec is None or rec.size != size:
            return False
    return True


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
    written atomically and recorded in the manifest *before* it is written, so that even a killed run leaves a
    manifest that owns its files.

    A file that already exists may be overwritten only if this run wrote it, or the previous run's manifest
    lists it and it is unchanged since (same size and SHA-256), or ``force`` is true; any other file is the
    user's. On a clean exit the previous run's files that this run did not write again are removed (unless
    they were changed since, or are inputs of this run: those are kept and left out of the manifest, i.e.
    become the user's), and the manifest says ``complete: true``. If the block raises, the manifest says
    ``complete: false`` and lists what was written so far and the previous files still there.

    Parameters
    ----------
    path
        The folder.
    inputs
        Files this run reads; none of them is ever written over or removed.
    force
        Overwrite files in the folder that dexmanip did not write (the user asked for it), and replace
        another run's results.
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
        self._owned: dict[str, _Record | None] = {}
        self._stale: dict[str, _Record | None] = {}
        self._written: dict[str, _Record | None] = {}

    def __repr__(self) -> str:
        state = "claimed" if self._lock_fd is not None else "not claimed"
        return f"OutputDir({os.fspath(self.root)!r}, {state}, {len(self._written)} files written)"

    # ------------------------------------------------------------------ claim and release
    def __enter__(self) -> OutputDir:
        if self._lock_fd is not None:
            raise OutputError(self.root, "this OutputDir is already open")
        for inp in self.inputs:
            if _same_file(self.root, inp):
                raise OutputError(self.root, f"it is an input of this run ({os.fspath(inp)}); choose another folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(self.root, "it exists and is not a folder; choose a folder for the outputs") from None
        except OSError as exc:
            raise OutputError(self.root, _os_reason(exc)) from None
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
            self._owned = dict(self._previous._records) if self._previous is not None else {}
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
            reason = "it is a symlink; remove it" if exc.errno == errno.ELOOP else _os_reason(exc)
            raise OutputError(self.root / LOCK_NAME, reason) from None
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.read(fd, 32).decode("ascii", "replace").strip()
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputError(self.root, f"the folder cannot be locked: {_os_reason(exc)}") from None
                pid = holder if holder.isdigit() else "unknown"
                raise OutputError(
                    self.root,
                    f"folder {os.fspath(self.root)} is in use by another dexmanip run (pid {pid}); "
                    "wait for it to finish or choose another folder",
                ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the last descriptor releases the flock
            self._lock_fd = None

    def _remove_temporaries(self) -> None:
        """Remove temporary files that a killed write left at the top of the folder."""
        for leftover in self.root.glob(f".*{_TMP_SUFFIX}"):
            with contextlib.suppress(OSError):
                leftover.unlink()

    # ------------------------------------------------------------------ what the run sees
    @property
    def previous(self) -> Manifest | None:
        """The previous run's manifest, as read on entry (``None`` if there was none)."""
        return self._previous

    @property
    def written(self) -> tuple[str, ...]:
        """Names this run has written (or is writing), in order."""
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
        rel = _check_relative(name, self.root)
        target = self.root / rel
        real_root = self.root.resolve()
        real_parent = target.parent.resolve()
        if real_parent != real_root and real_root not in real_parent.parents:
            raise OutputError(target, "the path leads out of the output folder through a symlink")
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
            If the name leaves the folder, the file is an input, the file is the user's (without ``force``), or
            the write fails (the previous file is then intact).
        """
        rel, target, before = self._claim(name)
        try:
            atomic_write(target, data, inputs=self.inputs, owned=True)
        except BaseException:
            self._revert(rel, before)
            raise
        self._written[rel] = _record(target)
        self._save(complete=False)
        return target

    @contextlib.contextmanager
    def writer(self, name: str | os.PathLike[str], mode: Literal["wb", "w"] = "wb") -> Iterator[IO[Any]]:
        """Stream output ``name`` atomically (see :func:`atomic_writer`) and record it.

        If the block raises (or is interrupted), the previous file of that name is intact and the exception
        propagates.
        """
        rel, target, before = self._claim(name)
        try:
            with atomic_writer(target, inputs=self.inputs, owned=True, mode=mode) as file:
                yield file
        except BaseException:
            self._revert(rel, before)
            raise
        self._written[rel] = _record(target)
        self._save(complete=False)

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
        _check_target(target, self.inputs, force=True, owned=True, need_folder=False)  # inputs, folders
        if os.path.lexists(target) and not self.force and not self._is_ours(rel):
            if rel in self._owned:
                why = "it was changed since dexmanip wrote it"
            else:
                why = "it exists and was not written by dexmanip into this folder"
            raise OutputError(target, f"{why}; pass --force (force=True) to overwrite it, or choose another folder")
        return rel, target

    def _claim(self, name: str | os.PathLike[str]) -> tuple[str, Path, tuple[bool, bool, _Record | None]]:
        rel, target = self._check(name)
        before = (rel in self._written, rel in self._stale, self._written.get(rel, self._stale.get(rel)))
        self._stale.pop(rel, None)
        self._written[rel] = None  # recorded before it is written: a killed run still owns it
        self._save(complete=False)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self._revert(rel, before)
            raise OutputError(target, _os_reason(exc)) from None
        return rel, target, before

    def _revert(self, rel: str, before: tuple[bool, bool, _Record | None]) -> None:
        was_written, was_stale, rec = before
        if was_written:
            self._written[rel] = rec
        else:
            self._written.pop(rel, None)
        if was_stale:
            self._stale[rel] = rec
        with contextlib.suppress(OutputError):
            self._save(complete=False)

    def _is_ours(self, rel: str) -> bool:
        if rel in self._written:
            return True
        if rel not in self._owned:
            return False
        return self._unchanged(rel, self._owned[rel])

    def _unchanged(self, rel: str, rec: _Record | None) -> bool:
        path = self.root / rel
        if path.is_symlink() or not path.is_file():
            return False
        if rec is None:  # the previous run was killed while writing it: the file is the old one or its own
            return True
        try:
            return path.stat().st_size == rec.size and _record(path) == rec
        except OSError:
            return False

    def _finish(self) -> None:
        for rel, rec in list(self._stale.items()):
            path = self.root / rel
            if any(_same_file(path, inp) for inp in self.inputs):
                continue  # an input of this run is never removed; it becomes the user's
            if self._unchanged(rel, rec):
                try:
                    path.unlink()
                except FileNotFoundError:
                    pass
                except OSError as exc:
                    raise OutputError(path, f"the previous run's file cannot be removed: {_os_reason(exc)}") from None
        self._stale.clear()
        self._save(complete=True)

    def _save(self, *, complete: bool) -> None:
        def records(items: dict[str, _Record | None]) -> dict[str, dict[str, Any] | None]:
            return {k: None if r is None else {"size": r.size, "sha256": r.sha256} for k, r in items.items()}

        manifest = {
            "format": _MANIFEST_FORMAT,
            "version": 1,
            "complete": complete,
            "pid": os.getpid(),
            "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "run": self.run,
            "files": records(self._written),
            "stale": records(self._stale),
        }
        atomic_write(self.root / MANIFEST_NAME, json.dumps(manifest, indent=1) + "\n", owned=True)
