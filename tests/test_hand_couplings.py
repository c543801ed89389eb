"""Couplings q = q0 + B z against Pinocchio's own mimic joints, finite differences and closed forms."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import S1_JOINTS

from dexmanip.errors import ConfigurationError, FrameNotFound, ModelLoadError, NotWithinJointLimits
from dexmanip.hand.couplings import CouplingMap, JointCoupling
from dexmanip.hand.mimic import urdf_couplings

ROOT = Path(__file__).resolve().parent.parent
COUPLED = ROOT / "tests" / "data" / "coupled_three_finger.urdf"
XACRO = ROOT / "models" / "three_finger_hand.urdf.xacro"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
OFFSET = math.pi / 3  # q3 = q2 + pi/3 in the coupled three-finger hand


# ---------------------------------------------------------------------- helpers
def mimic_pair(path: Path, root_joint: pin.JointModel | None = None):
    """Plain model (all joints free), Pinocchio's mimic model and our map, from one URDF."""
    xml = path.read_text()
    if root_joint is None:
        plain = pin.buildModelFromXML(xml)
        mimic = pin.buildModelFromXML(xml, mimic=True)
    else:
        plain = pin.buildModelFromXML(xml, root_joint)
        mimic = pin.buildModelFromXML(xml, root_joint, mimic=True)
    cmap = CouplingMap.from_couplings(plain, urdf_couplings(ET.fromstring(xml), path.name))
    return plain, mimic, cmap


def mimic_q(mimic: pin.Model, cmap: CouplingMap, z: np.ndarray) -> np.ndarray:
    """Configuration of Pinocchio's mimic model for independent joint values z (1-DoF joints only)."""
    q = np.zeros(mimic.nq)
    for k, name in enumerate(cmap.independent):
        q[mimic.idx_qs[mimic.getJointId(name)]] = z[k]
    return q


def random_z(plain: pin.Model, cmap: CouplingMap, rng: np.random.Generator) -> np.ndarray:
    """Independent joint values drawn uniformly within their limits."""
    lo, hi = np.asarray(plain.lowerPositionLimit), np.asarray(plain.upperPositionLimit)
    idx = [plain.idx_qs[plain.getJointId(n)] for n in cmap.independent]
    return rng.uniform(lo[idx], hi[idx])


def tip_frames(model: pin.Model) -> list[str]:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.name.endswith("_tip")]


def jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int) -> np.ndarray:
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return np.array(pin.getFrameJacobian(model, data, fid, LWA)).reshape(6, model.nv)


def tip_position(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    return np.array(data.oMf[fid].translation)


#: The in-project hands; tests/test_inspire_hand.py runs the same checks on the Inspire hand.
HANDS = [
    pytest.param(COUPLED, 9, 6, id="coupled_three_finger"),
]


# ---------------------------------------------------------------------- against Pinocchio's mimic model
@pytest.mark.parametrize(("path", "n_joints", "n_independent"), HANDS)
def test_map_has_the_hands_joint_counts(path, n_joints, n_independent):
    plain, mimic, cmap = mimic_pair(path)
    assert plain.nq == plain.nv == n_joints
    assert cmap.n_independent == mimic.nv == n_independent
    assert cmap.B.shape == (n_joints, n_independent)
    assert len(cmap.couplings) == n_joints - n_independent
    # z is ordered as Pinocchio orders the mimic model's free coordinates
    free = [mimic.names[j] for j in range(1, mimic.njoints) if mimic.nqs[j] > 0]
    assert cmap.independent == tuple(free)


@pytest.mark.parametrize(("path", "n_joints", "n_independent"), HANDS)
def test_frame_placements_equal_pinocchio_mimic_model(path, n_joints, n_independent, rng):
    plain, mimic, cmap = mimic_pair(path)
    assert [f.name for f in plain.frames] == [f.name for f in mimic.frames]
    d, dm = plain.createData(), mimic.createData()
    worst = 0.0
    for _ in range(20):
        z = random_z(plain, cmap, rng)
        pin.framesForwardKinematics(plain, d, cmap.q(z))
        pin.framesForwardKinematics(mimic, dm, mimic_q(mimic, cmap, z))
        for i in range(plain.nframes):
            worst = max(worst, float(np.abs(d.oMf[i].homogeneous - dm.oMf[i].homogeneous).max()))
    assert worst <= 1e-12


@pytest.mark.parametrize(("path", "n_joints", "n_independent"), HANDS)
def test_jacobians_in_z_equal_pinocchio_mimic_jacobians(path, n_joints, n_independent, rng):
    plain, mimic, cmap = mimic_pair(path)
    d, dm = plain.createData(), mimic.createData()
    worst = 0.0
    for _ in range(20):
        z = random_z(plain, cmap, rng)
        q, qm = cmap.q(z), mimic_q(mimic, cmap, z)
        pin.computeJointJacobians(plain, d, q)
        pin.computeJointJacobians(mimic, dm, qm)
        pin.updateFramePlacements(plain, d)
        pin.updateFramePlacements(mimic, dm)
        for i in range(plain.nframes):
            J = np.array(pin.getFrameJacobian(plain, d, i, LWA))
            Jm = np.array(pin.getFrameJacobian(mimic, dm, i, LWA))
            worst = max(worst, float(np.abs(cmap.jacobian(J) - Jm).max()))
            worst = max(worst, float(np.abs(J @ cmap.B - Jm).max()))
    assert worst <= 1e-12


@pytest.mark.parametrize(("path", "n_joints", "n_independent"), HANDS)
def test_fingertip_finite_differences_in_z_equal_J_B(path, n_joints, n_independent, rng):
    plain, _, cmap = mimic_pair(path)
    d = plain.createData()
    tips = tip_frames(plain)
    assert tips
    h = 1e-6
    for _ in range(5):
        z = random_z(plain, cmap, rng)
        for tip in tips:
            fid = plain.getFrameId(tip)
            J_z = cmap.jacobian(jacobian(plain, d, cmap.q(z), fid))[:3]
            fd = np.zeros_like(J_z)
            for k in range(cmap.n_independent):
                e = np.zeros(cmap.n_independent)
                e[k] = h
                fd[:, k] = (tip_position(plain, d, cmap.q(z + e), fid) - tip_position(plain, d, cmap.q(z - e), fid)) / (
                    2 * h
                )
            np.testing.assert_allclose(fd, J_z, atol=1e-6, rtol=0)


# ---------------------------------------------------------------------- the shipped coupled hand
def test_coupled_urdf_is_the_builtin_hand_plus_mimic_tags():
    import xacro

    def canonical(el: ET.Element) -> str:
        for e in el.iter():
            e.text = (e.text or "").strip() or None
            e.tail = None
        return ET.tostring(el, encoding="unicode")

    shipped = ET.parse(COUPLED).getroot()
    mimics = {j.attrib["name"]: j.find("mimic") for j in shipped.findall("joint") if j.find("mimic") is not None}
    assert sorted(mimics) == ["f1_joint3", "f2_joint3", "f3_joint3"]
    for name, m in mimics.items():
        assert m is not None
        assert m.attrib == {"joint": name[:-1] + "2", "multiplier": "1.0", "offset": repr(OFFSET)}
        shipped.find(f"joint[@name='{name}']").remove(m)  # type: ignore[union-attr]
    generated = ET.fromstring(xacro.process_file(str(XACRO)).toxml())
    assert canonical(shipped) == canonical(generated)


def test_paper_s1_posture_satisfies_the_coupling():
    plain, _, cmap = mimic_pair(COUPLED)
    q = np.zeros(plain.nq)
    for finger, angles in S1_JOINTS.items():
        for k, a in enumerate(angles, start=1):
            q[plain.idx_qs[plain.getJointId(f"{finger}_joint{k}")]] = a
    assert np.abs(cmap.residual(q)).max() <= 1e-15
    np.testing.assert_allclose(cmap.q(cmap.z(q)), q, atol=1e-15)


# ---------------------------------------------------------------------- the map itself
def test_q_z_round_trip_and_batches(rng):
    plain, _, cmap = mimic_pair(COUPLED)
    zs = rng.normal(size=(4, 5, cmap.n_independent))
    qs = cmap.q(zs)
    assert qs.shape == (4, 5, plain.nq)
    np.testing.assert_allclose(cmap.z(qs), zs, atol=1e-14)
    assert np.abs(cmap.residual(qs)).max() <= 1e-14
    np.testing.assert_allclose(qs[1, 2], cmap.q0 + cmap.B @ zs[1, 2], atol=0)
    Js = rng.normal(size=(3, 6, plain.nv))
    assert cmap.jacobian(Js).shape == (3, 6, cmap.n_independent)
    np.testing.assert_allclose(cmap.jacobian(Js)[2], Js[2] @ cmap.B, atol=0)


def test_q0_and_B_hold_the_couplings():
    plain, _, cmap = mimic_pair(COUPLED)
    for n in (1, 2, 3):
        j3 = plain.getJointId(f"f{n}_joint3")
        k2 = cmap.independent.index(f"f{n}_joint2")
        assert cmap.q0[plain.idx_qs[j3]] == OFFSET
        row = cmap.B[plain.idx_vs[j3]]
        assert row[k2] == 1.0 and np.count_nonzero(row) == 1
    assert not cmap.q0.flags.writeable and not cmap.B.flags.writeable
    assert "f1_joint3 = 1.0472 + 1 f1_joint2" in repr(cmap)


def test_residual_is_the_distance_to_the_coupled_configurations(rng):
    """A follower off its coupling by delta is delta / sqrt(1 + m^2) from the nearest consistent q."""
    plain, _, cmap = mimic_pair(COUPLED)
    q = cmap.q(rng.normal(size=cmap.n_independent))
    iq = plain.idx_qs[plain.getJointId("f2_joint3")]
    delta, m = 0.01, 1.0
    q[iq] += delta
    r = cmap.residual(q)
    assert math.isclose(float(np.linalg.norm(r)), delta / math.sqrt(1 + m * m), rel_tol=1e-12)
    np.testing.assert_allclose(cmap.B.T @ r, 0.0, atol=1e-15)  # orthogonal to range(B)
    np.testing.assert_allclose(cmap.q(cmap.z(q)) + r, q, atol=1e-15)


def test_identity_map():
    plain = pin.buildModelFromXML(COUPLED.read_text())
    cmap = CouplingMap.identity(plain)
    assert cmap.independent == tuple(plain.names[1:])
    np.testing.assert_array_equal(cmap.B, np.eye(plain.nv))
    z = np.linspace(-0.5, 0.5, plain.nv)
    np.testing.assert_array_equal(cmap.q(z), z)
    assert CouplingMap.from_couplings(plain, ()).independent == cmap.independent


@pytest.mark.parametrize(
    ("bad", "exc"),
    [
        (np.zeros(5), ConfigurationError),
        (np.full(6, np.nan), ConfigurationError),
        (np.float64(1.0), ConfigurationError),
    ],
)
def test_q_rejects_bad_z(bad, exc):
    _, _, cmap = mimic_pair(COUPLED)
    with pytest.raises(exc):
        cmap.q(bad)


def test_z_and_jacobian_reject_wrong_widths():
    _, _, cmap = mimic_pair(COUPLED)
    with pytest.raises(ConfigurationError, match="expected"):
        cmap.z(np.zeros(8))
    with pytest.raises(ConfigurationError, match="expected"):
        cmap.jacobian(np.zeros((6, 6)))


# ---------------------------------------------------------------------- URDF mimic errors and chains
JOINT = (
    '<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>'
    '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" effort="1" velocity="1"/>{extra}</joint>'
)


def chain_urdf(extras: dict[str, str], types: dict[str, str] | None = None) -> str:
    """Links l0..l3, revolute joints j1..j3 in a chain; extras[j] is inserted in joint j."""
    types = types or {}
    links = "".join(f'<link name="l{i}"/>' for i in range(4))
    joints = "".join(
        JOINT.format(
            name=f"j{i}",
            type=types.get(f"j{i}", "revolute"),
            parent=f"l{i - 1}",
            child=f"l{i}",
            extra=extras.get(f"j{i}", ""),
        )
        for i in (1, 2, 3)
    )
    return f'<robot name="chain">{links}{joints}</robot>'


@pytest.mark.parametrize(
    ("extras", "types", "culprit", "words"),
    [
        ({"j2": '<mimic joint="nope"/>'}, None, "j2", "does not define"),
        ({"j2": "<mimic/>"}, None, "j2", "no joint="),
        ({"j2": '<mimic joint="j2"/>'}, None, "j2", "itself"),
        ({"j2": '<mimic joint="j1" multiplier="nan"/>'}, None, "j2", "not finite"),
        ({"j2": '<mimic joint="j1" multiplier="inf"/>'}, None, "j2", "not finite"),
        ({"j2": '<mimic joint="j1" offset="-inf"/>'}, None, "j2", "not finite"),
        ({"j2": '<mimic joint="j1" multiplier="two"/>'}, None, "j2", "not a number"),
        ({"j2": '<mimic joint="j1"/><mimic joint="j3"/>'}, None, "j2", "2 <mimic> tags"),
        ({"j2": '<mimic joint="j1"/>'}, {"j2": "fixed"}, "j2", "type 'fixed'"),
        ({"j2": '<mimic joint="j1"/>'}, {"j1": "fixed"}, "j1", "type 'fixed'"),
        ({"j1": '<mimic joint="j2"/>', "j2": '<mimic joint="j1"/>'}, None, "j1", "cycle j1 -> j2 -> j1"),
        (
            {"j1": '<mimic joint="j3"/>', "j2": '<mimic joint="j1"/>', "j3": '<mimic joint="j2"/>'},
            None,
            "j1",
            "cycle",
        ),
    ],
)
def test_bad_mimic_tags_raise_naming_the_joint(extras, types, culprit, words):
    root = ET.fromstring(chain_urdf(extras, types))
    with pytest.raises(ModelLoadError) as info:
        urdf_couplings(root, "chain.urdf")
    msg = str(info.value)
    assert msg.startswith("chain.urdf: ")
    assert repr(culprit) in msg and words in msg


def test_mimic_defaults_follow_the_urdf_specification():
    (c,) = urdf_couplings(ET.fromstring(chain_urdf({"j3": '<mimic joint="j1"/>'})), "x")
    assert (c.follower, c.leader, c.multiplier, c.offset) == ("j3", "j1", 1.0, 0.0)


def test_mimic_chain_is_resolved_like_the_direct_coupling(tmp_path, rng):
    chained = chain_urdf(
        {
            "j2": '<mimic joint="j1" multiplier="2" offset="0.1"/>',
            "j3": '<mimic joint="j2" multiplier="3" offset="0.2"/>',
        }
    )
    cs = {c.follower: c for c in urdf_couplings(ET.fromstring(chained), "chain")}
    # q3 = 0.2 + 3 q2 = 0.2 + 3 (0.1 + 2 q1) = 0.5 + 6 q1
    assert cs["j3"].leader == "j1"
    assert math.isclose(cs["j3"].multiplier, 6.0) and math.isclose(cs["j3"].offset, 0.5)
    assert "via j2" in cs["j3"].source
    # Pinocchio refuses mimic chains; compare with its model of the resolved coupling
    direct = tmp_path / "direct.urdf"
    direct.write_text(
        chain_urdf(
            {
                "j2": '<mimic joint="j1" multiplier="2" offset="0.1"/>',
                "j3": '<mimic joint="j1" multiplier="6" offset="0.5"/>',
            }
        )
    )
    plain, mimic, _ = mimic_pair(direct)
    cmap = CouplingMap.from_couplings(plain, tuple(cs.values()))
    d, dm = plain.createData(), mimic.createData()
    for z in rng.uniform(-1, 1, size=(10, 1)):
        pin.framesForwardKinematics(plain, d, cmap.q(z))
        pin.framesForwardKinematics(mimic, dm, z)
        for i in range(plain.nframes):
            np.testing.assert_allclose(d.oMf[i].homogeneous, dm.oMf[i].homogeneous, atol=1e-12)


# ---------------------------------------------------------------------- from_couplings errors
def test_from_couplings_rejects_bad_couplings():
    plain = pin.buildModelFromXML(COUPLED.read_text())
    with pytest.raises(FrameNotFound, match="'nope'"):
        CouplingMap.from_couplings(plain, [JointCoupling("nope", "f1_joint1", 1.0)])
    with pytest.raises(FrameNotFound, match="'nope'"):
        CouplingMap.from_couplings(plain, [JointCoupling("f1_joint3", "nope", 1.0)])
    with pytest.raises(ConfigurationError, match="follows two joints"):
        CouplingMap.from_couplings(
            plain, [JointCoupling("f1_joint3", "f1_joint2", 1.0), JointCoupling("f1_joint3", "f1_joint1", 1.0)]
        )
    with pytest.raises(ConfigurationError, match="cycle"):
        CouplingMap.from_couplings(
            plain, [JointCoupling("f1_joint3", "f1_joint2", 1.0), JointCoupling("f1_joint2", "f1_joint3", 1.0)]
        )
    with pytest.raises(ConfigurationError, match="itself"):
        CouplingMap.from_couplings(plain, [JointCoupling("f1_joint3", "f1_joint3", 1.0)])
    with pytest.raises(ConfigurationError, match="not finite"):
        CouplingMap.from_couplings(plain, [JointCoupling("f1_joint3", "f1_joint2", float("nan"))])


def test_coupling_a_joint_whose_q_and_v_differ_is_an_error():
    xml = chain_urdf({"j3": '<mimic joint="j2"/>'}, {"j2": "continuous"}).replace(
        '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic', '<limit effort="1" velocity="1"/><mimic'
    )
    plain = pin.buildModelFromXML(xml)
    assert plain.nq == plain.nv + 1  # the continuous joint has q = (cos, sin)
    with pytest.raises(ConfigurationError, match=r"'j2'.*n_q = 2, n_v = 1"):
        CouplingMap.from_couplings(plain, urdf_couplings(ET.fromstring(xml), "c"))


def test_a_pinocchio_mimic_model_cannot_be_coupled_again():
    _, mimic, cmap = mimic_pair(COUPLED)
    with pytest.raises(ConfigurationError, match="mimic"):
        CouplingMap.from_couplings(mimic, cmap.couplings)
    # its identity map is simply its own free coordinates
    assert CouplingMap.identity(mimic).independent == cmap.independent


def test_free_flyer_root_uses_the_lie_group_map(rng):
    plain, mimic, cmap = mimic_pair(COUPLED, pin.JointModelFreeFlyer())
    assert (plain.nq, plain.nv, cmap.n_independent) == (16, 15, 12)
    assert not cmap.is_vector_space
    assert cmap.independent[:6] == tuple(f"root_joint:{k}" for k in range(6))
    d, dm = plain.createData(), mimic.createData()
    for _ in range(5):
        z = np.r_[rng.normal(scale=0.5, size=6), rng.uniform(-1, 1, size=6)]  # base twist, joints
        q = cmap.q(z)
        np.testing.assert_allclose(cmap.z(q), z, atol=1e-12)
        assert np.abs(cmap.residual(q)).max() <= 1e-12
        qm = pin.integrate(mimic, pin.neutral(mimic), z)
        pin.framesForwardKinematics(plain, d, q)
        pin.framesForwardKinematics(mimic, dm, qm)
        for i in range(plain.nframes):
            np.testing.assert_allclose(d.oMf[i].homogeneous, dm.oMf[i].homogeneous, atol=1e-12)
    with pytest.raises(ConfigurationError, match="root_joint"):
        CouplingMap.from_couplings(plain, [JointCoupling("f1_joint1", "root_joint", 1.0)])


# ---------------------------------------------------------------------- locked joints
def test_locking_a_leader_fixes_its_followers(rng):
    plain, mimic, cmap = mimic_pair(COUPLED)
    locked = cmap.locked({"f1_joint2": 0.3})
    assert locked.n_independent == 5 and "f1_joint2" not in locked.independent
    assert locked.locks == (("f1_joint2", 0.3),)
    i2, i3 = (plain.idx_qs[plain.getJointId(n)] for n in ("f1_joint2", "f1_joint3"))
    d, dm = plain.createData(), mimic.createData()
    for _ in range(5):
        z = rng.uniform(-1, 1, size=5)
        q = locked.q(z)
        assert q[i2] == 0.3 and math.isclose(q[i3], 0.3 + OFFSET, rel_tol=0, abs_tol=1e-15)
        assert np.abs(cmap.residual(q)).max() <= 1e-15  # still satisfies the couplings
        # Pinocchio's mimic model with f1_joint2 at 0.3 and the other coordinates at z
        z_full = np.insert(z, cmap.independent.index("f1_joint2"), 0.3)
        pin.framesForwardKinematics(plain, d, q)
        pin.framesForwardKinematics(mimic, dm, mimic_q(mimic, cmap, z_full))
        for i in range(plain.nframes):
            np.testing.assert_allclose(d.oMf[i].homogeneous, dm.oMf[i].homogeneous, atol=1e-12)


def test_locking_a_leader_past_its_followers_limit_names_the_follower():
    """f1_joint3 = f1_joint2 + pi/3: locking f1_joint2 at 1.5 rad (within +-pi/2) puts f1_joint3 at
    1.5 + pi/3 = 2.547 rad, past its 3 pi/4 limit; the error carries the joint, its value and limits."""
    _, _, cmap = mimic_pair(COUPLED)
    with pytest.raises(NotWithinJointLimits) as info:
        cmap.locked({"f1_joint2": 1.5})
    err = info.value
    assert err.joints == ("f1_joint3",) and err.context == "locking f1_joint2 puts joints outside their limits"
    np.testing.assert_allclose(err.values, [1.5 + OFFSET], rtol=1e-15)
    np.testing.assert_allclose([err.lower[0], err.upper[0]], [-3 * math.pi / 4, 3 * math.pi / 4], rtol=1e-15)


def test_locking_a_follower_fixes_its_leader():
    plain, _, cmap = mimic_pair(COUPLED)
    locked = cmap.locked({"f2_joint3": 1.2})
    q = locked.q(np.zeros(locked.n_independent))
    i2, i3 = (plain.idx_qs[plain.getJointId(n)] for n in ("f2_joint2", "f2_joint3"))
    assert q[i3] == 1.2 and math.isclose(q[i2], 1.2 - OFFSET, abs_tol=1e-15)
    assert "f2_joint2" not in locked.independent
    # locking it again at the same value is harmless, at another value is not
    assert locked.locked({"f2_joint2": q[i2]}).n_independent == locked.n_independent
    with pytest.raises(ConfigurationError, match="already fixes it"):
        locked.locked({"f2_joint2": 0.0})


def test_locks_outside_the_limits_are_errors():
    _, _, cmap = mimic_pair(COUPLED)
    with pytest.raises(ConfigurationError, match="f1_joint2 = 2"):
        cmap.locked({"f1_joint2": 2.0})  # limit pi/2
    with pytest.raises(ConfigurationError, match=r"f1_joint2 = -3\.3"):
        cmap.locked({"f1_joint3": -2.3})  # within its own limits, but its leader would be -2.3 - pi/3
    with pytest.raises(ConfigurationError, match="non-finite"):
        cmap.locked({"f1_joint1": float("nan")})
    with pytest.raises(ConfigurationError, match="one value"):
        cmap.locked({"f1_joint1": [0.1, 0.2]})
    with pytest.raises(FrameNotFound, match="'f9_joint1'"):
        cmap.locked({"f9_joint1": 0.0})


def test_locking_after_synergies_is_refused(rng):
    _, _, cmap = mimic_pair(COUPLED)
    syn = cmap.with_synergies(rng.normal(size=(6, 2)), ["open", "spread"])
    with pytest.raises(ConfigurationError, match="before adding synergies"):
        syn.locked({"f1_joint1": 0.0})


# ---------------------------------------------------------------------- synergies
def directional_velocity_metric(J: np.ndarray, p: np.ndarray) -> float:
    """M(p) = 1 / (p^T (J J^T)^{-1} p): squared tip speed along p per squared coordinate-rate norm."""
    return float(1.0 / (p @ np.linalg.solve(J @ J.T, p)))


def synergy_fd_jacobian(model, syn, s, fid, h=1e-6):
    """Central differences in the synergy coordinates of the position of frame fid, shape (3, k)."""
    d = model.createData()
    cols = []
    for e in np.eye(syn.n_independent):
        plus, minus = tip_position(model, d, syn.q(s + h * e), fid), tip_position(model, d, syn.q(s - h * e), fid)
        cols.append((plus - minus) / (2 * h))
    return np.column_stack(cols)


def test_synergy_jacobian_is_J_B_S_and_matches_finite_differences(rng):
    plain, _, cmap = mimic_pair(COUPLED)
    S = rng.normal(size=(cmap.n_independent, 3))
    syn = cmap.with_synergies(S, ["s1", "s2", "s3"])
    assert syn.independent == ("s1", "s2", "s3")
    np.testing.assert_allclose(syn.B, cmap.B @ S, atol=0)
    np.testing.assert_array_equal(syn.synergies, S)
    d = plain.createData()
    for _ in range(3):
        s = rng.uniform(-0.5, 0.5, size=3)
        q = syn.q(s)
        np.testing.assert_allclose(q, cmap.q(S @ s), atol=1e-15)
        assert np.abs(cmap.residual(q)).max() <= 1e-15  # synergy postures keep the mimic couplings
        for tip in ("f1_tip", "f2_tip", "f3_tip"):
            fid = plain.getFrameId(tip)
            J = jacobian(plain, d, q, fid)
            J_s = syn.jacobian(J)
            np.testing.assert_allclose(J_s, J @ cmap.B @ S, atol=1e-15)
            np.testing.assert_allclose(synergy_fd_jacobian(plain, syn, s, fid), J_s[:3], atol=1e-8)


def test_synergy_metric_matches_finite_difference_derivation(rng):
    """M(p) = 1 / (p^T (J_s J_s^T)^{-1} p) of one fingertip over 3 synergies of all 9 joints."""
    plain = pin.buildModelFromXML(COUPLED.read_text())
    syn = CouplingMap.identity(plain).with_synergies(rng.normal(size=(plain.nv, 3)), ["s1", "s2", "s3"])
    d = plain.createData()
    fid = plain.getFrameId("f1_tip")
    for _ in range(3):
        s = rng.uniform(-0.5, 0.5, size=3)
        J_s = syn.jacobian(jacobian(plain, d, syn.q(s), fid))[:3]
        fd = synergy_fd_jacobian(plain, syn, s, fid)
        for p in rng.normal(size=(5, 3)):
            p = p / np.linalg.norm(p)
            M, M_fd = directional_velocity_metric(J_s, p), directional_velocity_metric(fd, p)
            assert math.isclose(M, M_fd, rel_tol=1e-6)


def test_synergies_compose():
    _, _, cmap = mimic_pair(COUPLED)
    S1 = np.eye(6)[:, :4] + 0.1
    S2 = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, -0.5]])
    twice = cmap.with_synergies(S1, list("abcd")).with_synergies(S2, ["x", "y"])
    np.testing.assert_allclose(twice.B, cmap.B @ S1 @ S2, atol=1e-15)
    np.testing.assert_allclose(twice.synergies, S1 @ S2, atol=1e-15)
    assert "synergies=2" in repr(twice)


@pytest.mark.parametrize(
    ("S", "names", "words"),
    [
        (np.ones((5, 2)), ["a", "b"], "shape"),
        (np.ones(6), ["a"], "shape"),
        (np.ones((6, 7)), list("abcdefg"), "shape"),
        (np.ones((6, 0)), [], "shape"),
        (np.full((6, 2), np.nan), ["a", "b"], "non-finite"),
        (np.c_[np.arange(6.0), 2 * np.arange(6.0)], ["a", "b"], "rank 1"),
        (np.eye(6)[:, :2], ["a"], "names"),
        (np.eye(6)[:, :2], ["a", "a"], "distinct"),
        (np.eye(6)[:, :2], ["a", ""], "distinct"),
    ],
)
def test_bad_synergies_raise(S, names, words):
    _, _, cmap = mimic_pair(COUPLED)
    with pytest.raises(ConfigurationError, match=words):
        cmap.with_synergies(S, names)


def test_hold_keeps_the_given_joints_and_moves_their_partners(rng):
    """q3 = q2 + pi/3 in each finger of the coupled hand: holding q2 sets q3 (and holding q3 sets q2); the
    joints not held take the least-squares nearest coupled values; held values that disagree are refused."""
    from dexmanip import load_hand

    hand = load_hand(COUPLED)
    cm = hand.coupling_map
    q = rng.uniform(hand.lower_limits, hand.upper_limits) * 0.3
    i2, i3 = hand.joint_q_index("f1_joint2"), hand.joint_q_index("f1_joint3")
    q[i2] = 0.4
    held = cm.hold(q, [i2])
    assert held[i2] == pytest.approx(0.4, abs=1e-12) and held[i3] == pytest.approx(0.4 + OFFSET, abs=1e-12)
    assert np.abs(cm.residual(held)).max() < 1e-12
    np.testing.assert_allclose(np.delete(held, [i2, i3]), np.delete(cm.q(cm.z(q)), [i2, i3]), atol=1e-12)
    q[i3] = 1.9
    follower = cm.hold(q, [i3])  # a follower held moves its leader
    assert follower[i3] == pytest.approx(1.9, abs=1e-12) and follower[i2] == pytest.approx(1.9 - OFFSET, abs=1e-12)
    q[i2], q[i3] = 0.4, 0.4 + OFFSET + 0.05
    with pytest.raises(ConfigurationError, match=r"couplings by 0.025 rad between themselves"):  # 0.05 split in two
        cm.hold(q, [i2, i3])
