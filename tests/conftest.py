"""Shared fixtures, constants and independent derivations of the test suite.

Tests import constants and helpers from here only (never from another test module): the paper's hand
geometry (shared paper-notes, "Built-in hand geometry"), the analytic finger kinematics, finite differences
of Pinocchio's forward kinematics, and writers of small comparison and sweep files.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

import dexmanip

# the expansion cache (dexmanip.hand.cache.ExpansionCache) off: every test expands its models itself, and
# nothing is written to the user's cache folder; tests/test_cache_expansions.py turns it on in a tmp folder
os.environ["DEXMANIP_CACHE_DIR"] = ""

MODELS = Path(__file__).resolve().parent.parent / "models"
L1, L2, L3 = 0.020, 0.030, 0.020
R_OBJECT = 0.020
FINGER_LENGTH = L1 + L2 + L3  # 70 mm
S1_JOINTS = {
    "f1": [0.0, np.pi / 6, np.pi / 2],
    "f2": [np.pi / 3, np.pi / 6, np.pi / 2],
    "f3": [2 * np.pi / 3, np.pi / 6, np.pi / 2],
}
S1_CONTACTS_OBJECT = np.array(
    [
        [-R_OBJECT, 0.0, 0.0],
        [R_OBJECT * np.sin(np.pi / 6), -R_OBJECT * np.cos(np.pi / 6), 0.0],
        [R_OBJECT * np.sin(np.pi / 6), R_OBJECT * np.cos(np.pi / 6), 0.0],
    ]
)
# paper-notes: base i yawed by phi_i = azimuth(C_i) - theta_i1, at r - (l2 cos30 + l3 cos120) from the palm
# centre on the azimuth of C_i, the sphere's centre h = l1 + l2 sin30 + l3 sin120 above the bases' plane.
S1_AZIMUTHS = np.arctan2(S1_CONTACTS_OBJECT[:, 1], S1_CONTACTS_OBJECT[:, 0]) % (2 * np.pi)
BASE_YAW = (S1_AZIMUTHS - np.array([j[0] for j in S1_JOINTS.values()])) % (2 * np.pi)
BASE_RADIUS = R_OBJECT - (L2 * np.cos(np.pi / 6) + L3 * np.cos(2 * np.pi / 3))
H_CENTRE = L1 + L2 * np.sin(np.pi / 6) + L3 * np.sin(2 * np.pi / 3)
S1_FILE = MODELS / "grasps" / "paper_s1.yaml"
S2_FILE = MODELS / "grasps" / "paper_s2.yaml"
ALLEGRO_FILE = MODELS / "grasps" / "allegro_sphere.yaml"
S1_VS_S2_FILE = MODELS / "comparisons" / "paper_s1_vs_s2.yaml"
ALLEGRO_SETS_FILE = MODELS / "comparisons" / "allegro_contact_sets.yaml"
ALLEGRO_TIPS = {"index": "link_3.0_tip", "middle": "link_7.0_tip", "ring": "link_11.0_tip", "thumb": "link_15.0_tip"}
THREE_FINGER_TIPS = {"f1": "f1_tip", "f2": "f2_tip", "f3": "f3_tip"}


@pytest.fixture(scope="session")
def three_finger() -> dexmanip.Hand:
    return dexmanip.load_hand("three_finger")


@pytest.fixture(scope="session")
def allegro() -> dexmanip.Hand:
    return dexmanip.load_hand("allegro_right")


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


# ---------------------------------------------------------------------- geometry
def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew(r: np.ndarray) -> np.ndarray:
    """[r x], written out (independent of dexmanip's skew_batch)."""
    x, y, z = np.asarray(r, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unit_sphere_directions(n: int, rng: np.random.Generator) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def analytic_linear_jacobian(theta: np.ndarray, l1=L1, l2=L2, l3=L3) -> np.ndarray:
    """The paper's finger Jacobian in the finger base frame, with entry (1,2) corrected (erratum E1)."""
    t1, t2, t3 = theta
    c1, s1 = np.cos(t1), np.sin(t1)
    c2, s2 = np.cos(t2), np.sin(t2)
    c23, s23 = np.cos(t2 + t3), np.sin(t2 + t3)
    rho = l3 * c23 + l2 * c2
    return np.array(
        [
            [-rho * s1, -(l3 * s23 + l2 * s2) * c1, -l3 * c1 * s23],
            [rho * c1, -(l3 * s23 + l2 * s2) * s1, -l3 * s1 * s23],
            [0.0, l3 * c23 + l2 * c2, l3 * c23],
        ]
    )


def analytic_angular_jacobian(theta: np.ndarray, base_yaw: float) -> np.ndarray:
    """[z, a, a] in world axes, a the common axis of joints 2 and 3 (-y of the base turned by theta_1)."""
    a = rot_z(base_yaw) @ rot_z(theta[0]) @ np.array([0.0, -1.0, 0.0])
    return np.column_stack([[0.0, 0.0, 1.0], a, a])


def analytic_tip_base(theta, l1=L1, l2=L2, l3=L3) -> np.ndarray:
    """Fingertip in its base frame: ((l2 c2 + l3 c23) c1, (l2 c2 + l3 c23) s1, l1 + l2 s2 + l3 s23)."""
    t1, t2, t3 = theta
    rho = l2 * np.cos(t2) + l3 * np.cos(t2 + t3)
    return np.array([rho * np.cos(t1), rho * np.sin(t1), l1 + l2 * np.sin(t2) + l3 * np.sin(t2 + t3)])


# ---------------------------------------------------------------------- raw Pinocchio
def fk(model: pin.Model, q: np.ndarray) -> pin.Data:
    """Forward kinematics and frame placements in fresh data (raw Pinocchio)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return data


def fd_frame_jacobian(model: pin.Model, frame: str, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of a frame's placement, perturbing q with pin.integrate (world axes).

    Linear rows: d(p)/dq; angular rows: R(q - e) log3(R(q - e)^T R(q + e)) / (2 eps).
    """
    fid = model.getFrameId(frame)
    J = np.zeros((6, model.nv))
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        plus = fk(model, pin.integrate(model, q, dv)).oMf[fid]
        minus = fk(model, pin.integrate(model, q, -dv)).oMf[fid]
        J[:3, k] = (plus.translation - minus.translation) / (2 * eps)
        J[3:, k] = minus.rotation @ pin.log3(minus.rotation.T @ plus.rotation) / (2 * eps)
    return J


def pinocchio_velocity_form(hand: dexmanip.Hand, q: np.ndarray, tips: list[str], p_com: np.ndarray) -> np.ndarray:
    """Q = sum_i (J_i J_i^T)^{-1}, J_i the linear Jacobian of the CoM welded to tip link i, from Pinocchio.

    Independent of dexmanip's grasp and manipulability code: joint Jacobians in LOCAL_WORLD_ALIGNED,
    shifted to the CoM by v_com = v_joint + w x (p_com - o_joint).
    """
    model = pin.Model(hand.model)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    Q = np.zeros((3, 3))
    for tip in tips:
        jid = model.frames[model.getFrameId(tip)].parentJoint
        J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = p_com - data.oMi[jid].translation
        Jv = J[:3] - np.cross(r, J[3:].T).T  # v + w x r = v - r x w
        Q += np.linalg.inv(Jv @ Jv.T)
    return Q


def segment_depths(hand: dexmanip.Hand, q: np.ndarray, centre: np.ndarray, radius: float, fingers=("f1", "f2", "f3")):
    """Deepest point [m] of the built-in hand's finger centre lines inside a sphere (closed form, > 0 inside).

    Each finger's segments join its joint origins and its tip (the palm is not part of a finger).
    """
    data = fk(hand.model, q)
    worst = -np.inf
    for f in fingers:
        pts = [data.oMi[hand.model.getJointId(f"{f}_joint{k}")].translation for k in (1, 2, 3)]
        pts.append(data.oMf[hand.model.getFrameId(f"{f}_tip")].translation)
        for p0, p1 in itertools.pairwise(pts):
            d = p1 - p0
            t = np.clip((centre - p0) @ d / (d @ d), 0.0, 1.0) if d @ d > 0 else 0.0
            worst = max(worst, radius - np.linalg.norm(p0 + t * d - centre))
    return worst


# ---------------------------------------------------------------------- collision geometry in closed form
# The built-in hand's collision shapes (models/three_finger_hand.urdf.xacro, header): each link a solid cylinder of
# LINK_RADIUS on its centre line (link 3's stops PAD_LENGTH short of the tip) and a ball of JOINT_BALL at joints 2
# and 3; the tip is the paper's point (no shape).
LINK_RADIUS = 0.0025
JOINT_BALL = 0.0034
PAD_LENGTH = 0.004


def point_segment(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = float(np.clip((c - a) @ d / (d @ d), 0.0, 1.0))
    return float(np.linalg.norm(a + t * d - c))


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> float:
    """Distance between segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = float(np.clip((b * f - c * e) / denom, 0.0, 1.0)) if denom > 1e-20 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
    elif t > 1.0:
        t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
    return float(np.linalg.norm(p1 + s * d1 - (p2 + t * d2)))


def cylinder_sdf(c: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> float:
    """Signed distance of point c to the solid cylinder of axis a -> b and the given radius."""
    axis = (b - a) / np.linalg.norm(b - a)
    half = np.linalg.norm(b - a) / 2
    v = c - (a + b) / 2
    along = float(v @ axis)
    radial = float(np.linalg.norm(v - along * axis))
    dx, dz = radial - radius, abs(along) - half
    return float(np.hypot(max(dx, 0.0), max(dz, 0.0)) + min(max(dx, dz), 0.0))


def shaft_axis(data: pin.Data, model: pin.Model, finger: str) -> tuple[np.ndarray, np.ndarray]:
    """Link 3's collision cylinder axis: from joint 3 towards the tip, l3 - 4 mm long (raw Pinocchio FK)."""
    a = data.oMi[model.getJointId(f"{finger}_joint3")].translation
    tip = data.oMf[model.getFrameId(f"{finger}_tip")].translation
    return a, a + (L3 - PAD_LENGTH) * (tip - a) / np.linalg.norm(tip - a)


def three_finger_shapes(hand: dexmanip.Hand, q: np.ndarray, fingers=("f1", "f2", "f3")) -> dict[str, tuple]:
    """The built-in hand's finger collision shapes at q, from the xacro header and raw Pinocchio FK.

    Pinocchio's names (``<link>_<k>``) -> ``("ball", centre, radius)`` or ``("cylinder", a, b, radius)``, a -> b
    the axis. The link lengths are read off the kinematics, so a hand built with other l1, l2, l3 works.
    """
    model = hand.model
    data = fk(model, q)
    out: dict[str, tuple] = {}
    for f in fingers:
        j1, j2, j3 = (data.oMi[model.getJointId(f"{f}_joint{k}")].translation for k in (1, 2, 3))
        tip = data.oMf[model.getFrameId(f"{f}_tip")]
        l3 = np.linalg.norm(tip.translation - j3)
        shaft_end = j3 + (l3 - min(PAD_LENGTH, l3 / 2)) * (tip.translation - j3) / l3
        out[f"{f}_link1_0"] = ("cylinder", j1, j2, LINK_RADIUS)
        out[f"{f}_link2_0"] = ("cylinder", j2, j3, LINK_RADIUS)
        out[f"{f}_link2_1"] = ("ball", j2, JOINT_BALL)
        out[f"{f}_link3_0"] = ("cylinder", j3, shaft_end, LINK_RADIUS)
        out[f"{f}_link3_1"] = ("ball", j3, JOINT_BALL)
    return out


def shape_sdf(shape: tuple, p: np.ndarray) -> float:
    """Signed distance of point p to a shape of :func:`three_finger_shapes` (exact)."""
    if shape[0] == "ball":
        return float(np.linalg.norm(np.asarray(p) - shape[1])) - shape[2]
    return cylinder_sdf(np.asarray(p), shape[1], shape[2], shape[3])


def sphere_shape_distance(shape: tuple, centre: np.ndarray, radius: float) -> float:
    """Signed distance between a convex shape and a sphere: the shape's signed distance at the centre minus R."""
    return shape_sdf(shape, centre) - radius


def shape_shape_bounds(s: tuple, t: tuple) -> tuple[float, float]:
    """(lower, upper) bounds of the signed distance between two shapes of :func:`three_finger_shapes`.

    Exact (lower == upper) when one of them is a ball. Two cylinders of radii r, r' lie inside the capsules on
    their axes and contain the capsules on their axes shortened by the radius at each end; the signed distance
    only grows as the shapes shrink, so it lies between those capsules' distances |segment - segment| - r - r'.
    """
    if s[0] == "cylinder" and t[0] == "ball":
        s, t = t, s
    if s[0] == "ball":
        d = shape_sdf(t, s[1]) - s[2]
        return d, d
    (_, a, b, r), (_, c, d, rr) = s, t

    def shrunk(p0, p1, radius):
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        return p0 + radius * u, p1 - radius * u

    lower = segment_segment(a, b, c, d) - r - rr
    upper = segment_segment(*shrunk(a, b, r), *shrunk(c, d, rr)) - r - rr
    return lower, upper


def box_sphere_depths(hand: dexmanip.Hand, q: np.ndarray, centre: np.ndarray, radius: float) -> dict[str, float]:
    """How deep [m] a sphere reaches into each box of the hand's collision model (< 0: apart), in closed form.

    In the box's frame (raw Pinocchio FK and the model's placements) the box's point nearest the sphere's centre
    p is clamp(p, -half, half), so the sphere is R - |p - clamp(p)| deep when p is outside the box.
    """
    import coal

    data = fk(hand.model, q)
    out = {}
    for g in hand.collision_model.geometryObjects:
        if not isinstance(g.geometry, coal.Box):
            continue
        p = (data.oMi[g.parentJoint] * g.placement).actInv(np.asarray(centre, dtype=float))
        half = np.asarray(g.geometry.halfSide)
        assert np.any(np.abs(p) > half), f"the sphere's centre is inside box {g.name}"
        out[g.name] = radius - float(np.linalg.norm(p - np.clip(p, -half, half)))
    return out


# ---------------------------------------------------------------------- grasps
def s1_grasp(**overrides) -> dexmanip.Grasp:
    return dexmanip.load_grasp(S1_FILE, **overrides)


def random_grasp(rng: np.random.Generator, hand: dexmanip.Hand, model: str = "paper") -> dexmanip.Grasp:
    """Random posture; contacts at the fingertips; a sphere centred near them (contacts need not touch)."""
    from dexmanip.contacts import Contact
    from dexmanip.objects import GraspedObject

    q = rng.uniform(hand.lower_limits, hand.upper_limits)
    tips = hand.fingertip_positions(q)
    centre = np.mean(list(tips.values()), axis=0) + rng.normal(0, 0.005, 3)
    obj = GraspedObject.sphere(0.02, centre)
    contacts = [Contact(f"c{i}", f.tip_frame, obj.to_object(tips[f.name])) for i, f in enumerate(hand.fingers)]
    return dexmanip.Grasp(hand, obj, contacts, q=q, model=model, surface_tolerance=1.0)


def grasp_at_tips(hand: dexmanip.Hand, joints: dict[str, list[float]], name: str) -> dexmanip.Grasp:
    """A grasp of the three-finger hand at ``joints``, contacts at the fingertips (a sphere through them)."""
    from dexmanip.contacts import Contact
    from dexmanip.objects import GraspedObject

    q = hand.q_from_fingers(joints)
    tips = hand.fingertip_positions(q)
    centre = np.mean(list(tips.values()), axis=0)
    radius = float(np.mean([np.linalg.norm(t - centre) for t in tips.values()]))
    contacts = [Contact(name=f"c{i}", link=f"f{i}_tip", p_object=tips[f"f{i}"] - centre) for i in (1, 2, 3)]
    obj = GraspedObject.sphere(radius, centre)
    return dexmanip.Grasp(hand=hand, obj=obj, contacts=contacts, q=q, name=name, surface_tolerance=1.0)


# ---------------------------------------------------------------------- sweep files
def write_yaml(path: Path, data: object) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def small_sweep(tmp_path: Path, name: str = "small", **fields) -> Path:
    """A 4 x 4 x 4 sweep of the S1 contacts (seeded samples), two task directions."""
    data = {
        "name": name,
        "base": str(S1_FILE),
        "task_direction": [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
        "seed": 11,
        "top_k": 3,
        "regions": {
            "c1": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
            "c2": {"azimuth_deg": [280.0, 320.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
            "c3": {"azimuth_deg": [40.0, 80.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
        },
    }
    data.update(fields)
    return write_yaml(tmp_path / f"{name}.yaml", data)


def allegro_sweep(tmp_path: Path, **fields) -> Path:
    """A 3 x 3 x 3 x 2 sweep of the shipped Allegro grasp's contacts."""
    data = {
        "name": "allegro_small",
        "base": str(ALLEGRO_FILE),
        "task_direction": [1.0, 0.0, 0.0],
        "seed": 5,
        "top_k": 3,
        "ik_restarts": 1,
        "regions": {
            "index": {"azimuth_deg": [80.0, 120.0], "elevation_deg": [-10.0, 40.0], "samples": 3},
            "middle": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [50.0, 70.0], "samples": 3},
            "ring": {"azimuth_deg": [240.0, 280.0], "elevation_deg": [0.0, 40.0], "samples": 3},
            "thumb": {"azimuth_deg": [40.0, 120.0], "elevation_deg": [-89.0, -75.0], "samples": 2},
        },
    }
    data.update(fields)
    return write_yaml(tmp_path / "allegro_small.yaml", data)


def candidate_analysis(result, i: int, model: str | None = None):
    """Candidate i of a sweep analysed by dexmanip.analyze with its contacts and joints (no sweep code)."""
    from dexmanip.contacts import Contact

    p = result.problem
    contacts = [
        Contact(c.name, c.link, np.array(pt)) for c, pt in zip(p.contacts, result.points_object(i), strict=True)
    ]
    grasp = dexmanip.Grasp(
        hand=p.hand, obj=p.obj, contacts=contacts, q=result.q(i), model=model or p.base.model, name=f"c{i}"
    )
    return dexmanip.analyze(grasp, coupling=p.coupling)


def assert_row_matches(result, i: int, analysis, rel: float = 1e-9) -> None:
    """Sweep row i carries the numbers of ``analysis`` (an independent analyze run)."""
    kind = result.problem.metric
    s = analysis.summary(kind)
    assert result.maximum[i] == pytest.approx(s.extrema.max, rel=rel)
    assert result.minimum[i] == pytest.approx(s.extrema.min, rel=rel, abs=1e-300)
    assert result.isotropy[i] == pytest.approx(s.ellipsoid.isotropy, rel=rel, abs=1e-12)
    assert result.reachable_dim[i] == s.form.reachable_dim
    dirs = result.problem.task_directions
    if dirs is not None:
        np.testing.assert_allclose(result.task_values[i], s(dirs), rtol=rel)
        assert result.score[i] == pytest.approx(float(np.min(s(dirs))), rel=rel)
    w = np.linalg.eigvalsh(s.form.cost_reduced) if s.form.reachable_dim else np.zeros(1)
    if s.form.reachable_dim == 3 and w[1] - w[0] > 1e-6 * w[-1]:  # a unique best axis
        assert abs(float(result.max_axis[i] @ s.extrema.max_axis)) == pytest.approx(1.0, abs=1e-8)


def wrapped_three_finger_urdf(tmp_path, *, rpy=(0.0, 0.0, 0.0), xyz=(0.0, 0.0, 0.0), wrist=False, **args):
    """The built-in hand's URDF under a new root link: a fixed placement (rpy, xyz) or a wrist joint.

    The world frame is then the new root; the palm sits at (xyz, rpy) in it.
    """
    import xacro

    xml = xacro.process_file(
        str(MODELS / "three_finger_hand.urdf.xacro"), mappings={k: str(v) for k, v in args.items()}
    ).toxml()
    start = xml.index(">", xml.index("<robot ")) + 1
    jtype = "revolute" if wrist else "fixed"
    limit = '<axis xyz="1 0 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>' if wrist else ""
    extra = (
        '<link name="world_root"/>'
        f'<joint name="root_joint" type="{jtype}"><parent link="world_root"/><child link="palm"/>'
        f'<origin xyz="{_nums(xyz)}" rpy="{_nums(rpy)}"/>{limit}</joint>'
    )
    out = tmp_path / ("wrist_hand.urdf" if wrist else "wrapped_hand.urdf")
    out.write_text(xml[:start] + extra + xml[start:])
    return out


def _nums(v) -> str:
    return " ".join(repr(float(x)) for x in v)
