"""Fingertip pads: analytic support points, the tip-link rule, declared pad frames, real hands, properties."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dexmanip.errors import ConfigurationError, FrameNotFound, InvalidDirection, ModelLoadError
from dexmanip.hand.pads import (
    declared_pad_frame,
    find_pad,
    finger_base_joint,
    outward_direction,
    pad_point,
    support_point,
    tip_geometry_ids,
)

ROOT = Path(__file__).resolve().parent.parent
COUPLED = ROOT / "tests" / "data" / "coupled_three_finger.urdf"

# The hand-made finger: j1 about z at P_J1, j2 at P_J1 + D_TIP with the distal frame rotated by TIP_RPY.
P_J1 = np.array([0.01, 0.02, 0.0])
D_TIP = np.array([0.04, 0.0, 0.03])  # |D_TIP| = 0.05, so u_world = (0.8, 0, 0.6) at q = 0
TIP_RPY = (0.3, -0.2, 0.5)
GEOM_XYZ = np.array([0.01, 0.002, -0.003])
GEOM_RPY = (0.4, 0.1, -0.7)


def rpy(r: tuple[float, float, float]) -> np.ndarray:
    """URDF rpy: fixed-axis x, y, z rotations, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return Rotation.from_euler("xyz", r).as_matrix()


def fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def finger_urdf(distal: str = "", extra: str = "") -> str:
    """Palm -> j1 (about z) -> proximal -> j2 (about y) -> distal; ``distal`` goes inside the distal link."""
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    return f"""<robot name="finger">
  <link name="palm"/>
  <link name="proximal">
    <collision><origin xyz="0.02 0 0"/><geometry><box size="0.04 0.01 0.01"/></geometry></collision>
  </link>
  <link name="distal">{distal}</link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="proximal"/>
    <origin xyz="{fmt(P_J1)}"/><axis xyz="0 0 1"/>{limit}</joint>
  <joint name="j2" type="revolute"><parent link="proximal"/><child link="distal"/>
    <origin xyz="{fmt(D_TIP)}" rpy="{fmt(TIP_RPY)}"/><axis xyz="0 1 0"/>{limit}</joint>
  {extra}
</robot>"""


def collision(geometry: str, xyz=GEOM_XYZ, rpy_=GEOM_RPY) -> str:
    return f'<collision><origin xyz="{fmt(xyz)}" rpy="{fmt(rpy_)}"/><geometry>{geometry}</geometry></collision>'


def fixed_link(name: str, parent: str, xyz, body: str = "") -> str:
    return (
        f'<link name="{name}">{body}</link><joint name="{name}_joint" type="fixed"><parent link="{parent}"/>'
        f'<child link="{name}"/><origin xyz="{fmt(xyz)}"/></joint>'
    )


def load(xml: str, tmp_path: Path | None = None):
    model = pin.buildModelFromXML(xml)
    dirs = [str(tmp_path)] if tmp_path is not None else []
    geom = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.COLLISION, package_dirs=dirs)
    return model, geom


def u_tip_at_neutral() -> np.ndarray:
    return rpy(TIP_RPY).T @ (D_TIP / np.linalg.norm(D_TIP))


def with_shape(model: pin.Model, shape, placement: pin.SE3, frame: str = "distal") -> pin.GeometryModel:
    """A geometry model holding one object ``shape`` at ``placement`` relative to ``frame``."""
    gm = pin.GeometryModel()
    fid = model.getFrameId(frame)
    f = model.frames[fid]
    gm.addGeometryObject(pin.GeometryObject("shape", f.parentJoint, fid, f.placement * placement, shape))
    return gm


def bvh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    b = coal.BVHModelOBBRSS()
    b.beginModel(len(faces), len(vertices))
    b.addVertices(np.asarray(vertices, dtype=float))
    b.addTriangles(np.asarray(faces, dtype=np.int64))
    b.endModel()
    return b


GEOM_SE3 = pin.SE3(rpy(GEOM_RPY), GEOM_XYZ)


# ---------------------------------------------------------------------- outward direction
def test_outward_direction_is_base_to_tip_in_the_tip_frame():
    model = pin.buildModelFromXML(finger_urdf())
    np.testing.assert_allclose(outward_direction(model, "distal"), u_tip_at_neutral(), atol=1e-15)
    # at q: j1 turns the whole finger about z (u_world turns with it), j2 turns the tip frame only
    q = np.array([0.4, 0.7])
    Rz, Ry = Rotation.from_euler("z", 0.4).as_matrix(), Rotation.from_euler("y", 0.7).as_matrix()
    u_world = Rz @ (D_TIP / 0.05)
    R_tip = Rz @ rpy(TIP_RPY) @ Ry
    np.testing.assert_allclose(outward_direction(model, "distal", q), R_tip.T @ u_world, atol=1e-15)
    assert model.names[finger_base_joint(model, "distal")] == "j1"


def test_finger_base_joint_stops_below_a_shared_wrist():
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'

    def joint(name, parent, child, xyz):
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>{limit}</joint>'
        )

    links = "".join(f'<link name="{n}"/>' for n in ("arm", "palm", "a1", "a2", "b1"))
    xml = (
        f'<robot name="w">{links}{joint("wrist", "arm", "palm", "0 0 0.1")}{joint("fa1", "palm", "a1", "0.02 0 0")}'
        f"{joint('fa2', 'a1', 'a2', '0.03 0 0')}{joint('fb1', 'palm', 'b1', '-0.02 0 0')}</robot>"
    )
    model = pin.buildModelFromXML(xml)
    assert model.names[finger_base_joint(model, "a2")] == "fa1"
    assert model.names[finger_base_joint(model, "b1")] == "fb1"
    links = '<link name="arm"/><link name="palm"/><link name="a1"/>'
    joints = joint("wrist", "arm", "palm", "0 0 0.1") + joint("fa1", "palm", "a1", "0.02 0 0")
    one = pin.buildModelFromXML(f'<robot name="o">{links}{joints}</robot>')
    assert one.names[finger_base_joint(one, "a1")] == "wrist"  # nothing branches: the wrist is the finger's


def test_outward_direction_errors():
    model = pin.buildModelFromXML(finger_urdf())
    with pytest.raises(FrameNotFound, match="'nope'"):
        outward_direction(model, "nope")
    with pytest.raises(ModelLoadError, match="palm"):
        outward_direction(model, "palm")
    with pytest.raises(ConfigurationError, match="n_q = 2"):
        outward_direction(model, "distal", np.zeros(3))
    with pytest.raises(ConfigurationError, match="non-finite"):
        outward_direction(model, "distal", np.array([0.0, np.nan]))
    # a one-joint finger whose tip frame is the joint's own frame has no outward direction
    with pytest.raises(ModelLoadError, match="undefined"):
        outward_direction(model, "proximal")


# ---------------------------------------------------------------------- analytic support points
def box_support(size, u):
    R, c = rpy(GEOM_RPY), GEOM_XYZ
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * np.asarray(size) / 2
    pts = c + corners @ R.T
    return pts[np.argmax(pts @ u)]


def axis_in_tip():
    return rpy(GEOM_RPY)[:, 2]


def cylinder_support(r, length, u):
    a = axis_in_tip()
    w = u - (a @ u) * a
    return GEOM_XYZ + length / 2 * np.sign(a @ u) * a + r * w / np.linalg.norm(w)


def capsule_support(r, length, u):
    a = axis_in_tip()
    return GEOM_XYZ + length / 2 * np.sign(a @ u) * a + r * u


def cone_support(r, length, u):
    a = axis_in_tip()
    w = u - (a @ u) * a
    apex, rim = GEOM_XYZ + length / 2 * a, GEOM_XYZ - length / 2 * a + r * w / np.linalg.norm(w)
    return apex if apex @ u >= rim @ u else rim


@pytest.mark.parametrize(
    ("geometry", "expected"),
    [
        ('<sphere radius="0.007"/>', lambda u: GEOM_XYZ + 0.007 * u),
        ('<box size="0.01 0.02 0.006"/>', lambda u: box_support((0.01, 0.02, 0.006), u)),
        ('<cylinder radius="0.004" length="0.03"/>', lambda u: cylinder_support(0.004, 0.03, u)),
    ],
    ids=["sphere", "box", "cylinder"],
)
def test_pad_of_a_urdf_primitive_is_its_analytic_support_point(geometry, expected):
    model, geom = load(finger_urdf(collision(geometry)))
    u = u_tip_at_neutral()
    np.testing.assert_allclose(pad_point(model, geom, "distal"), expected(u), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("shape", "expected"),
    [
        (coal.Capsule(0.005, 0.02), lambda u: capsule_support(0.005, 0.02, u)),
        (coal.Cone(0.006, 0.01), lambda u: cone_support(0.006, 0.01, u)),
        (coal.Cone(0.001, 0.04), lambda u: cone_support(0.001, 0.04, u)),
    ],
    ids=["capsule", "cone-rim", "cone-apex"],
)
def test_pad_of_a_coal_primitive_is_its_analytic_support_point(shape, expected):
    model = pin.buildModelFromXML(finger_urdf())
    geom = with_shape(model, shape, GEOM_SE3)
    np.testing.assert_allclose(pad_point(model, geom, "distal"), expected(u_tip_at_neutral()), rtol=0, atol=1e-12)


def test_pad_of_an_ellipsoid_is_where_its_normal_is_the_outward_direction():
    radii = np.array([0.01, 0.004, 0.006])
    model = pin.buildModelFromXML(finger_urdf())
    pad = pad_point(model, with_shape(model, coal.Ellipsoid(radii), GEOM_SE3), "distal")
    u = u_tip_at_neutral()
    x = GEOM_SE3.actInv(pad)  # in the ellipsoid's frame
    assert abs(float(np.sum((x / radii) ** 2)) - 1.0) <= 1e-12  # on the surface
    normal = GEOM_SE3.rotation @ (x / radii**2)
    np.testing.assert_allclose(normal / np.linalg.norm(normal), u, atol=1e-12)


def test_swept_sphere_radius_inflates_the_support_point():
    sphere = coal.Sphere(0.005)
    sphere.setSweptSphereRadius(0.001)
    model = pin.buildModelFromXML(finger_urdf())
    u = u_tip_at_neutral()
    np.testing.assert_allclose(pad_point(model, with_shape(model, sphere, GEOM_SE3), "distal"), GEOM_XYZ + 0.006 * u)


def test_pad_of_a_scaled_mesh_is_its_farthest_vertex(tmp_path):
    rng = np.random.default_rng(7)
    # dyadic vertices and scales: exact in the OBJ text and in assimp's single-precision floats
    hull = trimesh.convex.convex_hull(np.round(rng.normal(size=(40, 3)) * 256) / 256)
    hull.export(tmp_path / "tip.obj")
    scale = np.array([1 / 256, 3 / 512, 5 / 1024])  # about 4, 6 and 5 mm
    xml = finger_urdf(collision(f'<mesh filename="tip.obj" scale="{fmt(scale)}"/>'))
    model, geom = load(xml, tmp_path)
    vertices = trimesh.load(tmp_path / "tip.obj", force="mesh").vertices * scale  # independent reader
    pts = GEOM_XYZ + vertices @ rpy(GEOM_RPY).T
    u = u_tip_at_neutral()
    np.testing.assert_allclose(pad_point(model, geom, "distal"), pts[np.argmax(pts @ u)], rtol=0, atol=1e-12)


def test_pad_of_several_objects_is_the_farthest_support_point():
    u = u_tip_at_neutral()
    near = collision('<sphere radius="0.002"/>', xyz=np.zeros(3), rpy_=(0, 0, 0))
    far = collision('<sphere radius="0.003"/>', xyz=0.01 * u, rpy_=(0, 0, 0))
    model, geom = load(finger_urdf(near + far))
    np.testing.assert_allclose(pad_point(model, geom, "distal"), 0.013 * u, atol=1e-15)


def test_support_point_ties_and_errors():
    np.testing.assert_array_equal(support_point(coal.Box(0.02, 0.04, 0.06), [1.0, 0.0, 0.0]), [0.01, 0.0, 0.0])
    np.testing.assert_array_equal(support_point(coal.Cylinder(0.01, 0.04), [0.0, 0.0, -2.0]), [0.0, 0.0, -0.02])
    np.testing.assert_allclose(support_point(coal.Cylinder(0.01, 0.04), [0.0, 3.0, 0.0]), [0.0, 0.01, 0.0])
    np.testing.assert_allclose(support_point(coal.Capsule(0.01, 0.04), [1.0, 0.0, 0.0]), [0.01, 0.0, 0.0])
    with pytest.raises(InvalidDirection):
        support_point(coal.Sphere(0.01), [0.0, 0.0, 0.0])
    with pytest.raises(InvalidDirection):
        support_point(coal.Sphere(0.01), [np.nan, 0.0, 1.0])
    with pytest.raises(ModelLoadError, match="Halfspace"):
        support_point(coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), [0.0, 0.0, 1.0])


def test_pad_errors_name_the_tip_and_geometry():
    model = pin.buildModelFromXML(finger_urdf())
    with pytest.raises(ModelLoadError, match=r"'distal'.*no geometry"):
        pad_point(model, pin.GeometryModel(), "distal")
    assert find_pad(model, pin.GeometryModel(), "distal") is None
    assert find_pad(model, None, "distal") is None
    half = with_shape(model, coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), pin.SE3.Identity())
    with pytest.raises(ModelLoadError, match="geometry 'shape'"):
        pad_point(model, half, "distal")


# ---------------------------------------------------------------------- the tip link rule
def test_tip_link_geometry_is_the_tip_branch_of_the_rigid_body():
    u = u_tip_at_neutral()
    distal = collision('<box size="0.01 0.02 0.006"/>')
    # "tip": a geometry-less link fixed at the fingertip; "sensor": a far sphere on another branch
    extra = fixed_link("tip", "distal", 0.012 * u) + fixed_link(
        "sensor", "distal", 0.03 * u, collision('<sphere radius="0.002"/>', xyz=np.zeros(3), rpy_=(0, 0, 0))
    )
    model, geom = load(finger_urdf(distal, extra))
    names = {t: [geom.geometryObjects[i].name for i in tip_geometry_ids(model, geom, t)] for t in ("tip", "distal")}
    assert names["tip"] == ["distal_0"]  # the link it is fixed to, not the sensor branch
    assert sorted(names["distal"]) == ["distal_0", "sensor_0"]  # its fixed descendants too
    # the pad of "tip" is the box's support point, expressed in the tip frame (axes of the distal frame)
    u_tip = outward_direction(model, "tip")
    np.testing.assert_allclose(pad_point(model, geom, "tip"), box_support((0.01, 0.02, 0.006), u_tip) - 0.012 * u)
    # geometry without a parent frame (reduced GeometryObject constructor) belongs to its joint's links
    gm = pin.GeometryModel()
    gm.addGeometryObject(pin.GeometryObject("loose", model.getJointId("j2"), pin.SE3.Identity(), coal.Sphere(0.001)))
    assert tip_geometry_ids(model, gm, "tip") == (0,)


def test_builtin_hand_pad_is_on_its_tip_sphere():
    """The three-finger hand's visual tip spheres (r = 3 mm) hold the pads: p = 0.003 u, u = (l2 + l3, 0, l1)."""
    model = pin.buildModelFromUrdf(str(COUPLED))
    visual = pin.buildGeomFromUrdf(model, str(COUPLED), pin.GeometryType.VISUAL)
    u = np.array([0.05, 0.0, 0.02]) / np.hypot(0.05, 0.02)
    for tip in ("f1_tip", "f2_tip", "f3_tip"):
        np.testing.assert_allclose(outward_direction(model, tip), u, atol=1e-15)
        np.testing.assert_allclose(pad_point(model, visual, tip), 0.003 * u, atol=1e-15)
        assert declared_pad_frame(model, tip) is None
        pad = find_pad(model, visual, tip)
        assert pad is not None and pad.source == "geometry"


# ---------------------------------------------------------------------- declared pad frames
@pytest.mark.parametrize(
    ("children", "expected"),
    [
        ([("ff_pad", 0.01)], "ff_pad"),
        ([("fingertip", 0.01)], "fingertip"),
        ([("ff_tip", 0.01), ("ff_pad", 0.005)], "ff_pad"),  # "pad" outranks "tip"
        ([("ff_pad", 0.0)], None),  # at the tip origin: not beyond it
        ([("ff_pad", -0.01)], None),  # behind it
        ([("sensor", 0.01)], None),  # no pad / tip name
        ([("pad_a", 0.01), ("pad_b", 0.02)], None),  # ambiguous
        ([("laptop", 0.01)], None),  # "tip" must end a token ("laptop" ends in "top")
    ],
)
def test_declared_pad_frame_rule(children, expected):
    u = u_tip_at_neutral()
    extra = "".join(fixed_link(name, "distal", d * u) for name, d in children)
    model = pin.buildModelFromXML(finger_urdf("", extra))
    assert declared_pad_frame(model, "distal") == expected


def test_declared_pad_frame_wins_over_geometry_and_sites_count():
    u = u_tip_at_neutral()
    model, geom = load(finger_urdf(collision('<sphere radius="0.007"/>')))
    fid = model.getFrameId("distal")
    f = model.frames[fid]
    site = pin.Frame("rh_fftip", f.parentJoint, fid, f.placement * pin.SE3(np.eye(3), 0.02 * u), pin.FrameType.OP_FRAME)
    model.addFrame(site, False)
    assert declared_pad_frame(model, "distal") == "rh_fftip"
    pad = find_pad(model, geom, "distal")
    assert pad is not None and pad.source == "frame 'rh_fftip'"
    np.testing.assert_allclose(pad.p_tip_pad, 0.02 * u, atol=1e-15)
    # a frame named like a pad on another link (another joint) is not the distal link's pad
    pid = model.getFrameId("proximal")
    g = model.frames[pid]
    far = pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.0]))
    model.addFrame(pin.Frame("big_pad", g.parentJoint, pid, far, pin.FrameType.OP_FRAME), False)
    assert declared_pad_frame(model, "distal") == "rh_fftip"


# ---------------------------------------------------------------------- the Inspire hand


# ---------------------------------------------------------------------- properties
def surface_points(kind: str, p: np.ndarray, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    """Random points on the surface of a primitive in its own frame (coal conventions, axis z)."""
    d = rng.normal(size=(n, 3))
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    theta = rng.uniform(0, 2 * np.pi, size=n)
    ring = np.c_[np.cos(theta), np.sin(theta), np.zeros(n)]
    if kind == "sphere":
        return p[0] * unit
    if kind == "ellipsoid":
        return p[:3] * unit
    if kind == "box":
        h = p[:3] / 2
        pts = rng.uniform(-h, h, size=(n, 3))
        axis, sign = rng.integers(0, 3, size=n), rng.choice([-1.0, 1.0], size=n)
        pts[np.arange(n), axis] = sign * h[axis]
        return pts
    r, hl = p[0], p[1] / 2
    z = rng.uniform(-hl, hl, size=n)
    side = r * ring + np.c_[np.zeros(n), np.zeros(n), z]
    if kind == "cylinder":
        cap = rng.uniform(0, r, size=(n, 1)) * ring + np.c_[np.zeros(n), np.zeros(n), rng.choice([-hl, hl], size=n)]
        return np.r_[side, cap]
    if kind == "capsule":
        ends = r * unit + np.c_[np.zeros(n), np.zeros(n), np.sign(unit[:, 2]) * hl]
        return np.r_[side, ends]
    t = rng.uniform(0, 1, size=(n, 1))  # cone: lateral surface and base disc
    lateral = r * (1 - t) * ring + np.c_[np.zeros(n), np.zeros(n), -hl + 2 * hl * t[:, 0]]
    base = rng.uniform(0, r, size=(n, 1)) * ring + np.c_[np.zeros(n), np.zeros(n), np.full(n, -hl)]
    return np.r_[lateral, base]


def make_shape(kind: str, p: np.ndarray):
    return {
        "sphere": lambda: coal.Sphere(p[0]),
        "box": lambda: coal.Box(p[0], p[1], p[2]),
        "capsule": lambda: coal.Capsule(p[0], p[1]),
        "cylinder": lambda: coal.Cylinder(p[0], p[1]),
        "cone": lambda: coal.Cone(p[0], p[1]),
        "ellipsoid": lambda: coal.Ellipsoid(p[:3]),
    }[kind]()


FINGER = pin.buildModelFromXML(finger_urdf())
sizes = st.lists(st.floats(0.001, 0.03), min_size=3, max_size=3).map(np.array)
vectors = st.lists(st.floats(-0.02, 0.02), min_size=3, max_size=3).map(np.array)
quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)
joint_q = st.lists(st.floats(-1, 1), min_size=2, max_size=2).map(np.array)


def placement(xyz: np.ndarray, quat: list[float]) -> pin.SE3:
    return pin.SE3(Rotation.from_quat(np.asarray(quat) / np.linalg.norm(quat)).as_matrix(), xyz)


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(["sphere", "box", "capsule", "cylinder", "cone", "ellipsoid"]),
    p=sizes,
    xyz=vectors,
    quat=quats,
    q=joint_q,
    seed=st.integers(0, 2**32 - 1),
)
def test_property_primitive_pad_is_at_least_as_far_out_as_any_surface_point(kind, p, xyz, quat, q, seed):
    tipMg = placement(xyz, quat)
    pad = pad_point(FINGER, with_shape(FINGER, make_shape(kind, p), tipMg), "distal", q)
    u = outward_direction(FINGER, "distal", q)
    pts = surface_points(kind, p, np.random.default_rng(seed)) @ tipMg.rotation.T + tipMg.translation
    tie = 1e-6 * max(float(np.linalg.norm(D_TIP)), float(np.max(p)))  # a face nearly square to u: its centre
    assert float(u @ pad) >= float(np.max(pts @ u)) - tie - 1e-12


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    xyz=vectors,
    quat=quats,
    q=joint_q,
    convex=st.booleans(),
)
def test_property_mesh_pad_is_at_least_as_far_out_as_every_vertex(seed, xyz, quat, q, convex):
    rng = np.random.default_rng(seed)
    hull = trimesh.convex.convex_hull(rng.normal(scale=0.01, size=(30, 3)))
    mesh = bvh(hull.vertices, hull.faces)
    if convex:
        mesh.buildConvexRepresentation(False)
        mesh = mesh.convex
    tipMg = placement(xyz, quat)
    pad = pad_point(FINGER, with_shape(FINGER, mesh, tipMg), "distal", q)
    u = outward_direction(FINGER, "distal", q)
    pts = np.asarray(hull.vertices) @ tipMg.rotation.T + tipMg.translation
    tie = 1e-6 * max(float(np.linalg.norm(D_TIP)), float(np.abs(hull.vertices).max()))
    heights = pts @ u
    assert float(u @ pad) >= float(np.max(heights)) - tie - 1e-15
    # the farthest vertex, or the mean of the vertices within the tie length of it
    np.testing.assert_allclose(pad, pts[heights >= heights.max() - tie].mean(axis=0), rtol=0, atol=1e-15)


def test_a_tip_link_with_only_visual_geometry_gets_its_pad_from_it(tmp_path):
    """A URDF whose distal link has a <visual> box and no <collision>: the pad is the box's analytic support
    point, whether or not the caller loads visuals, and the proximal link's collision box stays the
    collision geometry."""
    from dexmanip.hand import load_hand

    visual = collision('<box size="0.01 0.02 0.006"/>').replace("collision>", "visual>")
    file = tmp_path / "finger.urdf"
    file.write_text(finger_urdf(visual))
    expected = box_support((0.01, 0.02, 0.006), u_tip_at_neutral())
    for load_visuals in (False, True):
        hand = load_hand(file, fingers=["distal"], load_visuals=load_visuals)
        [finger] = hand.fingers
        assert finger.pad_source == "visual geometry"
        np.testing.assert_allclose(finger.pad_point, expected, rtol=0, atol=1e-12)
        assert hand.collision_model is not None and hand.collision_model.ngeoms == 1  # the proximal box


# ---------------------------------------------------------------------- ties relative to the finger's size
def two_identical_fingers_urdf(geometry: str, rpy_a: str, rpy_b: str) -> str:
    """Fingers a and b, the same but for how the distal joint's 90 deg pitch is written (rpy_a, rpy_b)."""
    parts = ['<link name="palm"/>']
    for name, x, rpy_ in (("a", -0.03, rpy_a), ("b", 0.03, rpy_b)):
        parts += [
            f'<link name="f{name}_proximal"/>',
            f'<link name="f{name}_distal"><collision><origin xyz="-0.01 0 0"/><geometry>{geometry}</geometry>'
            "</collision></link>",
            f'<joint name="f{name}_j1" type="revolute"><parent link="palm"/><child link="f{name}_proximal"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
            f'<joint name="f{name}_j2" type="revolute"><parent link="f{name}_proximal"/><child link="f{name}_distal"/>'
            f'<origin xyz="0 0 0.05" rpy="{rpy_}"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
        ]
    return f'<robot name="twins">{"".join(parts)}</robot>'


@pytest.mark.parametrize(
    ("geometry", "face_centre"),
    [
        ('<box size="0.01 0.01 0.01"/>', [-0.015, 0.0, 0.0]),  # the face x = -5 mm of a box 10 mm out
        ('<cylinder radius="0.005" length="0.02"/>', [-0.015, 0.0, 0.0]),  # the side line's middle (axis z)
    ],
    ids=["box", "cylinder"],
)
def test_a_rounded_urdf_angle_gives_identical_fingers_identical_pads(tmp_path, geometry, face_centre):
    """pi/2 written 1.5708 (3.7e-6 rad off) tilts finger a's tip face by 3.7e-6 rad against its outward
    direction, -x of the tip frame (the base joint is 50 mm straight below the distal frame, pitched by 90
    deg): with a tie of 1e-12 its pad jumped 5 mm to the face's edge, finger b's stayed at the centre."""
    import dexmanip

    path = tmp_path / "twins.urdf"
    path.write_text(two_identical_fingers_urdf(geometry, "0 1.5708 0", f"0 {np.pi / 2!r} 0"))
    hand = dexmanip.load_hand(path)
    a, b = hand.finger("fa_distal"), hand.finger("fb_distal")
    assert a.pad_source == b.pad_source == "geometry"
    np.testing.assert_allclose(a.pad_point, b.pad_point, rtol=0, atol=1e-6)
    np.testing.assert_allclose(b.pad_point, face_centre, rtol=0, atol=1e-12)  # exact angle: the face's centre
    np.testing.assert_allclose(a.pad_point, face_centre, rtol=0, atol=1e-6)
