"""Grasp files (dexmanip.io.files): each bad field names the file, the field and what was expected; round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import MODELS, S1_JOINTS

import dexmanip
from dexmanip import GraspSpecError, load_grasp, place
from dexmanip.errors import DataFileError
from dexmanip.grasp import Grasp
from dexmanip.io.files import (
    dump_grasp_text,
    grasp_from_data,
    grasp_from_spec,
    grasp_to_data,
    read_data_file,
    resolve_hand_source,
)
from dexmanip.io.schemas import GraspSpec, validate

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
        load_grasp(path)
    msg = str(info.value)
    assert str(path) in msg
    return msg


def test_shipped_files_load_as_descriptions():
    for name, joints in (("paper_s1", True), ("paper_s2", False)):
        g = load_grasp(MODELS / "grasps" / f"{name}.yaml")
        assert isinstance(g, Grasp)
        assert g.name == name and len(g.contacts) == 3 and g.model == "paper"
        assert (g.q is not None) == joints  # S2 leaves its joints to IK: nothing is solved yet
        assert (g.ik_start is not None) == (not joints)
    s1 = load_grasp(MODELS / "grasps" / "paper_s1.yaml")
    np.testing.assert_allclose(s1.q, np.concatenate(list(S1_JOINTS.values())), atol=1e-15)
    np.testing.assert_allclose(s1.contacts[1].p_object, [0.010, -0.017320508075688773, 0.0], atol=0)


def test_overrides_replace_fields_before_validation():
    g = load_grasp(MODELS / "grasps" / "paper_s1.yaml", model="soft_finger", name="renamed")
    assert g.model == "soft_finger" and g.name == "renamed"
    with pytest.raises(GraspSpecError, match=r"field 'model'"):
        load_grasp(MODELS / "grasps" / "paper_s1.yaml", model="velcro")


def test_unknown_key(tmp_path):
    msg = error_for(tmp_path, mutated(colour="red"))
    assert "field 'colour': unknown key; expected one of: name, description, hand," in msg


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
    with pytest.raises(DataFileError, match=r"^data file .*broken\.yaml:2:1: not valid YAML") as info:
        load_grasp(p)
    assert isinstance(info.value, GraspSpecError) and info.value.field == "(file)"
    assert "\n" not in str(info.value)


def test_missing_file_and_duplicate_keys(tmp_path):
    with pytest.raises(GraspSpecError, match=r"nowhere\.yaml: field '\(file\)': file not found"):
        load_grasp(tmp_path / "nowhere.yaml")
    dup = tmp_path / "dup.yaml"
    dup.write_text((MODELS / "grasps" / "paper_s1.yaml").read_text() + "model: complete\n")
    with pytest.raises(DataFileError, match=r"dup\.yaml:\d+:\d+: .*duplicate key 'model'"):
        load_grasp(dup)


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
        load_grasp(p)


# ---------------------------------------------------------------------- building without a file
def test_grasp_from_data_names_the_given_path_and_reuses_a_hand(three_finger):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    g = grasp_from_data(data, "inline.yaml", hand=three_finger)
    assert g.hand is three_finger and g.name == "paper_s1"
    spec = validate(GraspSpec, data, "inline.yaml")
    g2 = grasp_from_spec(spec, "inline.yaml", hand=three_finger)
    np.testing.assert_array_equal(g2.q, g.q)
    data["contacts"][0]["link"] = "palm"
    with pytest.raises(GraspSpecError, match=r"inline\.yaml: field 'contacts': contact 'c1' is on 'palm'"):
        grasp_from_data(data, "inline.yaml", hand=three_finger)


def test_read_data_file_and_hand_sources(tmp_path):
    p = write(tmp_path, {"a": [1, 2.5]})
    assert read_data_file(p) == {"a": [1, 2.5]}
    assert resolve_hand_source("three_finger", tmp_path) == "three_finger"
    assert resolve_hand_source("hands/h.urdf", tmp_path) == str(tmp_path / "hands" / "h.urdf")
    assert resolve_hand_source("hands/h.urdf", None) == "hands/h.urdf"


# ---------------------------------------------------------------------- writing
@pytest.mark.parametrize("name", ["paper_s1", "paper_s2"])
def test_a_written_grasp_reads_back_to_the_same_numbers(tmp_path, name):
    placed = place(load_grasp(MODELS / "grasps" / f"{name}.yaml"))
    text = dump_grasp_text(placed, out_dir=tmp_path, header="written by a test\n\nsecond line")
    assert text.startswith("# written by a test\n#\n# second line\n")
    path = tmp_path / "back.yaml"
    path.write_text(text)
    back = load_grasp(path)
    assert back.q is not None  # a placed grasp is written with its explicit joints
    np.testing.assert_array_equal(back.q, placed.q)
    for a, b in zip(back.contacts, placed.contacts, strict=True):
        assert (a.name, a.link) == (b.name, b.link)
        np.testing.assert_array_equal(a.p_object, b.p_object)
    x, y = dexmanip.analyze(back), dexmanip.analyze(placed)
    np.testing.assert_array_equal(x.J_Cv, y.J_Cv)
    assert x.velocity.extrema.max == y.velocity.extrema.max


def test_grasp_to_data_of_a_description_keeps_ik_start_and_relative_hand_paths(tmp_path):
    hand_file = tmp_path / "hands" / "h.urdf.xacro"
    hand_file.parent.mkdir()
    hand_file.write_text((MODELS / "three_finger_hand.urdf.xacro").read_text())
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data.pop("joints")
    data["ik_start"] = BASE["joints"]
    data["hand"] = "hands/h.urdf.xacro"
    data["hand_args"] = {"l2": 0.03}
    data["object"]["orientation_rpy"] = [0.1, 0.0, 0.0]
    src = write(tmp_path, data, "src.yaml")
    g = load_grasp(src)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    d = grasp_to_data(g, out_dir=out_dir)
    assert "joints" not in d and d["ik_start"]["f2"] == pytest.approx(BASE["joints"]["f2"])
    assert d["hand"] == "../hands/h.urdf.xacro" and d["hand_args"] == {"l2": 0.03}
    assert d["object"]["orientation_rpy"] == pytest.approx([0.1, 0.0, 0.0], abs=1e-15)
    back = load_grasp(write(out_dir, d, "copy.yaml"))
    assert Path(back.hand.source).resolve() == hand_file.resolve()  # the relative path leads to the same file
    np.testing.assert_array_equal(
        back.hand.frame_position("f2_tip", back.hand.neutral()), g.hand.frame_position("f2_tip", g.hand.neutral())
    )
    np.testing.assert_allclose(back.obj.rotation, g.obj.rotation, atol=1e-15)
