"""Manipulability forms (dexmanip.manipulability.form) against closed forms: ranks, slices, projections, duals."""

from __future__ import annotations

import numpy as np
import pytest

from dexmanip.manipulability import Form, extrema


def random_spd(rng, d):
    M = rng.normal(size=(d, d))
    return M @ M.T + 0.1 * np.eye(d)


def test_full_rank_form_is_s_t_inverse_s(rng):
    A = rng.normal(size=(9, 12))
    S = rng.normal(size=(9, 4))
    form = Form.from_constraints(A, S)
    assert form.reachable_dim == 4
    np.testing.assert_allclose(form.cost_matrix, S.T @ np.linalg.inv(A @ A.T) @ S, rtol=1e-10)


def test_rank_deficient_constraints_reachable_subspace(rng):
    # two "fingers" with rank-2 angular Jacobians whose ranges meet only along z
    a1, a2 = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 1.0])
    J1 = np.column_stack([z, a1, a1])
    J2 = np.column_stack([z, a2, 2 * a2])
    A = np.zeros((6, 6))
    A[:3, :3], A[3:, 3:] = J1, J2
    S = np.vstack([np.eye(3), np.eye(3)])
    form = Form.from_constraints(A, S)
    assert form.reachable_dim == 1
    np.testing.assert_allclose(np.abs(form.basis[:, 0]), z, atol=1e-12)
    # along z: least-norm joint motion is qdot = (1, 0, 0 | 1, 0, 0): cost 2 -> M = 1/2
    assert float(form.metric(z)) == pytest.approx(0.5)
    assert float(form.metric(np.array([0.0, 1.0, 1.0]))) == 0.0
    ex = extrema(form)
    assert ex.max == pytest.approx(0.5) and ex.min == 0.0 and ex.min_multiplicity == 2


def test_slice_is_block_and_project_is_schur(rng):
    C = random_spd(rng, 6)
    form = Form.from_matrix(C)
    E = np.vstack([np.eye(3), np.zeros((3, 3))])
    np.testing.assert_allclose(form.slice(E).cost_matrix, C[:3, :3], rtol=1e-12)
    schur = C[:3, :3] - C[:3, 3:] @ np.linalg.inv(C[3:, 3:]) @ C[3:, :3]
    np.testing.assert_allclose(form.project(E).cost_matrix, schur, rtol=1e-9)


def test_projection_is_minimum_over_free_coordinates(rng):
    C = random_spd(rng, 6)
    proj = Form.from_matrix(C).project(np.vstack([np.eye(3), np.zeros((3, 3))]))
    for _ in range(10):
        v = rng.normal(size=3)
        # min over w of [v; w]^T C [v; w] = v^T S v: solve for the optimal w
        w = -np.linalg.solve(C[3:, 3:], C[3:, :3] @ v)
        x = np.concatenate([v, w])
        assert v @ proj.cost_matrix @ v == pytest.approx(x @ C @ x, rel=1e-10)


def test_dual_of_dual_and_inverse(rng):
    C = random_spd(rng, 3)
    f = Form.from_matrix(C)
    np.testing.assert_allclose(f.dual().cost_matrix, np.linalg.inv(C), rtol=1e-10)
    np.testing.assert_allclose(f.dual().dual().cost_matrix, C, rtol=1e-10)


def test_dual_of_rank_deficient_form_is_unbounded_off_range():
    form = Form(basis=np.array([[0.0], [0.0], [1.0]]), cost_reduced=np.array([[4.0]]))
    d = form.dual()
    assert d.reachable_dim == 3
    assert float(d.metric(np.array([0.0, 0.0, 1.0]))) == pytest.approx(4.0)
    assert np.isinf(d.metric(np.array([1.0, 0.0, 0.0])))
    # back again: the original subspace and value
    dd = d.dual()
    assert dd.reachable_dim == 1
    assert float(dd.metric(np.array([0.0, 0.0, 1.0]))) == pytest.approx(0.25)


def test_ellipsoid_lengths_and_global_measures(rng):
    C = np.diag([4.0, 1.0, 0.25])
    el = Form.from_matrix(C).ellipsoid()
    np.testing.assert_allclose(el.semi_axes, [2.0, 1.0, 0.5])
    assert el.volume == pytest.approx(1.0)
    assert el.isotropy == pytest.approx(0.0625)
    assert el.min_semi_axis == pytest.approx(0.5)
    np.testing.assert_allclose(np.abs(el.axes[:, 0]), [0, 0, 1])


def test_metric_vectorised_matches_loop(rng):
    form = Form.from_matrix(random_spd(rng, 3))
    P = rng.normal(size=(4, 5, 3))
    vals = form.metric(P)
    assert vals.shape == (4, 5)
    for idx in np.ndindex(4, 5):
        p = P[idx] / np.linalg.norm(P[idx])
        assert vals[idx] == pytest.approx(1.0 / (p @ form.cost_matrix @ p), rel=1e-12)


def test_ill_conditioned_full_rank_form_keeps_exact_values():
    """No eigenvalue is thresholded: cond(A) = 1e6 gives cost ratios of 1e12, all exact."""
    A = np.diag([1.0, 1.0, 1e-6])
    form = Form.from_constraints(A, np.eye(3))
    assert form.reachable_dim == 3 and form.free_dim == 0
    np.testing.assert_allclose(form.metric(np.eye(3)), [1.0, 1.0, 1e-12], rtol=1e-12)
    dual = form.dual()
    assert dual.reachable_dim == 3 and dual.free_dim == 0
    np.testing.assert_allclose(dual.metric(np.eye(3)), [1.0, 1.0, 1e12], rtol=1e-12)
    ex = extrema(dual)
    assert ex.max == pytest.approx(1e12, rel=1e-12) and ex.max_multiplicity == 1
    assert ex.min == pytest.approx(1.0) and ex.min_multiplicity == 2


def test_ties_are_relative_to_the_optimum_itself():
    ex = extrema(Form.from_matrix(np.diag([1.0, 1.5, 1e9])))
    assert ex.max_multiplicity == 1
    np.testing.assert_allclose(np.abs(ex.max_axis), [1, 0, 0])
    ex = extrema(Form.from_matrix(np.diag([2.0, 2.0 * (1 + 1e-12), 5.0])))
    assert ex.max_multiplicity == 2


@pytest.mark.parametrize("unit", [1e-4, 1.0, 1e4])
def test_a_selection_null_space_is_free_whatever_the_units(rng, unit):
    """S u0 = 0: u0 needs no joint motion (cost exactly 0, M = inf). The verdict holds with the last three object
    coordinates in units 1e-4 or 1e4 times larger (their columns of S and the rows of A scaled), while a genuine
    singular value of S at 1e-6 of the largest keeps a finite M."""
    A = rng.normal(size=(9, 12))
    u0 = rng.normal(size=6)
    u0 /= np.linalg.norm(u0)
    S = rng.normal(size=(9, 6))
    S -= np.outer(S @ u0, u0)  # exactly rank 5 up to rounding: S u0 = 0
    D = np.diag([1.0, 1.0, 1.0, unit, unit, unit])  # u' = D^-1 u in the new units: S' = S D
    rows = np.diag(rng.uniform(0.5, 2.0, 9) * unit)  # row units scaled too (the same constraint)
    form = Form.from_constraints(rows @ A, rows @ S @ D)
    free = np.linalg.solve(D, u0)
    free /= np.linalg.norm(free)
    assert form.free_dim == 1
    assert abs(float(form.free[:, 0] @ free)) == pytest.approx(1.0, abs=1e-9)
    assert form.metric(free) == np.inf and extrema(form).max == np.inf
    w = np.linalg.eigvalsh(form.cost_matrix)
    assert w[0] == pytest.approx(0.0, abs=1e-14 * w[-1])  # exactly no cost along u0 (rounding removed)
    # the same S with its null direction put back at 1e-6 of the largest singular value: finite, exact
    U, s, Vt = np.linalg.svd(S)
    S_near = S + 1e-6 * s[0] * np.outer(U[:, 5], Vt[5])
    near = Form.from_constraints(A, S_near)
    assert near.free_dim == 0
    x = S_near @ Vt[5]  # formed first: (S_near^T ...) would cancel 12 digits
    # p^T C p is 1e-12 of |C| there: the cost matrix's own rounding (eps |C|) is ~1e-4 of it
    assert float(near.metric(Vt[5])) == pytest.approx(1.0 / float(x @ np.linalg.solve(A @ A.T, x)), rel=1e-3)
