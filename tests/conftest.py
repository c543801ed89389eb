from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dexmanip

MODELS = Path(__file__).resolve().parent.parent / "models"
L1, L2, L3 = 0.020, 0.030, 0.020
R_OBJECT = 0.020
H_CENTRE = L1 + L2 * np.sin(np.pi / 6) + L3 * np.sin(2 * np.pi / 3)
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
BASE_YAW = np.deg2rad([180.0, 240.0, 300.0])
S1_FILE = MODELS / "grasps" / "paper_s1.yaml"
S2_FILE = MODELS / "grasps" / "paper_s2.yaml"


@pytest.fixture(scope="session")
def three_finger() -> dexmanip.Hand:
    return dexmanip.load_hand("three_finger")


@pytest.fixture(scope="session")
def allegro() -> dexmanip.Hand:
    return dexmanip.load_hand("allegro_right")


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def s1_grasp(**kwargs):
    from dexmanip.grasp import Grasp

    return Grasp.from_file(str(MODELS / "grasps" / "paper_s1.yaml"), **kwargs)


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
