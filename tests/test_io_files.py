"""Grasp files: each bad field gives a message naming the file, the field and what was expected."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import MODELS

from dexmanip import GraspSpecError, UnreachableContact
from dexmanip.grasp import Grasp

BASE = yaml.safe_load((MODELS / "grasps" / "paper_s1.yaml").read_text())


def write(tmp_path, data, name="g.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def mutated(**changes):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    for key, value in changes.items():
        cur = data
        parts = key.split(".")
        for part in parts[:-1]:
            cur = cur[int(part)] if part.isdigit() else cur[part]
        last = parts[-1]
        if value is KeyError:
            del cur[last]
        elif last.isdigit():
            cur[int(last)] = value
        else:
            cur[last] = value
    return data


def error_for(tmp_path, data) -> str:
    path = write(tmp_path, data)
    with pytest.raises(GraspSpecError) as info:
        Grasp.from_file(str(path))
    msg = str(info.value)
    assert str(path) in msg
    return msg


def test_shipped_files_load():
    for name in ("paper_s1", "paper_s2"):
        g = Grasp.from_file(str(MODELS / "grasps" / f"{name}.yaml"))
        assert g.name == name and len(g.contacts) == 3


def test_unknown_key(tmp_path):
    msg = error_for(tmp_path, mutated(colour="red"))
    assert "field 'colour': unknown key; expected one of: name, hand," in msg


def test_unknown_key_in_contact(tmp_path):
    data = mutated()
    data["contacts"][1]["friction"] = 0.5
    msg = error_for(tmp_path, data)
    assert "field 'contacts[1].friction': unknown key; expected one of: name, link, point" in msg


def test_wrong_type(tmp_path):
    msg = error_for(tmp_path, mutated(**{"object.radius": "big"}))
    assert "field 'object.radius'" in msg and "'big'" in msg and "a positive length [m]" in msg


def test_wrong_length(tmp_path):
    msg = error_for(tmp_path, mutated(**{"contacts.0.point": [0.02, 0.0]}))
    assert "field 'contacts[0].point'" in msg and "at least 3 items" in msg
    assert "3 numbers: the contact point in the object frame [m]" in msg


def test_negative_radius(tmp_path):
    msg = error_for(tmp_path, mutated(**{"object.radius": -0.02}))
    assert "field 'object.radius': Input should be greater than 0" in msg


def test_missing_field(tmp_path):
    msg = error_for(tmp_path, mutated(hand=KeyError))
    assert "field 'hand': required field is missing; expected a built-in hand" in msg


def test_bad_model(tmp_path):
    msg = error_for(tmp_path, mutated(model="velcro"))
    assert "field 'model'" in msg and "'velcro'" in msg and "paper, hard_finger, soft_finger, complete" in msg


def test_link_the_hand_lacks(tmp_path):
    msg = error_for(tmp_path, mutated(**{"contacts.2.link": "f4_tip"}))
    assert "field 'contacts[2].link': the hand has no frame 'f4_tip'; fingertips: f1_tip, f2_tip, f3_tip" in msg


def test_unknown_finger_in_joints(tmp_path):
    data = mutated()
    data["joints"]["thumb"] = [0, 0, 0]
    msg = error_for(tmp_path, data)
    assert "field 'joints': unknown finger or joint 'thumb'" in msg and "f1, f2, f3" in msg


def test_joint_outside_limits(tmp_path):
    data = mutated()
    data["joints"]["f2"] = [0.0, 3.0, 0.0]
    msg = error_for(tmp_path, data)
    assert "field 'joints': joint outside its limits: f2_joint2 = 3" in msg


def test_bad_hand_file(tmp_path):
    msg = error_for(tmp_path, mutated(hand="missing_hand.urdf"))
    assert "field 'hand'" in msg and "missing_hand.urdf" in msg and "not found" in msg


def test_not_yaml(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("hand: [unclosed\n")
    with pytest.raises(GraspSpecError, match=r"broken\.yaml: field '\(file\)': not valid YAML"):
        Grasp.from_file(str(p))


def test_contact_off_surface_warns_with_distance(tmp_path):
    data = mutated(**{"contacts.0.point": [-0.0225, 0.0, 0.0]})
    data.pop("joints")
    data["ik_start"] = BASE["joints"]
    g = Grasp.from_file(str(write(tmp_path, data)))
    assert any("contact 'c1' is 2.500 mm outside the object's surface" in w for w in g.warnings)
    assert g.contact_states[0].surface_distance == pytest.approx(0.0025, abs=1e-12)


def test_ik_when_joints_omitted_reproduces_s1(tmp_path):
    data = mutated()
    data.pop("joints")
    data["ik_start"] = {k: [float(x) + 0.1 for x in v] for k, v in BASE["joints"].items()}
    g = Grasp.from_file(str(write(tmp_path, data)))
    for s in g.contact_states:
        assert s.ik_residual is not None and s.ik_residual < 1e-9
    np.testing.assert_allclose(g.configuration, np.concatenate(list(BASE["joints"].values())), atol=1e-7)


def test_unreachable_contact_names_it(tmp_path):
    data = mutated(**{"object.position": [0.0, 0.0, 0.2]})
    data.pop("joints")
    with pytest.raises(UnreachableContact, match=r"contact 'c\d \(link f\d_tip\)' cannot reach target"):
        Grasp.from_file(str(write(tmp_path, data)))


def test_box_needs_size(tmp_path):
    msg = error_for(tmp_path, mutated(**{"object.shape": "box"}))
    assert "field 'object.size': a box needs size: 3 positive edge lengths [m]" in msg


def test_nan_in_a_point(tmp_path):
    p = tmp_path / "nan.yaml"
    text = (
        (MODELS / "grasps" / "paper_s1.yaml")
        .read_text()
        .replace("point: [-0.020, 0.0, 0.0]", "point: [.nan, 0.0, 0.0]")
    )
    p.write_text(text)
    with pytest.raises(GraspSpecError, match=r"nan\.yaml: field 'contacts\[0\]\.point\[0\]': Input should be a finite"):
        Grasp.from_file(str(p))
