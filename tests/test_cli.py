"""The command line (dexmanip.cli): reports, JSON, the shared flags, outputs, one-line errors with exit code 2."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import S1_FILE, S1_VS_S2_FILE, S2_FILE, small_sweep

from dexmanip import analyze, load_grasp
from dexmanip.cli import COUPLINGS, FORMATS, METRICS, MODELS, cli
from dexmanip.vocabulary import ContactModel, Coupling, Metric, OutputFormat

S1 = str(S1_FILE)
S2 = str(S2_FILE)


@pytest.fixture()
def runner():
    return CliRunner()


def test_cli_choices_are_the_vocabulary():
    assert list(MODELS) == ContactModel.choices()
    assert list(COUPLINGS) == Coupling.choices()
    assert list(METRICS) == Metric.choices()
    assert list(FORMATS) == OutputFormat.choices()


def test_cli_budgets_and_table_formats_are_the_librarys():
    from dexmanip.cli import common
    from dexmanip.io.optimizations import MAX_WORK
    from dexmanip.io.studies import MAX_DESIGNS
    from dexmanip.io.sweeps import MAX_IK_RESTARTS
    from dexmanip.io.tables import TABLE_FORMATS
    from dexmanip.studies.sweep import MAX_CANDIDATES

    assert common.TABLES == TABLE_FORMATS
    assert (common.MAX_CANDIDATES, common.MAX_IK_RESTARTS, common.MAX_DESIGNS, common.MAX_WORK) == (
        MAX_CANDIDATES,
        MAX_IK_RESTARTS,
        MAX_DESIGNS,
        MAX_WORK,
    )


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
    # --format json is the same document
    same = runner.invoke(cli, ["analyze", S1, "--format", "json"])
    assert same.exit_code == 0 and json.loads(same.output) == d


def test_analyze_json_standard_model_has_G_J_Q(runner):
    res = runner.invoke(cli, ["analyze", S1, "--json", "--model", "hard_finger", "--coupling", "free"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["model"] == "hard_finger" and d["coupling"] == "free"
    assert len(d["G"]) == 6 and len(d["G"][0]) == 9
    assert len(d["J"]) == 9 and len(d["J"][0]) == 9
    assert len(d["Q"]) == 6 and len(d["Q"][0]) == 6
    ref = analyze(load_grasp(S1, model="hard_finger"), coupling="free")
    assert d["velocity"]["max"] == pytest.approx(ref.velocity.extrema.max, rel=1e-12)


def test_analyze_s2_reports_ik_residuals(runner):
    res = runner.invoke(cli, ["analyze", S2, "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert all(c["ik_residual"] is not None and c["ik_residual"] < 1e-9 for c in d["contacts"])


def test_metric_along_direction(runner):
    res = runner.invoke(cli, ["metric", S1, "--task-direction", "0", "0", "5"])
    assert res.exit_code == 0, res.output
    assert "M_v(p) = 2.0080e-04 m^2  (100.0% of the best axis)" in res.output
    assert "M_w(k) = 3.3333e-01 dimensionless" in res.output
    alias = runner.invoke(cli, ["metric", S1, "--direction", "0", "0", "5"])
    assert alias.exit_code == 0 and alias.output == res.output


def test_metric_csv_and_json_carry_the_numbers(runner):
    ref = analyze(load_grasp(S1))
    p = [0.6, 0.0, 0.8]
    res = runner.invoke(cli, ["metric", S1, "--task-direction", "3", "0", "4", "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = {r["metric"]: r for r in csv.DictReader(io.StringIO(res.output))}
    assert set(rows) == {"velocity", "angular", "force"}
    for kind, r in rows.items():
        assert float(r["value"]) == pytest.approx(float(ref.metric(kind, p)), rel=1e-12)
        assert r["units"] == Metric(kind).units
        assert [float(r[f"direction_{a}"]) for a in "xyz"] == pytest.approx(p)
    res = runner.invoke(cli, ["metric", S1, "--task-direction", "3", "0", "4", "--format", "json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert [r["metric"] for r in d] == ["velocity", "angular", "force"]
    assert d[0]["value"] == pytest.approx(float(ref.metric("velocity", p)), rel=1e-12)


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


def test_output_file_is_written_and_never_over_an_input_or_a_user_file(runner, tmp_path):
    out = tmp_path / "s1.json"
    res = runner.invoke(cli, ["analyze", S1, "--json", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["velocity"]["max"] == pytest.approx(2.0080e-4, rel=1e-4)
    before = out.read_text()
    res = runner.invoke(cli, ["analyze", S1, "-o", str(out)])  # exists: refused without --force
    assert res.exit_code == 2 and "the file exists; pass --force" in res.output
    assert out.read_text() == before
    res = runner.invoke(cli, ["analyze", S1, "--output", str(out), "--force"])
    assert res.exit_code == 0 and out.read_text().startswith("Grasp 'paper_s1'")
    # the input itself is refused even with --force
    copy = tmp_path / "g.yaml"
    copy.write_text(S1_FILE.read_text())
    res = runner.invoke(cli, ["metric", str(copy), "--direction", "0", "0", "1", "-o", str(copy), "--force"])
    assert res.exit_code == 2 and "it is an input of this run" in res.output
    assert copy.read_text() == S1_FILE.read_text()


def test_info_text_and_json(runner):
    res = runner.invoke(cli, ["info", "three_finger"])
    assert res.exit_code == 0, res.output
    assert "fingers (3):" in res.output and "tip frame f1_tip" in res.output
    res = runner.invoke(cli, ["info", "three_finger", "--json", "--arg", "l2=0.04"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["source"] == "three_finger" and d["n_q"] == 9
    assert [f["name"] for f in d["fingers"]] == ["f1", "f2", "f3"]
    res = runner.invoke(cli, ["info", "three_finger", "--arg", "l2"])
    assert res.exit_code != 0 and "expected NAME=VALUE" in res.output


def test_reproduce_writes_json(runner, tmp_path):
    out = tmp_path / "repro.json"
    res = runner.invoke(cli, ["reproduce", "-o", str(out), "--format", "markdown"])
    assert res.exit_code == 0, res.output
    assert "| S1 | max M_Cv [m^2] | 4.2440e-04 | 2.0080e-04 |" in res.output
    d = json.loads(out.read_text())
    assert d["numbers"]["S1_Mv_max"] == pytest.approx(2.0080e-4, rel=1e-4)
    # a file named with -o is the user's: not overwritten without --force
    res = runner.invoke(cli, ["reproduce", "-o", str(out), "--format", "json"])
    assert res.exit_code == 2 and "the file exists; pass --force" in res.output
    assert json.loads(out.read_text()) == d
    res = runner.invoke(cli, ["reproduce", "-o", str(out), "--format", "json", "--force"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["numbers"] == d["numbers"] == json.loads(out.read_text())["numbers"]


def test_reproduce_writes_its_own_json_under_out_by_default(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # out/ is relative to the working directory
    for _ in range(2):  # its own file: rewritten freely
        res = runner.invoke(cli, ["reproduce", "--format", "json"])
        assert res.exit_code == 0, res.output
        assert "JSON written to out/reproduction.json" in res.stderr
    written = tmp_path / "out" / "reproduction.json"
    assert json.loads(written.read_text()) == json.loads(res.stdout)
    assert json.loads(res.stdout)["numbers"]["S1_Mv_max"] == pytest.approx(2.0080e-4, rel=1e-4)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["out", "reproduction.json"]


def test_compare_writes_csv(runner, tmp_path):
    out = tmp_path / "cmp.csv"
    res = runner.invoke(
        cli, ["compare", str(S1_VS_S2_FILE), "--task-direction", "1", "0", "0", "--format", "csv", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert [r["name"] for r in rows] == ["paper_s2", "paper_s1"]
    assert float(rows[0]["task_value"]) > float(rows[1]["task_value"])
    assert [r["rank"] for r in rows] == ["1", "2"]
    # grasp quality (friction 0.5): S2's contacts sit 30 deg above the equator, so every inward normal points
    # 30 deg down, steeper than the cones' half-angle atan(0.5) = 26.6 deg: no force pushes the ball up
    s2 = load_grasp(S2_FILE)
    elevations = [np.arcsin(c.p_object[2] / s2.obj.radius) for c in s2.contacts]
    assert elevations == pytest.approx([np.pi / 6] * 3, abs=1e-12) and min(elevations) > np.arctan(0.5)
    assert [r["force_closure"] for r in rows] == ["false", "true"]
    assert float(rows[0]["epsilon"]) < 0 < float(rows[1]["epsilon"])
    for r in rows:
        q = analyze(load_grasp(S2_FILE if r["name"] == "paper_s2" else S1_FILE)).quality
        assert float(r["epsilon"]) == pytest.approx(q.epsilon, rel=1e-12)
    table = runner.invoke(cli, ["compare", str(S1_VS_S2_FILE), "--task-direction", "1", "0", "0"]).output
    header = next(line for line in table.splitlines() if line.startswith("rank"))
    assert "closure, epsilon" in header and "no, -0.0762" in table and "yes, 0.269" in table


def test_compare_table_and_error(runner, tmp_path):
    res = runner.invoke(cli, ["compare", str(S1_VS_S2_FILE), "--metric", "force"])
    assert res.exit_code == 0, res.output
    assert "M_f(p_task) [m^-2]" in res.output and "paper_s1" in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"sets": [S1], "metrc": "force"}))
    res = runner.invoke(cli, ["compare", str(bad)])
    assert res.exit_code == 2
    assert res.output.count("\n") == 1 and "field 'metrc'" in res.output and "unknown key" in res.output


def test_compare_markdown_and_json(runner):
    md = runner.invoke(cli, ["compare", str(S1_VS_S2_FILE), "--format", "markdown"])
    assert md.exit_code == 0, md.output
    table = [line for line in md.output.splitlines() if line.startswith("|")]
    assert len(table) == 4 and "M_v(p_task) [m^2]" in table[0]
    js = runner.invoke(cli, ["compare", str(S1_VS_S2_FILE), "--format", "json"])
    assert js.exit_code == 0, js.output
    d = json.loads(js.output)
    assert d["task_direction"] == [0.0, 0.0, 1.0]
    assert [r["name"] for r in d["rows"]] == ["paper_s1", "paper_s2"]
    assert d["rows"][0]["task_value"] == pytest.approx(2.0080e-4, rel=1e-4)


def test_help_lists_the_shared_flags(runner):
    for command, flags in {
        "analyze": ("--model", "--coupling", "--format", "--output", "--force", "--package-dir"),
        "metric": ("--task-direction", "--direction", "--format", "--output"),
        "compare": ("--task-direction", "--metric", "--coupling", "--format", "--output", "--force"),
        "sweep": ("--out-dir", "--table", "--max-candidates", "--max-ik-restarts", "--format", "--force"),
        "plot": ("--output", "--max-grid-points", "--force"),
        "view": ("--output", "--html", "--force"),
    }.items():
        res = runner.invoke(cli, [command, "--help"])
        assert res.exit_code == 0, res.output
        for flag in flags:
            assert flag in res.output, (command, flag)


def test_sweep_writes_its_folder_and_the_top_file_analyses(runner, tmp_path):
    path = small_sweep(tmp_path)
    out = tmp_path / "out"
    res = runner.invoke(cli, ["sweep", str(path), "-o", str(out), "--top-k", "2", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "evaluated 64 candidates" in res.output and "best score" in res.output
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["candidates.parquet", "small_top01.yaml", "small_top02.yaml", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    res = runner.invoke(cli, ["analyze", str(out / "small_top01.yaml"), "--json"])
    assert res.exit_code == 0, res.output
    top = json.loads(res.output)
    ref = analyze(load_grasp(out / "small_top01.yaml"))
    assert top["velocity"]["max"] == pytest.approx(ref.velocity.extrema.max, rel=1e-12)
    assert min(float(ref.velocity([0, 0, 1])), float(ref.velocity([1, 0, 0]))) == pytest.approx(
        summary["best_score"], rel=1e-10
    )


def test_sweep_flags_replace_the_files_fields(runner, tmp_path):
    path = small_sweep(tmp_path)
    out = tmp_path / "csv"
    res = runner.invoke(
        cli,
        [
            *("sweep", str(path), "--out-dir", str(out), "--task-direction", "0", "1", "0", "--table", "csv"),
            *("--no-progress", "--format", "json", "--metric", "force", "--seed", "3"),
        ],
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["task_directions"] == [[0.0, 1.0, 0.0]] and d["metric"] == "force" and d["units"] == "m^-2"
    assert str(out / "candidates.csv") in d["files"]
    with (out / "candidates.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 64 and sum(r["status"] == "ok" for r in rows) == d["ok"]
    res = runner.invoke(cli, ["sweep", str(path), "-o", str(tmp_path / "small"), "--max-candidates", "10"])
    assert res.exit_code == 2 and "64 candidates exceed the budget of 10" in res.output
    res = runner.invoke(cli, ["sweep", str(small_sweep(tmp_path, ik_restarts=9)), "--max-ik-restarts", "8"])
    assert res.exit_code == 2 and "9 exceeds the budget of 8" in res.output


def test_place_refuses_given_joints_that_break_a_coupling(tmp_path):
    """Shadow's J1 follows J2 (an MJCF equality): setting J1 alone is an error, not silently replaced."""
    from conftest import MODELS as MODEL_DIR

    hand = MODEL_DIR / "hands" / "shadow_hand"
    args = [
        "place",
        str(hand / "right_hand.xml"),
        "--posture",
        "grasp hard",
        "--keyframes",
        str(hand / "keyframes.xml"),
    ]
    out = tmp_path / "g.yaml"
    bad = ["--joints", "rh_FFJ1=0.5", "--joints", "rh_FFJ2=0.3"]
    res = CliRunner().invoke(cli, [*args, *bad, "-o", str(out)])
    assert res.exit_code == 2 and not out.exists()
    # J1 = J2: two values that disagree break the coupling between themselves (0.2 rad apart, 0.1 each)
    assert "--joints rh_FFJ1=0.5 rh_FFJ2=0.3 break the hand's couplings by 0.1 rad between themselves" in res.output
    one = CliRunner().invoke(cli, [*args, "--joints", "rh_FFJ1=0.5", "-o", str(out)])
    assert one.exit_code == 0, one.output  # a follower alone moves its leader
    out.unlink()
    both = CliRunner().invoke(cli, [*args, "--joints", "rh_ffdistal=0,0,0,0.5,0.5,0.5", "-o", str(out)])
    assert both.exit_code == 0, both.output  # J1 = J2 given together hold the coupling
    placed = load_grasp(out)
    assert np.abs(placed.hand.coupling_map.residual(placed.q)).max() < 1e-9
    out.unlink()
    ok = CliRunner().invoke(cli, [*args, "-o", str(out)])
    assert ok.exit_code == 0, ok.output
    header = " ".join(line[2:] for line in out.read_text().splitlines() if line.startswith("# "))
    assert "--keyframes" in header.split("`")[1]  # the header repeats the whole command (wrapped in comment lines)


def test_a_sweep_with_no_ok_candidate_says_why_on_the_console(tmp_path):
    file = tmp_path / "none.yaml"
    file.write_text(
        f"name: none\nbase: {S1_FILE}\ntask_direction: [0, 0, 1]\nregions:\n"
        "  c1: {azimuth_deg: [0.0, 20.0], elevation_deg: [-10.0, 10.0], grid: [2, 2]}\n"
    )
    res = CliRunner().invoke(cli, ["sweep", str(file), "-o", str(tmp_path / "out"), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "no candidate is ok: 0 of 4 unreachable, 4 colliding; e.g. candidate 0: finger 'f1'" in res.output
    as_csv = CliRunner().invoke(
        cli, ["sweep", str(file), "-o", str(tmp_path / "out"), "--no-progress", "--force", "--format", "csv"]
    )
    assert as_csv.exit_code == 0, as_csv.output
    (header,) = list(csv.reader(io.StringIO(as_csv.output)))  # the header, even with no row
    assert header[:6] == ["rank", "candidate", "score [m^2]", "max M_v", "max axis (world)", "isotropy"]
    assert header[6:] == [f"c{i} (az, el) [deg]" for i in (1, 2, 3)]


def test_place_that_cannot_touch_the_fitted_object_says_what_to_try(tmp_path, monkeypatch):
    import dexmanip.placement as placement
    from dexmanip.errors import UnreachableContact

    def unreachable(*args, **kwargs):  # a hand whose pads cannot all touch the fitted box
        raise UnreachableContact("f3 (link f3_tip)", [0.027, -0.04, 0.019], 1e-5, 1e-6)

    monkeypatch.setattr(placement, "place_object", unreachable)
    res = CliRunner().invoke(
        cli, ["place", "three_finger", "--posture", "mid", "--object", "box", "-o", str(tmp_path / "g.yaml")]
    )
    assert res.exit_code == 2 and not (tmp_path / "g.yaml").exists()
    assert "the fingertips cannot all touch a box fitted through them near this posture; try --object sphere" in (
        res.output
    )


def test_sweep_and_study_print_csv_markdown_and_json(runner, tmp_path):
    """--format on the commands that write folders: csv is the ranked table alone (one CSV on stdout),
    markdown the report with a Markdown table, json the summary; the rows are the summary's."""
    path = small_sweep(tmp_path)
    out = tmp_path / "sweep"
    base = ["sweep", str(path), "-o", str(out), "--top-k", "3", "--no-progress", "--force"]
    res = runner.invoke(cli, [*base, "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.output)))
    summary = json.loads((out / "summary.json").read_text())
    assert [r["rank"] for r in rows] == ["1", "2", "3"]
    assert [int(r["candidate"]) for r in rows] == [t["candidate"] for t in summary["top"]]
    assert [float(r["score [m^2]"]) for r in rows] == pytest.approx([t["score"] for t in summary["top"]], rel=1e-4)
    md = runner.invoke(cli, [*base, "--format", "markdown"])
    assert md.exit_code == 0, md.output
    table = [line for line in md.output.splitlines() if line.startswith("|")]
    assert len(table) == 2 + 3 and table[0].startswith("| rank | candidate | score [m^2] |")
    assert "evaluated 64 candidates" in md.output

    study = tmp_path / "study.yaml"
    regions = {
        "c1": {"azimuth_deg": [170.0, 190.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
        "c2": {"azimuth_deg": [290.0, 310.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
    }
    study.write_text(
        yaml.safe_dump(
            {
                "name": "study",
                "base": {
                    "sweep": {"base": str(S1_FILE), "task_direction": [1, 0, 0], "ik_restarts": 0, "regions": regions}
                },
                "top_k": 2,
                "variables": {"l2": {"values": [0.025, 0.030], "units": "m"}},
            }
        )
    )
    args = ["study", str(study), "-o", str(tmp_path / "study"), "--workers", "0", "--no-progress", "--force"]
    res = runner.invoke(cli, [*args, "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.output)))
    top = json.loads(runner.invoke(cli, [*args, "--format", "json"]).output)["top"]
    assert [int(r["design"]) for r in rows] == [t["design"] for t in top]
    assert [float(r["l2 [m]"]) for r in rows] == [t["variables"]["l2"] for t in top]
    assert [float(r["objective M_v [m^2]"]) for r in rows] == pytest.approx([t["objective"] for t in top], rel=1e-4)
    md = runner.invoke(cli, [*args, "--format", "markdown"]).output
    assert "| rank | design | l2 [m] | objective M_v [m^2] |" in md
    # off a terminal (here) the study shows no bar and no cluster line, as sweep and optimize
    quiet = runner.invoke(cli, [a for a in args if a != "--no-progress"])
    assert quiet.exit_code == 0 and "design/s" not in quiet.output and "%|" not in quiet.output, quiet.output


def test_compare_csv_is_one_record_per_set(runner):
    res = runner.invoke(cli, ["compare", str(S1_VS_S2_FILE), "--format", "csv"])
    assert res.exit_code == 0, res.output
    assert res.output.endswith("\n") and not res.output.endswith("\n\n")  # no empty last record
    rows = list(csv.reader(io.StringIO(res.output)))
    assert len(rows) == 1 + 2 and all(rows)


def test_no_output_goes_over_a_model_file_the_command_read(runner, tmp_path):
    """-o over the hand model of the grasp (xacro or MJCF, named by the grasp file, not on the command line)
    is refused even with --force: every file a command reads is an input."""
    import shutil

    hands = Path(__file__).resolve().parent.parent / "models"
    xacro = tmp_path / "hand.urdf.xacro"
    shutil.copyfile(hands / "three_finger_hand.urdf.xacro", xacro)
    grasp = tmp_path / "g.yaml"
    data = yaml.safe_load(S1_FILE.read_text())
    grasp.write_text(yaml.safe_dump({**data, "hand": "hand.urdf.xacro"}))
    shutil.copytree(hands / "hands" / "wonik_allegro", tmp_path / "allegro")
    mjcf = tmp_path / "allegro" / "right_hand.xml"
    allegro = tmp_path / "allegro.yaml"
    data = yaml.safe_load((hands / "grasps" / "menagerie_allegro_sphere.yaml").read_text())
    allegro.write_text(yaml.safe_dump({**data, "hand": "allegro/right_hand.xml"}))
    before = {p: p.read_bytes() for p in (xacro, mjcf)}
    for args, model in (
        (["analyze", str(grasp)], xacro),
        (["metric", str(grasp), "--task-direction", "1", "0", "0"], xacro),
        (["compare", str(grasp), str(allegro)], mjcf),
    ):
        res = runner.invoke(cli, [*args, "-o", str(model), "--force"])
        assert res.exit_code == 2, (args, res.output)
        assert f"it is an input of this run ({model})" in res.output, res.output
    assert {p: p.read_bytes() for p in before} == before


@pytest.mark.parametrize(
    ("joints", "words"),
    [
        (["f1="], "the values must be numbers"),
        (["f1=a,b,c"], "the values must be numbers"),
        (["f1_joint2=1,2"], "'f1_joint2' is a joint, not a finger: it takes one value"),
        (["f1=0,0.5,1", "f1=0,0.5,1"], "'f1' is given twice"),
        (["f1_joint2=5"], "joint outside its limits: f1_joint2 = 5 not in [-1.5708, 1.5708]"),
        (["f1_joint2=1.6"], "joint outside its limits: f1_joint2 = 1.6 not in [-1.5708, 1.5708]"),
    ],
)
def test_place_refuses_bad_joints_in_one_line(runner, tmp_path, joints, words):
    """--joints values are numbers within the limits (a grasp file's rule); before, text gave a traceback
    and 5 rad was silently wrapped to 5 - 2 pi."""
    args = ["place", "three_finger", "-o", str(tmp_path / "g.yaml")]
    for j in joints:
        args += ["--joints", j]
    res = runner.invoke(cli, args)
    assert res.exit_code == 2, res.output
    assert words in res.output and "Traceback" not in res.output
    assert not (tmp_path / "g.yaml").exists()


def test_analyze_prints_csv_and_markdown(runner):
    """--format csv: one row per metric at full precision (the JSON's numbers); markdown: a table of them."""
    data = json.loads(runner.invoke(cli, ["analyze", str(S2_FILE), "--format", "json"]).output)
    res = runner.invoke(cli, ["analyze", str(S2_FILE), "--format", "csv"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.output)))
    assert [r["metric"] for r in rows] == ["velocity", "angular", "force"]
    for r in rows:
        d = data[r["metric"]]
        assert float(r["max"]) == d["max"] and float(r["min"]) == d["min"]  # full precision: equal
        assert [float(r[f"max_axis_{c}"]) for c in "xyz"] == d["max_axis"]
        assert int(r["reachable_dim"]) == d["reachable_dim"]
    md = runner.invoke(cli, ["analyze", str(S2_FILE), "--format", "markdown"]).output
    table = [line for line in md.splitlines() if line.startswith("|")]
    assert len(table) == 2 + 3 and "| velocity | M_v | m^2 | 3 | 1.4855e-04 |" in md
    assert "force closure" in md


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["analyze", "models/sweeps/paper_s1_contacts.yaml"], "this is a sweep or optimisation file (it has `regions`"),
        (["compare", "models/sweeps/paper_s1_contacts.yaml"], "run `dexmanip sweep models/sweeps/paper_s1_contacts"),
        (["metric", "models/comparisons/paper_s1_vs_s2.yaml", "--task-direction", "1", "0", "0"], "a comparison file"),
        (["compare", "models/comparisons/paper_s1_vs_s2.yaml", "models/grasps/paper_s1.yaml"], "is compared alone"),
        (["sweep", "models/grasps/paper_s1.yaml"], "this is a grasp file (it has `hand`), not a sweep file"),
        (["optimize", "models/grasps/paper_s1.yaml"], "not an optimisation file; run `dexmanip analyze"),
        (["study", "models/grasps/paper_s1.yaml"], "not a study file"),
    ],
)
def test_a_file_of_another_kind_says_which_command_reads_it(runner, args, words, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    res = runner.invoke(cli, args)
    assert res.exit_code == 2, res.output
    assert words in res.output, res.output


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--fingers", ""], "no finger chosen"),
        (["--fingers", "f1,f1,f2"], "finger(s) 'f1' given twice"),
        (["--posture", "grasp hard"], "or a keyframe name with --keyframes FILE"),
        (["--keyframes", "README.md", "--posture", "x"], "expected an MJCF .xml file"),
        (["--fingers", "f1,f2", "--object", "box"], "a box is fitted through the pads of 3 fingers or more"),
    ],
)
def test_place_input_errors_say_what_to_give(runner, tmp_path, monkeypatch, extra, words):
    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    res = runner.invoke(cli, ["place", "three_finger", *extra, "-o", str(tmp_path / "g.yaml")])
    assert res.exit_code == 2 and words in res.output, res.output


def test_an_unknown_keyframe_lists_the_files_keyframes(runner, tmp_path):
    hand = Path(__file__).resolve().parent.parent / "models" / "hands" / "shadow_hand"
    res = runner.invoke(
        cli,
        ["place", str(hand / "right_hand.xml"), "--keyframes", str(hand / "keyframes.xml"), "--posture", "nope",
         "-o", str(tmp_path / "g.yaml")],
    )  # fmt: skip
    assert res.exit_code == 2 and "'scissors'" in res.output and "'open hand'" in res.output, res.output


def test_no_output_goes_over_a_xacro_include(runner, tmp_path):
    """A file the xacro includes is read by xacro itself: it is an input too."""
    text = (Path(__file__).resolve().parent.parent / "models" / "three_finger_hand.urdf.xacro").read_text()
    tag = '<robot name="three_finger_hand" xmlns:xacro="http://www.ros.org/wiki/xacro">'
    assert tag in text
    (tmp_path / "hand.urdf.xacro").write_text(text.replace(tag, tag + '\n  <xacro:include filename="props.xacro"/>'))
    props = tmp_path / "props.xacro"
    props.write_text(
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="unused" value="1"/></robot>'
    )
    grasp = tmp_path / "g.yaml"
    grasp.write_text(yaml.safe_dump({**yaml.safe_load(S1_FILE.read_text()), "hand": "hand.urdf.xacro"}))
    before = props.read_bytes()
    res = runner.invoke(cli, ["analyze", str(grasp), "-o", str(props), "--force"])
    assert res.exit_code == 2 and f"it is an input of this run ({props})" in res.output, res.output
    assert props.read_bytes() == before


def test_compare_of_several_files_keeps_an_unreadable_one_as_a_row(runner, tmp_path):
    res = runner.invoke(cli, ["compare", str(S1_FILE), str(tmp_path / "missing.yaml")])
    assert res.exit_code == 0, res.output
    assert "invalid" in res.output and "missing.yaml" in res.output and "paper_s1" in res.output


@pytest.mark.parametrize("command", ["compare", "sweep", "optimize"])
@pytest.mark.parametrize("direction", [["nan", "0", "1"], ["0", "0", "0"], ["inf", "0", "0"]])
def test_a_bad_task_direction_on_the_command_line_names_the_flag(runner, tmp_path, monkeypatch, command, direction):
    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    files = {
        "compare": "models/comparisons/paper_s1_vs_s2.yaml",
        "sweep": "models/sweeps/paper_s1_contacts.yaml",
        "optimize": "models/optimizations/three_finger_push_x.yaml",
    }
    extra = [] if command == "compare" else ["-o", str(tmp_path / "out")]
    res = runner.invoke(cli, [command, files[command], "--task-direction", *direction, *extra])
    assert res.exit_code == 2 and "Invalid value for '--task-direction'" in res.output
    assert "expected 3 finite numbers, not all zero" in res.output and not (tmp_path / "out").exists()


def test_a_budget_exceeded_by_a_flag_names_the_flag(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    res = runner.invoke(
        cli, ["optimize", "models/optimizations/three_finger_push_x.yaml", "--starts", "1000", "-o", str(tmp_path)]
    )
    assert res.exit_code == 2 and "--starts 1000 (given on the command line) exceeds the budget of 64" in res.output


def test_view_output_must_be_html(runner, tmp_path):
    res = runner.invoke(cli, ["view", str(S1_FILE), "-o", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "the view is one standalone HTML file; name it .html" in res.output
    assert not (tmp_path / "x.png").exists()


def test_compare_honours_the_files_coupling_and_the_flag_overrides_it(runner, tmp_path):
    """A comparison file saying ``coupling: free`` gets free-coupling numbers (the CLI passed its default, pure)."""
    file = tmp_path / "free.yaml"
    sets = [{"name": "s1_hard", "file": str(S1_FILE), "model": "hard_finger"}]
    file.write_text(
        yaml.safe_dump({"metric": "velocity", "task_direction": [1.0, 0.0, 0.0], "coupling": "free", "sets": sets})
    )
    grasp = load_grasp(S1_FILE, model="hard_finger")
    want = {c: float(analyze(grasp, coupling=c).metric("velocity", [1.0, 0.0, 0.0])) for c in ("pure", "free")}
    assert want["free"] > 1.03 * want["pure"]  # the couplings differ here (1.430e-4 and 1.360e-4 m^2)
    for flag, coupling in (([], "free"), (["--coupling", "pure"], "pure"), (["--coupling", "free"], "free")):
        res = runner.invoke(cli, ["compare", str(file), "--format", "json", *flag])
        assert res.exit_code == 0, res.output
        assert json.loads(res.output)["rows"][0]["task_value"] == pytest.approx(want[coupling], rel=1e-12), flag


def _sensor_tipped_urdf() -> str:
    """Two 2-joint fingers facing each other whose tips are named like sensors (f1_sensor_pad, f2_sensor_pad)."""
    ball = '<collision><geometry><sphere radius="0.005"/></geometry></collision>'
    links, joints = ['<link name="palm"/>'], []
    for i, (x, axis) in enumerate(((-0.03, "0 1 0"), (0.03, "0 -1 0")), start=1):
        links += [f'<link name="f{i}_a"/>', f'<link name="f{i}_b"/>', f'<link name="f{i}_sensor_pad">{ball}</link>']
        for name, parent, child, xyz in (
            (f"f{i}_j1", "palm", f"f{i}_a", f"{x} 0 0"),
            (f"f{i}_j2", f"f{i}_a", f"f{i}_b", "0 0 0.04"),
        ):
            joints.append(
                f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>'
                "</joint>"
            )
        joints.append(
            f'<joint name="f{i}_pad" type="fixed"><parent link="f{i}_b"/><child link="f{i}_sensor_pad"/>'
            '<origin xyz="0 0 0.04"/></joint>'
        )
    return f'<robot name="sensor_tips">{"".join(links + joints)}</robot>'


def test_info_and_place_take_the_tip_frames_when_none_is_found(runner, tmp_path):
    urdf = tmp_path / "gripper.urdf"
    urdf.write_text(_sensor_tipped_urdf())
    res = runner.invoke(cli, ["info", str(urdf)])
    assert res.exit_code == 2
    assert len(res.output.strip().splitlines()) == 1
    assert (
        "no finger found" in res.output and "f1_sensor_pad, f2_sensor_pad" in res.output and "--fingers" in res.output
    )
    tips = "f1_sensor_pad,f2_sensor_pad"
    res = runner.invoke(cli, ["info", str(urdf), "--fingers", tips, "--json"])
    assert res.exit_code == 0, res.output
    fingers = json.loads(res.output)["fingers"]
    assert [(f["tip_link"], f["joints"]) for f in fingers] == [
        ("f1_sensor_pad", ["f1_j1", "f1_j2"]),
        ("f2_sensor_pad", ["f2_j1", "f2_j2"]),
    ]
    out = tmp_path / "grasp.yaml"
    res = runner.invoke(cli, ["place", str(urdf), "--fingers", tips, "--posture", "neutral", "-o", str(out)])
    assert res.exit_code == 0, res.output
    data = yaml.safe_load(out.read_text())
    assert data["fingers"] == {"f1_sensor_pad": "f1_sensor_pad", "f2_sensor_pad": "f2_sensor_pad"}
    assert [c["link"] for c in data["contacts"]] == ["f1_sensor_pad", "f2_sensor_pad"]
    res = runner.invoke(cli, ["analyze", str(out), "--format", "json"])  # the file names its fingers: it reads back
    assert res.exit_code == 0, res.output
    assert len(json.loads(res.output)["contacts"]) == 2


def test_place_fingers_by_name_still_choose_which_touch(runner, tmp_path):
    out = tmp_path / "pinch.yaml"
    res = runner.invoke(cli, ["place", "allegro_right", "--fingers", "index,link_15.0_tip", "-o", str(out)])
    assert res.exit_code == 0, res.output
    data = yaml.safe_load(out.read_text())
    assert [c["link"] for c in data["contacts"]] == ["link_3.0_tip", "link_15.0_tip"]
    assert "fingers" not in data  # the hand's own four fingers; two of them touch
