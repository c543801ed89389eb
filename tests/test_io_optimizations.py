"""Optimisation files (dexmanip.io.optimizations): the shipped files, one-line errors, best.yaml and result.json."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import MODELS

from dexmanip.analysis import analyze
from dexmanip.errors import GraspSpecError, OutputError
from dexmanip.io.files import load_grasp
from dexmanip.io.optimizations import load_optimization, write_optimization
from dexmanip.studies.optimize import optimize
from dexmanip.vocabulary import Metric

OPT = MODELS / "optimizations"
S1 = MODELS / "grasps" / "paper_s1.yaml"


def test_shipped_files_load():
    push = load_optimization(OPT / "three_finger_push_x.yaml")
    assert push.name == "three_finger_push_x" and push.metric is Metric.VELOCITY
    np.testing.assert_array_equal(push.directions, [[1.0, 0.0, 0.0]])
    c = push.constraints
    assert (c.stability, c.friction, c.min_quality, c.finger_collisions, c.penetration_tolerance) == (
        "force_closure",
        0.5,
        0.0,
        True,
        0.0,
    )
    assert c.link_radius == 0.0025 and c.cone_edges == 8
    assert set(push.regions) == {"c1", "c2", "c3"}  # every contact: the whole surface
    assert push.regions["c1"].elevation_deg == (-90.0, 90.0)
    path = load_optimization(OPT / "three_finger_path.yaml")
    assert path.directions.shape == (3, 3) and path.objective == "min"
    np.testing.assert_allclose(np.linalg.norm(path.directions, axis=1), 1.0)
    allegro = load_optimization(OPT / "allegro_push_x.yaml")
    assert allegro.hand.nv == 16 and allegro.constraints.link_radius == 0.009
    assert allegro.regions["thumb"].elevation_deg == (-89.0, -40.0)
    assert allegro.regions["thumb"].samples is None  # sampled with samples_per_contact


def test_overrides():
    p = load_optimization(OPT / "three_finger_path.yaml", task_direction=[0, 0, 2], metric="force", seed=3)
    np.testing.assert_array_equal(p.directions, [[0.0, 0.0, 1.0]])
    assert p.metric is Metric.FORCE and p.search.seed == 3


def _write(tmp_path, body: dict, name: str = "opt.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"base": str(S1), "task_direction": [1, 0, 0], **body}))
    return path


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"objective": "max"}, "objective", "min or mean"),
        # bounds: 2**31 iterations turned the local solve off (an int32 overflow), 1e7 cone edges took 4 GB
        ({"max_iterations": 2**31}, "max_iterations", "from 1 to 100000"),
        ({"cone_edges": 10_000_000}, "cone_edges", "from 3 to 64"),
        ({"ik_seeds": 10**9}, "ik_seeds", "from 1 to 64"),
        ({"manifold_samples": 10**9}, "manifold_samples", "from 0 to 100000"),
        ({"task_directions": [[0, 0, 1]]}, "(top level)", "exactly one of task_direction"),
        ({"task_direction": [0, 0, 0]}, "task_direction", "zero length"),
        ({"constraints": {"stability": "yes"}}, "constraints.stability", "force_closure or none"),
        ({"constraints": {"friction": -0.1}}, "constraints.friction", ">= 0"),
        ({"constraints": {"frcition": 0.3}}, "constraints.frcition", "unknown key; expected one of: stability"),
        ({"constraints": {"link_radius": True}}, "constraints.link_radius", "boolean"),
        ({"cone_edges": 2}, "cone_edges", "from 3 to 64"),
        ({"starts": 1000}, "starts", "budget of 64"),
        ({"starts": 2.5}, "starts", "integer"),
        ({"regions": {"c9": {"azimuth_deg": [0, 10], "elevation_deg": [0, 10]}}}, "regions", "no contact 'c9'"),
        ({"regions": {"c1": {"azimuth_deg": [0, 10], "elevation_deg": [0, 100]}}}, "regions.c1", "within [-90, 90]"),
        ({"samples_per_contact": 200}, "samples_per_contact", "exceed the budget"),
        ({"steps": 3}, "steps", "unknown key"),
        ({"method": "BFGS"}, "method", "SLSQP or trust-constr"),
    ],
)
def test_bad_files_one_line_errors(tmp_path, body, field, words):
    path = _write(tmp_path, body)
    with pytest.raises(GraspSpecError) as err:
        load_optimization(path, max_candidates=2_000_000 if field != "samples_per_contact" else 1_000_000)
    msg = str(err.value)
    assert "\n" not in msg
    assert err.value.field == field, msg
    assert words in msg, msg
    assert str(path) in msg


def test_bad_inline_base_names_the_field(tmp_path):
    path = tmp_path / "opt.yaml"
    base = yaml.safe_load(S1.read_text())
    base["object"]["radius"] = -1.0
    path.write_text(yaml.safe_dump({"base": base, "task_direction": [1, 0, 0]}))
    with pytest.raises(GraspSpecError) as err:
        load_optimization(path)
    assert err.value.field == "base.object.radius"


def test_best_yaml_reproduces_value(tmp_path):
    path = _write(
        tmp_path,
        {
            "name": "tiny",
            "task_directions": [[1, 0, 0], [0, 0, 1]],
            "objective": "mean",
            "starts": 2,
            "samples_per_contact": 6,
            "manifold_samples": 6,
            "recombinations": 1,
            "max_iterations": 60,
        },
    )
    data = yaml.safe_load(path.read_text())
    del data["task_direction"]
    path.write_text(yaml.safe_dump(data))
    problem = load_optimization(path)
    result = optimize(problem)
    out = tmp_path / "out"
    paths = write_optimization(result, out, inputs=(path,))
    assert [p.name for p in paths] == ["best.yaml", "result.json"]
    summary = json.loads((out / "result.json").read_text())
    assert summary["best_grasp"] == "best.yaml"
    assert summary["value"] == result.value and summary["base_value"] == result.base_value
    assert len(summary["start_values"]) == len(result.starts) == summary["n_starts"]
    report = summary["constraint_report"]
    for key in ("epsilon", "finger_object_clearance_m", "finger_finger_distance_m", "ik_residual_m"):
        assert key in report
    assert "joint_limit_margin_rad" in report
    best = load_grasp(out / "best.yaml")
    assert best.q is not None  # explicit joints
    m = analyze(best).metric("velocity", problem.directions)
    assert float(np.mean(m)) == pytest.approx(summary["value"], rel=1e-9)
    # a second run into the same folder replaces its own files; an input is never written over
    again = write_optimization(result, out, inputs=(path,))
    assert json.loads(again[1].read_text())["value"] == result.value
    other = tmp_path / "other"
    with pytest.raises(OutputError, match="input of this run"):
        write_optimization(result, other, inputs=(other / "best.yaml",))


# ---------------------------------------------------------------------- --max-seconds
def test_cli_budget_of_zero_returns_the_base_grasp_and_says_so(tmp_path):
    """Exit code 0 with a feasible base grasp; result.json records the budget; no progress bar off a terminal."""
    from click.testing import CliRunner

    from dexmanip.cli import cli

    res = CliRunner().invoke(
        cli, ["optimize", str(OPT / "three_finger_push_x.yaml"), "--max-seconds", "0", "-o", str(tmp_path / "o")]
    )
    assert res.exit_code == 0, res.output
    assert "time budget 0 s used up: the best feasible grasp found so far is returned (0 local solve(s) run)" in (
        res.output
    )
    assert "local solves" not in res.output  # the progress bar: only on a terminal
    data = json.loads((tmp_path / "o" / "result.json").read_text())
    assert data["max_seconds"] == 0.0 and data["budget_exhausted"] is True and data["n_starts"] == 1
    assert data["value"] == pytest.approx(data["base_value"], rel=1e-12) and data["feasible"] is True


def test_cli_budget_without_a_feasible_grasp_exits_1_with_one_line(tmp_path):
    """The Allegro base grasp (index link 1.8 mm inside the ball) within a budget of 0: exit code 1, said so."""
    from click.testing import CliRunner

    from dexmanip.cli import cli

    res = CliRunner().invoke(
        cli, ["optimize", str(OPT / "allegro_push_x.yaml"), "--max-seconds", "0", "-o", str(tmp_path / "o")]
    )
    assert res.exit_code == 1, res.output
    lines = [line for line in res.output.splitlines() if line.startswith("time budget")]
    assert lines == [
        "time budget 0 s used up: no feasible grasp within the budget (the best found so far violates a constraint)"
    ]
    assert json.loads((tmp_path / "o" / "result.json").read_text())["feasible"] is False
