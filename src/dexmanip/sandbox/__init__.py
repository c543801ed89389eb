"""Untrusted model expansion in a child process: the library never touches its caller's process.

Expanding a xacro file, checking a URDF with Pinocchio's parser and compiling an MJCF file with MuJoCo run
untrusted code paths (xacro's ``${...}`` expressions, native parsers) that may loop, allocate without end or
print to file descriptor 2. Each runs in a *worker*: a fresh ``fork`` of a *zygote*, one long-lived child
Python (``python -I`` with the parent's ``sys.path``, started on first use or by :func:`prestart`; see
:mod:`dexmanip.sandbox.child`) that has imported xacro, Pinocchio and MuJoCo once, so a worker starts in
milliseconds. The budgets are the worker's own:

- memory: the worker caps its own address space (``RLIMIT_AS``) at its size after the fork plus
  :data:`MEMORY_BYTES`; an allocation past it is a ``MemoryError`` in the worker;
- time: the zygote waits at most ``seconds`` [s] from the moment the worker reports it is ready, then kills
  it (``SIGKILL``: a loop in native code ends too); the worker's own ``alarm`` is a backstop;
- output: the worker's stdout and stderr are pipes (at most :data:`MAX_OUTPUT_BYTES`); what native parsers
  print comes back as lines, xacro's warnings are passed on to ``sys.stderr``.

The zygote is no child of the caller (a short-lived launcher forks it and exits), so the caller's
``os.wait`` and ``SIGCHLD`` handler never see it. The caller holds one file descriptor for it, a socket
that programs it runs do not inherit; the zygote ends when that socket closes: at exit, or when the caller
ends in any way. Expansions from several threads take turns (one lock); a process forked from the caller
closes its copy of the socket and starts its own zygote; a zygote that died is replaced at the next load.

The caller's resource limits, signal handlers, timers and file descriptors are never changed.

Confinement of an untrusted xacro file (``trusted=False``) is built into the worker, not a scan of the text:

- the worker's environment holds only ``PATH``, the locale and the library search path (a trusted model's
  worker gets the caller's environment);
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

import atexit
import contextlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from .child import NATIVE_MARK, STARTUP_SECONDS, mesh_files

__all__ = [
    "MAX_OUTPUT_BYTES",
    "MEMORY_BYTES",
    "Compiled",
    "Expanded",
    "check_urdf",
    "compile_mjcf",
    "expand_xacro",
    "mesh_files",
    "prestart",
    "print_mujoco_warnings",
]

MEMORY_BYTES = 2 * 2**30
"""Most memory [bytes] one expansion may take beyond the child's size after start-up (2 GiB)."""
MAX_OUTPUT_BYTES = 256 * 2**20
"""Most bytes a child may send back (the expanded text or the compiled model)."""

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
    warnings
        xacro's own warnings (already passed on to ``sys.stderr``).
    opened, listed, finds
        What a confined expansion depended on (empty for a trusted one): every file it opened and folder it
        listed (resolved), and its ``$(find)`` lookups as (package, allowed folders, folder found).
    """

    text: str
    reads: tuple[str, ...]
    native: tuple[str, ...]
    warnings: tuple[str, ...] = ()
    opened: tuple[str, ...] = ()
    listed: tuple[str, ...] = ()
    finds: tuple[tuple[str, tuple[str, ...], str], ...] = ()


@dataclass(frozen=True)
class Compiled:
    """A MuJoCo model compiled in a child.

    Attributes
    ----------
    model
        The ``mujoco.MjModel``, as MuJoCo's compiler made it.
    reads
        The mesh files MuJoCo read for it (resolved as MuJoCo resolves them).
    payload
        The model as MuJoCo saved it (``mj_saveModel``: an MJB), from which ``model`` was loaded.
    warnings
        MuJoCo's compile warnings (at most 20), kept by the child; printed once the hand is built.
    """

    model: Any
    reads: tuple[str, ...]
    payload: bytes = b""
    warnings: tuple[str, ...] = ()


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
    finds = tuple((str(p), tuple(str(r) for r in roots), str(f)) for p, roots, f in header.get("finds", []))
    return Expanded(
        header["text"],
        tuple(header["reads"]),
        tuple(header["native"]),
        warnings=tuple(header["warnings"]),
        opened=tuple(header.get("opened", [])),
        listed=tuple(header.get("listed", [])),
        finds=finds,
    )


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
    prestart("mjcf")  # the child starts (and imports MuJoCo) while this process imports MuJoCo too
    import mujoco

    request = {"kind": "mjcf", "path": str(path), "load_visuals": load_visuals, "trusted": False, "roots": []}
    header, payload = _run(request, label=label, seconds=seconds, what="MJCF compile")
    model = mujoco.MjModel.from_binary_path("model.mjb", {"model.mjb": payload})
    return Compiled(model, tuple(header["reads"]), payload, tuple(header.get("mujoco_warnings", ())))


def print_mujoco_warnings(lines: Sequence[str], label: str) -> None:
    """MuJoCo's compile warnings of a hand that loaded, one line each on stderr (as xacro's are).

    Printed once the hand is built (:func:`dexmanip.hand.load_hand`), so a model refused after MuJoCo
    compiled it gives its one-line error alone.
    """
    for line in lines:
        print(f"{label}: MuJoCo warning: {' '.join(str(line).split())}", file=sys.stderr)


def prestart(*kinds: str) -> None:
    """Start the sandbox's child now, without waiting for it, if it is not running yet.

    It then imports what requests of ``kinds`` (``"xacro"``, ``"urdf"``, ``"mjcf"``) need while this
    process goes on with its own work; the next request waits for it to be ready. Nothing else changes:
    the child is the one the next request would have started (see the module docstring).
    """
    if not hasattr(os, "fork"):
        return
    with _ZYGOTE.lock:
        if not _ZYGOTE.alive():
            _ZYGOTE.stop()
            with contextlib.suppress(OSError):  # the next request names the failure
                _ZYGOTE.launch(kinds)


def _run(request: dict[str, Any], *, label: str, seconds: float, what: str) -> tuple[dict[str, Any], bytes]:
    """Run ``request`` in a fresh worker; its header (a dict) and payload, or a one-line ModelLoadError."""
    env = dict(os.environ) if request.get("trusted") else {k: os.environ[k] for k in _ENV_KEPT if k in os.environ}
    full = {
        **request,
        "memory": MEMORY_BYTES,
        "seconds": seconds,
        "max_output": MAX_OUTPUT_BYTES,
        "env": env,
        "cwd": _cwd(),
        "sys_path": [p for p in sys.path if p],
    }
    with _ZYGOTE.lock:
        out, err, late, code = _ZYGOTE.ask(full, label=label, what=what, seconds=seconds)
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
        why = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
        _fail(f"{label}: {what} failed: the child process {why}{': ' + last[0][:200] if last else ''}")
    if not header.get("ok"):
        message = header.get("message", "")
        if header.get("error") == "memory":
            gib = MEMORY_BYTES / 2**30
            _fail(f"{label}: {what} needed more than {gib:g} GiB of memory (the budget){message}")
        _fail(f"{label}: {message}")
    header["warnings"] = [line for line in warnings.splitlines()[:20] if line.strip()]
    for line in header["warnings"]:  # xacro's own warnings: the caller's to see (the error says enough)
        print(line, file=sys.stderr)
    header["native"] = [ln.strip() for ln in native.splitlines() if ln.strip()]
    return header, payload


class _Zygote:
    """The parent's link to the zygote (see :func:`dexmanip.sandbox.child.serve`): one socket, no child.

    Started on first use and kept for the life of the process: the zygote ends when the socket closes (at
    :meth:`stop`, at exit, or when this process ends in any way). The socket is the only file descriptor
    this process holds for it; it is not inherited by programs this process runs, and a process forked
    from this one closes its copy (:meth:`forget`) and starts its own zygote. A dead zygote is noticed
    before a request and replaced. Used under :attr:`lock`.
    """

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.sock: socket.socket | None = None
        self.pid = 0
        """The zygote's process id (0: none)."""
        self.group = 0
        """The process group of the zygote and its workers."""
        self.inode = (0, 0)
        """The socket's (device, inode): whether its descriptor still is the socket."""
        self.launcher: subprocess.Popen[bytes] | None = None
        """The launcher of a zygote launched but not yet waited for (:meth:`launch`)."""

    def launch(self, preload: Sequence[str] = ()) -> None:
        """Start the launcher of a zygote that first imports what requests of the kinds ``preload`` need.

        Does not wait: :meth:`_start` (at the next request) waits for the zygote's first line. A launch that
        fails (OSError) leaves nothing behind.
        """
        paths = [p for p in sys.path if p]
        serve = f"from dexmanip.sandbox.child import serve; serve({list(preload)!r})"
        boot = f"import sys; sys.path[:0] = {paths!r}; {serve}"
        env = {k: os.environ[k] for k in _ENV_KEPT if k in os.environ}
        env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")  # a single-threaded zygote forks safely
        env["MUJOCO_GL"] = "disable"  # the child compiles, never renders: MuJoCo imports no GL library
        ours, theirs = socket.socketpair()
        stat = os.fstat(ours.fileno())
        self.inode = (stat.st_dev, stat.st_ino)
        try:
            with theirs:
                self.launcher = subprocess.Popen(
                    [sys.executable, "-I", "-c", boot],
                    stdin=theirs.fileno(),
                    stdout=theirs.fileno(),
                    stderr=subprocess.DEVNULL,
                    env=env,
                    close_fds=True,
                    start_new_session=True,  # no terminal signals (Ctrl-C) to the zygote and its workers
                )
        except BaseException:  # an interrupt too: no socket is left behind
            ours.close()
            self.launcher = None
            raise
        self.sock, self.group = ours, self.launcher.pid

    def _start(self, label: str, what: str) -> socket.socket:
        """The socket of a zygote that is ready: the one launched (:meth:`launch`), or a new one."""
        if not hasattr(os, "fork"):
            _fail(f"{label}: {what} needs os.fork (a POSIX system) for its sandbox process")
        try:
            if self.launcher is None:
                self.launch()
            launcher, ours = self.launcher, self.sock
            if launcher is None or ours is None:
                raise EOFError
            launcher.wait()  # it forks the zygote and exits at once
            self.launcher = None
            hello = json.loads(_Reader(ours, time.monotonic() + STARTUP_SECONDS).line())
            self.pid = int(hello["pid"])
        except BaseException as exc:  # an interrupt too: no socket or zygote is left behind
            self.stop(kill=True)
            if not isinstance(exc, (OSError, ValueError, KeyError, EOFError)):
                raise
            if isinstance(exc, TimeoutError):
                why = f"it did not answer within {STARTUP_SECONDS:g} s"
            elif isinstance(exc, OSError) and exc.strerror:
                why = exc.strerror
            else:
                why = "it ended at once"
            _fail(f"{label}: {what} needs a child Python process, which could not start: {why}")
        return ours

    def alive(self) -> bool:
        """Whether the zygote of this process is there and waiting (a dead one's socket reads as ended).

        A zygote launched and not yet ready counts as alive (:meth:`_start` finds out).
        """
        if self.sock is not None and self.launcher is not None:
            return True
        if self.sock is None or self.pid == 0:
            return False
        if not self._owned(self.sock):  # the caller closed it (os.closerange)
            self.stop()
            return False
        readable = select.select([self.sock], [], [], 0)[0]
        return not readable  # between requests the zygote sends nothing: readable means it ended

    def _owned(self, sock: socket.socket) -> bool:
        """Whether the socket's descriptor is still the socket (not closed, nor another file by now)."""
        try:
            stat = os.fstat(sock.fileno())
        except OSError:
            return False
        return (stat.st_dev, stat.st_ino) == self.inode

    def _drop(self, sock: socket.socket) -> None:
        if self._owned(sock):
            sock.close()
        else:  # the number may be another file of the caller's by now: leave it alone
            sock.detach()

    def stop(self, kill: bool = False) -> None:
        """Close the socket (the zygote ends at that); ``kill`` a live zygote and its worker at once."""
        sock, group, self.sock, self.pid, self.group = self.sock, self.group, None, 0, 0
        launcher, self.launcher = self.launcher, None
        if sock is not None:
            self._drop(sock)
        if kill and group:
            with contextlib.suppress(OSError):
                os.killpg(group, signal.SIGKILL)
        if launcher is not None:  # launched, never waited for: reaped here (it exits once it has forked)
            with contextlib.suppress(OSError, subprocess.TimeoutExpired):
                launcher.wait(timeout=STARTUP_SECONDS)

    def forget(self) -> None:
        """In a process just forked from this one: drop the copy of the socket (the zygote is the parent's)."""
        self.lock = threading.Lock()  # another thread may have held it at the fork
        if self.launcher is not None:  # the parent's child, not this process's to wait for
            self.launcher.returncode = 0
        sock, self.sock, self.pid, self.group, self.launcher = self.sock, None, 0, 0, None
        if sock is not None:
            self._drop(sock)  # this copy only: the parent's link stays open

    def ask(self, request: dict[str, Any], *, label: str, what: str, seconds: float) -> tuple[bytes, bytes, bool, int]:
        """One worker's (stdout, stderr, timed out, exit code) for ``request``."""
        if not self.alive():
            self.stop()
        sock = self.sock if self.sock is not None and self.launcher is None else self._start(label, what)
        done, alive = False, True
        try:
            sock.sendall(json.dumps(request).encode() + b"\n")
            reader = _Reader(sock, time.monotonic() + STARTUP_SECONDS + seconds + 60)
            frame = json.loads(reader.line())
            if "error" in frame:
                done = True
                _fail(f"{label}: {what} failed: {frame['error']}")
            out, err = reader.exactly(int(frame["out"])), reader.exactly(int(frame["err"]))
            done = True
            return out, err, bool(frame["late"]), int(frame["code"])
        except (OSError, ValueError, KeyError, EOFError, TimeoutError) as exc:
            alive = isinstance(exc, (TimeoutError, ValueError, KeyError))
            why = "stopped answering" if isinstance(exc, TimeoutError) else "ended unexpectedly"
            _fail(f"{label}: {what} failed: the sandbox process {why}")
        finally:
            if not done:  # a frame half read, an interrupt, a dead or stuck zygote: the next request starts anew
                self.stop(kill=alive)


class _Reader:
    """Reads from the zygote's socket until a deadline (TimeoutError past it, EOFError at its end)."""

    def __init__(self, sock: socket.socket, deadline: float) -> None:
        self.sock = sock
        self.deadline = deadline
        self.buffer = bytearray()

    def _fill(self) -> None:
        left = self.deadline - time.monotonic()
        if left <= 0 or not select.select([self.sock], [], [], left)[0]:
            raise TimeoutError
        chunk = self.sock.recv(1 << 20)
        if not chunk:
            raise EOFError
        self.buffer.extend(chunk)

    def line(self) -> bytes:
        """The next line (without its newline)."""
        while b"\n" not in self.buffer:
            self._fill()
        line, _, rest = bytes(self.buffer).partition(b"\n")
        self.buffer = bytearray(rest)
        return line

    def exactly(self, n: int) -> bytes:
        """The next ``n`` bytes."""
        while len(self.buffer) < n:
            self._fill()
        data = bytes(self.buffer[:n])
        del self.buffer[:n]
        return data


_ZYGOTE = _Zygote()
atexit.register(_ZYGOTE.stop)
os.register_at_fork(after_in_child=_ZYGOTE.forget)


def _cwd() -> str:
    """The caller's working folder, which the worker takes ("/" if it was removed)."""
    try:
        return os.getcwd()
    except OSError:
        return os.sep


def _fail(message: str) -> NoReturn:
    from ..errors import ModelLoadError

    raise ModelLoadError(" ".join(message.split()))
