"""Text reports (dexmanip.report): the numbers printed are the analysis's numbers, axes are worded right."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import S2_FILE, s1_grasp

from dexmanip import analyze, load_grasp
from dexmanip.report import analysis_report, fmt_axis, fmt_span, fmt_vec, metric_report, metric_values

NUMBER = r"[-+]?\d+\.\d+e[-+]\d+"


@pytest.fixture(scope="module")
def s1():
    return analyze(s1_grasp())


def matrix_in_report(text: str, name: str) -> np.ndarray:
    """The 3 x 3 matrix printed after ``name [units] =`` (three bracketed rows)."""
    start = text.index(f"  {name} [")
    rows = re.findall(r"\[((?:\s*" + NUMBER + r"){3})\]", text[start:])[:3]
    return np.array([[float(x) for x in r.split()] for r in rows])


def test_report_prints_the_analysis_matrices_and_optima(s1):
    text = analysis_report(s1)
    for kind, name in (("velocity", "J_Cv"), ("angular", "J_Cw"), ("force", "J_Cf")):
        printed = matrix_in_report(text, name)
        exact = s1.summary(kind).matrix
        np.testing.assert_allclose(printed, exact, rtol=1e-6, atol=1e-12 * np.abs(exact).max())
    assert "J_Cv [m^-2] = [" in text and "J_Cf [m^2] = [" in text
    assert f"best  {s1.velocity.extrema.max:>11.4e}" in text
    assert "M_w [dimensionless]  reachable subspace: 1-D" in text
    assert "every direction off the reachable subspace" in text  # M_w's worst: outside its 1-D range
    assert "every horizontal axis (alpha = 0 deg, any beta)" in text  # S1's worst M_v: a whole plane
    assert "joints given" in text and "Warnings:\n  - angular metric" in text


def test_report_of_a_standard_model_and_ik_residuals():
    hard = analyze(load_grasp(S2_FILE, model="hard_finger"), coupling="free")
    text = analysis_report(hard)
    assert "contact model hard_finger (coupling: free)" in text
    assert f"6-D twist form: reachable subspace {hard.twist.reachable_dim}-D" in text
    for s in hard.contacts:
        assert f"IK residual {s.ik_residual:.2e} m" in text


def test_axis_and_vector_wording():
    assert fmt_axis(np.array([0.0, 0.0, -1.0])) == "alpha = -90.0 / 90.0 deg (vertical, any beta)"
    assert fmt_axis(np.array([0.0, 1.0, 1.0])) == "alpha = 45.0 / 225.0 deg, beta = 90.0 deg"
    assert fmt_vec(np.array([-1e-9, 0.5, 2.0]), scale=1e3, digits=1) == "[ 0.0,  500.0,  2000.0]"
    assert fmt_span(np.eye(3), np.array([1.0, 0, 0])) == "every direction (isotropic)"
    assert fmt_span(np.eye(3)[:, :2], np.array([1.0, 0, 0])) == "every horizontal axis (alpha = 0 deg, any beta)"
    tilted = np.array([[1.0, 0.0], [0.0, 2**-0.5], [0.0, 2**-0.5]])
    assert fmt_span(tilted, tilted[:, 0]).startswith("every axis perpendicular to [ 0.0000, -0.7071,  0.7071]")
    assert fmt_span(np.array([[0.0], [0.0], [1.0]]), np.array([0.0, 0.0, 1.0])).endswith("(vertical, any beta)")


def test_metric_report_and_records_along_a_direction(s1):
    p = np.array([3.0, 0.0, 4.0])
    u = p / 5.0
    text = metric_report(s1, p)
    m_v = float(s1.metric("velocity", u))
    assert f"M_v(p) = {m_v:.4e} m^2  ({m_v / s1.velocity.extrema.max:.1%} of the best axis)" in text
    assert "M_w(k) = 0 dimensionless" in text  # off the vertical the angular metric is 0
    rows = metric_values(s1, p)
    assert [r["metric"] for r in rows] == ["velocity", "angular", "force"]
    for r in rows:
        assert r["value"] == pytest.approx(float(s1.metric(r["metric"], u)), rel=1e-14)
        assert r["fraction_of_best"] == pytest.approx(r["value"] / r["best"], rel=1e-14)
        assert (r["direction_x"], r["direction_y"], r["direction_z"]) == pytest.approx(tuple(u))
