"""Study files: designs generated as written, design values reach the hand, object and task, errors name the field."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from dexmanip.errors import GraspSpecError
from dexmanip.io.studies import design_sweep, load_study

MODELS = Path(__file__).resolve().parent.parent / "models"
S1 = MODELS / "grasps" / "paper_s1.yaml"
S1_JOINTS = np.array([0.0, np.pi / 6, np.pi / 2, np.pi / 3, np.pi / 6, np.pi / 2, 2 * np.pi / 3, np.pi / 6, np.pi / 2])
L1, L2, L3 = 0.020, 0.030, 0.020


def tiny_sweep(**fields):
    data = {
        "base": str(S1),
        "task_direction": [1.0, 0.0, 0.0],
        "ik_restarts": 0,
        "regions": {
            "c1": {"azimuth_deg": [170.0, 190.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
            "c2": {"azimuth_deg": [290.0, 310.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
        },
    }
    data.update(fields)
    return data


def write_study(tmp_path, stem="study", **fields):
    data = {
        "name": stem,
        "base": {"sweep": tiny_sweep()},
        "top_k": 2,
        "variables": {"l2": {"values": [0.025, 0.030]}, "l3": {"grid": {"start": 0.02, "stop": 0.03, "num": 3}}},
    }
    data.update(fields)
    path = tmp_path / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# ---------------------------------------------------------------------- designs
def test_grids_and_values_make_every_combination_last_fastest(tmp_path):
    p = load_study(write_study(tmp_path))
    assert [v.name for v in p.variables] == ["l2", "l3"]
    assert p.variables[1].values == pytest.approx([0.02, 0.025, 0.03], abs=0)
    expected = list(itertools.product([0.025, 0.030], np.linspace(0.02, 0.03, 3)))
    got = [(d.variables["l2"], d.variables["l3"]) for d in p.designs]
    assert got == expected
    assert [d.index for d in p.designs] == list(range(6))
    assert p.contacts == ("c1", "c2", "c3")


def test_samples_are_seeded_in_range_and_drawn_together(tmp_path):
    variables = {
        "l3": {"values": [0.02, 0.03]},
        "radius": {"samples": 4, "range": [0.018, 0.022], "targets": ["object.radius"]},
        "l2": {"samples": 4, "range": [0.025, 0.035]},
    }
    a = load_study(write_study(tmp_path, "a", variables=variables, seed=3))
    b = load_study(write_study(tmp_path, "b", variables=variables, seed=3))
    c = load_study(write_study(tmp_path, "c", variables=variables, seed=4))
    assert len(a.designs) == 8
    ra = np.array([d.variables["radius"] for d in a.designs])
    l2 = np.array([d.variables["l2"] for d in a.designs])
    assert np.all((ra >= 0.018) & (ra <= 0.022)) and np.all((l2 >= 0.025) & (l2 <= 0.035))
    # sample index fastest: both listed values of l3 see the same four samples
    np.testing.assert_array_equal(ra[:4], ra[4:])
    assert [d.variables["l3"] for d in a.designs] == [0.02] * 4 + [0.03] * 4
    assert [d.variables for d in a.designs] == [d.variables for d in b.designs]
    assert not np.allclose(ra, [d.variables["radius"] for d in c.designs])
    # the same draws as numpy's seeded generator, variable after variable
    rng = np.random.default_rng(3)
    np.testing.assert_array_equal(ra[:4], rng.uniform(0.018, 0.022, 4))
    np.testing.assert_array_equal(l2[:4], rng.uniform(0.025, 0.035, 4))


# ---------------------------------------------------------------------- what a design sets
def test_a_xacro_arg_rebuilds_the_hand_and_the_base_joints_start_the_ik(tmp_path):
    p = load_study(write_study(tmp_path))
    common = p.task_data(tmp_path / "out")
    sp = design_sweep(common, {"l2": 0.040, "l3": 0.025})
    assert dict(sp.hand.origin.xacro_args) == {"l2": "0.04", "l3": "0.025"}
    assert sp.base.q is None
    np.testing.assert_allclose(sp.q_start, S1_JOINTS, atol=1e-12)
    # the paper's fingertip height at the S1 joints, h = l1 + l2 sin30 + l3 sin120, with the new lengths
    z_tip = sp.hand.configuration(S1_JOINTS).position("f1_tip")[2]
    assert z_tip == pytest.approx(L1 + 0.040 * math.sin(math.pi / 6) + 0.025 * math.sin(2 * math.pi / 3), abs=1e-12)
    base = design_sweep(common, {})
    assert base.hand.origin.xacro_args == ()
    z0 = base.hand.configuration(S1_JOINTS).position("f1_tip")[2]
    assert z0 == pytest.approx(L1 + L2 * math.sin(math.pi / 6) + L3 * math.sin(2 * math.pi / 3), abs=1e-12)


def test_a_changed_object_moves_the_candidates_and_the_fixed_contacts(tmp_path):
    variables = {
        "radius": {"values": [0.025], "targets": ["object.radius"]},
        "z": {"values": [0.06], "targets": ["object.z"]},
    }
    p = load_study(write_study(tmp_path, variables=variables))
    common = p.task_data(tmp_path / "out")
    base = design_sweep(common, {})
    sp = design_sweep(common, p.designs[0].variables)
    assert sp.obj.radius == 0.025 and sp.obj.position[2] == 0.06
    for cands in sp.candidates:  # every candidate point on the new sphere (object frame)
        np.testing.assert_allclose(np.linalg.norm(cands, axis=1), 0.025, rtol=1e-12)
    # c3 is fixed: the same direction from the CoM as in the base, on the new surface
    p3, p3_base = sp.candidates[2][0], base.candidates[2][0]
    np.testing.assert_allclose(p3, p3_base * 0.025 / 0.020, rtol=1e-12)
    np.testing.assert_array_equal(sp.angles_deg[0], base.angles_deg[0])


def test_task_direction_values_are_directions_or_paths(tmp_path):
    variables = {"task_direction": {"values": [[2.0, 0.0, 0.0], [[0.0, 0.0, 3.0], [0.0, 1.0, 0.0]]]}}
    p = load_study(write_study(tmp_path, variables=variables))
    assert not p.variables[0].numeric
    common = p.task_data(tmp_path / "out")
    d0 = design_sweep(common, p.designs[0].variables).task_directions
    d1 = design_sweep(common, p.designs[1].variables).task_directions
    np.testing.assert_array_equal(d0, [[1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(d1, [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def test_study_task_direction_replaces_the_sweeps(tmp_path):
    p = load_study(write_study(tmp_path, task_direction=[0.0, 0.0, 1.0]))
    assert p.task_directions == [[0.0, 0.0, 1.0]]
    sp = design_sweep(p.task_data(tmp_path), {})
    np.testing.assert_array_equal(sp.task_directions, [[0.0, 0.0, 1.0]])


def test_a_sweep_file_base_resolves_relative_to_the_study(tmp_path):
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "base.yaml").write_text(yaml.safe_dump(tiny_sweep()))
    study = write_study(tmp_path, base={"sweep": "sweeps/base.yaml"})
    p = load_study(study)
    assert str((tmp_path / "sweeps" / "base.yaml").resolve()) in p.inputs
    assert str(S1.resolve()) in p.inputs
    assert len(p.designs) == 6


def test_the_fingerprint_follows_what_the_results_depend_on(tmp_path):
    a = load_study(write_study(tmp_path, "a"))
    b = load_study(write_study(tmp_path, "b", name="a"))
    assert a.fingerprint == b.fingerprint
    c = load_study(write_study(tmp_path, "c", name="a", variables={"l2": {"values": [0.025, 0.031]}}))
    assert c.fingerprint != a.fingerprint
    grasp = yaml.safe_load(S1.read_text())
    grasp["object"]["position"][2] += 1e-3
    (tmp_path / "g.yaml").write_text(yaml.safe_dump(grasp))
    d = load_study(write_study(tmp_path, "d", name="a", base={"sweep": tiny_sweep(base=str(tmp_path / "g.yaml"))}))
    assert d.fingerprint != a.fingerprint


# ---------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"base": "x.yaml"}, "base", "dictionary"),
        ({"base": {"optimize": "x.yaml"}}, "base.optimize", "expected one of: sweep"),
        ({"base": {}}, "base", "what each design solves"),
        ({"base": {"sweep": "missing.yaml"}}, "base.sweep", "not found"),
        (
            {
                "base": {
                    "sweep": tiny_sweep(regions={"c9": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 1}})
                }
            },
            "base.sweep.regions",
            "no contact 'c9'",
        ),
        ({"base": {"sweep": tiny_sweep(ik_restarts=-1)}}, "base.sweep.ik_restarts", "greater than or equal"),
        ({"objective": "mean"}, "objective", "best"),
        (
            {"variables": {"l2": {"values": [0.03, 0.04]}, "x": {"values": [0.03], "targets": ["l2"]}}},
            "variables.x.targets",
            "'l2' is set by variable 'l2' already",
        ),
        (  # two spellings of one xacro arg: the designs were mislabelled (l2 = 0.02 built with l2 = 0.03)
            {"variables": {"l2": {"values": [0.02, 0.03]}, "y": {"values": [0.03], "targets": ["hand_args.l2"]}}},
            "variables.y.targets",
            "'hand_args.l2' is set by variable 'l2' already",
        ),
        ({"top_k": 1_000_000}, "top_k", "less than or equal to 1000"),
        ({"variables": {}}, "variables", "at least 1"),
        ({"varaibles": {}}, "varaibles", "unknown key"),
        ({"task_direction": [0.0, 0.0, 0.0]}, "task_direction", "zero"),
        (
            {"variables": {"l2": {"values": [0.02], "grid": {"start": 0, "stop": 1, "num": 2}}}},
            "variables.l2",
            "exactly one",
        ),
        ({"variables": {"l2": {"grid": {"start": 0.02, "stop": 0.03}}}}, "variables.l2.grid.num", "missing"),
        ({"variables": {"l2": {"grid": {"start": 0.02, "stop": 0.03, "num": 0}}}}, "variables.l2.grid.num", "greater"),
        ({"variables": {"l2": {"samples": 4}}}, "variables.l2", "range"),
        ({"variables": {"l2": {"samples": 4, "range": [0.03, 0.02]}}}, "variables.l2", "low <= high"),
        ({"variables": {"l2": {"values": [0.02], "unit": "m"}}}, "variables.l2.unit", "unknown key"),
        ({"variables": {"l2": {"values": [True]}}}, "variables.l2.values[0]", "number"),
        ({"variables": {"l4": {"values": [0.02]}}}, "variables.l4", "no arg 'l4'"),
        ({"variables": {"r": {"values": [-0.01], "targets": ["object.radius"]}}}, "variables.r", "positive"),
        ({"variables": {"r": {"values": ["big"], "targets": ["object.radius"]}}}, "variables.r.values[0]", "number"),
        ({"variables": {"len": {"values": [0.05], "targets": ["object.length"]}}}, "variables.len", "cylinder"),
        ({"variables": {"p": {"values": [1.0], "targets": ["object.colour"]}}}, "variables.p.targets", "cannot set"),
        ({"variables": {"task_direction": {"values": [[0, 0, 0]]}}}, "variables.task_direction.values[0]", "zero"),
        (
            {"variables": {"task_direction": {"grid": {"start": 0, "stop": 1, "num": 2}}}},
            "variables.task_direction.grid",
            "values",
        ),
        ({"variables": {"objective": {"values": [0.02], "targets": ["l2"]}}}, "variables.objective", "column"),
        (
            {"variables": {"l2": {"samples": 2, "range": [0.02, 0.03]}, "l3": {"samples": 3, "range": [0.02, 0.03]}}},
            "variables.l3.samples",
            "same samples",
        ),
    ],
)
def test_bad_study_files_give_one_line_errors_naming_the_field(tmp_path, change, field, words):
    path = write_study(tmp_path, **change)
    with pytest.raises(GraspSpecError) as info:
        load_study(path)
    assert info.value.field == field, str(info.value)
    assert words in info.value.reason, str(info.value)
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value) or field.startswith("base.sweep")


def test_a_study_larger_than_the_budget_is_refused_before_anything_runs(tmp_path):
    variables = {
        "l2": {"grid": {"start": 0.02, "stop": 0.04, "num": 1000}},
        "l3": {"grid": {"start": 0.02, "stop": 0.04, "num": 1000}},
    }
    with pytest.raises(GraspSpecError) as info:
        load_study(write_study(tmp_path, variables=variables), max_designs=10_000)
    assert info.value.field == "variables" and "1000000 designs exceed the budget of 10000" in info.value.reason


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"samples": 2, "range": [-1e308, 1e308]}, "variables.l2.range[0]"),  # was OverflowError (high - low)
        ({"samples": 2, "range": [0.02, 1e308]}, "variables.l2.range[1]"),
        ({"grid": {"start": -1e308, "stop": 1e308, "num": 3}}, "variables.l2.grid.start"),  # ran, blamed the base
        ({"grid": {"start": 0.02, "stop": 5e3, "num": 2}}, "variables.l2.grid.stop"),
        ({"values": [0.02, 1e300]}, "variables.l2.values[1]"),
    ],
)
def test_design_values_beyond_what_a_grasp_file_accepts_name_the_study_field(tmp_path, spec, field):
    path = write_study(tmp_path, variables={"l2": spec})
    with pytest.raises(GraspSpecError) as info:
        load_study(path)
    assert info.value.field == field and str(path) in str(info.value), str(info.value)
    assert "expected a finite number from -1000 to 1000" in info.value.reason
    assert "\n" not in str(info.value)
