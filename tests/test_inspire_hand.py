"""The Inspire hand (dex-urdf): 12 joints, 6 URDF mimic tags, 1-DoF fingers whose tips are bare frames on meshes.

Its licence grants no rights to copy it into the repository, so it is read from ``../shared/hands`` beside
the project and this whole module is one skip where that folder is absent. The checks the other modules run
on the in-project hands (mimic maps against Pinocchio's own mimic model, pads, placement, the viewer's mesh
budget) run here on this real hand.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import test_hand_couplings as couplings
from click.testing import CliRunner
from test_placement import _mesh_distances
from test_viz_any_hand import FEW_MB, hand_meshes

import dexmanip
from dexmanip import load_grasp
from dexmanip.cli import cli
from dexmanip.hand.couplings import JointCoupling
from dexmanip.hand.mimic import urdf_couplings
from dexmanip.hand.pads import declared_pad_frame, find_pad, finger_base_joint, pad_point
from dexmanip.placement import named_posture, place_object
from dexmanip.viz import meshes

INSPIRE_DIR = Path(__file__).resolve().parent.parent.parent / "shared" / "hands" / "dex-urdf" / "inspire_hand"
INSPIRE = INSPIRE_DIR / "inspire_hand_right.urdf"
if not INSPIRE.is_file():
    pytest.skip("the Inspire hand is not in ../shared/hands (its licence forbids a copy)", allow_module_level=True)


@pytest.fixture
def runner():
    return CliRunner()


# ---------------------------------------------------------------------- couplings
def test_mimic_map_equals_pinocchios_mimic_model(rng):
    """The in-project coupled hand's checks of tests/test_hand_couplings.py, on 12 joints / 6 independent."""
    couplings.test_map_has_the_hands_joint_counts(INSPIRE, 12, 6)
    couplings.test_frame_placements_equal_pinocchio_mimic_model(INSPIRE, 12, 6, rng)
    couplings.test_jacobians_in_z_equal_pinocchio_mimic_jacobians(INSPIRE, 12, 6, rng)
    couplings.test_fingertip_finite_differences_in_z_equal_J_B(INSPIRE, 12, 6, rng)


def test_inspire_couplings_are_read_as_written():
    cs = {c.follower: c for c in urdf_couplings(ET.parse(INSPIRE).getroot(), "inspire")}
    assert len(cs) == 6
    assert cs["thumb_intermediate_joint"] == JointCoupling(
        "thumb_intermediate_joint", "thumb_proximal_pitch_joint", 1.334, 0.0, "URDF mimic"
    )
    assert cs["thumb_distal_joint"].multiplier == 0.667
    assert cs["index_intermediate_joint"].leader == "index_proximal_joint"
    assert cs["index_intermediate_joint"].offset == -0.04545


# ---------------------------------------------------------------------- placement
def test_place_joints_of_one_finger_of_a_mimic_hand(runner, tmp_path):
    """The neutral posture breaks the Inspire's mimic offsets (intermediate = -0.04545 + 1.064 proximal):
    it is projected first, so values for one finger that hold its own mimic (to 6 digits) are accepted."""
    out = tmp_path / "g.yaml"
    args = ["place", str(INSPIRE), "--posture", "neutral", "-o", str(out)]
    res = runner.invoke(cli, [*args, "--joints", "index=0.5,0.486545"])
    assert res.exit_code == 0, res.output
    g = load_grasp(out)
    assert np.abs(g.hand.coupling_map.residual(g.q)).max() < 1e-9
    bad = runner.invoke(cli, [*args, "--joints", "index=0.5,0.2", "--force"])
    assert bad.exit_code == 2 and "break the hand's couplings by" in bad.output


def test_place_object_on_a_hand_with_mimic_joints_fits_where_the_coupled_pads_can_touch():
    """The Inspire hand's fingers are 1-DoF (mimic) and their tips are bare frames on the intermediate
    phalanges' meshes: the placement brings each phalanx tangent to one sphere, within 1 um by exact triangle
    distances (numpy, not coal), no other mesh enters it, and the joints keep the couplings."""
    hand = dexmanip.load_hand(INSPIRE)
    assert hand.n_independent == 6
    q = named_posture(hand, "mid")
    result = place_object(hand, q)
    g = result.grasp
    touching = {f"{f}_intermediate_0" for f in ("index", "middle", "ring", "pinky")} | {"thumb_distal_0"}
    assert {p.name for c in g.contacts for p in hand.touch_shape(c.link).pieces} == touching
    dist = _mesh_distances(hand, g.q, g.obj.position, g.obj.radius)
    assert max(abs(dist[n]) for n in touching) <= 1e-6
    assert min(dist.values()) >= -2e-4  # nothing of the hand sinks into the ball
    # each contact point is on the sphere and on its phalanx's mesh
    for c in g.contacts:
        p = g.obj.to_world(c.p_object)
        assert abs(np.linalg.norm(p - g.obj.position) - g.obj.radius) < 1e-9
    assert not result.placed.collisions.collides()
    # q - q0 lies in the range of B: the mimic joints follow their leaders
    cm = hand.coupling_map
    z, *_ = np.linalg.lstsq(cm.B, g.q - cm.q0, rcond=None)
    np.testing.assert_allclose(cm.B @ z + cm.q0, g.q, atol=1e-9)


# ---------------------------------------------------------------------- pads
def test_inspire_pads_lie_beyond_the_distal_joint():
    model = pin.buildModelFromUrdf(str(INSPIRE))
    geom = pin.buildGeomFromUrdf(model, str(INSPIRE), pin.GeometryType.COLLISION, package_dirs=[str(INSPIRE_DIR)])
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    tips = ["thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip"]
    for tip in tips:
        fid = model.getFrameId(tip)
        base = np.asarray(data.oMi[finger_base_joint(model, tip)].translation)
        distal_joint = np.asarray(data.oMi[model.frames[fid].parentJoint].translation)
        p_world_pad = data.oMf[fid].act(pad_point(model, geom, tip))
        dist = np.linalg.norm(p_world_pad - base)
        assert dist > np.linalg.norm(distal_joint - base) + 0.01, tip  # beyond the distal joint
        assert dist > np.linalg.norm(data.oMf[fid].translation - base), tip  # and beyond the tip frame
        # the distal link (tip frame -> its fixed joint frame -> the distal link) declares the fingertip
        distal_link = model.frames[model.frames[model.frames[fid].parentFrame].parentFrame].name
        assert distal_link.endswith(("_intermediate", "_distal"))
        assert declared_pad_frame(model, distal_link) == tip
        pad = find_pad(model, geom, distal_link)
        assert pad is not None and pad.source == f"frame {tip!r}"
        assert declared_pad_frame(model, tip) is None


# ---------------------------------------------------------------------- viewer
def test_real_hand_view_is_decimated_and_a_few_mb(tmp_path):
    import os
    import xml.etree.ElementTree as ET

    import trimesh
    import yaml
    from click.testing import CliRunner

    from dexmanip.cli import cli

    # the original meshes, read by trimesh from the model's files: visual name (link_0) -> mesh
    originals = {}
    for link in ET.parse(INSPIRE).getroot().iter("link"):
        mesh = link.find("visual/geometry/mesh")
        if mesh is not None:
            originals[f"{link.get('name')}_0"] = trimesh.load(
                INSPIRE.parent / mesh.get("filename"), force="mesh", process=False
            )
    budget, total_budget = meshes.MESH_FACE_BUDGET, meshes.TOTAL_FACE_BUDGET
    faces = {name: len(m.faces) for name, m in originals.items()}
    assert sum(faces.values()) <= total_budget  # so each mesh's cap is the per-mesh budget
    over = {name for name, n in faces.items() if n > budget}
    assert over == {"hand_base_link_0"} and faces["hand_base_link_0"] == 26_570

    # a grasp at mid-range joints (the couplings hold), the object through the five fingertips
    hand = dexmanip.load_hand(INSPIRE)
    lead = [hand.joint_q_index(j) for j in hand.coupling_map.independent]
    q = hand.coupling_map.q((hand.lower_limits[lead] + hand.upper_limits[lead]) / 2)
    tips = hand.fingertip_positions(q)
    centre = np.mean(list(tips.values()), axis=0)
    grasp = {
        "name": "inspire",
        "hand": os.path.relpath(INSPIRE, tmp_path),
        "object": {"shape": "sphere", "position": centre.tolist(), "radius": 0.027},
        "contacts": [
            {"name": k, "link": hand.finger(k).tip_frame, "point": (p - centre).tolist()} for k, p in tips.items()
        ],
        "joints": {f.name: [float(q[i]) for i in f.idx_q] for f in hand.fingers},
        "surface_tolerance": 0.05,
    }
    (tmp_path / "inspire.yaml").write_text(yaml.safe_dump(grasp))

    res = CliRunner().invoke(cli, ["view", str(tmp_path / "inspire.yaml"), "-o", str(tmp_path / "inspire.html")])
    assert res.exit_code == 0, res.output
    size = (tmp_path / "inspire.html").stat().st_size
    (printed,) = re.findall(r"standalone: open it in any browser, (\d+\.\d\d) MB\)", res.output)
    assert abs(float(printed) - size / 1e6) <= 0.005  # the printed size is the file's, to its two decimals
    assert 1_000_000 < size < FEW_MB

    drawn = hand_meshes((tmp_path / "inspire.html").read_text())
    assert drawn.keys() == originals.keys()
    assert sum(len(f) for _, f in drawn.values()) <= total_budget
    for name, (v, f) in drawn.items():
        n = len(f)
        assert n <= budget and f.max() < len(v)
        if name not in over:  # drawn as they are (assimp drops a few degenerate triangles)
            assert faces[name] - 40 <= n <= faces[name], name
            continue
        assert budget // 4 < n < faces[name]  # decimated, not wiped out
        # the decimated base still spans the original's box: each side within 1 % of the longest edge
        # (vertex clustering draws each cluster at its vertices' mean: a side moves inward by less than one
        # cell of the grid, 1/100 of that edge on the first pass; quadric decimation keeps the silhouette)
        lo, hi = originals[name].bounds
        tol = 0.01 * float(np.max(hi - lo))
        np.testing.assert_allclose(v.min(axis=0), lo, atol=tol)
        np.testing.assert_allclose(v.max(axis=0), hi, atol=tol)
