"""The hand caches: explicit, thread-safe objects with a documented lifetime.

:func:`dexmanip.hand.load_hand` keeps the hands it built in :data:`HAND_CACHE` (hands are immutable, so
sharing one is safe). An entry lives until it is one of more than ``size`` entries (the oldest goes first),
until :meth:`HandCache.clear`, or until the process ends; a changed source file (size or modification time)
gives a different key, so a stale hand is never returned.

Across processes, :data:`EXPANSION_CACHE` keeps on disk what the sandbox's expansions gave (xacro, URDF
checks, MJCF compiles), keyed by the request and checked against a digest of every file the expansion read:
a later process reuses them without starting the sandbox (:class:`ExpansionCache` says where and how long).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import stat
import sys
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

__all__ = ["EXPANSION_CACHE", "HAND_CACHE", "Expansion", "ExpansionCache", "HandCache"]

V = TypeVar("V")


class HandCache(Generic[V]):
    """A least-recently-used mapping guarded by a lock (any thread may get, put and clear).

    Parameters
    ----------
    size
        Most entries kept.
    """

    def __init__(self, size: int = 16) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size}")
        self.size = size
        self._lock = threading.Lock()
        self._entries: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        """The value stored under ``key`` (now the most recently used), or None."""
        with self._lock:
            value = self._entries.get(key)
            if value is not None:
                self._entries.move_to_end(key)
            return value

    def put(self, key: Hashable, value: V) -> None:
        """Store ``value`` under ``key``, dropping the least recently used entry beyond ``size``."""
        with self._lock:
            self._entries[key] = value
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        """Forget every entry."""
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def __repr__(self) -> str:
        return f"HandCache({len(self)} of {self.size} entries)"


HAND_CACHE: HandCache[object] = HandCache(16)
"""The cache :func:`dexmanip.hand.load_hand` uses: (hand, files it was built from) by source and arguments."""


# ------------------------------------------------------------------------- the expansion cache (on disk)
CACHE_DIR_ENV = "DEXMANIP_CACHE_DIR"
"""The environment variable naming the expansion cache's folder (set to ``""`` to turn the cache off)."""
MAX_ENTRIES = 256
"""Most entries :data:`EXPANSION_CACHE` keeps on disk (the least recently written go first)."""
_FORMAT = 1
_MAX_ENTRY_BYTES = 256 * 2**20 + 2**24  # the sandbox's output budget and room for the header
_MAX_INPUT_BYTES = 2**30  # an input file larger than this is not digested: its expansion is not stored
SETTLE_SECONDS = 2.0
"""An input changed less than this before an expansion started [s] keeps it from being stored (file systems
keep modification times to a second or two)."""


@dataclass(frozen=True)
class Expansion:
    """What an expansion gave: its JSON-able ``result`` and its binary ``payload`` (a compiled MuJoCo model)."""

    result: dict[str, Any]
    payload: bytes = b""


class ExpansionCache:
    """Expansions of model files already done (in the sandbox), kept on disk and reused by later processes.

    Expanding a xacro file, checking a URDF with Pinocchio's parser and compiling an MJCF file run in a
    child process (:mod:`dexmanip.sandbox`), whose start costs more than the expansion itself. An entry
    records what one such request gave and everything it depended on; a later request with the same
    arguments reuses it, and starts no child, only when every one of those facts still holds:

    - ``("file", path)``: the SHA-256 digest of the file's bytes (every file the expansion read);
    - ``("dir", path)``: the digest of the folder's sorted listing (a globbed include);
    - ``("find", [package, roots])``: the folder ``$(find package)`` gives
      (:func:`dexmanip.sandbox.child.find_package`).

    The key is a digest of the request (its kind, file, arguments and allowed folders), dexmanip's
    version, the sandbox's own code and the versions of the libraries that did the work (the callers add
    them). A failed expansion is never stored: its error is raised again, by a child, each time; nor is one
    whose inputs changed while it ran or just before (:data:`SETTLE_SECONDS`), whose digests might not be
    those of what it read.

    Where and how long: the folder is ``$DEXMANIP_CACHE_DIR``, else ``$XDG_CACHE_HOME/dexmanip/expansions``,
    else ``~/.cache/dexmanip/expansions``; ``DEXMANIP_CACHE_DIR=""`` turns the cache off. The folder is
    created with mode 0700 and used only while it is a real folder (not a link) owned by this user that no
    one else may write; an entry is used only while it is a regular file owned by this user, that no one
    else may read or write, whose payload matches the digest in its header (a truncated entry is no
    entry). An entry lives until its request is expanded again with changed inputs (the new result replaces
    it), until it is one of more than :data:`MAX_ENTRIES` entries (the oldest go first), or until the folder
    is deleted (``rm -r`` is always safe). Writes go to a temporary file renamed into place, so threads and
    processes may share the folder.
    """

    def folder(self) -> Path | None:
        """The cache's folder, created if need be; None when the cache is off or the folder is not safe."""
        if not hasattr(os, "getuid"):
            return None
        given = os.environ.get(CACHE_DIR_ENV)
        if given is not None:
            if not given.strip():
                return None
            path = Path(given).expanduser()
        else:
            base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
            path = Path(base).expanduser() / "dexmanip" / "expansions"
        try:
            path.mkdir(mode=0o700, parents=True, exist_ok=True)
            st = os.lstat(path)
        except OSError:
            return None
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
            return None
        return path

    @staticmethod
    def key(request: Mapping[str, Any]) -> str:
        """The entry's name: a SHA-256 digest of the request and of the code that serves it."""
        ident = {"format": _FORMAT, "dexmanip": _dexmanip_version(), "sandbox": _sandbox_digest(), **request}
        return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()

    def get(self, request: Mapping[str, Any]) -> Expansion | None:
        """The stored expansion of ``request`` if every fact it depended on still holds, else None."""
        folder = self.folder()
        if folder is None:
            return None
        raw = _read_private(folder / f"{self.key(request)}.entry")
        if raw is None:
            return None
        head, _, payload = raw.partition(b"\n")
        try:
            header = json.loads(head)
            facts, result, digest = header["facts"], header["result"], header["payload_sha256"]
            if hashlib.sha256(payload).hexdigest() != digest or not isinstance(result, dict):
                return None
            if not all(_fact(kind, arg) == value for kind, arg, value in facts):
                return None
        except (ValueError, KeyError, TypeError):
            return None
        return Expansion(result, payload)

    def put(
        self,
        request: Mapping[str, Any],
        result: Mapping[str, Any],
        *,
        files: Sequence[str] = (),
        folders: Sequence[str] = (),
        finds: Sequence[tuple[str, Sequence[str], str]] = (),
        payload: bytes = b"",
        since: float | None = None,
    ) -> None:
        """Store the expansion of ``request``: ``result``, ``payload`` and the facts it depended on.

        ``files`` it read, ``folders`` it listed and the ``$(find)`` lookups it made as (package, roots,
        folder found). ``since``: when the expansion started (``time.time()``); a file or folder changed
        after that, or within :data:`SETTLE_SECONDS` before it, may have been read half old, half new, and
        its digest might not be the one of what was read: nothing is stored (the next expansion stores).
        Nothing is stored either when the cache is off or a fact cannot be established (a file gone since);
        errors writing the entry are ignored (the cache only saves time).
        """
        folder = self.folder()
        if folder is None:
            return
        facts: list[list[Any]] = []
        for kind, args in (("file", list(dict.fromkeys(files))), ("dir", list(dict.fromkeys(folders)))):
            for arg in args:
                value = _fact(kind, arg)
                if value is None or (since is not None and not _settled(arg, since)):
                    return
                facts.append([kind, arg, value])
        facts.extend(["find", [pkg, list(roots)], found] for pkg, roots, found in finds)
        header = {"facts": facts, "result": dict(result), "payload_sha256": hashlib.sha256(payload).hexdigest()}
        data = json.dumps(header).encode() + b"\n" + payload
        try:
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".entry")  # mode 0600
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                os.replace(tmp, folder / f"{self.key(request)}.entry")
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
                raise
            _prune(folder)
        except OSError:
            pass

    def clear(self) -> None:
        """Delete every entry (the folder stays)."""
        folder = self.folder()
        for entry in [] if folder is None else folder.glob("*.entry"):
            with contextlib.suppress(OSError):
                entry.unlink()

    def __repr__(self) -> str:
        return f"ExpansionCache({self.folder() or 'off'})"


EXPANSION_CACHE = ExpansionCache()
"""The cache :func:`dexmanip.hand.load_hand` uses for xacro expansions, URDF checks and MJCF compiles."""


def _read_private(path: Path) -> bytes | None:
    """The bytes of ``path`` if it is a regular file of this user's that no one else may read or write."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
            return None
        if st.st_size > _MAX_ENTRY_BYTES:
            return None
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            return fh.read(_MAX_ENTRY_BYTES + 1)
    except OSError:
        return None
    finally:
        if fd >= 0:
            os.close(fd)


def _fact(kind: str, arg: Any) -> str | None:
    """The current value of a fact (see :class:`ExpansionCache`); None when it cannot be established."""
    try:
        if kind == "file":  # a FIFO or device in its place is never opened to wait on, nor a huge file read
            fd = os.open(arg, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
            with os.fdopen(fd, "rb") as fh:
                st = os.fstat(fh.fileno())
                if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_INPUT_BYTES:
                    return None
                h = hashlib.sha256()
                while chunk := fh.read(1 << 20):
                    h.update(chunk)
            return h.hexdigest()
        if kind == "dir":
            return hashlib.sha256("\0".join(sorted(os.listdir(arg))).encode()).hexdigest()
        if kind == "find":
            from ..sandbox.child import find_package

            package, roots = arg
            return find_package(str(package), [str(r) for r in roots])
    except (OSError, ValueError, TypeError):
        return None
    return None


def _settled(path: str, since: float) -> bool:
    """Whether ``path`` was last changed (modified, or its inode changed) before ``since - SETTLE_SECONDS``."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    return max(st.st_mtime, st.st_ctime) < since - SETTLE_SECONDS


def _prune(folder: Path) -> None:
    """Delete the oldest entries beyond :data:`MAX_ENTRIES`."""
    entries = []
    for entry in folder.glob("*.entry"):
        with contextlib.suppress(OSError):
            entries.append((entry.stat().st_mtime_ns, entry))
    for _, entry in sorted(entries)[: max(0, len(entries) - MAX_ENTRIES)]:
        with contextlib.suppress(OSError):
            entry.unlink()


@functools.cache
def _dexmanip_version() -> str:
    return str(sys.modules[__name__.split(".")[0]].__version__)  # the package is imported before its modules


@functools.cache
def _sandbox_digest() -> str:
    """A digest of the sandbox's code (what it refuses decides what an entry may hold)."""
    from ..sandbox import child

    h = hashlib.sha256()
    for name in ("__init__.py", "child.py"):
        h.update((Path(child.__file__).parent / name).read_bytes())
    return h.hexdigest()
