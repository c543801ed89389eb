"""The meshcat scene: layers, colours, display scales, degenerate ellipsoids, layout, server, CLI."""

from __future__ import annotations

import base64
import itertools
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from click.testing import CliRunner
from conftest import R_OBJECT, S1_FILE, S2_FILE, grasp_at_tips

import dexmanip
from dexmanip import analyze, load_grasp, viz
from dexmanip.cli import cli
from dexmanip.grasp import Grasp
from dexmanip.hand import Hand
from dexmanip.objects import GraspedObject
from dexmanip.viz.scene import (
    CLIP_FACTOR,
    ENCLOSING_OPACITY,
    FLAT_FRACTION,
    EllipsoidDisplay,
    ellipsoid_display,
    ellipsoid_norm,
    keep_object_visible,
    object_surface,
)

S1, S2 = S1_FILE, S2_FILE


@pytest.fixture(scope="module")
def s1() -> dexmanip.GraspAnalysis:
    return analyze(load_grasp(S1))


@pytest.fixture(scope="module")
def s2() -> dexmanip.GraspAnalysis:
    return analyze(load_grasp(S2))


@pytest.fixture(scope="module")
def degenerate() -> dexmanip.GraspAnalysis:
    """Finger 1 stretched straight up (its tip moves only radially): M_f is infinite off the x axis."""
    joints = {
        "f1": [0.0, np.pi / 2, 0.0],
        "f2": [np.pi / 3, np.pi / 6, np.pi / 2],
        "f3": [2 * np.pi / 3, np.pi / 6, np.pi / 2],
    }
    return analyze(grasp_at_tips(dexmanip.load_hand("three_finger"), joints, "one_finger_straight"))


def scene_commands(page: str) -> list[dict]:
    """Every meshcat command embedded in a static page, decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def by_path(commands: list[dict], kind: str) -> dict[str, dict]:
    return {c["path"]: c for c in commands if c["type"] == kind}


def hex_color(c: int) -> tuple[int, int, int]:
    return (c >> 16) & 255, (c >> 8) & 255, c & 255


# ------------------------------------------------------------------ colours
def test_every_layer_is_drawn_in_its_colour_and_the_legend_shows_it(s1):
    page, _ = viz.scene_html(s1)
    objects = by_path(scene_commands(page), "set_object")
    g = "/meshcat/dexmanip/paper_s1"

    def colour(path: str) -> int:
        return objects[path]["object"]["materials"][0]["color"]

    assert colour(f"{g}/object") == viz.COLORS["object"] == viz.OBJECT_COLOR
    assert colour(f"{g}/reference") == viz.COLORS["reference"] == viz.REFERENCE_COLOR
    for i in (1, 2, 3):
        assert colour(f"{g}/contacts/c{i}/marker") == colour(f"{g}/contacts/c{i}/normal") == viz.CONTACT_COLOR
    for kind, constant in (
        ("velocity", viz.VELOCITY_COLOR),
        ("force", viz.FORCE_COLOR),
        ("angular", viz.ANGULAR_COLOR),
    ):
        assert colour(f"{g}/ellipsoids/{kind}") == viz.COLORS[kind] == constant
        assert colour(f"{g}/axes/{kind}_max/shaft") == constant  # the best axis in the metric's colour
        worst = colour(f"{g}/axes/{kind}_min/shaft")  # the worst axis: the same hue, paler
        assert worst != constant
        assert all(((worst >> s) & 255) >= ((constant >> s) & 255) for s in (0, 8, 16))
        assert f"background:#{constant:06x}" in page  # a legend swatch
    # the layers stay apart: every two drawn colours differ by more than 120 in RGB
    rgb = np.array([hex_color(c) for c in viz.COLORS.values()], float)
    assert min(np.linalg.norm(a - b) for i, a in enumerate(rgb) for b in rgb[i + 1 :]) > 120


# ------------------------------------------------------------------ static scene
def test_static_html_has_every_named_layer(s1, tmp_path):
    out = tmp_path / "s1.html"
    info = viz.export_html(s1, out)
    page = out.read_text()
    assert page.lstrip().lower().startswith("<!doctype html>")
    assert "MeshCat.Viewer" in page and "viewer.connect" not in page  # standalone: no server
    assert "dexmanip-legend" in page and "display scale" in page
    objects = by_path(scene_commands(page), "set_object")
    g = "/meshcat/dexmanip/paper_s1"
    expected = [
        f"{g}/object",
        f"{g}/reference",
        f"{g}/ellipsoids/velocity",
        f"{g}/ellipsoids/force",
        f"{g}/ellipsoids/angular",
        *(f"{g}/contacts/c{i}/marker" for i in (1, 2, 3)),
        *(f"{g}/axes/{k}_{w}/shaft" for k in ("velocity", "force", "angular") for w in ("max", "min")),
    ]
    for path in expected:
        assert path in objects, path
    hand = [p for p in objects if p.startswith(f"{g}/hand/visuals/")]
    assert s1.grasp.hand.visual_model is None  # the analysis loaded no meshes; the viewer loads them
    assert len(hand) == len(dexmanip.load_hand("three_finger", load_visuals=True).visual_model.geometryObjects) == 22
    layer = info.layer("paper_s1")
    assert layer.paths["ellipsoids/velocity"] == "dexmanip/paper_s1/ellipsoids/velocity"


def test_ellipsoids_drawn_with_their_colour_axes_and_stated_scale(s1):
    page, info = viz.scene_html(s1)
    commands = scene_commands(page)
    objects = by_path(commands, "set_object")
    transforms = by_path(commands, "set_transform")
    layer = info.layers[0]
    target = viz.ELLIPSOID_FRACTION * R_OBJECT  # longest semi-axis drawn 1.5 object radii = 30 mm
    for kind, colour in (("velocity", viz.VELOCITY_COLOR), ("force", viz.FORCE_COLOR)):
        path = f"/meshcat/dexmanip/paper_s1/ellipsoids/{kind}"
        obj = objects[path]["object"]
        assert obj["materials"][0]["color"] == colour
        radii = np.diag(np.array(obj["object"]["matrix"]).reshape(4, 4))[:3]
        summary = s1.summary(kind)
        np.testing.assert_allclose(radii.max(), target, rtol=1e-12)
        np.testing.assert_allclose(radii, summary.ellipsoid.semi_axes * target / summary.ellipsoid.semi_axes[0])
        el = layer.ellipsoids[kind]
        np.testing.assert_allclose(el.scale, target / summary.ellipsoid.semi_axes[0])
        # the node's transform puts the local axes on the principal axes, at the reference point
        T = np.array(transforms[path]["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(T[:3, 3], s1.p_world_reference, atol=1e-12)
        local_x = T[:3, 0]  # longest semi-axis first: the vertical axis for S1
        assert abs(abs(local_x @ summary.extrema.max_axis) - 1.0) < 1e-9
    assert objects["/meshcat/dexmanip/paper_s1/object"]["object"]["materials"][0]["color"] == viz.OBJECT_COLOR
    # S1's velocity ellipsoid: 14.17 mm x 3.25 mm, i.e. drawn 2.117 times larger
    assert layer.ellipsoids["velocity"].scale == pytest.approx(0.030 / np.sqrt(2.0080093658915346e-4), rel=1e-6)
    legend = "\n".join(info.legend_lines())
    assert "drawn x2.117" in legend and "1.5 x the object's size" in legend


def test_angular_ellipsoid_of_s1_is_flat_and_hidden(s1):
    page, info = viz.scene_html(s1)
    el = info.layers[0].ellipsoids["angular"]
    assert el.flat == (1, 2) and not el.visible  # M_w reachable only along z
    np.testing.assert_allclose(el.display_semi_axes[1:], FLAT_FRACTION * 0.030)
    hidden = [
        c
        for c in scene_commands(page)
        if c["type"] == "set_property" and c["path"].endswith("ellipsoids/angular") and c["property"] == "visible"
    ]
    assert hidden and hidden[-1]["value"] is False
    assert "2 zero semi-axes drawn flat" in "\n".join(info.legend_lines())


def hidden_paths(page: str) -> set[str]:
    """Paths whose last ``visible`` property in the page is False."""
    last = {
        c["path"]: c["value"]
        for c in scene_commands(page)
        if c["type"] == "set_property" and c["property"] == "visible"
    }
    return {path for path, value in last.items() if value is False}


def test_a_layer_hidden_at_first_draws_nothing(s1):
    # the angular layer starts hidden: every object drawn for it (the ellipsoid, both arrows' shafts and heads)
    # sits under a node that is hidden, and the other metrics' arrows are shown
    page, info = viz.scene_html(s1)
    hidden = hidden_paths(page)
    drawn = {c["path"] for c in scene_commands(page) if c["type"] == "set_object"}
    g = "/meshcat/dexmanip/paper_s1"
    angular = {p for p in drawn if p.startswith((f"{g}/ellipsoids/angular", f"{g}/axes/angular_"))}
    assert len(angular) == 7  # the ellipsoid, and a shaft and two heads per arrow
    for path in angular:
        ancestors = {path.rsplit("/", i)[0] for i in range(path.count("/"))}
        assert ancestors & hidden, f"{path} is drawn although the angular layer starts hidden"
    for kind in ("velocity", "force"):
        for which in ("max", "min"):
            assert f"{g}/axes/{kind}_{which}" not in hidden
            assert info.layers[0].axes[f"{kind}_{which}"].visible
    assert not any(a.visible for k, a in info.layers[0].axes.items() if k.startswith("angular"))
    # the legend still gives the angular metric's best axis (M_w = 1/3 along z)
    assert "M_w max = 0.3333 along (alpha, beta) = (90.0, 0.0) deg" in "\n".join(info.legend_lines())


def ellipsoid_material(page: str, kind: str) -> dict:
    """The material S1's ``kind`` ellipsoid is drawn with in a page."""
    objects = by_path(scene_commands(page), "set_object")
    return objects[f"/meshcat/dexmanip/paper_s1/ellipsoids/{kind}"]["object"]["materials"][0]


def test_an_ellipsoid_that_would_hide_the_object_is_drawn_translucent(s1):
    r = s1.grasp.obj.radius  # 20 mm
    # default scale: S1's velocity ellipsoid (30 x 6.9 x 6.9 mm) sticks out of the ball only along z, and the
    # ball out of it sideways: drawn opaque
    page, info = viz.scene_html(s1)
    vel = info.layers[0].ellipsoids["velocity"]
    np.testing.assert_allclose(vel.display_semi_axes, [0.030, 0.0068850, 0.0068850], rtol=1e-4)
    assert not vel.encloses_object and vel.opacity == 1.0 == ellipsoid_material(page, "velocity")["opacity"]
    # --scale 10: 200 x 45.9 x 45.9 mm about the ball's centre, every point of the ball inside: it would hide
    # the ball, drawn translucent (the force ellipsoid, a wireframe, and the flat angular one are unchanged)
    page, info = viz.scene_html(s1, fraction=10.0)
    layer = info.layers[0]
    vel = layer.ellipsoids["velocity"]
    np.testing.assert_allclose(vel.display_semi_axes, [0.200, 0.045900, 0.045900], rtol=1e-4)
    assert vel.display_semi_axes.min() > 2 * r
    assert vel.encloses_object and vel.opacity == ENCLOSING_OPACITY < 1.0
    mat = ellipsoid_material(page, "velocity")
    assert mat["opacity"] == ENCLOSING_OPACITY and mat["transparent"] is True
    assert "translucent (0.4): it encloses the object" in vel.describe()
    force, angular = layer.ellipsoids["force"], layer.ellipsoids["angular"]
    assert force.display_semi_axes.min() > r and not force.encloses_object
    assert ellipsoid_material(page, "force")["wireframe"] is True and ellipsoid_material(page, "force")["opacity"] == 1
    assert angular.display_semi_axes.min() < r and not angular.encloses_object  # flat: 4 mm thick
    assert ellipsoid_material(page, "angular")["opacity"] == 0.6


def test_enclosing_is_told_by_the_objects_surface():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    box = GraspedObject("box", np.array([0.1, 0.0, 0.0]), R, size=np.array([0.02, 0.04, 0.06]))
    cylinder = GraspedObject("cylinder", np.zeros(3), np.eye(3), radius=0.01, length=0.04)
    sphere = GraspedObject("sphere", np.zeros(3), np.eye(3), radius=0.01)

    def ball(radius: float, kind: str = "velocity") -> EllipsoidDisplay:
        return ellipsoid_display(kind, np.eye(3), np.ones(3), radius, "x")

    # the box's corners lie sqrt(0.01^2 + 0.02^2 + 0.03^2) = 37.4 mm from its centre
    corner = float(np.sqrt(0.01**2 + 0.02**2 + 0.03**2))
    assert ellipsoid_norm(ball(1.0), box.position, object_surface(box)).max() == pytest.approx(corner)
    assert not keep_object_visible(ball(0.035), box.position, box).encloses_object  # the corners stick out
    assert keep_object_visible(ball(0.036), box.position, box).opacity == ENCLOSING_OPACITY  # 4 % out: hides it
    assert keep_object_visible(ball(0.0375), box.position, box).encloses_object
    # the cylinder's rims: sqrt(0.01^2 + 0.02^2) = 22.4 mm out; the sphere's surface: 10 mm
    assert not keep_object_visible(ball(0.021), np.zeros(3), cylinder).encloses_object
    assert keep_object_visible(ball(0.0225), np.zeros(3), cylinder).encloses_object
    assert not keep_object_visible(ball(0.0095), np.zeros(3), sphere).encloses_object
    assert keep_object_visible(ball(0.0100), np.zeros(3), sphere).encloses_object
    # off centre, the same ball leaves part of the sphere out; a wireframe never hides it
    assert not keep_object_visible(ball(0.0100), np.array([0.002, 0.0, 0.0]), sphere).encloses_object
    assert keep_object_visible(ball(1.0, "force"), np.zeros(3), sphere).opacity == 1.0


def test_zero_and_infinite_semi_axes_are_flat_and_clipped():
    el = ellipsoid_display("force", np.eye(3), np.array([np.inf, 2.0, 0.0]), 0.03, "x")
    assert el.clipped == (0,) and el.flat == (2,)
    np.testing.assert_allclose(el.display_semi_axes, [CLIP_FACTOR * 0.03, 0.03, FLAT_FRACTION * 0.03])
    assert el.scale == pytest.approx(0.015)
    assert "1 infinite semi-axis clipped" in el.describe() and "1 zero semi-axis drawn flat" in el.describe()
    # a left-handed set of axes is turned into a rotation
    flipped = ellipsoid_display("velocity", np.diag([1.0, 1.0, -1.0]), np.ones(3), 0.03, "x")
    assert np.linalg.det(flipped.axes) == pytest.approx(1.0)


def test_degenerate_grasp_draws_clipped_force_ellipsoid(degenerate):
    page, info = viz.scene_html(degenerate)
    el = info.layers[0].ellipsoids["force"]
    assert np.isinf(el.semi_axes).sum() == 2 and len(el.clipped) == 2
    # the one finite semi-axis is drawn the display target (1.5 object sizes), the infinite ones 1.25 times that
    target = viz.ELLIPSOID_FRACTION * info.layers[0].object_size
    finite = [i for i in range(3) if i not in el.clipped]
    assert len(finite) == 1
    assert el.display_semi_axes[finite[0]] == pytest.approx(target, rel=1e-12)
    np.testing.assert_allclose(el.display_semi_axes[list(el.clipped)], CLIP_FACTOR * target, rtol=1e-12)
    assert el.scale == pytest.approx(target / el.semi_axes[finite[0]], rel=1e-12)
    objects = by_path(scene_commands(page), "set_object")
    radii = np.diag(np.array(objects[f"/meshcat/{el.path}"]["object"]["object"]["matrix"]).reshape(4, 4))[:3]
    assert np.all(np.isfinite(radii)) and np.all(radii > 0)
    assert "infinite semi-axes clipped" in "\n".join(info.legend_lines())


def content_points(result) -> np.ndarray:
    """Every hand frame, the object's extreme points and the drawn ellipsoid/arrow reach [m], world frame."""
    hand = result.grasp.hand
    pts = [hand.frame_position(f, result.q) for f in hand.frame_names]
    obj = result.grasp.obj
    size = obj.radius
    pts += [obj.position + obj.radius * e for e in np.vstack([np.eye(3), -np.eye(3)])]
    reach = 1.38 * viz.ELLIPSOID_FRACTION * size  # the longest arrow
    pts += [result.p_world_reference + reach * e for e in np.vstack([np.eye(3), -np.eye(3)])]
    return np.array(pts)


def test_several_grasps_side_by_side_do_not_overlap(s1, s2, tmp_path):
    info = viz.export_html([s1, s2, s1], tmp_path / "three.html")
    groups = [g.group for g in info.layers]
    assert groups == ["dexmanip/paper_s1", "dexmanip/paper_s2", "dexmanip/paper_s1_2"]
    u = info.layout_axis
    assert abs(u @ [0.0, 0.0, 1.0]) < 1e-12 and np.linalg.norm(u) == pytest.approx(1.0)
    spans = []
    for result, g in zip([s1, s2, s1], info.layers, strict=True):
        along = (content_points(result) + g.offset) @ u
        spans.append((along.min(), along.max()))
    for (_, hi), (lo, _) in itertools.pairwise(spans):
        assert lo > hi + 0.005  # a visible gap, left to right
    transforms = by_path(scene_commands((tmp_path / "three.html").read_text()), "set_transform")
    for g in info.layers:
        T = np.array(transforms[f"/meshcat/{g.group}"]["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(T[:3, 3], g.offset)


def test_bad_input_is_a_user_error(s1, tmp_path):
    with pytest.raises(dexmanip.ConfigurationError, match="at least one"):
        viz.export_html([], tmp_path / "x.html")
    with pytest.raises(dexmanip.ConfigurationError, match="GraspAnalysis"):
        viz.export_html(["paper_s1"], tmp_path / "x.html")  # type: ignore[list-item]
    with pytest.raises(dexmanip.ConfigurationError, match=r"display scale \(--scale"):
        viz.export_html(s1, tmp_path / "x.html", fraction=0.0)
    with pytest.raises(dexmanip.OutputError, match=r"cannot write .*x\.html: the folder .*missing does not exist"):
        viz.export_html(s1, tmp_path / "missing" / "x.html")
    out = tmp_path / "x.html"
    out.write_text("a user's page")
    with pytest.raises(dexmanip.OutputError, match="the file exists; pass --force"):
        viz.export_html(s1, out)
    assert out.read_text() == "a user's page"
    viz.export_html(s1, out, force=True)
    assert "MeshCat.Viewer" in out.read_text()
    with pytest.raises(dexmanip.OutputError, match="it is an input of this run"):
        viz.export_html(s1, out, inputs=[out], force=True)


# ------------------------------------------------------------------ live server
def _listening(port: int) -> list[tuple[str, str]]:
    """(table, local address hex) of every listening TCP socket on ``port``."""
    found = []
    for table in ("tcp", "tcp6"):
        f = Path("/proc/net") / table
        if not f.exists():
            continue
        for line in f.read_text().splitlines()[1:]:
            parts = line.split()
            addr, port_hex = parts[1].rsplit(":", 1)
            if int(port_hex, 16) == port and parts[3] == "0A":
                found.append((table, addr))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_live_server_listens_on_localhost_only(s1):
    view = viz.show(s1, open_browser=False)
    try:
        assert view.running
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/static/", view.url)
        assert m, view.url
        ports = [int(m.group(1))]
        if view.zmq_url.startswith("ipc://"):  # scene commands on a socket file in a private folder
            folder = Path(view.zmq_url.removeprefix("ipc://")).parent
            assert folder.is_dir() and (folder.stat().st_mode & 0o777) == 0o700
        else:
            assert view.zmq_url.startswith("tcp://127.0.0.1:"), view.zmq_url
            ports.append(int(view.zmq_url.rsplit(":", 1)[1]))
        for port in ports:
            sockets = _listening(port)
            assert sockets, f"nothing listens on port {port}"
            assert all(table == "tcp" and addr == "0100007F" for table, addr in sockets), sockets
        paths = {c["path"] for c in scene_commands(view.static_html())}
        assert "/meshcat/dexmanip/paper_s1/ellipsoids/velocity" in paths
    finally:
        view.close()
    assert not view.running
    if view.zmq_url.startswith("ipc://"):
        assert not Path(view.zmq_url.removeprefix("ipc://")).parent.exists()  # removed with the server


def test_cli_view_html_and_errors(tmp_path):
    out = tmp_path / "scene.html"
    res = CliRunner().invoke(cli, ["view", str(S1), str(S2), "--html", str(out)])
    assert res.exit_code == 0, res.output
    assert "display scale" in res.output and "scene written to" in res.output
    paths = {c["path"] for c in scene_commands(out.read_text())}
    assert "/meshcat/dexmanip/paper_s2/ellipsoids/force" in paths
    res = CliRunner().invoke(cli, ["view", str(S1), "-o", str(out)])  # exists: refused without --force
    assert res.exit_code == 2 and "the file exists; pass --force" in res.output
    res = CliRunner().invoke(cli, ["view", str(S1), "--output", str(out), "--force"])
    assert res.exit_code == 0, res.output
    assert "/meshcat/dexmanip/paper_s2/ellipsoids/force" not in {c["path"] for c in scene_commands(out.read_text())}
    res = CliRunner().invoke(cli, ["view", str(tmp_path / "missing.yaml"), "--html", str(out)])
    assert res.exit_code == 2 and "dexmanip: error:" in res.output and "file not found" in res.output


def test_cli_view_stops_cleanly_on_ctrl_c():
    proc = subprocess.Popen(
        [sys.executable, "-c", "from dexmanip.cli import main; main()", "view", str(S1), "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a child started from a non-interactive shell may inherit SIGINT ignored; restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            if line.startswith("meshcat viewer: "):
                url = line.split()[2]
                break
        assert url is not None and url.startswith("http://127.0.0.1:")
        port = int(url.rsplit(":", 1)[1].split("/")[0])
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "viewer stopped" in out
    if Path("/proc/net/tcp").exists():
        assert _listening(port) == []  # the server went away with it


def test_hand_without_visuals_box_and_cylinder_objects(s1):
    # a hand built from a bare Pinocchio model: the viewer has no meshes to load and draws a skeleton
    base = dexmanip.load_hand("three_finger")
    hand = Hand(base.model, None, source="bare three-finger model", fingers={f.name: f.tip_frame for f in base.fingers})
    centre = s1.grasp.obj.position
    tilt = GraspedObject.rotation_from_rpy(np.array([0.3, 0.0, 0.0]))
    objects = {
        "box": GraspedObject("box", centre, tilt, size=np.array([0.04, 0.03, 0.02])),
        "cylinder": GraspedObject("cylinder", centre, tilt, radius=0.02, length=0.06),
    }
    for shape, obj in objects.items():
        grasp = Grasp(hand=hand, obj=obj, contacts=list(s1.grasp.contacts), q=s1.q, name=shape, surface_tolerance=1.0)
        page, info = viz.scene_html(analyze(grasp))
        commands = scene_commands(page)
        made = by_path(commands, "set_object")
        rods = [p for p in made if p.startswith(f"/meshcat/dexmanip/{shape}/hand/skeleton/")]
        assert len(rods) > 9  # no visual geometry: a skeleton of rods and joints
        assert not any("/hand/visuals/" in p for p in made)
        geometry = made[f"/meshcat/dexmanip/{shape}/object"]["object"]["geometries"][0]
        T = np.array(by_path(commands, "set_transform")[f"/meshcat/dexmanip/{shape}/object"]["matrix"])
        T = T.reshape(4, 4).T
        if shape == "box":
            assert geometry["type"] == "BoxGeometry"
            assert (geometry["width"], geometry["height"], geometry["depth"]) == (0.04, 0.03, 0.02)
            np.testing.assert_allclose(T[:3, :3], tilt, atol=1e-12)
            assert info.layers[0].object_size == pytest.approx(0.02)
        else:  # three.js cylinders lie along y: y must be the object's z axis
            assert geometry["type"] == "CylinderGeometry" and geometry["height"] == 0.06
            np.testing.assert_allclose(T[:3, 1], tilt[:, 2], atol=1e-12)
            assert info.layers[0].object_size == pytest.approx(0.03)
