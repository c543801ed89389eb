"""An MJCF file and its includes checked as text before MuJoCo compiles them (hostile input).

:func:`check_mjcf_text` parses the main file and every file it includes with dexmanip's bounded XML reader
(:mod:`dexmanip.untrusted`: size, depth, element limits, no entities), refuses numeric attributes
(:data:`NUMERIC_ATTRS`) that are not lists of plain decimal numbers (MJCF takes no expressions; nan, inf
and hex are refused), and confines every mesh, texture, height-field, skin and include file to the model's
folders (:func:`~dexmanip.hand.policy.check_confined`), checking each is a regular file within the asset
budget before MuJoCo opens it (:func:`~dexmanip.hand.policy.check_asset_file`).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import ModelLoadError
from ..untrusted import parse_xml_file
from .policy import allowed_roots, check_asset_file, check_confined

#: MJCF attributes whose values are numbers that can reach the Pinocchio model.
NUMERIC_ATTRS = frozenset(
    {
        "pos",
        "quat",
        "euler",
        "axisangle",
        "xyaxes",
        "zaxis",
        "axis",
        "range",
        "ref",
        "size",
        "fromto",
        "mass",
        "diaginertia",
        "fullinertia",
        "polycoef",
        "coef",
        "scale",
        "rgba",
        "refpos",
        "refquat",
    }
)
_DECIMAL = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
MAX_INCLUDE_DEPTH = 32


def check_mjcf_text(main: Path, label: str) -> list[str] | None:
    """Refuse numeric attributes that are not plain decimals, in ``main`` and every file it includes.

    Returns the files MuJoCo will read for the model, resolved: ``main``, its includes and every file an
    asset names (mesh, texture, height field, skin); None when some file the text names is not found where
    this check looks (MuJoCo may look elsewhere, or fail), or an element names one by an attribute it does
    not know. (The expansion cache, :class:`~dexmanip.hand.cache.ExpansionCache`, stores no compile then.)
    """
    seen: set[Path] = set()
    files: list[str] = []
    complete = True
    roots = allowed_roots(main, [])
    folders: dict[str, Path] = {}  # <compiler meshdir/texturedir/assetdir>, where MuJoCo reads assets from

    def scan(file: Path, depth: int) -> None:
        nonlocal complete
        resolved = file.resolve()
        if resolved in seen or depth > MAX_INCLUDE_DEPTH:
            return
        seen.add(resolved)
        files.append(str(resolved))
        where = "" if depth == 0 else f"included file {file.name}: "
        # bounded size, strict UTF-8, depth and element limits, no entities (dexmanip.untrusted)
        root = parse_xml_file(file, what="MJCF" if depth == 0 else "included MJCF")
        if root.tag != "mujoco":
            raise ModelLoadError(f"{label}: {where}not an MJCF file (root element <{root.tag}>, expected <mujoco>)")
        _scan_element(root, None, label, where)
        for comp in root.iter("compiler"):
            for attr in ("meshdir", "texturedir", "assetdir"):
                if attr in comp.attrib:
                    folders[attr] = main.parent / comp.attrib[attr]
                    check_confined(folders[attr], roots, label, f"<compiler {attr}=...>")
        for el in root.iter():
            if el.tag in ("mesh", "texture", "hfield", "skin") and "file" in el.attrib:
                kind = "texturedir" if el.tag == "texture" else "meshdir"
                folder = folders.get(kind, folders.get("assetdir", main.parent))
                check_confined(folder / el.attrib["file"], roots, label, f"<{el.tag} file=...>")
                check_asset_file(folder / el.attrib["file"], label, el.tag)  # before MuJoCo opens it
                files.append(str((folder / el.attrib["file"]).resolve()))
            named = [a for a in el.attrib if a.startswith("file")]
            if el.tag not in ("include", "mesh", "texture", "hfield", "skin") and named:
                complete = False
            elif any(a != "file" for a in named):  # a cube texture's fileright, ...: left to MuJoCo
                complete = False
        for inc in root.iter("include"):
            name = inc.attrib.get("file", "")
            if name:
                check_confined(file.parent / name, roots, label, "<include file=...>")
                check_asset_file(file.parent / name, label, "include")
            for candidate in (file.parent / name, main.parent / name):
                if name and candidate.is_file():
                    scan(candidate, depth + 1)
                    break  # a missing include is left to MuJoCo, which names it
            else:
                complete = False

    scan(main, 0)
    return files if complete and all(Path(f).is_file() for f in files) else None


def _scan_element(el: ET.Element, named_parent: str | None, label: str, where: str) -> None:
    name = el.attrib.get("name")
    me = f"<{el.tag} name={name!r}>" if name else f"<{el.tag}>"
    if not name and named_parent:
        me = f"{me} in {named_parent}"
    for attr, value in el.attrib.items():
        if attr in NUMERIC_ATTRS and not all(_DECIMAL.fullmatch(tok) for tok in value.split()):
            raise ModelLoadError(
                f"{label}: {where}{me}: attribute {attr}={value!r} is not a list of decimal numbers "
                "(MJCF takes no constants or expressions such as pi, and dexmanip refuses nan, inf and hex)"
            )
    for child in el:
        _scan_element(child, f"<{el.tag} name={name!r}>" if name else named_parent, label, where)
