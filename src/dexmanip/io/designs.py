"""The designs table of a study on disk: its columns, Parquet partitions, ``study.json`` and the top grasp files.

Outputs (one folder, claimed by :class:`~dexmanip.io.outputs.OutputDir`):

- ``study.json``: the study (name, fingerprint, variables, objective, units), written first;
- ``designs/part-<n>.parquet``: the designs table in partitions, each written atomically as results
  arrive. Columns: ``design`` (index), one per variable (numbers, or text for text values and
  directions as JSON), ``objective`` [metric units; NaN unless ok or singular], ``status``, ``reason``,
  ``seconds`` and ``cpu_seconds`` (the design's wall and CPU time in its worker [s]), ``worker`` (its
  address; ``local`` in-process), ``candidates``, ``ok_candidates``, ``best_candidate`` (-1: none), per
  contact of the base ``<c>_azimuth_deg``, ``<c>_elevation_deg`` and ``<c>_{x,y,z}_m`` (the best
  candidate's point, object frame) and ``best_grasp`` (the best candidate's grasp file, YAML text).
  Each file's metadata carries the study's fingerprint; :func:`read_designs` returns them as one table
  sorted by design;
- ``<study>_top01.yaml`` ...: the best grasp of each of the ``top_k`` best designs (explicit joints);
- ``summary.json``: counts by status, timing and the ranked top designs, written last.

"""

from __future__ import annotations

import io
import json
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DataFileError
from ..studies.study import ranked_rows
from .outputs import OutputDir, safe_name

if TYPE_CHECKING:
    import pyarrow as pa

    from ..studies.study import StudyProblem, Variable

#: Columns every designs table has besides the variables and the per-contact columns.
FIXED_COLUMNS = (
    "design",
    "objective",
    "status",
    "reason",
    "seconds",
    "cpu_seconds",
    "worker",
    "candidates",
    "ok_candidates",
    "best_candidate",
    "best_grasp",
)
#: The partitions' folder, and a partition's name in the manifest (its number in group 1).
PARTS_DIR = "designs"
PART_NAME = re.compile(r"^designs/part-(\d{5,})\.parquet$")
#: Per contact of the base, the columns ``<c>_<suffix>`` of the best candidate's point.
CONTACT_SUFFIXES = ("azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m")
#: ``study.json``'s ``format`` (also in the study's fingerprint).
STUDY_FORMAT = "dexmanip-study"


def plain_value(value: Any) -> Any:
    """A design value as JSON data (numbers, strings, lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [plain_value(v) for v in value]
    return value


def design_schema(problem: StudyProblem) -> pa.Schema:
    """The designs table's schema (columns in the module docstring), with the study in its metadata."""
    import pyarrow as pa

    fields = [pa.field("design", pa.int64())]
    for v in problem.variables:
        fields.append(pa.field(v.name, pa.float64() if v.numeric else pa.string()))
    fields += [
        pa.field("objective", pa.float64()),
        pa.field("status", pa.string()),
        pa.field("reason", pa.string()),
        pa.field("seconds", pa.float64()),
        pa.field("cpu_seconds", pa.float64()),
        pa.field("worker", pa.string()),
        pa.field("candidates", pa.int64()),
        pa.field("ok_candidates", pa.int64()),
        pa.field("best_candidate", pa.int64()),
    ]
    for c in problem.contacts:
        fields += [pa.field(f"{c}_{s}", pa.float64()) for s in CONTACT_SUFFIXES]
    fields.append(pa.field("best_grasp", pa.string()))
    meta = {
        b"dexmanip.study": problem.name.encode(),
        b"dexmanip.fingerprint": problem.fingerprint.encode(),
        b"dexmanip.objective": problem.objective.encode(),
        b"dexmanip.metric": str(problem.metric).encode(),
        b"dexmanip.units": problem.metric.units.encode(),
    }
    return pa.schema(fields, metadata=meta)


def column_value(variable: Variable, value: Any) -> Any:
    """A design value as its column holds it: a float, or text (directions as JSON)."""
    if variable.numeric:
        return float(value)
    return value if isinstance(value, str) else json.dumps(plain_value(value))


def rows_table(problem: StudyProblem, rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """Result rows (dicts from :func:`~dexmanip.studies.study_run.evaluate_design`) as a designs table."""
    import pyarrow as pa

    schema = design_schema(problem)
    by_name = {v.name: v for v in problem.variables}
    cols: dict[str, list[Any]] = {f.name: [] for f in schema}
    for row in rows:
        for name in cols:
            if name in by_name:
                cols[name].append(column_value(by_name[name], row["variables"][name]))
            else:
                cols[name].append(row.get(name))
    return pa.Table.from_pydict(cols, schema=schema)


def partition_name(number: int) -> str:
    """``designs/part-<n>.parquet`` (five digits at least, so that names sort in order)."""
    return f"{PARTS_DIR}/part-{number:05d}.parquet"


def table_bytes(table: pa.Table) -> bytes:
    """A table as Parquet bytes (zstd)."""
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


class PartitionWriter:
    """Collects result rows and writes them as numbered partitions, each atomically and recorded.

    A partition is written when it holds ``rows`` rows or ``seconds`` have passed since the last one
    (checked when a row arrives), and by :meth:`flush`.
    """

    def __init__(self, out: OutputDir, problem: StudyProblem, *, start: int, rows: int, seconds: float) -> None:
        self.out = out
        self.problem = problem
        self.number = start
        self.rows = max(1, int(rows))
        self.seconds = float(seconds)
        self.pending: list[Mapping[str, Any]] = []
        self.paths: list[Path] = []
        self._last = time.monotonic()

    def add(self, row: Mapping[str, Any]) -> None:
        """Keep a row; write the partition when it is full or due."""
        self.pending.append(row)
        if len(self.pending) >= self.rows or time.monotonic() - self._last >= self.seconds:
            self.flush()

    def flush(self) -> Path | None:
        """Write the pending rows as the next partition (nothing when there are none)."""
        if not self.pending:
            return None
        table = rows_table(self.problem, self.pending)
        path = self.out.write(partition_name(self.number), table_bytes(table))
        self.pending = []
        self.number += 1
        self.paths.append(path)
        self._last = time.monotonic()
        return path


def read_partition(path: Path, fingerprint: str | None = None) -> pa.Table:
    """One partition, checked to belong to the study with ``fingerprint`` (when given).

    Raises
    ------
    DataFileError
        The file is not a readable Parquet table, or it belongs to another study.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise DataFileError(path, f"not a readable Parquet partition: {exc}", what="designs partition") from None
    meta = table.schema.metadata or {}
    got = meta.get(b"dexmanip.fingerprint", b"").decode()
    if fingerprint is not None and got != fingerprint:
        raise DataFileError(
            path,
            f"a partition of another study (fingerprint {got[:12] or 'none'}, expected {fingerprint[:12]})",
            what="designs partition",
        )
    return table


def read_designs(out_dir: str | Path) -> pa.Table:
    """The designs table of a study's output folder: every partition, one row per design, sorted by design.

    Raises
    ------
    DataFileError
        No ``study.json`` or no partition in the folder, an unreadable partition, or partitions of another
        study than ``study.json`` names.
    """
    import pyarrow as pa

    root = Path(out_dir)
    info = read_study_info(root)
    parts = sorted((root / PARTS_DIR).glob("part-*.parquet"))
    if not parts:
        raise DataFileError(
            root / PARTS_DIR, "no designs partition (part-*.parquet): run the study first", what="study"
        )
    tables = [read_partition(p, info["fingerprint"]) for p in parts]
    return first_row_per_design(pa.concat_tables(tables).sort_by("design"))


def first_row_per_design(table: pa.Table) -> pa.Table:
    """Keep the first row of each design (the table is sorted by design)."""
    design = table.column("design").to_numpy()
    if len(design) < 2 or np.all(design[1:] != design[:-1]):
        return table
    keep = np.concatenate([[True], design[1:] != design[:-1]])
    return table.filter(keep)


def read_study_info(out_dir: str | Path) -> dict[str, Any]:
    """``study.json`` of an output folder (the study's name, fingerprint, variables, units)."""
    path = Path(out_dir) / "study.json"
    if not path.is_file():
        raise DataFileError(path, "not found: this folder holds no study output", what="study")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataFileError(path, f"cannot be read: {exc}", what="study") from None
    if not isinstance(data, dict) or data.get("format") != STUDY_FORMAT or not isinstance(data.get("fingerprint"), str):
        raise DataFileError(path, "not a dexmanip study description", what="study")
    return data


def study_info(problem: StudyProblem) -> dict[str, Any]:
    """``study.json``: what the folder holds, for readers, plots and resuming."""
    return {
        "format": STUDY_FORMAT,
        "version": 1,
        "name": problem.name,
        "description": problem.description,
        "source": problem.source,
        "fingerprint": problem.fingerprint,
        "base": "sweep",
        "objective": problem.objective,
        "metric": str(problem.metric),
        "metric_symbol": problem.metric.symbol,
        "units": problem.metric.units,
        "task_directions": problem.task_directions,
        "designs": len(problem.designs),
        "contacts": list(problem.contacts),
        "variables": [
            {
                "name": v.name,
                "targets": list(v.targets),
                "kind": v.kind,
                "units": v.units,
                "numeric": v.numeric,
                **({"values": [plain_value(x) for x in v.values]} if v.kind != "samples" else {}),
                **({"samples": v.samples, "range": list(v.range)} if v.range is not None else {}),
            }
            for v in problem.variables
        ],
    }


def write_top_designs(out: OutputDir, problem: StudyProblem, table: pa.Table) -> list[Path]:
    """Write the best grasp of each of the ``top_k`` best ``ok`` designs as ``<study>_top01.yaml`` ..."""
    paths = []
    for rank, i in enumerate(ranked_rows(table)[: problem.top_k], start=1):
        text = table.column("best_grasp")[i].as_py()
        if not text:
            continue
        paths.append(out.write(f"{safe_name(problem.name)}_top{rank:02d}.yaml", text))
    return paths


def write_study_json(out: OutputDir, name: str, data: Mapping[str, Any]) -> Path:
    """Write a JSON file of the study's folder atomically (recorded in the manifest)."""
    return out.write(name, json.dumps(data, indent=2) + "\n")
