"""Problem 2 (dexmanip.studies.optimize): against an exhaustive per-finger search, finite differences, the
trajectory objective, independent constraint checks and seeded reproducibility."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from conftest import MODELS

from dexmanip.analysis import analyze, analyze_many
from dexmanip.collision import chain_points, finger_clearances
from dexmanip.errors import ConfigurationError
from dexmanip.grasp import contact_offset, place
from dexmanip.io.files import load_grasp
from dexmanip.objects import GraspedObject
from dexmanip.quality import force_closure_lp, primitive_wrenches
from dexmanip.studies.optimize import (
    Constraints,
    SearchSettings,
    optimization_problem,
    optimize,
    task_gradient,
)
from dexmanip.studies.optimize.functions import LocalFunctions
from dexmanip.vocabulary import Status

S1_FILE = MODELS / "grasps" / "paper_s1.yaml"
S1_PUSH_X = 1.0576272513301355e-05  # M_v(+x) of S1 [m^2]
L1, L2, L3, R = 0.020, 0.030, 0.020, 0.020
UNCONSTRAINED = Constraints(stability="none", finger_collisions=False)
DIRECTIONS = {"+x": (1.0, 0.0, 0.0), "+z": (0.0, 0.0, 1.0), "diagonal": (1.0, 1.0, 1.0)}


@pytest.fixture(scope="module")
def s1():
    return load_grasp(S1_FILE)


# ---------------------------------------------------------------------- exhaustive per-finger search
def _finger_costs(R_base, t_base, centre, p, th1, th2):
    """c = p^T (J_Cv J_Cv^T)^{-1} p of one 3R finger of the built-in hand with its tip on the sphere.

    Independent of dexmanip's kinematics: the paper-notes' finger (tip in the base frame at
    ((l2 c2 + l3 c23) c1, (l2 c2 + l3 c23) s1, l1 + l2 s2 + l3 s23)), theta_3 solved in closed form so that
    the tip lies on the sphere (both solutions), joint limits, no link centre line inside the sphere (the last
    link leaves the contact outwards). Infeasible postures get inf. Returns (c, theta1, theta2, theta3).
    """
    T1, T2 = (a.ravel() for a in np.meshgrid(th1, th2, indexing="ij"))
    c_b = R_base.T @ (centre - t_base)
    p_b = R_base.T @ p
    c1, s1 = np.cos(T1), np.sin(T1)
    u = np.stack([c1, s1, np.zeros_like(c1)], -1)
    E = np.stack([L2 * np.cos(T2) * c1, L2 * np.cos(T2) * s1, L1 + L2 * np.sin(T2)], -1)  # joint 3
    D = E - c_b
    Du, Dz = np.einsum("ni,ni->n", D, u), D[:, 2]
    rho, psi = np.hypot(Du, Dz), np.arctan2(Dz, Du)
    kappa = (R**2 - np.einsum("ni,ni->n", D, D) - L3**2) / (2 * L3)
    out = []
    for sign in (1.0, -1.0):
        phi = psi + sign * np.arccos(np.clip(kappa / np.where(rho > 0, rho, 1.0), -1.0, 1.0))
        T3 = (phi - T2 + np.pi) % (2 * np.pi) - np.pi
        phi = T2 + T3
        tip = E + L3 * np.stack([np.cos(phi) * c1, np.cos(phi) * s1, np.sin(phi)], -1)
        reach = L2 * np.cos(T2) + L3 * np.cos(phi)
        height = L2 * np.sin(T2) + L3 * np.sin(phi)
        Jv = np.stack(
            [
                np.stack([-reach * s1, reach * c1, 0 * c1], -1),
                np.stack([-height * c1, -height * s1, reach], -1),
                np.stack([-L3 * np.sin(phi) * c1, -L3 * np.sin(phi) * s1, L3 * np.cos(phi)], -1),
            ],
            -1,
        )
        axis = np.stack([s1, -c1, 0 * c1], -1)  # joints 2 and 3 (axis x radial = +z)
        Jw = np.stack([np.broadcast_to([0.0, 0.0, 1.0], axis.shape), axis, axis], -1)
        r = tip - c_b
        rx = np.zeros((len(T1), 3, 3))
        rx[:, 0, 1], rx[:, 0, 2], rx[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
        rx[:, 1, 0], rx[:, 2, 0], rx[:, 2, 1] = r[:, 2], -r[:, 1], r[:, 0]
        A = Jv + rx @ Jw  # J_Cv = J_v + [r x] J_w
        U, sv, _ = np.linalg.svd(A)
        with np.errstate(all="ignore"):
            c = np.sum((np.einsum("nji,j->ni", U, p_b) / sv) ** 2, axis=1)

        def seg_dist(a, b):
            ab = b - a
            t = np.clip(np.einsum("ni,ni->n", c_b - a, ab) / np.maximum(np.einsum("ni,ni->n", ab, ab), 1e-30), 0, 1)
            return np.linalg.norm(a + ab * t[:, None] - c_b, axis=1)

        j2 = np.broadcast_to([0.0, 0.0, L1], E.shape)
        clear = np.minimum(seg_dist(0 * E, j2), seg_dist(j2, E)) - R
        outward = np.einsum("ni,ni->n", r / np.linalg.norm(r, axis=1, keepdims=True), E - tip)
        ok = (np.abs(kappa) <= rho) & (np.abs(T3) <= 3 * np.pi / 4) & (clear >= 0) & (outward >= 0)
        ok &= sv[:, -1] > 1e-12 * sv[:, 0]
        out.append((np.where(ok, c, np.inf), T1, T2, T3))
    c = np.concatenate([o[0] for o in out])
    return c, *(np.concatenate([o[i] for o in out]) for i in (1, 2, 3))


def _finger_minimum(R_base, t_base, centre, p) -> float:
    """min c over the finger's contact manifold: a 2 deg grid, then three zooms around the 10 best cells."""
    lim2 = np.pi / 2
    c, T1, T2, _ = _finger_costs(
        R_base, t_base, centre, p, np.linspace(-np.pi, np.pi, 181), np.linspace(-lim2, lim2, 91)
    )
    best = np.inf
    for i in np.argsort(c)[:10]:
        if not np.isfinite(c[i]):
            break
        t1, t2, w = T1[i], T2[i], np.radians(2.0)
        for _ in range(3):
            th1 = np.clip(np.linspace(t1 - w, t1 + w, 41), -np.pi, np.pi)
            th2 = np.clip(np.linspace(t2 - w, t2 + w, 41), -lim2, lim2)
            cz, Z1, Z2, _ = _finger_costs(R_base, t_base, centre, p, th1, th2)
            j = int(np.argmin(cz))
            t1, t2, w = Z1[j], Z2[j], w / 15
            best = min(best, float(cz[j]))
    return best


def exhaustive_push(grasp, p) -> float:
    """max M_v(p) of the built-in hand without stability and finger-finger constraints: 1 / sum_i min c_i."""
    model = grasp.hand.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    p = np.asarray(p, float) / np.linalg.norm(p)
    total = 0.0
    for f in grasp.hand.fingers:
        base = data.oMf[model.getFrameId(f.name + "_base")]
        total += _finger_minimum(base.rotation, base.translation, grasp.obj.position, p)
    return 1.0 / total


def test_exhaustive_finger_model_is_the_hand(s1):
    """The independent finger model agrees with Pinocchio's kinematics (so the exhaustive search is valid)."""
    model = s1.hand.model
    data = model.createData()
    q = np.random.default_rng(3).uniform(-1, 1, model.nq)
    pin.framesForwardKinematics(model, data, q)
    base = data.oMf[model.getFrameId("f1_base")]
    c1, s1_, c2, phi = np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), q[1] + q[2]
    tip = np.array([(L2 * c2 + L3 * np.cos(phi)) * c1, (L2 * c2 + L3 * np.cos(phi)) * s1_, 0.0])
    tip[2] = L1 + L2 * np.sin(q[1]) + L3 * np.sin(phi)
    np.testing.assert_allclose(base.act(tip), data.oMf[model.getFrameId("f1_tip")].translation, atol=1e-12)
    # and the S1 value of M_v(+x) through the exhaustive cost function at S1's joints
    centre, p = s1.obj.position, np.array([1.0, 0.0, 0.0])
    total = 0.0
    for f in s1.hand.fingers:
        b = data.oMf[model.getFrameId(f.name + "_base")]
        th = np.array(s1.q)[list(f.idx_q)]
        c, _, _, T3 = _finger_costs(b.rotation, b.translation, centre, p, th[:1], th[1:2])
        total += float(c[np.argmin(np.abs(T3 - th[2]))])
    assert 1.0 / total == pytest.approx(S1_PUSH_X, rel=1e-9)


@pytest.fixture(scope="module")
def unconstrained_runs(s1):
    runs = {}
    for key, d in DIRECTIONS.items():
        problem = optimization_problem(s1, d, constraints=UNCONSTRAINED, name=f"free_{key}")
        runs[key] = optimize(problem)
    return runs


@pytest.mark.parametrize("key", list(DIRECTIONS))
def test_unconstrained_optimum_is_each_fingers_own(s1, unconstrained_runs, key):
    """Without stability and finger-finger constraints M_v(p) separates: the optimum of the exhaustive search."""
    exhaustive = exhaustive_push(s1, DIRECTIONS[key])
    result = unconstrained_runs[key]
    assert result.is_feasible()
    assert result.value == pytest.approx(exhaustive, rel=5e-3)
    if key == "+x":
        assert 4.10e-4 < exhaustive < 4.14e-4  # paper-notes: about 4.12e-4 m^2
        assert result.value > 35 * S1_PUSH_X


# ---------------------------------------------------------------------- gradients
def _at_tips(grasp, q, model):
    """The grasp at q with every contact at its link point (its offset or the finger's pad point, else the
    link's origin): where the optimiser keeps it."""
    conf = grasp.hand.configuration(q)
    points, offsets = [], []
    for c in grasp.contacts:
        offset = contact_offset(grasp.hand, c)
        offsets.append(np.zeros(3) if offset is None else np.asarray(offset, dtype=float))
        points.append(grasp.obj.to_object(conf.point_position(c.link, offsets[-1])))
    # explicit offsets: the contacts are these link points on both sides (a shape's would roll in the optimiser)
    contacts = [replace(c, p_object=t, offset=o) for c, t, o in zip(grasp.contacts, points, offsets, strict=True)]
    return replace(grasp, model=model, q=q, ik_start=None, contacts=contacts)


@pytest.mark.parametrize(
    ("hand", "model", "metric", "coupling"),
    [
        ("three_finger", "paper", "velocity", "pure"),
        ("three_finger", "paper", "force", "pure"),
        ("three_finger", "hard_finger", "velocity", "free"),
        ("three_finger", "hard_finger", "angular", "pure"),
        ("three_finger", "hard_finger", "force", "free"),
        ("allegro", "soft_finger", "velocity", "free"),  # the normals' rows move too
        ("allegro", "paper", "velocity", "pure"),
    ],
)
def test_gradient_matches_finite_differences(s1, hand, model, metric, coupling):
    """dM/dq (exact, through Pinocchio's kinematic Hessians) against central differences of analyze_many."""
    rng = np.random.default_rng(11)
    base = s1 if hand == "three_finger" else load_grasp(MODELS / "grasps" / "allegro_sphere.yaml")
    q0 = np.array(s1.q) if hand == "three_finger" else place(base).q
    n = base.hand.nv
    q = np.clip(q0 + rng.normal(0.0, 0.15, n), base.hand.lower_limits + 0.01, base.hand.upper_limits - 0.01)
    grasp = _at_tips(base, q, model)
    dirs = np.array([[1.0, 0.0, 0.0], [0.2, -0.5, 0.8]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    problem = optimization_problem(grasp, dirs, metric=metric, coupling=coupling)
    values, grad = task_gradient(problem, q)
    placed = place(grasp)
    h = 1e-6
    Q = np.concatenate([q[None], q + h * np.eye(n), q - h * np.eye(n)])
    v = analyze_many(placed, Q, metrics=(metric,), coupling=coupling)[metric].values(dirs)
    np.testing.assert_allclose(values, v[0], rtol=1e-12)
    fd = ((v[1 : n + 1] - v[n + 1 :]) / (2 * h)).T
    scale = np.abs(fd).max()
    assert scale > 0
    assert np.abs(grad - fd).max() <= 1e-6 * scale


def test_difference_fallback_equals_exact_gradient(s1):
    """Where the assembly takes its exact path the gradient is differenced in one assembly: same numbers."""
    q = np.array(s1.q) + 0.1
    problem = optimization_problem(_at_tips(s1, q, "paper"), [[1.0, 0.0, 0.0], [0.0, 0.3, 1.0]])
    functions = LocalFunctions(problem)
    _, fast = functions.values(q)
    assert fast
    exact = functions.gradient(q, "exact")
    differenced = functions.gradient(q, "differences")
    assert np.abs(exact - differenced).max() <= 1e-6 * np.abs(exact).max()


def test_constraint_jacobians_match_finite_differences(s1):
    """Every constraint of the local solve: its Jacobian against central differences at a generic posture."""
    rng = np.random.default_rng(5)
    q = np.array(s1.q) + rng.normal(0.0, 0.1, 9)
    problem = optimization_problem(_at_tips(s1, q, "paper"), [1.0, 0.0, 0.0])
    functions = LocalFunctions(problem)
    assert functions.uses_geometry  # the built-in hand has collision geometry

    # object: the half-space of each last link and every segment; fingers: every segment pair
    for name in ("surface", "object", "fingers", "geometry", "stability"):
        # coal's distances are good to about 1e-9 m (GJK): a larger step for them
        h, rtol = (1e-4, 1e-3) if name == "geometry" else (1e-6, 1e-4)
        value, jac = functions.constraint(name, q)
        jac = np.atleast_2d(jac)
        fd = np.stack(
            [
                (functions.constraint(name, q + h * e)[0] - functions.constraint(name, q - h * e)[0]) / (2 * h)
                for e in np.eye(9)
            ],
            axis=-1,
        ).reshape(jac.shape)
        assert np.all(np.isfinite(value)), name
        scale = max(np.abs(fd).max(), 1e-12)
        assert np.abs(jac - fd).max() <= rtol * scale, name


# ---------------------------------------------------------------------- the default constraints
@pytest.fixture(scope="module")
def push_x(s1):
    search = SearchSettings(starts=6, manifold_samples=24)  # default constraints, a smaller search
    return optimize(optimization_problem(s1, [1.0, 0.0, 0.0], name="push_x", search=search))


def _segments(conf, hand):
    out = {}
    for f in hand.fingers:
        _, pts = chain_points(conf, f)
        out[f.name] = list(itertools.pairwise(pts))
    return out


def test_default_constraints_push_x(s1, push_x, unconstrained_runs):
    """Force closure (LP test), no link inside the ball, fingers apart, joints in limits: and far above S1."""
    result = push_x
    assert result.base_value == pytest.approx(S1_PUSH_X, rel=1e-9)
    assert result.is_feasible()
    assert result.value > 10 * S1_PUSH_X
    placed = place(result.best)
    P = np.stack([s.p_world for s in placed.contact_states])
    N = np.stack([s.normal_world for s in placed.contact_states])
    W = primitive_wrenches(P, N, s1.obj.position, friction=0.5, cone_edges=8, torque_length=0.02)
    assert force_closure_lp(W)
    assert result.report.epsilon > 0 and result.report.force_closure
    assert all(fc.clearance > -1e-9 for fc in finger_clearances(placed.configuration, s1.obj))
    # the hand's collision geometry (what place, compare and sweep check): no link in the ball, fingers apart
    assert placed.collisions.method == "geometry"
    assert placed.collisions.min_finger_object().distance > -1e-6
    assert placed.collisions.min_finger_finger().distance > -1e-6
    assert not placed.warnings
    # finger-finger: brute-force sampled distances between link centre lines of different fingers
    segs = _segments(placed.configuration, s1.hand)
    t = np.linspace(0.0, 1.0, 201)[:, None]
    names = list(segs)
    closest = np.inf
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            for a0, a1 in segs[a]:
                for b0, b1 in segs[b]:
                    pa, pb = a0 + t * (a1 - a0), b0 + t * (b1 - b0)
                    closest = min(closest, float(np.min(np.linalg.norm(pa[:, None] - pb[None], axis=2))))
    assert closest >= 2 * 0.0025 - 1e-6
    assert result.report.finger_finger_distance == pytest.approx(closest - 0.005, abs=1e-5)
    q = np.array(result.best.q)
    assert np.all(q >= s1.hand.lower_limits - 1e-12) and np.all(q <= s1.hand.upper_limits + 1e-12)
    # the grasp without these constraints is not force closure: the constraints are active
    free = unconstrained_runs["+x"]
    assert free.value > result.value
    assert not free.report.force_closure or free.report.finger_finger_distance < 0
    text = result.describe()
    assert "improvement" in text and f"{result.value / S1_PUSH_X:.2f}x" in text


def test_result_value_is_analyze_value(s1, push_x):
    analysis = analyze(push_x.best)
    assert analysis.metric("velocity", np.array([1.0, 0.0, 0.0])) == pytest.approx(push_x.value, rel=1e-9)
    data = push_x.to_dict()
    assert data["value"] == push_x.value and data["base_value"] == push_x.base_value
    assert len(data["start_values"]) == len(push_x.starts)
    assert {"epsilon", "finger_object_clearance_m", "finger_finger_distance_m", "ik_residual_m"} <= set(
        data["constraint_report"]
    )
    assert data["n_converged"] == push_x.n_converged >= 1


# ---------------------------------------------------------------------- the trajectory objective
def test_repeated_direction_equals_single(s1):
    search = SearchSettings(starts=4, samples_per_contact=16, manifold_samples=16)
    single = optimize(optimization_problem(s1, [0.0, 1.0, 0.0], constraints=UNCONSTRAINED, search=search))
    for objective in ("min", "mean"):
        problem = optimization_problem(
            s1,
            [[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, -1.0, 0.0]],
            objective=objective,
            constraints=UNCONSTRAINED,
            search=search,
        )
        result = optimize(problem)
        assert result.value == pytest.approx(single.value, rel=1e-12)
        np.testing.assert_allclose(result.values, single.value, rtol=1e-12)


def test_path_objective_min_and_mean(s1, unconstrained_runs):
    dirs = np.array([DIRECTIONS["+x"], DIRECTIONS["+z"], DIRECTIONS["diagonal"]], float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    search = SearchSettings(starts=6, manifold_samples=24)
    for objective, reduce in (("min", np.min), ("mean", np.mean)):
        result = optimize(optimization_problem(s1, dirs, objective=objective, constraints=UNCONSTRAINED, search=search))
        m = analyze(result.best).metric("velocity", dirs)
        np.testing.assert_allclose(result.values, m, rtol=1e-9)
        assert result.value == pytest.approx(float(reduce(m)), rel=1e-9)
        # no posture serves a direction better than that direction's own optimum
        for j, key in enumerate(DIRECTIONS):
            assert m[j] <= unconstrained_runs[key].value * (1 + 5e-3)
        if objective == "min":
            # and it serves the whole path better than any single direction's optimum (or the base grasp)
            worst_of_singles = [
                float(np.min(analyze(r.best).metric("velocity", dirs))) for r in unconstrained_runs.values()
            ]
            assert result.value >= max(worst_of_singles) * (1 - 1e-9)
            assert result.value >= result.base_value


# ---------------------------------------------------------------------- reproducibility, other set-ups
SMALL = SearchSettings(starts=2, samples_per_contact=6, manifold_samples=6, recombinations=1, max_iterations=60)


def test_seeded_reproducibility(s1):
    problem = optimization_problem(s1, [0.0, 1.0, 0.0], search=replace(SMALL, seed=5))
    a, b = optimize(problem), optimize(problem)
    np.testing.assert_array_equal(a.start_values, b.start_values)
    np.testing.assert_array_equal(a.best.q, b.best.q)
    assert a.value == b.value
    other = optimize(optimization_problem(s1, [0.0, 1.0, 0.0], search=replace(SMALL, seed=6)))
    assert [s.origin for s in other.starts] != [s.origin for s in a.starts] or not np.array_equal(
        other.start_values, a.start_values
    )


@pytest.mark.parametrize(
    ("shape", "model", "metric"),
    [
        ("box", "paper", "force"),
        ("cylinder", "hard_finger", "velocity"),
        ("sphere", "complete", "angular"),
    ],
)
def test_other_objects_models_metrics(s1, shape, model, metric):
    obj = s1.obj
    if shape == "box":
        obj = GraspedObject("box", obj.position, size=np.array([0.04, 0.04, 0.03]))
    elif shape == "cylinder":
        obj = GraspedObject("cylinder", obj.position, radius=0.02, length=0.03)
    base = replace(s1, obj=obj, model=model)
    problem = optimization_problem(
        base, [1.0, 0.0, 0.0], metric=metric, constraints=replace(UNCONSTRAINED, finger_collisions=True), search=SMALL
    )
    result = optimize(problem)
    assert result.is_feasible()
    assert np.isfinite(result.value) and result.value >= 0.0
    best = result.starts[result.best_start]
    assert best.status is Status.OK
    assert result.value >= max(s.value for s in result.starts if s.ok)
    # the value is analyze's, and every contact is on the object's surface
    analysis = analyze(result.best)
    assert analysis.metric(metric, np.array([1.0, 0.0, 0.0])) == pytest.approx(result.value, rel=1e-9, abs=1e-300)
    assert all(abs(s.surface_distance) < 1e-9 for s in analysis.contacts)


def test_records_are_the_starts_and_describe_renders_them(push_x):
    rows = push_x.records()
    assert [r["start"] for r in rows] == [str(s.index) for s in push_x.starts]
    assert [float(r["value [m^2]"]) for r in rows] == pytest.approx([s.value for s in push_x.starts], rel=1e-4)
    best = rows[push_x.best_start]
    assert best["from the best [mm]"] == "0.0" and best["status"] == "ok"
    table = [line for line in push_x.describe("markdown").splitlines() if line.startswith("|")]
    assert len(table) == 2 + len(push_x.starts) and table[0].startswith("| start | origin |")


# ---------------------------------------------------------------------- time budget, progress, rolling contacts
def test_a_budget_of_zero_returns_the_base_grasp_checked(s1):
    problem = optimization_problem(s1, (1.0, 0.0, 0.0), name="budget")
    res = optimize(problem, max_seconds=0.0)
    assert res.budget_exhausted and res.max_seconds == 0.0
    assert [s.origin for s in res.starts] == ["base"] and res.starts[0].raw is None  # no local solve ran
    np.testing.assert_allclose(res.best.q, place(s1).q, atol=1e-12)
    assert res.value == pytest.approx(S1_PUSH_X, rel=1e-9) and res.is_feasible()
    assert "time budget 0 s used up: the best feasible grasp found so far" in res.budget_line()
    assert res.budget_line() in res.describe()
    data = res.to_dict()
    assert data["max_seconds"] == 0.0 and data["budget_exhausted"] is True
    # without a budget: no budget line, the field is null and every stage runs
    assert optimize(replace(problem, search=replace(problem.search, starts=0)), max_seconds=None).budget_line() == ""
    with pytest.raises(ConfigurationError, match="max_seconds"):
        optimize(problem, max_seconds=-1.0)


def test_progress_bar_names_the_best_value_and_is_off_off_a_terminal(s1, capsys):
    problem = optimization_problem(s1, (1.0, 0.0, 0.0), name="progress")
    optimize(problem, max_seconds=0.0, progress=True)
    err = capsys.readouterr().err
    assert "local solves" in err and "best 1.0576e-05 m^2" in err
    optimize(problem, max_seconds=0.0, progress=None)  # None: only on a terminal; pytest's stderr is not one
    assert "local solves" not in capsys.readouterr().err


def test_rolling_contacts_and_couplings_have_exact_jacobians():
    """A real hand's fingertips roll (their point is the shape's closest point, coal): every constraint's
    Jacobian, the stability one through dc/dq, against central differences of the functions themselves."""
    from dexmanip.io.optimizations import load_optimization

    problem = load_optimization(MODELS / "optimizations" / "menagerie_allegro_push_x.yaml")
    lf = LocalFunctions(problem)
    assert lf._ev.rolling.all() and lf.uses_geometry
    q = place(problem.base).q + 0.01
    h = 1e-6
    for name in ("surface", "object", "fingers", "stability"):
        _, J = lf.constraint(name, q)
        fd = np.stack(
            [(lf.constraint(name, q + h * e)[0] - lf.constraint(name, q - h * e)[0]) / (2 * h) for e in np.eye(len(q))],
            axis=1,
        )
        np.testing.assert_allclose(J, fd, atol=1e-6 * max(1.0, np.abs(fd).max()), err_msg=name)
    # the surface equation of a rolling contact is the tip shape's signed distance, as the collision check has it
    from dexmanip.geometry_collision import CollisionChecker

    report = CollisionChecker(problem.hand, problem.obj).report(problem.hand.configuration(q))
    d = {p.link_a: p.distance for p in report.finger_object}
    np.testing.assert_allclose(
        lf.constraint("surface", q)[0] * lf._ev.L, [d[c.link] for c in problem.contacts], atol=1e-9
    )


def test_couplings_are_equations_of_the_local_solve():
    from dexmanip.io.optimizations import load_optimization

    problem = load_optimization(MODELS / "optimizations" / "shadow_push_x.yaml")
    lf = LocalFunctions(problem)
    q = place(problem.base).q
    vals, J = lf.constraint("couplings", q)
    assert vals.shape == (4,) and np.abs(vals).max() < 1e-9  # FFJ1 = FFJ2 and so on: four tendons
    np.testing.assert_allclose(J @ J.T, np.eye(4), atol=1e-12)  # orthonormal rows
    q2 = q.copy()
    j1 = problem.hand.model.idx_qs[problem.hand.model.getJointId("rh_FFJ1")]
    q2[j1] += 0.1  # break one tendon (J1 = J2) by 0.1 rad: the nearest coupled posture is 0.1 / sqrt(2) away
    assert np.linalg.norm(lf.constraint("couplings", q2)[0]) == pytest.approx(0.1 / np.sqrt(2), rel=1e-9)


def test_an_unknown_objective_or_stability_carries_the_choices():
    from dexmanip.errors import UnknownChoice

    s1 = load_grasp(MODELS / "grasps" / "paper_s1.yaml")
    with pytest.raises(UnknownChoice) as info:
        optimization_problem(s1, [1.0, 0.0, 0.0], objective="best")
    assert (info.value.what, info.value.value, info.value.choices) == ("objective", "best", ("min", "mean"))
    with pytest.raises(UnknownChoice) as info:
        replace(UNCONSTRAINED, stability="tight")
    assert (info.value.what, info.value.choices) == ("stability", ("force_closure", "none"))
