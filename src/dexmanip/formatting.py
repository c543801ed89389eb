"""Numbers and paths for people and for files: one spelling of inf, zero and missing values everywhere.

JSON has no infinity, so an unbounded metric is the string ``"inf"``; CSV cells leave missing values empty.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def fmt_value(x: float | None, spec: str = ".4e") -> str:
    """A metric value for a report: ``spec`` notation, with 'inf', '0' and '' (None) spelled out."""
    if x is None:
        return ""
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    return f"{x:{spec}}"


def axis_text(v: np.ndarray | None) -> str:
    """A unit vector as ``[+x.xxx +y.yyy +z.zzz]`` (no ``-0.000``); None is the empty cell."""
    if v is None:
        return ""
    vals = np.where(np.abs(np.asarray(v, float)) < 5e-4, 0.0, np.asarray(v, float))
    return "[" + " ".join(f"{x:+.3f}" for x in vals) + "]"


def json_number(x: float | None) -> float | str | None:
    """A float for JSON: ``"inf"`` / ``"-inf"`` for infinities, None stays None."""
    if x is None:
        return None
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def json_vector(v: np.ndarray | None) -> list[float] | None:
    """A flat list of floats (None stays None)."""
    return None if v is None else [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]


def json_matrix(m: np.ndarray) -> list[list[float]]:
    """A list of rows of floats."""
    return [[float(x) for x in row] for row in np.asarray(m, dtype=float)]


def csv_number(x: float | None) -> str:
    """A CSV cell: full precision (repr), 'inf' for infinities, empty for None or NaN."""
    if x is None or math.isnan(float(x)):
        return ""
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def shown_path(source: str) -> str:
    """A model path as people read it: resolved (no ``..``), relative to the working folder when inside it.

    ``grasps/../hands/h.xml`` prints as ``models/hands/h.xml`` run from the project folder. Only for display:
    files are always opened by the path as given. A name that is not a file (a built-in hand) is unchanged.
    """
    path = Path(source)
    if not path.is_file():
        return source
    real = path.resolve()
    try:
        return str(real.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(real)


def resolved_path(source: str) -> str:
    """A model path for files and JSON: absolute, resolved (no ``..``); a built-in hand's name unchanged."""
    path = Path(source)
    return str(path.resolve()) if path.is_file() else source


def one_line(text: str, limit: int = 600) -> str:
    """``text`` on one line (runs of whitespace as one space), cut to ``limit`` characters with '...'."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
