"""Bad input gets a package error whose message names the culprit; the CLI exits 2 with one line."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import H_CENTRE, MODELS, R_OBJECT, S1_CONTACTS_OBJECT, S1_JOINTS

import dexmanip
from dexmanip import ConfigurationError, FingerNotFound, FrameNotFound, ModelLoadError, NotWithinJointLimits


def test_missing_file():
    with pytest.raises(ModelLoadError, match=r"no_such_hand\.urdf.*not found"):
        dexmanip.load_hand("no_such_hand.urdf")


def test_malformed_xml(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelLoadError, match=r"^URDF .*bad\.urdf:1:34: malformed XML: mismatched tag"):
        dexmanip.load_hand(bad)


def test_dangling_joint(tmp_path):
    bad = tmp_path / "dangling.urdf"
    bad.write_text(
        "<robot name='x'><link name='a'/>"
        "<joint name='j' type='revolute'><parent link='a'/><child link='ghost'/>"
        "<limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    with pytest.raises(ModelLoadError, match=r"joint 'j' names child link 'ghost'"):
        dexmanip.load_hand(bad)


def test_non_numeric_origin(tmp_path):
    bad = tmp_path / "nan.urdf"
    bad.write_text(
        "<robot name='x'><link name='a'/><link name='b'/>"
        "<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
        "<origin xyz='0 zero 0'/><limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    with pytest.raises(ModelLoadError, match=r"joint 'j'.*xyz='0 zero 0'"):
        dexmanip.load_hand(bad)


def test_xacro_error(tmp_path):
    bad = tmp_path / "bad.urdf.xacro"
    bad.write_text(
        '<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="${undefined_property}"/></robot>'
    )
    with pytest.raises(ModelLoadError, match=r"bad\.urdf\.xacro: xacro failed.*undefined_property"):
        dexmanip.load_hand(bad)


def test_xacro_budgets_are_one_line_errors_naming_the_budget(tmp_path):
    """A 10 GB string in a xacro expression is refused by the memory cap of the child that expands it (the
    caller's own limit is untouched), and a slow expansion by the time budget, whose message names the flag
    that raises it."""
    import resource

    from dexmanip.hand.policy import ModelPolicy, using_policy

    before = resource.getrlimit(resource.RLIMIT_AS)
    bomb = tmp_path / "bomb.urdf.xacro"
    bomb.write_text(
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="base"/>'
        "<link name=\"tip_${len('a'*10**10)}\"/></robot>"
    )
    with pytest.raises(ModelLoadError, match=r"bomb\.urdf\.xacro: xacro expansion needed more than 2 GiB of memory"):
        dexmanip.load_hand(bomb)
    assert resource.getrlimit(resource.RLIMIT_AS) == before  # the cap is lifted again
    slow = tmp_path / "slow.urdf.xacro"
    slow.write_text(
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="base"/>'
        '<link name="tip_${9**9**9}"/></robot>'
    )
    with (
        using_policy(ModelPolicy(xacro_seconds=0.2)),
        pytest.raises(
            ModelLoadError, match=r"took longer than 0.2 s \(the budget; raise it with dexmanip --max-xacro-seconds"
        ),
    ):
        dexmanip.load_hand(slow)


def test_unknown_xacro_arg():
    with pytest.raises(ModelLoadError, match=r"unknown xacro arg.*'l9'.*l1"):
        dexmanip.load_hand("three_finger", l9=0.1)


def test_xacro_args_on_urdf():
    with pytest.raises(ModelLoadError, match=r"not a xacro file"):
        dexmanip.load_hand("allegro_right", l2=0.04)


def test_unknown_frame_lists_valid(three_finger):
    with pytest.raises(FrameNotFound, match=r"unknown frame 'f9_tip'.*f1_tip"):
        three_finger.frame_jacobian("f9_tip", three_finger.neutral())


def test_unknown_finger_lists_valid(three_finger):
    with pytest.raises(FingerNotFound, match=r"unknown finger 'thumb'; the hand has: f1, f2, f3"):
        three_finger.finger("thumb")


def test_wrong_q_length(three_finger):
    with pytest.raises(ConfigurationError, match=r"q has length 4, the hand has n_q = 9"):
        three_finger.configuration(np.zeros(4))


def test_nan_in_q(three_finger):
    q = np.zeros(9)
    q[5] = np.nan
    with pytest.raises(ConfigurationError, match=r"non-finite.*\[5\]"):
        three_finger.configuration(q)


def test_joint_outside_limits_carries_the_joints_values_and_limits(three_finger):
    q = three_finger.neutral()
    q[1], q[7] = 2.0, -1.7  # f1_joint2 and f3_joint2 are limited to [-pi/2, pi/2] (the xacro's limits)
    with pytest.raises(NotWithinJointLimits) as info:
        three_finger.check_q(q, enforce_limits=True)
    err = info.value
    assert isinstance(err, ConfigurationError)  # callers catching the broad class still catch it
    assert err.joints == ("f1_joint2", "f3_joint2")
    np.testing.assert_array_equal(err.values, [2.0, -1.7])
    np.testing.assert_allclose(err.lower, [-np.pi / 2] * 2, rtol=1e-15)
    np.testing.assert_allclose(err.upper, [np.pi / 2] * 2, rtol=1e-15)
    assert (
        str(err)
        == "joint outside its limits: f1_joint2 = 2 not in [-1.5708, 1.5708]; f3_joint2 = -1.7 not in [-1.5708, 1.5708]"
    )
    np.testing.assert_array_equal(three_finger.check_q(q), q)  # not enforced: accepted


def test_wrong_finger_joint_count(three_finger):
    with pytest.raises(ConfigurationError, match=r"finger 'f1' has 3 joints .* got 2 values"):
        three_finger.q_from_fingers({"f1": [0.0, 0.1]})


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dexmanip.cli", *args], capture_output=True, text=True, timeout=120)


def test_cli_error_is_one_line_exit_2():
    proc = _cli("info", "no_such_hand.urdf")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_hand.urdf" in lines[0]
    assert "Traceback" not in proc.stderr


def test_cli_info_allegro_lists_four_fingers():
    proc = _cli("info", "allegro_right")
    assert proc.returncode == 0, proc.stderr
    assert "fingers (4):" in proc.stdout
    for tip in ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"):
        assert f"tip frame {tip}" in proc.stdout


def _urdf(tmp_path, joints: str, links=("base", "tip"), name="m.urdf"):
    body = "".join(f"<link name='{n}'/>" for n in links)
    p = tmp_path / name
    p.write_text(f"<robot name='x'>{body}{joints}</robot>")
    return p


def test_zero_axis_inverted_limits_and_loops(tmp_path):
    rev = "<joint name='j1' type='revolute'><parent link='base'/><child link='{c}'/>{x}</joint>"
    lim = "<limit lower='-1' upper='1' effort='1' velocity='1'/>"
    cases = {
        "axis xyz='0 0 0'; expected a non-zero 3-vector": rev.format(c="tip", x="<axis xyz='0 0 0'/>" + lim),
        "lower limit 1 > upper limit -1": rev.format(
            c="tip", x="<axis xyz='0 0 1'/><limit lower='1' upper='-1' effort='1' velocity='1'/>"
        ),
        "has link 'base' as both parent and child": rev.format(c="base", x=lim),
    }
    for i, (message, joint) in enumerate(cases.items()):
        with pytest.raises(ModelLoadError, match=re.escape(message)):
            dexmanip.load_hand(_urdf(tmp_path, joint, name=f"m{i}.urdf"))


def test_native_parser_errors_become_model_load_errors(tmp_path):
    p = tmp_path / "mass.urdf"
    p.write_text(
        "<robot name='x'><link name='base'/><link name='tip'><inertial><mass value='abc'/>"
        "<inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link>"
        "<joint name='j1' type='revolute'><parent link='base'/><child link='tip'/><axis xyz='0 0 1'/>"
        "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    with pytest.raises(ModelLoadError, match=r"mass\.urdf: the model parser reported: .*mass \[abc\]"):
        dexmanip.load_hand(p)


def test_hand_without_joints_is_refused(tmp_path):
    p = _urdf(tmp_path, "<joint name='j' type='fixed'><parent link='base'/><child link='tip'/></joint>")
    with pytest.raises(ModelLoadError, match="no actuated joint"):
        dexmanip.load_hand(p)


@pytest.mark.parametrize("scale", [1e-200, 1e-12, 1e155, 1e300])
def test_a_joint_axis_at_any_scale_is_its_direction(tmp_path, scale):
    """A URDF axis is a direction: xyz = s (0, -1, 0) for s from 1e-200 to 1e300 gives the same hand as s = 1
    (Pinocchio's normalisation underflowed to a zero axis, or overflowed, and M_v was 0 everywhere, exit 0)."""
    import xacro

    from dexmanip import analyze
    from dexmanip.contacts import Contact
    from dexmanip.grasp import Grasp
    from dexmanip.objects import GraspedObject

    xml = xacro.process_file(str(MODELS / "three_finger_hand.urdf.xacro")).toxml()
    axis = next(a for a in re.findall(r'<axis xyz="([^"]+)"', xml))
    vec = np.array([float(v) for v in axis.split()])
    assert np.isclose(np.linalg.norm(vec), 1.0)
    scaled = " ".join(repr(float(v) * scale) for v in vec)
    (tmp_path / "unit.urdf").write_text(xml)
    (tmp_path / "scaled.urdf").write_text(xml.replace(f'<axis xyz="{axis}"', f'<axis xyz="{scaled}"', 1))
    results = []
    for name in ("unit", "scaled"):
        hand = dexmanip.load_hand(tmp_path / f"{name}.urdf")
        obj = GraspedObject("sphere", np.array([0, 0, H_CENTRE]), radius=R_OBJECT)
        contacts = [Contact(f"c{i + 1}", f"f{i + 1}_tip", S1_CONTACTS_OBJECT[i]) for i in range(3)]
        results.append(analyze(Grasp(hand, obj, contacts, q=hand.q_from_fingers(S1_JOINTS))))
    unit, scaled_result = results
    np.testing.assert_allclose(scaled_result.velocity.matrix, unit.velocity.matrix, rtol=1e-12, atol=1e-18)
    assert scaled_result.velocity.extrema.reachable_dim == unit.velocity.extrema.reachable_dim == 3


@pytest.mark.parametrize("where", ["site", "geom"])
def test_an_mjcf_position_beyond_1000_m_is_refused_naming_it(tmp_path, where):
    """A site at 1e300 m became a fingertip pad of 1e303 mm (and NaN objects further on): an MJCF position
    beyond the 1000 m bound of every length is refused, naming the element."""
    xml = (MODELS / "three_finger_hand.xml").read_text()
    tag = (
        '<site name="f1_far" pos="0 0 1e300"/>'
        if where == "site"
        else '<geom name="f1_far" size="0.001" pos="2e3 0 0"/>'
    )
    bad = tmp_path / "far.xml"
    bad.write_text(xml.replace('<body name="f1_tip" pos="0.020 0 0">', '<body name="f1_tip" pos="0.020 0 0">' + tag, 1))
    with pytest.raises(ModelLoadError, match=rf"far\.xml: {where} 'f1_far' pos.* is beyond 1000 m: not a hand"):
        dexmanip.load_hand(bad)
    assert dexmanip.load_hand(MODELS / "three_finger_hand.xml").nq == 9  # the model itself loads


def test_an_optimisation_whose_work_estimate_exceeds_the_budget_is_refused_before_it_runs(tmp_path):
    """manifold_samples: 100000 is inside the schema's bounds and ran 14 min and 3.3 GB: the work estimate
    W = m k n + (s + r + 1) i n (m samples, k = 3 contacts, n = 9 joints, s starts, r recombinations, i
    iterations) is checked first, one line naming the field and --max-work; a raised budget lets it load."""
    import yaml

    from dexmanip import GraspSpecError
    from dexmanip.io.optimizations import MAX_WORK, load_optimization

    data = yaml.safe_load((MODELS / "optimizations" / "three_finger_push_x.yaml").read_text())
    data["base"] = str(MODELS / "grasps" / "paper_s1.yaml")
    data["manifold_samples"] = 100_000
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(data))
    s, r, i = data["starts"], data.get("recombinations", 4), data.get("max_iterations", 200)
    work = (100_000 * 3 + (s + r + 1) * i) * 9
    assert work > MAX_WORK
    with pytest.raises(GraspSpecError, match=rf"field 'manifold_samples': the run's work estimate {work:,}") as info:
        load_optimization(path)
    assert "raise --max-work" in str(info.value) and "\n" not in str(info.value)
    assert load_optimization(path, max_work=work).search.manifold_samples == 100_000
    res = subprocess.run(
        [sys.executable, "-m", "dexmanip.cli", "optimize", str(path), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "--max-work" in res.stderr
