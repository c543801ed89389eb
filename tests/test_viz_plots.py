"""Surface plots: the PNG, its size, its content, and the optimum marker where the analysis puts it."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import S1_FILE, grasp_at_tips
from PIL import Image

import dexmanip
from dexmanip import analyze, load_grasp, viz
from dexmanip.cli import cli
from dexmanip.directions import direction

S1 = S1_FILE
MARKER_RGB = np.array([0xFF, 0x1F, 0x1F])


def analysed_at_tips(joints: dict[str, list[float]], name: str) -> dexmanip.GraspAnalysis:
    """A grasp of the three-finger hand at ``joints``, contacts at the fingertips, analysed."""
    return analyze(grasp_at_tips(dexmanip.load_hand("three_finger"), joints, name))


@pytest.fixture(scope="module")
def s1():
    return analyze(load_grasp(S1))


@pytest.fixture(scope="module")
def asym():
    """An asymmetric posture: the force optimum is a generic axis, inside the heat map."""
    return analysed_at_tips({"f1": [0.3, 0.4, 1.2], "f2": [1.0, 0.7, 1.3], "f3": [2.2, 0.5, 1.5]}, "asym")


def angles_deg(axis: np.ndarray) -> tuple[float, float]:
    """(alpha, beta) of an axis, derived here from p = (cos a cos b, cos a sin b, sin a)."""
    p = axis / np.linalg.norm(axis)
    alpha = np.degrees(np.arcsin(p[2]))
    beta = np.degrees(np.arctan2(p[1], p[0])) % 360.0 if np.hypot(p[0], p[1]) > 1e-9 else 0.0
    return float(alpha), float(beta)


def is_marker(img: np.ndarray, xy: tuple[float, float]) -> bool:
    x, y = round(xy[0]), round(xy[1])
    patch = img[y - 1 : y + 2, x - 1 : x + 2].reshape(-1, 3).astype(float)
    return bool(np.all(np.abs(patch - MARKER_RGB).max(axis=1) < 40))


def test_plot_png_size_content_and_optimum(asym, tmp_path):
    out = tmp_path / "asym.png"
    info = viz.plot_surfaces(asym, out, step_deg=3.0, dpi=80)
    assert out.is_file()
    img = np.asarray(Image.open(out).convert("RGB"))
    assert (img.shape[1], img.shape[0]) == info.size_px == (round(15.6 * 80), round(9.6 * 80))
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 1000 and img.std() > 30  # not blank
    for kind in ("velocity", "force", "angular"):
        summary = asym.summary(kind)
        a, b = angles_deg(summary.extrema.max_axis)
        assert info.optimum_deg[kind] == pytest.approx((a, b), abs=1e-9)
        (a0, b0), (a1, b1) = info.markers_deg[kind]
        assert (a0, b0) == pytest.approx((a, b), abs=1e-9)
        assert (a1, b1) == pytest.approx((-a, (b + 180.0) % 360.0), abs=1e-9)  # the same axis, -p
        # the marked direction is the best one: no grid direction does better
        _, values = asym.surface(kind, info.grid)
        m_marker = float(summary(direction(np.radians(a), np.radians(b))))
        assert m_marker == pytest.approx(summary.extrema.max, rel=1e-9)
        assert m_marker >= values.max() * (1 - 1e-12)
        # the marker is drawn in red at the pixel the heat map's axes put (beta, alpha) at
        ax = info.axes[kind]["heatmap"]
        bbox = ax.get_window_extent()
        for (alpha, beta), (x, y) in zip(info.markers_deg[kind], info.markers_px[kind], strict=True):
            assert x == pytest.approx(bbox.x0 + bbox.width * beta / 360.0, abs=0.01)
            assert y == pytest.approx(info.size_px[1] - (bbox.y0 + bbox.height * (alpha + 90.0) / 180.0), abs=0.01)
            assert is_marker(img, (x, y)), (kind, alpha, beta, x, y)
    # a generic interior optimum (force): 25 px away from the marker the heat map is not marker-red
    (x, y) = info.markers_px["force"][0]
    assert 40 < info.optimum_deg["force"][0] < 85
    assert not is_marker(img, (x + 25, y)) and not is_marker(img, (x, y + 25))
    labels = info.axes["force"]["heatmap"].figure.axes
    assert any("m\u207b\u00b2" in a.get_ylabel() for a in labels)  # the colour bar says m^-2
    assert info.axes["velocity"]["heatmap"].get_xlabel() == "\u03b2 [deg]"
    assert "asym" in info.figure.texts[0].get_text()  # grasp name in the title


def test_plot_s1_handles_the_one_axis_angular_metric(s1, tmp_path):
    info = viz.plot_surfaces(s1, tmp_path / "s1.png", step_deg=4.0, dpi=60, kinds=("angular",))
    assert info.size_px == (round(5.2 * 60), round(9.6 * 60))
    assert info.optimum_deg["angular"] == pytest.approx((90.0, 0.0))
    assert any("reachable_dim = 1" in n for n in info.notes["angular"])
    img = np.asarray(Image.open(tmp_path / "s1.png").convert("RGB"))
    for xy in info.markers_px["angular"]:
        assert is_marker(img, xy)
    ax = info.axes["angular"]["heatmap"]
    assert ax.collections[0].get_clim() == pytest.approx((0.0, 1.0 / 3.0))  # colour scale up to M_w = 1/3


def test_plot_clips_infinite_force_and_says_so(tmp_path):
    straight = analysed_at_tips(
        {
            "f1": [0.0, np.pi / 2, 0.0],
            "f2": [np.pi / 3, np.pi / 6, np.pi / 2],
            "f3": [2 * np.pi / 3, np.pi / 6, np.pi / 2],
        },
        "one_straight",
    )
    assert np.isinf(straight.force.extrema.max)
    info = viz.plot_surfaces(straight, tmp_path / "inf.png", step_deg=5.0, dpi=50, kinds=("force",))
    assert info.clipped["force"] > 0
    assert any("clipped" in n for n in info.notes["force"])
    clim = info.axes["force"]["heatmap"].collections[0].get_clim()
    assert np.all(np.isfinite(clim)) and clim[1] > 0


def test_plot_rejects_bad_options(s1, tmp_path):
    with pytest.raises(dexmanip.ConfigurationError, match="kinds"):
        viz.plot_surfaces(s1, tmp_path / "x.png", kinds=("speed",))
    with pytest.raises(dexmanip.InvalidDirection, match="grid step"):
        viz.plot_surfaces(s1, tmp_path / "x.png", step_deg=0.0)


def test_cli_plot(tmp_path):
    out = tmp_path / "cli.png"
    res = CliRunner().invoke(cli, ["plot", str(S1), "-o", str(out), "--step", "6", "--dpi", "40"])
    assert res.exit_code == 0, res.output
    assert Image.open(out).size == (round(15.6 * 40), round(9.6 * 40))
    assert "best axis at (alpha, beta) = (90.00, 0.00) deg" in res.output
    assert "reachable_dim = 1" in res.output
    # the output exists now: refused without --force, and never written over the grasp file
    res = CliRunner().invoke(cli, ["plot", str(S1), "-o", str(out), "--step", "6", "--dpi", "40"])
    assert res.exit_code == 2 and "the file exists; pass --force" in res.output
    grasp = tmp_path / "grasp.svg"  # a grasp file that the plot's output path names
    grasp.write_text(S1.read_text())
    res = CliRunner().invoke(cli, ["plot", str(grasp), "-o", str(grasp), "--force", "--step", "6"])
    assert res.exit_code == 2 and "it is an input of this run" in res.output
    assert grasp.read_text() == S1.read_text()
    # the grid budget: 1 deg gives 181 x 361 = 65341 points
    res = CliRunner().invoke(
        cli, ["plot", str(S1), "-o", str(tmp_path / "fine.png"), "--step", "1", "--max-grid-points", "65340"]
    )
    assert res.exit_code == 2 and "6.53e+04 grid points, over the budget of 65340" in res.output
