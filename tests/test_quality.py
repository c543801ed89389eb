"""Grasp quality against hand-derived cases: force closure, the signed epsilon, sigma_min(G).

Conventions (see ``dexmanip.quality``): normals are the object's outward unit normals, contact forces push
along -n, pyramid edges f = -n + mu (cos t e1 + sin t e2) with t = 2 pi j / m, wrenches [f; (r x f) / L]
at the reference point, epsilon = min_{|u|=1} max_i u . w_i (negative: minus the distance of the origin
to the hull).
"""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
from dataclasses import FrozenInstanceError
from unittest import mock

import numpy as np
import pytest
from conftest import S1_CONTACTS_OBJECT
from hypothesis import given, settings
from hypothesis import strategies as st

from dexmanip.errors import ConfigurationError
from dexmanip.quality import (
    GraspQuality,
    epsilon_many,
    epsilon_quality,
    force_closure,
    force_closure_lp,
    grasp_matrix_sigma_min,
    grasp_quality,
    primitive_wrenches,
)

ORIGIN = np.zeros(3)
R = 0.02  # sphere radius [m], the paper's object
SQRT3 = np.sqrt(3.0)


# --------------------------------------------------------------------------------------------------
# helpers: configurations and independent computations


def on_sphere(directions, radius=R, centre=ORIGIN):
    """Contacts radius * u on a sphere about ``centre`` and their outward normals u."""
    u = np.asarray(directions, float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return centre + radius * u, u


def equator(k=3, radius=R):
    phi = 2 * np.pi * np.arange(k) / k
    return on_sphere(np.stack([np.cos(phi), np.sin(phi), np.zeros(k)], axis=1), radius)


TETRAHEDRON = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / SQRT3


def wrenches(p, n, *, friction, cone_edges=8, torque_length=R, ref=ORIGIN, tangents=None):
    return primitive_wrenches(
        p, n, ref, friction=friction, cone_edges=cone_edges, torque_length=torque_length, tangents_world=tangents
    )


def support(W, U):
    """h(u) = max_i u . w_i for each row u of U."""
    return (U @ W.T).max(axis=1)


def unit_directions(rng, count, dim=6):
    U = rng.normal(size=(count, dim))
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def brute_force_inradius(W):
    """Inradius about the origin by enumerating every 6-subset of W (no qhull): the origin must be inside.

    A 6-subset spans a candidate facet plane a . w = 1 (the origin is not on it, so the offset is 1); it is a
    facet plane of conv(W) when every point satisfies a . w <= 1; its distance to the origin is 1 / |a|.
    """
    idx = np.array(list(itertools.combinations(range(len(W)), 6)))
    A = W[idx]
    ok = np.linalg.cond(A) < 1e8
    a = np.linalg.solve(A[ok], np.ones((int(ok.sum()), 6, 1)))[..., 0]
    supporting = (W @ a.T <= 1.0 + 1e-9).all(axis=0)
    assert supporting.any()
    return float(np.min(1.0 / np.linalg.norm(a[supporting], axis=1)))


def qp_distance(W):
    """dist(0, conv W) by SLSQP on the simplex (an independent, approximate solver)."""
    from scipy.optimize import minimize

    m = len(W)
    res = minimize(
        lambda lam: float(np.sum((W.T @ lam) ** 2)),
        np.full(m, 1.0 / m),
        jac=lambda lam: 2 * W @ (W.T @ lam),
        bounds=[(0, None)] * m,
        constraints=[{"type": "eq", "fun": lambda lam: lam.sum() - 1}],
        method="SLSQP",
        options={"ftol": 1e-16, "maxiter": 2000},
    )
    return float(np.linalg.norm(W.T @ res.x))


def rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# --------------------------------------------------------------------------------------------------
# primitive wrenches


def test_pyramid_edges_have_unit_normal_force_and_friction_mu_tangential(rng):
    p, n = on_sphere(rng.normal(size=(4, 3)))
    ref = np.array([0.001, -0.002, 0.003])
    mu, m, L = 0.4, 6, 0.05
    W = wrenches(p, n, friction=mu, cone_edges=m, torque_length=L, ref=ref)
    assert W.shape == (4 * m, 6)
    f = W[:, :3].reshape(4, m, 3)
    normal_part = -np.einsum("kmj,kj->km", f, n)
    np.testing.assert_allclose(normal_part, 1.0, atol=1e-14)
    tangential = f + normal_part[..., None] * n[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(tangential, axis=2), mu, atol=1e-14)
    # the m edges are spaced by 2 pi / m about -n and average to the normal force
    cos_step = np.einsum("kmj,kmj->km", tangential, np.roll(tangential, -1, axis=1)) / mu**2
    np.testing.assert_allclose(cos_step, np.cos(2 * np.pi / m), atol=1e-12)
    np.testing.assert_allclose(f.mean(axis=1), -n, atol=1e-14)
    # torques: (r x f) / L about the reference point, contact-major rows
    r = np.repeat(p - ref, m, axis=0)
    np.testing.assert_allclose(W[:, 3:], np.cross(r, W[:, :3]) / L, atol=1e-14)


def test_frictionless_gives_one_normal_wrench_per_contact():
    p = np.array([[0.1, 0.0, 0.02], [-0.1, 0.03, 0.0]])
    n = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    W = wrenches(p, n, friction=0.0, cone_edges=2, torque_length=0.1)  # cone_edges is ignored
    np.testing.assert_allclose(W[:, :3], -n)
    np.testing.assert_allclose(W[:, 3:], np.cross(p, -n) / 0.1)


def test_given_tangent_fixes_the_first_edge():
    p, n = on_sphere([[0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
    t = np.array([[0.0, 1.0, 0.3], [0.0, 0.0, 2.0]])  # projected on the tangent plane, normalised
    W = wrenches(p, n, friction=0.5, cone_edges=4, tangents=t)
    np.testing.assert_allclose(W[0, :3], -n[0] + 0.5 * np.array([0.0, 1.0, 0.0]), atol=1e-14)
    np.testing.assert_allclose(W[4, :3], -n[1] + 0.5 * np.array([0.0, 0.0, 1.0]), atol=1e-14)


def test_default_tangent_basis_is_orthonormal_everywhere_including_the_south_pole(rng):
    dirs = np.vstack([rng.normal(size=(200, 3)), [[0, 0, -1.0], [0, 0, 1.0], [1e-9, 0, -1.0], [1, 0, 0]]])
    p, n = on_sphere(dirs)
    f = wrenches(p, n, friction=1.0, cone_edges=4)[:, :3].reshape(-1, 4, 3)
    t1, t2 = f[:, 0] + n, f[:, 1] + n  # e1 and e2 (mu = 1)
    assert np.all(np.isfinite(f))
    np.testing.assert_allclose(np.linalg.norm(t1, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t1, n), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.cross(n, t1), t2, atol=1e-9)


def test_scaling_torque_length_changes_only_the_torques(rng):
    p, n = rng.normal(size=(3, 3)), on_sphere(rng.normal(size=(3, 3)))[1]
    W1 = wrenches(p, n, friction=0.3, torque_length=0.1)
    W2 = wrenches(p, n, friction=0.3, torque_length=0.4)
    np.testing.assert_array_equal(W1[:, :3], W2[:, :3])
    np.testing.assert_allclose(W2[:, 3:], W1[:, 3:] / 4.0, rtol=1e-14)


def test_scaling_the_grasp_with_the_torque_length_changes_nothing(rng):
    p, n = on_sphere(rng.normal(size=(4, 3)))
    W1 = wrenches(p, n, friction=0.5, torque_length=R)
    W2 = wrenches(7.0 * p, n, friction=0.5, torque_length=7.0 * R)
    np.testing.assert_allclose(W2, W1, atol=1e-13)
    assert epsilon_quality(W2) == pytest.approx(epsilon_quality(W1), abs=1e-12)


# --------------------------------------------------------------------------------------------------
# epsilon on wrench sets with closed-form answers


def test_cross_polytope_and_hypercube_inradii():
    # conv{+-e_k}: facets sum_k s_k x_k = 1 (s in {+-1}^6) at distance 1/sqrt(6); the cube [-1, 1]^6: 1
    E = np.eye(6)
    assert epsilon_quality(np.vstack([E, -E])) == pytest.approx(1 / np.sqrt(6), abs=1e-12)
    cube = np.array(list(itertools.product([-1.0, 1.0], repeat=6)))
    assert epsilon_quality(cube) == pytest.approx(1.0, abs=1e-12)
    assert force_closure(cube) and force_closure_lp(cube)
    # shifted by 3 e_1 the origin is outside, nearest point 2 e_1: epsilon = -2
    assert epsilon_quality(cube + 3 * E[0]) == pytest.approx(-2.0, abs=1e-12)
    assert not force_closure(cube + 3 * E[0]) and not force_closure_lp(cube + 3 * E[0])


@pytest.mark.parametrize(
    ("W", "expected"),
    [
        (np.vstack([np.eye(6)[:5], -np.eye(6)[:5]]), 0.0),  # flat, origin inside its relative interior
        (np.vstack([np.eye(6)[:5], -np.eye(6)[:5]]) + 0.5 * np.eye(6)[5], -0.5),  # flat, off the origin
        ((np.array(list(itertools.product([0.0, 1.0], repeat=6)))), 0.0),  # origin is a vertex
        (np.eye(6)[:1], -1.0),  # a single wrench
        (np.zeros((3, 6)), 0.0),  # all zero: conv W = {0}
        (np.tile([1.0, 2, 3, 4, 5, 6], (9, 1)), -np.sqrt(91.0)),  # nine copies of one point
    ],
    ids=["flat-through-origin", "flat-offset", "origin-vertex", "single", "zeros", "repeated"],
)
def test_degenerate_and_boundary_sets_never_raise(W, expected):
    assert epsilon_quality(W) == pytest.approx(expected, abs=1e-12)
    assert not force_closure(W) and not force_closure_lp(W)


def test_minimal_simplex_around_the_origin():
    # conv{e_1, ..., e_6, -1/6 (1, ..., 1)}: 0 = sum_i e_i / 12 + (-1/6) 1 / 2, all weights > 0: inside.
    # The facet opposite -1/6 1 is sum x = 1 (distance 1/sqrt(6)); the facet opposite e_1 passes through
    # e_2..e_6 and -1/6 1: a = (a_1, 1, ..., 1) with -(a_1 + 5) / 6 = 1, a_1 = -11, distance 1/sqrt(126), the
    # smallest (by symmetry the six facets opposite e_i are alike).
    W = np.vstack([np.eye(6), -np.ones(6) / 6])
    assert epsilon_quality(W) == pytest.approx(1 / np.sqrt(126), abs=1e-12)
    assert epsilon_quality(W) == pytest.approx(brute_force_inradius(W), abs=1e-12)
    assert force_closure(W) and force_closure_lp(W)


def test_qhull_failure_on_a_full_rank_set_returns_zero_not_an_exception():
    from scipy.spatial import QhullError

    E = np.eye(6)
    with mock.patch("scipy.spatial.ConvexHull", side_effect=QhullError("simulated")):
        assert epsilon_quality(np.vstack([E, -E])) == 0.0


def test_qhull_failure_is_retried_with_joggled_input():
    from scipy.spatial import ConvexHull, QhullError

    def fails_without_options(points, qhull_options=None):
        if qhull_options is None:
            raise QhullError("simulated")
        return ConvexHull(points, qhull_options=qhull_options)

    E = np.eye(6)
    with mock.patch("scipy.spatial.ConvexHull", side_effect=fails_without_options):
        assert epsilon_quality(np.vstack([E, -E])) == pytest.approx(1 / np.sqrt(6), abs=1e-9)


def test_nnls_iteration_limit_falls_back_to_slsqp():
    cube = np.array(list(itertools.product([-1.0, 1.0], repeat=6)))
    E = np.eye(6)
    with mock.patch("scipy.optimize.nnls", side_effect=RuntimeError("Maximum number of iterations")):
        assert epsilon_quality(cube + 3 * E[0]) == pytest.approx(-2.0, abs=1e-6)
        assert epsilon_quality(cube) == pytest.approx(1.0, abs=1e-12)


def test_negative_epsilon_is_minus_the_distance_to_the_hull(rng):
    for _ in range(5):
        W = rng.normal(size=(20, 6)) + 2.0 * rng.normal(size=6)
        eps = epsilon_quality(W)
        assert eps < 0
        assert -eps == pytest.approx(qp_distance(W), rel=1e-6)


# --------------------------------------------------------------------------------------------------
# hand-derived grasps


def test_antipodal_pair_is_never_force_closure():
    # Contacts +-R x, normals +-x. Frictionless: w = [-+x; 0] (r parallel to n: no torque), rank 1, and the
    # origin is their midpoint, so epsilon = 0 exactly (inside a flat hull). With friction every force
    # f = -+x + mu t gives a torque r x f = +-R x x (mu t), perpendicular to x: no wrench has a torque about
    # the line joining the contacts (column m_x is zero), rank W = 5, not force closure in 6-D. The edges
    # still average to zero (sum_j t_j = 0), so the origin lies in the flat hull: epsilon = 0 again.
    p, n = on_sphere([[1.0, 0, 0], [-1.0, 0, 0]])
    W0 = wrenches(p, n, friction=0.0)
    assert np.linalg.matrix_rank(W0) == 1
    assert epsilon_quality(W0) == 0.0
    assert not force_closure(W0) and not force_closure_lp(W0)
    W = wrenches(p, n, friction=0.5, cone_edges=8)
    np.testing.assert_allclose(W[:, 3], 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(W) == 5
    np.testing.assert_allclose(W.sum(axis=0), 0.0, atol=1e-14)
    assert epsilon_quality(W) == 0.0
    assert not force_closure(W) and not force_closure_lp(W)


@pytest.mark.parametrize("mu", [0.05, 0.2, 0.5, 1.0])
def test_three_equatorial_contacts_are_force_closure_with_friction_only(mu):
    # Three contacts 120 deg apart on the equator. Each contact's m edges average to its normal wrench
    # [-n_i; 0], and sum_i n_i = 0: W^T 1 = 0, the origin is the centroid of W. Force closure is then
    # rank W = 6. The span holds [n_i; 0] (f_x, f_y); the deviations [t; R n_i x t / L] for t = z give
    # [z; -R phi_i / L] (phi_i azimuthal), whose sum is [3 z; 0] (f_z) and whose differences span m_x, m_y;
    # t = phi_i gives [phi_i; R z / L], summing to [0; 3 R z / L] (m_z). So rank 6 and force closure for
    # every mu > 0. Frictionless: three wrenches [-n_i; 0], rank 2, origin at their centroid: epsilon = 0.
    p, n = equator()
    W0 = wrenches(p, n, friction=0.0)
    assert np.linalg.matrix_rank(W0) == 2 and epsilon_quality(W0) == 0.0
    assert not force_closure(W0) and not force_closure_lp(W0)
    W = wrenches(p, n, friction=mu, cone_edges=8)
    np.testing.assert_allclose(W.sum(axis=0), 0.0, atol=1e-13)
    assert np.linalg.matrix_rank(W) == 6
    assert force_closure(W) and force_closure_lp(W)
    assert epsilon_quality(W) > 0


def test_three_equatorial_contacts_epsilon_matches_facet_enumeration():
    p, n = equator()
    W = wrenches(p, n, friction=0.5, cone_edges=4)  # 12 wrenches: 924 candidate facets
    assert epsilon_quality(W) == pytest.approx(brute_force_inradius(W), abs=1e-10)


def test_one_hemisphere_cannot_push_up_closed_form():
    # Four contacts at polar angle theta = 60 deg (z = R/2 > 0.3 R), azimuths 0, 90, 180, 270 deg, first
    # pyramid edge along e_theta (pointing down the sphere). Every edge force has
    #   f_z = -cos(theta) + mu t_z,  t_z = -sin(theta) cos(t_j),  so  max f_z = -cos(theta) + mu sin(theta)
    # (m even: t_j = pi is an edge), negative for mu < cot(theta) = 0.577: the hand can push down but never
    # up, so the origin is outside the hull. The configuration is invariant under the 90 deg rotations
    # about z and the mirror y -> -y; the nearest point of the hull to the origin is unique, hence fixed by
    # them: a pure force along z, [0, 0, a; 0, 0, 0] (the mirror flips m_z, a pseudovector). With
    # v = -sign(a) z, v . w_i >= |a| for all i and a is a convex combination of the f_z, so a = max f_z and
    #   epsilon = -(cos(theta) - mu sin(theta)):  -1/2 frictionless, -(1/2 - sqrt(3)/4) = -0.0669873 at 0.5.
    theta = np.pi / 3
    phi = np.arange(4) * np.pi / 2
    p, n = on_sphere(np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.full(4, 0.5)], 1))
    e_theta = np.stack([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.full(4, -np.sin(theta))], 1)
    for mu, expected in [(0.0, -0.5), (0.3, -(0.5 - 0.3 * SQRT3 / 2)), (0.5, -(0.5 - SQRT3 / 4))]:
        for m in (4, 8, 16):
            W = wrenches(p, n, friction=mu, cone_edges=m, tangents=e_theta)
            assert W[:, 2].max() == pytest.approx(expected, abs=1e-14)
            assert epsilon_quality(W) == pytest.approx(expected, abs=1e-12)
            assert support(W, np.eye(6)[2:3])[0] == pytest.approx(expected, abs=1e-14)  # h(+z) = epsilon
            assert not force_closure(W) and not force_closure_lp(W)
    assert -(0.5 - SQRT3 / 4) == pytest.approx(-0.0669873, abs=1e-7)
    # past mu = cot(theta) the four contacts hold the ball: the sign flips at the derived threshold
    for mu in (0.55, 0.6, 0.7):
        W = wrenches(p, n, friction=mu, cone_edges=8, tangents=e_theta)
        assert force_closure(W) == force_closure_lp(W) == (mu > 1 / SQRT3)


def test_contacts_above_0_3_R_cannot_resist_an_upward_push(rng):
    # Four random contacts with n_z > 0.3. Each edge: f_z = -n_z + mu t_z <= -n_z + mu sqrt(1 - n_z^2),
    # < 0 for mu < n_z / sqrt(1 - n_z^2), and >= 0.3 / sqrt(0.91) = 0.3145 at n_z = 0.3. With mu = 0.3 the
    # hull lies in f_z <= -delta, delta >= 0.3 - 0.3 sqrt(0.91) = 0.01381, so epsilon <= -0.01381.
    mu, bound = 0.3, 0.3 - 0.3 * np.sqrt(0.91)
    for _ in range(20):
        z = rng.uniform(0.3, 1.0, size=4)
        a = rng.uniform(0, 2 * np.pi, size=4)
        s = np.sqrt(1 - z**2)
        p, n = on_sphere(np.stack([s * np.cos(a), s * np.sin(a), z], 1))
        W = wrenches(p, n, friction=mu, cone_edges=8)
        assert W[:, 2].max() < -bound
        eps = epsilon_quality(W)
        assert eps <= W[:, 2].max() + 1e-12 < -bound
        assert not force_closure(W) and not force_closure_lp(W)


def test_tetrahedron_needs_friction():
    # Normals through the centre: frictionless wrenches [-n_i; 0] have no torque, rank 3, and sum_i n_i = 0
    # puts the origin at their centroid: epsilon = 0, not force closure. With friction, the edges average to
    # [-n_i; 0] again (origin = centroid of W) and the deviations [t; R n_i x t / L] add, per contact, the
    # torques in the tangent plane of n_i; four non-coplanar normals make those span R^3, so rank W = 6:
    # force closure for every mu > 0.
    p, n = on_sphere(TETRAHEDRON)
    W0 = wrenches(p, n, friction=0.0)
    assert np.linalg.matrix_rank(W0) == 3 and epsilon_quality(W0) == 0.0
    assert not force_closure(W0) and not force_closure_lp(W0)
    for mu in (0.1, 0.5):
        W = wrenches(p, n, friction=mu, cone_edges=4)  # 16 wrenches: 8008 candidate facets
        eps = epsilon_quality(W)
        assert eps > 0 and force_closure(W) and force_closure_lp(W)
        assert eps == pytest.approx(brute_force_inradius(W), abs=1e-10)


def cube_grasp(a, b):
    """Twelve frictionless contacts on the cube [-a, a]^3, two per face, at offsets +-b along the face.

    Face +x: contacts (a, 0, +-b) (f = -x, torque (0, -+b, 0)); face -x: (-a, 0, +-b). The faces +-y and
    +-z follow by the cyclic rotation Q (x -> y -> z -> x).
    """
    Q = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)
    p, n = [], []
    for k in range(3):
        Qk = np.linalg.matrix_power(Q, k)
        for s, t in itertools.product((1, -1), repeat=2):
            p.append(Qk @ [s * a, 0, t * b])
            n.append(Qk @ [s, 0, 0.0])
    return np.array(p), np.array(n)


@pytest.mark.parametrize(("b", "L"), [(0.5, 1.0), (0.5, 0.25), (0.3, 0.3), (0.2, 1.0)])
def test_cube_grasp_closed_form_epsilon(b, L, rng):
    # With beta = b / L the twelve wrenches are (+-1, +-beta) in each of three orthogonal planes:
    # (f_x, m_y), (f_y, m_z), (f_z, m_x). conv of sets in orthogonal planes has support function
    # h(u) = max_k (|a_k| + beta |b_k|) (u_k = (a_k, b_k) in plane k); at fixed |u_k| = s_k the cheaper axis
    # gives min(1, beta) s_k, and max_k s_k >= 1/sqrt(3). So epsilon = min(1, beta) / sqrt(3):
    # 0.288675 at beta = 1/2, 0.577350 at beta >= 1.
    p, n = cube_grasp(1.0, b)
    W = wrenches(p, n, friction=0.0, torque_length=L)
    expected = min(1.0, b / L) / SQRT3
    eps = epsilon_quality(W)
    assert eps == pytest.approx(expected, abs=1e-12)
    assert eps == pytest.approx(brute_force_inradius(W), abs=1e-12)
    assert force_closure(W) and force_closure_lp(W)
    # support-function identity: h(u) >= epsilon for every direction, equality at the minimiser
    h = support(W, unit_directions(rng, 200_000))
    assert h.min() >= eps - 1e-12
    # 200k random directions of S^5 come within ~0.1 rad of the minimiser only: the sampled minimum is an
    # upper bound to about 0.1 epsilon, not 1e-3 (h grows linearly away from a facet normal)
    assert h.min() <= eps + 0.1
    u_star = np.zeros(6)
    u_star[[4, 5, 3] if b / L <= 1 else [0, 1, 2]] = 1 / SQRT3  # torque axes when beta <= 1, else forces
    assert support(W, u_star[None])[0] == pytest.approx(eps, abs=1e-12)


def test_support_function_bounds_epsilon_on_random_grasps(rng):
    U = unit_directions(rng, 200_000)
    signs = set()
    for _ in range(8):
        p = rng.normal(size=(4, 3)) * R
        n = on_sphere(rng.normal(size=(4, 3)))[1]
        W = wrenches(p, n, friction=0.6, cone_edges=6)
        eps = epsilon_quality(W)
        signs.add(eps > 0)
        h = support(W, U)
        assert h.min() >= eps - 1e-12
        assert h.min() <= eps + 0.15
    assert signs == {True, False}  # both branches were exercised


# --------------------------------------------------------------------------------------------------
# invariances (hypothesis)

grasp_strategy = st.tuples(
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=4),
    st.integers(0, 2**32 - 1),
)


def random_grasp(points, seed):
    rng = np.random.default_rng(seed)
    p = np.asarray(points, float)
    n = rng.normal(size=p.shape)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(np.einsum("ij,ij->i", n, p)[:, None] < 0, -n, n)  # roughly outward
    t = rng.normal(size=p.shape)
    return p, n, t, rng


@settings(max_examples=40, deadline=None, database=None)
@given(grasp_strategy)
def test_epsilon_is_invariant_under_a_rigid_rotation_about_the_reference(grasp):
    p, n, t, rng = random_grasp(*grasp)
    ref = rng.normal(size=3) * 0.1
    Rot = rotation(rng)
    mu = float(rng.uniform(0.0, 1.0))
    e1 = epsilon_quality(wrenches(p, n, friction=mu, cone_edges=6, torque_length=1.0, ref=ref, tangents=t))
    p2 = ref + (p - ref) @ Rot.T
    e2 = epsilon_quality(
        wrenches(p2, n @ Rot.T, friction=mu, cone_edges=6, torque_length=1.0, ref=ref, tangents=t @ Rot.T)
    )
    assert e2 == pytest.approx(e1, abs=1e-9)


@settings(max_examples=40, deadline=None, database=None)
@given(grasp_strategy, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_epsilon_grows_weakly_with_friction(grasp, mu1, mu2):
    # the mu1 polygon of edges (a regular m-gon about -n) lies inside the mu2 one when mu1 <= mu2
    p, n, t, _ = random_grasp(*grasp)
    lo, hi = sorted((mu1, mu2))
    e_lo = epsilon_quality(wrenches(p, n, friction=lo, cone_edges=6, torque_length=1.0, tangents=t))
    e_hi = epsilon_quality(wrenches(p, n, friction=hi, cone_edges=6, torque_length=1.0, tangents=t))
    assert e_hi >= e_lo - 1e-9


@settings(max_examples=25, deadline=None, database=None)
@given(grasp_strategy, st.floats(0.05, 1.0))
def test_more_aligned_cone_edges_never_decrease_epsilon(grasp, mu):
    # the edges of the 4-pyramid are edges of the 8- and 16-pyramids (t_j = 2 pi j / m, same e1)
    p, n, t, _ = random_grasp(*grasp)
    eps = [
        epsilon_quality(wrenches(p, n, friction=mu, cone_edges=m, torque_length=1.0, tangents=t)) for m in (4, 8, 16)
    ]
    assert eps[1] >= eps[0] - 1e-9 and eps[2] >= eps[1] - 1e-9


@settings(max_examples=40, deadline=None, database=None)
@given(grasp_strategy, st.floats(0.1, 1.0))
def test_epsilon_and_lp_agree_on_force_closure(grasp, mu):
    p, n, t, _ = random_grasp(*grasp)
    W = wrenches(p, n, friction=mu, cone_edges=6, torque_length=1.0, tangents=t)
    eps = epsilon_quality(W)
    if abs(eps) > 1e-6:  # away from the boundary, where the LP's feasibility tolerance decides
        assert force_closure(W) == force_closure_lp(W) == (eps > 0)


# --------------------------------------------------------------------------------------------------
# sigma_min of the grasp matrix


def hard_finger_grasp_matrix(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """G = [G_1 ... G_k], G_i = [[I], [r_i x]] with r_i = p_i - a, written out here."""
    blocks = []
    for x, y, z in p - a:
        blocks.append(np.vstack([np.eye(3), [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]]))
    return np.hstack(blocks)


@pytest.mark.parametrize("radius", [0.02, 2.0])
def test_sigma_min_of_three_equatorial_contacts(radius):
    # G_i = [[I], [S_i]], S_i = [r_i x]. G G^T = sum_i [[I, S_i^T], [S_i, S_i S_i^T]] with sum_i S_i = 0
    # (sum r_i = 0) and sum_i S_i S_i^T = sum_i (R^2 I - r_i r_i^T) = 3 R^2 I - (3 R^2 / 2) diag(1, 1, 0):
    #   G G^T = diag(3, 3, 3, 3 R^2 / 2, 3 R^2 / 2, 3 R^2),
    # sigma = sqrt(3) (x3), R sqrt(3/2) (x2), R sqrt(3): sigma_min = min(sqrt(3), R sqrt(3/2)).
    p, n = equator(radius=radius)
    G = hard_finger_grasp_matrix(p, ORIGIN)
    np.testing.assert_allclose(G @ G.T, np.diag([3, 3, 3, 1.5 * radius**2, 1.5 * radius**2, 3 * radius**2]), atol=1e-14)
    expected = min(SQRT3, radius * np.sqrt(1.5))
    assert grasp_matrix_sigma_min(G) == pytest.approx(expected, rel=1e-12)
    q = grasp_quality(p, n, ORIGIN, torque_length=radius)
    assert q.sigma_min_G == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(0.0244949 if radius == 0.02 else 1.7320508, rel=1e-6)


def test_sigma_min_is_zero_when_rank_deficient():
    p, _ = on_sphere([[1.0, 0, 0], [-1.0, 0, 0]])  # rotation about x is free: rank 5
    G = hard_finger_grasp_matrix(p, ORIGIN)
    assert np.linalg.matrix_rank(G) == 5
    assert grasp_matrix_sigma_min(G) == 0.0
    assert grasp_matrix_sigma_min(G[:, :5]) == 0.0  # fewer than 6 columns
    assert grasp_matrix_sigma_min(np.zeros((6, 9))) == 0.0


# --------------------------------------------------------------------------------------------------
# the result record, the one-call API and the batch


def test_grasp_quality_record():
    p, n = on_sphere(TETRAHEDRON)
    q = grasp_quality(p, n, ORIGIN, friction=0.5, cone_edges=4, torque_length=R)
    W = wrenches(p, n, friction=0.5, cone_edges=4)
    assert q.epsilon == epsilon_quality(W) and q.force_closure
    assert q.sigma_min_G == grasp_matrix_sigma_min(hard_finger_grasp_matrix(p, ORIGIN))
    d = q.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert {type(v) for v in d.values()} <= {bool, float, int}
    assert d["cone_edges"] == 4 and d["friction"] == 0.5 and d["torque_length"] == R
    with pytest.raises(FrozenInstanceError):
        q.epsilon = 1.0  # type: ignore[misc]
    # a caller's G is used as given; a stricter tol turns force closure off
    assert grasp_quality(p, n, ORIGIN, torque_length=R, G=np.eye(6)).sigma_min_G == 1.0
    assert not grasp_quality(p, n, ORIGIN, cone_edges=4, torque_length=R, tol=1.0).force_closure
    assert isinstance(q, GraspQuality)


def test_epsilon_many_matches_one_at_a_time(rng):
    N, k = 6, 4
    p = rng.normal(size=(N, k, 3)) * R
    n = rng.normal(size=(N, k, 3))
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    ref = rng.normal(size=(N, 3)) * 0.001
    out = epsilon_many(p, n, ref, friction=0.7, cone_edges=6, torque_length=R)
    assert out.shape == (N,)
    one = [grasp_quality(p[i], n[i], ref[i], friction=0.7, cone_edges=6, torque_length=R).epsilon for i in range(N)]
    np.testing.assert_allclose(out, one, atol=1e-12)
    shared = epsilon_many(p, n, ORIGIN, friction=0.7, cone_edges=6, torque_length=R)
    np.testing.assert_allclose(
        shared, epsilon_many(p, n, np.zeros((N, 3)), friction=0.7, cone_edges=6, torque_length=R)
    )
    t = rng.normal(size=(N, k, 3))
    with_t = epsilon_many(p, n, ref, friction=0.7, cone_edges=6, torque_length=R, tangents_world=t)
    np.testing.assert_allclose(
        with_t,
        [
            epsilon_quality(wrenches(p[i], n[i], friction=0.7, cone_edges=6, ref=ref[i], tangents=t[i]))
            for i in range(N)
        ],
        atol=1e-12,
    )


# --------------------------------------------------------------------------------------------------
# validation

GOOD = {
    "p_world_contacts": np.array([[R, 0, 0], [-R, 0, 0]]),
    "normals_world": np.array([[1.0, 0, 0], [-1.0, 0, 0]]),
    "p_world_reference": ORIGIN,
    "friction": 0.5,
    "cone_edges": 8,
    "torque_length": R,
}


@pytest.mark.parametrize(
    ("change", "culprit"),
    [
        ({"friction": -0.1}, "friction must be in [0, 100]"),
        ({"friction": float("nan")}, "friction"),
        ({"friction": [0.5, 0.5]}, "friction must be a single number"),
        ({"cone_edges": 2}, "cone_edges must be >= 3"),
        ({"cone_edges": 8.0}, "cone_edges must be an integer"),
        ({"cone_edges": True}, "cone_edges must be an integer"),
        ({"torque_length": 0.0}, "torque_length must be in [1e-06, 1000] m"),
        ({"torque_length": -R}, "torque_length must be in [1e-06, 1000] m"),
        ({"torque_length": float("inf")}, "torque_length"),
        ({"p_world_contacts": np.array([[R, 0, np.nan], [-R, 0, 0]])}, "p_world_contacts"),
        ({"p_world_contacts": np.zeros((2, 2))}, "p_world_contacts must have shape"),
        ({"p_world_contacts": np.zeros((0, 3))}, "k >= 1"),
        ({"normals_world": np.array([[1.0, 0, 0]])}, "normals_world must have shape (2, 3)"),
        ({"normals_world": np.array([[1.0, 0, 0], [-2.0, 0, 0]])}, "normals_world[1] has norm 2"),
        ({"normals_world": np.array([[0.0, 0, 0], [-1.0, 0, 0]])}, "normals_world[0] has norm 0"),
        ({"normals_world": np.array([[np.inf, 0, 0], [-1.0, 0, 0]])}, "normals_world"),
        ({"p_world_reference": np.zeros(2)}, "p_world_reference must have shape (3,), got (2,)"),
        ({"tangents_world": np.array([[2.0, 0, 0], [0, 1.0, 0]])}, "tangents_world[0] is parallel to the normal"),
    ],
)
def test_bad_inputs_raise_configuration_error_naming_the_culprit(change, culprit):
    kwargs = {**GOOD, **change}
    args = [kwargs.pop(k) for k in ("p_world_contacts", "normals_world", "p_world_reference")]
    with pytest.raises(ConfigurationError) as info:
        primitive_wrenches(*args, **kwargs)
    assert culprit in str(info.value)
    with pytest.raises(ConfigurationError):
        grasp_quality(*args, **kwargs)


def test_nearly_unit_normals_are_renormalised_and_frictionless_ignores_cone_edges():
    n = GOOD["normals_world"] * (1 + 5e-7)
    W = primitive_wrenches(GOOD["p_world_contacts"], n, ORIGIN, friction=0.0, cone_edges=0, torque_length=R)
    np.testing.assert_allclose(np.linalg.norm(W[:, :3], axis=1), 1.0, atol=1e-15)


@pytest.mark.parametrize("W", [np.zeros((0, 6)), np.zeros((4, 5)), np.zeros(6), np.array([[np.nan] * 6]), [["a"] * 6]])
def test_bad_wrench_matrices_raise(W):
    for fn in (epsilon_quality, force_closure, force_closure_lp):
        with pytest.raises(ConfigurationError, match="W"):
            fn(W)


def test_bad_grasp_matrices_and_batches_raise():
    with pytest.raises(ConfigurationError, match=r"G must be a \(6, c\)"):
        grasp_matrix_sigma_min(np.eye(5))
    with pytest.raises(ConfigurationError, match="G"):
        grasp_matrix_sigma_min(np.full((6, 6), np.nan))
    p = np.zeros((2, 3, 3))
    n = np.tile([0.0, 0.0, 1.0], (2, 3, 1))
    with pytest.raises(ConfigurationError, match=r"p_world_reference must have shape \(2, 3\) or \(3,\)"):
        epsilon_many(p, n, np.zeros((3, 3)), torque_length=R)
    with pytest.raises(ConfigurationError, match=r"normals_world must have shape \(2, 3, 3\)"):
        epsilon_many(p, n[:, :2], ORIGIN, torque_length=R)
    with pytest.raises(ConfigurationError, match=r"\(N, k, 3\)"):
        epsilon_many(p[0], n[0], ORIGIN, torque_length=R)


# --------------------------------------------------------------------------------------------------
# import hygiene


def test_importing_quality_does_not_import_scipy():
    """scipy (qhull, HiGHS) is imported only when a hull or an LP is needed: a fresh interpreter that imports
    dexmanip.quality and dexmanip.friction has no scipy module loaded, and one epsilon brings it in."""
    code = (
        "import sys, numpy as np; import dexmanip.quality as q, dexmanip.friction; "
        "before = sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')); "
        "W = q.primitive_wrenches(np.eye(3) * 0.02, np.eye(3), np.zeros(3), friction=0.5, cone_edges=8, "
        "torque_length=0.02); "
        "q.epsilon_quality(W); print(len(before), 'scipy.spatial' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0", "True"]


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("friction", 1e308, "friction must be in [0, 100]"),
        ("friction", 101.0, "friction must be in [0, 100]"),
        ("torque_length", 1e-300, "torque_length must be in [1e-06, 1000] m"),
        ("torque_length", 1e6, "torque_length must be in [1e-06, 1000] m"),
    ],
)
def test_settings_that_would_overflow_are_refused_naming_the_field(field, value, words):
    """mu 1e308 or a torque length of 1e-300 overflowed the wrench norms: S1 (force closure at mu 0.5, by the
    hull) came out "not force closure, epsilon 0". Now a one-line error names the setting; within the range
    the verdict is unchanged (mu 100 and L 1e-6 m still give S1 force closure)."""
    p = np.asarray(S1_CONTACTS_OBJECT, dtype=float)  # S1's contacts, the ball's centre at the origin
    n = p / np.linalg.norm(p, axis=1, keepdims=True)
    settings = {"friction": 0.5, "cone_edges": 8, "torque_length": 0.02, field: value}
    with pytest.raises(ConfigurationError, match=re.escape(words)):
        primitive_wrenches(p, n, np.zeros(3), **settings)
    for ok in ({"friction": 100.0}, {"torque_length": 1e-6}):
        W = primitive_wrenches(p, n, np.zeros(3), **{"friction": 0.5, "cone_edges": 8, "torque_length": 0.02, **ok})
        assert force_closure(W)
