"""The scripted API (dexmanip.api and the package's lazy exports): each command in a few lines."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import S1_FILE, S1_VS_S2_FILE, S2_FILE, small_sweep

import dexmanip as dm
from dexmanip.io.sweeps import load_sweep
from dexmanip.studies.compare import ComparisonResult
from dexmanip.studies.sweep import SweepResult

Z = np.array([0.0, 0.0, 1.0])


def test_the_scripted_comparison_of_contact_sets_in_a_few_lines():
    grasp = dm.load_grasp(S1_FILE)  # a description: nothing solved yet
    result = dm.analyze(grasp)  # IK if needed, then every metric
    ranking = dm.compare(S1_VS_S2_FILE, task_direction=[1, 0, 0])
    text = ranking.render("markdown")

    assert isinstance(ranking, ComparisonResult) and ranking.best.name == "paper_s2"
    assert "| 1 | paper_s2 | ok |" in text and "| 2 | paper_s1 | ok |" in text
    assert ranking.row("paper_s1").task_value == pytest.approx(float(result.velocity([1, 0, 0])), rel=1e-12)


def test_compare_takes_a_file_a_list_of_files_or_grasps():
    from_file = dm.compare(S1_VS_S2_FILE)  # the file's direction (vertical) and 3.1 mm tolerance
    tol = 3.1e-3  # S2's link-3 cylinders are 3.034 mm inside the sphere
    from_files = dm.compare([S1_FILE, S2_FILE], task_direction=Z, penetration_tolerance=tol)
    from_objects = dm.compare(
        [dm.load_grasp(S2_FILE), dm.place(dm.load_grasp(S1_FILE))], task_direction=Z, penetration_tolerance=tol
    )
    mixed = dm.compare([S2_FILE, dm.load_grasp(S1_FILE)], task_direction=Z, penetration_tolerance=tol, name="mixed")
    for result in (from_files, from_objects, mixed):
        assert [r.name for r in result.rows] == [r.name for r in from_file.rows] == ["paper_s1", "paper_s2"]
        for a, b in zip(result.rows, from_file.rows, strict=True):
            assert a.status == b.status == "ok"
            assert a.task_value == pytest.approx(b.task_value, rel=1e-12)
            assert a.penetration == pytest.approx(b.penetration, abs=1e-12)
    assert from_file.penetration_tolerance == tol and from_file.row("paper_s2").penetration < tol
    assert dm.compare(S1_VS_S2_FILE, penetration_tolerance=3.0e-3).row("paper_s2").status == "colliding"
    assert from_file.name == "paper_s1_vs_s2" and mixed.name == "mixed" and from_files.name == "comparison"


def test_defaults_without_a_file_and_overrides_of_a_file():
    plain = dm.compare([S1_FILE, S2_FILE])  # no direction: file order; 0.2 mm: S2 collides
    assert [r.rank for r in plain.rows] == [None, None]
    assert [str(r.status) for r in plain.rows] == ["ok", "colliding"]
    assert plain.metric == "velocity" and plain.penetration_tolerance == 2e-4
    strict = dm.compare(S1_VS_S2_FILE, penetration_tolerance=2e-4, metric="force", name="strict")
    assert strict.name == "strict" and strict.metric == "force"
    assert strict.row("paper_s2").status == "colliding"
    assert strict.row("paper_s1").task_value == pytest.approx(
        float(dm.analyze(dm.load_grasp(S1_FILE)).force(Z)), rel=1e-12
    )
    hard = dm.load_grasp(S1_FILE, model="hard_finger")
    free = dm.compare([hard], task_direction=[1, 0, 0], coupling="free").rows[0]
    assert free.task_value == pytest.approx(float(dm.analyze(hard, coupling="free").velocity([1, 0, 0])), rel=1e-12)


def test_sweep_solves_and_writes(tmp_path):
    path = small_sweep(tmp_path)
    out = tmp_path / "out"
    result = dm.sweep(path, out_dir=out, table_format="csv", top_k=2, task_directions=[[0, 0, 1]])
    assert isinstance(result, SweepResult) and len(result) == 64
    np.testing.assert_array_equal(result.problem.task_directions, [Z])
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["candidates.csv", "small_top01.yaml", "small_top02.yaml", "summary.json"]
    top = dm.analyze(dm.load_grasp(out / "small_top01.yaml"))
    assert float(top.velocity(Z)) == pytest.approx(result.score[result.top(1)[0]], rel=1e-10)
    # a built problem is solved as it is; nothing is written without out_dir
    again = dm.sweep(load_sweep(path, task_direction=[0, 0, 1]))
    np.testing.assert_array_equal(again.score, result.score)
    other = dm.sweep(path, out_dir=tmp_path / "pq", metric="force", seed=3)
    assert other.problem.metric == "force" and other.problem.seed == 3
    assert pq.read_table(tmp_path / "pq" / "candidates.parquet").schema.metadata[b"dexmanip.metric"] == b"force"
    with pytest.raises(dm.GraspSpecError, match="exceed the budget of 10"):
        dm.sweep(path, max_candidates=10)


def test_lazy_exports():
    from dexmanip.grasp import place
    from dexmanip.hand.configuration import Configuration

    assert sorted(dir(dm)) == sorted(dm.__all__)
    for name in dm.__all__:
        assert getattr(dm, name) is not None, name
    assert dm.place is place and dm.Configuration is Configuration
    with pytest.raises(AttributeError, match="has no attribute 'run_comparison'"):
        dm.run_comparison  # noqa: B018 (the old name is gone)
    heavy = "('pinocchio', 'numpy', 'scipy')"
    code = f"import json, sys, dexmanip; print(json.dumps(sorted(m for m in {heavy} if m in sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []  # importing the package loads no numerical library


def test_a_study_in_a_few_lines_of_python(tmp_path):
    """dexmanip.study runs a study file (here in this process) and returns the table it wrote."""
    from dexmanip.io.studies import read_designs

    file = tmp_path / "tiny.yaml"
    file.write_text(
        "name: tiny\n"
        "base:\n"
        "  sweep:\n"
        f"    base: {S1_FILE}\n"
        "    task_direction: [1, 0, 0]\n"
        "    ik_restarts: 0\n"
        "    regions:\n"
        "      c1: {azimuth_deg: [170, 190], elevation_deg: [-10, 10], grid: [2, 2]}\n"
        "variables:\n"
        "  l3: {values: [0.02, 0.03], units: m}\n"
    )
    result = dm.study(file, tmp_path / "out", workers=0)
    assert len(result) == 2 and result.is_complete() and result.ran == 2
    assert read_designs(tmp_path / "out").column("objective").to_pylist() == result.objective.tolist()
    again = dm.study(file, tmp_path / "out", workers=0)  # resumes: nothing left to run
    assert again.ran == 0 and again.resumed == 2 and again.objective.tolist() == result.objective.tolist()


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: dm.analyze(str(S1_FILE)), "analyze takes a Grasp or a PlacedGrasp, got str; read a grasp file"),
        (lambda: dm.compare([]), "compare needs at least one contact set"),
        (lambda: dm.compare(5), "compare takes a comparison file or a list of grasps"),
        (lambda: dm.compare([S1_FILE], penetration_tolerance=float("nan")), "penetration_tolerance must be a finite"),
        (lambda: dm.compare([S1_FILE], penetration_tolerance=float("inf")), "penetration_tolerance must be a finite"),
        (lambda: dm.compare([S1_FILE], penetration_tolerance=-1.0), "penetration_tolerance must be a finite"),
    ],
)
def test_api_misuse_is_a_dexmanip_error_naming_it(call, words):
    """A NaN tolerance made every collision pass (S2 came out ok); the others were raw TypeErrors."""
    with pytest.raises(dm.ConfigurationError, match=re.escape(words)):
        call()


def test_sweep_refuses_an_unknown_table_format_and_negative_workers(tmp_path):
    path = small_sweep(tmp_path)
    with pytest.raises(dm.ConfigurationError, match="table_format must be 'parquet' or 'csv', got 'xlsx'"):
        dm.sweep(path, out_dir=tmp_path / "o", table_format="xlsx")  # it wrote Parquet
    with pytest.raises(dm.ConfigurationError, match="workers must be an integer >= 0"):
        dm.sweep(path, workers=-1)
    assert not (tmp_path / "o").exists()
