"""Untrusted model expansion in a child process: the library never touches its caller's process.

Expanding a xacro file, checking a URDF with Pinocchio's parser and compiling an MJCF file with MuJoCo run
untrusted code paths (xacro's ``${...}`` expressions, native parsers) that may loop, allocate without end or
print to file descriptor 2. Each runs here in a fresh Python child (``python -I``, the parent's ``sys.path``),
whose budgets are its own:

- memory: the child caps its own address space (``RLIMIT_AS``) at its size after start-up plus
  :data:`MEMORY_BYTES`; an allocation past it is a ``MemoryError`` in the child;
- time: the parent waits at most ``seconds`` [s] from the moment the child reports it is ready (start-up and
  imports are not counted), then kills it;
- output: the child's stdout and stderr are pipes the parent reads (at most :data:`MAX_OUTPUT_BYTES`);
  what native parsers print comes back as lines, xacro's warnings are passed on to ``sys.stderr``.

The caller's resource limits, signal handlers, timers and file descriptors are never changed.

Confinement of an untrusted xacro file (``trusted=False``) is built into the child, not a scan of the text:

- the child's environment holds only ``PATH``, the locale and the library search path;
- xacro's own symbol tables and substitution handlers are replaced by confined versions before the file is
  read: ``load_yaml`` (every spelling reaches the same function: ``xacro.load_yaml``, an alias through a
  property, a name that Unicode normalisation folds to ``load_yaml``), ``xacro:include`` (also globbed and
  computed file names), ``$(find)`` (only folders among the allowed folders), ``$(env)`` / ``$(optenv)``
  (refused), ``$(cwd)`` (refused) and ``$(eval)`` (evaluated without builtins);
- an audit hook (:func:`sys.addaudithook`, which cannot be removed) refuses any file opened or listed
  outside the allowed folders, any write, and any process, socket or ``ctypes`` use.

A refusal is one line that names the file and the flag that lifts it (``--trust-model``); the content of a
refused file is never read.
"""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NoReturn, cast

from .child import NATIVE_MARK, READY_LINE, mesh_files

__all__ = [
    "MAX_OUTPUT_BYTES",
    "MEMORY_BYTES",
    "Compiled",
    "Expanded",
    "check_urdf",
    "compile_mjcf",
    "expand_xacro",
    "mesh_files",
]

MEMORY_BYTES = 2 * 2**30
"""Most memory [bytes] one expansion may take beyond the child's size after start-up (2 GiB)."""
MAX_OUTPUT_BYTES = 256 * 2**20
"""Most bytes a child may send back (the expanded text or the compiled model)."""
STARTUP_SECONDS = 120.0
"""Longest the child may take to start and import its libraries [s] (not part of the budget)."""

_ENV_KEPT = ("PATH", "LANG", "LC_ALL", "LC_CTYPE", "LD_LIBRARY_PATH", "DYLD_LIBRARY_PATH", "SYSTEMROOT", "TMPDIR")


@dataclass(frozen=True)
class Expanded:
    """What a child returned for a xacro file or a URDF text.

    Attributes
    ----------
    text
        The expanded URDF (for :func:`check_urdf`: ``""``).
    reads
        Files the expansion read (the xacro file, its includes and YAML files), resolved.
    native
        Lines Pinocchio's URDF parser printed while building the model from the text (``()`` unchecked).
    """

    text: str
    reads: tuple[str, ...]
    native: tuple[str, ...]


@dataclass(frozen=True)
class Compiled:
    """A MuJoCo model compiled in a child.

    Attributes
    ----------
    model
        The ``mujoco.MjModel``, as MuJoCo's compiler made it.
    reads
        The mesh files MuJoCo read for it (resolved as MuJoCo resolves them).
    """

    model: Any
    reads: tuple[str, ...]


# ---------------------------------------------------------------------------- the parent's side
def expand_xacro(
    path: Path,
    mappings: dict[str, str],
    *,
    label: str,
    roots: Sequence[Path],
    trusted: bool,
    seconds: float,
    check: bool = True,
) -> Expanded:
    """Expand ``path`` with xacro in a child, confined to ``roots`` unless ``trusted``.

    Parameters
    ----------
    path
        The xacro file.
    mappings
        xacro args (``name -> value``).
    label
        The model's name in messages.
    roots
        Folders the file may read (includes, YAML files, ``$(find)``), when not ``trusted``.
    trusted
        Lift the confinement and pass the environment on (``--trust-model``); the budgets stay.
    seconds
        Time budget of the expansion [s].
    check
        Also build a Pinocchio model from the result in the child and return what its parser printed.

    Raises
    ------
    ModelLoadError
        A refused read, a xacro error, or a budget exceeded (time or :data:`MEMORY_BYTES`), on one line.
    """
    request = {
        "kind": "xacro",
        "path": str(path),
        "mappings": mappings,
        "roots": [str(Path(r).resolve()) for r in roots],
        "trusted": trusted,
        "check": check,
    }
    header, _ = _run(request, label=label, seconds=seconds, what="xacro expansion")
    return Expanded(header["text"], tuple(header["reads"]), tuple(header["native"]))


def check_urdf(text: str, *, label: str, seconds: float) -> tuple[str, ...]:
    """The lines Pinocchio's URDF parser prints while it builds a model from ``text`` (run in a child)."""
    request = {"kind": "urdf", "text": text, "trusted": False, "roots": []}
    header, _ = _run(request, label=label, seconds=seconds, what="URDF check")
    return tuple(header["native"])


def compile_mjcf(path: Path, *, label: str, load_visuals: bool, seconds: float) -> Compiled:
    """Compile an MJCF file with MuJoCo in a child (see :mod:`dexmanip.hand.mjcf` for ``load_visuals``).

    Without ``load_visuals``, meshes that only visual geoms use are replaced by a small stand-in when nothing
    that reaches Pinocchio depends on them; should that fail in any way, the file is compiled as it is.

    Raises
    ------
    ModelLoadError
        MuJoCo's compile error on one line, or a budget exceeded.
    """
    import mujoco

    request = {"kind": "mjcf", "path": str(path), "load_visuals": load_visuals, "trusted": False, "roots": []}
    header, payload = _run(request, label=label, seconds=seconds, what="MJCF compile")
    model = mujoco.MjModel.from_binary_path("model.mjb", {"model.mjb": payload})
    return Compiled(model, tuple(header["reads"]))


def _child_env(trusted: bool) -> dict[str, str]:
    if trusted:
        return dict(os.environ)
    return {k: os.environ[k] for k in _ENV_KEPT if k in os.environ}


def _run(request: dict[str, Any], *, label: str, seconds: float, what: str) -> tuple[dict[str, Any], bytes]:
    """Run ``request`` in a fresh child; its header (a dict) and payload, or a one-line ModelLoadError."""
    paths = [p for p in sys.path if p]
    boot = f"import sys; sys.path[:0] = {paths!r}; from dexmanip.sandbox.child import run_child; run_child()"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-I", "-c", boot],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=_child_env(bool(request.get("trusted"))),
            bufsize=0,
            close_fds=True,
        )
    except OSError as exc:  # no usable sys.executable (an embedded interpreter), no processes left
        _fail(f"{label}: {what} needs a child Python process, which could not start: {exc.strerror or exc}")
    try:
        try:
            cast(IO[bytes], proc.stdin).write(json.dumps({**request, "memory": MEMORY_BYTES}).encode() + b"\n")
            cast(IO[bytes], proc.stdin).close()
        except BrokenPipeError:
            pass
        out, err, late = _collect(proc, seconds)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    warnings, _, native = err.decode("utf-8", "replace").partition(NATIVE_MARK)
    if late:
        _fail(
            f"{label}: {what} took longer than {seconds:g} s (the budget; raise it with dexmanip "
            "--max-xacro-seconds S, or ModelPolicy(xacro_seconds=S))"
        )
    if len(out) > MAX_OUTPUT_BYTES:
        _fail(f"{label}: {what} gave more than {MAX_OUTPUT_BYTES // 2**20} MiB of output (the budget)")
    first, _, payload = out.partition(b"\n")
    try:
        header = json.loads(first)
    except ValueError:
        last = [ln.strip() for ln in (warnings + native).splitlines() if ln.strip()][-1:]
        code = proc.returncode
        why = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
        _fail(f"{label}: {what} failed: the child process {why}{': ' + last[0][:200] if last else ''}")
    if not header.get("ok"):
        message = header.get("message", "")
        if header.get("error") == "memory":
            gib = MEMORY_BYTES / 2**30
            _fail(f"{label}: {what} needed more than {gib:g} GiB of memory (the budget){message}")
        _fail(f"{label}: {message}")
    for line in warnings.splitlines()[:20]:  # xacro's own warnings: the caller's to see (the error says enough)
        if line.strip():
            print(line, file=sys.stderr)
    header["native"] = [ln.strip() for ln in native.splitlines() if ln.strip()]
    return header, payload


def _collect(proc: subprocess.Popen[bytes], seconds: float) -> tuple[bytes, bytes, bool]:
    """Read the child's stdout and stderr until it ends: (stdout after the ready line, stderr, timed out)."""
    out, err = bytearray(), bytearray()
    ready = False
    deadline = time.monotonic() + STARTUP_SECONDS
    with selectors.DefaultSelector() as sel:
        sel.register(cast(IO[bytes], proc.stdout), selectors.EVENT_READ, out)
        sel.register(cast(IO[bytes], proc.stderr), selectors.EVENT_READ, err)
        while sel.get_map():
            left = deadline - time.monotonic()
            if left <= 0:
                proc.kill()
                return bytes(out), bytes(err), ready
            for key, _ in sel.select(left):
                chunk = os.read(key.fd, 1 << 16)
                if not chunk:
                    sel.unregister(key.fileobj)
                    continue
                buf = key.data
                if buf is err and len(err) > 1 << 20:  # a flood on stderr: keep the first MiB
                    continue
                buf.extend(chunk)
                if buf is out and not ready and out.startswith(READY_LINE):
                    del out[: len(READY_LINE)]
                    ready = True
                    deadline = time.monotonic() + seconds
                if len(out) > MAX_OUTPUT_BYTES:
                    proc.kill()
                    return bytes(out), bytes(err), False
    return bytes(out), bytes(err), False


def _fail(message: str) -> NoReturn:
    from ..errors import ModelLoadError

    raise ModelLoadError(" ".join(message.split()))
