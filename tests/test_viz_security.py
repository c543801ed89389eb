"""The viewer's exposure: Host/Origin checks, the ZeroMQ session token, random ids, confined mesh files.

The live tests start the real server (``dexmanip.viz.show(..., open_browser=False)``) and talk to it as a
hostile page or process would: HTTP requests and WebSocket upgrades naming a foreign host (what a DNS
rebinding page sends), and ZeroMQ commands from a second process that does not hold the token. Every
network call has a timeout of a few seconds and every viewer is closed.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import http.client
import os
import re
import stat
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import tornado.httpclient
import tornado.websocket
import xacro
import yaml

import dexmanip
from dexmanip import viz
from dexmanip.errors import ModelLoadError, VisualizationError
from dexmanip.hand import ModelPolicy, using_policy
from dexmanip.viz.meshes import check_mesh_files, mesh_roots, mg, random_ids
from dexmanip.viz.server import REFUSED, allowed_hosts, is_local_request

MODELS = Path(__file__).resolve().parent.parent / "models"
S1_FILE = MODELS / "grasps" / "paper_s1.yaml"
XACRO = MODELS / "three_finger_hand.urdf.xacro"
TIMEOUT = 10.0
UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-([0-9a-f])[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}")
BLOB = re.compile(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)")
SECRET = b"DEXMANIP_SECRET_MARKER_7f3a"


@pytest.fixture(scope="module")
def s1():
    return dexmanip.analyze(dexmanip.load_grasp(S1_FILE))


@pytest.fixture(scope="module")
def view(s1):
    v = viz.show(s1, open_browser=False)
    try:
        yield v
    finally:
        v.close()


def _port(view) -> int:
    port = urlsplit(view.url).port
    assert port is not None
    return port


def _get(port: int, path: str, headers: dict[str, str]) -> tuple[int, bytes]:
    """GET ``path`` from 127.0.0.1:port with exactly ``headers`` (no Host added unless given)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=TIMEOUT)
    try:
        conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        for k, v in headers.items():
            conn.putheader(k, v)
        conn.endheaders()
        resp = conn.getresponse()
        return resp.status, resp.read()
    finally:
        conn.close()


def _blobs(page: str) -> list[bytes]:
    """The msgpack commands a standalone page (or meshcat's get_scene) carries as base64 data URLs."""
    return [base64.b64decode(b) for b in BLOB.findall(page)]


def _ws_messages(port: int, headers: dict[str, str], *, settle: float = 1.5) -> list[bytes]:
    """Open the viewer's WebSocket with ``headers`` and collect what the server sends within ``settle`` s."""

    async def run() -> list[bytes]:
        request = tornado.httpclient.HTTPRequest(
            f"ws://127.0.0.1:{port}/", headers=headers, connect_timeout=TIMEOUT, request_timeout=TIMEOUT
        )
        conn = await asyncio.wait_for(tornado.websocket.websocket_connect(request), TIMEOUT)
        messages: list[bytes] = []
        try:
            while True:
                msg = await asyncio.wait_for(conn.read_message(), settle)
                if msg is None:
                    break
                messages.append(msg if isinstance(msg, bytes) else msg.encode())
        except TimeoutError:
            pass
        finally:
            conn.close()
        return messages

    return asyncio.run(run())


# ---------------------------------------------------------------------------- Host and Origin
def test_request_check_accepts_only_the_viewers_names():
    port = 7123
    good = [
        {"Host": "127.0.0.1:7123"},
        {"Host": "localhost:7123"},
        {"Host": "LOCALHOST:7123"},
        {"Host": "[::1]:7123"},
        {"Host": "127.0.0.1:7123", "Origin": "http://localhost:7123"},
    ]
    bad = [
        {},
        {"Host": "evil.example:7123"},
        {"Host": "127.0.0.1"},
        {"Host": "127.0.0.1:7124"},
        {"Host": "127.0.0.1.evil.example:7123"},
        {"Host": "127.0.0.1:7123", "Origin": "http://evil.example:7123"},
        {"Host": "127.0.0.1:7123", "Origin": "null"},
        {"Host": "127.0.0.1:7123", "Origin": "https://127.0.0.1:7123"},
    ]
    assert allowed_hosts(port) == {"127.0.0.1:7123", "localhost:7123", "[::1]:7123"}
    assert all(is_local_request(h, port) for h in good)
    assert not any(is_local_request(h, port) for h in bad)


def test_http_refuses_a_foreign_host(view):
    port = _port(view)
    for path in ("/static/", "/static/main.min.js", "/static/index.html", "/no-such-page"):
        status, body = _get(port, path, {"Host": f"rebind.evil.example:{port}"})
        assert status == 403, path
        assert b"dexmanip" not in body and b"MeshCat" not in body
        status, _ = _get(port, path, {"Host": f"127.0.0.1:{port}", "Origin": "http://evil.example"})
        assert status == 403, path


def test_http_serves_the_viewers_own_names(view):
    port = _port(view)
    for host in (f"127.0.0.1:{port}", f"localhost:{port}"):
        status, body = _get(port, "/static/", {"Host": host})
        assert status == 200
        assert b"paper_s1" in body  # the legend overlay
        status, body = _get(port, "/static/main.min.js", {"Host": host, "Origin": f"http://{host}"})
        assert status == 200 and len(body) > 100_000
    status, _ = _get(port, "/no-such-page", {"Host": f"127.0.0.1:{port}"})
    assert status == 404


@pytest.mark.parametrize(
    "headers",
    [
        {"Host": "rebind.evil.example:{port}"},
        {"Host": "rebind.evil.example:{port}", "Origin": "http://rebind.evil.example:{port}"},
        {"Host": "127.0.0.1:{port}", "Origin": "http://evil.example"},
    ],
    ids=["foreign-host", "foreign-host-and-origin", "foreign-origin"],
)
def test_websocket_upgrade_refused_for_a_foreign_host_or_origin(view, headers):
    port = _port(view)
    filled = {k: v.format(port=port) for k, v in headers.items()}
    with pytest.raises(tornado.httpclient.HTTPClientError) as info:
        _ws_messages(port, filled)
    assert info.value.code == 403


def test_websocket_of_the_viewers_own_origin_streams_the_scene(view):
    port = _port(view)
    host = f"127.0.0.1:{port}"
    messages = _ws_messages(port, {"Host": host, "Origin": f"http://{host}"})
    assert len(messages) > 20
    assert any(b"dexmanip/paper_s1/ellipsoids/velocity" in m for m in messages)
    ids = [m for msg in messages for m in UUID.findall(msg)]
    assert ids and set(ids) == {b"4"}  # the live scene too: random ids only


# ---------------------------------------------------------------------------- ZeroMQ commands
_INTRUDER = textwrap.dedent(
    """
    import sys, umsgpack, zmq
    url, token = sys.argv[1], sys.argv[2].encode()
    cmd = {"type": "set_object", "path": "/meshcat/intruder",
           "object": {"metadata": {"version": 4.5, "type": "Object"}, "object": {"type": "Mesh"}}}
    frames = [b"set_object", b"/meshcat/intruder", umsgpack.packb(cmd)]
    for first in ([], [token] if token else [b"0" * 64]):
        s = zmq.Context.instance().socket(zmq.REQ)
        s.setsockopt(zmq.RCVTIMEO, 5000)
        s.setsockopt(zmq.LINGER, 0)
        s.connect(url)
        s.send_multipart(first + frames)
        print(s.recv().decode())
        s.close()
    """
)


def test_zmq_commands_without_the_token_are_refused_and_not_applied(view):
    out = subprocess.run(
        [sys.executable, "-c", _INTRUDER, view.zmq_url, ""],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    replies = out.stdout.split("\n")[:2]
    assert replies == [REFUSED.decode(), REFUSED.decode()]  # meshcat's plain frames, then a wrong token
    # the view's own visualizer (which holds the token) still draws
    view.visualizer["dexmanip/probe"].set_object(mg.Sphere(0.001))
    port = _port(view)
    host = f"127.0.0.1:{port}"
    messages = _ws_messages(port, {"Host": host, "Origin": f"http://{host}"})
    assert any(b"dexmanip/probe" in m for m in messages)
    assert not any(b"intruder" in m for m in messages)


def test_zmq_socket_is_private(view):
    if view.zmq_url.startswith("ipc://"):
        folder = Path(view.zmq_url[len("ipc://") :]).parent
        mode = stat.S_IMODE(os.stat(folder).st_mode)
        assert mode == 0o700
        assert folder.stat().st_uid == os.getuid()
    else:  # ZeroMQ without ipc: TCP on the loopback only
        assert view.zmq_url.startswith("tcp://127.0.0.1:")


def test_closing_the_viewer_removes_its_socket_folder(s1):
    v = viz.show(s1, open_browser=False)
    try:
        url = v.zmq_url
        assert _get(_port(v), "/static/", {"Host": f"127.0.0.1:{_port(v)}"})[0] == 200
    finally:
        v.close()
    assert not v.running
    if url.startswith("ipc://"):
        assert not Path(url[len("ipc://") :]).parent.exists()


_ORPHAN = textwrap.dedent(
    """
    import os, sys
    import dexmanip
    from dexmanip import viz
    v = viz.show(dexmanip.analyze(dexmanip.load_grasp(sys.argv[1])), open_browser=False)
    print(v._process.pid, v.zmq_url, flush=True)
    os._exit(0)  # no close(), no atexit: the server must notice on its own
    """
)


def test_server_exits_and_cleans_up_when_its_parent_dies():
    import time

    out = subprocess.run(
        [sys.executable, "-c", _ORPHAN, str(S1_FILE)], capture_output=True, text=True, timeout=60, check=True
    )
    pid_text, url = out.stdout.split()
    pid = int(pid_text)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        with contextlib.suppress(OSError):  # exited but not yet reaped by its new parent: a zombie
            if Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z":
                break
        time.sleep(0.1)
    else:
        os.kill(pid, 9)
        pytest.fail("the viewer's server outlived its parent by 10 s")
    if url.startswith("ipc://"):
        assert not Path(url[len("ipc://") :]).parent.exists()


# ---------------------------------------------------------------------------- ids in the page
def test_exported_page_has_only_random_v4_ids(s1, tmp_path):
    out = tmp_path / "s1.html"
    viz.export_html(s1, out)
    page = out.read_text(encoding="utf-8")
    ids = [m.group(0) for blob in _blobs(page) for m in UUID.finditer(blob)] + [
        m.group(0) for m in UUID.finditer(page.encode())
    ]
    assert len(ids) > 20  # geometries, materials and objects are named
    versions = {i[14:15] for i in ids}
    assert versions == {b"4"}, f"non-random ids: {[i for i in ids if i[14:15] != b'4'][:3]}"
    node = uuid.getnode().to_bytes(6, "big").hex().encode()
    assert not any(i.endswith(node) for i in ids)  # the MAC address is not in the page


def test_random_ids_is_scoped():
    before = mg.Sphere(1.0).uuid
    with random_ids():
        inside = mg.Sphere(1.0).uuid
    after = mg.Sphere(1.0).uuid
    assert uuid.UUID(before).version == 1 and uuid.UUID(after).version == 1  # meshcat's own default
    assert uuid.UUID(inside).version == 4
    assert mg.uuid is uuid


# ---------------------------------------------------------------------------- mesh files in the page
def _stl(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    name = SECRET.decode()
    path.write_text(
        f"solid {name}\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 0.01 0 0\n  vertex 0 0.01 0\n"
        f" endloop\nendfacet\nendsolid {name}\n"
    )
    return path


def _hand_with_mesh(folder: Path, filename: str) -> Path:
    """The built-in hand as a URDF in ``folder`` whose palm has one more visual, a mesh named ``filename``."""
    folder.mkdir(parents=True, exist_ok=True)
    xml = xacro.process_file(str(XACRO)).toxml()
    visual = f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>'
    xml = xml.replace('<link name="palm">', f'<link name="palm">{visual}', 1)
    assert visual in xml
    urdf = folder / "hand.urdf"
    urdf.write_text(xml)
    return urdf


def _grasp_on(urdf: Path, folder: Path) -> Path:
    data = yaml.safe_load(S1_FILE.read_text())
    data["hand"] = str(urdf)
    out = folder / "grasp.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


TRUSTED = ModelPolicy(trust_model=True)


@pytest.mark.parametrize(
    "filename",
    ["package://../../secret_dir/secret.stl", "file://{secret}", "{secret}", "../../../secret_dir/secret.stl"],
    ids=["package-dotdot", "file-uri", "absolute", "relative-dotdot"],
)
def test_mesh_outside_the_model_folders_is_not_embedded(tmp_path, filename):
    secret = _stl(tmp_path / "secret_dir" / "secret.stl")
    model_dir = tmp_path / "shared" / "bundle" / "model"  # the model's folder and its parent hold no secret
    urdf = _hand_with_mesh(model_dir, filename.format(secret=secret))
    grasp = _grasp_on(urdf, model_dir)
    with pytest.raises(ModelLoadError, match="outside the model's folder"):  # the loader refuses it first
        dexmanip.load_hand(urdf, load_visuals=True, cache=False)

    # a hand loaded under --trust-model and drawn later without it: the viewer checks again
    with using_policy(TRUSTED):
        hand = dexmanip.load_hand(urdf, load_visuals=True, cache=False)
        result = dexmanip.analyze(dexmanip.load_grasp(grasp))
    assert any(Path(g.meshPath).resolve() == secret.resolve() for g in hand.visual_model.geometryObjects)
    with pytest.raises(VisualizationError, match="outside the model's folder") as info:
        check_mesh_files(hand)
    assert "\n" not in str(info.value) and "--trust-model" in str(info.value) and "secret.stl" in str(info.value)

    # untrusted export: the meshes are refused, the skeleton is drawn, the secret is not in the page
    out = tmp_path / "page.html"
    viz.export_html(result, out)
    assert not any(SECRET in blob for blob in _blobs(out.read_text(encoding="utf-8")))
    # trusted (argument, or the policy the command line's --trust-model sets): the file is embedded,
    # which is why the check matters
    page, _ = viz.scene_html(result, trust_model=True)
    assert any(SECRET in blob for blob in _blobs(page))
    with using_policy(TRUSTED):
        page, _ = viz.scene_html(result)
    assert any(SECRET in blob for blob in _blobs(page))


def test_symlink_out_of_the_model_folders_is_refused(tmp_path):
    secret = _stl(tmp_path / "secret_dir" / "secret.stl")
    model_dir = tmp_path / "bundle" / "model"
    (model_dir / "meshes").mkdir(parents=True)
    (model_dir / "meshes" / "palm.stl").symlink_to(secret)
    urdf = _hand_with_mesh(model_dir, "meshes/palm.stl")
    with using_policy(TRUSTED):
        hand = dexmanip.load_hand(urdf, load_visuals=True, cache=False)
    with pytest.raises(VisualizationError, match=r"secret\.stl"):
        check_mesh_files(hand)


def test_mesh_inside_the_model_folders_or_a_declared_package_is_embedded(tmp_path):
    bundle = tmp_path / "bundle"
    model_dir = bundle / "urdf"
    _stl(model_dir / "palm.stl")
    urdf = _hand_with_mesh(model_dir, "palm.stl")
    result = dexmanip.analyze(dexmanip.load_grasp(_grasp_on(urdf, model_dir)))
    page, _ = viz.scene_html(result)
    assert any(SECRET in blob for blob in _blobs(page))
    # the parent of the model's folder (a ROS package's urdf/ + meshes/) is allowed too
    _stl(bundle / "meshes" / "palm.stl")
    check_mesh_files(dexmanip.load_hand(_hand_with_mesh(model_dir, "../meshes/palm.stl"), load_visuals=True))

    # a package two levels up: refused unless its folder is declared
    _stl(tmp_path / "my_meshes" / "palm.stl")
    urdf2 = _hand_with_mesh(bundle / "deep" / "model", "package://my_meshes/palm.stl")
    with using_policy(TRUSTED):
        undeclared = dexmanip.load_hand(urdf2, load_visuals=True, cache=False)
    assert Path(undeclared.visual_model.geometryObjects[0].meshPath).is_relative_to(tmp_path / "my_meshes")
    with pytest.raises(VisualizationError, match="my_meshes"):
        check_mesh_files(undeclared)
    declared = dexmanip.load_hand(urdf2, load_visuals=True, cache=False, package_dirs=[tmp_path])
    check_mesh_files(declared)
    assert Path(tmp_path).resolve() in mesh_roots(declared)


_DAE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_images><image id="tex" name="tex"><init_from>{texture}</init_from></image></library_images>
  <library_geometries><geometry id="tri" name="tri"><mesh>
    <source id="pos"><float_array id="pos-arr" count="9">0 0 0 0.01 0 0 0 0.01 0</float_array>
      <technique_common><accessor source="#pos-arr" count="3" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="verts"><input semantic="POSITION" source="#pos"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#verts" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#tri"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def test_collada_texture_outside_the_model_folders_is_refused(tmp_path):
    """A .dae inside the folder may name an image anywhere; Pinocchio would embed it as base64.

    The loader checks mesh paths only, so this is the viewer's own check, reached with no trust at all.
    """
    secret = tmp_path / "secret_dir" / "id.png"
    secret.parent.mkdir()
    secret.write_bytes(b"\x89PNG" + SECRET)
    model_dir = tmp_path / "bundle" / "model"
    model_dir.mkdir(parents=True)
    urdf = _hand_with_mesh(model_dir, "palm.dae")
    for texture in (secret, "../../secret_dir/id.png"):
        (model_dir / "palm.dae").write_text(_DAE.format(texture=texture))
        hand = dexmanip.load_hand(urdf, load_visuals=True, cache=False)
        with pytest.raises(VisualizationError, match=r"texture \(named by palm.dae\) .*id.png"):
            check_mesh_files(hand)
    result = dexmanip.analyze(dexmanip.load_grasp(_grasp_on(urdf, model_dir)))
    out = tmp_path / "page.html"
    with pytest.raises(VisualizationError, match="texture"):
        viz.export_html(result, out)
    assert not out.exists()
    page, _ = viz.scene_html(result, trust_model=True)
    assert any(base64.b64encode(secret.read_bytes()) in blob for blob in _blobs(page))

    (model_dir / "id.png").write_bytes(b"\x89PNG")
    (model_dir / "palm.dae").write_text(_DAE.format(texture="id.png"))
    check_mesh_files(dexmanip.load_hand(urdf, load_visuals=True, cache=False))


def _binary_stl(path: Path) -> Path:
    """A tetrahedron as a binary STL whose header carries the secret marker (MuJoCo reads binary STL)."""
    import struct

    v = [(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    body = b"".join(
        struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in f) + b"\0\0" for f in faces
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(SECRET.ljust(80, b" ") + struct.pack("<I", len(faces)) + body)
    return path


@pytest.mark.parametrize("compiler", ['meshdir="../.."', 'assetdir="../.."', ""])
def test_mjcf_mesh_outside_the_model_folders_is_refused(tmp_path, compiler):
    """MJCF visuals keep no meshPath: the viewer asks the file (MjSpec) which meshes MuJoCo read."""
    secret = _binary_stl(tmp_path / "secret.stl")
    model_dir = tmp_path / "bundle" / "model"
    model_dir.mkdir(parents=True)
    file = "secret.stl" if compiler else str(secret)
    (model_dir / "hand.xml").write_text(
        f"<mujoco><compiler {compiler}/><asset><mesh name='s' file='{file}'/></asset><worldbody>"
        "<body name='b'><joint name='j' type='hinge'/><geom type='mesh' mesh='s' contype='0' conaffinity='0'/>"
        "<body name='tip' pos='0.01 0 0'><geom type='sphere' size='0.001' contype='0' conaffinity='0'/></body>"
        "</body></worldbody></mujoco>"
    )
    with using_policy(TRUSTED):  # whether or not the loader refuses it untrusted, the viewer must
        hand = dexmanip.load_hand(model_dir / "hand.xml", load_visuals=True, cache=False)
    with pytest.raises(VisualizationError, match=r"secret\.stl \(an MJCF <mesh file>"):
        check_mesh_files(hand)
    # the same mesh inside the model's folder is fine
    _binary_stl(model_dir / "meshes" / "palm.stl")
    (model_dir / "ok.xml").write_text(
        (model_dir / "hand.xml").read_text().replace(f"<compiler {compiler}/>", "").replace(file, "meshes/palm.stl")
    )
    check_mesh_files(dexmanip.load_hand(model_dir / "ok.xml", load_visuals=True, cache=False))
