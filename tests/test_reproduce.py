"""The reproduction report hides no difference and explains each one."""

from __future__ import annotations

import json

import pytest

from dexmanip.reproduce import ERRATA, reproduce_paper


@pytest.fixture(scope="module")
def rep():
    return reproduce_paper()


def test_every_difference_names_an_erratum(rep):
    for row in rep.rows:
        if not row.agrees:
            cited = [e.strip() for e in row.erratum.split(",")]
            assert cited and all(e in ERRATA for e in cited), row


def test_numbers(rep):
    n = rep.numbers
    assert n["S1_Mv_max"] == pytest.approx(2.0080e-4, rel=1e-4)
    assert n["S1_Mw_z"] == pytest.approx(1 / 3)
    assert n["S1_Mw_y"] == 0.0
    assert n["S1_Mw_reachable_dim"] == 1
    # the plain pseudo-inverse spreads 1/3 .. 4/3 over the y-z plane (paper-notes)
    assert n["S1_Mw_plain_pinv_min_yz"] == pytest.approx(1 / 3, rel=1e-9)
    assert n["S1_Mw_plain_pinv_max_yz"] == pytest.approx(4 / 3, rel=1e-9)
    # paper-notes S2: "the printed contact (-r, 0, r/2) lies 2.36 mm outside the sphere"
    assert n["S2_printed_contact_off_surface_m"] == pytest.approx(2.36e-3, abs=5e-6)
    assert n["S1_Mf_max"] >= 556.0 and n["S2_Mf_max"] >= 556.0


def test_only_the_vertical_velocity_axis_agrees_with_the_paper(rep):
    """paper-notes E7: the best velocity axis (vertical, any beta) holds; no printed magnitude does."""
    # five rows per grasp (S1, S2), the angular row, the S1/S2 contrast, the off-surface S2 contact and the
    # two printed-formula variants: fifteen rows, of which only the two best-velocity-axis rows agree
    assert len(rep.rows) == 15
    assert {(r.grasp, r.quantity) for r in rep.rows if r.agrees} == {
        ("S1", "best velocity axis"),
        ("S2", "best velocity axis"),
    }
    by = {(r.grasp, r.quantity): r for r in rep.rows}
    assert by[("S1", "max M_Cv [m^2]")].paper == "4.2440e-04" and by[("S1", "max M_Cv [m^2]")].dexmanip == "2.0080e-04"
    assert by[("S1", "max M_Cv [m^2]")].ratio == pytest.approx(2.0080e-4 / 4.244e-4, rel=1e-4)
    assert by[("S1", "max M_Cf [m^-2]")].paper == "8.5520e-06"


def test_markdown_lists_every_row(rep):
    md = rep.markdown()
    lines = md.splitlines()
    for r in rep.rows:
        assert sum(line.startswith(f"| {r.grasp} | {r.quantity} | {r.paper} | {r.dexmanip} |") for line in lines) == 1
    assert "13 of 15 rows differ from the paper; each names its erratum." in md
    for e in ("E1", "E2", "E3", "E4", "E5", "E6", "E7", "S2"):
        assert f"- **{e}** " in md


def test_table_format_is_aligned_text_not_markdown(rep):
    text = rep.render("table")
    assert "|" not in text.split("Errata")[0]  # no Markdown table
    rows = [line for line in text.splitlines() if line.startswith(("S1 ", "S2 "))]
    assert len(rows) == len(rep.rows)
    assert "13 of 15 rows differ from the paper; each names its erratum." in text


def test_write_json_is_atomic_and_never_through_a_symlink(rep, tmp_path):
    from dexmanip.errors import OutputError

    out = tmp_path / "out" / "reproduction.json"
    rep.write_json(out)
    rep.write_json(out)  # its own earlier file is replaced
    assert json.loads(out.read_text())["rows"]
    mine = tmp_path / "mine.txt"
    mine.write_text("the user's file")
    link = tmp_path / "link.json"
    link.symlink_to(mine)
    with pytest.raises(OutputError, match=r"link\.json: it is a symlink") as info:
        rep.write_json(link)
    assert "\n" not in str(info.value) and mine.read_text() == "the user's file"
