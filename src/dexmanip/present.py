"""Records as text for people and files: one renderer for table, Markdown, CSV and JSON output.

Every table dexmanip prints goes through :func:`text_table` or :func:`markdown_table`, which escape each cell
(a name with a newline or a ``|`` cannot break a row); :func:`render_records` adds CSV and JSON.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from typing import Any

from .vocabulary import OutputFormat

__all__ = ["markdown_cell", "markdown_table", "render_records", "text_cell", "text_table"]


_MARKDOWN = {"\\": "\\\\", "|": "\\|", "<": "\\<", ">": "\\>"}


def text_cell(value: object) -> str:
    r"""``value`` as one table cell on one line: control characters as visible escapes.

    A newline, carriage return or tab becomes ``\n``, ``\r``, ``\t``; any other non-printable character
    (escape sequences, line or paragraph separators) becomes ``\xNN``, ``\uNNNN`` or ``\UNNNNNNNN``. ``None``
    is the empty cell.

    Examples
    --------
    >>> text_cell("a\nb|c"), text_cell(None), text_cell("\x1b[31m")
    ('a\\nb|c', '', '\\x1b[31m')
    """
    if value is None:
        return ""
    text = str(value)
    return text if text.isprintable() else "".join(c if c.isprintable() else _escaped(c) for c in text)


def _escaped(c: str) -> str:
    return c.encode("unicode_escape").decode("ascii")  # \n \r \t, \xNN, \uNNNN, \UNNNNNNNN


def markdown_cell(value: object) -> str:
    r"""``value`` as one Markdown table cell: :func:`text_cell`, then ``\``, ``|``, ``<`` and ``>`` escaped.

    The cell renders as the text table shows it: a ``|`` cannot split the row, a newline cannot end it, and
    ``<tag>`` is not HTML.

    Examples
    --------
    >>> markdown_cell("a\nb|c")
    'a\\\\nb\\|c'
    """
    return "".join(_MARKDOWN.get(c, c) for c in text_cell(value))


def markdown_table(columns: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A Markdown (GFM) table: a header, a rule, one line per row, every cell escaped (:func:`markdown_cell`)."""
    lines = ["| " + " | ".join(markdown_cell(c) for c in columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    return "\n".join(lines + ["| " + " | ".join(markdown_cell(c) for c in row) + " |" for row in rows])


def text_table(columns: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """An aligned text table (a header, a rule of dashes, one line per row), every cell one line (:func:`text_cell`)."""
    head = [text_cell(c) for c in columns]
    cells = [[text_cell(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(head, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in cells]
    return "\n".join(lines)


def render_records(
    rows: Sequence[dict[str, Any]], fmt: OutputFormat | str, columns: Sequence[str] | None = None
) -> str:
    """Rows of plain values (same keys) as an aligned ``table``, ``markdown``, ``csv`` or ``json``.

    ``columns``: the column names, for a header even when there is no row (default: the first row's keys).
    Text and Markdown cells are escaped so that each row stays one line (:func:`text_cell`,
    :func:`markdown_cell`); CSV fields are quoted as :mod:`csv` does (a newline stays inside its quoted
    field); JSON strings are JSON-escaped.
    """
    fmt = OutputFormat.parse(fmt, "format")
    if fmt is OutputFormat.JSON:
        return json.dumps(list(rows), indent=2)
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    cells = [["" if r[c] is None else str(r[c]) for c in cols] for r in rows]
    if fmt is OutputFormat.CSV:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        w.writerows(cells)
        return buf.getvalue().rstrip("\n")
    if fmt is OutputFormat.MARKDOWN:
        return markdown_table(cols, cells)
    return text_table(cols, cells)
