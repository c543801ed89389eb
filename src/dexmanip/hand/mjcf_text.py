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


def check_mjcf_text(main: Path, label: str) -> None:
    """Refuse numeric attributes that are not plain decimals, in ``main`` and every file it includes."""
    seen: set[Path] = set()
    roots = allowed_roots(main, [])
    folders: dict[str, Path] = {}  # <compiler meshdir/texturedir/assetdir>, where MuJoCo reads assets from

    def scan(file: Path, depth: int) -> None:
        resolved = file.resolve()
        if resolved in seen or depth > MAX_INCLUDE_DEPTH:
            return
        seen.add(resolved)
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
        for inc in root.iter("include"):
            name = inc.attrib.get("file", "")
            if name:
                check_confined(file.parent / name, roots, label, "<include file=...>")
                check_asset_file(file.parent / name, label, "include")
            for candidate in (file.parent / name, main.parent / name):
                if name and candidate.is_file():
                    scan(candidate, depth + 1)
                    break  # a missing include is left to MuJoCo, which names it

    scan(main, 0)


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
