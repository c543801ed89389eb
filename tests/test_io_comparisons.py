"""Comparison files (dexmanip.io.comparisons): sets merged into their base, errors named where they were written."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import (
    ALLEGRO_SETS_FILE,
    ALLEGRO_TIPS,
    S1_FILE,
    S1_VS_S2_FILE,
    S2_FILE,
    box_sphere_depths,
    fk,
    pinocchio_velocity_form,
    write_yaml,
)

import dexmanip
from dexmanip import GraspSpecError, analyze, load_grasp
from dexmanip.grasp import Grasp
from dexmanip.io.comparisons import ComparisonFile, comparison_of_files, load_comparison
from dexmanip.studies.compare import SetFailure
from dexmanip.vocabulary import Coupling, Metric

Z = np.array([0.0, 0.0, 1.0])
S1_DATA = yaml.safe_load(S1_FILE.read_text())
S2_DATA = yaml.safe_load(S2_FILE.read_text())


def test_the_shipped_file():
    cmp = load_comparison(S1_VS_S2_FILE)
    assert isinstance(cmp, ComparisonFile)
    assert cmp.name == "paper_s1_vs_s2" and cmp.path == str(S1_VS_S2_FILE)
    assert cmp.metric is Metric.VELOCITY and cmp.coupling is Coupling.PURE
    np.testing.assert_array_equal(cmp.task_direction, Z)
    # 3.1 mm: S2's link-3 cylinders are 3.034 mm inside the sphere (tests/test_grasp.py derives it)
    assert cmp.penetration_tolerance == 3.1e-3
    assert [r.name for r in cmp.recipes] == ["paper_s1", "paper_s2"]
    built = cmp.build()
    assert all(isinstance(g, Grasp) for g in built)
    np.testing.assert_array_equal(built[0].q, load_grasp(S1_FILE).q)
    assert built[1].q is None and built[1].ik_start is not None  # nothing solved while reading


def test_task_direction_is_normalised(tmp_path):
    f = write_yaml(tmp_path / "c.yaml", {"sets": [str(S1_FILE)], "task_direction": [0, 3, 4]})
    np.testing.assert_allclose(load_comparison(f).task_direction, [0.0, 0.6, 0.8], atol=1e-15)


def test_set_contacts_drop_base_joints_and_start_ik_from_them(tmp_path):
    f = write_yaml(
        tmp_path / "c.yaml", {"base": str(S1_FILE), "sets": [{"name": "s2", "contacts": S2_DATA["contacts"]}]}
    )
    cmp = load_comparison(f)
    data = cmp.recipes[0].data
    assert "joints" not in data and data["ik_start"] == S1_DATA["joints"]
    assert cmp.recipes[0].overrides == frozenset({"contacts"})
    row = dexmanip.compare(f, task_direction=[0, 0, 1]).rows[0]
    ref = analyze(load_grasp(S2_FILE))
    assert row.maximum == pytest.approx(ref.velocity.extrema.max, rel=1e-9)
    assert row.ik_residual is not None and row.ik_residual < 1e-6


def test_a_set_without_contacts_keeps_the_base_joints_and_null_removes_a_field(tmp_path):
    f = write_yaml(
        tmp_path / "c.yaml",
        {
            "base": str(S1_FILE),
            "sets": [{"name": "hard", "model": "hard_finger"}, {"name": "free_ref", "reference_point": None}],
        },
    )
    cmp = load_comparison(f)
    assert cmp.recipes[0].data["joints"] == S1_DATA["joints"] and cmp.recipes[0].data["model"] == "hard_finger"
    assert "reference_point" not in cmp.recipes[1].data
    hard, plain = cmp.build()
    assert hard.model == "hard_finger" and plain.reference_point == "com"


def test_inline_base(tmp_path):
    base = {k: v for k, v in S1_DATA.items() if k not in ("name", "contacts")}
    f = write_yaml(tmp_path / "c.yaml", {"base": base, "sets": [{"name": "s2", "contacts": S2_DATA["contacts"]}]})
    row = dexmanip.compare(f, task_direction=[0, 0, 1]).rows[0]
    ref = analyze(load_grasp(S2_FILE))
    assert row.status == "colliding"  # S2's link-3 cylinders 3.034 mm deep, default tolerance
    assert row.task_value == pytest.approx(float(ref.velocity(Z)), rel=1e-9)
    # an error in the inline base is named as base.<field> of the comparison file
    base["object"] = {**base["object"], "shape": "cone"}
    write_yaml(f, {"base": base, "sets": [{"name": "s2", "contacts": S2_DATA["contacts"]}]})
    row = dexmanip.compare(f).rows[0]
    assert row.status == "invalid" and f"{f}: field 'base.object.shape'" in row.reason


def test_file_with_overrides(tmp_path):
    f = write_yaml(tmp_path / "c.yaml", {"sets": [{"file": str(S1_FILE), "name": "s1_hard", "model": "hard_finger"}]})
    row = dexmanip.compare(f, task_direction=[0, 0, 1]).rows[0]
    ref = analyze(load_grasp(S1_FILE, model="hard_finger"))
    assert row.name == "s1_hard" and row.analysis.model == "hard_finger"
    assert row.task_value == pytest.approx(float(ref.velocity(Z)), rel=1e-12)


def test_relative_paths_start_at_the_comparison_file(tmp_path):
    sub = tmp_path / "grasps"
    sub.mkdir()
    (sub / "s1.yaml").write_text(S1_FILE.read_text())
    f = write_yaml(
        tmp_path / "c.yaml", {"base": "grasps/s1.yaml", "sets": ["grasps/s1.yaml", {"name": "b", "model": "complete"}]}
    )
    cmp = load_comparison(f)
    assert [r.name for r in cmp.recipes] == ["paper_s1", "b"]
    assert all(isinstance(g, Grasp) for g in cmp.build())


def test_failing_sets_become_rows(tmp_path):
    data = {
        "name": "mixed",
        "base": str(S1_FILE),
        "task_direction": [0, 0, 1],
        "sets": [
            str(S1_FILE),
            {
                "name": "lifted",
                "object": {**S1_DATA["object"], "position": [0.0, 0.0, 0.20]},
                "contacts": S1_DATA["contacts"],
            },
            {"name": "typo", "contacts": [{"name": "c1", "link": "f9_tip", "point": [-0.02, 0, 0]}]},
        ],
    }
    f = write_yaml(tmp_path / "mixed.yaml", data)
    built = load_comparison(f).build()
    assert isinstance(built[0], Grasp) and isinstance(built[1], Grasp)
    assert isinstance(built[2], SetFailure) and built[2].name == "typo"
    assert "sets[2].contacts[0].link" in built[2].reason and "f9_tip" in built[2].reason
    result = dexmanip.compare(f)
    assert result.name == "mixed"
    by = {r.name: r for r in result.rows}
    assert by["paper_s1"].status == "ok" and by["paper_s1"].rank == 1
    assert by["lifted"].status == "unreachable" and "cannot reach" in by["lifted"].reason
    assert by["typo"].status == "invalid" and by["typo"].reason == built[2].reason


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"sets": []}, "sets", "at least 1"),
        ({"metric": "speed", "sets": ["x.yaml"]}, "metric", "velocity"),
        ({"task_direction": [0, 0, 0], "sets": [str(S1_FILE)]}, "task_direction", "zero length"),
        ({"task_direction": [0, 1], "sets": [str(S1_FILE)]}, "task_direction", "3 numbers"),
        ({"sets": [str(S1_FILE), {"name": "a", "contact": []}]}, "sets[1].contact", "unknown key"),
        ({"sets": ["missing.yaml"]}, "sets[0].file", "not found"),
        ({"sets": [{"name": "no_base", "contacts": []}]}, "sets[0]", "needs `file`"),
        ({"sets": [str(S1_FILE), {"file": str(S1_FILE)}]}, "sets[1].name", "used twice"),
        ({"sets": [42]}, "sets[0]", "grasp file path or a mapping"),
        ({"base": "nope.yaml", "sets": [str(S1_FILE)]}, "base", "not found"),
        ({"penetration_tolerance": -1, "sets": [str(S1_FILE)]}, "penetration_tolerance", ">= 0"),
        ({"penetration_tolerance": True, "sets": [str(S1_FILE)]}, "penetration_tolerance", "boolean"),
        ({"coupling": "loose", "sets": [str(S1_FILE)]}, "coupling", "pure"),
    ],
)
def test_comparison_file_errors_name_the_field(tmp_path, data, field, words):
    f = write_yaml(tmp_path / "c.yaml", data)
    with pytest.raises(GraspSpecError) as info:
        load_comparison(f)
    assert info.value.field == field
    assert info.value.path == str(f)
    assert words in str(info.value)


def test_invalid_merged_field_names_the_set_in_its_row(tmp_path):
    f = write_yaml(
        tmp_path / "c.yaml",
        {
            "base": str(S1_FILE),
            "sets": [{"name": "short", "contacts": [{"name": "c1", "link": "f1_tip", "point": [0.0, 0.02]}]}],
        },
    )
    row = dexmanip.compare(f).rows[0]
    assert row.status == "invalid"
    assert str(f) in row.reason and "sets[0].contacts[0].point" in row.reason
    # an error in a field inherited from the base file names the base file
    s1 = yaml.safe_load(S1_FILE.read_text())
    s1["object"]["radius"] = -1.0
    base = write_yaml(tmp_path / "base.yaml", s1)
    write_yaml(f, {"base": str(base), "sets": [{"name": "x", "contacts": s1["contacts"]}]})
    row = dexmanip.compare(f).rows[0]
    assert row.status == "invalid" and f"{base}: field 'object.radius'" in row.reason


def test_unreadable_set_file_is_an_invalid_row(tmp_path):
    (tmp_path / "broken.yaml").write_text("hand: [unclosed\n")
    cmp_file = write_yaml(tmp_path / "cmp.yaml", {"sets": [str(S1_FILE), "broken.yaml"], "task_direction": [0, 0, 1]})
    result = dexmanip.compare(str(cmp_file))
    rows = {r.name: r for r in result.rows}
    assert rows["paper_s1"].status == "ok" and rows["paper_s1"].rank == 1
    assert rows["broken"].status == "invalid" and "not valid YAML" in rows["broken"].reason
    assert "broken.yaml:2:1" in rows["broken"].reason


def test_comparison_of_files(tmp_path):
    (tmp_path / "broken.yaml").write_text("- just a list\n")
    cmp = comparison_of_files([S2_FILE, S1_FILE, tmp_path / "broken.yaml"], name="three")
    assert cmp.name == "three" and cmp.task_direction is None
    assert [r.name for r in cmp.recipes] == ["paper_s2", "paper_s1", "broken"]
    built = cmp.build()
    assert isinstance(built[0], Grasp) and isinstance(built[2], SetFailure)
    assert "expected a mapping of grasp fields" in built[2].reason


def test_allegro_file_ranking_flips_with_the_task_and_rows_equal_pinocchio():
    along_x = dexmanip.compare(ALLEGRO_SETS_FILE)
    along_z = dexmanip.compare(ALLEGRO_SETS_FILE, task_direction=[0, 0, 1])
    assert [r.status for r in along_x.rows] == ["ok"] * 3
    assert [r.name for r in along_x.rows] == ["reach_over", "opposing_pairs", "low_wrap"]
    assert [r.name for r in along_z.rows] == ["low_wrap", "opposing_pairs", "reach_over"]
    allegro = dexmanip.load_hand("allegro_right")
    for r in along_x.rows:
        a = r.analysis
        Q = pinocchio_velocity_form(allegro, a.q, list(ALLEGRO_TIPS.values()), a.grasp.obj.position)
        assert r.task_value == pytest.approx(1.0 / Q[0, 0], rel=1e-9)
        assert r.maximum == pytest.approx(1.0 / np.linalg.eigvalsh(Q)[0], rel=1e-9)
        assert r.ik_residual is None  # every set gives its joints
        # each fingertip sphere (12 mm, centred on the tip frame) touches the 35 mm ball at its contact
        data = fk(allegro.model, a.q)
        c = a.grasp.obj.position
        for s in a.contacts:
            tip = data.oMf[allegro.model.getFrameId(s.contact.link)]
            assert np.linalg.norm(tip.translation - c) == pytest.approx(0.047, abs=1e-9)
            touch = c + 0.035 * (tip.translation - c) / np.linalg.norm(tip.translation - c)
            np.testing.assert_allclose(s.p_world, touch, atol=1e-9)
            np.testing.assert_allclose(s.p_link, tip.actInv(touch), atol=1e-9)  # the sphere's touching point
        # the links' boxes of reach_over and low_wrap reach into the ball (closed form), by up to 3.45 mm: the
        # file's 4 mm tolerance accepts them; the re-posed base (opposing_pairs) is clear
        depth = box_sphere_depths(allegro, a.q, c, a.grasp.obj.radius)
        assert r.penetration == pytest.approx(max(max(depth.values()), 0.0), abs=1e-9)
        if r.name == "opposing_pairs":
            assert r.penetration < 1e-9
        else:
            assert 1e-3 < r.penetration < along_x.penetration_tolerance == 4.0e-3
    assert along_x.row("reach_over").penetration == pytest.approx(3.452e-3, abs=5e-7)
    strict = dexmanip.compare(ALLEGRO_SETS_FILE, penetration_tolerance=2e-4)
    assert [(r.name, r.status) for r in strict.rows] == [
        ("opposing_pairs", "ok"),  # ranked first now: the two others collide at 0.2 mm
        ("reach_over", "colliding"),
        ("low_wrap", "colliding"),
    ]


def test_no_task_direction_keeps_file_order(tmp_path):
    f = write_yaml(tmp_path / "c.yaml", {"sets": [str(S2_FILE), str(S1_FILE)]})
    result = dexmanip.compare(f)
    assert [r.name for r in result.rows] == ["paper_s2", "paper_s1"]
    assert all(r.rank is None and r.task_value is None for r in result.rows)
