"""Directions (dexmanip.directions): the paper's parameterisation, grids, axis angles, normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import unit_sphere_directions

from dexmanip import InvalidDirection
from dexmanip.directions import axis_angles, direction, direction_grid, normalize_directions


def test_direction_is_the_printed_formula(rng):
    a, b = rng.uniform(-np.pi, np.pi, 50), rng.uniform(0, 2 * np.pi, 50)
    p = direction(a, b)
    np.testing.assert_allclose(p[:, 0], np.cos(a) * np.cos(b), atol=1e-15)
    np.testing.assert_allclose(p[:, 1], np.cos(a) * np.sin(b), atol=1e-15)
    np.testing.assert_allclose(p[:, 2], np.sin(a), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 1.0, atol=1e-15)
    # alpha + 180 deg is the opposite direction: the same axis (erratum E3)
    np.testing.assert_allclose(direction(a + np.pi, b), -p, atol=1e-12)
    assert direction(0.3, np.array([0.1, 0.2])).shape == (2, 3)


def test_axis_angles_roundtrip(rng):
    for p in unit_sphere_directions(100, rng):
        a, b = axis_angles(p)
        assert -90.0 <= a <= 90.0 and 0.0 <= b < 360.0
        np.testing.assert_allclose(direction(np.radians(a), np.radians(b)), p, atol=1e-9)


def test_axis_angles_of_special_axes():
    assert axis_angles(np.array([0.0, 0.0, 1.0])) == (90.0, 0.0)  # vertical: beta undefined, reported as 0
    assert axis_angles(np.array([0.0, 0.0, -2.0])) == (-90.0, 0.0)
    assert axis_angles(np.array([0.0, -1.0, 0.0])) == (0.0, 270.0)
    a, b = axis_angles(np.array([-1.0, 0.0, -1e-12]))
    assert (a, b) == (0.0, 180.0) and str(a) == "0.0"  # no negative zero


def test_normalize_directions():
    np.testing.assert_allclose(normalize_directions([3.0, 0.0, 4.0]), [0.6, 0.0, 0.8], atol=1e-15)
    np.testing.assert_allclose(normalize_directions([1e300, 1e300, 0]), [2**-0.5, 2**-0.5, 0])
    np.testing.assert_allclose(normalize_directions([1e-13, 0, 0]), [1, 0, 0])
    out = normalize_directions(np.array([[1.0, 0, 0], [0, 2.0, 2.0]]))
    np.testing.assert_allclose(out, [[1, 0, 0], [0, 2**-0.5, 2**-0.5]], atol=1e-15)
    np.testing.assert_allclose(normalize_directions([0.0, 3.0], dim=2), [0.0, 1.0])


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ([0.0, 0.0, 0.0], "zero length"),
        ([[1.0, 0, 0], [0, 0, 0]], "zero length"),
        ([1.0, np.nan, 0.0], "non-finite"),
        ([1.0, 0.0], "3 components"),
        (5.0, "3 components"),
        (["a", "b", "c"], "numeric"),
    ],
)
def test_bad_directions_are_named(value, words):
    with pytest.raises(InvalidDirection, match=words):
        normalize_directions(value)


def test_direction_grid_each_direction_once_and_the_paper_range():
    g = direction_grid(30.0)
    np.testing.assert_array_equal(g.alpha_deg, np.arange(-90.0, 91.0, 30.0))
    np.testing.assert_array_equal(g.beta_deg, np.arange(0.0, 360.0, 30.0))
    assert g.directions.shape == (7, 12, 3) and g.step_deg == 30.0
    np.testing.assert_allclose(g.directions[4, 3], direction(np.radians(30.0), np.radians(90.0)), atol=1e-15)
    paper = direction_grid(90.0, paper_range=True)
    np.testing.assert_array_equal(paper.alpha_deg, [0.0, 90.0, 180.0, 270.0, 360.0])
    np.testing.assert_allclose(paper.directions[1, 0], -paper.directions[3, 0], atol=1e-15)  # up and down: one axis
    for step in (0.0, -1.0, 91.0, np.nan):
        with pytest.raises(InvalidDirection, match="grid step"):
            direction_grid(step)
