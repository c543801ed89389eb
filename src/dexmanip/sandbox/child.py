"""The sandbox's side of :mod:`dexmanip.sandbox`: the zygote and its workers (a request in, a frame out).

Run as ``python -I -c "...; from dexmanip.sandbox.child import serve; serve()"``: a zygote that forks one
worker per request (:func:`serve`). This module imports only the standard library at the top (xacro,
Pinocchio or MuJoCo when a request first needs them), so that the zygote starts fast. What it confines,
and how, is described in :mod:`dexmanip.sandbox`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import selectors
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

__all__ = [
    "NATIVE_MARK",
    "READY_LINE",
    "RECORD",
    "STARTUP_SECONDS",
    "Refused",
    "collect",
    "find_package",
    "mesh_files",
    "serve",
]

NATIVE_MARK = "\x1fdexmanip-native\x1f"
"""Written to stderr before Pinocchio's parser runs: what follows it is the parser's output."""
READY_LINE = b"ready\n"
"""Written to stdout once the worker has set its limits and confinement (its time budget starts)."""
STARTUP_SECONDS = 120.0
"""Longest a worker may take to set itself up [s] (not part of the budget)."""


class Refused(Exception):
    """A read, environment access or operation an untrusted model may not make (raised in the child)."""


def serve(preload: Sequence[str] = ()) -> None:
    """The zygote's main: fork a worker for each request line on fd 0 and answer one frame on fd 1.

    Started by the parent with fd 0 and fd 1 on one socket (its only link to the parent) and stderr on
    ``/dev/null``, the process first forks and its first half exits: the zygote is no child of the caller
    (nothing for the caller's ``os.wait`` or ``SIGCHLD`` handler to see). It then writes ``{"pid": n}`` and
    serves until the socket ends, which is when the parent closes it or ends. The libraries a request
    needs (xacro, Pinocchio, MuJoCo) are imported once, here, so that a worker, a ``fork`` of the zygote,
    starts in milliseconds. A frame is a JSON line ``{"out": n, "err": m, "late": bool, "code": int}``
    followed by the worker's n bytes of stdout (after its ready line) and m bytes of stderr, or a JSON line
    ``{"error": "..."}`` when no worker could run. The zygote times the worker (``seconds`` from its ready
    line) and kills it past that; the worker has its own ``SIGALRM`` as a backstop. ``preload``: kinds of
    request (``"xacro"``, ``"urdf"``, ``"mjcf"``) whose libraries are imported at once, before the first
    request comes (see :func:`dexmanip.sandbox.prestart`).
    """
    if os.fork():
        os._exit(0)
    stdin = os.fdopen(0, "rb")
    try:
        _write_all(1, json.dumps({"pid": os.getpid()}).encode() + b"\n")
        for kind in preload:
            with contextlib.suppress(Exception):  # a request of that kind will say what is missing
                _preload(kind, True)
        for line in stdin:
            try:
                frame, data = _serve_one(json.loads(line))
            except Exception as exc:  # a bug or an odd request: say so, keep serving
                frame, data = {"error": f"the sandbox failed: {type(exc).__name__}: {_first_line(exc)[:300]}"}, b""
            _write_all(1, json.dumps(frame).encode() + b"\n" + data)
    except OSError:  # the parent is gone
        pass
    os._exit(0)


def _serve_one(request: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
    """Run ``request`` in a fresh worker: the frame (see :func:`serve`) and the worker's stdout and stderr."""
    sys.path[:0] = [p for p in request["sys_path"] if p not in sys.path]  # the caller's, as it is now
    try:
        _preload(request["kind"], bool(request.get("check")))
    except Exception as exc:
        return {"error": f"the sandbox could not import what it needs: {_first_line(exc)[:300]}"}, b""
    try:
        out_r, out_w = os.pipe()
        try:
            err_r, err_w = os.pipe()
        except OSError:
            os.close(out_r)
            os.close(out_w)
            raise
    except OSError as exc:
        return {"error": f"no worker process could start (no pipe: {exc.strerror or exc})"}, b""
    try:
        pid = os.fork()
    except OSError as exc:
        for fd in (out_r, out_w, err_r, err_w):
            os.close(fd)
        return {"error": f"no worker process could start: {exc.strerror or exc}"}, b""
    if pid == 0:  # the worker
        code = 1
        try:
            os.close(out_r)
            os.close(err_r)
            null = os.open(os.devnull, os.O_RDONLY)
            os.dup2(null, 0)
            os.dup2(out_w, 1)
            os.dup2(err_w, 2)
            for fd in (null, out_w, err_w):
                os.close(fd)
            _work(request)
            sys.stderr.flush()
            code = 0
        finally:
            os._exit(code)
    os.close(out_w)
    os.close(err_w)

    def kill() -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)

    try:
        out, err, late = collect(out_r, err_r, kill, float(request["seconds"]), int(request["max_output"]))
    finally:
        os.close(out_r)
        os.close(err_r)
        kill()  # it answered or its time is up: nothing more of it is read
        code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    return {"out": len(out), "err": len(err), "late": late, "code": code}, out + err


def collect(
    out_fd: int, err_fd: int, kill: Callable[[], None], seconds: float, max_output: int
) -> tuple[bytes, bytes, bool]:
    """Read a worker's stdout and stderr until both end: (stdout after the ready line, stderr, timed out).

    The worker has :data:`STARTUP_SECONDS` to write its ready line, then ``seconds``; past either, or past
    ``max_output`` bytes of stdout, ``kill`` is called. At most 1 MiB of stderr is kept.
    """
    out, err = bytearray(), bytearray()
    ready = False
    deadline = time.monotonic() + STARTUP_SECONDS
    with selectors.DefaultSelector() as sel:
        sel.register(out_fd, selectors.EVENT_READ, out)
        sel.register(err_fd, selectors.EVENT_READ, err)
        while sel.get_map():
            left = deadline - time.monotonic()
            if left <= 0:
                kill()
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
                if len(out) > max_output:
                    kill()
                    return bytes(out), bytes(err), False
    return bytes(out), bytes(err), False


def _preload(kind: str, check: bool) -> None:
    """Import, in the zygote, what a request of ``kind`` needs (before any audit hook; once)."""
    if kind in ("xacro", "urdf"):
        import xml.dom.expatbuilder
        import xml.etree.ElementPath
        import xml.etree.ElementTree  # noqa: F401

        import xacro
        import xacro.substitution_args  # noqa: F401
        import yaml  # noqa: F401 - load_yaml imports it lazily

        if kind == "urdf" or check:
            import pinocchio  # noqa: F401
    else:
        import mujoco  # noqa: F401
        import numpy  # noqa: F401


def _work(request: dict[str, Any]) -> None:
    """The worker: set its limits, environment and confinement, say it is ready, answer on stdout."""
    kind = request["kind"]
    signal.signal(signal.SIGALRM, signal.SIG_DFL)  # the worker's own backstop, should the zygote be gone
    signal.alarm(int(STARTUP_SECONDS + float(request["seconds"])) + 1)
    with contextlib.suppress(OSError):
        os.chdir(request["cwd"])  # the caller's, now: a relative path or $(cwd) means what it means there
    roots = [os.path.realpath(r) for r in request["roots"]]
    _limit_memory(int(request["memory"]))
    os.environ.clear()
    os.environ.update(request["env"])  # the caller's for a trusted model, else PATH and the locale only
    if kind == "xacro" and not request["trusted"]:
        _confine_xacro(roots)
        sys.addaudithook(_audit_hook(roots))
    os.write(1, READY_LINE)
    payload = b""
    try:
        if kind == "xacro":
            header, payload = _child_xacro(request)
        elif kind == "urdf":
            _native_check(request["text"])
            header = {"ok": True, "reads": []}
        else:
            header, payload = _child_mjcf(request)
    except BaseException as exc:
        header = _answer_error(kind, exc)
        payload = b""
    _write_all(1, json.dumps(header).encode() + b"\n" + payload)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _limit_memory(extra: int) -> None:
    try:
        import resource

        with open("/proc/self/statm") as fh:
            current = int(fh.read().split()[0]) * resource.getpagesize()
        hard = resource.getrlimit(resource.RLIMIT_AS)[1]
        cap = current + extra if hard == resource.RLIM_INFINITY else min(current + extra, hard)
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ImportError, OSError, ValueError):  # not Linux: the time budget still holds
        pass


def _answer_error(kind: str, exc: BaseException) -> dict[str, Any]:
    chain = list(_causes(exc))
    refused = next((e for e in chain if isinstance(e, Refused)), None)
    if refused is not None:
        return {"ok": False, "error": "refused", "message": str(refused)}
    if any(isinstance(e, MemoryError) for e in chain):
        detail = _first_line(exc) if not isinstance(exc, MemoryError) else ""
        return {"ok": False, "error": "memory", "message": f": {detail[:300]}" if detail else ""}
    if any(isinstance(e, RecursionError) for e in chain):
        return {"ok": False, "error": "failed", "message": "xacro failed: macros nested too deeply"}
    if kind == "mjcf":
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        text = "; ".join(lines) or type(exc).__name__
        return {"ok": False, "error": "failed", "message": f"MuJoCo could not compile the model: {text}"}
    return {"ok": False, "error": "failed", "message": f"xacro failed: {_first_line(exc)[:300]}"}


def _causes(exc: BaseException) -> list[BaseException]:
    """``exc`` and the exceptions behind it (``__cause__``, ``__context__``, xacro's ``exc``), each once."""
    out: list[BaseException] = []
    todo: list[BaseException] = [exc]
    while todo:
        e = todo.pop()
        if any(e is seen for seen in out):
            continue
        out.append(e)
        todo.extend(x for x in (e.__cause__, e.__context__, getattr(e, "exc", None)) if isinstance(x, BaseException))
    return out


def _first_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


def _inside(path: str | bytes | os.PathLike[Any], roots: Sequence[str]) -> bool:
    real = os.path.realpath(os.fsdecode(path))
    return any(real == r or real.startswith(r.rstrip(os.sep) + os.sep) for r in roots)


def _refuse(what: str, target: object) -> NoReturn:
    shown = repr(str(target)[:200])
    raise Refused(
        f"{what} {shown} is outside the model's folder and the package folders; pass --trust-model "
        "(trust_model=True) if you trust this file"
    )


#: Audit events an untrusted xacro expansion may not raise: processes, sockets, ctypes, changes to files.
_FORBIDDEN_EVENTS = tuple(
    "subprocess. socket. ctypes. os.system os.exec os.posix_spawn os.spawn os.fork os.kill os.putenv "
    "os.unsetenv os.remove os.rename os.rmdir os.mkdir os.chmod os.chown os.link os.symlink os.truncate "
    "os.chdir shutil. urllib. http. webbrowser. sys._getframe object.__getattr__".split()
)


def _audit_hook(roots: Sequence[str]) -> Any:
    """An audit hook that refuses what an untrusted model may not do (see the module docstring)."""
    writes = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND

    def hook(event: str, args: tuple[Any, ...]) -> None:
        if event == "open":
            path, mode, flags = (*args, None, None, None)[:3]
            if path is None or isinstance(path, int):
                return
            writing = isinstance(mode, str) and any(c in mode for c in "wax+")
            if writing or (isinstance(flags, int) and flags & writes):
                raise Refused(f"writing {str(path)[:200]!r} is not allowed while an untrusted model loads")
            if not _inside(path, roots):
                _refuse("reading", path)
            RECORD["opened"].append(os.path.realpath(os.fsdecode(path)))
        elif event in ("os.listdir", "os.scandir", "glob.glob", "glob.glob/2"):
            path = args[0] if args and args[0] is not None else "."
            if not isinstance(path, int) and not _inside(path, roots):
                _refuse("listing", path)
            if event in ("os.listdir", "os.scandir") and not isinstance(path, int):
                RECORD["listed"].append(os.path.realpath(os.fsdecode(path)))
        elif event.startswith(_FORBIDDEN_EVENTS):
            raise Refused(f"{event} is not allowed while an untrusted model loads; pass --trust-model to allow it")

    return hook


def _confine_xacro(roots: Sequence[str]) -> None:
    """Replace xacro's file-reading and environment functions by confined ones (in this child only)."""
    import builtins
    import glob
    import math
    import unicodedata

    import xacro
    from xacro import substitution_args as sa

    def require(filename: object, what: str) -> str:
        name = os.path.join(xacro.root_dir, str(filename))
        if not _inside(name, roots):
            _refuse(what, filename)
        return name

    original_load_yaml = xacro.load_yaml
    original_parse = xacro.parse
    original_extension = xacro.eval_extension

    def load_yaml(filename: object) -> Any:
        require(xacro.abs_filename_spec(str(filename)), "load_yaml of")
        return original_load_yaml(str(filename))

    def parse(inp: Any, filename: str | None = None) -> Any:
        if inp is None:
            require(filename, "xacro include")
        return original_parse(inp, filename)

    def get_include_files(filename_spec: str, symbols: Any) -> Any:
        spec = xacro.abs_filename_spec(str(xacro.eval_text(filename_spec, symbols)))
        if re.search(r"[*[?]", spec):
            require(os.path.dirname(re.split(r"[*[?]", spec, maxsplit=1)[0]) or ".", "xacro include")
            filenames = sorted(glob.glob(spec))
        else:
            filenames = [spec]
        for filename in filenames:
            require(filename, "xacro include")
            xacro.all_includes.append(filename)
            yield filename

    def environment(name: object = "", *default: object, **named: object) -> NoReturn:
        raise Refused(
            f"$(env {str(name)[:40]!r}) / $(optenv ...) reads the environment; pass --trust-model if you trust "
            "this xacro file"
        )

    def find(package: object) -> str:
        pkg = str(package)
        found = find_package(pkg, roots)
        if found is not None:
            RECORD["finds"].append([pkg, list(roots), found])
            return found
        raise Refused(
            f"$(find {pkg[:40]!r}) names no folder among the model's folder and the package folders "
            "(--package-dir); pass --trust-model if you trust this xacro file"
        )

    def eval_extension(s: str) -> Any:
        if s.replace(" ", "") == "$(cwd)":
            raise Refused("$(cwd) reveals the working folder; pass --trust-model if you trust this xacro file")
        return original_extension(s)

    def confined_eval(s: str, context: dict[str, Any]) -> str:
        context.setdefault("arg", {})
        code = compile(unicodedata.normalize("NFKC", s).strip(), "<$(eval)>", "eval")
        if any(n.startswith("__") for n in code.co_names) or "__" in unicodedata.normalize("NFKC", s):
            raise sa.SubstitutionException("$(eval ...) may not contain double underscore expressions")
        functions: dict[str, Any] = {k: v for k, v in math.__dict__.items() if not k.startswith("_")}
        functions.update({"true": True, "false": False, "True": True, "False": False})
        functions.update(env=environment, optenv=environment, find=find)
        functions["arg"] = lambda name: sa.convert_value(sa._eval_arg(name, args=context["arg"]), "auto")
        functions["dirname"] = lambda: sa._eval_dirname(context.get("filename"))
        safe = {k: getattr(builtins, k) for k in _BUILTINS}
        return str(eval(code, {"__builtins__": safe}, sa._DictWrapper(context["arg"], functions)))

    xacro.load_yaml = load_yaml
    xacro.parse = parse
    xacro.get_include_files = get_include_files
    xacro.eval_extension = eval_extension
    xacro._global_symbols = xacro.create_global_symbols()  # the tables now hold the confined load_yaml
    sa._eval_env = sa._eval_optenv = environment
    sa._eval_find = find
    sa._eval = confined_eval
    sa._eval_dict.update(env=environment, optenv=environment, find=find)


_BUILTINS = ("list", "dict", "map", "str", "float", "int")


def find_package(package: str, roots: Sequence[str]) -> str | None:
    """The folder ``$(find package)`` gives an untrusted xacro file (None: none).

    The first, in order, of a root named ``package`` or a folder ``package`` inside a root.
    """
    for root in roots:
        for candidate in (root, os.path.join(root, package)):
            if os.path.basename(candidate) == package and os.path.isdir(candidate):
                return candidate
    return None


#: What a confined expansion depended on besides its result (the files it opened, the folders it listed and
#: its ``$(find)`` lookups), for :class:`dexmanip.hand.cache.ExpansionCache`. Filled in the worker only.
RECORD: dict[str, list[Any]] = {"opened": [], "listed": [], "finds": []}


def _child_xacro(request: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
    import xacro

    path = request["path"]
    doc = xacro.process_file(path, mappings=request["mappings"])
    text = str(doc.toxml())
    reads = list(dict.fromkeys(os.path.realpath(f) for f in [path, *xacro.all_includes]))
    if request.get("check"):
        _native_check(text)
    return {"ok": True, "text": text, "reads": reads, **RECORD}, b""


def _native_check(text: str) -> None:
    """Build a Pinocchio model from the URDF ``text`` (``<mimic>`` removed); its parser prints to fd 2."""
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return  # the parent names the XML error
    for joint in root.iter("joint"):
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
    sys.stderr.flush()
    os.write(2, NATIVE_MARK.encode())
    try:
        pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    except Exception:
        pass


def _child_mjcf(request: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
    import mujoco
    import numpy as np

    path = request["path"]
    # MuJoCo's own handler prints a compile warning (a singular inertia of a hostile model, say) to stderr,
    # ahead of the parent's one-line error, and writes MUJOCO_LOG.TXT into the caller's folder: kept here
    # instead, and sent back in the header (the kinematics dexmanip takes from the model do not need them)
    mujoco_warnings: list[str] = []
    mujoco.set_mju_user_warning(mujoco_warnings.append)
    model = None
    if not request["load_visuals"]:
        try:
            parsed = mujoco.MjSpec.from_file(path)
            reads = mesh_files(Path(path), parsed)
            spec = _without_visual_meshes(parsed)
            if spec is not None:
                model = spec.compile()
        except Exception:
            model = None
    else:
        reads = mesh_files(Path(path))
    if model is None:
        model = mujoco.MjModel.from_xml_path(path)
    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return {"ok": True, "reads": [str(f) for f in reads], "mujoco_warnings": mujoco_warnings[:20]}, buf.tobytes()


def mesh_files(model: Path | str, spec: Any = None) -> list[Path]:
    """The mesh files an MJCF model makes MuJoCo read, resolved as MuJoCo does (``meshdir`` / ``assetdir``).

    ``spec``: the model's parsed ``mujoco.MjSpec``, when the caller has it (else the file is parsed here; a
    file that cannot be parsed names no mesh).
    """
    import mujoco

    model = Path(model)
    if spec is None:
        try:
            spec = mujoco.MjSpec.from_file(str(model))
        except Exception:
            return []
    base = Path(spec.modelfiledir or model.parent)
    meshdir = Path(spec.meshdir) if spec.meshdir else Path()
    folder = meshdir if meshdir.is_absolute() else base / meshdir
    files = []
    for mesh in spec.meshes:
        if mesh.file:
            f = Path(mesh.file)
            files.append((f if f.is_absolute() else folder / f).resolve())
    return files


#: Vertices [m] of the stand-in for a visual-only mesh (a tetrahedron: MuJoCo needs a volume).
_STAND_IN_VERTICES = [0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01]


def _without_visual_meshes(spec: Any) -> Any:
    """``spec`` with its visual-only meshes replaced by one stand-in mesh, or None when there are none.

    A mesh is replaced when every geom that uses it is a ``mesh`` geom that does not collide, on a body
    whose inertia is not computed from its geoms; it is then deleted (MuJoCo does not read its file). The
    geoms keep their order, names and bodies, and so do the other geoms, bodies, joints and sites.
    """
    import mujoco

    inertia_from_geoms = spec.compiler.inertiafromgeom
    if inertia_from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE:
        return None
    auto = inertia_from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
    mesh_type = int(mujoco.mjtGeom.mjGEOM_MESH)
    users: dict[str, list[Any]] = {}
    visual: dict[str, bool] = {}
    for geom in spec.geoms:
        if not geom.meshname:
            continue
        only_visual = (
            int(geom.type) == mesh_type
            and geom.contype == 0
            and geom.conaffinity == 0
            and not (auto and not geom.parent.explicitinertial)
        )
        users.setdefault(geom.meshname, []).append(geom)
        visual[geom.meshname] = visual.get(geom.meshname, True) and only_visual
    replaced = {m.name: m for m in spec.meshes if m.name and visual.get(m.name, False)}
    if not replaced:
        return None
    taken = {m.name for m in spec.meshes}
    stand_in = "dexmanip_visual_stand_in"
    while stand_in in taken:
        stand_in += "_"
    spec.add_mesh(name=stand_in, uservert=_STAND_IN_VERTICES)
    for name, mesh in replaced.items():
        for geom in users[name]:
            geom.meshname = stand_in
        spec.delete(mesh)
    return spec
