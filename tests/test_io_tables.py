"""Sweep tables and files (dexmanip.io.tables): Parquet and CSV round trips, top-k grasp files, atomic writes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import allegro_sweep, assert_row_matches, box_sphere_depths, small_sweep

import dexmanip
from dexmanip import OutputError, analyze, load_grasp
from dexmanip.io import tables
from dexmanip.io.outputs import MANIFEST_NAME, is_complete
from dexmanip.io.sweeps import load_sweep
from dexmanip.io.tables import sweep_columns, write_sweep
from dexmanip.studies.sweep import solve_sweep


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return solve_sweep(load_sweep(small_sweep(tmp_path_factory.mktemp("sweep"))))


def expected_columns(result) -> dict[str, np.ndarray]:
    """The table's numeric columns, built here from the result's own arrays."""
    p = result.problem
    cols = {
        "candidate": np.arange(len(result)),
        "rank": result.rank,
        "score": result.score,
        "M_task_1": result.task_values[:, 0],
        "M_task_2": result.task_values[:, 1],
        "max": result.maximum,
        "max_axis_z": result.max_axis[:, 2],
        "min": result.minimum,
        "isotropy": result.isotropy,
        "reachable_dim": result.reachable_dim,
        "ik_residual_max_m": result.ik_residual,
        "penetration_max_m": result.penetration,
    }
    for c, contact in enumerate(p.contacts):
        pts = np.stack([result.points_object(i)[c] for i in range(len(result))])
        for a, name in enumerate("xyz"):
            cols[f"{contact.name}_{name}_m"] = pts[:, a]
        cols[f"{contact.name}_azimuth_deg"] = p.angles_deg[c][result.point_indices[:, c], 0]
    for j, jname in enumerate(p.hand.joint_names):
        cols[f"q_{jname}"] = np.array([result.q(i)[p.hand.joint_q_index(jname)] for i in range(len(result))])
        assert j == p.hand.joint_q_index(jname)
    return cols


def assert_table_equals_result(get, result) -> None:
    for name, want in expected_columns(result).items():
        got = np.asarray(get(name), dtype=float)
        np.testing.assert_array_equal(got, np.asarray(want, dtype=float), err_msg=name)  # NaN == NaN here
    statuses = list(get("status"))
    assert statuses == list(result.status)
    reasons = [" ".join(r for r in row if r) for row in zip(*(get(f"reason_{g + 1}") for g in range(3)), strict=True)]
    assert all((r == "") == (s == "ok") for r, s in zip(reasons, statuses, strict=True))


def test_parquet_round_trip_has_the_same_numbers(result, tmp_path):
    paths = write_sweep(result, tmp_path / "out")
    assert paths[0] == tmp_path / "out" / "candidates.parquet"
    table = pq.read_table(paths[0])
    assert table.num_rows == len(result) == 64
    assert_table_equals_result(lambda name: table.column(name).to_pylist(), result)
    meta = table.schema.metadata
    assert meta[b"dexmanip.metric"] == b"velocity" and meta[b"dexmanip.units"] == b"m^2"
    assert meta[b"dexmanip.sweep"] == b"small"


def test_csv_round_trip_has_the_same_numbers(result, tmp_path):
    paths = write_sweep(result, tmp_path / "out", fmt="csv")
    assert paths[0].name == "candidates.csv"
    with paths[0].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(result)
    cols = {k: [r[k] for r in rows] for k in rows[0]}

    def column(name: str) -> list:
        text = name == "status" or name.startswith("reason")
        return cols[name] if text else [float(x) for x in cols[name]]

    assert_table_equals_result(column, result)
    # the CSV and the Parquet tables hold the same numbers, bit for bit
    parquet = pq.read_table(write_sweep(result, tmp_path / "pq")[0])
    for name in ("score", "max", "c2_z_m", "q_f3_joint2", "ik_residual_max_m"):
        np.testing.assert_array_equal(
            [float(x) for x in cols[name]], parquet.column(name).to_numpy(zero_copy_only=False)
        )


def test_tables_in_several_row_groups(result, tmp_path, monkeypatch):
    monkeypatch.setattr(tables, "CHUNK_ROWS", 10)
    for fmt in ("parquet", "csv"):
        path = write_sweep(result, tmp_path / fmt, fmt=fmt)[0]
        if fmt == "parquet":
            pf = pq.ParquetFile(path)
            assert pf.metadata.num_row_groups == 7  # 64 rows in groups of 10
            got = pf.read().column("score").to_numpy(zero_copy_only=False)
        else:
            with path.open() as fh:
                got = np.array([float(r["score"]) for r in csv.DictReader(fh)])
        np.testing.assert_array_equal(got, result.score)


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_an_interrupted_write_leaves_no_table(result, tmp_path, monkeypatch, fmt):
    out = tmp_path / "out"
    write_sweep(result, out, fmt=fmt)  # a first, complete run
    name = "candidates.csv" if fmt == "csv" else "candidates.parquet"
    before = (out / name).read_bytes()
    monkeypatch.setattr(tables, "CHUNK_ROWS", 16)
    real = tables.sweep_columns
    calls = {"n": 0}

    def interrupted(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 3:  # half-way through the table
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(tables, "sweep_columns", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_sweep(result, out, fmt=fmt)
    assert calls["n"] == 3
    assert (out / name).read_bytes() == before  # the previous table is untouched, no partial table replaced it
    assert not [p.name for p in out.iterdir() if p.name.endswith(".dexmanip-tmp")]
    assert not is_complete(out)  # the manifest says the interrupted run did not finish
    fresh = tmp_path / "fresh"
    calls["n"] = 0
    with pytest.raises(KeyboardInterrupt):
        write_sweep(result, fresh, fmt=fmt)
    assert not (fresh / name).exists()
    assert not [p.name for p in fresh.iterdir() if p.name.endswith(".dexmanip-tmp")]


def test_top_k_grasp_files_reproduce_their_rows(result, tmp_path):
    paths = write_sweep(result, tmp_path / "out", top_k=2)
    top = [p for p in paths if p.suffix == ".yaml"]
    assert [p.name for p in top] == ["small_top01.yaml", "small_top02.yaml"]
    for path, i in zip(top, result.top(2), strict=True):
        text = path.read_text()
        assert text.startswith("# dexmanip sweep 'small': rank")
        assert "joints:" in text and "ik_start" not in text
        analysis = analyze(load_grasp(path))
        assert all(s.ik_residual is None for s in analysis.contacts)  # joints given, no IK
        assert_row_matches(result, int(i), analysis, rel=1e-10)


def test_summary_json(result, tmp_path):
    paths = write_sweep(result, tmp_path / "out")
    assert paths[-1].name == "summary.json"
    d = json.loads(paths[-1].read_text())
    s = result.summary
    assert (d["evaluated"], d["ok"], d["unreachable"], d["colliding"]) == (64, s.ok, s.unreachable, s.colliding)
    assert d["best_candidate"] == int(result.top(1)[0]) and d["best_score"] == result.score[result.top(1)[0]]
    assert [t["candidate"] for t in d["top"]] == [int(i) for i in result.top()]
    assert d["units"] == "m^2" and d["task_directions"] == [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    assert d["ik_solves"] == 12


def test_reruns_replace_their_own_files_and_protect_others(result, tmp_path):
    out = tmp_path / "out"
    write_sweep(result, out, top_k=3)
    assert is_complete(out) and (out / MANIFEST_NAME).is_file()
    write_sweep(result, out, top_k=1, fmt="csv")  # the rerun removes the files it did not write again
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["candidates.csv", "small_top01.yaml", "summary.json"]
    user = tmp_path / "mine"
    user.mkdir()
    (user / "candidates.parquet").write_text("not dexmanip's")
    with pytest.raises(OutputError, match=r"candidates\.parquet: .*not written by dexmanip.*--force"):
        write_sweep(result, user)
    assert (user / "candidates.parquet").read_text() == "not dexmanip's"
    write_sweep(result, user, force=True)
    assert pq.read_table(user / "candidates.parquet").num_rows == 64


def test_allegro_sweep_top_k_reproduce_and_compare_in_order(tmp_path):
    # the shipped sweep's 4 mm: the distal links' collision boxes are wider than the fingertip spheres
    tol = 4.0e-3
    result = solve_sweep(load_sweep(allegro_sweep(tmp_path, penetration_tolerance=tol)))
    assert result.summary.ik_solves == 3 + 3 + 3 + 2
    assert result.summary.ok >= 3 and result.summary.colliding > 0
    # the statuses against the boxes' closed form (the fingertip spheres touch the ball tangentially: 0 deep)
    p = result.problem
    for i in range(len(result)):
        if result.status[i] == "unreachable":
            continue
        depth = max(box_sphere_depths(p.hand, result.q(i), p.obj.position, p.obj.radius).values())
        if abs(depth - tol) > 1e-8:
            assert result.status[i] == ("colliding" if depth > tol else "ok"), (i, depth)
    paths = [p for p in write_sweep(result, tmp_path / "out") if p.suffix == ".yaml"]
    assert len(paths) == 3
    for path, i in zip(paths, result.top(), strict=True):
        assert_row_matches(result, int(i), analyze(load_grasp(path)), rel=1e-10)
    # the top-k files compare like any grasp file, in the sweep's order
    cmp = dexmanip.compare(paths, task_direction=[1, 0, 0], penetration_tolerance=tol)
    assert [r.name for r in cmp.rows] == [p.stem for p in paths]
    assert [r.status for r in cmp.rows] == ["ok"] * 3
    np.testing.assert_allclose([r.task_value for r in cmp.rows], result.score[result.top()], rtol=1e-10)
    np.testing.assert_allclose([r.penetration for r in cmp.rows], result.penetration[result.top()], atol=1e-9)


def test_sweep_columns_of_a_slice(result):
    cols = sweep_columns(result, slice(10, 20))
    np.testing.assert_array_equal(cols["candidate"], np.arange(10, 20))
    np.testing.assert_array_equal(cols["score"], result.score[10:20])
    assert cols["status"].to_pylist() == list(result.status[10:20])


def test_a_rerun_with_the_same_seed_writes_the_same_csv(tmp_path):
    path = small_sweep(tmp_path)
    a = write_sweep(solve_sweep(load_sweep(path)), tmp_path / "a", fmt="csv")[0]
    b = write_sweep(solve_sweep(load_sweep(path)), tmp_path / "b", fmt="csv")[0]
    assert a.read_bytes() == b.read_bytes()
    c = write_sweep(solve_sweep(load_sweep(path, seed=12)), tmp_path / "c", fmt="csv")[0]
    assert c.read_bytes() != a.read_bytes()


# ---------------------------------------------------------------------- folders of other runs, inputs
def test_a_sweep_refuses_the_folder_of_another_run_and_writes_nothing(tmp_path):
    a = solve_sweep(load_sweep(small_sweep(tmp_path, name="first")))
    b = solve_sweep(load_sweep(small_sweep(tmp_path, name="second")))
    out = tmp_path / "out"
    write_sweep(a, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(OutputError, match=r"holds the results of another run \(sweep first"):
        write_sweep(b, out)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".dexmanip.lock"} == {
        k: v for k, v in before.items() if k != ".dexmanip.lock"
    }
    write_sweep(a, out)  # a rerun of the same sweep replaces its own files
    write_sweep(b, out, force=True)  # and --force replaces the other's
    assert (out / "second_top01.yaml").is_file() and not (out / "first_top01.yaml").exists()


def test_a_users_file_among_the_outputs_is_refused_before_anything_is_written(tmp_path):
    result = solve_sweep(load_sweep(small_sweep(tmp_path, name="small")))
    out = tmp_path / "out"
    out.mkdir()
    (out / "small_top03.yaml").write_text("mine\n")
    with pytest.raises(OutputError, match=r"small_top03\.yaml"):
        write_sweep(result, out)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["small_top03.yaml"]
    assert (out / "small_top03.yaml").read_text() == "mine\n"


def test_the_base_grasp_of_a_sweep_is_an_input_even_with_force(tmp_path):
    import shutil

    from conftest import S1_FILE

    base = tmp_path / "s1_top01.yaml"  # named like the sweep's first output
    shutil.copy(S1_FILE, base)
    text = small_sweep(tmp_path, name="s1").read_text().replace(str(S1_FILE), str(base))
    (tmp_path / "s1.yaml").write_text(text)
    problem = load_sweep(tmp_path / "s1.yaml")
    assert str(base.resolve()) in problem.inputs
    with pytest.raises(OutputError, match="input"):
        dexmanip.sweep(tmp_path / "s1.yaml", out_dir=tmp_path, force=True)
    assert base.read_text() == S1_FILE.read_text()
