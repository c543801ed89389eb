"""Running a study: each design's sweep as a task on an executor, its rows written as they arrive.

A task is :func:`evaluate_design` with plain data (the base sweep's data, paths, the design's values): it
builds its own hand where it runs (``load_hand`` caches per process) and returns a plain dict, so no Pinocchio
object crosses the wire. :func:`run_study_on` runs every design not done yet on an executor
(:class:`~dexmanip.run.executor.InProcess`, or a Dask cluster: :func:`dexmanip.distributed.run_study` picks
it), writes the rows as Parquet partitions as they arrive (:mod:`dexmanip.io.designs`), adopts an earlier
run's partitions of the same study (:func:`previous_partitions`), and writes the top designs' grasp files and
``summary.json`` (:func:`study_summary`). A failing design gets a row; Ctrl-C leaves a consistent table (see
:mod:`dexmanip.studies.study`).
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DataFileError, DexmanipError
from ..formatting import one_line
from ..io.designs import (
    CONTACT_SUFFIXES,
    PART_NAME,
    PartitionWriter,
    first_row_per_design,
    read_partition,
    rows_table,
    study_info,
    table_bytes,
    write_study_json,
    write_top_designs,
)
from ..io.files import dump_grasp_text
from ..io.outputs import OutputDir, safe_name
from ..io.studies import design_sweep
from ..run.executor import Executor, InProcess, worker_address
from ..vocabulary import Status
from .study import SINGULAR_RTOL, Design, StudyProblem, StudyResult, ranked_rows
from .sweep import solve_sweep

if TYPE_CHECKING:
    import pyarrow as pa


# ---------------------------------------------------------------------- a study's task: one design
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
    row = _blank_row(common, index, values, worker=worker_address())
    stage = "building"
    try:
        problem = design_sweep(common, values)
        stage = "solving"
        result = solve_sweep(problem, progress=False)
    except DexmanipError as exc:
        return _finish(row, Status.INVALID, one_line(str(exc)), t0)
    except Exception as exc:
        return _finish(row, Status.FAILED, one_line(f"while {stage}: {type(exc).__name__}: {exc}"), t0)
    summary = result.summary
    row["candidates"], row["ok_candidates"] = int(summary.evaluated), int(summary.ok)
    if summary.best_index is None or summary.best_score is None:
        status = Status.UNREACHABLE if summary.unreachable else Status.COLLIDING
        return _finish(row, status, one_line(result.why_none_ok()), t0)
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
        return _finish(row, Status.FAILED, one_line(f"while reporting: {type(exc).__name__}: {exc}"), t0)
    return _finish(row, Status.OK, "", t0)


def _grasp_text(common: Mapping[str, Any], index: int, values: Mapping[str, Any], result: Any, best: int) -> str:
    """The best candidate's grasp file (explicit joints), with a header saying which design it is."""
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


def _blank_row(common: Mapping[str, Any], index: int, values: Mapping[str, Any], *, worker: str) -> dict[str, Any]:
    """A design's row before anything is known: status ``failed``, no objective, no best candidate."""
    row: dict[str, Any] = {
        "design": index,
        "variables": dict(values),
        "objective": math.nan,
        "status": str(Status.FAILED),
        "reason": "",
        "worker": worker,
        "candidates": 0,
        "ok_candidates": 0,
        "best_candidate": -1,
        "best_grasp": None,
    }
    for c in common["contacts"]:
        for s in CONTACT_SUFFIXES:
            row[f"{c}_{s}"] = math.nan
    return row


def _failed_row(common: Mapping[str, Any], design: Design, exc: BaseException) -> dict[str, Any]:
    """The row of a design whose task did not return (its worker died, the scheduler lost it)."""
    row = _blank_row(common, design.index, design.variables, worker="")
    row["status"] = str(Status.LOST)  # not the design's failure: a resume runs it again
    row["reason"] = one_line(f"the task did not return: {type(exc).__name__}: {exc}")
    row["seconds"] = row["cpu_seconds"] = math.nan
    return row


# ---------------------------------------------------------------------- earlier runs and the summary
def previous_partitions(out: OutputDir, problem: StudyProblem, *, force: bool) -> tuple[pa.Table | None, int]:
    """The designs an earlier run into this claimed folder completed, adopted by this run.

    Partitions the previous run's manifest lists (written or inherited by it) and that are still dexmanip's
    (:meth:`~dexmanip.io.outputs.OutputDir.owns`: unchanged since written, inside the folder; never a name
    listed without a digest) are read and written again under the same names, so that this run owns them and
    they survive its clean finish; an unreadable one is removed (its designs run again). With ``force`` the
    listed ones are all removed (the study starts over), never through a symlink out of the folder. Returns the
    earlier rows (or None) and the next partition number.

    Raises
    ------
    OutputError
        The folder holds partitions of another study (the study file, its sweep, grasp or hand changed), and
        ``force`` is not given.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    from ..errors import OutputError

    prev = out.previous
    listed = () if prev is None else (*prev.files, *prev.stale)  # stale: an earlier run's, not yet adopted again
    names = sorted({n for n in listed if PART_NAME.match(n)})
    if force:
        for n in names:
            out.remove(n)  # a regular file inside the folder; never through a symlink out of it
        return None, 0
    tables, numbers = [], []
    for n in names:
        if not out.owns(n):
            continue  # changed since, listed without a digest, or outside the folder: the user's, never read

        try:
            table = read_partition(out.root / n, problem.fingerprint)
        except DataFileError as exc:
            if "another study" in exc.reason:
                raise OutputError(
                    out.root,
                    f"it holds results of another study ({n}: {exc.reason}; the study file, its sweep, grasp or "
                    "hand changed); pass --force (force=True) to discard them, or choose another folder",
                ) from None
            out.remove(n)  # unreadable though unchanged since written: its designs run again
            continue
        kept = table.filter(pc.not_equal(table.column("status"), str(Status.LOST)))
        if kept.num_rows == 0:
            out.remove(n)  # only lost designs: they all run again
            continue
        # adopted as it is, or without its lost rows (their designs run again in this run)
        out.write(n, (out.root / n).read_bytes() if kept.num_rows == table.num_rows else table_bytes(kept))
        tables.append(kept)
        m = PART_NAME.match(n)
        if m is not None:
            numbers.append(int(m.group(1)))
    if not tables:
        return None, 0
    return first_row_per_design(pa.concat_tables(tables).sort_by("design")), max(numbers) + 1


def study_summary(problem: StudyProblem, table: pa.Table, **run: Any) -> dict[str, Any]:
    """``summary.json``: counts by status, the run's facts (``run``) and the ranked top designs."""
    from ..formatting import json_number

    status = table.column("status").to_pylist()
    counts = {str(s): status.count(str(s)) for s in Status if status.count(str(s))}
    top = []
    for rank, i in enumerate(ranked_rows(table)[: max(problem.top_k, 1)], start=1):
        row = {name: table.column(name)[i].as_py() for name in ("design", "objective", "best_candidate")}
        top.append(
            {
                "rank": rank,
                "design": row["design"],
                "variables": {v.name: table.column(v.name)[i].as_py() for v in problem.variables},
                "objective": json_number(row["objective"]),
                "best_candidate": row["best_candidate"],
                "grasp_file": f"{safe_name(problem.name)}_top{rank:02d}.yaml" if rank <= problem.top_k else None,
            }
        )
    return {
        "name": problem.name,
        "source": problem.source,
        "fingerprint": problem.fingerprint,
        "objective": problem.objective,
        "metric": str(problem.metric),
        "units": problem.metric.units,
        "task_directions": problem.task_directions,
        "designs": len(problem.designs),
        "evaluated": table.num_rows,
        "complete": table.num_rows == len(problem.designs) and str(Status.LOST) not in status,
        "by_status": counts,
        **run,
        "best": top[0] if top else None,
        "top": top[: problem.top_k],
    }


# ---------------------------------------------------------------------- running a study
def run_study_on(
    problem: StudyProblem,
    out_dir: str | Path,
    executor: Executor,
    *,
    progress: bool | None = True,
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
    executor
        Where the designs run, not entered yet (entered here only when some design is left to run):
        :class:`~dexmanip.run.executor.InProcess`, or a :class:`~dexmanip.distributed.DaskCluster`.
    progress
        A tqdm bar with ETA and the cluster's address (and dashboard, when there is one) on stderr: True,
        False, or None for only when stderr is a terminal.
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

    if progress is None:
        progress = sys.stderr.isatty()
    t0 = time.perf_counter()
    root = Path(out_dir)
    with OutputDir(root, inputs=problem.inputs, force=force, run=f"study {problem.name}") as out:
        earlier, next_part = previous_partitions(out, problem, force=force)
        done = set() if earlier is None else {int(x) for x in earlier.column("design").to_pylist()}
        write_study_json(out, "study.json", study_info(problem))
        todo = [d for d in problem.designs if d.index not in done]
        rows = partition_rows or min(1000, max(1, math.ceil(len(todo) / 16)))
        writer = PartitionWriter(out, problem, start=next_part, rows=rows, seconds=flush_seconds)
        common = problem.task_data(root)
        runner: Executor = executor if todo else InProcess()  # nothing to run: no cluster to start
        n_workers, address = 1, runner.address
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
                with bar:
                    tasks = [d.task() for d in todo]
                    for i, result in runner.map_unordered(evaluate_design, dict(common), tasks, name="design"):
                        row = _failed_row(common, todo[i], result) if isinstance(result, BaseException) else result
                        writer.add(row)
                        bar.update(1)
                        if on_design is not None:
                            on_design(row)
        except BaseException:
            with contextlib.suppress(Exception):  # keep the complete rows; a second Ctrl-C still stops us
                writer.flush()
            raise
        writer.flush()
        import pyarrow as pa

        parts = [out.path(n) for n in out.written if n.startswith("designs/part-")]
        tables = [read_partition(p, problem.fingerprint) for p in parts]
        table = pa.concat_tables(tables).sort_by("design") if tables else rows_table(problem, [])
        files = write_top_designs(out, problem, table)
        facts: dict[str, Any] = {"ran": len(todo), "resumed": len(done), "seconds": time.perf_counter() - t0}
        facts |= {"scheduler": address, "workers": n_workers}
        summary = study_summary(problem, table, **facts)
        files.append(write_study_json(out, "summary.json", summary))
    return StudyResult(problem=problem, table=table, out_dir=root, files=tuple(files), summary=summary, **facts)
