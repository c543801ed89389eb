"""Property tests of the metric assembly on the built-in hand, at random postures and contact models.

Contacts are the three fingertip points (``point_jacobian`` of ``fN_tip``, ``LOCAL_WORLD_ALIGNED``), the
reference point A and the contact normals are drawn at random, and every contact model and coupling is
tried. Each property is checked against an independent derivation:

- symmetry: M(p) = M(-p);
- a world rotation R of everything (Jacobian rows, r, normals) leaves the extrema unchanged, rotates the
  axes, and M_R(R p) = M(p);
- duality: M_f(p) = 1 / (p^T Q_v^{-1} p) with Q_v the velocity cost (standard models) or the cost of
  the fingertip velocity rows J_v (paper model) built here with numpy, where that cost is full rank;
- the reachable subspace's dimension equals dim(range(S E) intersected with range(A)) = rank(S E) +
  rank(A) - rank([A, S E]) (pure) or the rank of that subspace's projection (free), from
  ``numpy.linalg.matrix_rank``;
- scaling every link length and the object by s (xacro args ``l1 l2 l3 r_object``, A scaled too)
  scales M_v by s^2, M_f by s^-2 and leaves M_w unchanged.
"""

from __future__ import annotations

import os
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

import dexmanip
from dexmanip.errors import ConfigurationError
from dexmanip.manipulability.assembly import assemble, constraint_rows, contact_twist_maps, shift_jacobian
from dexmanip.vocabulary import ContactModel, Coupling, Metric

#: Examples per property (``DEXMANIP_PROPERTY_EXAMPLES`` for a longer run; the suite's default keeps the file < 30 s).
EXAMPLES = int(os.environ.get("DEXMANIP_PROPERTY_EXAMPLES", "40"))
#: Derandomized: the suite draws the same examples on every machine and every run (a longer run with more
#: examples draws more); the grey-zone cases such runs found are kept below as known failures.
SETTINGS = settings(
    max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
L1, L2, L3, R_OBJECT = 0.020, 0.030, 0.020, 0.020
RTOL = 1e-7


@lru_cache(maxsize=8)
def hand(scale: float = 1.0) -> dexmanip.Hand:
    if scale == 1.0:
        return dexmanip.load_hand("three_finger")
    return dexmanip.load_hand(
        "three_finger", l1=L1 * scale, l2=L2 * scale, l3=L3 * scale, r_object=R_OBJECT * scale, cache=False
    )


unit = st.floats(0.0, 1.0, allow_nan=False)
postures = st.lists(unit, min_size=9, max_size=9).map(np.array)
# a posture with some joints exactly at 0 (a stretched finger: joint 3 = 0 makes its Jacobian rank 2)
singular_postures = st.tuples(postures, st.lists(st.booleans(), min_size=9, max_size=9)).map(
    lambda t: np.where(np.array(t[1]), 0.5, t[0])  # 0.5 of the way between symmetric limits is angle 0
)
points = st.lists(st.floats(-0.05, 0.05, allow_nan=False), min_size=3, max_size=3).map(np.array)
vectors = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3).map(np.array)
normals = st.lists(vectors, min_size=3, max_size=3).map(np.array)
models = st.sampled_from(list(ContactModel))
couplings = st.sampled_from(list(Coupling))


def q_of(t: np.ndarray, h: dexmanip.Hand) -> np.ndarray:
    lo, hi = h.model.lowerPositionLimit, h.model.upperPositionLimit
    return lo + t * (hi - lo)


def setup(t: np.ndarray, a: np.ndarray, n: np.ndarray, scale: float = 1.0):
    """(J (3, 6, 9), r_ref_contacts (3, 3), unit normals (3, 3)) at the posture of ``t`` in [0, 1]^9."""
    h = hand(scale)
    cfg = h.configuration(q_of(t, h))
    tips = [f.tip_frame for f in h.fingers]
    J = np.stack([cfg.point_jacobian(tip, np.zeros(3)) for tip in tips])
    r = np.stack([cfg.position(tip) for tip in tips]) - a * scale
    length = np.linalg.norm(n, axis=1, keepdims=True)
    nrm = np.where(length > 1e-3, n / np.maximum(length, 1e-3), np.array([0.0, 0.0, 1.0]))
    return J, r, nrm


def random_directions(seed: int, m: int = 16) -> np.ndarray:
    p = np.random.default_rng(seed).normal(size=(m, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def rotation(v: np.ndarray) -> np.ndarray:
    """The rotation exp([v x]) (Rodrigues)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def close(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> bool:
    """Equal within rtol, with inf == inf and 0 == 0 exactly."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    same_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    finite = np.isfinite(a) & np.isfinite(b)
    fa, fb = np.where(finite, a, 0.0), np.where(finite, b, 0.0)
    ok = same_inf | (finite & (np.abs(fa - fb) <= rtol * np.maximum(np.abs(fa), np.abs(fb)) + 1e-300))
    return bool(np.all(ok))


def well_separated(M: np.ndarray, gap: float = 1e-6) -> bool:
    """No singular value of M in the grey zone (1e-12, gap) relative to the largest: ranks are unambiguous."""
    s = np.linalg.svd(M, compute_uv=False)
    if s.size == 0 or s[0] == 0:
        return True
    rel = s / s[0]
    return not np.any((rel > 1e-12) & (rel < gap))


#: Forms whose positive eigenvalues spread wider than this are compared for rank only: their small
#: eigenvalues carry about cond x 1e-16 relative error, and a rotation or scaling changes the rounding.
MAX_CONDITION = 1e8


def conditioned(batch) -> bool:
    """Whether posture 0's form is well enough conditioned to compare values to 1e-6."""
    w = batch.form(0).eig()[0]
    w = w[np.isfinite(w) & (w > 0)]
    ok = w.size == 0 or float(w.max() / w.min()) < MAX_CONDITION
    if not ok:
        event("ill-conditioned form: rank compared only")
    return ok


def assembled(*args, **kwargs):
    """:func:`assemble`, rejecting the example on the known LinAlgError of ``Form.dual`` (see
    :func:`test_force_metric_at_a_near_singular_posture`) so that the other properties stay checked.

    The paper model has no coupling: 'free' is refused there, and the example runs with 'pure'."""
    model = ContactModel.parse(kwargs.get("model", ContactModel.PAPER))
    if model is ContactModel.PAPER and Coupling.parse(kwargs.get("coupling", Coupling.PURE)) is Coupling.FREE:
        with pytest.raises(ConfigurationError, match="coupling 'free' is for the standard contact models"):
            assemble(*args, **kwargs)
        kwargs["coupling"] = Coupling.PURE
    try:
        return assemble(*args, **kwargs)
    except np.linalg.LinAlgError:
        event("known LinAlgError in Form.dual: example rejected")
        assume(False)


# ---------------------------------------------------------------------------- M(p) = M(-p)
@SETTINGS
@given(t=postures, a=points, n=normals, model=models, coupling=couplings, seed=st.integers(0, 2**16))
def test_metric_is_even(t, a, n, model, coupling, seed):
    assume(np.all(np.linalg.norm(n, axis=1) > 0.1))
    res = assembled(*setup(t, a, n), model=model, coupling=coupling)
    p = random_directions(seed)
    for metric in Metric:
        values = res[metric].values(p)[0]
        assert close(values, res[metric].values(-p)[0], 1e-10), metric
        assert np.all(values >= 0)


# ---------------------------------------------------------------------------- world rotation
#: Found by Hypothesis: every joint at its lower limit, axis-aligned normals, soft finger. Finger 1 cannot
#: turn about its normal (its torsion row of A is 0 here, ~1e-17 once rotated); the null-space test divided
#: each row by its A norm and read a free direction that S does not have: M_v max off by up to 1.8 % (the
#: test now reads S alone). Two more cases of a 1,500-example run: a normal tilted 1e-12 off an axis (fixed
#: by the same change) and 1e-9 off it under the free coupling (the twist form's condition is then ~1e17 and
#: the projection's rounding changes M_w min under a rotation: known, not fixed).
TILTED_1E9 = dict(
    t=np.zeros(9), a=np.zeros(3), n=np.array([[0.0, 0, 1], [0, 0.5, 1e-9], [0, 1, 0]]),
    model=ContactModel.SOFT_FINGER, coupling=Coupling.FREE, v=np.array([0.0, 0, 1]), seed=0,
)  # fmt: skip
TILTED_1E12 = dict(
    t=np.zeros(9), a=np.zeros(3), n=np.array([[1.0, 0, 1e-12], [0, 0, 1], [0, 1, 0]]),
    model=ContactModel.SOFT_FINGER, coupling=Coupling.PURE, v=np.array([0.0, 0, 1]), seed=0,
)  # fmt: skip
#: A joint 1e-12 rad from its limit: A's rank is then rounding's to decide, and a scaling of the hand changes
#: it (reachable dimension 1 against 0). Known, not fixed.
NEAR_LIMIT_1E12 = dict(
    t=np.r_[np.zeros(7), 1e-12, 0.0], a=np.zeros(3), n=np.array([[0.0, 0, 1], [-1, 0, 0.25], [-1, 0, 0.25]]),
    model=ContactModel.SOFT_FINGER, coupling=Coupling.PURE, s=1.7, seed=0,
)  # fmt: skip
#: A joint 3e-7 rad from a singular posture, hard fingers, free coupling: the projection (Schur complement)
#: of a nearly singular twist form keeps only ~3 digits, so M_v of the half-size hand is 4 x M_v to 1.4e-3
#: only. Known, not fixed (found by a 1,500-example run).
NEAR_SINGULAR_FREE = dict(
    t=np.r_[np.zeros(7), 5.960464477539063e-08, 0.5], a=np.zeros(3), n=np.array([[0.0, 0, 1]] * 3),
    model=ContactModel.HARD_FINGER, coupling=Coupling.FREE, s=0.5, seed=0,
)  # fmt: skip
LOWER_LIMITS_SOFT = dict(
    t=np.zeros(9), a=np.zeros(3), n=np.array([[1.0, 0, 0], [0, 0, 1], [0, 1, 0]]),
    model=ContactModel.SOFT_FINGER, coupling=Coupling.PURE, v=np.array([0.0, 0.0, 1.0]), seed=0,
)  # fmt: skip


@SETTINGS
@example(**LOWER_LIMITS_SOFT)
@example(**TILTED_1E9).xfail(reason="free coupling of a twist form of condition ~1e17 (a normal tilted 1e-9)")
@example(**TILTED_1E12)
@given(t=postures, a=points, n=normals, model=models, coupling=couplings, v=vectors, seed=st.integers(0, 2**16))
def test_extrema_invariant_under_a_world_rotation(t, a, n, model, coupling, v, seed):
    assume(np.all(np.linalg.norm(n, axis=1) > 0.1))
    J, r, nrm = setup(t, a, n)
    R = rotation(3.0 * v)
    J_rot = np.concatenate([R @ J[:, :3], R @ J[:, 3:]], axis=1)  # rows [v; w] both rotate
    base = assembled(J, r, nrm, model=model, coupling=coupling)
    turned = assembled(J_rot, r @ R.T, nrm @ R.T, model=model, coupling=coupling)
    p = random_directions(seed)
    for metric in Metric:
        b, m = base[metric], turned[metric]
        assert m.reachable_dim[0] == b.reachable_dim[0]
        if not conditioned(b):
            continue
        assert close(m.maximum, b.maximum, 1e-6) and close(m.minimum, b.minimum, 1e-6), metric
        assert close(m.values(p @ R.T)[0], b.values(p)[0], 1e-6), metric
        # the best axis rotates with the world (an axis: up to sign), when it is unique and finite
        w = b.values(np.eye(3))[0]
        if np.isfinite(b.maximum[0]) and b.maximum[0] > 0 and b.form(0).eig()[0].size == 3:
            ev = np.sort(b.form(0).eig()[0])
            if ev[1] - ev[0] > 1e-6 * max(ev[-1], 1e-300) and np.all(np.isfinite(w)):
                event("best axis compared")
                assert abs(abs(float(m.max_axis[0] @ (R @ b.max_axis[0]))) - 1.0) < 1e-6, metric


@pytest.mark.parametrize("angle_axis", [(0.0, (0, 0, 1)), (0.5, (0, 0, 1)), (3.0, (0, 0, 1)), (1e-9, (3, 5, 8))])
def test_a_row_no_joint_moves_is_not_a_free_direction(angle_axis):
    """The Hypothesis case above against numpy: the reachable translations are null((I - P_A) S E) (one line
    here), and M_v along it is 1 / (v^T E^T S^T (A A^T)^+ S E v), the same in every rotated world."""
    angle, axis = angle_axis
    c = LOWER_LIMITS_SOFT
    J, r, nrm = setup(c["t"], c["a"], c["n"])
    R = rotation(angle * np.asarray(axis, float) / np.linalg.norm(axis))
    J, r, nrm = np.concatenate([R @ J[:, :3], R @ J[:, 3:]], axis=1), r @ R.T, nrm @ R.T
    H = constraint_rows(ContactModel.SOFT_FINGER, nrm)
    A = (H @ J).reshape(12, 9)
    SE = (H @ contact_twist_maps(r)).reshape(12, 6)[:, :3]
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    Ur = U[:, s > 1e-9 * s[0]]
    _, sv, Vt = np.linalg.svd(SE - Ur @ (Ur.T @ SE))
    assert sv[1] > 0.5 and sv[2] < 1e-12  # one reachable line of translations
    v = Vt[-1]
    expected = 1.0 / (v @ SE.T @ np.linalg.pinv(A @ A.T, rcond=1e-9, hermitian=True) @ SE @ v)
    got = assemble(J, r, nrm, model=ContactModel.SOFT_FINGER, coupling=Coupling.PURE)[Metric.VELOCITY]
    assert got.reachable_dim[0] == 1
    assert got.maximum[0] == pytest.approx(expected, rel=1e-9)
    assert abs(abs(float(got.max_axis[0] @ v)) - 1.0) < 1e-9


# ---------------------------------------------------------------------------- duality
def velocity_cost(J, r, nrm, model: ContactModel, coupling: Coupling) -> np.ndarray:
    """Q_v (3, 3) with M_v(p) = 1 / (p^T Q_v p), derived here (full-rank A A^T), not by the assembly."""
    k = J.shape[0]
    if model is ContactModel.PAPER:
        A = shift_jacobian(J, -r)[:, :3].reshape(3 * k, -1)
        S = np.tile(np.eye(3), (k, 1))
        return S.T @ np.linalg.inv(A @ A.T) @ S
    H = constraint_rows(model, nrm)
    A = (H @ J).reshape(k * H.shape[1], -1)
    S = (H @ contact_twist_maps(r)).reshape(k * H.shape[1], 6)
    Q = S.T @ np.linalg.inv(A @ A.T) @ S
    if coupling is Coupling.PURE:
        return Q[:3, :3]
    return Q[:3, :3] - Q[:3, 3:] @ np.linalg.solve(Q[3:, 3:], Q[3:, :3])


@SETTINGS
@given(
    t=postures,
    a=points,
    n=normals,
    model=st.sampled_from([ContactModel.PAPER, ContactModel.HARD_FINGER]),
    coupling=couplings,
    seed=st.integers(0, 2**16),
)
def test_force_metric_is_the_dual_of_the_velocity_form(t, a, n, model, coupling, seed):
    """Full-rank velocity forms only: soft-finger and complete contacts give 12 and 18 rows on 9 joints."""
    assume(np.all(np.linalg.norm(n, axis=1) > 0.1))
    J, r, nrm = setup(t, a, n)
    k = J.shape[0]
    if model is ContactModel.PAPER:  # the paper's force ellipsoid: the fingertip velocity rows J_iv
        A_f = J[:, :3].reshape(3 * k, -1)
        assume(np.linalg.cond(A_f) < 1e6)
        S = np.tile(np.eye(3), (k, 1))
        Q_v = S.T @ np.linalg.inv(A_f @ A_f.T) @ S
    else:
        A = (constraint_rows(model, nrm) @ J).reshape(3 * k, -1)
        assume(np.linalg.cond(A) < 1e6)
        Q_v = velocity_cost(J, r, nrm, model, coupling)
    assume(np.linalg.cond(Q_v) < 1e8)
    res = assembled(J, r, nrm, model=model, coupling=coupling)
    p = random_directions(seed)
    expected_f = 1.0 / np.einsum("ij,jk,ik->i", p, np.linalg.inv(Q_v), p)
    assert close(res[Metric.FORCE].values(p)[0], expected_f, 1e-6)
    if model is not ContactModel.PAPER:  # and the velocity metric itself, from the same derivation
        expected_v = 1.0 / np.einsum("ij,jk,ik->i", p, Q_v, p)
        assert close(res[Metric.VELOCITY].values(p)[0], expected_v, 1e-6)


@SETTINGS
@given(t=postures, a=points, n=normals, seed=st.integers(0, 2**16))
def test_paper_velocity_metric_matches_its_closed_form(t, a, n, seed):
    """Independent fingers: Q_v = sum_i (J_iCv J_iCv^T)^{-1}, the seed paper's formula."""
    J, r, nrm = setup(t, a, n)
    J_Cv = shift_jacobian(J, -r)[:, :3]
    blocks = [J_Cv[i][:, 3 * i : 3 * i + 3] for i in range(3)]  # finger i's own joints
    assume(all(np.linalg.cond(b) < 1e6 for b in blocks))
    Q_v = sum(np.linalg.inv(b @ b.T) for b in blocks)
    p = random_directions(seed)
    res = assembled(J, r, nrm)
    assert close(res[Metric.VELOCITY].values(p)[0], 1.0 / np.einsum("ij,jk,ik->i", p, Q_v, p), 1e-6)


# ---------------------------------------------------------------------------- reachable subspace
def _rank(M: np.ndarray) -> int:
    """numpy.linalg.matrix_rank with a relative tolerance (numpy's default, max(m, n) eps, counts roundoff
    of 1e-17 on entries of 1e-3 as rank)."""
    return int(np.linalg.matrix_rank(M, rtol=1e-9)) if M.size else 0


def reachable_dim(A: np.ndarray, S: np.ndarray, E: np.ndarray, coupling: Coupling | None) -> int | None:
    """dim of the metric's reachable subspace from matrix ranks alone (None when a rank is ambiguous).

    pure (and paper): u = E z with S E z in range(A): rank(S E) + rank(A) - rank([A, S E]).
    free: the projection E^T R of R = {u : S u in range(A)}; R is the u-part of null([S, -A]).
    """
    if coupling is not Coupling.FREE:
        SE = S @ E
        AS = np.hstack([A, SE])
        if not all(well_separated(m) for m in (A, SE, AS)):
            return None
        return _rank(SE) + _rank(A) - _rank(AS)
    M = np.hstack([S, -A])
    if not well_separated(M):
        return None
    null = np.linalg.svd(M)[2][_rank(M) :].T  # (d + n, .)
    if not null.size:
        return 0
    U = null[: S.shape[1]]  # spans R (S has full column rank), not orthonormal
    if not well_separated(U):
        return None
    u = np.linalg.svd(U, full_matrices=False)[0]
    Q = u[:, : _rank(U)]  # orthonormal basis of R
    s = np.linalg.svd(E.T @ Q, compute_uv=False)  # cosines of the angles between R and the kept axes: in [0, 1]
    if np.any((s > 1e-12) & (s < 1e-6)):
        return None
    return int(np.sum(s > 1e-9))


@SETTINGS
@given(t=singular_postures, a=points, n=normals, model=models, coupling=couplings)
def test_reachable_dimension_is_the_rank_of_the_range_intersection(t, a, n, model, coupling):
    assume(np.all(np.linalg.norm(n, axis=1) > 0.1))
    J, r, nrm = setup(t, a, n)
    k = J.shape[0]
    res = assembled(J, r, nrm, model=model, coupling=coupling)
    for metric in (Metric.VELOCITY, Metric.ANGULAR):
        if model is ContactModel.PAPER:
            rows = shift_jacobian(J, -r)[:, :3] if metric is Metric.VELOCITY else J[:, 3:]
            A, S, E, c = rows.reshape(3 * k, -1), np.tile(np.eye(3), (k, 1)), np.eye(3), None
        else:
            H = constraint_rows(model, nrm)
            A = (H @ J).reshape(k * H.shape[1], -1)
            S = (H @ contact_twist_maps(r)).reshape(k * H.shape[1], 6)
            E = (
                np.vstack([np.eye(3), np.zeros((3, 3))])
                if metric is Metric.VELOCITY
                else np.vstack([np.zeros((3, 3)), np.eye(3)])
            )
            c = coupling
        expected = reachable_dim(A, S, E, c)
        assume(expected is not None)
        event(f"{metric.value} reachable dim {expected}")
        assert res[metric].reachable_dim[0] == expected, (metric, model, coupling)


def test_stretched_fingers_lose_directions():
    """An anchor for the rank property: every finger stretched (joint 3 = 0) has a rank-2 tip Jacobian."""
    t = np.full(9, 0.6)
    t[2::3] = 0.5  # joint 3 of every finger at angle 0
    J, r, nrm = setup(t, np.zeros(3), np.ones((3, 3)))
    A = J[:, :3].reshape(9, -1)  # hard-finger rows: the tip velocities
    assert np.linalg.matrix_rank(A) == 6
    S = (constraint_rows(ContactModel.HARD_FINGER, nrm) @ contact_twist_maps(r)).reshape(9, 6)
    E = np.vstack([np.eye(3), np.zeros((3, 3))])
    expected = reachable_dim(A, S, E, Coupling.PURE)
    assert expected < 3  # three stretched fingers cannot translate the object in every direction
    res = assemble(J, r, nrm, model="hard_finger", coupling="pure")
    assert res[Metric.VELOCITY].reachable_dim[0] == expected
    assert res[Metric.VELOCITY].minimum[0] == 0.0


# ---------------------------------------------------------------------------- scaling
@settings(SETTINGS, max_examples=max(EXAMPLES * 3 // 4, 1))
@example(**NEAR_LIMIT_1E12).xfail(reason="A's rank in its grey zone (a joint 1e-12 rad from its limit)")
@example(**NEAR_SINGULAR_FREE).xfail(reason="free coupling next to a singular posture keeps ~3 digits")
@given(
    t=postures,
    a=points,
    n=normals,
    model=models,
    coupling=couplings,
    s=st.sampled_from([0.5, 0.8, 1.7, 3.0]),
    seed=st.integers(0, 2**16),
)
def test_scaling_the_hand_scales_the_metrics(t, a, n, model, coupling, s, seed):
    assume(np.all(np.linalg.norm(n, axis=1) > 0.1))
    base = assembled(*setup(t, a, n), model=model, coupling=coupling)
    big = assembled(*setup(t, a, n, scale=s), model=model, coupling=coupling)
    p = random_directions(seed)
    for metric, power in ((Metric.VELOCITY, 2), (Metric.FORCE, -2), (Metric.ANGULAR, 0)):
        assert big[metric].reachable_dim[0] == base[metric].reachable_dim[0]
        if not conditioned(base[metric]):
            continue
        assert close(big[metric].values(p)[0], s**power * base[metric].values(p)[0], 1e-6), metric
        assert close(big[metric].maximum, s**power * base[metric].maximum, 1e-6), metric


def test_scaled_hand_is_the_built_in_hand_scaled():
    """The scaling property's premise: the same q puts every frame at s times its position."""
    q = q_of(np.full(9, 0.3), hand())
    a, b = hand().configuration(q), hand(3.0).configuration(q)
    for tip in ("f1_tip", "f2_tip", "f3_tip"):
        np.testing.assert_allclose(b.position(tip), 3.0 * a.position(tip), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model", [ContactModel.PAPER, ContactModel.HARD_FINGER])
def test_property_helpers_detect_a_wrong_scaling(model):
    """The scaling check can fail: M_v of the scaled hand is not s times (but s^2 times) the base one.

    (Under soft-finger and complete contacts three fingers cannot translate the object at all at this
    posture, M_v = 0 in every direction, which every scaling preserves.)
    """
    t, a, n = np.full(9, 0.3), np.array([0.0, 0.0, 0.05]), np.eye(3) + 0.1
    base = assemble(*setup(t, a, n), model=model)
    big = assemble(*setup(t, a, n, scale=2.0), model=model)
    p = random_directions(1)
    assert np.all(base[Metric.VELOCITY].values(p)[0] > 0)
    assert not close(big[Metric.VELOCITY].values(p)[0], 2.0 * base[Metric.VELOCITY].values(p)[0], 1e-6)
    assert close(big[Metric.VELOCITY].values(p)[0], 4.0 * base[Metric.VELOCITY].values(p)[0], 1e-9)


def test_force_metric_at_a_near_singular_posture():
    """Found by the reachable-dimension property: finger 2 at q2 = -pi/2, finger 3 at q2 = -pi/2 + 3e-10
    with q3 = 0. The force form's dual inverts the reduced cost on its "costly" basis, which is singular
    to rounding here: numpy's LinAlgError escapes instead of M_f = inf along the lost direction."""
    t = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.5, 1e-10, 0.5])
    res = assemble(*setup(t, np.zeros(3), np.tile([0.0, 0.0, 1.0], (3, 1))), metrics=["force"])
    assert res[Metric.FORCE].reachable_dim[0] >= 0
