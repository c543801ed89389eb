"""Records as text for people and files: one renderer for table, Markdown, CSV and JSON output."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from typing import Any

from .vocabulary import OutputFormat


def render_records(
    rows: Sequence[dict[str, Any]], fmt: OutputFormat | str, columns: Sequence[str] | None = None
) -> str:
    """Rows of plain values (same keys) as an aligned ``table``, ``markdown``, ``csv`` or ``json``.

    ``columns``: the column names, for a header even when there is no row (default: the first row's keys).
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
        lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
        return "\n".join(lines + ["| " + " | ".join(c.replace("|", "/") for c in r) + " |" for r in cells])
    widths = [max(len(c), *(len(r[i]) for r in cells)) if cells else len(c) for i, c in enumerate(cols)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in cells]
    return "\n".join(lines)
