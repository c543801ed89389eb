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

from .text import (
    DEFAULT_MAX_BYTES,
    SNIPPET_CHARS,
    FileKind,
    input_error,
    note_reads,
    read_text,
    recording_reads,
    snippet,
)
from .xmldoc import XML_MAX_DEPTH, XML_MAX_ELEMENTS, parse_xml, parse_xml_file
from .yamldoc import YAML_MAX_ALIASES, YAML_MAX_DEPTH, YAML_MAX_NODES, load_yaml, load_yaml_file

__all__ = [
    "DEFAULT_MAX_BYTES",
    "SNIPPET_CHARS",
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
