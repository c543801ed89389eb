"""The one metric assembly (dexmanip.manipulability.assembly) against the exact Form path and closed forms.

The batched path (one SVD for N postures, closed-form reductions) must give the numbers of the exact path
(:class:`~dexmanip.manipulability.form.Form`, posture by posture, explicit subspaces) wherever both apply;
the standard models' couplings are the Schur complement (``free``) and the slice (``pure``) of the 6-D
twist form, and the force metric is the dual of the velocity metric.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import s1_grasp, skew, unit_sphere_directions

import dexmanip
from dexmanip import analyze, analyze_many
from dexmanip.contacts import Contact
from dexmanip.manipulability import Form, extrema
from dexmanip.manipulability.assembly import (
    assemble,
    constraint_rows,
    contact_twist_maps,
    grasp_matrix,
    metric_constraints,
    shift_jacobian,
    skew_batch,
)
from dexmanip.objects import GraspedObject
from dexmanip.vocabulary import ContactModel, Coupling, Metric

E_V = np.vstack([np.eye(3), np.zeros((3, 3))])
E_W = np.vstack([np.zeros((3, 3)), np.eye(3)])
STANDARD = [ContactModel.HARD_FINGER, ContactModel.SOFT_FINGER, ContactModel.COMPLETE]


def random_postures(hand: dexmanip.Hand, rng: np.random.Generator, n: int):
    """Contacts at the fingertips of n random postures, a centre near them: J (n, k, 6, nv), r, normals."""
    k = len(hand.fingers)
    J = np.zeros((n, k, 6, hand.nv))
    r = np.zeros((n, k, 3))
    for i in range(n):
        conf = hand.configuration(rng.uniform(hand.lower_limits, hand.upper_limits))
        tips = np.array([conf.position(f.tip_frame) for f in hand.fingers])
        centre = tips.mean(axis=0) + rng.normal(0.0, 0.005, 3)
        for c, f in enumerate(hand.fingers):
            J[i, c] = conf.jacobian(f.tip_frame)
        r[i] = tips - centre
    normals = r / np.linalg.norm(r, axis=-1, keepdims=True)
    return J, r, normals


def exact_form(metric: Metric, model: ContactModel, coupling: Coupling, J, r, normals) -> Form:
    """The metric's form of one posture, built here from its definition (constraints written out)."""
    k = J.shape[0]
    if model is ContactModel.PAPER:
        if metric is Metric.VELOCITY:
            A = np.vstack([J[c, :3] + skew(r[c]) @ J[c, 3:] for c in range(k)])  # J_iCv
        elif metric is Metric.ANGULAR:
            A = np.vstack([J[c, 3:] for c in range(k)])
        else:
            A = np.vstack([J[c, :3] for c in range(k)])
        form = Form.from_constraints(A, np.vstack([np.eye(3)] * k))
        return form.dual() if metric is Metric.FORCE else form
    rows, sel = [], []
    for c in range(k):
        H = {
            ContactModel.HARD_FINGER: np.hstack([np.eye(3), np.zeros((3, 3))]),
            ContactModel.SOFT_FINGER: np.vstack(
                [np.hstack([np.eye(3), np.zeros((3, 3))]), np.concatenate([np.zeros(3), normals[c]])[None]]
            ),
            ContactModel.COMPLETE: np.eye(6),
        }[model]
        G = np.block([[np.eye(3), skew(r[c]).T], [np.zeros((3, 3)), np.eye(3)]])
        rows.append(H @ J[c])
        sel.append(H @ G)
    twist = Form.from_constraints(np.vstack(rows), np.vstack(sel))
    E = E_W if metric is Metric.ANGULAR else E_V
    form = twist.slice(E) if coupling is Coupling.PURE else twist.project(E)
    return form.dual() if metric is Metric.FORCE else form


def assert_batch_matches_form(batch, i: int, form: Form, rtol: float = 1e-10) -> None:
    """Costs equal to ``rtol`` of their scale; eigenvalues within Weyl's bound |dl| <= ||dC||_2 <= 3 max |dC_ij|."""
    scale = np.abs(form.cost_matrix).max()
    np.testing.assert_allclose(batch.cost[i], form.cost_matrix, rtol=rtol, atol=rtol * scale)
    w = np.linalg.eigvalsh(form.cost_matrix)
    np.testing.assert_allclose(batch.eigenvalues[i], w, rtol=0, atol=3 * rtol * scale)
    ex = extrema(form)
    for got, lam, want in ((batch.maximum[i], w[0], ex.max), (batch.minimum[i], w[-1], ex.min)):
        assert got == pytest.approx(want, rel=3 * rtol * scale / lam + 1e-14)
    assert batch.isotropy[i] == pytest.approx(form.ellipsoid().isotropy, rel=6 * rtol * scale / w[0] + 1e-14)
    assert batch.reachable_dim[i] == form.reachable_dim == 3
    if w[1] - w[0] > 1e-6 * w[-1]:  # a unique best axis
        assert abs(float(batch.max_axis[i] @ ex.max_axis)) == pytest.approx(1.0, abs=1e-8)


# ---------------------------------------------------------------------- spatial helpers
def test_skew_batch_shift_and_twist_maps(rng):
    r = rng.normal(size=(4, 5, 3))
    a = rng.normal(size=(4, 5, 3))
    K = skew_batch(r)
    assert K.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", K, a), np.cross(r, a), atol=1e-15)
    np.testing.assert_allclose(K[1, 2], skew(r[1, 2]), atol=0)
    J = rng.normal(size=(4, 5, 6, 7))
    Js = shift_jacobian(J, r)
    qdot = rng.normal(size=7)
    v, w = J[..., :3, :] @ qdot, J[..., 3:, :] @ qdot
    np.testing.assert_allclose(Js[..., :3, :] @ qdot, v + np.cross(w, r), atol=1e-13)  # v_to = v_from + w x r
    np.testing.assert_array_equal(Js[..., 3:, :], J[..., 3:, :])
    G = contact_twist_maps(r)
    u = rng.normal(size=6)
    t = G[2, 3] @ u
    np.testing.assert_allclose(t[:3], u[:3] + np.cross(u[3:], r[2, 3]), atol=1e-15)  # v_i = v_A + w x r_i
    np.testing.assert_array_equal(t[3:], u[3:])


def test_constraint_rows_and_grasp_matrix(rng):
    n = unit_sphere_directions(3, rng)
    r = rng.normal(size=(3, 3)) * 0.02
    assert constraint_rows(ContactModel.HARD_FINGER, n).shape == (3, 3, 6)
    H = constraint_rows(ContactModel.SOFT_FINGER, 2.0 * n)
    np.testing.assert_allclose(H[1, 3, 3:], n[1], atol=1e-15)  # the torsion row is the unit normal
    np.testing.assert_array_equal(constraint_rows(ContactModel.COMPLETE, n)[0], np.eye(6))
    with pytest.raises(ValueError, match="paper"):
        constraint_rows(ContactModel.PAPER, n)
    G = grasp_matrix(r, n, ContactModel.HARD_FINGER)
    assert G.shape == (6, 9)
    for c in range(3):  # contact force f_i adds f_i to the resultant and r_i x f_i to the moment at A
        np.testing.assert_allclose(G[:, 3 * c : 3 * c + 3], np.vstack([np.eye(3), skew(r[c])]), atol=1e-15)
    Gs = grasp_matrix(r, n, ContactModel.SOFT_FINGER)
    np.testing.assert_allclose(Gs[3:, 4 * 2 + 3], n[2], atol=1e-15)  # a torsion moment about the normal


def test_metric_constraints_are_the_documented_rows(three_finger, rng):
    J, r, normals = random_postures(three_finger, rng, 2)
    A, S = metric_constraints(Metric.VELOCITY, ContactModel.PAPER, J, r, normals)
    assert A.shape == (2, 9, 9) and S.shape == (9, 3)
    np.testing.assert_allclose(A[1, 3:6], J[1, 1, :3] + skew(r[1, 1]) @ J[1, 1, 3:], atol=1e-15)
    np.testing.assert_array_equal(S, np.vstack([np.eye(3)] * 3))
    A, S = metric_constraints(Metric.VELOCITY, ContactModel.SOFT_FINGER, J, r, normals)
    assert A.shape == (2, 12, 9) and S.shape == (2, 12, 6)
    np.testing.assert_allclose(A[0, 7], normals[0, 1] @ J[0, 1, 3:], atol=1e-15)


# ---------------------------------------------------------------------- batched == exact
def conditioning_rtol(metric: Metric, model: ContactModel, J, r, normals) -> float:
    """How far two backward-stable computations of Q = S^T (A A^T)^{-1} S may differ, relative to |Q|.

    Forming (A A^T)^{-1} has relative condition number cond(A)^2; each path's backward error is a few
    max(m, n) eps. The batched path (one SVD, a closed-form Schur complement) and the exact one (its own SVD,
    explicit subspaces, dual of a slice of a dual) may thus differ by about max(m, n) eps cond(A)^2 (seen: up
    to 13 times that on these postures): 10 times that bound, never below 1e-12.
    """
    A, _ = metric_constraints(metric if model is ContactModel.PAPER else Metric.VELOCITY, model, J, r, normals)
    s = np.linalg.svd(A, compute_uv=False)
    return max(10 * max(A.shape) * np.finfo(float).eps * (s[0] / s[-1]) ** 2, 1e-12)


def hand_for(model: ContactModel | str) -> dexmanip.Hand:
    """Soft-finger rows (4 per contact) outnumber the built-in hand's 9 joints: the Allegro hand (16) takes them."""
    return dexmanip.load_hand("allegro_right" if model == "soft_finger" else "three_finger")


@pytest.mark.parametrize(
    ("model", "coupling"),
    [(ContactModel.PAPER, Coupling.PURE)] + [(m, c) for m in STANDARD for c in (Coupling.PURE, Coupling.FREE)],
)
def test_batched_path_equals_the_exact_form_on_well_conditioned_postures(model, coupling, rng):
    J, r, normals = random_postures(hand_for(model), rng, 40)
    metrics = [Metric.VELOCITY, Metric.FORCE] if model is ContactModel.PAPER else list(Metric)
    asm = assemble(J, r, normals, model=model, coupling=coupling, metrics=metrics)
    checked = 0
    for metric in metrics:
        batch = asm[metric]
        assert len(batch) == 40
        if model is ContactModel.COMPLETE:  # 18 welded rows, 9 joints: every posture takes the exact path
            assert batch.n_exact == 40 and not batch.batched.any()
            for i in range(0, 40, 8):
                ref = exact_form(metric, model, coupling, J[i], r[i], normals[i])
                assert batch.reachable_dim[i] == ref.reachable_dim
                assert batch.maximum[i] == pytest.approx(extrema(ref).max, rel=1e-10)
            continue
        assert batch.batched.sum() >= 30, f"{metric}: only {batch.batched.sum()} postures batched"
        for i in np.flatnonzero(batch.batched):
            ref = exact_form(metric, model, coupling, J[i], r[i], normals[i])
            assert_batch_matches_form(batch, int(i), ref, rtol=conditioning_rtol(metric, model, J[i], r[i], normals[i]))
            checked += 1
        # the batch's own exact-path forms are the definition's too
        for i, form in batch.exact_forms.items():
            ref = exact_form(metric, model, coupling, J[i], r[i], normals[i])
            assert form.reachable_dim == ref.reachable_dim
            p = unit_sphere_directions(5, rng)
            np.testing.assert_allclose(form.metric(p), ref.metric(p), rtol=1e-8)
    assert checked > 0 or model is ContactModel.COMPLETE


def test_values_along_directions_equal_the_forms(three_finger, rng):
    J, r, normals = random_postures(three_finger, rng, 25)
    asm = assemble(J, r, normals, model="hard_finger", coupling="free")
    batch = asm["velocity"]
    P = unit_sphere_directions(7, rng)
    vals = batch.values(P)
    assert vals.shape == (25, 7) and batch.values(P[0]).shape == (25,)
    for i in range(25):
        np.testing.assert_allclose(vals[i], batch.form(i).metric(P), rtol=1e-10)
        np.testing.assert_allclose(vals[i], 1.0 / np.einsum("ji,ik,jk->j", P, batch.form(i).cost_matrix, P), rtol=1e-10)


def test_the_paper_angular_metric_takes_the_exact_path(three_finger, rng):
    """Joints 2 and 3 are parallel: each finger's angular block has rank 2 and no posture is well conditioned."""
    J, r, normals = random_postures(three_finger, rng, 10)
    batch = assemble(J, r, normals, metrics=["angular"])["angular"]
    assert batch.n_exact == 10 and not batch.batched.any()
    assert np.all(np.isnan(batch.cost))
    for i in range(10):
        ref = exact_form(Metric.ANGULAR, ContactModel.PAPER, Coupling.PURE, J[i], r[i], normals[i])
        assert batch.reachable_dim[i] == ref.reachable_dim
        assert batch.maximum[i] == pytest.approx(extrema(ref).max, rel=1e-10)


# ---------------------------------------------------------------------- couplings and duals, closed forms
def test_free_coupling_is_the_schur_complement_and_equals_form_project(three_finger, rng):
    J, r, normals = random_postures(three_finger, rng, 20)
    pure = assemble(J, r, normals, model="hard_finger", coupling="pure")
    free = assemble(J, r, normals, model="hard_finger", coupling="free")
    n_checked = 0
    for i in range(20):
        if not (free["velocity"].batched[i] and free["angular"].batched[i] and pure.twist_batched[i]):
            continue
        Q = pure.twist_cost[i]
        twist = Form.from_matrix(Q)
        for metric, keep, other, E in (
            (Metric.VELOCITY, slice(0, 3), slice(3, 6), E_V),
            (Metric.ANGULAR, slice(3, 6), slice(0, 3), E_W),
        ):
            schur = Q[keep, keep] - Q[keep, other] @ np.linalg.solve(Q[other, other], Q[other, keep])
            scale = np.abs(schur).max()
            np.testing.assert_allclose(free[metric].cost[i], schur, rtol=1e-10, atol=1e-10 * scale)
            np.testing.assert_allclose(twist.project(E).cost_matrix, schur, rtol=1e-9, atol=1e-9 * scale)
            np.testing.assert_allclose(pure[metric].cost[i], Q[keep, keep], rtol=1e-12, atol=1e-12 * np.abs(Q).max())
            # freeing the other half never costs more: M_free >= M_pure along every direction
            p = unit_sphere_directions(10, rng)
            assert np.all(free[metric].values(p)[i] >= pure[metric].values(p)[i] * (1 - 1e-10))
        # Q is G (J J^T)^{-1} G^T with the literature's grasp matrix
        G = grasp_matrix(r[i], normals[i], ContactModel.HARD_FINGER)
        Jc = np.vstack([J[i, c, :3] for c in range(3)])
        ref = G @ np.linalg.inv(Jc @ Jc.T) @ G.T
        np.testing.assert_allclose(Q, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        n_checked += 1
    assert n_checked >= 10


@pytest.mark.parametrize(("model", "coupling"), [("paper", "pure"), ("hard_finger", "pure"), ("soft_finger", "free")])
def test_force_metric_is_the_dual_of_its_velocity_form(model, coupling, rng):
    J, r, normals = random_postures(hand_for(model), rng, 20)
    asm = assemble(J, r, normals, model=model, coupling=coupling)
    force = asm["force"]
    n_checked = 0
    for i in np.flatnonzero(force.batched):
        if model == "paper":  # G_if = I: the fingertips' linear Jacobians, not shifted to the CoM
            primal = Form.from_constraints(np.vstack(J[i, :, :3]), np.vstack([np.eye(3)] * 3))
            direct = np.linalg.inv(sum(np.linalg.inv(Jv @ Jv.T) for Jv in J[i, :, :3]))
        else:
            primal = Form.from_matrix(asm[Metric.VELOCITY].cost[i])
            direct = np.linalg.inv(asm[Metric.VELOCITY].cost[i])
        dual = primal.dual()
        scale = np.abs(direct).max()
        np.testing.assert_allclose(force.cost[i], dual.cost_matrix, rtol=1e-10, atol=1e-10 * scale)
        np.testing.assert_allclose(force.cost[i], direct, rtol=1e-10, atol=1e-10 * scale)
        # and the dual's extrema: max M_f = 1 / lambda_min(C^-1) = lambda_max of the primal cost
        assert force.maximum[i] == pytest.approx(np.linalg.eigvalsh(primal.cost_matrix)[-1], rel=1e-10)
        n_checked += 1
    assert n_checked >= 15


# ---------------------------------------------------------------------- analyze_many == analyze
@pytest.mark.parametrize(("model", "coupling"), [("paper", "pure"), ("soft_finger", "free")])
def test_analyze_many_equals_analyze_of_each_postures_own_grasp(model, coupling, three_finger, rng):
    hand = three_finger
    q0 = hand.q_from_fingers({"f1": [0.0, 0.5, 1.5], "f2": [1.0, 0.5, 1.5], "f3": [2.1, 0.5, 1.5]})
    conf0 = hand.configuration(q0)
    offsets = {f.tip_frame: rng.normal(0.0, 0.002, 3) for f in hand.fingers}  # welded points off the tip origins
    tips = {link: conf0.point_position(link, off) for link, off in offsets.items()}
    obj = GraspedObject.sphere(0.02, np.mean(list(tips.values()), axis=0))
    contacts = [Contact(f"c{i}", link, obj.to_object(p)) for i, (link, p) in enumerate(tips.items())]
    base = dexmanip.Grasp(hand, obj, contacts, q=q0, model=model, surface_tolerance=1.0)
    Q = rng.uniform(hand.lower_limits, hand.upper_limits, size=(200, hand.nq))
    metrics = list(Metric)
    asm = analyze_many(base, Q, metrics=metrics, coupling=coupling)
    for i in range(200):
        conf = hand.configuration(Q[i])
        moved = [Contact(c.name, c.link, obj.to_object(conf.point_position(c.link, offsets[c.link]))) for c in contacts]
        own = analyze(dexmanip.Grasp(hand, obj, moved, q=Q[i], model=model, surface_tolerance=1.0), coupling=coupling)
        for metric in metrics:
            batch, summary = asm[metric], own.summary(metric)
            ex = summary.extrema
            assert batch.reachable_dim[i] == ex.reachable_dim
            # both sides compute the same Jacobians along different Pinocchio calls (rounding 1e-17); a
            # posture on the exact path is ill conditioned (s_min < 1e-7 s_max), which amplifies that
            rel = 1e-9 if batch.batched[i] else 1e-8
            assert batch.maximum[i] == pytest.approx(ex.max, rel=rel, abs=1e-300)
            assert batch.minimum[i] == pytest.approx(ex.min, rel=rel, abs=1e-300)
            if ex.reachable_dim == 3 and np.isfinite(ex.max):
                np.testing.assert_allclose(
                    batch.form(i).cost_matrix,
                    summary.matrix,
                    rtol=1e-9,
                    atol=1e-9 * np.abs(summary.matrix).max(),
                )
    assert asm.model == model and (asm.coupling is None) == (model == "paper")


def test_analyze_many_checks_its_input(three_finger):
    from conftest import s1_grasp

    with pytest.raises(dexmanip.ConfigurationError, match=r"shape \(N, 9\)"):
        analyze_many(s1_grasp(), np.zeros((3, 4)))
    with pytest.raises(dexmanip.ConfigurationError, match="non-finite"):
        analyze_many(s1_grasp(), np.full((2, 9), np.nan))


@pytest.mark.parametrize(("q3", "near"), [(1e-9, True), (0.3, False), (0.0, False)])
def test_near_singular_is_the_kept_singular_value_ratio_of_each_metrics_jacobian(q3, near):
    """A finger all but straight (its last joint at 1e-9 rad) cannot push along itself: the stacked J_v
    (the paper model's force constraint) keeps a singular value 1e-9-ish of its largest. At 0.3 rad it is
    well conditioned; exactly straight, the rank drops and the exact path takes the subspace (no warning)."""
    import pinocchio as pin

    hand = dexmanip.load_hand("three_finger")
    q = np.array([0.0, 0.6, 1.2, 2.1, 0.6, 1.2, 4.2, 0.4, q3])
    model, data = hand.model, hand.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tips = [f"f{i}_tip" for i in (1, 2, 3)]
    J = np.stack([pin.getFrameJacobian(model, data, model.getFrameId(t), pin.LOCAL_WORLD_ALIGNED) for t in tips])
    p = np.stack([data.oMf[model.getFrameId(t)].translation for t in tips])
    r = p - p.mean(axis=0)
    normals = -r / np.linalg.norm(r, axis=1, keepdims=True)
    asm = assemble(J, r, normals, model="paper")
    s = np.linalg.svd(J[:, :3, :].reshape(9, -1), compute_uv=False)  # the force metric's A: stacked J_v
    kept = s[s > 1e-10 * s[0]]
    flagged = asm.near_singular(0)
    assert (Metric.FORCE in flagged) is near
    assert asm.conditioning(Metric.FORCE)[0] == pytest.approx(kept[-1] / kept[0], rel=1e-6)
    if near:
        assert flagged[Metric.FORCE] == pytest.approx(asm.conditioning(Metric.FORCE)[0], rel=1e-12)


def test_analyze_warns_near_a_singularity():
    hand = dexmanip.load_hand("three_finger")
    q = np.array([0.0, 0.6, 1.2, 2.1, 0.6, 1.2, -2.1, 0.4, 1e-9])
    tips = np.stack([hand.configuration(q).position(f"f{i}_tip") for i in (1, 2, 3)])
    centre = tips.mean(axis=0)
    obj = GraspedObject.sphere(float(np.linalg.norm(tips - centre, axis=1).mean()), centre)
    contacts = [Contact(name=f"c{i}", link=f"f{i}_tip", p_object=tips[i - 1] - centre) for i in (1, 2, 3)]
    result = analyze(dexmanip.Grasp(hand=hand, obj=obj, contacts=contacts, q=q))
    (line,) = [w for w in result.warnings if "singularity" in w]
    assert line.startswith("near a kinematic singularity (force metric)")
    assert result.force.extrema.max > 1e12 * result.force.extrema.min  # what the warning is about


def test_free_coupling_under_the_paper_model_is_an_error():
    """The paper model has no twist form to take a Schur complement of: 'free' was silently ignored."""
    s1 = dexmanip.place(s1_grasp())
    J = s1.contact_jacobians()
    r = s1.p_world_contacts - s1.p_world_reference(None)
    with pytest.raises(dexmanip.ConfigurationError, match="coupling 'free' is for the standard contact models"):
        assemble(J, r, s1.normals_world, model="paper", coupling="free")
    assemble(J, r, s1.normals_world, model="paper", coupling="pure")  # the default is fine


# ---------------------------------------------------------------------- unconstrained directions: M = inf
def contacts_at_tips(hand: dexmanip.Hand, tips: tuple[str, ...], n: int, scale: float):
    """n seeded postures (the same joint angles at every scale), contacts at ``tips``, a centre near them."""
    rng = np.random.default_rng(7)
    Q = rng.uniform(hand.lower_limits, hand.upper_limits, (n, hand.nq))
    offsets = rng.normal(0.0, 0.005 * scale, (n, 3))
    J = np.zeros((n, len(tips), 6, hand.nv))
    r = np.zeros((n, len(tips), 3))
    for i in range(n):
        conf = hand.configuration(Q[i])
        p = np.stack([conf.position(t) for t in tips])
        J[i] = np.stack([conf.jacobian(t) for t in tips])
        r[i] = p - (p.mean(axis=0) + offsets[i])
    return J, r, r / np.linalg.norm(r, axis=-1, keepdims=True)


def selection_null_space(model: ContactModel, r, normals) -> np.ndarray:
    """Twists [v; w] at the centre that move no constrained component of any contact: the SVD's null space of S.

    Give r in units of the grasp's size (r / scale): the SVD's rank test is not unit-free (a v column is 1, a
    w column |r|), while null(S) only scales its v part with the unit (v = -w x r).
    """
    blocks = []
    for ri, ni in zip(r, normals, strict=True):
        G = np.block([[np.eye(3), skew(ri).T], [np.zeros((3, 3)), np.eye(3)]])  # twist at the centre -> at C_i
        blocks.append(G[:3] if model is ContactModel.HARD_FINGER else np.vstack([G[:3], ni @ G[3:]]))
    S = np.vstack(blocks)
    _, s, vt = np.linalg.svd(S)
    rank = int(np.sum(s > 1e-6 * s[0]))  # the genuine singular values here are far above 1e-6 of the largest
    return vt[rank:].T


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
@pytest.mark.parametrize("model", [ContactModel.HARD_FINGER, ContactModel.SOFT_FINGER])
def test_directions_the_contacts_leave_free_are_unbounded_at_every_scale(model, scale):
    """Two hard-finger contacts leave the spin about the line through them free; one soft finger, the rotations
    about the axes through it normal to n. M_w along them is inf, batched or not, whatever the hand's size
    (rounding used to leave M_w = 1e15 to 1e19 on about half of the postures)."""
    n = 12
    if model is ContactModel.HARD_FINGER:  # the built-in hand with every length times ``scale``
        lengths = {"l1": 0.020, "l2": 0.030, "l3": 0.020, "r_object": 0.020}
        hand = dexmanip.load_hand("three_finger", **{k: v * scale for k, v in lengths.items()})
        J, r, normals = contacts_at_tips(hand, ("f1_tip", "f2_tip"), n, scale)
    else:  # one Allegro fingertip (4 joints: full row rank); lengths scaled in the Jacobians and the arms
        J, r, normals = contacts_at_tips(dexmanip.load_hand("allegro_right"), ("link_3.0_tip",), n, 1.0)
        J[..., :3, :] *= scale
        r = r * scale
    batched = assemble(J, r, normals, model=model, coupling="free")["angular"]
    for i in range(n):
        null = selection_null_space(model, r[i] / scale, normals[i])
        assert null.shape[1] == (1 if model is ContactModel.HARD_FINGER else 2)
        spins = null[3:].T / np.linalg.norm(null[3:].T, axis=1, keepdims=True)  # their rotation axes
        if model is ContactModel.HARD_FINGER:  # the null twist is the spin about the line through the contacts
            line = (r[i, 1] - r[i, 0]) / np.linalg.norm(r[i, 1] - r[i, 0])
            assert abs(spins[0] @ line) == pytest.approx(1.0, abs=1e-9)
        alone = assemble(J[i], r[i], normals[i], model=model, coupling="free")
        for batch, j in ((batched, i), (alone["angular"], 0)):
            M = batch.values(spins)[j]
            assert np.all(np.isinf(M)), (i, M)
            assert batch.maximum[j] == np.inf
            assert batch.form(j).free_dim == null.shape[1]
        assert alone.twist_form(0).free_dim == null.shape[1]
        if model is ContactModel.HARD_FINGER:  # an axis across the line is constrained: finite
            assert np.isfinite(batched.values(normals[i, 0])[i])


@pytest.mark.parametrize(("model", "coupling"), [("paper", "pure"), ("hard_finger", "free"), ("soft_finger", "pure")])
def test_rank_verdicts_do_not_depend_on_the_hands_size(model, coupling):
    """Reachable and unconstrained dimensions of every metric, with 1, 2 and 3 contacts on the built-in hand
    scaled by 1e-3, 1 and 1e3: the same at every scale; the twist's unconstrained dimension is that of the
    null space of S (SVD here)."""
    verdicts = []
    for scale in (1e-3, 1.0, 1e3):
        lengths = {"l1": 0.020, "l2": 0.030, "l3": 0.020, "r_object": 0.020}
        hand = dexmanip.load_hand("three_finger", **{k: v * scale for k, v in lengths.items()})
        verdict = []
        for tips in (("f1_tip",), ("f1_tip", "f2_tip"), ("f1_tip", "f2_tip", "f3_tip")):
            J, r, normals = contacts_at_tips(hand, tips, 6, scale)
            asm = assemble(J, r, normals, model=model, coupling=coupling)
            for i in range(6):
                verdict.append(tuple((int(asm[m].reachable_dim[i]), asm[m].form(i).free_dim) for m in Metric))
                if model != "paper":
                    null = selection_null_space(ContactModel(model), r[i] / scale, normals[i])
                    assert asm.twist_form(i).free_dim == null.shape[1], (scale, tips, i)
        verdicts.append(verdict)
    assert verdicts[0] == verdicts[1] == verdicts[2]
