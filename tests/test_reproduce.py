"""The reproduction report hides no difference and explains each one."""

from __future__ import annotations

import numpy as np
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
    assert n["S2_printed_contact_off_surface_m"] == pytest.approx(0.02 * (np.sqrt(1.25) - 1))
    assert n["S1_Mf_max"] >= 556.0 and n["S2_Mf_max"] >= 556.0


def test_markdown_lists_every_row(rep):
    md = rep.markdown()
    assert md.count("\n| S") + md.count("\n| S1 vs") >= len(rep.rows)
    assert f"{sum(not r.agrees for r in rep.rows)} of {len(rep.rows)} rows differ" in md
