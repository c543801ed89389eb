"""Expanding model files through the expansion cache: xacro, URDF checks and MJCF compiles.

Each function does one kind of expansion, in the sandbox's child process (:mod:`dexmanip.sandbox`) or, for a
built-in hand, in this process, unless :data:`~dexmanip.hand.cache.EXPANSION_CACHE` holds the result of the
same request whose inputs are unchanged (a digest of every file it read): then no child process starts, and
the result, the files it read (:func:`~dexmanip.untrusted.note_reads`) and xacro's warnings are the ones the
expansion gave. With ``cache=False`` the expansion always runs and nothing is stored.

Never cached: the xacro expansion of a trusted model file (``--trust-model``: it may read the environment and
any file, which no key covers) and an MJCF file that names a file :func:`check_mjcf_text` cannot account for;
failures (their error comes again, from a child, each time).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..sandbox import Compiled, check_urdf, compile_mjcf, expand_xacro
from ..untrusted import note_reads
from .cache import EXPANSION_CACHE
from .mjcf_text import check_mjcf_text

__all__ = ["check_urdf_text", "compile_mjcf_file", "expand_builtin", "expand_model"]

_XACRO_LOCK = threading.Lock()  # xacro keeps its state in module globals (the built-in hands' expansion)


def expand_builtin(path: Path, mappings: Mapping[str, str], *, cache: bool) -> str:
    """The URDF one of dexmanip's own xacro files expands to, in this process (xacro's globals under a lock)."""
    request = {"kind": "builtin-xacro", "path": str(path.resolve()), "mappings": dict(mappings), **_libs("xacro")}
    hit = EXPANSION_CACHE.get(request) if cache else None
    if hit is not None:
        note_reads(hit.result["reads"])
        return str(hit.result["text"])
    import xacro

    since = time.time()
    with _XACRO_LOCK:  # xacro's own exceptions pass (the caller words them)
        doc = xacro.process_file(str(path), mappings=dict(mappings))
        reads = [str(Path(f).resolve()) for f in xacro.all_includes]
    note_reads(reads)
    text = str(doc.toxml())
    if cache:
        files = [str(path.resolve()), *reads]
        EXPANSION_CACHE.put(request, {"text": text, "reads": reads}, files=files, since=since)
    return text


def expand_model(
    path: Path,
    label: str,
    mappings: Mapping[str, str],
    roots: Sequence[Path],
    *,
    trusted: bool,
    seconds: float,
    cache: bool,
) -> tuple[str, tuple[str, ...]]:
    """A model file's xacro expansion in the sandbox (:func:`dexmanip.sandbox.expand_xacro`, checked).

    Returns the URDF text and what Pinocchio's URDF parser printed for it.
    """
    resolved_roots = [str(Path(r).resolve()) for r in roots]
    request = {
        "kind": "xacro",
        "path": str(path.resolve()),
        "mappings": dict(mappings),
        "roots": resolved_roots,
        "cwd": _cwd(),
        **_libs("xacro", "pinocchio"),
    }
    cache = cache and not trusted
    hit = EXPANSION_CACHE.get(request) if cache else None
    if hit is not None:
        for line in hit.result["warnings"]:
            print(line, file=sys.stderr)
        note_reads(hit.result["reads"])
        return str(hit.result["text"]), tuple(hit.result["native"])
    since = time.time()
    expanded = expand_xacro(path, dict(mappings), label=label, roots=roots, trusted=trusted, seconds=seconds)
    note_reads(expanded.reads)  # inputs, never outputs
    if cache:
        result = {
            "text": expanded.text,
            "reads": list(expanded.reads),
            "native": list(expanded.native),
            "warnings": list(expanded.warnings),
        }
        files = [*expanded.opened, *expanded.reads]
        folders, finds = expanded.listed, expanded.finds
        EXPANSION_CACHE.put(request, result, files=files, folders=folders, finds=finds, since=since)
    return expanded.text, expanded.native


def check_urdf_text(text: str, label: str, *, seconds: float, cache: bool) -> tuple[str, ...]:
    """What Pinocchio's URDF parser prints for ``text`` (:func:`dexmanip.sandbox.check_urdf`), cached by its digest."""
    request = {"kind": "urdf", "text_sha256": hashlib.sha256(text.encode()).hexdigest(), **_libs("pinocchio")}
    hit = EXPANSION_CACHE.get(request) if cache else None
    if hit is not None:
        return tuple(hit.result["native"])
    native = check_urdf(text, label=label, seconds=seconds)
    if cache:
        EXPANSION_CACHE.put(request, {"native": list(native)})
    return native


def compile_mjcf_file(path: Path, label: str, *, load_visuals: bool, seconds: float, cache: bool) -> Compiled:
    """An MJCF file checked as text (:func:`check_mjcf_text`), then compiled (:func:`dexmanip.sandbox.compile_mjcf`).

    The compiled model comes from the cache when the file, its includes and every asset file it names are
    unchanged.
    """
    files = check_mjcf_text(path, label)
    request = {"kind": "mjcf", "path": str(path.resolve()), "load_visuals": load_visuals, **_libs("mujoco")}
    cache = cache and files is not None
    hit = EXPANSION_CACHE.get(request) if cache else None
    if hit is not None:
        import mujoco

        model = mujoco.MjModel.from_binary_path("model.mjb", {"model.mjb": hit.payload})
        warned = tuple(hit.result.get("warnings", ()))
        return Compiled(model, tuple(hit.result["reads"]), hit.payload, warned)
    since = time.time()
    compiled = compile_mjcf(path, label=label, load_visuals=load_visuals, seconds=seconds)
    if cache and files is not None:
        reads = list(compiled.reads)
        files = [*files, *reads]
        result = {"reads": reads, "warnings": list(compiled.warnings)}
        EXPANSION_CACHE.put(request, result, files=files, payload=compiled.payload, since=since)
    return compiled


@functools.cache
def _library(name: str) -> list[Any]:
    """A library's identity without importing it: its file, size and modification time."""
    try:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        st = os.stat(origin) if origin else None
    except (ImportError, ValueError, OSError):
        return [name]
    return [origin, st.st_size, st.st_mtime_ns] if st is not None else [name]


def _libs(*names: str) -> dict[str, list[Any]]:
    return {f"lib:{n}": _library(n) for n in names}


def _cwd() -> str:
    try:
        return os.getcwd()
    except OSError:
        return os.sep
