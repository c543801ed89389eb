"""The manifest of an output folder (``.dexmanip-manifest.json``): which files a run wrote, by their digest.

A record is the size and SHA-256 of a file *as written*: it enters the manifest only after the file is in
place, so that a record always describes content that dexmanip wrote. A file is the run's own only when it
is a regular file inside the folder (after following symlinks) whose content matches its record; a name
without a record (``null``, left by older versions or by hand) or with a malformed one is never anyone's
output but the user's. Entries naming a path that would leave the folder are dropped when the manifest is
read.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..errors import InputFileError, OutputError
from ..untrusted import read_text

__all__ = [
    "MANIFEST_NAME",
    "Manifest",
    "Record",
    "check_relative",
    "contained",
    "file_record",
    "is_complete",
    "manifest_text",
    "read_manifest",
]

StrPath = str | os.PathLike[str]

MANIFEST_NAME = ".dexmanip-manifest.json"
"""Manifest of a claimed output folder: the files the last run wrote and whether it finished."""

_MANIFEST_FORMAT = "dexmanip-output-manifest"
_MANIFEST_MAX_BYTES = 8 * 1024 * 1024


def check_relative(name: str | os.PathLike[str], folder: Path) -> str:
    """``name`` as a relative POSIX path inside ``folder``, or :class:`~dexmanip.errors.OutputError` saying why not."""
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


def contained(root: Path, rel: str) -> Path | None:
    """``root / rel`` if its folder, after following every symlink, is ``root`` or inside it; else ``None``."""
    target = root / rel
    try:
        real_root = root.resolve()
        real_parent = target.parent.resolve()
    except (OSError, RuntimeError):  # a symlink loop
        return None
    if real_parent != real_root and real_root not in real_parent.parents:
        return None
    return target


@dataclass(frozen=True)
class Record:
    """What a run wrote into one file: its size [bytes] and the SHA-256 of its content (hex)."""

    size: int
    sha256: str

    @classmethod
    def of_bytes(cls, data: bytes) -> Record:
        """The record of a file holding ``data``."""
        return cls(len(data), hashlib.sha256(data).hexdigest())


def file_record(path: Path) -> Record | None:
    """The record of the regular file at ``path`` (not followed if a symlink), or ``None`` if there is none."""
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        digest = hashlib.sha256()
        size = 0
        with path.open("rb") as f:
            while chunk := f.read(1 << 20):
                digest.update(chunk)
                size += len(chunk)
    except OSError:
        return None
    return Record(size, digest.hexdigest())


def _parse_records(raw: object, folder: Path) -> dict[str, Record | None]:
    out: dict[str, Record | None] = {}
    if not isinstance(raw, dict):
        return out
    for name, rec in raw.items():
        try:
            rel = check_relative(name, folder) if isinstance(name, str) else None
        except OutputError:
            rel = None  # a manifest entry that would leave the folder is never trusted
        if rel is None:
            continue
        size, sha = (rec.get("size"), rec.get("sha256")) if isinstance(rec, dict) else (None, None)
        valid = (
            isinstance(size, int)
            and not isinstance(size, bool)
            and size >= 0
            and isinstance(sha, str)
            and len(sha) == 64
            and all(c in "0123456789abcdef" for c in sha)
        )
        out[rel] = Record(size, sha) if valid else None  # type: ignore[arg-type]  # None: listed, never owned
    return out


@dataclass(frozen=True)
class Manifest:
    """What a run recorded about an output folder (``.dexmanip-manifest.json``).

    Attributes
    ----------
    complete
        ``True`` only if the run finished without an error.
    files
        The files the run wrote (relative POSIX paths), in the order written.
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
    _records: dict[str, Record | None] = field(default_factory=dict, repr=False, compare=False)

    def record(self, name: str) -> Record | None:
        """The record of ``name`` (``None`` if it is not listed, or listed without a valid record)."""
        return self._records.get(name)

    @property
    def records(self) -> dict[str, Record | None]:
        """Every listed name (files and stale) with its record, ``None`` where the manifest has no valid one."""
        return dict(self._records)


def read_manifest(folder: StrPath) -> Manifest | None:
    """The manifest of an output folder, or ``None`` if there is none or it cannot be read as one.

    Entries naming a path outside the folder are dropped; entries without a valid record (``null``, a
    malformed size or digest) are listed with the record ``None``, which owns nothing.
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


def manifest_text(*, complete: bool, run: str, files: Mapping[str, Record], stale: Mapping[str, Record | None]) -> str:
    """The JSON text of a manifest (see :class:`Manifest`), with this process as its ``pid``."""

    def records(items: Mapping[str, Record | None]) -> dict[str, dict[str, Any] | None]:
        return {k: None if r is None else {"size": r.size, "sha256": r.sha256} for k, r in items.items()}

    manifest = {
        "format": _MANIFEST_FORMAT,
        "version": 2,
        "complete": complete,
        "pid": os.getpid(),
        "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "run": run,
        "files": records(files),
        "stale": records(stale),
    }
    return json.dumps(manifest, indent=1) + "\n"


def is_complete(folder: StrPath) -> bool:
    """Whether the last run into ``folder`` finished cleanly and its files are there with the sizes it wrote.

    ``False`` for a folder without a (readable) manifest, a run that failed or is still going, or a listed
    file that is missing, has no valid record, is not a regular file inside the folder, or has another size.
    Contents are not hashed.
    """
    manifest = read_manifest(folder)
    if manifest is None or not manifest.complete:
        return False
    root = Path(folder)
    for name in manifest.files:
        rec = manifest.record(name)
        path = contained(root, name)
        try:
            st = os.lstat(path) if path is not None else None
        except OSError:
            return False
        if rec is None or st is None or not stat.S_ISREG(st.st_mode) or rec.size != st.st_size:
            return False
    return True
