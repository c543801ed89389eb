"""XML parsed with ``defusedxml`` into a plain ElementTree, counting depth and elements as the parser goes.

See :func:`parse_xml` and :mod:`dexmanip.untrusted`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NoReturn

import defusedxml.ElementTree as DET
from defusedxml import DefusedXmlException

from .text import DEFAULT_MAX_BYTES, FileKind, input_error, read_text, snippet

__all__ = ["XML_MAX_DEPTH", "XML_MAX_ELEMENTS", "parse_xml", "parse_xml_file"]

XML_MAX_DEPTH = 256
"""Deepest nesting of XML elements."""
XML_MAX_ELEMENTS = 200_000
"""Most XML elements in one document."""


# ---------------------------------------------------------------------- XML
class _XMLLimit(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class _CountingBuilder:
    """An ElementTree target that refuses depth and element counts over the limits as the parser goes."""

    def __init__(self, max_depth: int, max_elements: int) -> None:
        self._builder = ET.TreeBuilder()
        self._max_depth = max_depth
        self._max_elements = max_elements
        self._depth = 0
        self._elements = 0

    def start(self, tag: str, attrib: dict[str, str]) -> ET.Element:
        self._depth += 1
        self._elements += 1
        if self._depth > self._max_depth:
            raise _XMLLimit(f"elements nested deeper than {self._max_depth} levels")
        if self._elements > self._max_elements:
            raise _XMLLimit(f"more than {self._max_elements:,} elements")
        return self._builder.start(tag, attrib)

    def end(self, tag: str) -> ET.Element:
        self._depth -= 1
        return self._builder.end(tag)

    def data(self, data: str) -> None:
        self._builder.data(data)

    def close(self) -> ET.Element:
        return self._builder.close()


def parse_xml(
    text: str,
    *,
    label: str,
    what: str = "",
    kind: FileKind = "model",
    max_depth: int = XML_MAX_DEPTH,
    max_elements: int = XML_MAX_ELEMENTS,
) -> ET.Element:
    """Parse an XML document with ``defusedxml``, within depth and element limits, without recursion.

    A document type declaration without entities (``<!DOCTYPE robot>``) is accepted; entity declarations
    (which is how entity bombs are built) and external references are refused. Comments and processing
    instructions are dropped, as by :func:`xml.etree.ElementTree.fromstring`. An ``encoding`` in the XML
    declaration is ignored: the text is already decoded.

    Parameters
    ----------
    text
        The document (from :func:`read_text`).
    label
        The file name, for messages and the error's ``path``.
    what
        What the file is meant to be (``"URDF"``, ``"MJCF file"``), for messages.
    kind
        Error class, ``"model"`` (default) or ``"data"`` (see the module docstring).
    max_depth
        Deepest nesting of elements (the root is level 1).
    max_elements
        Most elements.

    Returns
    -------
    xml.etree.ElementTree.Element
        The root element (a plain ElementTree element, as from ``ET.fromstring``).

    Raises
    ------
    InputFileError
        (``ModelFileError`` by default) for malformed XML, entity declarations, external references, or a
        limit exceeded; with the line and column where the parser stopped.
    """
    builder = _CountingBuilder(max_depth, max_elements)
    parser = DET.DefusedXMLParser(target=builder, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    expat = getattr(parser, "parser", None)  # the pyexpat parser under defusedxml's pure-Python XMLParser

    def fail(reason: str, position: tuple[int, int] | None = None) -> NoReturn:
        if position is None and expat is not None:
            position = (expat.CurrentLineNumber, expat.CurrentColumnNumber)
        line, column = position if position is not None else (None, None)
        raise input_error(kind, label, reason, what=what, line=line, column=None if column is None else column + 1)

    try:
        parser.feed(text)
        root = parser.close()
    except _XMLLimit as exc:
        fail(exc.reason)
    except DefusedXmlException as exc:
        fail(_defused_reason(exc))
    except (ET.ParseError, DET.ParseError) as exc:
        message = str(exc).split(": line ")[0]
        position = getattr(exc, "position", None)
        fail(f"malformed XML: {message}", position)
    except (UnicodeError, ValueError, LookupError) as exc:  # lone surrogates, odd encodings
        fail(f"malformed XML: {exc.__class__.__name__}")
    if not isinstance(root, ET.Element):  # pragma: no cover - TreeBuilder always returns an Element
        fail("malformed XML: no root element")
    return root


def _defused_reason(exc: DefusedXmlException) -> str:
    name = getattr(exc, "name", None)
    if type(exc).__name__ == "EntitiesForbidden":
        return f"entity declarations are not allowed (entity {snippet(str(name))}); remove the <!ENTITY ...>"
    if type(exc).__name__ == "DTDForbidden":
        return "a document type declaration (<!DOCTYPE>) is not allowed"
    if type(exc).__name__ == "ExternalReferenceForbidden":
        return "external references (SYSTEM or PUBLIC entities) are not allowed"
    return f"refused XML construct: {type(exc).__name__}"


def parse_xml_file(
    path: str | os.PathLike[str],
    *,
    what: str = "XML file",
    kind: FileKind = "model",
    max_bytes: int = DEFAULT_MAX_BYTES,
    max_depth: int = XML_MAX_DEPTH,
    max_elements: int = XML_MAX_ELEMENTS,
) -> ET.Element:
    """:func:`read_text` then :func:`parse_xml`, with the file's path as the label."""
    text = read_text(path, what=what, kind=kind, max_bytes=max_bytes)
    label = os.fspath(Path(path))
    return parse_xml(text, label=label, what=what, kind=kind, max_depth=max_depth, max_elements=max_elements)
