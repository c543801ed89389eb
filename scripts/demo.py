"""dexmanip demo on the built-in three-finger hand of the seed paper."""

from __future__ import annotations

import numpy as np

import dexmanip

S1_JOINTS = {
    "f1": [0.0, np.pi / 6, np.pi / 2],
    "f2": [np.pi / 3, np.pi / 6, np.pi / 2],
    "f3": [2 * np.pi / 3, np.pi / 6, np.pi / 2],
}


def main() -> None:
    hand = dexmanip.load_hand("three_finger")
    print(repr(hand))
    q = hand.q_from_fingers(S1_JOINTS)
    print("\nFingertip positions at the paper's S1 joint angles (world = palm frame, mm):")
    for name, p in hand.fingertip_positions(q).items():
        print(f"  {name}: [{p[0] * 1e3: 9.4f}, {p[1] * 1e3: 9.4f}, {p[2] * 1e3: 9.4f}]")


if __name__ == "__main__":
    main()
