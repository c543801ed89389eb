"""Result tables and files of a sweep: Parquet (default) or CSV candidate tables, top-k grasp files.

Candidate tables are built column by column from the sweep's arrays (no per-row Python) and written in
row groups of ``CHUNK_ROWS`` with pyarrow. Every file goes through an :class:`~dexmanip.io.outputs.OutputDir`:
written atomically, recorded in the folder's manifest, never over an input or a user's file, and a rerun
replaces exactly its own files. A table interrupted half-way is never left under its final name.

Columns (units in the names): ``candidate``, ``rank`` (0: not ranked), ``status``, ``score``,
``M_task_<j>``, ``max``, ``max_axis_{x,y,z}``, ``min``, ``isotropy``, ``reachable_dim``,
``ik_residual_max_m``, ``penetration_max_m``, per contact ``<c>_azimuth_deg``, ``<c>_elevation_deg``,
``<c>_{x,y,z}_m`` (object frame), per joint ``q_<joint>`` [rad], per contact group ``reason_<i>``, and
``reason_fingers`` (fingers of different groups overlapping).
The metric values are in the metric's units (``metric`` and ``units`` in the file's metadata).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import QUALITY_CONE_EDGES, QUALITY_FRICTION
from ..formatting import json_number
from ..studies.sweep import STATUS_CODES, SweepResult
from .files import dump_grasp_text
from .outputs import OutputDir, safe_name

CHUNK_ROWS = 131072
#: Candidate table formats, the default first.
TABLE_FORMATS = ("parquet", "csv")


def table_name(fmt: str) -> str:
    """The candidate table's file name in the format ``fmt`` (one of :data:`TABLE_FORMATS`)."""
    return "candidates.csv" if fmt == "csv" else "candidates.parquet"


def sweep_columns(result: SweepResult, rows: slice | None = None) -> dict[str, Any]:
    """The candidate table's columns (numpy arrays, or pyarrow dictionary arrays for reasons)."""
    import pyarrow as pa

    p = result.problem
    sl = slice(0, len(result)) if rows is None else rows
    idx = np.arange(len(result))[sl]
    statuses = pa.array([str(s) for s in STATUS_CODES])
    cols: dict[str, Any] = {
        "candidate": idx,
        "rank": result.rank[sl],
        "status": pa.DictionaryArray.from_arrays(pa.array(result.status_code[sl].astype(np.int8)), statuses),
        "score": result.score[sl],
    }
    for j in range(result.task_values.shape[1]):
        cols[f"M_task_{j + 1}"] = result.task_values[sl, j]
    cols["max"] = result.maximum[sl]
    for a, name in enumerate("xyz"):
        cols[f"max_axis_{name}"] = result.max_axis[sl, a]
    cols["min"] = result.minimum[sl]
    cols["isotropy"] = result.isotropy[sl]
    cols["reachable_dim"] = result.reachable_dim[sl]
    cols["ik_residual_max_m"] = result.ik_residual[sl]
    cols["penetration_max_m"] = result.penetration[sl]
    for c, contact in enumerate(p.contacts):
        pick = result.point_indices[sl, c]
        ang = p.angles_deg[c][pick]
        pts = p.candidates[c][pick]
        cols[f"{contact.name}_azimuth_deg"] = ang[:, 0]
        cols[f"{contact.name}_elevation_deg"] = ang[:, 1]
        for a, name in enumerate("xyz"):
            cols[f"{contact.name}_{name}_m"] = pts[:, a]
    q = result.joint_configurations(idx)
    hand = p.hand
    for jname in hand.joint_names:
        cols[f"q_{jname}"] = q[:, hand.joint_q_index(jname)]
    for g, table in enumerate(result.groups):
        reasons = pa.array(table.reason, type=pa.string())
        cols[f"reason_{g + 1}"] = pa.DictionaryArray.from_arrays(pa.array(result.group_index[sl, g]), reasons)
    overlap_text = ["", *result.overlaps.values()]
    overlap_code = np.zeros(len(idx), dtype=np.int32)
    for k, cand in enumerate(result.overlaps, start=1):
        if sl.start <= cand < sl.stop:
            overlap_code[cand - sl.start] = k
    cols["reason_fingers"] = pa.DictionaryArray.from_arrays(pa.array(overlap_code), pa.array(overlap_text))
    return cols


def _record_batch(result: SweepResult, rows: slice) -> Any:
    import pyarrow as pa

    cols = sweep_columns(result, rows)
    return pa.RecordBatch.from_pydict({k: v if isinstance(v, pa.Array) else pa.array(v) for k, v in cols.items()})


def write_sweep_table(result: SweepResult, out: OutputDir, *, fmt: str = "parquet") -> Path:
    """Write every candidate into ``candidates.parquet`` (or ``candidates.csv``) in the claimed folder."""
    import pyarrow as pa

    name = table_name(fmt)
    n = len(result)
    chunks = [slice(i, min(i + CHUNK_ROWS, n)) for i in range(0, max(n, 1), CHUNK_ROWS)]
    first = _record_batch(result, chunks[0])
    meta = {
        b"dexmanip.metric": str(result.problem.metric).encode(),
        b"dexmanip.units": result.problem.metric.units.encode(),
        b"dexmanip.sweep": result.problem.name.encode(),
    }
    schema = first.schema.with_metadata(meta)
    with out.writer(name) as fh:
        if fmt == "csv":
            import pyarrow.csv as pcsv

            with pcsv.CSVWriter(fh, first.schema) as w:
                w.write_batch(first)
                for sl in chunks[1:]:
                    w.write_batch(_record_batch(result, sl))
        else:
            import pyarrow.parquet as pq

            dictionary = [f.name for f in schema if pa.types.is_dictionary(f.type)]  # floats: plain encoding
            with pq.ParquetWriter(
                fh, schema, compression="zstd", use_dictionary=dictionary, write_statistics=False
            ) as w:
                w.write_batch(pa.RecordBatch.from_arrays(first.columns, schema=schema))
                for sl in chunks[1:]:
                    batch = _record_batch(result, sl)
                    w.write_batch(pa.RecordBatch.from_arrays(batch.columns, schema=schema))
    return out.path(name)


def write_top_k(result: SweepResult, out: OutputDir, k: int | None = None) -> list[Path]:
    """Write the k best candidates as grasp files ``<name>_top01.yaml`` ... (explicit joints)."""
    p = result.problem
    paths = []
    kept = int(np.sum(result.rank > 0))
    for i in result.top(k):
        r = int(result.rank[i])
        name = f"{safe_name(p.name)}_top{r:02d}"
        dirs = "" if p.task_directions is None else f" along {np.round(p.task_directions, 6).tolist()}"
        header = (
            f"dexmanip sweep {p.name!r}: rank {r} of {kept} candidates kept (candidate {int(i)}).\n"
            f"score ({p.metric} metric{dirs}) = {float(result.score[i]):.10e} {p.metric.units}; "
            f"max = {float(result.maximum[i]):.10e}; IK residual {float(result.ik_residual[i]):.1e} m.\n"
            "Joints are explicit: `dexmanip analyze` reproduces the sweep's numbers."
        )
        text = dump_grasp_text(result.grasp(int(i), name=name), out_dir=out.root, header=header)
        paths.append(out.write(f"{name}.yaml", text))
    return paths


def sweep_summary(result: SweepResult) -> dict[str, Any]:
    """The sweep's summary as JSON-able data (counts, timing, best candidates)."""
    s = result.summary
    p = result.problem
    return {
        "name": p.name,
        "metric": str(p.metric),
        "units": p.metric.units,
        "task_directions": None if p.task_directions is None else p.task_directions.tolist(),
        "evaluated": s.evaluated,
        "ok": s.ok,
        "unreachable": s.unreachable,
        "colliding": s.colliding,
        "best_score": json_number(s.best_score),
        "best_candidate": s.best_index,
        "ik_solves": s.ik_solves,
        "seconds_ik": s.seconds_ik,
        "seconds_metrics": s.seconds_metrics,
        "exact_path": s.exact_path,
        "quality": f"force closure and epsilon of the top candidates: friction {QUALITY_FRICTION}, "
        f"{QUALITY_CONE_EDGES}-edge pyramids, torques / the object's characteristic length",
        "top": [
            {
                "rank": int(result.rank[i]),
                "candidate": int(i),
                "score": json_number(result.score[i]),
                **_quality(result, int(i)),
            }
            for i in result.top()
        ],
    }


def _quality(result: SweepResult, i: int) -> dict[str, Any]:
    """Force closure and epsilon of candidate i (:mod:`dexmanip.quality`)."""
    from ..quality import grasp_quality

    p = result.problem
    pts = p.obj.to_world(result.points_object(i))
    q = grasp_quality(
        pts,
        p.obj.normals(pts),
        p.base.p_world_reference(),
        friction=QUALITY_FRICTION,
        cone_edges=QUALITY_CONE_EDGES,
        torque_length=p.obj.characteristic_length,
    )
    return {"force_closure": q.force_closure, "epsilon": json_number(q.epsilon)}


def write_sweep(
    result: SweepResult,
    out_dir: str | Path,
    *,
    fmt: str = "parquet",
    top_k: int | None = None,
    inputs: tuple[str | Path, ...] = (),
    force: bool = False,
) -> list[Path]:
    """Write a sweep's table, top-k grasp files and ``summary.json`` into ``out_dir`` (claimed for the run).

    The folder is refused if it holds another run's results (a study, another sweep) unless ``force``; every
    output name is checked before the first is written.
    """
    p = result.problem
    with OutputDir(out_dir, inputs=inputs, force=force, run=f"sweep {p.name}") as out:
        table = table_name(fmt)
        tops = [f"{safe_name(p.name)}_top{int(result.rank[i]):02d}.yaml" for i in result.top(top_k)]
        out.check_writable([table, *tops, "summary.json"])
        paths = [write_sweep_table(result, out, fmt=fmt)]
        paths += write_top_k(result, out, top_k)
        paths.append(out.write("summary.json", json.dumps(sweep_summary(result), indent=2)))
    return paths
