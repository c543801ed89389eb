"""Viewing any hand: palm-side camera framing, model colours, simplified meshes, legend, notebook."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from conftest import S1_FILE

import dexmanip
from dexmanip import analyze, load_grasp, viz
from dexmanip.viz.meshcat_view import _content_points, _hand_points, palm_to_object, simplify_mesh

ROOT = Path(__file__).resolve().parents[1]
SHADOW = ROOT / "models" / "grasps" / "shadow_sphere.yaml"
W, H = 1000, 700


def scene_commands(page: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def project(camera: viz.Camera, points: np.ndarray, w: int = W, h: int = H) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (x right, y down) and depths of points, three.js PerspectiveCamera, w x h window."""
    f = camera.target - camera.position
    f = f / np.linalg.norm(f)
    right = np.cross(f, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    d = np.atleast_2d(points) - camera.position
    focal = (h / 2) / np.tan(np.radians(camera.fov_deg) / 2)
    depth = d @ f
    return np.column_stack([w / 2 + focal * (d @ right) / depth, h / 2 - focal * (d @ up) / depth]), depth


@pytest.fixture(scope="module")
def s1() -> dexmanip.GraspAnalysis:
    return analyze(load_grasp(S1_FILE))


@pytest.fixture(scope="module")
def shadow() -> dexmanip.GraspAnalysis:
    if not SHADOW.exists():
        pytest.skip("models/grasps/shadow_sphere.yaml (Menagerie Shadow hand) is not in this checkout")
    return analyze(load_grasp(SHADOW))


@pytest.fixture(scope="module")
def shadow_scene(shadow):
    return viz.scene_html(shadow)


# ------------------------------------------------------------------ camera
@pytest.mark.parametrize("which", ["s1", "shadow"])
def test_auto_camera_frames_object_and_fingertips_from_the_palm_side(which, request):
    result = request.getfixturevalue(which)
    _, info = viz.scene_html(result)
    cam, layer = info.camera, info.layers[0]
    obj = result.grasp.obj
    tips = np.array([c.p_world for c in result.contacts]) + layer.offset
    hand = _hand_points(result) + layer.offset
    framed = np.vstack([obj.position + layer.offset, tips, hand])
    px, depth = project(cam, framed, H, H)  # a square window: the narrower field of view
    assert np.all(depth > 0)
    assert np.all((px >= 0) & (px <= H)), "a hand point, fingertip or the object centre is out of view"
    # the object's whole silhouette is in view as well
    right = np.cross(cam.target - cam.position, cam.up)
    right /= np.linalg.norm(right)
    rim, _ = project(cam, obj.position + layer.offset + np.outer([-1, 1], right) * obj.radius, H, H)
    assert np.all((rim >= 0) & (rim <= H))
    # not behind the hand: the camera (seen from the object) lies on the side the palm faces,
    # angle(camera - object, object - palm) < 90 deg, palm = centroid of the fingers' knuckles
    to_camera = cam.position - (obj.position + layer.offset)
    palm_dir = palm_to_object(result)
    angle = np.degrees(np.arccos(to_camera @ palm_dir / np.linalg.norm(to_camera)))
    assert angle < 90.0
    # and not too far: halving the distance would push some framed point out of the view
    near = viz.Camera(cam.target + 0.5 * (cam.position - cam.target), cam.target, cam.fov_deg)
    px_near, depth_near = project(near, _content_points(result, info.fraction) + layer.offset, H, H)
    assert np.any((px_near < 0) | (px_near > H) | (depth_near[:, None] <= 0))


def test_shadow_view_is_not_from_behind_the_forearm(shadow):
    # the old fixed view (azimuth -120 deg) looked at the Shadow hand from its forearm's end
    old = viz.meshcat_view._unit(viz.meshcat_view.CAMERA_ELEVATION_DEG, viz.meshcat_view.CAMERA_AZIMUTH_DEG)
    assert old @ palm_to_object(shadow) < 0  # the bug this fixes
    direction = viz.meshcat_view.camera_direction("auto", palm_to_object(shadow))
    assert direction @ palm_to_object(shadow) > np.cos(np.radians(75.0))


def test_camera_presets_and_errors(s1):
    dirs = {}
    for preset in viz.CAMERA_PRESETS:
        _, info = viz.scene_html(s1, camera=preset)
        assert info.camera_preset == preset
        d = info.camera.position - info.camera.target
        dirs[preset] = d / np.linalg.norm(d)
        assert abs(info.layout_axis @ dirs[preset]) < 1e-9  # the layout runs across the view
    assert dirs["top"][2] > 0.95 and abs(dirs["front"][1] + np.cos(np.radians(15))) < 1e-9
    assert dirs["side"][0] == pytest.approx(np.cos(np.radians(15)))
    assert dirs["palm"] @ palm_to_object(s1) > np.cos(np.radians(20.0))
    with pytest.raises(dexmanip.ConfigurationError, match=r"unknown camera preset 'back'.*auto, palm, top"):
        viz.scene_html(s1, camera="back")


# ------------------------------------------------------------------ colours
def test_hand_meshes_carry_the_model_colours(s1):
    page, _ = viz.scene_html(s1)
    objects = {c["path"]: c for c in scene_commands(page) if c["type"] == "set_object"}
    visuals = dexmanip.load_hand("three_finger", load_visuals=True).visual_model.geometryObjects
    seen = set()
    for geom in visuals:
        cmd = objects[f"/meshcat/dexmanip/paper_s1/hand/visuals/{geom.name}"]
        colour = cmd["object"]["materials"][0]["color"]
        rgb = np.array([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255])
        np.testing.assert_allclose(rgb, np.asarray(geom.meshColor)[:3] * 255, atol=1.01)
        seen.add(colour)
    assert len(seen) >= 3 and 0xFFFFFF not in seen and 0xE5E5E5 not in seen  # coloured, not plain white


def test_shadow_mjcf_geoms_carry_their_rgba(shadow_scene, shadow):
    page, _ = shadow_scene
    objects = {c["path"]: c for c in scene_commands(page) if c["type"] == "set_object"}
    hand = viz.meshcat_view._with_visuals(shadow.grasp.hand)
    assert hand.visual_model is not None
    for geom in hand.visual_model.geometryObjects:
        cmd = objects[f"/meshcat/dexmanip/shadow_sphere/hand/visuals/{geom.name}"]
        colour = cmd["object"]["materials"][0]["color"]
        assert (
            colour == viz.meshcat_view._rgba_color(geom.meshColor)
            or abs(((colour >> 16) & 255) - round(geom.meshColor[0] * 255)) <= 1
        )


# ------------------------------------------------------------------ big meshes
def test_huge_mesh_is_simplified_under_the_budget(tmp_path):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=7, radius=0.02)  # 327,680 faces
    assert len(mesh.faces) >= 200_000
    (tmp_path / "big.stl").write_bytes(mesh.export(file_type="stl"))
    (tmp_path / "hand.urdf").write_text(
        """<robot name="big">
  <link name="palm"><visual><geometry><mesh filename="big.stl"/></geometry>
    <material name="red"><color rgba="0.8 0.1 0.1 1"/></material></visual></link>
  <link name="l1"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/><origin xyz="0 0 0.03"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="tip"/><origin xyz="0 0 0.04"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""
    )
    hand = dexmanip.load_hand(tmp_path / "hand.urdf", fingers={"f": "tip"})
    from dexmanip.contacts import Contact
    from dexmanip.objects import GraspedObject

    grasp = dexmanip.Grasp(
        hand=hand,
        obj=GraspedObject.sphere(0.01, np.array([0.0, 0.0, 0.08])),
        contacts=[Contact(name="c", link="tip", p_object=np.array([0.0, 0.0, -0.01]))],
        q=np.zeros(hand.model.nq),
        name="big",
        surface_tolerance=1.0,
    )
    info = viz.export_html(analyze(grasp), tmp_path / "big.html")
    size = (tmp_path / "big.html").stat().st_size
    assert info.size_bytes == size
    assert size < 3_000_000  # the raw STL alone is 16 MB
    (drawn,) = info.meshes
    assert drawn.faces == len(mesh.faces) and 0 < drawn.drawn_faces <= viz.meshcat_view.MESH_FACE_BUDGET
    assert drawn.method in ("quadric", "clustering")
    page = (tmp_path / "big.html").read_text()
    (cmd,) = [c for c in scene_commands(page) if c["type"] == "set_object" and c["path"].endswith("/palm_0")]
    assert cmd["object"]["materials"][0]["color"] == 0xCC1A1A


def test_simplify_mesh_keeps_the_shape():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=6, radius=1.0)  # 81,920 faces
    v, f, method = simplify_mesh(sphere.vertices, sphere.faces, 5000)
    assert method and 500 < len(f) <= 5000 and f.max() < len(v)
    r = np.linalg.norm(v, axis=1)
    assert np.all(np.abs(r - 1.0) < 0.1)  # still a unit sphere
    _, f2, m2 = simplify_mesh(sphere.vertices, sphere.faces, 10**6)
    assert m2 == "" and len(f2) == len(sphere.faces)


# ------------------------------------------------------------------ legend, notebook
def test_legend_is_collapsible_and_collapsed_on_small_windows(s1):
    html = viz.scene_html(s1)[1].overlay_html()
    assert html.startswith('<details id="dexmanip-legend"') and "<summary" in html
    assert " open" not in html.split(">", 1)[0]  # collapsed at first
    w, h = viz.meshcat_view.LEGEND_OPEN_MIN_SIZE
    assert f"window.innerWidth>={w}" in html and f"window.innerHeight>={h}" in html
    assert "max-width:min(30vw,380px)" in html


def test_legend_does_not_cover_the_object(s1, tmp_path):
    from PIL import Image

    from dexmanip.viz.browser import find_chromium, screenshot

    if find_chromium() is None:
        pytest.skip("Chromium is not installed")
    w, h = viz.meshcat_view.LEGEND_OPEN_MIN_SIZE[0] + 80, viz.meshcat_view.LEGEND_OPEN_MIN_SIZE[1] + 40
    out = tmp_path / "s1.html"
    info = viz.export_html(s1, out)
    img = np.asarray(Image.open(screenshot(out, tmp_path / "s1.png", width=w, height=h)).convert("RGB"), int)
    (centre,), _ = project(info.camera, info.layers[0].p_scene_reference + np.zeros(3), w, h)
    x, y = round(float(centre[0])), round(float(centre[1]))
    patch = img[y - 3 : y + 4, x - 3 : x + 4].reshape(-1, 3)
    # the legend is open at this size (its text is dark on white, top left)...
    corner = img[10:60, 10:200].reshape(-1, 3)
    assert (corner.sum(axis=1) < 200).mean() > 0.02
    # ...and the object centre still shows the scene: not the legend's near-white panel
    assert not np.all(patch.min(axis=1) > 235)
    legend_right = 6 + min(0.30 * w, 380) + 14
    assert x > legend_right


def test_notebook_repr_embeds_the_standalone_scene(s1):
    scene = viz.notebook(s1, height_px=400)
    out = scene._repr_html_()
    assert out.startswith("<iframe srcdoc=") and "height:400px" in out
    assert "MeshCat.Viewer" in out and "dexmanip-legend" in out
    assert "<script" not in out.split('srcdoc="', 1)[1].split('"', 1)[0]  # escaped inside the attribute
    assert scene.size_bytes == len(scene.page.encode()) > 100_000
    assert "paper_s1" in repr(scene)
