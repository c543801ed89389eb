"""Comparison of contact sets: numbers equal to analyze runs and to Pinocchio, ranking, failing sets, files."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pinocchio as pin
import pytest
import yaml
from click.testing import CliRunner
from conftest import MODELS, S1_JOINTS

import dexmanip
from dexmanip import GraspSpecError
from dexmanip.cli import cli
from dexmanip.compare import Comparison, compare_grasps, load_comparison, run_comparison
from dexmanip.grasp import Grasp

S1 = MODELS / "grasps" / "paper_s1.yaml"
S2 = MODELS / "grasps" / "paper_s2.yaml"
S1_VS_S2 = MODELS / "comparisons" / "paper_s1_vs_s2.yaml"
ALLEGRO_SETS = MODELS / "comparisons" / "allegro_contact_sets.yaml"
TIPS = {"f1": "f1_tip", "f2": "f2_tip", "f3": "f3_tip"}


def pinocchio_velocity_form(hand: dexmanip.Hand, q: np.ndarray, tips: list[str], p_com: np.ndarray) -> np.ndarray:
    """Q = sum_i (J_i J_i^T)^{-1}, J_i the linear Jacobian of the CoM welded to tip link i, from Pinocchio.

    Independent of dexmanip's grasp and manipulability code: joint Jacobians in LOCAL_WORLD_ALIGNED,
    shifted to the CoM by v_com = v_joint + w x (p_com - o_joint).
    """
    model = pin.Model(hand.model)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    Q = np.zeros((3, 3))
    for tip in tips:
        jid = model.frames[model.getFrameId(tip)].parentJoint
        J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = p_com - data.oMi[jid].translation
        Jv = J[:3] - np.cross(r, J[3:].T).T  # v + w x r = v - r x w
        Q += np.linalg.inv(Jv @ Jv.T)
    return Q


def tip_positions(hand: dexmanip.Hand, q: np.ndarray) -> dict[str, np.ndarray]:
    model = pin.Model(hand.model)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return {f: data.oMf[model.getFrameId(f)].translation.copy() for f in TIPS.values()}


# ---------------------------------------------------------------------- S1 vs S2
def test_s1_vs_s2_equals_two_analyze_runs():
    result = run_comparison(S1_VS_S2)
    assert [r.name for r in result.rows] == ["paper_s1", "paper_s2"]
    z = np.array([0.0, 0.0, 1.0])
    for row, path in zip(result.rows, (S1, S2), strict=True):
        analysis = Grasp.from_file(str(path)).analyze()
        v = analysis.velocity
        assert row.status == "ok"
        assert row.task_value == pytest.approx(float(v(z)), rel=1e-12)
        assert row.maximum == pytest.approx(v.extrema.max, rel=1e-12)
        assert row.minimum == pytest.approx(v.extrema.min, rel=1e-12)
        assert row.isotropy == pytest.approx(v.ellipsoid.isotropy, rel=1e-12)
        assert abs(float(row.max_axis @ v.extrema.max_axis)) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(row.analysis.q, analysis.q, atol=1e-12)


def test_s1_vs_s2_numbers_against_pinocchio():
    result = run_comparison(S1_VS_S2)
    three = dexmanip.load_hand("three_finger", load_visuals=False)
    for row in result.rows:
        a = row.analysis
        q = a.q
        # the contacts are where the fingertips are (IK for S2, given joints for S1)
        for s in a.contacts:
            assert np.linalg.norm(tip_positions(three, q)[s.contact.link] - s.p_world) < 1e-9
        Q = pinocchio_velocity_form(three, q, list(TIPS.values()), a.grasp.obj.position)
        w, V = np.linalg.eigh(Q)
        assert row.task_value == pytest.approx(1.0 / Q[2, 2], rel=1e-9)
        assert row.maximum == pytest.approx(1.0 / w[0], rel=1e-9)
        assert row.minimum == pytest.approx(1.0 / w[2], rel=1e-9)
        assert row.isotropy == pytest.approx(w[0] / w[2], rel=1e-9)
        assert abs(float(V[:, 0] @ row.max_axis)) == pytest.approx(1.0, abs=1e-9)
    # S1's joints are the paper's: its vertical metric is the value of paper-notes E7
    assert result.row("paper_s1").task_value == pytest.approx(2.0080e-4, rel=1e-4)
    np.testing.assert_allclose(result.row("paper_s1").analysis.q, three.q_from_fingers(S1_JOINTS), atol=1e-15)


@pytest.mark.parametrize(
    "direction",
    [[0, 0, 1], [1, 0, 0], [0, 1, 0], [1, 1, 1], [0.3, -0.2, 0.9], [1, 0, 0.05]],
)
def test_ranking_follows_the_metric(direction):
    result = run_comparison(S1_VS_S2, task_direction=direction)
    p = np.asarray(direction, float) / np.linalg.norm(direction)
    values = {r.name: 1.0 / float(p @ r.analysis.J_Cv @ p) for r in result.rows}
    expected = sorted(values, key=lambda n: -values[n])
    assert [r.name for r in result.rows] == expected
    assert [r.rank for r in result.rows] == [1, 2]
    for r in result.rows:
        assert r.task_value == pytest.approx(values[r.name], rel=1e-12)
    assert result.best is not None and result.best.name == expected[0]


def test_vertical_favours_s1_horizontal_favours_s2():
    # vertical: S1 2.008e-4 vs S2 1.486e-4; x axis: S2's minimum 1.0583e-5 beats S1's 1.0576e-5
    assert run_comparison(S1_VS_S2).best.name == "paper_s1"
    assert run_comparison(S1_VS_S2, task_direction=[1, 0, 0]).best.name == "paper_s2"


def test_no_task_direction_keeps_file_order(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"sets": [str(S2), str(S1)]}))
    result = run_comparison(f)
    assert [r.name for r in result.rows] == ["paper_s2", "paper_s1"]
    assert all(r.rank is None and r.task_value is None for r in result.rows)


def test_force_and_angular_metrics_match_analysis():
    for kind in ("force", "angular"):
        result = run_comparison(S1_VS_S2, metric=kind)
        for r in result.rows:
            s = r.analysis.summary(kind)
            assert r.metric == kind
            assert r.maximum == pytest.approx(s.extrema.max, rel=1e-12)
            assert r.task_value == pytest.approx(float(s(np.array([0, 0, 1.0]))), rel=1e-12)
    # the built-in hand's angular metric reaches only the vertical axis: "singular", still ranked
    ang = run_comparison(S1_VS_S2, metric="angular")
    assert {r.status for r in ang.rows} == {"singular"}
    assert all(r.reachable_dim == 1 and r.task_value == pytest.approx(1 / 3) for r in ang.rows)
    assert [r.rank for r in ang.rows] == [1, 2]


# ---------------------------------------------------------------------- failing sets
def _failing_comparison(tmp_path):
    s1 = yaml.safe_load(S1.read_text())
    s2 = yaml.safe_load(S2.read_text())
    data = {
        "name": "mixed",
        "base": str(S1),
        "task_direction": [0, 0, 1],
        "sets": [
            str(S1),
            # the S1 contacts on a sphere lifted 150 mm: out of reach of 70 mm fingers
            {
                "name": "lifted",
                "object": {**s1["object"], "position": [0.0, 0.0, 0.20]},
                "contacts": s1["contacts"],
            },
            # S2's contacts: link 3 dips 0.534 mm into the sphere, beyond the default 0.2 mm tolerance
            {"name": "s2_contacts", "contacts": s2["contacts"], "ik_start": s2["ik_start"]},
            # an unknown link: invalid
            {"name": "typo", "contacts": [{"name": "c1", "link": "f9_tip", "point": [-0.02, 0, 0]}]},
            {"file": str(S1), "name": "s1_hard", "model": "hard_finger"},
        ],
    }
    f = tmp_path / "mixed.yaml"
    f.write_text(yaml.safe_dump(data))
    return f


def test_unreachable_and_penetrating_sets_are_reported_and_others_intact(tmp_path):
    result = run_comparison(_failing_comparison(tmp_path))
    by = {r.name: r for r in result.rows}
    assert by["lifted"].status == "unreachable"
    assert "cannot reach" in by["lifted"].reason and by["lifted"].maximum is None
    assert by["typo"].status == "invalid"
    assert "sets[3].contacts[0].link" in by["typo"].reason and "f9_tip" in by["typo"].reason
    pen = by["s2_contacts"]
    assert pen.status == "colliding" and pen.rank is None
    assert "inside the object" in pen.reason
    # independent check of the depth: closest point of segment joint3 -> tip to the sphere's centre
    a = pen.analysis
    hand = a.grasp.hand
    model, data = pin.Model(hand.model), None
    data = model.createData()
    pin.forwardKinematics(model, data, a.q)
    pin.updateFramePlacements(model, data)
    c = a.grasp.obj.position
    depths = []
    for f in ("f1", "f2", "f3"):
        p0 = data.oMi[model.getJointId(f"{f}_joint3")].translation
        p1 = data.oMf[model.getFrameId(f"{f}_tip")].translation
        d = p1 - p0
        t = np.clip((c - p0) @ d / (d @ d), 0.0, 1.0)
        depths.append(0.020 - np.linalg.norm(p0 + t * d - c))
    assert pen.penetration == pytest.approx(max(depths), abs=2e-6)
    assert max(depths) == pytest.approx(5.34e-4, abs=2e-6)
    # the feasible rows are ranked and equal to their own analyses
    refs = {
        "paper_s1": Grasp.from_file(str(S1)).analyze().velocity,
        "s1_hard": Grasp.from_file(str(S1), model="hard_finger").analyze().velocity,
    }
    values = {n: float(v(np.array([0, 0, 1.0]))) for n, v in refs.items()}
    assert [r.name for r in result.rows[:2]] == sorted(values, key=lambda n: -values[n])
    assert [r.rank for r in result.rows[:2]] == [1, 2]
    for name, value in values.items():
        assert by[name].status == "ok" and by[name].task_value == pytest.approx(value, rel=1e-12)
    # the failing rows follow in file order, unranked
    assert [r.name for r in result.rows[2:]] == ["lifted", "s2_contacts", "typo"]


def test_penetration_tolerance_accepts_s2():
    result = run_comparison(S1_VS_S2)  # the file sets 1 mm
    s2 = result.row("paper_s2")
    assert s2.status == "ok"
    assert any("0.534 mm inside the object" in w for w in s2.warnings)


def test_set_contacts_drop_base_joints_and_start_ik_from_them(tmp_path):
    s2 = yaml.safe_load(S2.read_text())
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"base": str(S1), "sets": [{"name": "s2", "contacts": s2["contacts"]}]}))
    cmp = load_comparison(f)
    data = cmp.recipes[0].data
    assert "joints" not in data and data["ik_start"] == yaml.safe_load(S1.read_text())["joints"]
    row = run_comparison(f, task_direction=[0, 0, 1]).rows[0]
    ref = Grasp.from_file(str(S2)).analyze()
    assert row.maximum == pytest.approx(ref.velocity.extrema.max, rel=1e-9)
    assert row.ik_residual is not None and row.ik_residual < 1e-6


def test_inline_base(tmp_path):
    s1 = yaml.safe_load(S1.read_text())
    s2 = yaml.safe_load(S2.read_text())
    base = {k: v for k, v in s1.items() if k not in ("name", "contacts")}
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"base": base, "sets": [{"name": "s2", "contacts": s2["contacts"]}]}))
    row = run_comparison(f, task_direction=[0, 0, 1]).rows[0]
    ref = Grasp.from_file(str(S2)).analyze()
    assert row.status == "colliding"  # S2's 0.534 mm dip, default tolerance
    assert row.task_value == pytest.approx(float(ref.velocity(np.array([0, 0, 1.0]))), rel=1e-9)
    # an error in the inline base is named as base.<field> of the comparison file
    base["object"] = {**base["object"], "shape": "cone"}
    f.write_text(yaml.safe_dump({"base": base, "sets": [{"name": "s2", "contacts": s2["contacts"]}]}))
    row = run_comparison(f).rows[0]
    assert row.status == "invalid" and f"{f}: field 'base.object.shape'" in row.reason


def test_file_with_overrides(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump({"sets": [{"file": str(S1), "name": "s1_hard", "model": "hard_finger"}]}))
    row = run_comparison(f, task_direction=[0, 0, 1]).rows[0]
    ref = Grasp.from_file(str(S1), model="hard_finger").analyze()
    assert row.name == "s1_hard" and row.analysis.model == "hard_finger"
    assert row.task_value == pytest.approx(float(ref.velocity(np.array([0, 0, 1.0]))), rel=1e-12)


# ---------------------------------------------------------------------- the Allegro comparison
def test_allegro_comparison_rows_equal_their_analyses_and_ranking_flips():
    along_x = run_comparison(ALLEGRO_SETS)
    along_z = run_comparison(ALLEGRO_SETS, task_direction=[0, 0, 1])
    assert [r.status for r in along_x.rows] == ["ok"] * 3
    assert [r.name for r in along_x.rows] == ["reach_over", "opposing_pairs", "low_wrap"]
    assert [r.name for r in along_z.rows] == ["low_wrap", "opposing_pairs", "reach_over"]
    allegro = dexmanip.load_hand("allegro_right", load_visuals=False)
    tips = ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]
    for r in along_x.rows:
        a = r.analysis
        Q = pinocchio_velocity_form(allegro, a.q, tips, a.grasp.obj.position)
        assert r.task_value == pytest.approx(1.0 / Q[0, 0], rel=1e-9)
        assert r.maximum == pytest.approx(1.0 / np.linalg.eigvalsh(Q)[0], rel=1e-9)
        assert r.ik_residual < 1e-6


# ---------------------------------------------------------------------- in-memory API
def test_compare_grasps_one_liner():
    g1, g2 = Grasp.from_file(str(S1)), Grasp.from_file(str(S2))
    result = compare_grasps([g2, g1], task_direction=[0, 0, 1])
    assert [r.name for r in result.rows] == ["paper_s1", "paper_s2"]
    from_files = run_comparison(Comparison.from_grasps([S2, S1], task_direction=[0, 0, 1]))
    for a, b in zip(result.rows, from_files.rows, strict=True):
        assert a.name == b.name and a.task_value == pytest.approx(b.task_value, rel=1e-12)


# ---------------------------------------------------------------------- output formats and CLI
def test_csv_json_markdown_carry_the_numbers():
    result = run_comparison(S1_VS_S2)
    rows = list(csv.DictReader(io.StringIO(result.render("csv"))))
    assert [r["name"] for r in rows] == ["paper_s1", "paper_s2"]
    for r, row in zip(rows, result.rows, strict=True):
        assert float(r["task_value"]) == row.task_value  # repr round-trips exactly
        assert float(r["max"]) == row.maximum and int(r["rank"]) == row.rank
    d = json.loads(result.render("json"))
    assert d["task_direction"] == [0.0, 0.0, 1.0]
    assert [r["task_value"] for r in d["rows"]] == [r.task_value for r in result.rows]
    md = result.render("markdown").splitlines()
    table = [line for line in md if line.startswith("|")]
    assert len(table) == 2 + 2 and "M_v(p_task) [m^2]" in table[0]
    assert "2.0080e-04" in table[2] and "1.4855e-04" in table[3]


def test_cli_compare_writes_csv(tmp_path):
    out = tmp_path / "out" / "cmp.csv"
    res = CliRunner().invoke(
        cli, ["compare", str(S1_VS_S2), "--task-direction", "1", "0", "0", "--format", "csv", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [r["name"] for r in rows] == ["paper_s2", "paper_s1"]
    assert float(rows[0]["task_value"]) > float(rows[1]["task_value"])


def test_cli_compare_table_and_error(tmp_path):
    res = CliRunner().invoke(cli, ["compare", str(S1_VS_S2), "--metric", "force"])
    assert res.exit_code == 0, res.output
    assert "M_f(p_task) [m^-2]" in res.output and "paper_s1" in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"sets": [str(S1)], "metrc": "force"}))
    res = CliRunner().invoke(cli, ["compare", str(bad)])
    assert res.exit_code == 2
    assert res.output.count("\n") == 1 and "field 'metrc'" in res.output and "unknown key" in res.output


# ---------------------------------------------------------------------- validation of the file
@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"sets": []}, "sets", "at least 1"),
        ({"metric": "speed", "sets": ["x.yaml"]}, "metric", "velocity"),
        ({"task_direction": [0, 0, 0], "sets": [str(S1)]}, "task_direction", "zero length"),
        ({"task_direction": [0, 1], "sets": [str(S1)]}, "task_direction", "3 numbers"),
        ({"sets": [str(S1), {"name": "a", "contact": []}]}, "sets[1].contact", "unknown key"),
        ({"sets": ["missing.yaml"]}, "sets[0].file", "not found"),
        ({"sets": [{"name": "no_base", "contacts": []}]}, "sets[0]", "needs `file`"),
        ({"sets": [str(S1), {"file": str(S1)}]}, "sets[1].name", "used twice"),
        ({"sets": [42]}, "sets[0]", "grasp file path or a mapping"),
        ({"base": "nope.yaml", "sets": [str(S1)]}, "base", "not found"),
        ({"penetration_tolerance": -1, "sets": [str(S1)]}, "penetration_tolerance", ">= 0"),
    ],
)
def test_comparison_file_errors_name_the_field(tmp_path, data, field, words):
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(GraspSpecError) as info:
        load_comparison(f)
    assert info.value.field == field
    assert info.value.path == str(f)
    assert words in str(info.value)


def test_invalid_merged_field_names_the_set_in_its_row(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(
        yaml.safe_dump(
            {
                "base": str(S1),
                "sets": [{"name": "short", "contacts": [{"name": "c1", "link": "f1_tip", "point": [0.0, 0.02]}]}],
            }
        )
    )
    row = run_comparison(f).rows[0]
    assert row.status == "invalid"
    assert str(f) in row.reason and "sets[0].contacts[0].point" in row.reason
    # an error in a field inherited from the base file names the base file
    s1 = yaml.safe_load(S1.read_text())
    s1["object"]["radius"] = -1.0
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump(s1))
    f.write_text(yaml.safe_dump({"base": str(base), "sets": [{"name": "x", "contacts": s1["contacts"]}]}))
    row = run_comparison(f).rows[0]
    assert row.status == "invalid" and f"{base}: field 'object.radius'" in row.reason


def test_unreadable_set_file_is_an_invalid_row(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("hand: [unclosed\n")
    cmp_file = tmp_path / "cmp.yaml"
    cmp_file.write_text(yaml.safe_dump({"sets": [str(S1), "broken.yaml"], "task_direction": [0, 0, 1]}))
    result = run_comparison(str(cmp_file))
    rows = {r.name: r for r in result.rows}
    assert rows["paper_s1"].status == "ok" and rows["paper_s1"].rank == 1
    assert rows["broken"].status == "invalid" and "not valid YAML" in rows["broken"].reason


def test_object_resting_on_the_palm_is_not_a_finger_collision(three_finger):
    from dexmanip.collision import finger_clearances
    from dexmanip.objects import GraspedObject

    q = three_finger.q_from_fingers(S1_JOINTS)
    obj = GraspedObject.sphere(0.003, [0.0, 0.0, 0.002])  # in the palm, between the finger bases
    assert all(c.clearance > 0 for c in finger_clearances(three_finger, obj, q))
