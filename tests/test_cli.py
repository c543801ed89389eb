"""The command line: reports, JSON, one-line errors with exit code 2."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from conftest import MODELS

from dexmanip.cli import cli

S1 = str(MODELS / "grasps" / "paper_s1.yaml")
S2 = str(MODELS / "grasps" / "paper_s2.yaml")


@pytest.fixture()
def runner():
    return CliRunner()


def test_analyze_report(runner):
    res = runner.invoke(cli, ["analyze", S1])
    assert res.exit_code == 0, res.output
    assert "best   2.0080e-04" in res.output
    assert "M_w [dimensionless]  reachable subspace: 1-D" in res.output
    assert "vertical, any beta" in res.output


def test_analyze_json_keys(runner):
    res = runner.invoke(cli, ["analyze", S1, "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for key in ("J_Cv", "J_Cw", "J_Cf"):
        assert len(d[key]) == 3 and all(len(row) == 3 for row in d[key])
    for kind in ("velocity", "angular", "force"):
        for key in ("max", "max_axis", "max_alpha_deg", "max_beta_deg", "min", "min_axis", "reachable_dim"):
            assert key in d[kind]
        assert len(d[kind]["max_axis"]) == 3
    assert d["velocity"]["max"] == pytest.approx(2.0080e-4, rel=1e-4)
    assert abs(d["velocity"]["max_alpha_deg"]) == pytest.approx(90.0)
    assert d["angular"]["reachable_dim"] == 1
    assert set(d["joints"]) == {"f1", "f2", "f3"}
    assert [c["name"] for c in d["contacts"]] == ["c1", "c2", "c3"]
    assert "warnings" in d and "G" not in d


def test_analyze_json_standard_model_has_G_J_Q(runner):
    res = runner.invoke(cli, ["analyze", S1, "--json", "--model", "hard_finger"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert len(d["G"]) == 6 and len(d["G"][0]) == 9
    assert len(d["J"]) == 9 and len(d["J"][0]) == 9
    assert len(d["Q"]) == 6 and len(d["Q"][0]) == 6


def test_analyze_s2_reports_ik_residuals(runner):
    res = runner.invoke(cli, ["analyze", S2, "--json"])
    d = json.loads(res.output)
    assert all(c["ik_residual"] < 1e-9 for c in d["contacts"])


def test_metric_along_direction(runner):
    res = runner.invoke(cli, ["metric", S1, "--direction", "0", "0", "5"])
    assert res.exit_code == 0, res.output
    assert "M_v(p) = 2.0080e-04 m^2  (100.0% of the best axis)" in res.output
    assert "M_w(k) = 3.3333e-01 dimensionless" in res.output


def test_metric_zero_direction_is_one_line_exit_2(runner):
    res = runner.invoke(cli, ["metric", S1, "--direction", "0", "0", "0"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert lines == ["dexmanip: error: a direction of zero length has no direction; give a non-zero vector"]


def test_bad_grasp_file_is_one_line_exit_2(runner, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("hand: three_finger\nobject: {shape: sphere, radius: -1, position: [0, 0, 0]}\n")
    res = runner.invoke(cli, ["analyze", str(bad)])
    assert res.exit_code == 2
    assert len(res.output.strip().splitlines()) == 1
    assert "bad.yaml" in res.output and "object.radius" in res.output


def test_reproduce_writes_json(runner, tmp_path):
    out = tmp_path / "repro.json"
    res = runner.invoke(cli, ["reproduce", "--json-out", str(out)])
    assert res.exit_code == 0, res.output
    assert "| S1 | max M_Cv [m^2] | 4.2440e-04 | 2.0080e-04 |" in res.output
    d = json.loads(out.read_text())
    assert d["numbers"]["S1_Mv_max"] == pytest.approx(2.0080e-4, rel=1e-4)
