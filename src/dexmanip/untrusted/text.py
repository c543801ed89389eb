"""Bytes to text: bounded, regular, strict UTF-8 reads; one-line errors; the record of the files read.

See :mod:`dexmanip.untrusted` for the rules every reader follows.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Literal, NoReturn

from ..errors import DataFileError, InputFileError, ModelFileError

__all__ = [
    "DEFAULT_MAX_BYTES",
    "SNIPPET_CHARS",
    "FileKind",
    "input_error",
    "note_reads",
    "read_text",
    "recording_reads",
    "snippet",
]

#: The files read inside :func:`recording_reads` blocks (None outside them).
_READ_LOG: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("dexmanip_read_log", default=None)


@contextlib.contextmanager
def recording_reads() -> Iterator[list[str]]:
    """Record the files read inside the block: resolved paths, once each, in order.

    A command's outputs must never go over one of its inputs. Every grasp, comparison, sweep and model file
    (a built-in hand's too) goes through :func:`read_text`, which records it; files other libraries open
    themselves are added with :func:`note_reads` where they are known (xacro includes, URDF and MJCF meshes).
    """
    log: list[str] = []
    outer = _READ_LOG.get()
    token = _READ_LOG.set(log)
    try:
        yield log
    finally:
        _READ_LOG.reset(token)
        if outer is not None:  # blocks nest: the enclosing one has read these files too
            note_reads(log)


def note_reads(paths: Iterator[str] | list[str] | tuple[str, ...]) -> None:
    """Add files read earlier (resolved paths) to the enclosing :func:`recording_reads` block, if any.

    For results reused from a cache: the hand cache replays the files its hand was built from.
    """
    log = _READ_LOG.get()
    if log is not None:
        log.extend(p for p in paths if p not in log)


FileKind = Literal["model", "data"]
"""What a file is for, which chooses the error class: ``"model"`` (hand models) or ``"data"`` (YAML files)."""

DEFAULT_MAX_BYTES = 16 * 1024 * 1024
"""Largest file :func:`read_text` reads, in bytes (16 MiB)."""

SNIPPET_CHARS = 40
_ERRORS: dict[str, type[InputFileError]] = {"model": ModelFileError, "data": DataFileError}
_BOMS = (  # UTF-32 first: its little-endian mark starts with UTF-16's
    (b"\x00\x00\xfe\xff", "UTF-32 (big-endian)"),
    (b"\xff\xfe\x00\x00", "UTF-32 (little-endian)"),
    (b"\xfe\xff", "UTF-16 (big-endian)"),
    (b"\xff\xfe", "UTF-16 (little-endian)"),
)
_UTF8_BOM = b"\xef\xbb\xbf"


# ---------------------------------------------------------------------- errors and snippets
def input_error(
    kind: FileKind, path: object, reason: str, *, what: str = "", line: int | None = None, column: int | None = None
) -> InputFileError:
    """The :class:`~dexmanip.errors.InputFileError` subclass for ``kind`` (see the module docstring).

    Parameters
    ----------
    kind
        ``"model"`` gives a :class:`~dexmanip.errors.ModelFileError`, ``"data"`` a
        :class:`~dexmanip.errors.DataFileError`.
    path
        The file, or the label of the text.
    reason
        What is wrong.
    what
        What the file is meant to be (``"grasp file"``, ``"URDF"``), or ``""``.
    line, column
        1-based location, when known.
    """
    try:
        cls = _ERRORS[kind]
    except KeyError:
        raise ValueError(f"kind must be 'model' or 'data', got {kind!r}") from None
    return cls(path, reason, what=what, line=line, column=column)


def snippet(text: str, limit: int = SNIPPET_CHARS) -> str:
    r"""``text`` quoted for an error message: non-printable characters as ``?``, at most ``limit`` characters.

    Examples
    --------
    >>> snippet("a\tb\x00c")
    "'a?b?c'"
    """
    clean = "".join(c if c.isprintable() else "?" for c in text)
    if len(clean) > limit:
        clean = clean[: limit - 3] + "..."
    return f"'{clean}'"


# ---------------------------------------------------------------------- bytes -> text
def read_text(path: str | os.PathLike[str], *, what: str, kind: FileKind, max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """Read a whole file as UTF-8 text, refusing anything that is not small, regular, UTF-8 text.

    Parameters
    ----------
    path
        The file.
    what
        What the file is meant to be, for messages (``"grasp file"``, ``"URDF"``, ``"MJCF file"``).
    kind
        ``"model"`` or ``"data"``: chooses the error class (see the module docstring).
    max_bytes
        Largest accepted size [bytes]; checked with ``fstat`` before reading, and again on the bytes read (a
        file that grows, or a ``/proc`` file whose size reads as 0).

    Returns
    -------
    str
        The text, without a leading UTF-8 byte-order mark. Line endings are left as they are.

    Raises
    ------
    InputFileError
        (``ModelFileError`` or ``DataFileError``) when the file is missing, a folder or a device, unreadable,
        larger than ``max_bytes``, starts with a UTF-16 or UTF-32 byte-order mark, contains a NUL byte ("looks
        binary"), or is not valid UTF-8 (the message gives the byte offset and line of the first bad byte and at
        most 40 sanitised characters before it).
    """
    p = os.fspath(path)

    def fail(reason: str, line: int | None = None) -> NoReturn:
        raise input_error(kind, p, reason, what=what, line=line)

    # O_NONBLOCK: opening a FIFO must not hang; it is refused as "not a regular file" below.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        fail("not found")
    except IsADirectoryError:
        fail("is a folder, not a file")
    except PermissionError:
        fail("cannot be read: permission denied")
    except (OSError, ValueError) as exc:  # ValueError: a NUL character in the path
        fail(f"cannot be opened: {getattr(exc, 'strerror', None) or exc}")
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            fail("is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            fail("is not a regular file (a device, pipe or socket)")
        if st.st_size > max_bytes:
            fail(f"is {st.st_size:,} bytes, more than the limit of {max_bytes:,} bytes")
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        fail(f"cannot be read: {exc.strerror or exc}")
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        fail(f"is more than the limit of {max_bytes:,} bytes")
    if _READ_LOG.get() is not None:
        with contextlib.suppress(OSError, RuntimeError):
            note_reads([str(Path(p).resolve())])
    return _decode(data, fail)


def _decode(data: bytes, fail: Callable[[str, int | None], NoReturn]) -> str:
    start = len(_UTF8_BOM) if data.startswith(_UTF8_BOM) else 0
    if not start:
        for bom, name in _BOMS:
            if data.startswith(bom):
                fail(f"looks binary: it starts with a {name} byte-order mark; save it as UTF-8", None)
    nul = data.find(b"\x00", start)
    if nul >= 0:
        fail(f"looks binary: NUL byte at byte offset {nul}; expected UTF-8 text", data.count(b"\n", 0, nul) + 1)
    try:
        return data[start:].decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = start + exc.start
        line = data.count(b"\n", 0, offset) + 1
        line_start = data.rfind(b"\n", 0, offset) + 1
        before = data[max(line_start, offset - SNIPPET_CHARS) : offset].decode("utf-8", "replace")
        after = f" after {snippet(before)}" if before else ""
        fail(
            f"not UTF-8 text: byte 0x{data[offset]:02x} at byte offset {offset}{after} is not valid UTF-8; "
            "save the file as UTF-8",
            line,
        )
