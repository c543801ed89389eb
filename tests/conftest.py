from __future__ import annotations

import numpy as np
import pytest

import dexmanip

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
