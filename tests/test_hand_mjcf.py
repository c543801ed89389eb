"""dexmanip.hand.mjcf: MJCF through MuJoCo's compiler, every number checked against MuJoCo itself."""

from __future__ import annotations

from pathlib import Path

import coal
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from dexmanip.errors import ModelLoadError
from dexmanip.hand import ModelPolicy, using_policy
from dexmanip.hand.mjcf import MjcfHand, build_from_mjcf

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
# the Menagerie hands ship in models/hands (unmodified copies with their licences): a fresh clone has them
MENAGERIE = MODELS / "hands"
ALLEGRO = MENAGERIE / "wonik_allegro"
HINGE, SLIDE, BALL, FREE = (int(getattr(mujoco.mjtJoint, f"mjJNT_{k}")) for k in ("HINGE", "SLIDE", "BALL", "FREE"))
SHADOW = MENAGERIE / "shadow_hand"
needs_hands = pytest.mark.skipif(not MENAGERIE.is_dir(), reason="models/hands is not in this checkout")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

TWO_ROOTS = """<mujoco model="two_roots">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <site name="world_site" pos="0.1 0 0.02" quat="0.8 0.2 0.1 -0.3"/>
    <body name="left" pos="0.1 0.2 0.3" quat="0.9 0.1 -0.3 0.2">
      <geom name="left_ball" type="sphere" size="0.01" pos="0.001 0.002 0.003"/>
      <body name="l1" pos="0 0 0.05" euler="0.3 -0.2 0.1">
        <joint name="l_hinge" type="hinge" axis="0.3 0.4 0.5" pos="0.01 0 0.02" ref="0.2" range="-1 1"/>
        <joint name="l_slide" type="slide" axis="1 0 0" ref="0.01" range="-0.02 0.03"/>
        <joint name="l_free_turn" type="hinge" axis="0 0 1" pos="0 0.01 0"/>
        <geom name="l1_capsule" type="capsule" size="0.005 0.02" pos="0 0 0.01" quat="0.7 0.7 0 0"/>
        <site name="l1_site" pos="0.01 0.02 0.03" quat="0.5 0.5 -0.5 0.5"/>
        <body pos="0 0 0.04">
          <joint name="l_ball" type="ball" pos="0 0 0.01"/>
          <geom type="box" size="0.01 0.01 0.02"/>
          <geom type="ellipsoid" size="0.01 0.02 0.03" contype="0" conaffinity="0" rgba="1 0 0 1"/>
          <site pos="0.005 0 0.02"/>
        </body>
      </body>
    </body>
    <body name="right" pos="-0.1 0 0" axisangle="0 1 0 0.5">
      <joint name="r_x" axis="-1 0 0" range="-0.5 0.5"/>
      <geom type="cylinder" size="0.004 0.01"/>
      <body name="r_tip" pos="0 0 0.03">
        <site name="r_tip_site"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


# ---------------------------------------------------------------------------- MuJoCo side
def random_qpos(mj: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    """A configuration within the joint limits (unlimited hinges in [-pi, pi], slides in [-0.1, 0.1] m)."""
    qpos = mj.qpos0.copy()
    for j in range(mj.njnt):
        adr = mj.jnt_qposadr[j]
        jtype = int(mj.jnt_type[j])
        if jtype in (HINGE, SLIDE):
            if mj.jnt_limited[j]:
                qpos[adr] = rng.uniform(*mj.jnt_range[j])
            else:
                qpos[adr] = rng.uniform(-np.pi, np.pi) if jtype == HINGE else rng.uniform(-0.1, 0.1)
        elif jtype == BALL:
            quat = rng.normal(size=4)
            qpos[adr : adr + 4] = quat / np.linalg.norm(quat)
        else:  # free
            quat = rng.normal(size=4)
            qpos[adr : adr + 7] = np.r_[rng.uniform(-0.1, 0.1, 3), quat / np.linalg.norm(quat)]
    return qpos


def pin_q(model: pin.Model, mj: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Pinocchio's q from MuJoCo's qpos, joint by joint name (ball quaternions w,x,y,z -> x,y,z,w)."""
    q = np.zeros(model.nq)
    for jid in range(1, model.njoints):
        adr = mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, model.names[jid])]
        iq, nq = model.idx_qs[jid], model.nqs[jid]
        q[iq : iq + nq] = qpos[adr] if nq == 1 else np.r_[qpos[adr + 1 : adr + 4], qpos[adr]]
    return q


def body_name(mj: mujoco.MjModel, b: int) -> str:
    return mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"


def mujoco_placements(mj: mujoco.MjModel, qpos: np.ndarray) -> tuple[dict, dict, mujoco.MjData]:
    """(body name -> (R, p), site name -> (R, p), data) after mj_kinematics at qpos."""
    data = mujoco.MjData(mj)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(mj, data)
    mujoco.mj_comPos(mj, data)
    bodies = {body_name(mj, b): (data.xmat[b].reshape(3, 3), data.xpos[b]) for b in range(1, mj.nbody)}
    sites = {}
    for s in range(mj.nsite):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)
        if not name:  # the reader's rule: <body>_site<k>, k the site's index among its body's sites
            b = mj.site_bodyid[s]
            name = f"{body_name(mj, b)}_site{np.count_nonzero(mj.site_bodyid[:s] == b)}"
        sites[name] = (data.site_xmat[s].reshape(3, 3), data.site_xpos[s])
    return bodies, sites, data


def free_subtree_bodies(mj: mujoco.MjModel) -> set[str]:
    out = set()
    for b in range(1, mj.nbody):
        k = b
        while k > 0:
            adr, num = mj.body_jntadr[k], mj.body_jntnum[k]
            if any(int(mj.jnt_type[j]) == FREE for j in range(adr, adr + num)):
                out.add(body_name(mj, b))
                break
            k = mj.body_parentid[k]
    return out


# ---------------------------------------------------------------------------- fixtures
def _two_roots(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("two_roots") / "two_roots.xml"
    path.write_text(TWO_ROOTS)
    return path


def _allegro_with_sites(tmp_path_factory) -> Path:
    """The Menagerie Allegro with a site at each fingertip pad's centre (a variant in a temporary folder)."""
    text = (ALLEGRO / "right_hand.xml").read_text()
    text = text.replace('meshdir="assets"', f'meshdir="{(ALLEGRO / "assets").as_posix()}"')
    for finger, z in (("ff", 0.019), ("mf", 0.019), ("rf", 0.019), ("th", 0.035)):
        old = f'<body name="{finger}_tip">'
        assert old in text
        text = text.replace(old, f'{old}<site name="{finger}_pad" pos="0 0.002 {z}"/>')
    path = tmp_path_factory.mktemp("allegro") / "allegro_sites.xml"
    path.write_text(text)
    return path


MODEL_CASES = {
    "three_finger": lambda f: MODELS / "three_finger_hand.xml",
    "allegro": lambda f: ALLEGRO / "right_hand.xml",
    "allegro_scene": lambda f: ALLEGRO / "scene_right.xml",
    "shadow": lambda f: SHADOW / "right_hand.xml",
    "shadow_scene": lambda f: SHADOW / "scene_right.xml",
    "two_roots": _two_roots,
    "allegro_sites": _allegro_with_sites,
}
NEEDS_HANDS = {"allegro", "allegro_scene", "shadow", "shadow_scene", "allegro_sites"}
#: Variants written to a temporary folder whose meshdir points back at ../shared: loaded trusted (an untrusted
#: MJCF may not read meshes outside its folder and that folder's parent: test_a_meshdir_outside_is_refused).
TRUSTED_CASES = {"allegro_sites"}


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    cache: dict[str, tuple[Path, MjcfHand, mujoco.MjModel]] = {}

    def get(name: str) -> tuple[Path, MjcfHand, mujoco.MjModel]:
        if name in NEEDS_HANDS and not MENAGERIE.is_dir():
            pytest.skip("models/hands is not in this checkout")
        if name not in cache:
            path = MODEL_CASES[name](tmp_path_factory)
            if name in TRUSTED_CASES:
                with using_policy(ModelPolicy(trust_model=True)):
                    hand = build_from_mjcf(path, load_visuals=True)
            else:
                hand = build_from_mjcf(path, load_visuals=True)
            cache[name] = (path, hand, mujoco.MjModel.from_xml_path(str(path)))
        return cache[name]

    return get


def write(tmp_path: Path, body: str, name: str = "hand.xml", compiler: str = "") -> Path:
    path = tmp_path / name
    path.write_text(f'<mujoco><compiler angle="radian" autolimits="true" {compiler}/>{body}</mujoco>')
    return path


# ---------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("case", ["three_finger", "allegro", "allegro_scene", "shadow", "shadow_scene", "two_roots"])
def test_frames_equal_mujoco_at_random_postures(loaded, case):
    _path, hand, mj = loaded(case)
    model, data = hand.model, hand.model.createData()
    skipped = free_subtree_bodies(mj)
    rng = np.random.default_rng(20261213)
    n_checked = 0
    for _ in range(20):
        qpos = random_qpos(mj, rng)
        q = pin_q(model, mj, qpos)
        pin.framesForwardKinematics(model, data, q)
        bodies, sites, _ = mujoco_placements(mj, qpos)
        for name, (R, p) in bodies.items():
            if name in skipped:
                assert not model.existFrame(name), name
                continue
            fid = model.getFrameId(name, pin.FrameType.BODY)
            assert fid < model.nframes, name
            np.testing.assert_allclose(data.oMf[fid].translation, p, rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(data.oMf[fid].rotation, R, rtol=0, atol=1e-12, err_msg=name)
            n_checked += 1
        assert set(hand.site_frames) == set(sites)
        for name, (R, p) in sites.items():
            fid = model.getFrameId(name, pin.FrameType.OP_FRAME)
            np.testing.assert_allclose(data.oMf[fid].translation, p, rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(data.oMf[fid].rotation, R, rtol=0, atol=1e-12, err_msg=name)
    kept_bodies = mj.nbody - 1 - len(skipped)
    assert n_checked == 20 * kept_bodies
    assert sum(1 for f in model.frames if f.type == pin.FrameType.BODY) == kept_bodies


@needs_hands
@pytest.mark.parametrize("case", ["allegro_scene", "shadow_scene"])
def test_scene_object_is_skipped_and_hand_kept(loaded, case):
    _path, hand, mj = loaded(case)
    assert "object" in free_subtree_bodies(mj)
    assert not hand.model.existFrame("object")
    nonfree = [j for j in range(mj.njnt) if int(mj.jnt_type[j]) != FREE]
    assert hand.model.nq == hand.model.nv == len(nonfree) == mj.nq - 7
    # the root body's pose (quat="0 1 0 1") is kept: the palm is not at the identity
    palm = "palm" if case == "allegro_scene" else "rh_forearm"
    R = hand.model.frames[hand.model.getFrameId(palm)].placement.rotation
    np.testing.assert_allclose(R, [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-15)


def test_two_roots_both_kept_with_joint_kinds(loaded):
    _path, hand, _mj = loaded("two_roots")
    model = hand.model
    for name in ("left", "l1", "body3", "right", "r_tip"):
        assert model.existFrame(name, pin.FrameType.BODY), name
    kinds = {model.names[j]: model.joints[j].shortname() for j in range(1, model.njoints)}
    assert kinds == {
        "l_hinge": "JointModelRevoluteUnaligned",
        "l_slide": "JointModelPX",
        "l_free_turn": "JointModelRZ",
        "l_ball": "JointModelSpherical",
        "r_x": "JointModelRevoluteUnaligned",
    }
    # the three joints of body l1 are chained: each the parent of the next, l1's frame on the last
    ids = [model.getJointId(n) for n in ("l_hinge", "l_slide", "l_free_turn")]
    assert [model.parents[i] for i in ids[1:]] == ids[:2]
    assert model.frames[model.getFrameId("l1")].parentJoint == ids[2]
    # only the last joint of the chain carries l1's mass
    assert model.inertias[ids[0]].mass == 0.0 and model.inertias[ids[1]].mass == 0.0
    assert model.inertias[ids[2]].mass > 0.0
    # limits: hinge/slide ranges as written, unlimited hinge +-inf, ball quaternion components in [-1, 1]
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for name, expected in (("l_hinge", (-1, 1)), ("l_slide", (-0.02, 0.03)), ("r_x", (-0.5, 0.5))):
        iq = model.idx_qs[model.getJointId(name)]
        assert (lo[iq], hi[iq]) == expected, name
    iq = model.idx_qs[model.getJointId("l_free_turn")]
    assert lo[iq] == -np.inf and hi[iq] == np.inf
    iq = model.idx_qs[model.getJointId("l_ball")]
    np.testing.assert_array_equal(lo[iq : iq + 4], -1.0)
    np.testing.assert_array_equal(hi[iq : iq + 4], 1.0)
    assert hand.site_frames == ("world_site", "l1_site", "body3_site0", "r_tip_site")
    assert model.frames[model.getFrameId("world_site")].parentJoint == 0


def test_joint_ref_is_folded_into_the_placement(loaded):
    """At q = ref (MuJoCo's qpos0) every frame is where the MJCF writes it, as in MuJoCo at qpos0."""
    _path, hand, mj = loaded("two_roots")
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, pin_q(hand.model, mj, mj.qpos0))
    bodies, _, _ = mujoco_placements(mj, mj.qpos0)
    fid = hand.model.getFrameId("l1")
    np.testing.assert_allclose(data.oMf[fid].translation, bodies["l1"][1], atol=1e-15)
    assert hand.model.lowerPositionLimit[hand.model.idx_qs[hand.model.getJointId("l_hinge")]] == -1.0
    # at q = 0 instead, the hinge is turned by -ref = -0.2 rad about its axis
    pin.framesForwardKinematics(hand.model, data, pin.neutral(hand.model))
    qpos = mj.qpos0.copy()
    qpos[mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "l_hinge")]] = 0.0
    qpos[mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "l_slide")]] = 0.0
    qpos[mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "l_free_turn")]] = 0.0
    bodies, _, _ = mujoco_placements(mj, qpos)
    np.testing.assert_allclose(data.oMf[fid].rotation, bodies["l1"][0], atol=1e-15)
    assert not np.allclose(bodies["l1"][0], mujoco_placements(mj, mj.qpos0)[0]["l1"][0], atol=1e-3)


@pytest.mark.parametrize("case", ["allegro_sites", "two_roots", "shadow"])
def test_frame_jacobians_equal_mujoco(loaded, case):
    """LOCAL_WORLD_ALIGNED frame Jacobians [v; w] (6, n_v) against mj_jacBody / mj_jacSite, columns by joint."""
    _path, hand, mj = loaded(case)
    model, data = hand.model, hand.model.createData()
    cols = np.zeros(model.nv, dtype=int)
    for jid in range(1, model.njoints):
        dof = mj.jnt_dofadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, model.names[jid])]
        cols[model.idx_vs[jid] : model.idx_vs[jid] + model.nvs[jid]] = np.arange(dof, dof + model.nvs[jid])
    rng = np.random.default_rng(7)
    jacp, jacr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    for _ in range(10):
        qpos = random_qpos(mj, rng)
        q = pin_q(model, mj, qpos)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        _, _, mjdata = mujoco_placements(mj, qpos)
        targets = [(b, mujoco.mj_jacBody, pin.FrameType.BODY) for b in range(1, mj.nbody)]
        targets += [(s, mujoco.mj_jacSite, pin.FrameType.OP_FRAME) for s in range(mj.nsite)]
        for i, jac, ftype in targets:
            if ftype == pin.FrameType.BODY:
                name = body_name(mj, i)
            else:
                name = hand.site_frames[i]
            jac(mj, mjdata, jacp, jacr, i)
            J = pin.getFrameJacobian(model, data, model.getFrameId(name, ftype), LWA)
            np.testing.assert_allclose(J[:3], jacp[:, cols], rtol=0, atol=1e-10, err_msg=name)
            np.testing.assert_allclose(J[3:], jacr[:, cols], rtol=0, atol=1e-10, err_msg=name)
            others = np.setdiff1d(np.arange(mj.nv), cols)  # the free object's dofs: no effect on the hand
            assert not np.any(jacp[:, others]) and not np.any(jacr[:, others])


@needs_hands
def test_a_meshdir_outside_is_refused_unless_trusted(loaded, tmp_path_factory):
    path, trusted, _mj = loaded("allegro_sites")
    assert str(ALLEGRO / "assets") in path.read_text() and not path.is_relative_to(ALLEGRO.parent.parent)
    with pytest.raises(ModelLoadError, match=r"<compiler meshdir=\.\.\.> .* is outside the model's folder"):
        build_from_mjcf(path)
    assert trusted.model.nq == 16


def test_allegro_sites_give_the_pad_frames(loaded):
    _path, hand, _mj = loaded("allegro_sites")
    assert hand.site_frames == ("ff_pad", "mf_pad", "rf_pad", "th_pad")


# ---------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("case", ["allegro", "shadow_scene", "two_roots"])
def test_collision_geoms_equal_mujoco(loaded, case):
    _path, hand, mj = loaded(case)
    skipped = free_subtree_bodies(mj)

    def kept(g):
        b = mj.geom_bodyid[g]
        return b != 0 and body_name(mj, b) not in skipped

    colliding = [g for g in range(mj.ngeom) if kept(g) and (mj.geom_contype[g] or mj.geom_conaffinity[g])]
    others = [g for g in range(mj.ngeom) if kept(g) and not (mj.geom_contype[g] or mj.geom_conaffinity[g])]
    assert hand.collision_model.ngeoms == len(colliding) > 0
    assert hand.visual_model is not None and hand.visual_model.ngeoms == len(others)
    gdata = pin.GeometryData(hand.collision_model)
    data = hand.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        qpos = random_qpos(mj, rng)
        pin.updateGeometryPlacements(hand.model, data, hand.collision_model, gdata, pin_q(hand.model, mj, qpos))
        _, _, mjdata = mujoco_placements(mj, qpos)
        for k, g in enumerate(colliding):
            obj = hand.collision_model.geometryObjects[k]
            np.testing.assert_allclose(gdata.oMg[k].translation, mjdata.geom_xpos[g], rtol=0, atol=1e-12)
            np.testing.assert_allclose(gdata.oMg[k].rotation, mjdata.geom_xmat[g].reshape(3, 3), rtol=0, atol=1e-12)
            size = mj.geom_size[g]
            shape = obj.geometry
            gtype = mujoco.mjtGeom(int(mj.geom_type[g]))
            if gtype in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE):
                assert shape.radius == size[0]
            if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
                assert isinstance(shape, coal.Capsule) and shape.halfLength == size[1]
            if gtype == mujoco.mjtGeom.mjGEOM_BOX:
                np.testing.assert_array_equal(shape.halfSide, size)
            if gtype == mujoco.mjtGeom.mjGEOM_MESH:
                assert isinstance(shape, coal.ConvexBase)


@needs_hands
def test_allegro_pads_sit_ahead_of_the_tip_bodies(loaded):
    """ff_tip etc. are at the distal joint (no pos); the pad capsule's centre is 19 mm (thumb 35 mm) beyond."""
    _path, hand, mj = loaded("allegro")
    names = [o.name for o in hand.collision_model.geometryObjects]
    for finger, z, half in (("ff", 0.019, 0.01), ("th", 0.035, 0.008)):
        body = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, f"{finger}_tip")
        k = names.index(f"{finger}_tip_geom1")
        obj = hand.collision_model.geometryObjects[k]
        tip_frame = hand.model.frames[hand.model.getFrameId(f"{finger}_tip")]
        distal = hand.model.frames[hand.model.getFrameId(f"{finger}_distal")]
        assert mj.body_pos[body].tolist() == [0.0, 0.0, 0.0]
        assert tip_frame.placement == distal.placement  # the tip frame is the distal joint's frame
        np.testing.assert_allclose(tip_frame.placement.actInv(obj.placement).translation, [0, 0, z], atol=1e-15)
        assert obj.geometry.radius == 0.012 and obj.geometry.halfLength == half


@needs_hands
def test_visual_colours_and_recentred_meshes(loaded):
    """meshColor is the material's rgba; mesh vertices in the body frame span what the STL file spans."""
    trimesh = pytest.importorskip("trimesh")
    _path, hand, _mj = loaded("allegro")
    assert hand.visual_model is not None
    by_name = {o.name: o for o in hand.visual_model.geometryObjects}
    np.testing.assert_allclose(by_name["ff_base_geom0"].meshColor, [0.2, 0.2, 0.2, 1.0])
    np.testing.assert_allclose(by_name["ff_tip_geom0"].meshColor, [0.9, 0.9, 0.9, 1.0])
    obj = by_name["ff_tip_geom0"]  # fingertip_visual: pos="0 0 0.0267" mesh link_3.0_tip
    body_frame = hand.model.frames[hand.model.getFrameId("ff_tip")].placement
    in_body = body_frame.actInv(obj.placement)
    bvh = obj.geometry
    verts = np.array(bvh.vertices())
    verts_body = verts @ in_body.rotation.T + in_body.translation
    stl = trimesh.load(ALLEGRO / "assets" / "link_3.0_tip.stl", force="mesh")
    expected = np.asarray(stl.vertices) + np.array([0.0, 0.0, 0.0267])
    np.testing.assert_allclose(verts_body.min(axis=0), expected.min(axis=0), atol=1e-6)
    np.testing.assert_allclose(verts_body.max(axis=0), expected.max(axis=0), atol=1e-6)
    # MuJoCo recentred the mesh on its inertial frame and moved the geom: not at the MJCF's pos any more
    assert np.linalg.norm(in_body.translation - [0.0, 0.0, 0.0267]) > 1e-3


def test_no_visual_model_unless_asked(tmp_path):
    path = tmp_path / "two.xml"
    path.write_text(TWO_ROOTS)
    assert build_from_mjcf(path).visual_model is None
    hand = build_from_mjcf(path, load_visuals=True)
    assert hand.visual_model is not None
    (ellipsoid,) = hand.visual_model.geometryObjects
    assert ellipsoid.name == "body3_geom1" and isinstance(ellipsoid.geometry, coal.Ellipsoid)
    np.testing.assert_array_equal(ellipsoid.meshColor, [1, 0, 0, 1])
    np.testing.assert_allclose(ellipsoid.geometry.radii, [0.01, 0.02, 0.03])


def test_three_finger_same_structure_as_urdf(loaded):
    from dexmanip import load_hand

    _path, hand, _mj = loaded("three_finger")
    urdf = load_hand("three_finger", load_visuals=False)
    names = [hand.model.names[j] for j in range(1, hand.model.njoints)]
    assert names == urdf.joint_names
    np.testing.assert_array_equal(hand.model.lowerPositionLimit, urdf.lower_limits)
    np.testing.assert_array_equal(hand.model.upperPositionLimit, urdf.upper_limits)
    data = hand.model.createData()
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(urdf.lower_limits, urdf.upper_limits)
        pin.framesForwardKinematics(hand.model, data, q)
        for tip in ("f1_tip", "f2_tip", "f3_tip"):
            p = data.oMf[hand.model.getFrameId(tip)].translation
            np.testing.assert_allclose(p, urdf.frame_position(tip, q), atol=1e-15)


# ---------------------------------------------------------------------------- couplings
EQUALITY = """
<worldbody>
  <body name="a"><joint name="ja" axis="0 1 0" range="-1 1" ref="0.1"/><geom size="0.01"/>
    <body name="b" pos="0 0 0.05"><joint name="jb" axis="0 1 0" range="-1 1" ref="-0.3"/><geom size="0.01"/>
      <body name="c" pos="0 0 0.05"><joint name="jc" type="slide" axis="0 0 1" range="0 0.02"/><geom size="0.01"/>
      </body>
    </body>
  </body>
</worldbody>
<equality>
  <joint name="b_follows_a" joint1="jb" joint2="ja" polycoef="0.05 0.7 0 0 0"/>
  <joint name="c_follows_a" joint1="jc" joint2="ja" polycoef="0.01 -0.004 0 0 0" active="{active}"/>
</equality>
"""


@pytest.mark.parametrize("active", ["true", "false"])
def test_joint_equality_couplings_satisfy_mujocos_constraint(tmp_path, active):
    path = write(tmp_path, EQUALITY.format(active=active))
    hand = build_from_mjcf(path)
    by_follower = {c.follower: c for c in hand.couplings}
    assert set(by_follower) == ({"jb", "jc"} if active == "true" else {"jb"})
    jb = by_follower["jb"]
    assert (jb.leader, jb.multiplier, jb.source) == ("ja", 0.7, "MJCF equality 'b_follows_a'")
    # q_b - ref_b = c0 + c1 (q_a - ref_a)  ->  offset = ref_b + c0 - c1 ref_a
    assert jb.offset == pytest.approx(-0.3 + 0.05 - 0.7 * 0.1, abs=1e-15)
    mj = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(mj)
    for qa in (-0.8, 0.0, 0.35):
        data.qpos[:] = [qa, 0.0, 0.0]
        for c in hand.couplings:
            data.qpos[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, c.follower)] = c.offset + c.multiplier * qa
        mujoco.mj_forward(mj, data)
        rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert rows.sum() == len(hand.couplings)
        np.testing.assert_allclose(data.efc_pos[rows], 0.0, atol=1e-15)
        data.qpos[1] += 1e-3  # off the coupling: MuJoCo sees the violation
        mujoco.mj_forward(mj, data)
        assert np.abs(data.efc_pos[data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]).max() > 9e-4


def test_quadratic_equality_is_refused(tmp_path):
    body = EQUALITY.format(active="true").replace("0.05 0.7 0 0 0", "0.05 0.7 0.2 0 0")
    with pytest.raises(ModelLoadError, match=r"equality 'b_follows_a'.*polycoef 0\.05 0\.7 0\.2 0 0") as exc:
        build_from_mjcf(write(tmp_path, body))
    assert "\n" not in str(exc.value)


def test_locked_joint_equality_is_refused(tmp_path):
    body = EQUALITY.format(active="false").replace(' joint2="ja" polycoef="0.05 0.7 0 0 0"', "")
    with pytest.raises(ModelLoadError, match=r"equality 'b_follows_a' locks joint 'jb'"):
        build_from_mjcf(write(tmp_path, body))


@needs_hands
def test_shadow_tendon_couplings_are_the_minimum_norm_split(loaded):
    _path, hand, mj = loaded("shadow")
    expected = [(f"rh_{f}J1", f"rh_{f}J2", f"MJCF fixed tendon 'rh_{f}J0'") for f in ("FF", "MF", "RF", "LF")]
    assert [(c.follower, c.leader, c.source) for c in hand.couplings] == expected
    assert all(c.multiplier == 1.0 and c.offset == 0.0 for c in hand.couplings)
    assert hand.model.nv - len(hand.couplings) == mj.nu == 20  # one independent coordinate per actuator
    # q_j proportional to coef_j: (q_J2, q_J1) = c L / |c|^2 for MuJoCo's tendon length L
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(5)
    data.qpos[:] = random_qpos(mj, rng)
    for c in hand.couplings:
        lead = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, c.leader)
        follow = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, c.follower)
        data.qpos[mj.jnt_qposadr[follow]] = c.offset + c.multiplier * data.qpos[mj.jnt_qposadr[lead]]
    mujoco.mj_kinematics(mj, data)
    mujoco.mj_tendon(mj, data)
    for t in range(mj.ntendon):
        adr, num = mj.tendon_adr[t], mj.tendon_num[t]
        coef = mj.wrap_prm[adr : adr + num]
        q = data.qpos[mj.jnt_qposadr[mj.wrap_objid[adr : adr + num]]]
        np.testing.assert_allclose(q, coef * data.ten_length[t] / (coef @ coef), atol=1e-15)


TENDON = """
<worldbody>
  <body name="a"><joint name="j1" axis="0 1 0" range="-1 1"/><geom size="0.01"/>
    <body name="b" pos="0 0 0.05"><joint name="j2" axis="0 1 0" range="-1 1"/><geom size="0.01"/>
      <body name="c" pos="0 0 0.05"><joint name="j3" axis="0 1 0" range="-1 1"/><geom size="0.01"/></body>
    </body>
  </body>
</worldbody>
<tendon>
  <fixed name="t"><joint joint="j2" coef="2"/><joint joint="j3" coef="-0.5"/><joint joint="j1" coef="1"/></fixed>
  <fixed name="passive"><joint joint="j3" coef="1"/><joint joint="j1" coef="1"/></fixed>
</tendon>
<actuator>{actuators}</actuator>
"""


def test_tendon_coupling_ratios_and_when_it_applies(tmp_path):
    hand = build_from_mjcf(write(tmp_path, TENDON.format(actuators='<position tendon="t"/>')))
    got = [(c.follower, c.leader, c.multiplier, c.offset, c.source) for c in hand.couplings]
    assert got == [
        ("j3", "j2", -0.25, 0.0, "MJCF fixed tendon 't'"),
        ("j1", "j2", 0.5, 0.0, "MJCF fixed tendon 't'"),
    ]
    # a tendon whose joint has its own actuator couples nothing
    both = '<position tendon="t"/><position joint="j1"/>'
    assert build_from_mjcf(write(tmp_path, TENDON.format(actuators=both), name="b.xml")).couplings == ()
    # an unactuated tendon couples nothing
    assert build_from_mjcf(write(tmp_path, TENDON.format(actuators=""), name="c.xml")).couplings == ()
    # a joint cannot follow two couplings
    two = '<position tendon="t"/><position tendon="passive"/>'
    with pytest.raises(ModelLoadError, match=r"joint 'j1' follows both MJCF fixed tendon 't' and .*'passive'"):
        build_from_mjcf(write(tmp_path, TENDON.format(actuators=two), name="d.xml"))


# ---------------------------------------------------------------------------- hostile input
BODY = (
    '<worldbody><body name="palm" {attrs}><joint name="j" axis="0 0 1" {jattrs}/><geom size="0.01"/></body></worldbody>'
)


def hostile(tmp_path, attrs="", jattrs="", extra="", name="hand.xml") -> Path:
    return write(tmp_path, extra + BODY.format(attrs=attrs, jattrs=jattrs), name=name)


@pytest.mark.parametrize(
    ("attrs", "jattrs", "culprit"),
    [
        ('euler="0 0 pi"', "", r"<body name='palm'>: attribute euler='0 0 pi' is not a list of decimal numbers"),
        ("", 'range="-pi/2 pi/2"', r"<joint name='j'>: attribute range='-pi/2 pi/2'"),
        ('pos="nan 0 0"', "", r"<body name='palm'>: attribute pos='nan 0 0'"),
        ('pos="inf 0 0"', "", r"attribute pos='inf 0 0'"),
        ('pos="0x10 0 0"', "", r"attribute pos='0x10 0 0'"),
        ("", 'pos="0 0 1e999"', r"MuJoCo could not compile the model: .*number is too large in attribute 'pos'"),
    ],
)
def test_non_decimal_numbers_are_refused(tmp_path, attrs, jattrs, culprit):
    with pytest.raises(ModelLoadError, match=culprit) as exc:
        build_from_mjcf(hostile(tmp_path, attrs, jattrs))
    assert "\n" not in str(exc.value)


def test_overflow_in_the_compiler_is_caught_after_compiling(tmp_path):
    """Each number is a plain decimal, but MuJoCo adds the frame's pos to the body's: inf, silently."""
    body = '<worldbody><frame pos="1e308 0 0">' + BODY.format(attrs='pos="1e308 0 0"', jattrs="")[11:-12]
    path = write(tmp_path, body + "</frame></worldbody>")
    assert np.isinf(mujoco.MjModel.from_xml_path(str(path)).body_pos[1, 0])
    with pytest.raises(ModelLoadError, match=r"body 'palm' placement \(pos, quat\) has a non-finite value \(inf 0 0"):
        build_from_mjcf(path)


def test_unnamed_element_is_located_by_its_named_parent(tmp_path):
    body = '<worldbody><body name="palm"><geom size="0.01" pos="0 0 pi"/></body></worldbody>'
    with pytest.raises(ModelLoadError, match=r"<geom> in <body name='palm'>: attribute pos='0 0 pi'"):
        build_from_mjcf(write(tmp_path, body))


def test_bad_number_in_an_included_file_names_the_file(tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "finger.xml").write_text(
        '<mujoco><worldbody><body name="f" euler="0 0 pi"><geom size="0.01"/></body></worldbody></mujoco>'
    )
    main = write(tmp_path, '<include file="parts/finger.xml"/>')
    with pytest.raises(ModelLoadError, match=r"included file finger\.xml: <body name='f'>: attribute euler"):
        build_from_mjcf(main)


@pytest.mark.parametrize(
    ("case", "culprit"),
    [
        ("zero_axis", r"MuJoCo could not compile the model: Error: axis too small in joint; Element name 'j'"),
        ("duplicate", r"MuJoCo could not compile the model: .*repeated name 'palm' in body"),
        ("missing_include", r"MuJoCo could not compile the model: .*'nope\.xml'.*Element 'include'"),
        ("short_pos", r"MuJoCo could not compile the model: .*attribute 'pos' does not have enough data"),
        ("zero_quat", r"MuJoCo could not compile the model: .*zero quaternion"),
    ],
)
def test_mujoco_compile_errors_become_one_line(tmp_path, case, culprit):
    path = {
        "zero_axis": lambda: write(tmp_path, BODY.format(attrs="", jattrs="").replace('axis="0 0 1"', 'axis="0 0 0"')),
        "duplicate": lambda: hostile(tmp_path, extra='<worldbody><body name="palm"/></worldbody>'),
        "missing_include": lambda: hostile(tmp_path, extra='<include file="nope.xml"/>'),
        "short_pos": lambda: hostile(tmp_path, attrs='pos="1 0"'),
        "zero_quat": lambda: hostile(tmp_path, attrs='quat="0 0 0 0"'),
    }[case]()
    with pytest.raises(ModelLoadError, match=culprit) as exc:
        build_from_mjcf(path, label="my_hand")
    assert str(exc.value).startswith("my_hand: ") and "\n" not in str(exc.value)


def test_inverted_range_is_refused_though_mujoco_accepts_it(tmp_path):
    path = hostile(tmp_path, jattrs='range="1 -1"')
    mj = mujoco.MjModel.from_xml_path(str(path))
    assert not mj.jnt_limited[0]  # MuJoCo silently makes the joint unlimited
    with pytest.raises(ModelLoadError, match=r"joint 'j' has range lower 1 > upper -1"):
        build_from_mjcf(path)


def test_free_body_carrying_joints_is_a_floating_hand(tmp_path):
    body = (
        '<worldbody><body name="base"><freejoint name="float"/><geom size="0.01"/>'
        '<body name="f"><joint name="j" axis="0 0 1"/><geom size="0.01"/></body></body></worldbody>'
    )
    with pytest.raises(ModelLoadError, match=r"body 'base' has a free joint 'float' and carries the joint 'j'"):
        build_from_mjcf(write(tmp_path, body))


def test_files_that_are_not_mjcf(tmp_path):
    with pytest.raises(ModelLoadError, match="MJCF file not found"):
        build_from_mjcf(tmp_path / "absent.xml")
    (tmp_path / "robot.urdf").write_text('<robot name="r"><link name="a"/></robot>')
    with pytest.raises(ModelLoadError, match=r"not an MJCF file \(root element <robot>"):
        build_from_mjcf(tmp_path / "robot.urdf")
    (tmp_path / "cut.xml").write_text("<mujoco><worldbody>")
    with pytest.raises(ModelLoadError, match="malformed XML"):
        build_from_mjcf(tmp_path / "cut.xml")
    (tmp_path / "bomb.xml").write_text('<!DOCTYPE m [<!ENTITY a "aaaa">]><mujoco>&a;</mujoco>')
    with pytest.raises(ModelLoadError, match="entity declarations are not allowed"):
        build_from_mjcf(tmp_path / "bomb.xml")


def test_site_and_body_with_one_name_are_refused(tmp_path):
    body = '<worldbody><body name="palm"><site name="palm"/><geom size="0.01"/></body></worldbody>'
    with pytest.raises(ModelLoadError, match=r"site 'palm' has the same name as body 'palm'"):
        build_from_mjcf(write(tmp_path, body))


def test_generated_geom_name_clashing_with_a_named_geom_is_refused(tmp_path):
    body = '<worldbody><body name="palm"><geom size="0.01"/><geom name="palm_geom0" size="0.02"/></body></worldbody>'
    with pytest.raises(ModelLoadError, match=r"two geoms are named 'palm_geom0'"):
        build_from_mjcf(write(tmp_path, body))


def test_plane_on_a_hand_body_is_refused_but_a_floor_is_left_out(tmp_path):
    floor = '<worldbody><geom name="floor" type="plane" size="1 1 0.1"/></worldbody>'
    hand = build_from_mjcf(hostile(tmp_path, extra=floor))
    assert [o.name for o in hand.collision_model.geometryObjects] == ["palm_geom0"]
    body = '<worldbody><body name="palm"><geom name="pad" type="plane" size="1 1 0.1"/></body></worldbody>'
    with pytest.raises(ModelLoadError, match=r"geom 'pad' of body 'palm' is a plane"):
        build_from_mjcf(write(tmp_path, body, name="plane.xml"))


def test_repr_is_a_summary(loaded):
    _path, hand, _mj = loaded("two_roots")
    text = repr(hand)
    assert text.startswith("MjcfHand(n_q=8, n_v=7, joints=[l_hinge, l_slide, l_free_turn, l_ball, r_x]")
    assert "sites=4" in text and "\n" not in text
