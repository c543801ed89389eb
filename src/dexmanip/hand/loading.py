"""Loading a hand: built-in names, URDF, xacro and MJCF files, into an immutable :class:`Hand`.

- URDF and xacro: the XML is read with the limits of :mod:`dexmanip.untrusted`, checked structurally (the
  mistakes urdfdom reports obscurely), ``<mimic>`` tags become joint couplings
  (:mod:`dexmanip.hand.couplings`), mesh paths are resolved (``package://`` against the model's folder
  and its ancestors, ``package_dirs``, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH`` and example-robot-data),
  and Pinocchio builds the model. Collision geometry is loaded when its meshes resolve (it gives the
  fingertip pads); visual meshes only on request (the viewer).
- MJCF: MuJoCo's own compiler reads the file (includes, defaults, several roots, sites, the root pose);
  the Pinocchio model is built from what MuJoCo compiled (:mod:`dexmanip.hand.mjcf`).

Hands are cached (:data:`dexmanip.hand.cache.HAND_CACHE`): the same source file (same size and
modification time) and the same arguments give the same immutable object.

Untrusted work runs in a child process (:mod:`dexmanip.sandbox`): expanding a xacro file, checking a URDF
with Pinocchio's parser (what it prints to file descriptor 2 names the mistakes it otherwise accepts) and
compiling an MJCF file. The built-in hands are dexmanip's own files: they are expanded in this process. The
caller's resource limits, signal handlers, timers and file descriptors are never changed.
"""

from __future__ import annotations

import contextlib
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import pinocchio as pin

from ..errors import (
    ModelLoadError,
)
from ..resources import BUILTIN_HANDS, builtin_path, example_robot_data_share
from ..sandbox import print_mujoco_warnings
from ..untrusted import note_reads, parse_xml, read_text, recording_reads
from .cache import HAND_CACHE
from .expansions import check_urdf_text, compile_mjcf_file, expand_builtin, expand_model
from .fingers import finger_name_from_tip
from .mimic import urdf_couplings
from .model import Hand, HandOrigin
from .policy import MAX_LENGTH, allowed_roots, check_asset_file, check_confined, model_policy


def load_hand(
    source: str | Path,
    *,
    fingers: Mapping[str, str] | Sequence[str] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_visuals: bool = False,
    xacro_args: Mapping[str, object] | None = None,
    locked_joints: Mapping[str, float] | None = None,
    root: str | None = None,
    cache: bool = True,
    **more_xacro_args: object,
) -> Hand:
    """Load a hand into Pinocchio (cached: the same source and arguments give the same immutable hand).

    Parameters
    ----------
    source
        A built-in name (``"three_finger"``, ``"allegro_right"``, ``"allegro_left"``) or a path to a
        ``.urdf``, a ``.xacro`` / ``.urdf.xacro`` (processed with the ``xacro`` package, ``xacro_args``
        passed as its args) or an MJCF ``.xml``.
    fingers
        Finger names mapped to their tip frames, or a list of tip frames. Default: one finger per leaf
        body frame of the kinematic tree moved by a joint, except sensors, dummies and side branches (the
        rule: :func:`dexmanip.hand.fingers.automatic_tips`; the built-in hands name theirs). None found:
        :class:`NoFingerFound`, listing the leaves.
    package_dirs
        Extra folders to resolve ``package://`` mesh URIs against. The model file's own folder, its
        ancestors and example-robot-data's share folder are always searched.
    load_visuals
        Build the visual geometry model (only the viewer needs it; analyses never load meshes).
    xacro_args, **more_xacro_args
        xacro arguments, e.g. ``l2=0.040``; only for xacro sources.
    locked_joints
        Joints held at a value [rad or m] (an arm's joints when the hand is part of a robot): they leave
        the hand's independent coordinates z.
    root
        The hand's root frame inside a bigger model (a humanoid's wrist link): fingers are found only below
        it, and the joints above it are locked (at their neutral value unless ``locked_joints`` says).
    cache
        Reuse a hand loaded before with the same source file (same size and modification time) and the
        same arguments. Hands are immutable, so sharing one is safe. Also reuse, from an earlier process,
        the expansion (xacro, URDF check, MJCF compile) of the same file and arguments whose inputs are
        unchanged (:class:`~dexmanip.hand.cache.ExpansionCache`), which saves starting the sandbox.

    Raises
    ------
    ModelLoadError
        Missing file, malformed XML, xacro error, unresolvable mesh, or a model Pinocchio rejects.
    """
    if not isinstance(source, (str, os.PathLike)):
        raise ModelLoadError(
            f"hand source must be a model file path or a built-in hand ({', '.join(BUILTIN_HANDS)}), "
            f"got {type(source).__name__}"
        )
    args = {**(xacro_args or {}), **more_xacro_args}
    name = str(source)
    finger_key: tuple[Any, ...] | None = None
    table: tuple[tuple[str, str], ...] | None = None  # a list of tip frames: the table it makes (grasp files say it)
    if isinstance(fingers, Mapping):
        finger_key = table = tuple(sorted((str(k), str(v)) for k, v in fingers.items()))
    elif fingers is not None:
        finger_key = tuple(str(f) for f in fingers)
        table = tuple((finger_name_from_tip(t), t) for t in finger_key)
    origin = HandOrigin(
        source=name,
        xacro_args=tuple(sorted((str(k), str(v)) for k, v in args.items())),
        fingers=table,
        package_dirs=tuple(str(d) for d in package_dirs),
        locked_joints=tuple(sorted((str(k), float(v)) for k, v in (locked_joints or {}).items())),
        root=root,
    )
    stamp: tuple[Any, ...] = ()
    if name not in BUILTIN_HANDS:
        try:
            st = Path(name).expanduser().stat()
            stamp = (str(Path(name).expanduser().resolve()), st.st_mtime_ns, st.st_size)
        except OSError:
            stamp = ()
    locks = tuple(sorted((str(k), float(v)) for k, v in (locked_joints or {}).items()))
    key = (
        name,
        stamp,
        origin.xacro_args,
        finger_key,
        origin.package_dirs,
        bool(load_visuals),
        locks,
        root,
        model_policy(),
    )
    hit = HAND_CACHE.get(key) if cache else None
    if hit is not None:
        cached, built_from = cast(tuple[Hand, tuple[str, ...]], hit)
        note_reads(built_from)  # the files it was built from are inputs of this caller too
        return cached
    with recording_reads() as files:
        hand = _load_hand_uncached(
            source,
            fingers=fingers,
            package_dirs=package_dirs,
            load_visuals=load_visuals,
            xacro_args=args,
            locked_joints=dict(locks),
            root=root,
            cache=cache,
        )
        note_reads(_mesh_paths(hand))  # the meshes Pinocchio read (MuJoCo's: mjcf.py notes them)
    hand.origin = origin
    if cache:
        HAND_CACHE.put(key, (hand, tuple(files)))
    return hand


def _mesh_paths(hand: Hand) -> list[str]:
    """The mesh files of the hand's geometry models (``meshPath``), resolved."""
    out = []
    for geometry in (hand.collision_model, hand.visual_model):
        for obj in [] if geometry is None else geometry.geometryObjects:
            path = getattr(obj, "meshPath", "")
            if path and Path(path).is_file():
                out.append(str(Path(path).resolve()))
    return out


def _load_hand_uncached(
    source: str | Path,
    *,
    fingers: Mapping[str, str] | Sequence[str] | None = None,
    package_dirs: Sequence[str | Path] = (),
    load_visuals: bool = True,
    xacro_args: Mapping[str, object],
    locked_joints: Mapping[str, float],
    root: str | None = None,
    cache: bool = False,
) -> Hand:
    """load_hand without the hand cache (``cache``: use the expansion cache)."""
    name = str(source)
    builtin = name in BUILTIN_HANDS
    # the built-in hand of the seed paper has point fingertips at its fN_tip frames
    opts: dict[str, Any] = {"locked_joints": locked_joints, "point_tips": name == "three_finger", "root": root}
    if builtin:
        path, builtin_fingers = builtin_path(name)
        if fingers is None:
            fingers = builtin_fingers
        label = name
    else:
        path = Path(source).expanduser()
        label = str(source)
        try:
            found = path.is_file()
        except (OSError, ValueError) as exc:  # a name too long, a NUL byte
            raise ModelLoadError(f"hand model {label[:80]!r} is not a usable path: {exc}") from None
        if not found:
            known = ", ".join(BUILTIN_HANDS)
            shown = os.path.normpath(label) if ("/.." in label or "/./" in label) else label  # display only
            raise ModelLoadError(f"hand model {shown[:200]!r} not found: not a file, nor a built-in hand ({known})")
    suffix = path.name.lower()
    if xacro_args and not suffix.endswith(".xacro"):
        raise ModelLoadError(f"{label}: xacro args {sorted(xacro_args)} given, but the model is not a xacro file")
    build: Callable[[bool], Hand]
    if suffix.endswith(".xacro") or suffix.endswith(".urdf"):
        native: tuple[str, ...] = ()  # what Pinocchio's parser prints for the text (the built-in hands: nothing)
        if suffix.endswith(".xacro"):
            xml, native = _process_xacro(path, label, xacro_args, package_dirs, builtin, cache)
        else:
            xml = read_text(path, what="URDF", kind="model")
            if not builtin:
                native = check_urdf_text(xml, label, seconds=model_policy().xacro_seconds, cache=cache)

        def build(visuals: bool) -> Hand:
            return _hand_from_urdf_string(xml, path, label, fingers, package_dirs, visuals, opts, native)

    elif suffix.endswith(".xml") or suffix.endswith(".mjcf"):

        def build(visuals: bool) -> Hand:
            return _hand_from_mjcf(path, label, fingers, visuals, opts, cache)

    else:
        raise ModelLoadError(f"{label}: unknown model type; expected .urdf, .xacro / .urdf.xacro or an MJCF .xml")
    hand = build(load_visuals)
    if not load_visuals and not hand.point_tips and any(f.pad_source == "tip frame origin" for f in hand.fingers):
        # a tip link without collision geometry: its pad comes from its visual geometry, which is loaded
        # for that (the same pads whether or not the caller asked for visuals)
        with contextlib.suppress(ModelLoadError):  # meshes not found: the pads stay at the tip origins
            with_visuals = build(True)
            if any(f.pad_source == "visual geometry" for f in with_visuals.fingers):
                hand = with_visuals
    return hand


def _process_xacro(
    path: Path,
    label: str,
    args: Mapping[str, object],
    package_dirs: Sequence[str | Path],
    builtin: bool,
    cache: bool = False,
) -> tuple[str, tuple[str, ...]]:
    """The URDF a xacro file expands to, and what Pinocchio's parser printed for it (see :func:`load_hand`).

    A model file is expanded in a child process (:func:`dexmanip.sandbox.expand_xacro`), confined to the
    model's folder, its parent and the package folders unless the policy trusts it, within the policy's time
    budget and :data:`dexmanip.sandbox.MEMORY_BYTES`. A built-in hand is expanded here. Either comes from
    the expansion cache when ``cache`` and its inputs are unchanged (:mod:`dexmanip.hand.expansions`).
    """
    mappings = {str(k): str(v) for k, v in args.items()}
    text = read_text(path, what="xacro file", kind="model")
    root = parse_xml(text, label=label, what="xacro file")
    declared = {el.attrib["name"] for el in root.iter() if el.tag.split("}")[-1] == "arg" and "name" in el.attrib}
    unknown = sorted(set(mappings) - declared)
    if unknown:
        raise ModelLoadError(
            f"{label}: unknown xacro arg(s) {unknown}; the file declares: {', '.join(sorted(declared))}"
        )
    if builtin:
        try:
            return expand_builtin(path, mappings, cache=cache), ()
        except Exception as exc:  # xacro raises many exception types (XacroException, ParseError, ...)
            raise ModelLoadError(f"{label}: xacro failed: {_first_line(exc)[:300]}") from exc
    policy = model_policy()
    roots = allowed_roots(path, package_search_dirs(package_dirs))
    trusted, seconds = policy.trust_model, policy.xacro_seconds
    return expand_model(path, label, mappings, roots, trusted=trusted, seconds=seconds, cache=cache)


def package_search_dirs(package_dirs: Sequence[str | Path] = ()) -> list[Path]:
    """Folders where ``package://NAME/...`` is looked for, in order.

    ``package_dirs``, then ``ROS_PACKAGE_PATH`` (folders that hold packages), then ``AMENT_PREFIX_PATH``
    (install prefixes: ``PREFIX/share``), then example-robot-data's share folder.
    """
    dirs = [Path(d) for d in package_dirs]
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry) / "share")
    try:
        dirs.append(example_robot_data_share())
    except ModelLoadError:
        pass
    return dirs


def _package_candidates(pkg: str, rel: str, model_dir: Path, package_dirs: Sequence[Path]) -> Iterator[Path]:
    """Where ``package://pkg/rel`` may be, in search order (made one at a time: the first is usually it)."""
    for d in package_dirs:
        yield d / pkg / rel
    for anc in (model_dir, *model_dir.parents):
        if anc.name == pkg:
            yield anc / rel
        yield anc / pkg / rel


def _resolve_mesh(uri: str, model_dir: Path, package_dirs: Sequence[Path]) -> Path | None:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, rel = rest.partition("/")
        for c in _package_candidates(pkg, rel, model_dir, package_dirs):
            if c.exists() and not c.is_dir():  # a FIFO or device too: check_asset_file names it
                return c.resolve()
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    p = Path(uri)
    p = p if p.is_absolute() else model_dir / p
    return p.resolve() if p.exists() and not p.is_dir() else None


def _hand_from_urdf_string(
    xml: str,
    path: Path,
    label: str,
    fingers: Mapping[str, str] | Sequence[str] | None,
    package_dirs: Sequence[str | Path],
    load_visuals: bool,
    opts: Mapping[str, Any],
    native: Sequence[str] = (),
) -> Hand:
    root = parse_xml(xml, label=label, what="URDF")
    if root.tag != "robot":
        raise ModelLoadError(f"{label}: not a URDF (root element <{root.tag}>, expected <robot>)")
    _check_urdf_structure(root, label)
    n_joints = sum(1 for j in root.findall("joint") if j.attrib.get("type") != "fixed")
    budget = model_policy().max_joints
    if n_joints > budget:
        raise ModelLoadError(f"{label}: {n_joints} joints exceed the budget of {budget}; raise --max-joints")
    couplings = urdf_couplings(root, label)
    dirs = package_search_dirs(package_dirs)
    missing = []
    roots = allowed_roots(path, dirs)
    for mesh in root.iter("mesh"):
        uri = mesh.attrib.get("filename", "")
        resolved = _resolve_mesh(uri, path.parent.resolve(), dirs)
        if resolved is None:
            missing.append(uri)
        else:
            check_confined(resolved, roots, label, f"mesh {uri!r} resolves to")
            check_asset_file(resolved, label)  # a FIFO, a device or a huge mesh: refused before assimp opens it
            mesh.attrib["filename"] = str(resolved)
    if missing and load_visuals:
        raise ModelLoadError(
            f"{label}: cannot find mesh file(s) {missing[:3]} (searched the model's folder, its "
            f"ancestors and {[str(d) for d in dirs]}); pass --package-dir / package_dirs, or set ROS_PACKAGE_PATH"
        )
    # couplings are applied by dexmanip (q = q0 + B z) on the plain model: every joint its own column
    plain = ET.fromstring(ET.tostring(root, encoding="unicode"))
    for joint in plain.iter("joint"):
        for m in joint.findall("mimic"):
            joint.remove(m)
    resolved_xml = ET.tostring(plain, encoding="unicode")
    _raise_native_errors(native, label)
    model = _native_build(label, "Pinocchio could not build the model", pin.buildModelFromXML, resolved_xml)
    collision = None
    collision_missing = any(
        m.attrib.get("filename", "") in missing for c in root.iter("collision") for m in c.iter("mesh")
    )
    if not collision_missing:
        with contextlib.suppress(ModelLoadError):
            collision = _native_build(
                label,
                "could not build the collision geometry",
                pin.buildGeomFromUrdfString,
                model,
                resolved_xml,
                pin.GeometryType.COLLISION,
            )
    visual = None
    if load_visuals:
        visual = _native_build(
            label,
            "could not build the visual geometry",
            pin.buildGeomFromUrdfString,
            model,
            resolved_xml,
            pin.GeometryType.VISUAL,
        )
    return Hand(model, visual, source=label, fingers=fingers, collision_model=collision, couplings=couplings, **opts)


def _check_urdf_structure(root: ET.Element, label: str) -> None:
    """Name the culprit in the mistakes urdfdom reports obscurely (dangling links, missing tags)."""
    links = [el.attrib.get("name") for el in root.findall("link")]
    if not links:
        raise ModelLoadError(f"{label}: URDF has no <link>")
    if any(not n for n in links):
        raise ModelLoadError(f"{label}: a <link> has no name attribute")
    linkset = set(links)
    children = set()
    for joint in root.findall("joint"):
        jname = joint.attrib.get("name", "?")
        jtype = joint.attrib.get("type")
        if jtype not in {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}:
            raise ModelLoadError(f"{label}: joint {jname!r} has invalid type {jtype!r}")
        for tag in ("parent", "child"):
            el = joint.find(tag)
            if el is None or "link" not in el.attrib:
                raise ModelLoadError(f"{label}: joint {jname!r} has no <{tag} link=...>")
            if el.attrib["link"] not in linkset:
                raise ModelLoadError(
                    f"{label}: joint {jname!r} names {tag} link {el.attrib['link']!r}, which the URDF does not define"
                )
        parent_link = joint.find("parent").attrib["link"]  # type: ignore[union-attr]
        child_link = joint.find("child").attrib["link"]  # type: ignore[union-attr]
        if parent_link == child_link:
            raise ModelLoadError(f"{label}: joint {jname!r} has link {child_link!r} as both parent and child")
        if child_link in children:
            raise ModelLoadError(f"{label}: link {child_link!r} is the child of more than one joint")
        children.add(child_link)
        axis = joint.find("axis")
        if jtype in {"revolute", "continuous", "prismatic"} and axis is not None:
            text = axis.attrib.get("xyz", "")
            vals = text.split()
            vec = np.array([float(v) for v in vals]) if len(vals) == 3 and _is_numbers(text) else np.zeros(0)
            scale = float(np.max(np.abs(vec))) if vec.size == 3 else 0.0
            if not (np.isfinite(scale) and scale > 0.0):
                raise ModelLoadError(f"{label}: joint {jname!r} has axis xyz={text!r}; expected a non-zero 3-vector")
            unit = vec / scale  # a relative test: 1e-200 or 1e300 scales are a direction, not zero or inf
            axis.attrib["xyz"] = " ".join(repr(float(x)) for x in unit / np.linalg.norm(unit))
        if jtype in {"revolute", "prismatic"}:
            lim = joint.find("limit")
            if lim is None or "lower" not in lim.attrib or "upper" not in lim.attrib:
                raise ModelLoadError(f"{label}: {jtype} joint {jname!r} has no <limit lower upper>")
            lo_text, hi_text = lim.attrib["lower"], lim.attrib["upper"]
            for name_, text_ in (("lower", lo_text), ("upper", hi_text)):
                if not _is_numbers(text_) or len(text_.split()) != 1:
                    raise ModelLoadError(
                        f"{label}: joint {jname!r} has {name_} limit {text_[:40]!r}; expected one number"
                    )
            if float(lo_text) > float(hi_text):
                raise ModelLoadError(f"{label}: joint {jname!r} has lower limit {lo_text} > upper limit {hi_text}")
        for el in joint.iter():
            for attr in ("xyz", "rpy", "lower", "upper"):
                if attr in el.attrib and not _is_numbers(el.attrib[attr]):
                    raise ModelLoadError(
                        f"{label}: joint {jname!r}: attribute {attr}={el.attrib[attr]!r} is not numeric"
                    )
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ModelLoadError(f"{label}: URDF must have exactly one root link, found {roots}")
    tree: dict[str, list[str]] = {}
    for joint in root.findall("joint"):
        parent_el, child_el = joint.find("parent"), joint.find("child")
        if parent_el is not None and child_el is not None:
            tree.setdefault(parent_el.attrib["link"], []).append(child_el.attrib["link"])
    first = str(roots[0])
    reached, stack = {first}, [first]
    while stack:  # no recursion: a deep chain cannot overflow the stack
        for child in tree.get(stack.pop(), []):
            if child not in reached:
                reached.add(child)
                stack.append(child)
    detached = [str(n) for n in links if n not in reached]
    if detached:
        raise ModelLoadError(
            f"{label}: link(s) {detached[:5]} are not connected to the root link {first!r} (a detached cycle?)"
        )
    for el in root.iter("origin"):
        for attr in ("xyz",):
            text = el.attrib.get(attr, "0 0 0")
            if _is_numbers(text) and any(abs(float(v)) > MAX_LENGTH for v in text.split()):
                raise ModelLoadError(f"{label}: origin {attr}={text!r} is beyond {MAX_LENGTH:g} m: not a hand")


_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def _is_numbers(text: str) -> bool:
    parts = text.split()
    return bool(parts) and all(_NUMBER.match(p) for p in parts)


def _hand_from_mjcf(
    path: Path,
    label: str,
    fingers: Mapping[str, str] | Sequence[str] | None,
    load_visuals: bool,
    opts: Mapping[str, Any],
    cache: bool = False,
) -> Hand:
    seconds = model_policy().xacro_seconds
    # compiled before mjcf.py is imported: the sandbox starts while this process imports MuJoCo
    compiled = compile_mjcf_file(path, label, load_visuals=load_visuals, seconds=seconds, cache=cache)
    from .mjcf import build_from_mjcf

    built = build_from_mjcf(path, label=label, load_visuals=load_visuals, compiled=compiled)
    budget = model_policy().max_joints
    if built.model.nv > budget:
        raise ModelLoadError(f"{label}: {built.model.nv} joints exceed the budget of {budget}; raise --max-joints")
    hand = Hand(
        built.model,
        built.visual_model,
        source=label,
        fingers=fingers,
        collision_model=built.collision_model,
        couplings=built.couplings,
        closures=built.closures,
        reference_q=built.reference_q,
        prefer_independent=built.actuated,
        collision_exclusions=built.collision_exclusions,
        **opts,
    )
    print_mujoco_warnings(compiled.warnings, label)  # the hand loaded: MuJoCo's warnings are worth a look
    return hand


def _native_build(label: str, what: str, build: Any, *args: Any) -> Any:
    """Call a Pinocchio builder; its exceptions become ModelLoadError."""
    try:
        return build(*args)
    except Exception as exc:  # Pinocchio raises RuntimeError / ValueError from urdfdom, MJCF, assimp
        raise ModelLoadError(f"{label}: {what}: {_first_line(exc)}") from exc


def _raise_native_errors(lines: Sequence[str], label: str) -> None:
    """Turn the errors Pinocchio's URDF parser printed (in the child that checked the text) into a ModelLoadError.

    urdfdom reports some mistakes (``<mass value="abc">``) only on file descriptor 2 and builds a model anyway.
    """
    errors = [ln.strip() for ln in lines if "error" in ln.lower() and ln.strip()]
    if errors:
        raise ModelLoadError(f"{label}: the model parser reported: {errors[0]}")


def _first_line(exc: BaseException) -> str:
    """The informative part of a (possibly multi-line) native exception message, on one line.

    Pinocchio/coal messages start with "From file: / in function: / at line:" headers; what follows
    "message:" is what the user needs.
    """
    text = str(exc).strip()
    if not text:
        return type(exc).__name__
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    skip = ("from file:", "in function:", "at line:")
    body = [ln for ln in lines if not ln.lower().startswith(skip)]
    body = [ln[len("message:") :].strip() if ln.lower().startswith("message:") else ln for ln in body]
    return " ".join(ln for ln in body if ln) or lines[0]
