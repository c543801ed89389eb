r"""Reading untrusted files: bounded in size, strictly UTF-8, parsed without recursion and within budgets.

Every file a user hands to dexmanip (a hand model, a grasp, comparison or sweep file) goes through this module
before any parser or model builder sees it:

- :func:`read_text` reads at most ``max_bytes`` (checked with ``stat`` before reading), decodes strict UTF-8
  (a UTF-8 byte-order mark is accepted and dropped; UTF-16/32 byte-order marks and NUL bytes are refused) and
  names the byte offset of the first bad byte.
- :func:`load_yaml` builds Python data from the event stream of PyYAML's parser (libyaml's ``CSafeLoader``
  when available, else ``SafeLoader``) with its own loop, never recursion. Aliases are shared, as in
  ``yaml.safe_load``, but every alias use and the node count *after* expansion are counted as the events
  arrive, so a billion-laughs file fails after a few hundred events, before anything large exists. Duplicate
  keys, keys that are not strings (``yes:``, ``1:``), nesting deeper than ``max_depth`` (counting the depth an
  alias brings with it), explicit tags other than the YAML core types, and more than one document are refused.
- :func:`parse_xml` parses with ``defusedxml`` (entity declarations and external references are refused) into
  a plain :class:`xml.etree.ElementTree.Element`, counting depth and elements in the parser's own callbacks.

Errors
------
Every failure is one :class:`~dexmanip.errors.InputFileError` on one line, ``"<what> <path>:<line>:<col>:
<reason>"``, quoting at most 40 sanitised characters of the file. Which subclass is raised is chosen by the
``kind`` argument, so that existing handlers keep working:

- ``kind="model"``: :class:`~dexmanip.errors.ModelFileError`, also a :class:`~dexmanip.errors.ModelLoadError`;
- ``kind="data"``: :class:`~dexmanip.errors.DataFileError`, also a :class:`~dexmanip.errors.GraspSpecError`
  with ``field == "(file)"``.

``read_text`` has no default ``kind`` (the same bytes can be either); ``load_yaml`` defaults to ``"data"``
(YAML files are data files) and ``parse_xml`` to ``"model"`` (XML files are models). :func:`load_yaml_file`
and :func:`parse_xml_file` do the read and the parse in one call.

Examples
--------
>>> data = load_yaml("a: &p [1, 2]\nb: *p\n", label="g.yaml")
>>> data
{'a': [1, 2], 'b': [1, 2]}
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import stat
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NoReturn, cast

import defusedxml.ElementTree as DET
import yaml
from defusedxml import DefusedXmlException

from .errors import DataFileError, InputFileError, ModelFileError

__all__ = [
    "DEFAULT_MAX_BYTES",
    "XML_MAX_DEPTH",
    "XML_MAX_ELEMENTS",
    "YAML_MAX_ALIASES",
    "YAML_MAX_DEPTH",
    "YAML_MAX_NODES",
    "FileKind",
    "input_error",
    "load_yaml",
    "load_yaml_file",
    "note_reads",
    "parse_xml",
    "parse_xml_file",
    "read_text",
    "recording_reads",
    "snippet",
]

#: The files read inside :func:`recording_reads` blocks (None outside them).
_READ_LOG: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("dexmanip_read_log", default=None)


@contextlib.contextmanager
def recording_reads() -> Iterator[list[str]]:
    """Record the files read inside the block: resolved paths, once each, in order.

    A command's outputs must never go over one of its inputs. Every grasp, comparison, sweep and model file
    (a built-in hand's too) goes through :func:`read_text`, which records it; files other libraries open
    themselves are added with :func:`note_reads` where they are known (xacro includes, URDF and MJCF meshes).
    """
    log: list[str] = []
    outer = _READ_LOG.get()
    token = _READ_LOG.set(log)
    try:
        yield log
    finally:
        _READ_LOG.reset(token)
        if outer is not None:  # blocks nest: the enclosing one has read these files too
            note_reads(log)


def note_reads(paths: Iterator[str] | list[str] | tuple[str, ...]) -> None:
    """Add files read earlier (resolved paths) to the enclosing :func:`recording_reads` block, if any.

    For results reused from a cache: the hand cache replays the files its hand was built from.
    """
    log = _READ_LOG.get()
    if log is not None:
        log.extend(p for p in paths if p not in log)


FileKind = Literal["model", "data"]
"""What a file is for, which chooses the error class: ``"model"`` (hand models) or ``"data"`` (YAML files)."""

DEFAULT_MAX_BYTES = 16 * 1024 * 1024
"""Largest file :func:`read_text` reads, in bytes (16 MiB)."""
YAML_MAX_ALIASES = 100
"""Most alias uses (``*name``) in one YAML document."""
YAML_MAX_DEPTH = 64
"""Deepest nesting of YAML lists and mappings, counting what aliases bring in."""
YAML_MAX_NODES = 1_000_000
"""Most YAML nodes (scalars and collections) once every alias is expanded."""
XML_MAX_DEPTH = 256
"""Deepest nesting of XML elements."""
XML_MAX_ELEMENTS = 200_000
"""Most XML elements in one document."""

SNIPPET_CHARS = 40
_ERRORS: dict[str, type[InputFileError]] = {"model": ModelFileError, "data": DataFileError}
_BOMS = (  # UTF-32 first: its little-endian mark starts with UTF-16's
    (b"\x00\x00\xfe\xff", "UTF-32 (big-endian)"),
    (b"\xff\xfe\x00\x00", "UTF-32 (little-endian)"),
    (b"\xfe\xff", "UTF-16 (big-endian)"),
    (b"\xff\xfe", "UTF-16 (little-endian)"),
)
_UTF8_BOM = b"\xef\xbb\xbf"


# ---------------------------------------------------------------------- errors and snippets
def input_error(
    kind: FileKind, path: object, reason: str, *, what: str = "", line: int | None = None, column: int | None = None
) -> InputFileError:
    """The :class:`~dexmanip.errors.InputFileError` subclass for ``kind`` (see the module docstring).

    Parameters
    ----------
    kind
        ``"model"`` gives a :class:`~dexmanip.errors.ModelFileError`, ``"data"`` a
        :class:`~dexmanip.errors.DataFileError`.
    path
        The file, or the label of the text.
    reason
        What is wrong.
    what
        What the file is meant to be (``"grasp file"``, ``"URDF"``), or ``""``.
    line, column
        1-based location, when known.
    """
    try:
        cls = _ERRORS[kind]
    except KeyError:
        raise ValueError(f"kind must be 'model' or 'data', got {kind!r}") from None
    return cls(path, reason, what=what, line=line, column=column)


def snippet(text: str, limit: int = SNIPPET_CHARS) -> str:
    r"""``text`` quoted for an error message: non-printable characters as ``?``, at most ``limit`` characters.

    Examples
    --------
    >>> snippet("a\tb\x00c")
    "'a?b?c'"
    """
    clean = "".join(c if c.isprintable() else "?" for c in text)
    if len(clean) > limit:
        clean = clean[: limit - 3] + "..."
    return f"'{clean}'"


# ---------------------------------------------------------------------- bytes -> text
def read_text(path: str | os.PathLike[str], *, what: str, kind: FileKind, max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """Read a whole file as UTF-8 text, refusing anything that is not small, regular, UTF-8 text.

    Parameters
    ----------
    path
        The file.
    what
        What the file is meant to be, for messages (``"grasp file"``, ``"URDF"``, ``"MJCF file"``).
    kind
        ``"model"`` or ``"data"``: chooses the error class (see the module docstring).
    max_bytes
        Largest accepted size [bytes]; checked with ``fstat`` before reading, and again on the bytes read (a
        file that grows, or a ``/proc`` file whose size reads as 0).

    Returns
    -------
    str
        The text, without a leading UTF-8 byte-order mark. Line endings are left as they are.

    Raises
    ------
    InputFileError
        (``ModelFileError`` or ``DataFileError``) when the file is missing, a folder or a device, unreadable,
        larger than ``max_bytes``, starts with a UTF-16 or UTF-32 byte-order mark, contains a NUL byte ("looks
        binary"), or is not valid UTF-8 (the message gives the byte offset and line of the first bad byte and at
        most 40 sanitised characters before it).
    """
    p = os.fspath(path)

    def fail(reason: str, line: int | None = None) -> NoReturn:
        raise input_error(kind, p, reason, what=what, line=line)

    # O_NONBLOCK: opening a FIFO must not hang; it is refused as "not a regular file" below.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        fail("not found")
    except IsADirectoryError:
        fail("is a folder, not a file")
    except PermissionError:
        fail("cannot be read: permission denied")
    except (OSError, ValueError) as exc:  # ValueError: a NUL character in the path
        fail(f"cannot be opened: {getattr(exc, 'strerror', None) or exc}")
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            fail("is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            fail("is not a regular file (a device, pipe or socket)")
        if st.st_size > max_bytes:
            fail(f"is {st.st_size:,} bytes, more than the limit of {max_bytes:,} bytes")
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        fail(f"cannot be read: {exc.strerror or exc}")
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        fail(f"is more than the limit of {max_bytes:,} bytes")
    if _READ_LOG.get() is not None:
        with contextlib.suppress(OSError, RuntimeError):
            note_reads([str(Path(p).resolve())])
    return _decode(data, fail)


def _decode(data: bytes, fail: Callable[[str, int | None], NoReturn]) -> str:
    start = len(_UTF8_BOM) if data.startswith(_UTF8_BOM) else 0
    if not start:
        for bom, name in _BOMS:
            if data.startswith(bom):
                fail(f"looks binary: it starts with a {name} byte-order mark; save it as UTF-8", None)
    nul = data.find(b"\x00", start)
    if nul >= 0:
        fail(f"looks binary: NUL byte at byte offset {nul}; expected UTF-8 text", data.count(b"\n", 0, nul) + 1)
    try:
        return data[start:].decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = start + exc.start
        line = data.count(b"\n", 0, offset) + 1
        line_start = data.rfind(b"\n", 0, offset) + 1
        before = data[max(line_start, offset - SNIPPET_CHARS) : offset].decode("utf-8", "replace")
        after = f" after {snippet(before)}" if before else ""
        fail(
            f"not UTF-8 text: byte 0x{data[offset]:02x} at byte offset {offset}{after} is not valid UTF-8; "
            "save the file as UTF-8",
            line,
        )


# ---------------------------------------------------------------------- YAML
_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = frozenset(_TAG + t for t in ("null", "bool", "int", "float", "str", "binary", "timestamp"))
_SEQ_TAG, _MAP_TAG, _MERGE_TAG, _STR_TAG = _TAG + "seq", _TAG + "map", _TAG + "merge", _TAG + "str"
_Loader: type[Any] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Merge:
    """The ``<<`` key of a mapping (a merge of other mappings into it)."""

    def __str__(self) -> str:
        return "<<"

    def __repr__(self) -> str:
        return "'<<'"


_MERGE = _Merge()
_NO_KEY = object()


@dataclass
class _Anchor:
    value: Any
    size: int  # nodes once expanded
    height: int  # collection levels (0 for a scalar)


@dataclass
class _Open:
    """A list or mapping whose end event has not arrived yet."""

    value: list[Any] | dict[Any, Any]
    anchor: str | None
    mark: Any
    size: int = 1
    height: int = 1
    key: Any = _NO_KEY
    key_lines: dict[Any, int] = field(default_factory=dict)
    merges: list[list[dict[Any, Any]]] = field(default_factory=list)


class _Limit(Exception):
    """A budget or rule broken at a known place (turned into an InputFileError by load_yaml)."""

    def __init__(self, reason: str, mark: Any) -> None:
        super().__init__(reason)
        self.reason = reason
        self.mark = mark


def load_yaml(
    text: str,
    *,
    label: str,
    what: str = "",
    kind: FileKind = "data",
    max_aliases: int = YAML_MAX_ALIASES,
    max_depth: int = YAML_MAX_DEPTH,
    max_nodes: int = YAML_MAX_NODES,
    string_keys: bool = True,
) -> Any:
    """Parse one YAML document into Python data, within budgets, without recursion.

    The result equals ``yaml.safe_load(text)`` for every document that passes the checks (aliases are shared
    objects there too, and merge keys ``<<`` work the same way).

    Parameters
    ----------
    text
        The document (from :func:`read_text`).
    label
        The file name, for messages and the error's ``path``.
    what
        What the file is meant to be (``"grasp file"``), for messages.
    kind
        Error class, ``"data"`` (default) or ``"model"`` (see the module docstring).
    max_aliases
        Most alias uses (``*name``).
    max_depth
        Deepest nesting of lists and mappings; an alias counts with the depth of what it refers to.
    max_nodes
        Most nodes (scalars including keys, lists, mappings) with every alias expanded: the size of the data
        for anything that walks it (a schema validator, a JSON dump).
    string_keys
        Refuse mapping keys that are not strings (``1:``, ``null:``, ``yes:`` which YAML 1.1 reads as ``True``),
        naming the key and suggesting quotes.

    Returns
    -------
    object
        ``None`` for an empty document, else a dict, list or scalar (str, int, float, bool, None, bytes for
        ``!!binary``, datetime.date or datetime.datetime for timestamps such as ``2001-12-14``).

    Raises
    ------
    InputFileError
        (``DataFileError`` by default) for invalid YAML, more than one document, more than ``max_aliases`` alias
        uses, more than ``max_nodes`` expanded nodes, nesting deeper than ``max_depth``, duplicate keys (naming
        the key and both lines), non-string or complex keys, duplicate or undefined anchors, an alias inside
        the collection it names, tags other than the YAML core types, or a scalar its tag cannot read.
    """

    def fail(reason: str, mark: Any = None) -> NoReturn:
        line = None if mark is None else mark.line + 1
        column = None if mark is None else mark.column + 1
        raise input_error(kind, label, reason, what=what, line=line, column=column)

    loader: Any = None
    try:
        loader = _Loader(text)  # the pure-Python reader checks the characters here already
        loader.get_event()  # StreamStartEvent
        result: Any = None
        documents = 0
        while not loader.check_event(yaml.StreamEndEvent):
            start = loader.get_event()  # DocumentStartEvent
            documents += 1
            if documents > 1:
                fail("expected one YAML document, found a second one (---); split the file", start.start_mark)
            result = _build_document(loader, max_aliases, max_depth, max_nodes, string_keys)
            loader.get_event()  # DocumentEndEvent
        return result
    except _Limit as exc:
        fail(exc.reason, exc.mark)
    except yaml.MarkedYAMLError as exc:
        fail(_yaml_reason(exc, max_depth), exc.problem_mark or exc.context_mark)
    except yaml.reader.ReaderError as exc:
        ch = exc.character
        shown = f"#x{ch:04x}" if isinstance(ch, int) else f"#x{ord(ch):04x}" if len(str(ch)) == 1 else "?"
        # libyaml counts bytes of the UTF-8 encoding, the pure-Python reader counts characters
        before = text.encode("utf-8")[: exc.position] if _Loader is not yaml.SafeLoader else text[: exc.position]
        line = before.count(b"\n" if isinstance(before, bytes) else "\n")  # type: ignore[arg-type]
        fail(f"not valid YAML: character {shown}: {exc.reason}", _Mark(line, 0))
    except yaml.YAMLError as exc:
        fail(f"not valid YAML: {' '.join(str(exc).split())[:200]}")
    except (UnicodeError, ValueError) as exc:  # e.g. lone surrogates in a str that did not come from read_text
        fail(f"not valid YAML text: {exc.__class__.__name__}")
    finally:
        if loader is not None:
            loader.dispose()


@dataclass(frozen=True)
class _Mark:
    line: int
    column: int


def _yaml_reason(exc: yaml.MarkedYAMLError, max_depth: int) -> str:
    problem = " ".join(str(exc.problem or "").split())
    if problem == "exceeded maximum nesting depth":  # libyaml's own limit (1000 levels), ahead of ours
        return f"nesting deeper than {max_depth} levels (lists and mappings inside each other)"
    context = " ".join(str(exc.context or "").split())
    reason = f"not valid YAML: {problem or context}"
    if context and problem and exc.context_mark is not None:
        reason += f" ({context} started at line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1})"
    return reason[:300]


def _build_document(loader: Any, max_aliases: int, max_depth: int, max_nodes: int, string_keys: bool) -> Any:
    """Build one document from the parser's events with an explicit stack (see :func:`load_yaml`)."""
    anchors: dict[str, _Anchor] = {}
    anchor_marks: dict[str, Any] = {}
    open_anchors: set[str] = set()
    stack: list[_Open] = []
    nodes = 0
    aliases = 0
    done = False
    root: Any = None

    def define(anchor: str | None, mark: Any) -> None:
        if anchor is None:
            return
        if anchor in anchor_marks:
            first = anchor_marks[anchor]
            raise _Limit(f"anchor &{anchor} is defined twice (first at line {first.line + 1}); rename one", mark)
        anchor_marks[anchor] = mark

    def attach(value: Any, size: int, height: int, mark: Any, raw: str | None, is_collection: bool) -> None:
        nonlocal root, done
        if not stack:
            root, done = value, True
            return
        top = stack[-1]
        top.size += size
        top.height = max(top.height, height + 1)
        if isinstance(top.value, list):
            top.value.append(value)
            return
        if top.key is _NO_KEY:  # this node is a key
            if is_collection:
                raise _Limit("a list or mapping as a mapping key is not supported", mark)
            if string_keys and value is not _MERGE and not isinstance(value, str):
                shown = snippet(raw) if raw is not None else repr(value)
                raise _Limit(f"key {shown} is read as {type(value).__name__} {value!r}, not a string; quote it", mark)
            if value in top.key_lines:
                raise _Limit(
                    f"duplicate key {snippet(str(value))} (first at line {top.key_lines[value]}); "
                    "a key may appear once in a mapping",
                    mark,
                )
            top.key_lines[value] = mark.line + 1
            top.key = value
            return
        key, top.key = top.key, _NO_KEY
        if key is _MERGE:
            if isinstance(value, dict):
                top.merges.append([value])
            elif isinstance(value, list) and all(isinstance(v, dict) for v in value):
                top.merges.append(value)
            else:
                raise _Limit("a merge key (<<) needs a mapping or a list of mappings", mark)
        else:
            cast(dict, top.value)[key] = value

    def count(n: int, mark: Any, alias: str | None = None) -> None:
        nonlocal nodes
        nodes += n
        if nodes > max_nodes:
            via = f" (alias *{alias} expands to {n:,} nodes)" if alias else ""
            raise _Limit(f"more than {max_nodes:,} nodes once aliases are expanded{via}", mark)

    while not done:
        event = loader.get_event()
        mark = event.start_mark
        if isinstance(event, yaml.ScalarEvent):
            count(1, mark)
            define(event.anchor, mark)
            in_key = bool(stack) and isinstance(stack[-1].value, dict) and stack[-1].key is _NO_KEY
            value = _scalar(loader, event, in_key)
            if event.anchor is not None:
                anchors[event.anchor] = _Anchor(value, 1, 0)
            attach(value, 1, 0, mark, event.value, False)
        elif isinstance(event, yaml.AliasEvent):
            name = event.anchor
            if name in open_anchors:
                raise _Limit(f"alias *{name} is inside the collection &{name} it names (recursive data)", mark)
            if name not in anchors:
                raise _Limit(f"alias *{name} names no anchor defined before it", mark)
            aliases += 1
            if aliases > max_aliases:
                raise _Limit(f"more than {max_aliases} aliases (*name); expand some of them", mark)
            target = anchors[name]
            count(target.size, mark, name)
            if len(stack) + target.height > max_depth:
                raise _Limit(
                    f"alias *{name} makes the nesting deeper than {max_depth} levels (lists and mappings inside "
                    "each other)",
                    mark,
                )
            attach(target.value, target.size, target.height, mark, None, target.height > 0)
        elif isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(stack) >= max_depth:
                raise _Limit(f"nesting deeper than {max_depth} levels (lists and mappings inside each other)", mark)
            count(1, mark)
            define(event.anchor, mark)
            is_map = isinstance(event, yaml.MappingStartEvent)
            tag = event.tag
            if tag is None or tag == "!":
                tag = loader.resolve(yaml.MappingNode if is_map else yaml.SequenceNode, None, event.implicit)
            if tag != (_MAP_TAG if is_map else _SEQ_TAG):
                what = "mapping" if is_map else "list"
                raise _Limit(f"tag {_show_tag(tag)} on a {what} is not supported; remove it", mark)
            if event.anchor is not None:
                open_anchors.add(event.anchor)
            stack.append(_Open({} if is_map else [], event.anchor, mark))
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            node = stack.pop()
            value = node.value
            if node.merges:
                merged: dict[Any, Any] = {}
                for group in node.merges:
                    for mapping in reversed(group):  # the first mapping of a list wins, as in PyYAML
                        merged.update(mapping)
                merged.update(cast(dict, value))  # the mapping's own keys win
                value = merged
            if node.anchor is not None:
                open_anchors.discard(node.anchor)
                anchors[node.anchor] = _Anchor(value, node.size, node.height)
            attach(value, node.size, node.height, node.mark, None, True)
        else:  # pragma: no cover - the parser emits nothing else inside a document
            raise _Limit(f"unexpected YAML event {type(event).__name__}", mark)
    return root


def _show_tag(tag: object) -> str:
    text = str(tag)
    return snippet("!!" + text[len(_TAG) :] if text.startswith(_TAG) else text)


def _scalar(loader: Any, event: Any, in_key: bool) -> Any:
    tag = event.tag
    if tag is None or tag == "!":
        tag = loader.resolve(yaml.ScalarNode, event.value, event.implicit)
    if tag == _MERGE_TAG:
        return _MERGE if in_key else "<<"
    if tag not in _SCALAR_TAGS:
        raise _Limit(f"tag {_show_tag(tag)} is not supported; remove it", event.start_mark)
    node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark, style=event.style)
    try:
        return loader.yaml_constructors[tag](loader, node)
    except Exception as exc:  # int() beyond 4300 digits, !!bool maybe, !!binary of bad base64, ...
        kind = tag.rsplit(":", 1)[-1]
        detail = " ".join(str(exc).split())[:80]
        raise _Limit(f"{snippet(event.value)} is not a valid {kind}: {detail}", event.start_mark) from None


def load_yaml_file(
    path: str | os.PathLike[str],
    *,
    what: str = "YAML file",
    kind: FileKind = "data",
    max_bytes: int = DEFAULT_MAX_BYTES,
    max_aliases: int = YAML_MAX_ALIASES,
    max_depth: int = YAML_MAX_DEPTH,
    max_nodes: int = YAML_MAX_NODES,
    string_keys: bool = True,
) -> Any:
    """:func:`read_text` then :func:`load_yaml`, with the file's path as the label."""
    text = read_text(path, what=what, kind=kind, max_bytes=max_bytes)
    return load_yaml(
        text,
        label=os.fspath(path),
        what=what,
        kind=kind,
        max_aliases=max_aliases,
        max_depth=max_depth,
        max_nodes=max_nodes,
        string_keys=string_keys,
    )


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
