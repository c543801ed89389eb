"""YAML built from PyYAML's event stream with an explicit stack, counting aliases and nodes as they arrive.

See :func:`load_yaml` and :mod:`dexmanip.untrusted`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, NoReturn, cast

import yaml

from .text import DEFAULT_MAX_BYTES, FileKind, input_error, read_text, snippet

__all__ = ["YAML_MAX_ALIASES", "YAML_MAX_DEPTH", "YAML_MAX_NODES", "load_yaml", "load_yaml_file"]

YAML_MAX_ALIASES = 100
"""Most alias uses (``*name``) in one YAML document."""
YAML_MAX_DEPTH = 64
"""Deepest nesting of YAML lists and mappings, counting what aliases bring in."""
YAML_MAX_NODES = 1_000_000
"""Most YAML nodes (scalars and collections) once every alias is expanded."""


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
