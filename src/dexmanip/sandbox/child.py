"""The child's side of :mod:`dexmanip.sandbox`: one request from stdin, one answer on stdout.

Run as ``python -I -c "...; from dexmanip.sandbox.child import run_child; run_child()"``. This module imports
only the standard library at the top (xacro, Pinocchio or MuJoCo when the request needs them), so that a
child starts fast. What it confines, and how, is described in :mod:`dexmanip.sandbox`.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

__all__ = ["NATIVE_MARK", "READY_LINE", "Refused", "mesh_files", "run_child"]

NATIVE_MARK = "\x1fdexmanip-native\x1f"
"""Written to stderr before Pinocchio's parser runs: what follows it is the parser's output."""
READY_LINE = b"ready\n"
"""Written to stdout once the child has imported its libraries and set its limits (the budget starts)."""


class Refused(Exception):
    """A read, environment access or operation an untrusted model may not make (raised in the child)."""


def run_child() -> None:
    """The child's main: read one request from stdin, answer on stdout (header line, then payload)."""
    request = json.loads(sys.stdin.readline())
    kind = request["kind"]
    roots = [os.path.realpath(r) for r in request["roots"]]
    if kind in ("xacro", "urdf"):
        import xml.dom.expatbuilder
        import xml.etree.ElementPath
        import xml.etree.ElementTree  # noqa: F401

        import xacro
        import xacro.substitution_args  # noqa: F401
        import yaml  # noqa: F401 - load_yaml imports it lazily

        if kind == "urdf" or request.get("check"):
            import pinocchio  # noqa: F401
    else:
        import mujoco  # noqa: F401
        import numpy  # noqa: F401
    _limit_memory(int(request["memory"]))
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
    data = json.dumps(header).encode() + b"\n" + payload
    view = memoryview(data)
    while view:
        view = view[os.write(1, view) :]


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
        elif event in ("os.listdir", "os.scandir", "glob.glob", "glob.glob/2"):
            path = args[0] if args and args[0] is not None else "."
            if not isinstance(path, int) and not _inside(path, roots):
                _refuse("listing", path)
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
        for root in roots:
            for candidate in (root, os.path.join(root, pkg)):
                if os.path.basename(candidate) == pkg and os.path.isdir(candidate):
                    return candidate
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


def _child_xacro(request: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
    import xacro

    path = request["path"]
    doc = xacro.process_file(path, mappings=request["mappings"])
    text = str(doc.toxml())
    reads = list(dict.fromkeys(os.path.realpath(f) for f in [path, *xacro.all_includes]))
    if request.get("check"):
        _native_check(text)
    return {"ok": True, "text": text, "reads": reads}, b""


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
    return {"ok": True, "reads": [str(f) for f in reads]}, buf.tobytes()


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
