"""Loop closures (MJCF connect, weld, tendon equalities) and effective coordinate ranges.

References are independent of dexmanip: MuJoCo's own constraint rows and residuals (``efc_J``,
``efc_pos`` after ``mj_forward``), its tendon lengths, and limits computed by hand from the numbers of a
model written in the test.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from dexmanip.cli import cli
from dexmanip.hand import load_hand

ROOT = Path(__file__).resolve().parent.parent
GRIPPER = ROOT / "tests" / "data" / "linkage_gripper.xml"
EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY
JOINT_LIMIT = mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT


def info_json(path: Path) -> dict:
    result = CliRunner().invoke(cli, ["info", str(path), "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


def info_error(path: Path) -> str:
    result = CliRunner().invoke(cli, ["info", str(path)])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1, result.output
    return lines[0]


def variant(tmp_path: Path, name: str, *cuts: str, text: str | None = None) -> Path:
    """The gripper with the given lines' text removed (each must occur), written to tmp_path/name."""
    body = GRIPPER.read_text() if text is None else text
    for cut in cuts:
        assert cut in body, cut
        body = body.replace(cut, "")
    path = tmp_path / name
    path.write_text(body)
    return path


def mujoco_equality_rows(mj: mujoco.MjModel, qpos: np.ndarray, margin_joints: tuple[str, ...] = ()):
    """MuJoCo's equality (and, for ``margin_joints``, joint-limit) rows and residuals at qpos."""
    mj = mujoco.MjModel.from_xml_path(str(GRIPPER)) if mj is None else mj
    for name in margin_joints:
        mj.jnt_margin[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)] = 1e-3
    data = mujoco.MjData(mj)
    data.qpos[:] = qpos
    mujoco.mj_forward(mj, data)
    J = data.efc_J.reshape(data.nefc, mj.nv)
    eq = data.efc_type == EQUALITY
    limit = data.efc_type == JOINT_LIMIT
    return J[eq], data.efc_pos[eq], J[limit]


def null_dim(A: np.ndarray) -> int:
    sv = np.linalg.svd(A, compute_uv=False)
    return A.shape[1] - int(np.sum(sv > 1e-9 * sv[0]))


# ---------------------------------------------------------------------- the linkage gripper (2F-85 structure)
def test_gripper_has_one_independent_coordinate_through_the_cli_and_the_api():
    info = info_json(GRIPPER)
    assert info["n_q"] == 8
    assert info["n_independent"] == 1
    assert info["independent"] == ["right_driver_joint"]
    hand = load_hand(GRIPPER, cache=False)
    assert hand.n_independent == 1
    # MuJoCo's own count: its equality rows at qpos0, plus the limit rows of the two couplers resting on their
    # upper stops (the springs push them there), leave a 1-dimensional null space
    mj = mujoco.MjModel.from_xml_path(str(GRIPPER))
    eq_rows, eq_pos, limit_rows = mujoco_equality_rows(mj, mj.qpos0, ("right_coupler_joint", "left_coupler_joint"))
    assert eq_rows.shape[0] == 7 and limit_rows.shape[0] == 2  # two connects and a joint equality; the couplers
    np.testing.assert_allclose(eq_pos, 0.0, atol=1e-15)
    couplers = [
        mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ("right_coupler_joint", "left_coupler_joint")
    ]
    coupler_rows = limit_rows[np.abs(limit_rows[:, couplers]).sum(axis=1) > 0]
    assert null_dim(np.vstack([eq_rows, coupler_rows])) == 1
    # without the stops, MuJoCo's closure leaves 3: one driven, one passive (adaptive) motion per side
    assert null_dim(eq_rows) == 3


def test_gripper_couplings_stated_twice_are_merged_and_the_tendon_is_not_needed(tmp_path):
    # the tendon restates the joint equality: merged (before: "coupling cycle"), and named in its source
    hand = load_hand(GRIPPER, cache=False)
    (coupling,) = hand.coupling_map.couplings
    assert (coupling.follower, coupling.leader, coupling.multiplier, coupling.offset) == (
        "right_driver_joint",
        "left_driver_joint",
        1.0,
        0.0,
    )
    assert "also fixed tendon 'split'" in coupling.source
    no_tendon = re.sub(r"<tendon>.*?</tendon>|<actuator>.*?</actuator>", "", GRIPPER.read_text(), flags=re.S)
    path = variant(tmp_path, "no_tendon.xml", text=no_tendon)
    # no actuator: nothing is known to be passive, so the two adaptive motions stay free (3, never 7)
    assert info_json(path)["n_independent"] == 3
    # the closures alone (no joint equality, no tendon): 2 DoF per side
    alone = variant(
        tmp_path,
        "alone.xml",
        '<joint joint1="right_driver_joint" joint2="left_driver_joint" polycoef="0 1 0 0 0"/>',
        text=no_tendon,
    )
    assert info_json(alone)["n_independent"] == 4
    # without the connects: 8 joints, one coupling (tendon and equality merged)
    open_chain = GRIPPER.read_text()
    open_chain = re.sub(r"<connect [^>]*/>", "", open_chain)
    assert info_json(variant(tmp_path, "open.xml", text=open_chain))["n_independent"] == 7


def closure_error(mj: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Largest residual of MuJoCo's equality constraints at qpos [m for the connects]."""
    _, pos, _ = mujoco_equality_rows(mj, qpos)
    return float(np.abs(pos).max())


@pytest.mark.parametrize("path", [GRIPPER, "no_stops"])
def test_map_is_tangent_to_mujocos_closure(path, tmp_path):
    if path == "no_stops":
        text = re.sub(r"<tendon>.*?</tendon>|<actuator>.*?</actuator>", "", GRIPPER.read_text(), flags=re.S)
        path = variant(tmp_path, "free.xml", text=text)
    hand = load_hand(path, cache=False)
    cmap = hand.coupling_map
    mj = mujoco.MjModel.from_xml_path(str(path))
    eq_rows, _, _ = mujoco_equality_rows(mj, mj.qpos0)
    # q = qpos for hinges, same joint order: MuJoCo's constraint rows annihilate B
    np.testing.assert_allclose(eq_rows @ cmap.B, 0.0, atol=1e-12)
    z_ref = cmap.z(mj.qpos0)
    np.testing.assert_allclose(cmap.q(z_ref), mj.qpos0, atol=1e-14)
    for k in range(cmap.n_independent):
        errors = []
        for eps in (1e-2, 1e-3):
            dz = np.zeros(cmap.n_independent)
            dz[k] = eps
            errors.append(closure_error(mj, cmap.q(z_ref + dz)))
        # second order: ten times smaller a step, a hundred times smaller an error
        assert errors[0] < 1e-4 * 0.1 and 60 < errors[0] / max(errors[1], 1e-300) < 140
    # a joint motion outside B opens the loop at first order
    off = mj.qpos0.copy()
    off[2] += 1e-3  # right_spring_link_joint alone
    assert closure_error(mj, off) > 1e-5


def test_spring_stops_hold_only_what_the_springs_push_into_a_stop(tmp_path):
    cmap = load_hand(GRIPPER, cache=False).coupling_map
    held = sorted(s for s in cmap.constraints if s.startswith("spring stop"))
    assert [h.split(" held")[0] for h in held] == [
        "spring stop: left_coupler_joint",
        "spring stop: right_coupler_joint",
    ]
    # q_spring beyond the upper limit pushes the spring links up (tau = -k (q - 2.6) > 0), which drives the
    # couplers into their upper stops (0); a spring pulling the other way (q_spring = -2.6) holds nothing
    mj = mujoco.MjModel.from_xml_path(str(GRIPPER))
    eq_rows, _, _ = mujoco_equality_rows(mj, mj.qpos0)
    N = np.linalg.svd(eq_rows)[2][-3:].T  # MuJoCo's closure motions
    spring, coupler = 2, 1  # right side
    still = N @ np.linalg.svd(N[[0, 4, 5]])[2][-1]  # drivers and the left coupler still: the right passive motion
    assert abs(still[spring]) > 0.1 * np.abs(still).max()
    if still[spring] < 0:
        still = -still
    assert still[coupler] > 0  # spring link up => coupler up, into its upper stop
    pulled = variant(tmp_path, "pulled.xml", text=GRIPPER.read_text().replace('springref="2.6"', 'springref="-2.6"'))
    hand = load_hand(pulled, cache=False)
    assert hand.n_independent == 3
    assert not [s for s in hand.coupling_map.constraints if s.startswith("spring stop")]
    no_spring = variant(tmp_path, "no_spring.xml", text=GRIPPER.read_text().replace(' stiffness="0.05"', ""))
    assert load_hand(no_spring, cache=False).n_independent == 3


# ---------------------------------------------------------------------- other closures and equalities
WELD = """<mujoco>
  <default><joint range="-1 1"/><default class="r"><geom type="capsule" size="0.005"/></default></default>
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.02 0.02 0.01"/>
      <body name="a1" pos="0.02 0 0"><joint name="a1" axis="0 1 0"/><geom class="r" fromto="0 0 0 0 0 0.05"/>
        <body name="a2" pos="0 0 0.05"><joint name="a2" axis="1 0 0"/><geom class="r" fromto="0 0 0 -0.02 0 0.03"/>
          <body name="a3" pos="-0.02 0 0.03"><joint name="a3" axis="0 0 1"/><geom size="0.005"/></body>
        </body>
      </body>
      <body name="b1" pos="-0.02 0 0"><joint name="b1" axis="0 1 0"/><geom class="r" fromto="0 0 0 0 0 0.05"/>
        <body name="b2" pos="0 0 0.05"><joint name="b2" axis="1 0 0.3"/><geom class="r" fromto="0 0 0 0.02 0 0.03"/>
          <body name="b3" pos="0.02 0.01 0.03"><joint name="b3" axis="0.2 0 1"/><geom size="0.004"/>
            <body name="b4" pos="0 0 0.01"><joint name="b4" axis="0 1 0"/><geom size="0.005"/></body>
          </body>
        </body>
      </body>
      <body name="c1" pos="0 0.03 0"><joint name="c1" axis="1 0 0"/><geom class="r" fromto="0 0 0 0 0 0.04"/>
        <body name="c2" pos="0 0 0.04"><joint name="c2" axis="1 0 0"/><geom class="r" fromto="0 0 0 0 0 0.04"/>
          <body name="c_tip" pos="0 0 0.04"><geom size="0.005"/></body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="tc1"><joint joint="c1" coef="1"/></fixed>
    <fixed name="tc2"><joint joint="c2" coef="2"/></fixed>
  </tendon>
  <equality>
    <weld name="meet" body1="a3" body2="b4"/>
    <tendon name="ctie" tendon1="tc1" tendon2="tc2" polycoef="0.01 -0.5 0 0 0"/>
  </equality>
</mujoco>
"""


def test_weld_and_tendon_equalities_enter_the_map(tmp_path):
    path = tmp_path / "weld.xml"
    path.write_text(WELD)
    hand = load_hand(path, cache=False)
    cmap = hand.coupling_map
    mj = mujoco.MjModel.from_xml_path(str(path))
    eq_rows, pos, _ = mujoco_equality_rows(mj, mj.qpos0)
    assert eq_rows.shape[0] == 7  # weld 6 + tendon 1
    np.testing.assert_allclose(pos[:6], 0.0, atol=1e-14)  # the weld holds at qpos0, the tendon equality not:
    assert pos[6] == pytest.approx(-0.01, abs=1e-15)  # L1 - L1_0 - (c0 + c1 (L2 - L2_0)) = -c0 there
    # 9 joints, the weld removes 6 (a 7-joint loop: 1 DoF), the tendon equality 1 more
    assert hand.n_independent == 9 - 7 == null_dim(eq_rows)
    np.testing.assert_allclose(eq_rows @ cmap.B, 0.0, atol=1e-12)
    assert set(cmap.constraints) == {"MJCF equality 'meet' (weld)", "MJCF equality 'ctie' (tendon)"}
    # the tendon equality is linear: exact at any z (MuJoCo's tendon lengths)
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(3)
    length0 = np.array(mj.tendon_length0)
    for _ in range(3):
        data.qpos[:] = cmap.q(rng.uniform(-0.5, 0.5, cmap.n_independent))
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_tendon(mj, data)
        L = np.array(data.ten_length)
        assert L[0] - length0[0] == pytest.approx(0.01 - 0.5 * (L[1] - length0[1]), abs=1e-14)
    # the weld (position and orientation) closes to second order along B
    z_ref = cmap.z(mj.qpos0)
    errors = [closure_error(mj, cmap.q(z_ref + eps)) for eps in (1e-2, 1e-3)]
    assert 60 < errors[0] / errors[1] < 140


def test_unrepresentable_equalities_are_one_line_naming_them(tmp_path):
    # a connect whose anchors do not meet at qpos0 (sites apart): MuJoCo would pull them together
    apart = WELD.replace('<weld name="meet" body1="a3" body2="b4"/>', '<connect name="reach" site1="sa" site2="sb"/>')
    apart = apart.replace(
        '<geom size="0.005"/></body>\n        </body>\n      </body>\n      <body name="b1"',
        '<geom size="0.005"/><site name="sa"/></body>\n        </body>\n      </body>\n      <body name="b1"',
    )
    apart = apart.replace(
        '<body name="b4" pos="0 0 0.01"><joint name="b4" axis="0 1 0"/>',
        '<body name="b4" pos="0 0 0.01"><joint name="b4" axis="0 1 0"/><site name="sb" pos="0 0 0.01"/>',
    )
    line = info_error(variant(tmp_path, "apart.xml", text=apart))
    assert "equality 'reach' does not hold at the reference posture" in line and "apart.xml" in line
    # a spatial tendon in a tendon equality
    spatial = WELD.replace(
        '<fixed name="tc1"><joint joint="c1" coef="1"/></fixed>',
        '<spatial name="tc1"><site site="s1"/><site site="s2"/></spatial>',
    )
    spatial = spatial.replace(
        '<body name="c_tip" pos="0 0 0.04"><geom size="0.005"/></body>',
        '<body name="c_tip" pos="0 0 0.04"><geom size="0.005"/><site name="s2"/></body>',
    )
    spatial = spatial.replace(
        '<geom type="box" size="0.02 0.02 0.01"/>', '<geom type="box" size="0.02 0.02 0.01"/><site name="s1"/>'
    )
    line = info_error(variant(tmp_path, "spatial.xml", text=spatial))
    assert "equality 'ctie' ties spatial tendon 'tc1'" in line
    # a closure to a free body left out of the hand
    free = WELD.replace(
        "  </worldbody>", '    <body name="ball" pos="0 0 0.2"><freejoint/><geom size="0.01"/></body>\n  </worldbody>'
    )
    free = free.replace('<weld name="meet" body1="a3" body2="b4"/>', '<weld name="grab" body1="a3" body2="ball"/>')
    line = info_error(variant(tmp_path, "free.xml", text=free))
    assert "equality 'grab' ties the hand to a body with a free joint" in line
    # a flex equality (a deformable cord between two fingers): no joint-space form
    flex = WELD.replace(
        "  <tendon>",
        '  <deformable><flex name="cord" dim="1" body="a3 c_tip" vertex="0 0 0 0 0 0" '
        'element="0 1"/></deformable>\n  <tendon>',
    )
    flex = flex.replace('<weld name="meet" body1="a3" body2="b4"/>', '<flex name="keep" flex="cord"/>')
    line = info_error(variant(tmp_path, "flex.xml", text=flex))
    assert "equality 'keep' is a flex equality, which dexmanip cannot represent" in line
    # a nonlinear tendon equality
    curved = WELD.replace('polycoef="0.01 -0.5 0 0 0"', 'polycoef="0.01 -0.5 0.3 0 0"')
    line = info_error(variant(tmp_path, "curved.xml", text=curved))
    assert "equality 'ctie' has polycoef 0.01 -0.5 0.3 0 0" in line


# ---------------------------------------------------------------------- overflowing couplings (issue 21)
def mimic_urdf(multiplier: str, offset: str = "0", follower_limits: str = 'lower="-1.5" upper="1.5"') -> str:
    return f"""<robot name="mimic">
  <link name="palm"/><link name="l1"/><link name="l2"/><link name="tip_a"/><link name="tip_b"/>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1.2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="tip_a"/><origin xyz="0.05 0 0"/><axis xyz="0 1 0"/>
    <limit {follower_limits} effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="{multiplier}" offset="{offset}"/></joint>
  <joint name="j3" type="revolute"><parent link="palm"/><child link="l2"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.6" effort="1" velocity="1"/><mimic joint="j1" multiplier="-0.5"/></joint>
  <joint name="j4" type="revolute"><parent link="l2"/><child link="tip_b"/><origin xyz="0.05 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.mark.parametrize("multiplier", ["1e308", "-1e200", "1e151"])
def test_overflowing_mimic_multiplier_is_one_line_naming_file_and_coupling(tmp_path, multiplier):
    path = tmp_path / "big.urdf"
    path.write_text(mimic_urdf(multiplier))
    line = info_error(path)
    assert "big.urdf" in line and f"coupling j2 = 0 + {float(multiplier):g} * j1 (URDF mimic)" in line


def test_overflowing_polycoef_is_one_line_naming_file_and_equality(tmp_path):
    text = WELD.replace('<weld name="meet" body1="a3" body2="b4"/>', "").replace(
        '<tendon name="ctie" tendon1="tc1" tendon2="tc2" polycoef="0.01 -0.5 0 0 0"/>',
        '<joint name="huge" joint1="c2" joint2="c1" polycoef="0 1e308 0 0 0"/>',
    )
    line = info_error(variant(tmp_path, "poly.xml", text=text))
    assert "poly.xml" in line and "MJCF equality 'huge'" in line and "coupling c2 = 0 + 1e+308 * c1" in line


# ---------------------------------------------------------------------- effective ranges
def test_effective_range_is_the_leader_narrowed_by_its_followers(tmp_path):
    path = tmp_path / "mimic.urdf"
    path.write_text(mimic_urdf("2", offset="0.1"))
    info = info_json(path)
    ranges = {r["name"]: r for r in info["independent_ranges"]}
    assert set(ranges) == {"j1", "j4"}
    # by hand: j1 in [-1, 1.2]; j2 = 0.1 + 2 j1 in [-1.5, 1.5] -> j1 in [-0.8, 0.7];
    # j3 = -0.5 j1 in [-0.3, 0.6] -> j1 in [-1.2, 0.6]; together [-0.8, 0.6]
    assert ranges["j1"]["lower"] == pytest.approx(-0.8, abs=1e-15)
    assert ranges["j1"]["upper"] == pytest.approx(0.6, abs=1e-15)
    assert (ranges["j1"]["lower_from"], ranges["j1"]["upper_from"]) == ("j2", "j3")
    assert (ranges["j4"]["lower"], ranges["j4"]["upper"]) == (-0.5, 0.5)
    text = CliRunner().invoke(cli, ["info", str(path)]).output
    assert re.search(r"j1\s+\[-0\.8000,  0\.6000\]  \(lower from j2, upper from j3\)", text)


def test_effective_range_through_a_closure_is_the_linear_programs_answer():
    info = info_json(GRIPPER)
    (r,) = info["independent_ranges"]
    # the driver's own limits [0, 0.8] bind: along B every other joint stays inside its range for
    # z in [0, 0.8] (checked here on the map itself, an independent sweep)
    assert (r["name"], r["lower"], r["upper"]) == (
        "right_driver_joint",
        pytest.approx(0.0, abs=1e-12),
        pytest.approx(0.8),
    )
    hand = load_hand(GRIPPER, cache=False)
    lo, hi = hand.lower_limits, hand.upper_limits
    for z in np.linspace(r["lower"], r["upper"], 41):
        q = hand.coupling_map.q([z])
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)


def test_locking_a_joint_of_a_closed_chain_keeps_the_closure(tmp_path):
    text = GRIPPER.read_text().replace(' stiffness="0.05"', "")  # no springs: 3 coordinates
    path = variant(tmp_path, "unsprung.xml", text=text)
    free = load_hand(path, cache=False)
    assert free.coupling_map.independent == ("right_driver_joint", "right_coupler_joint", "left_coupler_joint")
    # right_spring_link_joint moves with the driver and the coupler; locking it removes one coordinate
    hand = load_hand(path, cache=False, locked_joints={"right_spring_link_joint": 0.02})
    cmap = hand.coupling_map
    assert cmap.n_independent == 2
    mj = mujoco.MjModel.from_xml_path(str(path))
    eq_rows, _, _ = mujoco_equality_rows(mj, mj.qpos0)
    np.testing.assert_allclose(eq_rows @ cmap.B, 0.0, atol=1e-12)
    rng = np.random.default_rng(7)
    for z in rng.uniform(-0.1, 0.1, (4, 2)):
        assert cmap.q(z)[2] == pytest.approx(0.02, abs=1e-15)
    # on the same chain unlocked, the locked posture is one of its configurations (zero residual)
    np.testing.assert_allclose(free.coupling_map.residual(cmap.q([0.03, -0.01])), 0.0, atol=1e-14)
