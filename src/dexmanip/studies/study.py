"""Hand-design studies: which link lengths, base placement and object size give the best grasp for a task.

A study evaluates many *designs*; each design sets some variables (xacro args of the hand, the object's
size or place, the task direction) on a base sweep (:mod:`dexmanip.studies.sweep`) and solves that sweep.
Its *objective* is the best candidate's score, min_j M(p_j) over the task directions p_j (the metric's
minimum over all directions without one), in the metric's units (M_v: m^2). Study files are read by
:mod:`dexmanip.io.studies`, which also holds the designs table's format.

How it runs. :func:`run_study` sends whole designs as tasks to Dask distributed: a local cluster of
worker processes on this machine (127.0.0.1 only), or an existing cluster given by its scheduler's
address. A task is :func:`evaluate_design` with plain data (the base sweep's data, paths, the design's
values); it builds its own hand in its worker (``load_hand`` caches per process) and returns a plain dict,
so no Pinocchio object crosses the wire. ``workers=0`` runs the designs one after another in this process,
without Dask: the reference the cluster's results equal exactly (tests/test_study_cluster.py).

Results you can trust. Rows are written as results arrive, in Parquet partitions (each atomic and
recorded in the folder's manifest); a rerun into the same folder reads the partitions of the same study
(same fingerprint: study, sweep, grasp and hand file contents) and runs only the missing designs. A design
that cannot be built (``invalid``: e.g. a xacro arg value xacro rejects), that no candidate reaches
(``unreachable``) or clears (``colliding``), whose best M along the task is zero (``singular``), or whose
solve raises (``failed``) gets a row with its status and reason; the study goes on. Ctrl-C writes the rows
already received, leaves only complete partitions and a manifest saying ``complete: false``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np

from ..errors import ConfigurationError, DexmanipError
from ..vocabulary import Metric, Status

#: Relative threshold below which a design's best score counts as zero (``singular``): best <= SINGULAR_RTOL * max.
SINGULAR_RTOL = 1e-9
#: Seconds to wait for an existing scheduler to answer, and for its first worker.
CONNECT_TIMEOUT = 30.0
_REASON_CHARS = 600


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
    max_candidates: int = 2_000_000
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


# ---------------------------------------------------------------------- one design (the task)
def evaluate_design(common: Mapping[str, Any], design: Mapping[str, Any]) -> dict[str, Any]:
    """Build and solve one design's sweep; a plain dict row whatever happens (never raises an Exception).

    Parameters
    ----------
    common
        :meth:`StudyProblem.task_data`.
    design
        :meth:`Design.task`: ``{"index": i, "variables": {name: value}}``.

    Returns
    -------
    dict
        ``design``, ``variables``, ``objective`` (the best candidate's score [metric units], NaN unless
        ``ok`` or ``singular``), ``status``, ``reason``, ``seconds`` and ``cpu_seconds`` (wall and CPU
        time [s]), ``worker``, ``candidates``,
        ``ok_candidates``, ``best_candidate`` (-1: none), per contact ``<c>_azimuth_deg``,
        ``<c>_elevation_deg``, ``<c>_{x,y,z}_m`` (the best candidate's point, object frame [m]) and
        ``best_grasp`` (its grasp file's text, explicit joints).
    """
    t0 = time.perf_counter(), time.process_time()
    index = int(design["index"])
    values = dict(design["variables"])
    row: dict[str, Any] = {
        "design": index,
        "variables": values,
        "objective": math.nan,
        "status": str(Status.FAILED),
        "reason": "",
        "worker": _worker_address(),
        "candidates": 0,
        "ok_candidates": 0,
        "best_candidate": -1,
        "best_grasp": None,
    }
    for c in common["contacts"]:
        for s in ("azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m"):
            row[f"{c}_{s}"] = math.nan
    try:
        from ..io.studies import design_sweep

        problem = design_sweep(common, values)
    except DexmanipError as exc:
        return _finish(row, Status.INVALID, _one_line(str(exc)), t0)
    except Exception as exc:
        return _finish(row, Status.FAILED, _one_line(f"while building: {type(exc).__name__}: {exc}"), t0)
    try:
        from .sweep import solve_sweep

        result = solve_sweep(problem, progress=False)
    except DexmanipError as exc:
        return _finish(row, Status.INVALID, _one_line(str(exc)), t0)
    except Exception as exc:
        return _finish(row, Status.FAILED, _one_line(f"while solving: {type(exc).__name__}: {exc}"), t0)
    summary = result.summary
    row["candidates"], row["ok_candidates"] = int(summary.evaluated), int(summary.ok)
    if summary.best_index is None or summary.best_score is None:
        status = Status.UNREACHABLE if summary.unreachable else Status.COLLIDING
        code = 1 if summary.unreachable else 2
        first = int(np.flatnonzero(result.status_code == code)[0])
        why = (
            f"no candidate is ok: {summary.unreachable} of {summary.evaluated} unreachable, "
            f"{summary.colliding} colliding; "
            f"e.g. candidate {first}: {result.reason(first)}"
        )
        return _finish(row, status, _one_line(why), t0)
    try:
        best = int(summary.best_index)
        row["objective"] = float(summary.best_score)
        row["best_candidate"] = best
        pts = result.points_object(best)
        for k, c in enumerate(common["contacts"]):
            az, el = problem.angles_deg[k][int(result.point_indices[best, k])]
            row[f"{c}_azimuth_deg"], row[f"{c}_elevation_deg"] = float(az), float(el)
            for a, axis in enumerate("xyz"):
                row[f"{c}_{axis}_m"] = float(pts[k, a])
        row["best_grasp"] = _grasp_text(common, index, values, result, best)
        scale = float(np.nanmax(result.maximum[result.status_code == 0]))
        if not summary.best_score > SINGULAR_RTOL * scale:
            why = (
                f"the best candidate's {problem.metric.symbol} along the task is {summary.best_score:.3e} "
                f"{problem.metric.units}: every ok candidate leaves the task outside its reachable subspace"
            )
            return _finish(row, Status.SINGULAR, why, t0)
    except Exception as exc:
        return _finish(row, Status.FAILED, _one_line(f"while reporting: {type(exc).__name__}: {exc}"), t0)
    return _finish(row, Status.OK, "", t0)


def _grasp_text(common: Mapping[str, Any], index: int, values: Mapping[str, Any], result: Any, best: int) -> str:
    """The best candidate's grasp file (explicit joints), with a header saying which design it is."""
    from ..io.files import dump_grasp_text
    from ..io.outputs import safe_name

    p = result.problem
    name = f"{safe_name(str(common['study']))}_design{index:05d}"
    dirs = "" if p.task_directions is None else f" along {np.round(p.task_directions, 6).tolist()}"
    shown = ", ".join(f"{k} = {v}" for k, v in values.items())
    header = (
        f"dexmanip study {common['study']!r}: design {index} ({shown or 'the base'}), best of "
        f"{result.summary.evaluated} candidates (candidate {best}).\n"
        f"objective = best score ({p.metric} metric{dirs}) = {float(result.score[best]):.10e} {p.metric.units}.\n"
        "Joints are explicit: `dexmanip analyze` reproduces the number."
    )
    return dump_grasp_text(result.grasp(best, name=name), out_dir=Path(common["out_dir"]), header=header)


def _finish(row: dict[str, Any], status: Status, reason: str, t0: tuple[float, float]) -> dict[str, Any]:
    row["status"], row["reason"] = str(status), reason
    row["seconds"] = time.perf_counter() - t0[0]
    row["cpu_seconds"] = time.process_time() - t0[1]  # the worker process's: one design at a time per process
    return row


def _one_line(text: str) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= _REASON_CHARS else text[: _REASON_CHARS - 3] + "..."


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def _failed_row(common: Mapping[str, Any], design: Design, exc: BaseException) -> dict[str, Any]:
    """The row of a design whose task did not return (its worker died, the scheduler lost it)."""
    row: dict[str, Any] = {
        "design": design.index,
        "variables": dict(design.variables),
        "objective": math.nan,
        "status": str(Status.FAILED),
        "reason": _one_line(f"the task did not return: {type(exc).__name__}: {exc}"),
        "seconds": math.nan,
        "cpu_seconds": math.nan,
        "worker": "",
        "candidates": 0,
        "ok_candidates": 0,
        "best_candidate": -1,
        "best_grasp": None,
    }
    for c in common["contacts"]:
        for s in ("azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m"):
            row[f"{c}_{s}"] = math.nan
    return row


# ---------------------------------------------------------------------- where the designs run
class _InProcess:
    """Designs one after another in this process (``workers=0``): the reference run."""

    address = "in-process"

    def __enter__(self) -> _InProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    @property
    def n_workers(self) -> int:
        return 1

    def describe(self) -> str:
        return "in this process (no Dask)"

    def run(self, common: Mapping[str, Any], designs: list[Design]) -> Iterator[dict[str, Any]]:
        for d in designs:
            yield evaluate_design(common, d.task())


class _Dask:
    """A Dask client: on a new local cluster, or an existing one.

    The local cluster listens on 127.0.0.1 only (its comms and its HTTP server, at a free port); its
    dashboard link is printed when bokeh is installed (without it the HTTP server has no dashboard pages).
    """

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        self.scheduler = scheduler
        self.workers = workers
        self.client: Any = None
        self.cluster: Any = None
        self.address = ""
        self._futures: dict[str, Any] = {}

    def __enter__(self) -> _Dask:
        from dask.distributed import Client, LocalCluster

        try:
            if self.scheduler is not None:
                try:
                    self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
                except (OSError, TimeoutError, ValueError) as exc:
                    raise ConfigurationError(
                        f"cannot connect to the Dask scheduler at {self.scheduler}: {exc}; start one "
                        "(`dask scheduler`, `dask worker ADDRESS`) or run on this machine with --workers N"
                    ) from None
                try:
                    self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
                except TimeoutError:
                    raise ConfigurationError(
                        f"the Dask scheduler at {self.scheduler} has no worker after {CONNECT_TIMEOUT:.0f} s; "
                        "start some with `dask worker ADDRESS`"
                    ) from None
            else:
                n = self.workers if self.workers is not None else (os.cpu_count() or 1)
                self.cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:0",  # a free port: never 0.0.0.0, never a clash on 8787
                    worker_dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = Client(self.cluster, set_as_default=False)
            self.address = str(self.client.scheduler.address)
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._close()

    def _close(self) -> None:
        if self.client is not None and self._futures:
            with contextlib.suppress(Exception):
                self.client.cancel(list(self._futures.values()), force=True)
        self._futures = {}
        for thing in (self.client, self.cluster):
            if thing is not None:
                with contextlib.suppress(Exception):
                    thing.close()
        self.client = self.cluster = None

    @property
    def n_workers(self) -> int:
        try:
            return len(self.client.scheduler_info()["workers"])
        except Exception:
            return 0

    def dashboard_link(self) -> str | None:
        """The dashboard's address, when there is one (a local cluster needs bokeh for it)."""
        try:
            services = self.client.scheduler_info().get("services", {})
        except Exception:
            return None
        if "dashboard" not in services:
            return None
        if self.cluster is not None and importlib.util.find_spec("bokeh") is None:
            return None
        return str(self.client.dashboard_link)

    def describe(self) -> str:
        where = (
            f"on a local cluster of {self.n_workers} worker processes at {self.address}"
            if self.cluster is not None
            else f"on the Dask cluster at {self.address} ({self.n_workers} workers)"
        )
        link = self.dashboard_link()
        return where + (f"; dashboard: {link}" if link else "")

    def run(self, common: Mapping[str, Any], designs: list[Design]) -> Iterator[dict[str, Any]]:
        from dask.distributed import as_completed

        [shared] = self.client.scatter([dict(common)], broadcast=True)
        tag = uuid.uuid4().hex[:8]
        by_key: dict[str, Design] = {}
        for d in designs:
            fut = self.client.submit(
                evaluate_design, shared, d.task(), key=f"dexmanip-design-{d.index}-{tag}", pure=False, retries=0
            )
            self._futures[fut.key] = fut
            by_key[fut.key] = d
        for fut in as_completed(list(self._futures.values()), loop=self.client.loop):
            d = by_key.pop(fut.key)
            try:
                row = fut.result()
            except Exception as exc:
                row = _failed_row(common, d, exc)
            self._futures.pop(fut.key, None)
            fut.release()
            yield row


# ---------------------------------------------------------------------- the result
@dataclass(frozen=True)
class StudyResult:
    """Every design of a study with its objective and status (the designs table, sorted by design).

    Attributes
    ----------
    problem
        The study.
    table
        The designs table (a ``pyarrow.Table``; columns in :mod:`dexmanip.io.studies`), sorted by design.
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
        """Whether every design of the study has exactly one row."""
        return sorted(self.design.tolist()) == [d.index for d in self.problem.designs]

    def top(self, k: int | None = None) -> np.ndarray:
        """Design indices of the k best ``ok`` designs (default: the study's top_k), best first."""
        from ..io.studies import ranked_rows

        k = self.problem.top_k if k is None else k
        return self.design[ranked_rows(self.table)][:k]

    def best(self) -> dict[str, Any] | None:
        """The best ``ok`` design: ``design``, ``objective`` and each variable's value, or None."""
        from ..io.studies import ranked_rows

        rows = ranked_rows(self.table)
        if not rows:
            return None
        i = rows[0]
        out = {"design": int(self.design[i]), "objective": float(self.objective[i])}
        out.update({v.name: self.table.column(v.name)[i].as_py() for v in self.problem.variables})
        return out

    def describe(self) -> str:
        """A few lines for the terminal: counts, timing, the best designs."""
        p = self.problem
        counts = {str(s): int(np.sum(self.status == str(s))) for s in Status}
        shown = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        lines = [
            f"study {p.name!r}: {len(self)} of {len(p.designs)} designs ({shown}); {self.ran} ran now, "
            f"{self.resumed} from an earlier run; {self.seconds:.1f} s on {self.workers} worker(s) ({self.scheduler})",
            f"objective: best {p.metric.symbol} of each design's sweep [{p.metric.units}]",
        ]
        for rank, d in enumerate(self.top(), start=1):
            i = int(np.flatnonzero(self.design == d)[0])
            vals = ", ".join(
                f"{v.name} = {_shown(self.table.column(v.name)[i].as_py())}{' ' + v.units if v.units else ''}"
                for v in p.variables
            )
            lines.append(f"  {rank}. design {int(d)}: {vals}: {self.objective[i]:.4e} {p.metric.units}")
        return "\n".join(lines)


# ---------------------------------------------------------------------- running a study
def run_study(
    problem: StudyProblem,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    force: bool = False,
    partition_rows: int | None = None,
    flush_seconds: float = 15.0,
    on_design: Callable[[Mapping[str, Any]], None] | None = None,
) -> StudyResult:
    """Evaluate every design of a study (resuming an earlier run into ``out_dir``) and write its results.

    Parameters
    ----------
    problem
        The study (:func:`dexmanip.io.studies.load_study`).
    out_dir
        The study's folder (claimed for the run: locked, every file atomic and in its manifest).
    scheduler
        Address of an existing Dask scheduler (``tcp://host:port``); None: a new local cluster.
    workers
        Worker processes of the local cluster (one thread each); None: one per CPU; 0: no Dask, the
        designs run one after another in this process.
    progress
        A tqdm bar with ETA and the cluster's address (and dashboard, when there is one) on stderr.
    force
        Discard an earlier run's results in ``out_dir`` (also of another study) and overwrite files that
        dexmanip did not write.
    partition_rows, flush_seconds
        A partition is written every ``partition_rows`` results (default: about 1/16 of the designs to run,
        1 to 1000) or ``flush_seconds`` after the last one.
    on_design
        Called with each result row (a dict) after it is recorded.

    Returns
    -------
    StudyResult
        Every design's row (earlier runs' included), the top designs and the run's facts.

    Raises
    ------
    OutputError
        The folder is in use, holds another study's results (without ``force``) or a user's file.
    ConfigurationError
        The scheduler cannot be reached or has no worker.
    KeyboardInterrupt
        After the rows received so far are written (the manifest says ``complete: false``).
    """
    from tqdm import tqdm

    from ..io.outputs import OutputDir
    from ..io.studies import (
        PartitionWriter,
        previous_partitions,
        read_partition,
        study_info,
        study_summary,
        write_study_json,
        write_top_designs,
    )

    if workers is not None and workers < 0:
        raise ConfigurationError(f"workers must be >= 0 (0: in this process), got {workers}")
    if scheduler is not None and workers is not None:
        raise ConfigurationError("give a scheduler address or a number of local workers, not both")
    t0 = time.perf_counter()
    root = Path(out_dir)
    with OutputDir(root, inputs=problem.inputs, force=force) as out:
        earlier, next_part = previous_partitions(out, problem, force=force)
        done = set() if earlier is None else {int(x) for x in earlier.column("design").to_pylist()}
        write_study_json(out, "study.json", study_info(problem))
        todo = [d for d in problem.designs if d.index not in done]
        rows = partition_rows or min(1000, max(1, math.ceil(len(todo) / 16)))
        writer = PartitionWriter(out, problem, start=next_part, rows=rows, seconds=flush_seconds)
        common = problem.task_data(root)
        runner: _InProcess | _Dask
        if not todo or (scheduler is None and workers == 0):
            runner = _InProcess()
        else:
            runner = _Dask(scheduler, workers)
        n_workers, address = 1, runner.address
        bar = None
        try:
            with runner:
                n_workers, address = runner.n_workers, runner.address
                if progress:
                    print(
                        f"study {problem.name!r}: {len(problem.designs)} designs, {len(done)} done earlier, "
                        f"{len(todo)} to run {runner.describe()}",
                        file=sys.stderr,
                        flush=True,
                    )
                bar = tqdm(
                    total=len(problem.designs),
                    initial=len(done),
                    desc=f"study {problem.name}",
                    unit="design",
                    file=sys.stderr,
                    disable=not progress,
                    dynamic_ncols=True,
                )
                for row in runner.run(common, todo):
                    writer.add(row)
                    bar.update(1)
                    if on_design is not None:
                        on_design(row)
        except BaseException:
            with contextlib.suppress(Exception):  # keep the complete rows; a second Ctrl-C still stops us
                writer.flush()
            raise
        finally:
            if bar is not None:
                bar.close()
        writer.flush()
        import pyarrow as pa

        parts = [out.path(n) for n in out.written if n.startswith("designs/part-")]
        tables = [read_partition(p, problem.fingerprint) for p in parts]
        table = pa.concat_tables(tables).sort_by("design") if tables else _empty(problem)
        files = write_top_designs(out, problem, table)
        seconds = time.perf_counter() - t0
        summary = study_summary(
            problem,
            table,
            ran=len(todo),
            resumed=len(done),
            seconds=seconds,
            scheduler=address,
            workers=n_workers,
        )
        files.append(write_study_json(out, "summary.json", summary))
    return StudyResult(
        problem=problem,
        table=table,
        out_dir=root,
        ran=len(todo),
        resumed=len(done),
        seconds=seconds,
        scheduler=address,
        workers=n_workers,
        files=tuple(files),
        summary=summary,
    )


def _shown(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _empty(problem: StudyProblem) -> Any:
    from ..io.studies import rows_table

    return rows_table(problem, [])
