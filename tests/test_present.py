"""Records as text (dexmanip.present): one renderer for table, Markdown, CSV and JSON."""

from __future__ import annotations

import csv
import io
import json

import pytest

from dexmanip import ConfigurationError
from dexmanip.present import render_records

ROWS = [
    {"metric": "velocity", "value": 2.0080093658915346e-4, "units": "m^2", "note": None},
    {"metric": "force", "value": 11205.127018922194, "units": "m^-2", "note": "a | b"},
]


def test_json_is_the_records():
    assert json.loads(render_records(ROWS, "json")) == ROWS


def test_csv_reads_back_with_full_precision():
    text = render_records(ROWS, "csv")
    back = list(csv.DictReader(io.StringIO(text)))
    assert [r["metric"] for r in back] == ["velocity", "force"]
    assert [float(r["value"]) for r in back] == [r["value"] for r in ROWS]
    assert back[0]["note"] == "" and back[1]["note"] == "a | b"
    assert not text.endswith("\n")


def test_markdown_table():
    lines = render_records(ROWS, "markdown").splitlines()
    assert lines[0] == "| metric | value | units | note |"
    assert lines[1] == "|---|---|---|---|"
    assert lines[3] == "| force | 11205.127018922194 | m^-2 | a \\| b |"  # escaped: a bare pipe would split the cell
    assert len(lines) == 4


def test_aligned_table():
    lines = render_records(ROWS, "table").splitlines()
    assert len(lines) == 4
    header, rule = lines[0], lines[1]
    starts = [header.index(c) for c in ("metric", "value", "units", "note")]
    for line, row in zip(lines[2:], ROWS, strict=True):
        for s, key in zip(starts, row, strict=True):
            cell = "" if row[key] is None else str(row[key])
            assert line[s : s + len(cell)] == cell  # every cell starts where its header does
        assert line == line.rstrip()
    assert set(rule.replace(" ", "")) == {"-"}
    assert lines[2].split()[:3] == ["velocity", "0.00020080093658915346", "m^2"]


def test_empty_and_bad_format():
    assert render_records([], "json") == "[]"
    assert render_records([], "csv") == ""
    with pytest.raises(ConfigurationError, match="format 'yaml' unknown"):
        render_records(ROWS, "yaml")


NAMED = [{"name": "a\nb|c", "value": 1.5}, {"name": "tab\there <b> \\ \x1b[31m\u2028", "value": 2.0}]


def test_a_newline_or_a_pipe_in_a_name_breaks_no_row():
    md = render_records(NAMED, "markdown").splitlines()
    assert len(md) == 4
    assert md[2] == "| a\\\\nb\\|c | 1.5 |"  # renders as a\nb|c in one cell
    assert md[3] == "| tab\\\\there \\<b\\> \\\\ \\\\x1b[31m\\\\u2028 | 2.0 |"
    assert all(line.count("|") - line.count("\\|") == 3 for line in md[2:])  # two cells, unescaped pipes
    table = render_records(NAMED, "table").splitlines()
    assert len(table) == 4 and table[2].split() == ["a\\nb|c", "1.5"]
    assert table[3].startswith("tab\\there <b> \\ \\x1b[31m\\u2028 ")
    assert all(line.isprintable() for line in table)
    back = list(csv.DictReader(io.StringIO(render_records(NAMED, "csv"))))
    assert [r["name"] for r in back] == [r["name"] for r in NAMED]  # quoted: the newline stays in its field
    assert [r["name"] for r in json.loads(render_records(NAMED, "json"))] == [r["name"] for r in NAMED]
