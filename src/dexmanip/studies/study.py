"""Hand-design studies: which link lengths, base placement and object size give the best grasp for a task.

A study evaluates many *designs*; each design sets some variables (xacro args of the hand, the object's
size or place, the task direction) on a base sweep (:mod:`dexmanip.studies.sweep`) and solves that sweep.
Its *objective* is the best candidate's score, min_j M(p_j) over the task directions p_j (the metric's
minimum over all directions without one), in the metric's units (M_v: m^2). Study files are read by
:mod:`dexmanip.io.studies`; the designs table's format is :mod:`dexmanip.io.designs`.

How it runs. :func:`dexmanip.distributed.run_study` sends whole designs as tasks to Dask distributed: a
local cluster of worker processes on this machine (127.0.0.1 only), or an existing cluster given by its
scheduler's address. A task is :func:`dexmanip.studies.study_run.evaluate_design` with plain data (the base
sweep's data, paths, the design's values); it builds its own hand in its worker (``load_hand`` caches per
process) and returns a plain dict, so no Pinocchio object crosses the wire. ``workers=0`` runs the designs
one after another in this process, without Dask: the reference the cluster's results equal exactly
(tests/test_study_cluster.py).

Results you can trust. Rows are written as results arrive, in Parquet partitions (each atomic and
recorded in the folder's manifest); a rerun into the same folder reads the partitions of the same study
(same fingerprint: study, sweep, grasp and hand file contents) and runs only the missing designs. A design
that cannot be built (``invalid``: e.g. a xacro arg value xacro rejects), that no candidate reaches
(``unreachable``) or clears (``colliding``), whose best M along the task is zero (``singular``), or whose
solve raises (``failed``) gets a row with its status and reason; the study goes on. Ctrl-C writes the rows
already received, leaves only complete partitions and a manifest saying ``complete: false``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..present import render_records
from ..vocabulary import Metric, OutputFormat, Status
from .sweep import MAX_CANDIDATES

#: Relative threshold below which a design's best score counts as zero (``singular``): best <= SINGULAR_RTOL * max.
SINGULAR_RTOL = 1e-9


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class Variable:
    """A design variable: what it sets and the values it takes.

    Attributes
    ----------
    name
        Column name in the designs table.
    targets
        What its value sets: xacro args (``l2`` or ``hand_args.l2``), ``object.radius``, ``object.length``,
        ``object.x|y|z`` [m, world frame], or ``task_direction``.
    kind
        ``values``, ``grid`` or ``samples``.
    values
        The listed or grid values (empty for samples); numbers, text, or directions (lists).
    units
        For labels (``m``, ``rad``); ``""`` when unknown.
    numeric
        Whether every value is a number (the column is float64; else text).
    samples, range
        For sampled variables: how many, and [low, high].
    """

    name: str
    targets: tuple[str, ...]
    kind: Literal["values", "grid", "samples"]
    values: tuple[Any, ...] = ()
    units: str = ""
    numeric: bool = True
    samples: int | None = None
    range: tuple[float, float] | None = None


@dataclass(frozen=True)
class Design:
    """One design of a study: its index (0-based, the study's order) and its variables' values."""

    index: int
    variables: Mapping[str, Any] = field(hash=False)

    def task(self) -> dict[str, Any]:
        """The design as a task's plain data."""
        return {"index": int(self.index), "variables": dict(self.variables)}


@dataclass(frozen=True)
class StudyProblem:
    """A study, built: the base sweep as plain data, the design variables and every design.

    Build one with :func:`dexmanip.io.studies.load_study`; run it with :func:`run_study`.

    Attributes
    ----------
    name
        Study name (prefix of the top-k grasp files).
    designs
        Every design, in order.
    variables
        The design variables, in the file's order.
    sweep
        The base sweep's fields (validated), its ``base`` holding the base grasp's data.
    grasp_dir, grasp_label, grasp_prefix
        Folder the grasp's relative paths resolve against; its file (for messages); its field prefix when
        the grasp is inline.
    contacts
        The base grasp's contact names.
    metric, task_directions
        What each design's sweep ranks by (directions (m, 3), world frame, or None).
    objective
        ``best``: the best candidate's score.
    top_k
        Designs whose best grasp files are written.
    fingerprint
        SHA-256 of everything the results depend on: a rerun resumes only the same fingerprint.
    inputs
        The study's files (never written over).
    """

    name: str
    designs: tuple[Design, ...]
    variables: tuple[Variable, ...]
    sweep: Mapping[str, Any] = field(hash=False, repr=False)
    grasp_dir: str = ""
    grasp_label: str = ""
    grasp_prefix: str = ""
    contacts: tuple[str, ...] = ()
    metric: Metric = Metric.VELOCITY
    task_directions: list[list[float]] | None = field(default=None, hash=False)
    objective: str = "best"
    top_k: int = 5
    seed: int = 0
    package_dirs: tuple[str, ...] = ()
    max_candidates: int = MAX_CANDIDATES
    source: str = ""
    inputs: tuple[str, ...] = ()
    fingerprint: str = ""
    description: str = ""

    def __repr__(self) -> str:
        vars_ = ", ".join(
            f"{v.name}: {v.samples} samples" if v.kind == "samples" else f"{v.name}: {len(v.values)} {v.kind}"
            for v in self.variables
        )
        return (
            f"StudyProblem({self.name!r}, {len(self.designs)} designs, variables [{vars_}], "
            f"objective={self.objective!r} of {self.metric.symbol}, contacts={list(self.contacts)})"
        )

    def task_data(self, out_dir: str | Path) -> dict[str, Any]:
        """What every task shares, as plain data (``out_dir``: where grasp files' relative paths start)."""
        return {
            "study": self.name,
            "label": self.source,
            "grasp_label": self.grasp_label,
            "grasp_prefix": self.grasp_prefix,
            "sweep": dict(self.sweep),
            "grasp_dir": self.grasp_dir,
            "package_dirs": list(self.package_dirs),
            "max_candidates": self.max_candidates,
            "targets": {v.name: list(v.targets) for v in self.variables},
            "contacts": list(self.contacts),
            "objective": self.objective,
            "out_dir": str(Path(out_dir).resolve()),
        }


# ---------------------------------------------------------------------- the result
@dataclass(frozen=True)
class StudyResult:
    """Every design of a study with its objective and status (the designs table, sorted by design).

    Attributes
    ----------
    problem
        The study.
    table
        The designs table (a ``pyarrow.Table``; columns in :mod:`dexmanip.io.designs`), sorted by design.
    out_dir
        The study's folder.
    ran, resumed
        Designs evaluated by this run, and read from an earlier run's partitions.
    seconds
        Wall time of this run [s].
    scheduler, workers
        Where the designs ran (the scheduler's address, ``in-process``) and how many workers.
    files
        The top-k grasp files and ``summary.json``.
    summary
        ``summary.json``'s data.
    """

    problem: StudyProblem
    table: Any = field(repr=False)
    out_dir: Path
    ran: int
    resumed: int
    seconds: float
    scheduler: str
    workers: int
    files: tuple[Path, ...] = ()
    summary: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(self.table.num_rows)

    def __repr__(self) -> str:
        best = self.best()
        shown = (
            "none" if best is None else f"design {best['design']} ({best['objective']:.4e} {self.problem.metric.units})"
        )
        return (
            f"StudyResult({self.problem.name!r}, {len(self)} of {len(self.problem.designs)} designs, "
            f"{self.ran} ran, {self.resumed} resumed, best {shown})"
        )

    @property
    def design(self) -> np.ndarray:
        """Design index of each row, (n,) int."""
        return np.asarray(self.table.column("design").to_numpy())

    @property
    def objective(self) -> np.ndarray:
        """Objective of each row [metric units], (n,) (NaN unless ok or singular)."""
        return np.asarray(self.table.column("objective").to_numpy(zero_copy_only=False), dtype=float)

    @property
    def status(self) -> np.ndarray:
        """Status of each row, (n,) strings."""
        return np.array(self.table.column("status").to_pylist(), dtype=object)

    def is_complete(self) -> bool:
        """Whether every design of the study has exactly one row, none of them ``lost``."""
        rows = sorted(self.design.tolist()) == [d.index for d in self.problem.designs]
        return rows and not bool(np.any(self.status == str(Status.LOST)))

    def top(self, k: int | None = None) -> np.ndarray:
        """Design indices of the k best ``ok`` designs (default: the study's top_k), best first."""
        k = self.problem.top_k if k is None else k
        return self.design[ranked_rows(self.table)][:k]

    def best(self) -> dict[str, Any] | None:
        """The best ``ok`` design: ``design``, ``objective`` and each variable's value, or None."""
        rows = ranked_rows(self.table)
        if not rows:
            return None
        i = rows[0]
        out = {"design": int(self.design[i]), "objective": float(self.objective[i])}
        out.update({v.name: self.table.column(v.name)[i].as_py() for v in self.problem.variables})
        return out

    def records(self, k: int | None = None) -> list[dict[str, str]]:
        """The k best designs (default: the study's top_k) as rows of text cells.

        Rank, design, each variable (its units in the column name), the objective.
        """
        cols, rows = self.record_columns(), []
        for rank, i in enumerate(ranked_rows(self.table)[: self.problem.top_k if k is None else k], start=1):
            cells = [str(rank), str(int(self.design[i]))]
            cells += [_shown(self.table.column(v.name)[i].as_py()) for v in self.problem.variables]
            rows.append(dict(zip(cols, [*cells, f"{self.objective[i]:.4e}"], strict=True)))
        return rows

    def record_columns(self) -> list[str]:
        """The columns of :meth:`records`."""
        p = self.problem
        names = [f"{v.name} [{v.units}]" if v.units else v.name for v in p.variables]
        return ["rank", "design", *names, f"objective {p.metric.symbol} [{p.metric.units}]"]

    def describe(self, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
        """A few lines for the terminal: counts, timing, and the best designs as a table (or ``markdown``)."""
        p = self.problem
        counts = {str(s): int(np.sum(self.status == str(s))) for s in Status}
        shown = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        lines = [
            f"study {p.name!r}: {len(self)} of {len(p.designs)} designs ({shown}); {self.ran} ran now, "
            f"{self.resumed} from an earlier run; {self.seconds:.1f} s on {self.workers} worker(s) ({self.scheduler})",
            f"objective: best {p.metric.symbol} of each design's sweep [{p.metric.units}]",
        ]
        records = self.records()
        if records:
            lines += ["", render_records(records, fmt)]
        return "\n".join(lines)


def ranked_rows(table: Any) -> list[int]:
    """Row indices of the ``ok`` designs of a designs table, best objective first (ties: smaller design first)."""
    status = np.array(table.column("status").to_pylist(), dtype=object)
    objective = table.column("objective").to_numpy(zero_copy_only=False).astype(float)
    design = table.column("design").to_numpy()
    ok = np.flatnonzero((status == str(Status.OK)) & np.isfinite(objective))
    return [int(i) for i in ok[np.lexsort((design[ok], -objective[ok]))]]


def _shown(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
