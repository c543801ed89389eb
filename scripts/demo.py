"""dexmanip demo on the built-in three-finger hand of the seed paper.

1. Load the hand (xacro -> Pinocchio) and print its fingers and the fingertips at the S1 joint angles.
2. Analyse the paper's grasps S1 and S2 (directional manipulability, Problem 1).
3. Print the paper's table beside dexmanip's numbers, with the erratum for each difference.
4. Write the S1 scene as a standalone meshcat page and the S1 manipulability surfaces as a PNG.
"""

from __future__ import annotations

from pathlib import Path

import dexmanip
from dexmanip import analyze, load_grasp, place
from dexmanip.report import analysis_report
from dexmanip.reproduce import reproduce_paper
from dexmanip.viz import export_html, plot_surfaces

ROOT = Path(__file__).resolve().parent.parent
GRASPS = ROOT / "models" / "grasps"
OUT = ROOT / "out"


def section(title: str) -> None:
    print(f"\n{'=' * 100}\n{title}\n{'=' * 100}")


def main() -> None:
    section("1. The built-in three-finger hand (models/three_finger_hand.urdf.xacro)")
    hand = dexmanip.load_hand("three_finger")
    print(repr(hand))
    for f in hand.fingers:
        print(f"  finger {f.name}: joints {', '.join(f.joint_names)} -> tip frame {f.tip_frame}")
    s1 = place(load_grasp(GRASPS / "paper_s1.yaml"))
    q = s1.q
    print("\nFingertip positions at the paper's S1 joint angles (world = palm frame) [mm]:")
    for name, p in hand.fingertip_positions(q).items():
        print(f"  {name}: [{p[0] * 1e3: 9.4f}, {p[1] * 1e3: 9.4f}, {p[2] * 1e3: 9.4f}]")

    section("2. Grasp S1 (models/grasps/paper_s1.yaml), the paper's contact model")
    r1 = analyze(s1)
    print(analysis_report(r1))
    section("   Grasp S2 (models/grasps/paper_s2.yaml): contacts at height r/2, joints by IK")
    r2 = analyze(load_grasp(GRASPS / "paper_s2.yaml"))
    print(analysis_report(r2))

    section("3. The paper's table beside dexmanip's")
    rep = reproduce_paper()
    print(rep.markdown())
    OUT.mkdir(exist_ok=True)
    rep.write_json(OUT / "reproduction.json")
    print(f"\nJSON written to {(OUT / 'reproduction.json').relative_to(ROOT)}")

    section("4. Pictures of S1")
    scene = export_html(r1, OUT / "paper_s1.html", force=True)  # the demo's own files: a rerun replaces them
    for line in scene.legend_lines():
        print(f"  {line}")
    plot_surfaces(r1, OUT / "paper_s1_surfaces.png", force=True)
    print(f"\nmeshcat scene (open in any browser, no server needed): {(OUT / 'paper_s1.html').relative_to(ROOT)}")
    print(f"manipulability surfaces M_v, M_f, M_w (alpha, beta): {(OUT / 'paper_s1_surfaces.png').relative_to(ROOT)}")
    print("live viewer: dexmanip view models/grasps/paper_s1.yaml")


if __name__ == "__main__":
    main()
