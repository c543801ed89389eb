"""Viewing any hand: palm-side camera framing, model colours, simplified meshes, legend, notebook."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from conftest import S1_FILE, S2_FILE

import dexmanip
from dexmanip import analyze, load_grasp, viz
from dexmanip.viz import legend, meshes, scene
from dexmanip.viz.meshes import rgba_color, simplify_mesh, with_visuals
from dexmanip.viz.scene import palm_to_object

ROOT = Path(__file__).resolve().parents[1]
SHADOW = ROOT / "models" / "grasps" / "shadow_sphere.yaml"
SHIPPED = sorted(p.stem for p in (ROOT / "models" / "grasps").glob("*.yaml"))
W, H = 1000, 700
SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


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


def camera_axes(camera: viz.Camera) -> np.ndarray:
    """Rows: the camera's right, up and forward unit vectors (three.js: up is world z projected)."""
    f = camera.target - camera.position
    f = f / np.linalg.norm(f)
    right = np.cross(f, camera.up)
    right /= np.linalg.norm(right)
    return np.array([right, np.cross(right, f), f])


def hand_geometry(result: dexmanip.GraspAnalysis) -> np.ndarray:
    """World points (n, 3) of the hand's visual geometry at the grasp, derived here.

    Pinocchio places the hand's visual geometries at the grasp; every mesh vertex, and for a primitive the
    corners of its local box.
    """
    import coal
    import pinocchio as pin

    hand = with_visuals(result.grasp.hand)
    assert hand.visual_model is not None and len(hand.visual_model.geometryObjects) > 0
    vdata = hand.visual_model.createData()
    pin.updateGeometryPlacements(hand.model, hand.model.createData(), hand.visual_model, vdata, result.q)
    pts = []
    for geom, placement in zip(hand.visual_model.geometryObjects, vdata.oMg, strict=True):
        if isinstance(geom.geometry, coal.BVHModelBase):
            local = np.asarray(geom.geometry.vertices(), float).reshape(-1, 3)
        else:
            geom.geometry.computeLocalAABB()
            lo, hi = np.asarray(geom.geometry.aabb_local.min_), np.asarray(geom.geometry.aabb_local.max_)
            local = (lo + hi) / 2 + SIGNS * (hi - lo) / 2
        pts.append(local @ np.asarray(placement.rotation).T + np.asarray(placement.translation))
    return np.vstack(pts)


def shown_points(result: dexmanip.GraspAnalysis, layer) -> np.ndarray:
    """Scene points the initial view must show: the hand's geometry, the sphere's box, the visible ellipsoids'
    boxes (from their reported drawn semi-axes and axes) and the ends of the visible arrows."""
    obj = result.grasp.obj
    p_ref = layer.p_world_reference
    pts = [hand_geometry(result), obj.position + obj.radius * SIGNS]
    pts += [p_ref + (SIGNS * e.display_semi_axes) @ e.axes.T for e in layer.ellipsoids.values() if e.visible]
    pts += [p_ref + np.outer([-1, 1], a.direction) * a.half_length for a in layer.axes.values() if a.visible]
    return np.vstack(pts) + layer.offset


BARRETT_LIKE = """<robot name="barrett_like">
  <link name="world"/>
  <link name="palm"><visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.045" length="0.08"/></geometry>
    <material name="p"><color rgba="0.8 0.8 0.85 1"/></material></visual></link>
  <joint name="mount" type="fixed"><parent link="world"/><child link="palm"/>
    <origin xyz="0.6 -0.4 0.9" rpy="1.2 0.3 2.0"/></joint>
{fingers}
</robot>"""
BARRETT_FINGER = """
  <link name="f{i}_prox"><visual><origin xyz="0 0 0.035"/><geometry><box size="0.02 0.02 0.07"/></geometry>
    <material name="g"><color rgba="0.6 0.6 0.6 1"/></material></visual></link>
  <link name="f{i}_dist"><visual><origin xyz="0 0 0.028"/><geometry><box size="0.018 0.018 0.056"/></geometry>
    <material name="d"><color rgba="0.3 0.3 0.3 1"/></material></visual></link>
  <link name="f{i}_tip"/>
  <joint name="f{i}_j1" type="revolute"><parent link="palm"/><child link="f{i}_prox"/>
    <origin xyz="{x} {y} 0.08" rpy="0 0 {yaw}"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="f{i}_j2" type="revolute"><parent link="f{i}_prox"/><child link="f{i}_dist"/>
    <origin xyz="0 0 0.07"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="f{i}_jt" type="fixed"><parent link="f{i}_dist"/><child link="f{i}_tip"/>
    <origin xyz="0 0 0.056"/></joint>"""


@pytest.fixture(scope="module")
def offset_barrett(tmp_path_factory) -> dexmanip.GraspAnalysis:
    """A three-finger hand with a big round palm (Barrett-like) mounted 1.2 m from the world origin, rotated,
    holding a ball through its three fingertips."""
    from dexmanip.contacts import Contact
    from dexmanip.objects import GraspedObject

    folder = tmp_path_factory.mktemp("barrett")
    fingers = "".join(
        BARRETT_FINGER.format(i=i, x=0.025 * np.cos(yaw), y=0.025 * np.sin(yaw), yaw=yaw)
        for i, yaw in enumerate((0.0, 2 * np.pi / 3, 4 * np.pi / 3))
    )
    (folder / "hand.urdf").write_text(BARRETT_LIKE.format(fingers=fingers))
    hand = dexmanip.load_hand(folder / "hand.urdf", fingers={f"f{i}": f"f{i}_tip" for i in range(3)})
    q = np.zeros(hand.model.nq)
    for i in range(3):
        q[hand.joint_q_index(f"f{i}_j1")], q[hand.joint_q_index(f"f{i}_j2")] = -0.5, -1.0
    tips = hand.fingertip_positions(q)
    centre = np.mean(list(tips.values()), axis=0)
    assert np.linalg.norm(centre) > 1.0  # far from the world frame's origin
    radius = float(np.mean([np.linalg.norm(p - centre) for p in tips.values()]))
    grasp = dexmanip.Grasp(
        hand=hand,
        obj=GraspedObject.sphere(radius, centre),
        contacts=[Contact(name=k, link=f"{k}_tip", p_object=p - centre) for k, p in tips.items()],
        q=q,
        name="offset_barrett",
        surface_tolerance=1.0,
    )
    return analyze(grasp)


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
@pytest.mark.parametrize("which", [*SHIPPED, "offset_barrett"])
def test_auto_camera_shows_the_whole_box_of_hand_and_object_from_the_palm_side(which, request):
    if which in SHIPPED:
        result = analyze(load_grasp(ROOT / "models" / "grasps" / f"{which}.yaml"))
    else:
        result = request.getfixturevalue(which)
    _, info = viz.scene_html(result)
    cam, layer = info.camera, info.layers[0]
    obj = result.grasp.obj
    assert obj.shape == "sphere"
    # the bounding box of the hand's drawn geometry and the ball, in scene coordinates
    pts = np.vstack([hand_geometry(result), obj.position + obj.radius * SIGNS]) + layer.offset
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    assert np.all(lo - 1e-9 <= cam.target) and np.all(cam.target <= hi + 1e-9), (cam.target, lo, hi)
    # its eight corners are in front of the camera (so the camera is outside the hand) and inside the
    # view frustum of a square window (the narrower field of view): |x|, |y| <= tan(fov / 2) depth
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    right, up, forward = camera_axes(cam)
    d = corners - cam.position
    depth, t = d @ forward, np.tan(np.radians(cam.fov_deg) / 2)
    assert np.all(depth > 0)
    assert np.all(np.abs(d @ right) <= t * depth) and np.all(np.abs(d @ up) <= t * depth)
    # not behind the hand: the camera (seen from the object) lies on the side the palm faces,
    # angle(camera - object, object - palm) < 90 deg, palm = centroid of the fingers' knuckles
    to_camera = cam.position - (obj.position + layer.offset)
    angle = np.degrees(np.arccos(to_camera @ palm_to_object(result) / np.linalg.norm(to_camera)))
    assert angle < 90.0
    # and not too far: halving the distance would push some shown point out of the view
    near = viz.Camera(cam.target + 0.5 * (cam.position - cam.target), cam.target, cam.fov_deg)
    px_near, depth_near = project(near, shown_points(result, layer), H, H)
    assert np.any((px_near < 0) | (px_near > H) | (depth_near[:, None] <= 0))


def test_shadow_view_is_not_from_behind_the_forearm(shadow):
    # the old fixed view (azimuth -120 deg) looked at the Shadow hand from its forearm's end
    old = scene.unit_vector(scene.CAMERA_ELEVATION_DEG, scene.CAMERA_AZIMUTH_DEG)
    assert old @ palm_to_object(shadow) < 0  # the bug this fixes
    direction = scene.camera_direction("auto", palm_to_object(shadow))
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
    hand = with_visuals(shadow.grasp.hand)
    assert hand.visual_model is not None
    for geom in hand.visual_model.geometryObjects:
        cmd = objects[f"/meshcat/dexmanip/shadow_sphere/hand/visuals/{geom.name}"]
        colour = cmd["object"]["materials"][0]["color"]
        assert colour == rgba_color(geom.meshColor) or abs(((colour >> 16) & 255) - round(geom.meshColor[0] * 255)) <= 1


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
    assert drawn.faces == len(mesh.faces) and 0 < drawn.drawn_faces <= meshes.MESH_FACE_BUDGET
    assert drawn.method in ("quadric", "clustering")
    page = (tmp_path / "big.html").read_text()
    (cmd,) = [c for c in scene_commands(page) if c["type"] == "set_object" and c["path"].endswith("/palm_0")]
    assert cmd["object"]["materials"][0]["color"] == 0xCC1A1A


#: (tests/test_inspire_hand.py views a real hand with a mesh over the budget: the Inspire hand's base.)
#: "A few MB": the meshcat viewer's script is ~0.9 MB and a drawn triangle ~25 bytes (3 uint32 indices and
#: ~half a float32 vertex, 18 B, in base64), so a page within TOTAL_FACE_BUDGET stays under
#: 0.9 MB + 120,000 x 25 B = 3.9 MB. (This hand's page: 2.75 MB for 75,922 triangles.)
FEW_MB = 4_000_000


def hand_meshes(page: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Vertices (n, 3) and triangles (m, 3) of every hand visual embedded in a page, by visual name."""
    out = {}
    for c in scene_commands(page):
        if c["type"] == "set_object" and "/hand/visuals/" in c["path"]:
            data = c["object"]["geometries"][0]["data"]
            v = np.frombuffer(data["attributes"]["position"]["array"].data, np.float32).reshape(-1, 3)
            f = np.frombuffer(data["index"]["array"].data, np.uint32).reshape(-1, 3)
            out[c["path"].rsplit("/", 1)[1]] = (v, f)
    return out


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
    w, h = legend.LEGEND_OPEN_MIN_SIZE
    assert f"window.innerWidth>={w}" in html and f"window.innerHeight>={h}" in html
    assert "max-width:min(30vw,380px)" in html


def grasp_screen_box(result: dexmanip.GraspAnalysis, layer, camera: viz.Camera, w: int, h: int) -> np.ndarray:
    """Pixel box (x0, y0, x1, y1) of the hand and the object in a w x h view, derived here.

    Pinocchio places the hand's visual geometries at the grasp; every mesh vertex (a primitive: the corners
    of its box) is projected; the sphere lies inside the cube of side 2r aligned with the camera's axes,
    so the projections of that cube's corners bound its disc.
    """
    import coal
    import pinocchio as pin

    hand = with_visuals(result.grasp.hand)
    assert hand.visual_model is not None and len(hand.visual_model.geometryObjects) > 0
    vdata = hand.visual_model.createData()
    pin.updateGeometryPlacements(hand.model, hand.model.createData(), hand.visual_model, vdata, result.q)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    pts = []
    for geom, placement in zip(hand.visual_model.geometryObjects, vdata.oMg, strict=True):
        if isinstance(geom.geometry, coal.BVHModelBase):
            local = np.asarray(geom.geometry.vertices(), float).reshape(-1, 3)
        else:
            geom.geometry.computeLocalAABB()
            lo, hi = np.asarray(geom.geometry.aabb_local.min_), np.asarray(geom.geometry.aabb_local.max_)
            local = (lo + hi) / 2 + signs * (hi - lo) / 2
        pts.append(local @ np.asarray(placement.rotation).T + np.asarray(placement.translation))
    f = camera.target - camera.position
    f /= np.linalg.norm(f)
    right = np.cross(f, camera.up)
    right /= np.linalg.norm(right)
    axes = np.array([right, np.cross(right, f), f])
    obj = result.grasp.obj
    pts.append(obj.position + obj.radius * signs @ axes)
    px, depth = project(camera, np.vstack(pts) + layer.offset, w, h)
    assert np.all(depth > 0)
    return np.concatenate([px.min(axis=0), px.max(axis=0)])


def legend_rectangle(page: Path, tmp_path: Path, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """Screenshot of ``page`` and the legend's pixel box (x0, y0, x1, y1) in it.

    The box is where the screenshot differs from one of the same page without the legend (SwiftShader
    renders the same scene to the same pixels; the legend is the only difference).
    """
    from PIL import Image

    from dexmanip.viz.browser import screenshot

    text = page.read_text()
    bare = re.sub(r'<details id="dexmanip-legend".*?</details>', "", text, count=1, flags=re.S)
    assert bare != text
    (tmp_path / "bare.html").write_text(bare)
    shot = np.asarray(Image.open(screenshot(page, tmp_path / "page.png", width=w, height=h)).convert("RGB"), int)
    scene = np.asarray(
        Image.open(screenshot(tmp_path / "bare.html", tmp_path / "bare.png", width=w, height=h)).convert("RGB"), int
    )
    ys, xs = np.nonzero(np.abs(shot - scene).sum(axis=2) > 0)
    assert len(xs) > 0, "no legend in the screenshot"
    return shot, np.array([xs.min(), ys.min(), xs.max(), ys.max()])


@pytest.mark.parametrize(
    ("grasps", "w", "h", "opens"),
    [
        # S1 alone at 1280 x 800 (>= LEGEND_OPEN_MIN_SIZE): there is room left of the grasp, the legend opens
        pytest.param(("s1",), 1280, 800, True, id="s1-1280x800-open"),
        # S1 and S2 side by side at 1200 x 910: open, the legend (x <= 379, y <= 397 px) would reach over
        # paper_s1's hand and force ellipsoid (from x = 330, y = 372 px), so it stays collapsed. (Headless
        # Chromium lays the page out 143 px shorter than the window while loading: 1200 x 767 here, enough
        # for the legend's former size-only rule to open it over the grasp.)
        pytest.param(("s1", "s2"), 1200, 910, False, id="s1+s2-1200x910-collapsed"),
    ],
)
def test_legend_does_not_cover_the_object(grasps, w, h, opens, s1, tmp_path):
    from dexmanip.viz.browser import find_chromium

    if find_chromium() is None:
        pytest.skip("Chromium is not installed")
    results = [s1 if g == "s1" else analyze(load_grasp(S2_FILE)) for g in grasps]
    out = tmp_path / "scene.html"
    info = viz.export_html(results, out)
    img, (lx0, ly0, lx1, ly1) = legend_rectangle(out, tmp_path, w, h)
    # the legend's initial state, told by its height: the summary line alone is ~20 px tall, open it lists
    # a colour key and three ellipsoid lines per grasp
    assert (lx0, ly0) == (6, 6)  # position:fixed; left:6px; top:6px
    assert (ly1 - ly0 > 150) if opens else (ly1 - ly0 < 30), f"legend box {(lx0, ly0, lx1, ly1)}"
    if opens:  # dark text on the near-white panel
        panel = img[ly0:ly1, lx0:lx1].reshape(-1, 3)
        assert (panel.sum(axis=1) < 200).mean() > 0.02
    boxes = np.array([grasp_screen_box(r, g, info.camera, w, h) for r, g in zip(results, info.layers, strict=True)])
    gx0, gy0 = boxes[:, 0].min(), boxes[:, 1].min()
    assert 0 < gx0 and 0 < gy0 and boxes[:, 2].max() < w and boxes[:, 3].max() < h  # the grasps are in view
    # the legend, in its initial state, does not overlap the hands' and objects' projected box
    assert lx1 < gx0 or ly1 < gy0, f"legend {(lx0, ly0, lx1, ly1)} overlaps the grasps' box from {(gx0, gy0)}"


def test_notebook_repr_embeds_the_standalone_scene(s1):
    scene = viz.notebook(s1, height_px=400)
    out = scene._repr_html_()
    assert out.startswith("<iframe srcdoc=") and "height:400px" in out
    assert "MeshCat.Viewer" in out and "dexmanip-legend" in out
    assert "<script" not in out.split('srcdoc="', 1)[1].split('"', 1)[0]  # escaped inside the attribute
    assert scene.size_bytes == len(scene.page.encode()) > 100_000
    assert "paper_s1" in repr(scene)
