"""Contact truth: fingertips touch the object and nothing sinks into it, checked by another program.

The oracle is MuJoCo's own ``mj_geomDistance`` on the hand's MJCF compiled by MuJoCo, with the grasp's
sphere added to the world body: every geom of the hand that collides (contype or conaffinity set) against
the sphere, at the grasp's joints. For meshes, the oracle is exact triangle distances computed here in numpy
(Ericson's closest point on a triangle), not coal.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MODELS

import dexmanip
from dexmanip.geometry_collision import collision_report
from dexmanip.grasp import Grasp
from dexmanip.hand import Hand
from dexmanip.objects import GraspedObject
from dexmanip.placement import named_posture, place_object

mujoco = pytest.importorskip("mujoco")

HANDS = MODELS / "hands"
ALLEGRO = HANDS / "wonik_allegro" / "right_hand.xml"
SHADOW = HANDS / "shadow_hand" / "right_hand.xml"
GRASPS = MODELS / "grasps"
#: The acceptance bound [m]: every geometry within 0.5 mm of clean, the touching links within 0.5 mm of the object.
BOUND = 5e-4


def mujoco_distances(hand: Hand, q: np.ndarray, obj: GraspedObject) -> dict[str, tuple[str, float]]:
    """Geom name -> (body, signed distance [m]) of every colliding geom of the hand to the sphere, by MuJoCo."""
    spec = mujoco.MjSpec.from_file(str(hand.source))
    body = spec.worldbody.add_body(name="oracle_object", pos=obj.position.tolist())
    body.add_geom(name="oracle_sphere", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[obj.radius, 0, 0])
    m = spec.compile()
    d = mujoco.MjData(m)
    for name, value in zip(hand.joint_names, q, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_forward(m, d)
    sphere = m.geom("oracle_sphere").id
    out = {}
    fromto = np.zeros(6)
    for i in range(m.ngeom):
        if i == sphere or (m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0):
            continue
        dist = mujoco.mj_geomDistance(m, d, i, sphere, 1.0, fromto)
        out[m.geom(i).name or f"geom{i}"] = (m.body(m.geom_bodyid[i]).name, float(dist))
    return out


def check_clean(hand: Hand, q: np.ndarray, obj: GraspedObject, touching: list[str]) -> dict[str, float]:
    """Assert MuJoCo finds no geom deeper than BOUND and each touching body within BOUND of the sphere."""
    dist = mujoco_distances(hand, q, obj)
    assert min(v for _, v in dist.values()) >= -BOUND, sorted(dist.items(), key=lambda kv: kv[1][1])[:3]
    per_body: dict[str, float] = {}
    for body, v in dist.values():
        per_body[body] = min(v, per_body.get(body, np.inf))
    for link in touching:
        assert abs(per_body[link]) <= BOUND, (link, per_body[link])
    return per_body


@pytest.mark.parametrize(
    ("path", "posture", "fingers"),
    [(ALLEGRO, "mid", ["ff", "mf", "th"]), (ALLEGRO, "mid", ["ff", "mf", "rf", "th"]), (SHADOW, "grasp hard", None)],
)
def test_placed_grasps_are_clean_by_mujocos_own_distances(path, posture, fingers):
    hand = dexmanip.load_hand(str(path))
    keyframes = str(path.parent / "keyframes.xml") if (path.parent / "keyframes.xml").is_file() else None
    q = named_posture(hand, posture, keyframes)
    placement = place_object(hand, q, fingers=fingers, model="hard_finger")
    placed = placement.placed
    links = [c.link for c in placed.contacts]
    per_body = check_clean(hand, placed.q, placed.obj, links)
    # dexmanip's own report agrees with MuJoCo to 1e-6 m on every touching body, and calls it clean
    report = placed.collisions
    assert not report.collides()
    for d in report.closest_per_finger():
        if d.link_a in per_body:
            assert d.distance == pytest.approx(per_body[d.link_a], abs=1e-6) or d.link_a not in links


@pytest.mark.parametrize("name", ["menagerie_allegro_sphere.yaml", "shadow_sphere.yaml"])
def test_shipped_real_hand_grasps_are_clean(name):
    placed = dexmanip.load_grasp(GRASPS / name).place()
    check_clean(placed.hand, placed.q, placed.obj, [c.link for c in placed.contacts])
    assert not placed.warnings


def test_a_fingertip_inside_the_ball_is_reported_as_colliding_with_mujocos_depth():
    """The Allegro grasp shipped before (index capsule 8.4 mm inside the ball): now a collision, named."""
    hand = dexmanip.load_hand(str(ALLEGRO))
    q = hand.q_from_fingers(
        {
            "ff": [0.0, 0.707, 0.7675, 0.6955],
            "mf": [0.0, 0.707, 0.7675, 0.6955],
            "rf": [0.0, 0.707, 0.7675, 0.6955],
            "th": [0.8295, 0.529, 0.7275, 0.7785],
        }
    )
    obj = GraspedObject.sphere(0.0360602098085564, [0.01255292927052141, -0.022133568900757603, 0.0959555853325286])
    truth = mujoco_distances(hand, q, obj)
    report = collision_report(hand.configuration(q), obj)
    deepest = report.deepest()
    assert deepest is not None and deepest.link_a == "ff_tip"
    assert deepest.distance == pytest.approx(min(v for b, v in truth.values() if b == "ff_tip"), abs=1e-6)
    assert deepest.distance < -8e-3 and report.collides()
    assert any("ff_tip" in line and "inside the object" in line for line in report.describe())


def test_ik_puts_a_ball_tip_tangent_to_the_object_at_the_contact():
    """A fingertip ball of radius r meets a sphere (C, R) at contact c only with its centre at c + r n."""
    hand = dexmanip.load_hand(str(ALLEGRO))
    placed = dexmanip.load_grasp(GRASPS / "menagerie_allegro_sphere.yaml").place()
    obj = placed.obj
    # move the contacts 6 degrees around the sphere and let IK (joints omitted) reach them tangentially
    from dexmanip.contacts import Contact

    rot = np.array([[np.cos(0.1), -np.sin(0.1), 0.0], [np.sin(0.1), np.cos(0.1), 0.0], [0.0, 0.0, 1.0]])
    contacts = [Contact(name=c.name, link=c.link, p_object=rot @ c.p_object) for c in placed.contacts]
    grasp = Grasp(hand=hand, obj=obj, contacts=tuple(contacts), ik_start=placed.q, model="hard_finger")
    moved = grasp.place()
    for state in moved.contact_states:
        capsule = next(g for g in hand.collision_model.geometryObjects if g.name == f"{state.contact.link}_geom1")
        conf = moved.configuration
        oMg = conf.placement(state.contact.link).act(
            hand.model.frames[hand.frame_id(state.contact.link)].placement.actInv(capsule.placement)
        )
        h, r = capsule.geometry.halfLength, capsule.geometry.radius
        ends = [oMg.act(np.array([0.0, 0.0, s * h])) for s in (-1.0, 1.0)]
        n = (state.p_world - obj.position) / obj.radius
        # the capsule's point nearest the centre is at distance R + r, on the line through the contact
        seg = ends[1] - ends[0]
        t = np.clip((obj.position - ends[0]) @ seg / (seg @ seg), 0.0, 1.0)
        nearest = ends[0] + t * seg
        assert np.linalg.norm(nearest - obj.position) == pytest.approx(obj.radius + r, abs=2e-6)
        np.testing.assert_allclose(nearest, state.p_world + r * n, atol=2e-6)
    check_clean(hand, moved.q, obj, [c.link for c in moved.contacts])


# ---------------------------------------------------------------------- non-convex meshes
def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return float(np.linalg.norm(p - a))
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return float(np.linalg.norm(p - b))
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return float(np.linalg.norm(p - (a + d1 / (d1 - d3) * ab)))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return float(np.linalg.norm(p - c))
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return float(np.linalg.norm(p - (a + d2 / (d2 - d6) * ac)))
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        return float(np.linalg.norm(p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))))
    denom = 1.0 / (va + vb + vc)
    return float(np.linalg.norm(p - (a + ab * vb * denom + ac * vc * denom)))


URDF_RING = """<robot name="ring">
  <link name="palm"/>
  <link name="f1_link"><collision><geometry><mesh filename="ring.stl"/></geometry></collision></link>
  <link name="f1_tip"/>
  <joint name="f1_joint" type="revolute"><parent link="palm"/><child link="f1_link"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="f1_tip_joint" type="fixed"><parent link="f1_link"/><child link="f1_tip"/>
    <origin xyz="0.05 0 0"/></joint>
</robot>
"""


def test_a_non_convex_mesh_is_measured_by_its_triangles(tmp_path):
    """A ring link (annulus, 10/20 mm radii) with a ball in its hole: its hull would swallow the ball."""
    trimesh = pytest.importorskip("trimesh")
    ring = trimesh.creation.annulus(r_min=0.010, r_max=0.020, height=0.010, sections=48)
    ring.export(tmp_path / "ring.stl")
    (tmp_path / "ring.urdf").write_text(URDF_RING)
    hand = dexmanip.load_hand(str(tmp_path / "ring.urdf"), fingers=["f1_tip"])
    conf = hand.configuration(np.zeros(1))
    tris = np.asarray(ring.triangles)
    # balls in the hole, on the rim and through the ring's wall: exact distance to the triangles minus R
    cases = (([0.0, 0.0, 0.0], 0.006), ([0.002, 0.001, 0.0], 0.0075), ([0.015, 0.0, 0.012], 0.004))
    cases += (([0.0, 0.021, 0.0], 0.004),)
    for centre, radius in cases:
        c = np.array(centre)
        exact = min(point_triangle_distance(c, *t) for t in tris) - radius
        report = collision_report(conf, GraspedObject.sphere(radius, c))
        (pair,) = [d for d in report.finger_object if d.link_a == "f1_link"]
        assert pair.distance == pytest.approx(exact, abs=1e-7), centre
    # the ball in the hole is clear of the ring (3.8 mm), where its convex hull would put it 16 mm deep
    assert collision_report(conf, GraspedObject.sphere(0.006, [0.0, 0.0, 0.0])).depth == 0.0
    # a ball through the outer wall collides, by the triangles' depth
    wall = collision_report(conf, GraspedObject.sphere(0.004, [0.0, 0.021, 0.0]))
    assert wall.collides() and 2.9e-3 < wall.depth < 3.1e-3


_FILTERED = """<mujoco model="filtered">
  <worldbody>
    <body name="palm">
      <geom name="palm_box" type="box" size="0.02 0.02 0.005"/>
      {fingers}
    </body>
  </worldbody>
  <contact><exclude body1="a_tip" body2="b_tip"/></contact>
</mujoco>"""
_FINGER = """<body name="{f}_link" pos="{x} 0 0.01">
        <joint name="{f}_j" axis="0 1 0" range="-1.5 1.5"/>
        <geom name="{f}_shaft" type="capsule" fromto="0 0 0 0 0 0.04" size="0.006" {bits}/>
        <body name="{f}_tip" pos="0 0 0.04"><geom name="{f}_ball" type="sphere" size="0.009"/></body>
      </body>"""


def test_finger_pairs_are_those_mujoco_collides(tmp_path):
    """Three fingers leaning together, their shafts and tip balls overlapping: the pairs the collision check
    reports as overlapping are exactly the geom pairs MuJoCo's own collision finds in contact (mj_forward):
    a ``<contact><exclude>`` (tips a and b) and contype/conaffinity bits that do not meet (shaft c) filter
    pairs out in both."""
    fingers = "\n      ".join(
        _FINGER.format(f=f, x=x, bits='contype="2" conaffinity="2"' if f == "c" else "")
        for f, x in (("a", -0.012), ("b", 0.0), ("c", 0.012))
    )
    path = tmp_path / "filtered.xml"
    path.write_text(_FILTERED.format(fingers=fingers))
    hand = dexmanip.load_hand(path, fingers=["a_tip", "b_tip", "c_tip"])
    q = np.array([0.15, 0.0, -0.15])  # a and c lean onto b
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    theirs = {frozenset((m.geom(c.geom1).name, m.geom(c.geom2).name)) for c in d.contact[: d.ncon] if c.dist < 0}
    theirs = {p for p in theirs if "palm_box" not in p}
    report = collision_report(hand.configuration(q), GraspedObject.sphere(0.01, np.array([0.0, 0.0, 1.0])))
    ours = {frozenset((p.a, p.b)) for p in report.finger_finger if p.distance < 0}
    assert frozenset(("a_ball", "b_ball")) in hand.collision_exclusions
    assert frozenset(("b_shaft", "c_shaft")) in hand.collision_exclusions  # bits 1 and 2 do not meet
    assert ours == theirs and len(ours) >= 2, (ours, theirs)


def _fan(n: int, flat: bool) -> tuple[np.ndarray, np.ndarray]:
    """A fan of n triangles about one apex (a cone 10 mm high of radius 10 mm, or flat in z = 0) [m]."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.stack([0.01 * np.cos(t), 0.01 * np.sin(t), np.zeros(n)], axis=1)
    apex = np.array([[0.0, 0.0, 0.0 if flat else 0.01]])
    vertices = np.vstack([apex, rim])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    return vertices, faces


@pytest.mark.parametrize("flat", [False, True])
def test_a_mesh_coal_cannot_hull_is_measured_by_its_triangles(tmp_path, flat):
    """A fan of 300 triangles about one vertex: its hull's apex has 300 neighbours, more than coal's 255
    ("Too many neighbors", a traceback), and the flat fan crashed the process in coal's qhull call. Both are
    measured by their triangles: each distance to a ball equals the exact triangle distance minus R."""
    trimesh = pytest.importorskip("trimesh")
    vertices, faces = _fan(300, flat)
    trimesh.Trimesh(vertices, faces, process=False).export(tmp_path / "fan.stl")
    urdf = tmp_path / "fan.urdf"
    urdf.write_text(
        '<robot name="fan"><link name="base"/><link name="arm"/><link name="tip"><collision><geometry>'
        '<mesh filename="fan.stl"/></geometry></collision></link><joint name="j" type="revolute">'
        '<parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint><joint name="f" type="fixed">'
        '<parent link="arm"/><child link="tip"/><origin xyz="0 0 0.03"/></joint></robot>'
    )
    hand = dexmanip.load_hand(urdf, fingers=["tip"])
    tris = vertices[faces]
    for centre in ([0.0, 0.0, 0.03], [0.02, 0.005, 0.004], [-0.004, 0.0, -0.02]):  # in the tip frame, 30 mm up
        obj = GraspedObject.sphere(0.008, np.add(centre, [0.0, 0.0, 0.03]))
        (d,) = [p for p in collision_report(hand.configuration(np.zeros(1)), obj).finger_object if p.a == "tip_0"]
        exact = min(point_triangle_distance(np.array(centre), *t) for t in tris) - 0.008
        assert exact > 0 and d.distance == pytest.approx(exact, abs=1e-9)


# ---------------------------------------------------------------------- the optimiser's best grasps
def test_the_allegro_mjcf_optimisation_best_grasp_is_clean_by_mujoco():
    """dexmanip optimize on the Menagerie Allegro (MJCF): MuJoCo's mj_geomDistance, not coal, finds every geom
    of the best grasp within 0.5 mm of clean and each touching link within 0.5 mm of the ball.

    The shipped file's search with two coarse starts (and the base) instead of six, to keep the test short.
    """
    from dataclasses import replace

    from dexmanip.io.optimizations import load_optimization
    from dexmanip.studies.optimize import optimize

    problem = load_optimization(MODELS / "optimizations" / "menagerie_allegro_push_x.yaml")
    assert str(problem.hand.source).endswith("wonik_allegro/right_hand.xml")
    problem = replace(problem, search=replace(problem.search, starts=2, recombinations=0))
    result = optimize(problem)
    assert result.is_feasible() and result.base_value is not None
    assert result.value > 2.0 * result.base_value  # it optimised (the base grasp: 1.0188e-3 m^2)
    best = result.best
    links = [c.link for c in best.contacts]
    per_body = check_clean(best.hand, best.q, best.obj, links)
    # the optimiser's one collision model (coal, through the checker) agrees with MuJoCo on the touching links
    report = collision_report(best.hand.configuration(best.q), best.obj)
    for d in report.closest_per_finger():
        if d.link_a in links:
            assert d.distance == pytest.approx(per_body[d.link_a], abs=1e-6)
