"""Studies in this process: rows equal independent sweeps, failures are rows, runs resume, plots mark the best."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

import dexmanip
from dexmanip.distributed import run_study
from dexmanip.errors import OutputError, VisualizationError
from dexmanip.io.outputs import read_manifest
from dexmanip.io.studies import load_study, read_designs
from dexmanip.io.sweeps import load_sweep
from dexmanip.run.executor import InProcess
from dexmanip.studies.sweep import solve_sweep
from dexmanip.viz.study_plot import MARKER_COLOR, plot_study

MODELS = Path(__file__).resolve().parent.parent / "models"
S1 = MODELS / "grasps" / "paper_s1.yaml"
REGIONS = {
    "c1": {"azimuth_deg": [170.0, 190.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
    "c2": {"azimuth_deg": [290.0, 310.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
}
VOLATILE = ("seconds", "cpu_seconds", "worker")  # the only columns that differ between identical runs


def write_study(tmp_path, stem="study", variables=None, **fields):
    data = {
        "name": stem,
        "base": {"sweep": {"base": str(S1), "task_direction": [1.0, 0.0, 0.0], "ik_restarts": 0, "regions": REGIONS}},
        "top_k": 2,
        "variables": variables
        or {
            "l2": {"values": [0.025, 0.030], "units": "m"},
            "l3": {"grid": {"start": 0.02, "stop": 0.03, "num": 3}, "units": "m"},
        },
    }
    data.update(fields)
    path = tmp_path / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def assert_same_table(a, b):
    assert a.column_names == b.column_names
    for name in a.column_names:
        if name in VOLATILE:
            continue
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if a.schema.field(name).type == "double":
            np.testing.assert_array_equal(np.array(x, float), np.array(y, float), err_msg=name)
        else:
            assert x == y, name


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean in-process run of the 6-design study, the reference for the others."""
    tmp = tmp_path_factory.mktemp("clean")
    problem = load_study(write_study(tmp))
    return problem, run_study(problem, tmp / "out", workers=0, progress=False)


# ---------------------------------------------------------------------- rows equal independent sweeps
def test_every_row_equals_the_sweep_of_a_grasp_file_with_the_designs_values(clean, tmp_path):
    problem, result = clean
    assert result.is_complete() and result.ran == 6 and result.resumed == 0
    assert list(result.design) == list(range(6))
    grasp = yaml.safe_load(S1.read_text())
    for d in problem.designs:
        g = dict(grasp, hand_args={k: v for k, v in d.variables.items()}, ik_start=grasp["joints"])
        del g["joints"]
        gpath = tmp_path / f"g{d.index}.yaml"
        gpath.write_text(yaml.safe_dump(g))
        spath = tmp_path / f"s{d.index}.yaml"
        spath.write_text(
            yaml.safe_dump({"base": str(gpath), "task_direction": [1, 0, 0], "ik_restarts": 0, "regions": REGIONS})
        )
        direct = solve_sweep(load_sweep(spath))
        i = int(np.flatnonzero(result.design == d.index)[0])
        assert result.status[i] == "ok"
        assert result.objective[i] == direct.summary.best_score  # exactly: the same computation
        assert result.table.column("best_candidate")[i].as_py() == direct.summary.best_index
        assert result.table.column("ok_candidates")[i].as_py() == direct.summary.ok
        pts = direct.points_object(direct.summary.best_index)
        for k, c in enumerate(("c1", "c2", "c3")):
            got = [result.table.column(f"{c}_{a}_m")[i].as_py() for a in "xyz"]
            np.testing.assert_array_equal(got, pts[k])


def test_top_grasp_files_reproduce_their_objective_and_the_summary_ranks_them(clean):
    _, result = clean
    summary = json.loads((result.out_dir / "summary.json").read_text())
    assert summary["complete"] and summary["by_status"] == {"ok": 6}
    objs = [t["objective"] for t in summary["top"]]
    assert objs == sorted(objs, reverse=True) and len(objs) == 2
    assert objs[0] == pytest.approx(float(np.nanmax(result.objective)), rel=0, abs=0)
    assert [t["design"] for t in summary["top"]] == list(result.top())
    for t in summary["top"]:
        grasp = dexmanip.load_grasp(result.out_dir / t["grasp_file"])
        analysis = dexmanip.analyze(grasp)
        m = analysis.metric("velocity", np.array([[1.0, 0.0, 0.0]]))[0]
        assert m == pytest.approx(t["objective"], rel=1e-9)
        assert dict(grasp.hand.origin.xacro_args) == {k: str(v) for k, v in t["variables"].items()}
    best = result.best()
    assert best is not None and best["design"] == summary["best"]["design"]


def test_a_failing_design_gets_its_row_and_the_others_complete(tmp_path):
    variables = {
        "l2": {"values": [0.030, "oops"]},
        "z": {"values": [0.05232050807568877, 0.5], "targets": ["object.z"], "units": "m"},
    }
    problem = load_study(write_study(tmp_path, variables=variables))
    result = run_study(problem, tmp_path / "out", workers=0, progress=False)
    rows = {r["design"]: r for r in result.table.to_pylist()}
    assert [rows[i]["status"] for i in range(4)] == ["ok", "unreachable", "invalid", "invalid"]
    assert np.isfinite(rows[0]["objective"]) and np.isnan(rows[1]["objective"]) and np.isnan(rows[2]["objective"])
    assert "unreachable" in rows[1]["reason"] and "tolerance" in rows[1]["reason"]
    assert "xacro" in rows[2]["reason"] and "'hand'" in rows[2]["reason"]
    assert rows[0]["reason"] == ""
    assert result.summary["by_status"] == {"ok": 1, "unreachable": 1, "invalid": 2}
    assert [p.name for p in result.files] == ["study_top01.yaml", "summary.json"]
    assert read_manifest(tmp_path / "out").complete


# ---------------------------------------------------------------------- interrupted runs resume
def test_an_interrupted_run_resumes_with_only_the_missing_designs(clean, tmp_path):
    problem, reference = clean
    out = tmp_path / "out"
    seen: list[int] = []

    def stop_after_three(row):
        seen.append(row["design"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(problem, out, workers=0, progress=False, partition_rows=2, on_design=stop_after_three)
    manifest = read_manifest(out)
    assert manifest is not None and not manifest.complete
    parts = sorted((out / "designs").glob("*"))
    assert [p.name for p in parts] == ["part-00000.parquet", "part-00001.parquet"]  # 2 rows, then the 3rd on Ctrl-C
    assert sum(pq.read_table(p).num_rows for p in parts) == 3
    assert not list(out.rglob("*tmp*")) and not (out / "summary.json").exists()

    ran: list[int] = []
    result = run_study(problem, out, workers=0, progress=False, on_design=lambda r: ran.append(r["design"]))
    assert sorted(ran) == [3, 4, 5] and result.ran == 3 and result.resumed == 3
    assert result.is_complete() and read_manifest(out).complete
    assert_same_table(result.table, reference.table)
    assert_same_table(read_designs(out), reference.table)

    again = run_study(problem, out, workers=0, progress=False, on_design=lambda r: ran.append(r["design"]))
    assert again.ran == 0 and again.resumed == 6 and len(ran) == 3
    assert_same_table(again.table, reference.table)
    assert (
        json.loads((out / "summary.json").read_text())["top"]
        == json.loads((reference.out_dir / "summary.json").read_text())["top"]
    )


def test_a_run_interrupted_twice_still_ends_with_the_clean_table(clean, tmp_path):
    problem, reference = clean
    out = tmp_path / "out"

    def stopper(n):
        seen: list[int] = []

        def stop(row):
            seen.append(row["design"])
            if len(seen) == n:
                raise KeyboardInterrupt

        return stop

    with pytest.raises(KeyboardInterrupt):
        run_study(problem, out, workers=0, progress=False, partition_rows=5, on_design=stopper(2))
    with pytest.raises(KeyboardInterrupt):  # the resumed run adopts the first run's partition, then stops again
        run_study(problem, out, workers=0, progress=False, partition_rows=5, on_design=stopper(2))
    assert read_designs(out).column("design").to_pylist() == [0, 1, 2, 3]
    result = run_study(problem, out, workers=0, progress=False)
    assert result.ran == 2 and result.resumed == 4
    assert_same_table(read_designs(out), reference.table)
    assert len(list((out / "designs").glob("*.parquet"))) == 4  # 2 + 2 rows on Ctrl-C, then one per row


def test_another_study_in_the_folder_is_refused_unless_forced(clean, tmp_path):
    problem, _ = clean
    out = tmp_path / "out"
    run_study(problem, out, workers=0, progress=False)
    other = load_study(write_study(tmp_path, "study", variables={"l2": {"values": [0.027]}}))
    with pytest.raises(OutputError) as info:
        run_study(other, out, workers=0, progress=False)
    assert "another study" in str(info.value) and "--force" in str(info.value)
    result = run_study(other, out, workers=0, progress=False, force=True)
    assert result.ran == 1 and len(result) == 1
    assert read_designs(out).num_rows == 1  # the old partitions are gone
    forced = run_study(other, out, workers=0, progress=False, force=True)
    assert forced.ran == 1 and forced.resumed == 0


# ---------------------------------------------------------------------- plots
def test_the_heat_map_marks_the_best_design(clean, tmp_path):
    from PIL import Image

    problem, result = clean
    info = plot_study(result.out_dir, tmp_path / "study.png", x="l2", y="l3")
    assert info.kind == "heatmap" and info.points == 6 and info.failed_points == 0
    best = int(result.design[np.nanargmax(result.objective)])
    assert info.best_design == best
    d = problem.designs[best].variables
    assert info.best_xy == (d["l2"], d["l3"])
    img = np.asarray(Image.open(info.path).convert("RGB"), dtype=int)
    x, y = (round(v) for v in info.best_px)
    red = np.array([int(MARKER_COLOR[i : i + 2], 16) for i in (1, 3, 5)])
    assert np.abs(img[y, x] - red).max() < 40  # the star's centre is the marker colour
    assert "l2 [m]" == info.axes.get_xlabel() and "l3 [m]" == info.axes.get_ylabel()
    assert info.scale_exponent == int(np.floor(np.log10(np.nanmax(result.objective))))
    assert info.figure.axes[1].get_ylabel().endswith(" m²]")  # the colour bar: scaled metric units
    with pytest.raises(VisualizationError, match="no variable 'l9'"):
        plot_study(result.out_dir, tmp_path / "x.png", x="l9")
    with pytest.raises(OutputError):
        plot_study(result.out_dir, tmp_path / "study.png")  # exists: needs force
    swapped = plot_study(result.out_dir, tmp_path / "swapped.png", x="l3", y="l2")
    assert swapped.best_xy == (d["l3"], d["l2"])


@pytest.mark.parametrize("force", [False, True])
def test_a_null_manifest_record_and_a_symlinked_designs_folder_delete_nothing(clean, tmp_path, force):
    from dexmanip.io.outputs import MANIFEST_NAME

    problem, _ = clean
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "part-00000.parquet").write_bytes(b"the user's file, not a partition")
    out = tmp_path / "out"
    out.mkdir()
    (out / "designs").symlink_to(outside, target_is_directory=True)
    manifest = {
        "format": "dexmanip-output-manifest",
        "version": 1,
        "complete": False,
        "run": f"study {problem.name}",
        "files": {"designs/part-00000.parquet": None},  # what a run killed with SIGKILL left
        "stale": {},
    }
    (out / MANIFEST_NAME).write_text(json.dumps(manifest))
    with pytest.raises(OutputError, match=r"designs/part-00000\.parquet: the path leads out of the output folder"):
        run_study(problem, out, workers=0, progress=False, force=force)
    assert (outside / "part-00000.parquet").read_bytes() == b"the user's file, not a partition"
    assert sorted(os.listdir(outside)) == ["part-00000.parquet"]


class _LosingWorkers(InProcess):
    """An executor whose workers die on some tasks: the exception stands in for their result (as on Dask)."""

    def __init__(self, lose: set[int]) -> None:
        self.lose = lose

    def map_unordered(self, fn, shared, tasks, *, name=""):
        for i, task in enumerate(tasks):
            yield i, (RuntimeError("KilledWorker: the worker died") if i in self.lose else fn(shared, task))


def test_designs_whose_worker_died_are_lost_and_a_resume_runs_them(clean, tmp_path):
    """A dead worker's designs were rows 'failed', the study 'complete: true', and a resume reran nothing. They
    are 'lost': the study is not complete, and the next run runs exactly them, ending with the clean table."""
    from dexmanip.studies.study_run import run_study_on

    problem, reference = clean
    out = tmp_path / "out"
    first = run_study_on(problem, out, _LosingWorkers({1, 4}), progress=False)
    lost = [d for d, s in zip(first.design.tolist(), first.status.tolist(), strict=True) if s == "lost"]
    assert lost == [1, 4] and not first.is_complete()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["by_status"]["lost"] == 2
    ran: list[int] = []
    result = run_study(problem, out, workers=0, progress=False, on_design=lambda r: ran.append(r["design"]))
    assert sorted(ran) == [1, 4] and result.is_complete()
    assert json.loads((out / "summary.json").read_text())["complete"] is True
    assert_same_table(result.table, reference.table)
    assert_same_table(read_designs(out), reference.table)
