"""The S1 scene really renders in a browser: headless Chromium screenshots, checked pixel by pixel.

The camera is known (``SceneInfo.camera``), so the test projects the object, the ellipsoids and the
reference point with its own pinhole model and looks for each layer's colour where it must appear (and
not where it must not). The legend (top left) carries colour swatches too, so every check stays in the
scene's part of the image, away from it.
"""

from __future__ import annotations

import colorsys
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import S1_FILE
from PIL import Image

from dexmanip import analyze, load_grasp, viz
from dexmanip.viz.browser import find_chromium, screenshot

S1 = S1_FILE
W, H = 1000, 700
CHROMIUM = find_chromium()

if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError(
        "CI must run the browser tests, but Chromium is missing: scripts/install_browser.sh should have "
        "installed /usr/bin/chromium (see scripts/test.sh)"
    )
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (/usr/bin/chromium missing; run scripts/install_browser.sh as root)",
)


@pytest.fixture(scope="module")
def s1():
    return analyze(load_grasp(S1))


def project(camera: viz.Camera, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates (x right, y down) of scene points, three.js PerspectiveCamera, W x H window."""
    f = camera.target - camera.position
    f = f / np.linalg.norm(f)
    right = np.cross(f, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    d = np.atleast_2d(points) - camera.position
    focal = (H / 2) / np.tan(np.radians(camera.fov_deg) / 2)
    depth = d @ f
    return np.column_stack([W / 2 + focal * (d @ right) / depth, H / 2 - focal * (d @ up) / depth])


def hue_mask(rgb: np.ndarray, colour: int, *, min_sat: float, tol_deg: float = 16.0) -> np.ndarray:
    """Pixels whose hue is within ``tol_deg`` of ``colour``'s, with saturation >= min_sat, not dark."""
    import matplotlib.colors as mc

    hsv = mc.rgb_to_hsv(rgb.astype(float) / 255.0)
    target = colorsys.rgb_to_hsv(((colour >> 16) & 255) / 255, ((colour >> 8) & 255) / 255, (colour & 255) / 255)
    dh = np.abs((hsv[..., 0] - target[0] + 0.5) % 1.0 - 0.5) * 360.0
    return (dh < tol_deg) & (hsv[..., 1] >= min_sat) & (hsv[..., 2] > 0.25)


def window(mask: np.ndarray, centre: np.ndarray, half_w: int, half_h: int) -> np.ndarray:
    x, y = round(float(centre[0])), round(float(centre[1]))
    return mask[max(y - half_h, 0) : y + half_h + 1, max(x - half_w, 0) : x + half_w + 1]


def check_rendered_scene(png: Path, info: viz.SceneInfo) -> None:
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (H, W, 3)
    layer = info.layers[0]
    cam = info.camera
    p = layer.p_scene_reference
    radius = layer.object_size
    right = np.cross(cam.target - cam.position, cam.up)
    right /= np.linalg.norm(right)
    centre = project(cam, p)[0]
    r_px = np.linalg.norm(project(cam, p + radius * right)[0] - centre)
    # the grasp is in the middle of the view: the camera looks at the middle of the box of the hand, the ball
    # and the ellipsoids, and S1's hand is not symmetric about the ball's vertical (three fingers), so the
    # reference point (the ball's centre) lies a little off the view's centre
    assert 60 < r_px < 250 and abs(centre[0] - W / 2) < 0.05 * W

    # not blank: the scene region holds many different colours, and far corners are background
    scene = img[:, int(0.4 * W) :]
    assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 500
    assert scene.std() > 20
    corner = img[-10:, -10:].reshape(-1, 3).astype(float)
    assert np.all(corner.min(axis=0) > 200) and np.ptp(corner, axis=0).max() < 12  # light, flat background

    # the object: its translucent green fills the projected disc around the reference point
    green = hue_mask(img, viz.OBJECT_COLOR, min_sat=0.12)
    yy, xx = np.mgrid[0:H, 0:W]
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 < (0.85 * r_px) ** 2
    outside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 > (1.6 * r_px) ** 2
    assert green[inside].sum() > 0.15 * inside.sum()
    assert green[outside & (xx > 0.4 * W)].sum() < 0.01 * green[inside].sum()

    # the velocity ellipsoid: red above the sphere, on the vertical through the reference point
    vel = layer.ellipsoids["velocity"]
    top = vel.display_semi_axes[0]  # along the vertical axis for S1
    red = hue_mask(img, viz.VELOCITY_COLOR, min_sat=0.6)
    above = project(cam, p + np.array([0.0, 0.0, (radius + top) / 2.0]))[0]
    assert window(red, above, 4, 8).mean() > 0.6
    _, xs = np.nonzero(red[:, int(0.4 * W) :])
    assert abs(xs.mean() + int(0.4 * W) - centre[0]) < 15  # symmetric about that vertical
    assert red[:, int(0.8 * W) :].sum() == 0  # nothing red far to the right

    # the force ellipsoid (wireframe): purple in the ring between the sphere and the ellipsoid's rim
    force = layer.ellipsoids["force"]
    rim = float(force.display_semi_axes[1])  # horizontal semi-axis for S1
    assert radius < rim
    purple = hue_mask(img, viz.FORCE_COLOR, min_sat=0.35)
    for side in (-1.0, 1.0):
        ring = project(cam, p + side * 0.5 * (radius + rim) * right + np.array([0.0, 0.0, 0.25 * radius]))[0]
        assert window(purple, ring, 6, 14).sum() >= 8, f"no force-ellipsoid pixels at {ring}"
    beyond = project(cam, p + np.array([0.0, 0.0, 1.0]) * force.display_semi_axes[0] * 1.6)[0]
    assert window(purple, beyond, 20, 4).sum() == 0  # nothing purple above the ellipsoid (nor arrows)

    # the angular layer starts hidden: no cyan in the scene, neither its ellipsoid nor its arrows (a few
    # anti-aliased pixels where the blue fingers cross the green ball have a cyan hue; S1's arrows, when
    # drawn, were some 800 pixels)
    cyan = hue_mask(img, viz.ANGULAR_COLOR, min_sat=0.35)
    assert cyan[:, int(0.4 * W) :].sum() < 20


def test_static_html_renders_in_chromium(s1, tmp_path):
    html = tmp_path / "paper_s1.html"
    info = viz.export_html(s1, html)
    png = screenshot(html, tmp_path / "static.png", width=W, height=H)
    check_rendered_scene(png, info)


def test_live_server_renders_in_chromium(s1, tmp_path):
    view = viz.show(s1, open_browser=False)
    try:
        png = screenshot(view.url, tmp_path / "live.png", width=W, height=H)
        check_rendered_scene(png, view.scene)
    finally:
        view.close()


def test_screenshot_reports_a_failure(tmp_path):
    with pytest.raises(viz.VisualizationError, match="Chromium"):
        screenshot(tmp_path / "page.html", tmp_path / "x.png", chromium=str(tmp_path / "no-chromium"))
