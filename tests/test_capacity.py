"""Directional capacities (dexmanip.capacity) against LPs written here with their own formulation.

The library writes each contact's friction pyramid by its edges (generators lambda >= 0) and checks the
joint torques as inequality rows; the LPs here take the contact forces f_i themselves as variables, the
pyramid by its facets (h . f_i >= 0), and the joint torques (or speeds) as bounded variables tied to the
forces (or the twist) by equalities. The limits are read from the files by hand and written here.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import S1_FILE, S2_FILE, small_sweep
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

import dexmanip as dm
from dexmanip.capacity import LimitOverrides, build_capacity, joint_limits
from dexmanip.capacity.highs import solve_lp
from dexmanip.capacity.present import render_capacity
from dexmanip.capacity.ranking import rank_by_capacity
from dexmanip.cli import cli
from dexmanip.errors import ConfigurationError, GraspSpecError
from dexmanip.vocabulary import Capacity

MU, EDGES, EFFORT, SPEED = 0.5, 8, 1.0, 5.0  # the built-in hand's URDF: effort="1.0" velocity="5.0"
SHADOW = S1_FILE.parent.parent / "hands" / "shadow_hand" / "right_hand.xml"


@pytest.fixture(scope="module")
def s1():
    return dm.place(dm.load_grasp(S1_FILE))


@pytest.fixture(scope="module")
def s2():
    return dm.place(dm.load_grasp(S2_FILE))


def cross_matrix(r):
    """[r x] written out: cross_matrix(r) @ a == np.cross(r, a)."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def pyramid_facets(n, t, mu, m):
    """Inward facet normals (m, 3) of the m-edge pyramid f = -n + mu (cos a e1 + sin a e2), e1 from t."""
    e1 = t - (t @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    a = 2 * np.pi * np.arange(m) / m
    edges = -n + mu * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
    h = np.cross(edges, np.roll(edges, -1, axis=0))
    return h * np.sign(h @ -n)[:, None]


def default_tangent(n):
    """x rotated by the smallest rotation taking z to n (away from n = -z): (1 - a nx^2, -a nx ny, -nx)."""
    a = 1.0 / (1.0 + n[2])
    return np.array([1 - a * n[0] ** 2, -a * n[0] * n[1], -n[0]])


def static_lp(placed, d, *, moment, tangents, mu=MU, m=EDGES, effort=EFFORT):
    """max a: f_i in the pyramids, sum f_i = a d (or 0), sum r_i x f_i = 0 (or a d), |J^T f| <= effort.

    Variables [f_1 .. f_k (3 each), tau (n), a]; tau = sum_i J_iv^T f_i as equalities, bounded by effort
    (a number, or per-coordinate (lower, upper)). ``tangents`` None: the library's default pyramid
    orientation, written out here (world x carried onto the tangent plane by the smallest rotation z -> n).
    """
    J = placed.contact_jacobians()
    r = placed.p_world_contacts - placed.p_world_reference()
    k, n = len(r), J.shape[2]
    nvar = 3 * k + n + 1
    eq, ub = [], []
    force_row = np.zeros((3, nvar))
    moment_row = np.zeros((3, nvar))
    for i in range(k):
        force_row[:, 3 * i : 3 * i + 3] = np.eye(3)
        moment_row[:, 3 * i : 3 * i + 3] = cross_matrix(r[i])
    (moment_row if moment else force_row)[:, -1] = -d
    torque_row = np.zeros((n, nvar))
    torque_row[:, 3 * k : 3 * k + n] = -np.eye(n)
    for i in range(k):
        torque_row[:, 3 * i : 3 * i + 3] = J[i, :3, :].T
        facets = pyramid_facets(
            placed.normals_world[i],
            default_tangent(placed.normals_world[i]) if tangents is None else tangents[i],
            mu,
            m,
        )
        rows = np.zeros((m, nvar))
        rows[:, 3 * i : 3 * i + 3] = -facets  # h . f >= 0
        ub.append(rows)
    eq = np.vstack([force_row, moment_row, torque_row])
    lo, hi = (np.full(n, -effort), np.full(n, effort)) if np.isscalar(effort) else effort
    bounds = [(None, None)] * (3 * k) + list(zip(lo, hi, strict=True)) + [(0, None)]
    c = np.zeros(nvar)
    c[-1] = -1
    res = linprog(c, A_ub=np.vstack(ub), b_ub=np.zeros(k * m), A_eq=eq, b_eq=np.zeros(len(eq)), bounds=bounds)
    assert res.status == 0, res.message
    return -res.fun


def speed_lp(placed, d, *, angular, speed=SPEED):
    """max b: J_iv qd = v + w x r_i, (v, w) = (b d, 0) or (0, b d), |qd| <= speed. Variables [qd, v, w, b]."""
    J = placed.contact_jacobians()
    r = placed.p_world_contacts - placed.p_world_reference()
    k, n = len(r), J.shape[2]
    nvar = n + 7
    rows = []
    for i in range(k):
        row = np.zeros((3, nvar))
        row[:, :n] = J[i, :3, :]
        row[:, n : n + 3] = -np.eye(3)
        row[:, n + 3 : n + 6] = cross_matrix(r[i])  # -(w x r) = r x w
        rows.append(row)
    fix = np.zeros((6, nvar))
    fix[:, n : n + 6] = np.eye(6)
    fix[(slice(3, 6) if angular else slice(0, 3)), -1] = -d
    eq = np.vstack([*rows, fix])
    c = np.zeros(nvar)
    c[-1] = -1
    bounds = [(-speed, speed)] * n + [(None, None)] * 6 + [(0, None)]
    res = linprog(c, A_eq=eq, b_eq=np.zeros(len(eq)), bounds=bounds)
    assert res.status == 0, res.message
    return -res.fun


def random_units(rng, count):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("which", ["s1", "s2"])
def test_all_four_capacities_equal_independent_lps_along_random_directions(which, request):
    placed = request.getfixturevalue(which)
    rng = np.random.default_rng(20 + len(which))
    tangents = random_units(rng, 3)
    problem = build_capacity(placed, friction=MU, cone_edges=EDGES, tangents_world=tangents)
    for d, k in zip(random_units(rng, 4), random_units(rng, 4), strict=True):
        got = problem.solve(d, k)
        assert got.is_feasible(1e-8)
        expected = {
            Capacity.FORCE: static_lp(placed, d, moment=False, tangents=tangents),
            Capacity.TORQUE: static_lp(placed, k, moment=True, tangents=tangents),
            Capacity.VELOCITY: speed_lp(placed, d, angular=False),
            Capacity.ANGULAR_VELOCITY: speed_lp(placed, k, angular=True),
        }
        for kind, value in expected.items():
            assert got[kind].status == "optimal"
            assert got[kind].value == pytest.approx(value, rel=1e-6, abs=1e-9), (which, kind, d, k)
        f = got.force
        assert np.allclose(f.contact_forces.sum(axis=0), f.value * d, atol=1e-7)
        assert np.max(np.abs(f.joint_torques)) <= EFFORT + 1e-7
        assert np.max(np.abs(got.velocity.joint_speeds)) <= SPEED + 1e-7


def test_the_issue_figures_on_s1_and_the_asymmetry_up_and_down(s1):
    # pyramids with an edge through the vertical (tangents along z) are exact for vertical friction: the
    # acceptance figures of issue 20 (30.9 N along +x, 37.2 N up, 61.7 N down) and the exact cone's
    vertical = np.tile([0.0, 0.0, 1.0], (3, 1))
    problem = build_capacity(s1, friction=MU, cone_edges=EDGES, tangents_world=vertical)
    values = {}
    for name, d in {"x": [1.0, 0, 0], "up": [0, 0, 1.0], "down": [0, 0, -1.0]}.items():
        values[name] = problem.solve(d, kinds=["force"]).force.value
        assert values[name] == pytest.approx(static_lp(s1, np.array(d), moment=False, tangents=vertical), rel=1e-9)
    assert [round(values[k], 1) for k in ("x", "up", "down")] == [30.9, 37.2, 61.7]
    fine = build_capacity(s1, friction=MU, cone_edges=256)
    assert fine.solve([0, 0, 1]).force.value == pytest.approx(values["up"], rel=1e-4)
    # capacity is not symmetric (the ellipsoid measures are): down beats up by over 60 %
    assert values["down"] > 1.6 * values["up"]
    # the speeds are symmetric: the joint-speed box is
    up, down = dm.capacity(s1, [0, 0, 1]), dm.capacity(s1, [0, 0, -1])
    assert up.velocity.value == pytest.approx(down.velocity.value, rel=1e-9)
    assert up.force.value != pytest.approx(down.force.value, rel=0.1)


def test_single_finger_velocity_capacity_is_the_radial_function_of_the_box_image(s1):
    grasp = s1.grasp
    one = dm.Grasp(hand=grasp.hand, obj=grasp.obj, contacts=grasp.contacts[:1], q=s1.q, name="one finger")
    placed = dm.place(one)
    Jv = placed.contact_jacobians()[0, :3, :]
    columns = np.flatnonzero(np.any(Jv != 0, axis=0))  # the finger's own joints
    assert len(columns) == 3
    corners = np.array(np.meshgrid(*[[-SPEED, SPEED]] * 3)).reshape(3, -1).T  # (8, 3)
    images = corners @ Jv[:, columns].T
    hull = ConvexHull(images)
    problem = build_capacity(placed)
    for vertex in images[hull.vertices]:
        got = problem.solve(vertex, kinds=["velocity"]).velocity
        assert got.value == pytest.approx(np.linalg.norm(vertex), rel=1e-7)
    for d in random_units(np.random.default_rng(3), 10):
        b = problem.solve(d, kinds=["velocity"]).velocity.value
        # b d is on the boundary of the zonotope: inside every facet, on one of them
        slack = hull.equations[:, :3] @ (b * d) + hull.equations[:, 3]
        assert np.max(slack) == pytest.approx(0.0, abs=1e-9 * np.max(np.abs(hull.equations[:, 3])))


def test_capacities_scale_with_the_limits_and_the_grasp_file_overrides_them(s1, tmp_path):
    base = dm.capacity(s1, [0.3, -0.2, 0.9])
    doubled = joint_limits(s1.hand, LimitOverrides(effort=(("*", -2.0, 2.0),), velocity=(("*", 10.0),)))
    twice = build_capacity(s1, limits=doubled).solve([0.3, -0.2, 0.9])
    for kind in Capacity:
        assert twice[kind].value == pytest.approx(2 * base[kind].value, rel=1e-7)
    text = S1_FILE.read_text() + "\nlimits: {effort: {f1_joint2: [-0.5, 0.25]}, velocity: 2.5}\n"
    path = tmp_path / "s1_limits.yaml"
    path.write_text(text)
    grasp = dm.load_grasp(path)
    lim = joint_limits(grasp.hand, grasp.limits)
    i = lim.coordinates.index("f1_joint2")
    assert (lim.effort_lower[i], lim.effort_upper[i], lim.effort_sources[i]) == (-0.5, 0.25, "grasp file")
    assert np.all(lim.velocity == 2.5)
    assert dm.capacity(path, [0.3, -0.2, 0.9]).velocity.value == pytest.approx(base.velocity.value / 2, rel=1e-7)
    up = dm.capacity(path, [0, 0, 1]).force.value
    assert up == pytest.approx(
        static_lp(
            dm.place(grasp),
            np.array([0, 0, 1.0]),
            moment=False,
            tangents=None,
            effort=(lim.effort_lower, lim.effort_upper),
        ),
        rel=1e-7,
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(S1_FILE.read_text() + "\nlimits: {effort: {no_such_joint: 1.0}}\n")
    with pytest.raises(GraspSpecError, match=r"no_such_joint.*f1_joint1"):
        dm.load_grasp(bad)


def test_shadow_limits_come_from_the_actuators_forcerange_and_the_tendons():
    # read by hand from right_hand.xml: <position forcerange="-1 1"/> by default; wrist_y -10 10, wrist_x -5 5,
    # thbase -3 3, thproximal -2 2; gear 1 everywhere; tendon rh_FFJ0 = 1 rh_FFJ2 + 1 rh_FFJ1 driven by
    # rh_A_FFJ0, the coupling rh_FFJ1 = rh_FFJ2 = z: tau_z = (1 * 1 + 1 * 1) F, F in [-1, 1] -> [-2, 2] N m
    expected = {"rh_WRJ2": 10.0, "rh_WRJ1": 5.0, "rh_THJ5": 3.0, "rh_THJ4": 2.0}
    for finger in ("FF", "MF", "RF", "LF"):
        expected[f"rh_{finger}J2"] = 1.0 * 1.0 + 1.0 * 1.0
        expected[f"rh_{finger}J3"] = expected[f"rh_{finger}J4"] = 1.0
    expected |= {"rh_LFJ5": 1.0, "rh_THJ3": 1.0, "rh_THJ2": 1.0, "rh_THJ1": 1.0}
    hand = dm.load_hand(str(SHADOW))
    lim = joint_limits(hand)
    assert set(lim.coordinates) == set(expected)  # 20 independent coordinates, each with its actuator
    for name, bound in expected.items():
        i = lim.coordinates.index(name)
        assert (lim.effort_lower[i], lim.effort_upper[i]) == (-bound, bound), name
    assert "tendon 'rh_FFJ0'" in lim.effort_sources[lim.coordinates.index("rh_FFJ2")]
    assert not lim.has_velocity  # MuJoCo has no joint velocity limits
    res = CliRunner().invoke(cli, ["info", str(SHADOW)])
    assert res.exit_code == 0 and "velocity limits on the joints [rad/s]:\n  none" in res.output


def test_unbounded_and_impossible_capacities_are_said(s1, tmp_path):
    free = dataclasses.replace(joint_limits(s1.hand), velocity=np.full(9, np.inf))
    got = build_capacity(s1, limits=free).solve([1, 0, 0])
    assert got.velocity.status == "unbounded" and got.velocity.value == np.inf
    assert got.force.status == "optimal" and got.force.value > 0  # the other blocks are still solved
    assert "unbounded (velocity, angular_velocity)" in render_capacity(got)
    # two hard-finger contacts: every force passes through the line joining them, so with zero net force
    # there is no moment about any axis parallel to it
    two = dm.place(dm.Grasp(hand=s1.hand, obj=s1.obj, contacts=s1.grasp.contacts[:2], q=s1.q))
    axis = two.p_world_contacts[1] - two.p_world_contacts[0]
    got = dm.capacity(two, [0, 0, 1], axis=axis)
    assert got.torque.value == pytest.approx(0.0, abs=1e-9)
    assert static_lp(two, axis / np.linalg.norm(axis), moment=True, tangents=None) == pytest.approx(0.0, abs=1e-9)
    assert "zero (force, torque): the contacts cannot produce it" in render_capacity(got)


def test_soft_finger_adds_torsion_and_complete_contacts_are_not_friction_limited(s1):
    d = np.array([0.2, 0.1, 1.0])
    hard = dm.capacity(s1, d, model="hard_finger")
    soft = dm.capacity(s1, d, model="soft_finger", torsional_friction=2e-3)
    welded = dm.capacity(s1, d, model="complete")
    for kind in (Capacity.FORCE, Capacity.TORQUE):
        assert hard[kind].value <= soft[kind].value + 1e-9 <= welded[kind].value + 2e-9
    # soft finger: the torsion generators are +-gamma n per newton of normal force: the couples reach gamma f_n
    couples = soft.torque.contact_couples
    normal_force = -np.sum(soft.torque.contact_forces * s1.normals_world, axis=1)
    assert np.all(np.linalg.norm(couples, axis=1) <= 2e-3 * normal_force + 1e-9)
    assert soft.velocity.value <= hard.velocity.value + 1e-12  # one more constraint per contact
    with pytest.raises(ConfigurationError, match="hard_finger, soft_finger or complete"):
        dm.capacity(s1, d, model="paper")


def test_command_prints_json_with_the_four_keys_and_refuses_bad_input():
    runner = CliRunner()
    res = runner.invoke(cli, ["capacity", str(S1_FILE), "--task-direction", "0", "0", "-1", "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert {k.value for k in Capacity} <= set(data)
    direct = dm.capacity(S1_FILE, [0, 0, -1])
    for kind in Capacity:
        assert data[kind.value]["value"] == pytest.approx(direct[kind].value, rel=1e-12)
        assert data[kind.value]["units"] == kind.units
    assert sum(data["force"]["contact_forces_N"]["c1"]) == pytest.approx(sum(direct.force.contact_forces[0]))
    table = runner.invoke(cli, ["capacity", str(S1_FILE), "--task-direction", "0", "0", "1"])
    assert table.exit_code == 0 and "force" in table.output and "limiting" in table.output
    for bad in (["--task-direction", "0", "0", "0"], ["--task-direction", "1", "0", "0", "--model", "paper"], []):
        res = runner.invoke(cli, ["capacity", str(S1_FILE), *bad])
        assert res.exit_code == 2, (bad, res.output)


def test_dual_values_of_the_limiting_joints_add_up_to_the_capacity(s1):
    # strong duality: the LP's right-hand sides are 0 but for the limits (1 N m, 5 rad/s), so
    # value = sum over the active limits of dual x limit
    for d in random_units(np.random.default_rng(8), 5):
        got = dm.capacity(s1, d)
        assert sum(got.force.sensitivities) * EFFORT == pytest.approx(got.force.value, rel=1e-7)
        assert sum(got.velocity.sensitivities) * SPEED == pytest.approx(got.velocity.value, rel=1e-7)
        assert all(s >= -1e-12 for s in got.force.sensitivities)


def test_the_bundled_highs_core_and_linprog_agree_on_random_lps():
    rng = np.random.default_rng(5)
    for trial in range(20):
        n, m_eq, m_ub = 6, 2, 5
        A_eq, A_ub = rng.normal(size=(m_eq, n)), rng.normal(size=(m_ub, n))
        x0 = rng.uniform(0, 1, n)  # feasible point
        b_eq, b_ub = A_eq @ x0, A_ub @ x0 + rng.uniform(0, 1, m_ub)
        lower, upper = np.zeros(n), np.where(rng.uniform(size=n) < 0.5, 3.0, np.inf)
        c = rng.normal(size=n)
        core = solve_lp(c, A_eq, b_eq, A_ub, b_ub, lower, upper, core=True)
        ref = solve_lp(c, A_eq, b_eq, A_ub, b_ub, lower, upper, core=False)
        assert core.status == ref.status, trial
        if ref.status == 0:
            assert core.fun == pytest.approx(ref.fun, rel=1e-8, abs=1e-9)
    # infeasible and unbounded: 0 <= x <= 1 with x = 2; min -x with x >= 0 only
    one = np.ones((1, 1))
    for core in (True, False):
        bad = solve_lp(np.zeros(1), one, np.array([2.0]), np.zeros((0, 1)), np.zeros(0), [0.0], [1.0], core=core)
        assert bad.status == 2
        free = solve_lp(
            -np.ones(1), np.zeros((0, 1)), np.zeros(0), np.zeros((0, 1)), np.zeros(0), [0.0], [np.inf], core=core
        )
        assert free.status == 3


def test_a_sweep_ranked_by_force_capacity(tmp_path):
    result = dm.sweep(small_sweep(tmp_path))
    ranking = rank_by_capacity(result, [0, 0, 1])
    ok = np.flatnonzero(result.status_code == 0)
    assert len(ok) > 3 and np.all(np.isnan(ranking.values[result.status_code != 0]))
    assert sorted(ranking.order.tolist()) == ok.tolist()
    assert np.all(np.diff(ranking.values[ranking.order]) <= 0)
    for i in [*ranking.top(2), ranking.order[-1]]:  # each value is that of the candidate's own grasp
        own = dm.capacity(result.grasp(int(i)), [0, 0, 1], model="hard_finger")
        assert ranking.values[i] == pytest.approx(own.force.value, rel=1e-7)
    parallel = rank_by_capacity(result, [0, 0, 1], workers=2)
    np.testing.assert_allclose(parallel.values, ranking.values, rtol=1e-9)
