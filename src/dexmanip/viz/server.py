"""A meshcat server that only the process which started it can drive (run as ``python -m dexmanip.viz.server``).

meshcat's own ``ZMQWebSocketBridge`` binds its web server to every interface, answers any ``Host``, and takes
scene commands on a TCP port from any local process. This subclass closes those doors:

- the web server listens on 127.0.0.1 only, and every HTTP request and WebSocket upgrade must name the
  viewer itself in ``Host`` (``127.0.0.1:<port>``, ``localhost:<port>`` or ``[::1]:<port>``) and, when an
  ``Origin`` is sent, in ``Origin`` (``http://`` and one of those); anything else gets ``403 Forbidden``.
  A web page on another name that resolves to 127.0.0.1 (DNS rebinding) therefore cannot read the scene;
- scene commands arrive on a ZeroMQ ``ipc://`` socket in a fresh private folder (mode 0700, removed when the
  server exits), or on ``tcp://127.0.0.1`` where ZeroMQ has no ``ipc``, and every command must start with a
  frame holding the session's secret token. The server draws the token from :func:`secrets.token_hex` and
  tells it only to its parent, on its stdout pipe; a command without it is answered ``error: refused`` and
  not applied;
- the server exits when the process that started it dies, or on SIGTERM, and removes its folder.

It also serves the viewer page with dexmanip's legend overlay (sent by the client with the
``dexmanip_overlay`` command).

Protocol on stdout, three lines: ``token=<hex>``, ``zmq_url=...``, ``web_url=...``; everything else the server
prints goes to stderr. Commands are meshcat's ZeroMQ frames preceded by the token frame.
"""

from __future__ import annotations

import hmac
import os
import secrets
import shutil
import signal
import sys
import tempfile
import threading
import time
import warnings
from typing import Any

import tornado.web
import zmq

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    from meshcat.servers.zmqserver import (
        VIEWER_HTML,
        VIEWER_ROOT,
        StaticFileHandlerNoCache,
        WebSocketHandler,
        ZMQWebSocketBridge,
    )

HOST = "127.0.0.1"
#: Host names (with the port appended) a request may carry in ``Host`` and ``Origin``.
LOCAL_NAMES = ("127.0.0.1", "localhost", "[::1]")
OVERLAY_COMMAND = b"dexmanip_overlay"
#: Reply to a command that does not start with the session token.
REFUSED = b"error: refused (no valid session token)"


def allowed_hosts(port: int) -> frozenset[str]:
    """The ``Host`` values the viewer on ``port`` answers: ``127.0.0.1:<port>``, ``localhost:<port>``, ``[::1]:<port>``.

    Only 127.0.0.1 is listened on; the other two names are accepted because they name the same machine.
    """
    return frozenset(f"{name}:{port}" for name in LOCAL_NAMES)


def is_local_request(headers: Any, port: int) -> bool:
    """Whether ``Host`` (required) and ``Origin`` (when present) both name the viewer on ``port``.

    ``headers`` is a mapping with ``get`` (tornado's ``HTTPHeaders``). Names compare case-insensitively;
    an ``Origin`` must be ``http://`` plus an allowed host (``null`` and ``https://`` are refused).
    """
    hosts = allowed_hosts(port)
    host = headers.get("Host")
    if host is None or host.strip().lower() not in hosts:
        return False
    origin = headers.get("Origin")
    return origin is None or origin.strip().lower() in {f"http://{h}" for h in hosts}


class _LocalOnly:
    """Mixin for tornado handlers: ``403 Forbidden`` unless the request names the viewer (see module doc)."""

    bridge: LocalBridge
    request: Any

    def prepare(self) -> None:
        if not is_local_request(self.request.headers, self.bridge.fileserver_port):
            raise tornado.web.HTTPError(403, "Host or Origin is not the viewer's own address")


class _IndexHandler(_LocalOnly, tornado.web.RequestHandler):
    """The viewer page (meshcat's index.html) with the legend overlay inserted before ``</body>``."""

    def initialize(self, bridge: LocalBridge) -> None:
        self.bridge = bridge

    def get(self, *args: Any) -> None:
        with open(os.path.join(VIEWER_ROOT, VIEWER_HTML), encoding="utf-8") as f:
            page = f.read()
        page = page.replace("</body>", self.bridge.overlay + "\n</body>", 1)
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.write(page)


class _StaticHandler(_LocalOnly, StaticFileHandlerNoCache):
    """meshcat's viewer files (JavaScript, fonts), for requests that name the viewer."""

    def initialize(self, bridge: LocalBridge, **kwargs: Any) -> None:  # type: ignore[override]
        self.bridge = bridge
        super().initialize(**kwargs)


class _WebSocketHandler(_LocalOnly, WebSocketHandler):
    """meshcat's WebSocket (the scene stream), upgraded only for requests that name the viewer."""

    def check_origin(self, origin: str) -> bool:
        """Accept only the viewer's own origins (tornado asks when ``Origin`` differs from ``Host``)."""
        return origin.strip().lower() in {f"http://{h}" for h in allowed_hosts(self.bridge.fileserver_port)}


class _NotFound(_LocalOnly, tornado.web.RequestHandler):
    """Every other path: 403 for a foreign ``Host``, else 404."""

    def initialize(self, bridge: LocalBridge) -> None:
        self.bridge = bridge

    def prepare(self) -> None:
        super().prepare()
        raise tornado.web.HTTPError(404)


def _private_zmq_url() -> tuple[str, str | None]:
    """A ZeroMQ address only this user can reach: ``ipc://`` in a new 0700 folder, else ``tcp://127.0.0.1``.

    Returns the address (``tcp://127.0.0.1`` without a port when ZeroMQ has no ``ipc``: meshcat then picks
    the first free port from 6000) and the folder to remove at exit (or None).
    """
    if not zmq.has("ipc"):
        return "", None
    folder = tempfile.mkdtemp(prefix="dexmanip-viewer-")  # created with mode 0700
    os.chmod(folder, 0o700)
    return f"ipc://{os.path.join(folder, 'zmq')}", folder


class LocalBridge(ZMQWebSocketBridge):
    """meshcat's ZeroMQ-to-WebSocket bridge, local to 127.0.0.1 and driven only by the token's holder.

    Parameters
    ----------
    token
        The session's secret; every ZeroMQ command must begin with a frame equal to it (ASCII bytes).
    zmq_url
        Where to bind the ZeroMQ socket; ``""`` lets meshcat pick ``tcp://127.0.0.1:<port>``.
    """

    def __init__(self, token: bytes, zmq_url: str = "") -> None:
        if not token:
            raise ValueError("the session token must not be empty")
        self.overlay = ""
        self.token = token
        self.fileserver_port = 0  # set by meshcat's __init__ once the web server listens
        super().__init__(zmq_url=zmq_url or None, host=HOST)

    def make_app(self) -> tornado.web.Application:
        """Meshcat's routes behind the Host/Origin check, plus the overlaid index page, on 127.0.0.1."""
        app = tornado.web.Application(
            [
                (r"/static/(?:index\.html)?", _IndexHandler, {"bridge": self}),
                (
                    r"/static/(.*)",
                    _StaticHandler,
                    {"bridge": self, "path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                ),
                (r"/", _WebSocketHandler, {"bridge": self}),
            ],
            default_handler_class=_NotFound,
            default_handler_args={"bridge": self},
        )
        listen = app.listen

        def listen_local(port: int, **kwargs: Any) -> Any:
            return listen(port, address=HOST, **kwargs)

        app.listen = listen_local  # type: ignore[method-assign,assignment]
        return app

    def handle_zmq(self, frames: list[bytes]) -> None:
        """Check the token frame, then run meshcat's command (or ``dexmanip_overlay``: command, HTML)."""
        if not frames or not hmac.compare_digest(frames[0], self.token):
            self.zmq_socket.send(REFUSED)
            return
        self._handle_trusted(list(frames[1:]))

    def _handle_trusted(self, frames: list[bytes]) -> None:
        if not frames:
            self.zmq_socket.send(b"error: empty command")
            return
        if frames[0] == OVERLAY_COMMAND:
            self.overlay = frames[1].decode("utf-8", "replace") if len(frames) > 1 else ""
            self.zmq_socket.send(b"ok")
            return
        if frames[0] == b"capture_image" and not self.websocket_pool:
            # meshcat retries through self.handle_zmq, which would now ask for the token again
            self.ioloop.call_later(0.3, lambda: self._handle_trusted(frames))
            return
        super().handle_zmq(frames)


def _exit_with_parent(parent: int, folder: str | None) -> None:
    while True:
        if os.getppid() != parent:
            _remove(folder)
            os._exit(0)
        time.sleep(0.5)


def _remove(folder: str | None) -> None:
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    """Start the server, print its token and URLs on stdout, and serve until killed."""
    parent = os.getppid()
    token = secrets.token_hex(32).encode("ascii")
    zmq_url, folder = _private_zmq_url()

    def on_term(signum: int, frame: Any) -> None:
        _remove(folder)
        os._exit(0)

    signal.signal(signal.SIGTERM, on_term)
    try:
        bridge = LocalBridge(token, zmq_url)
        print(f"token={token.decode('ascii')}", flush=True)
        print(f"zmq_url={bridge.zmq_url}", flush=True)
        print(f"web_url={bridge.web_url}", flush=True)
        sys.stdout = sys.stderr  # the client stops reading stdout after the three lines
        threading.Thread(target=_exit_with_parent, args=(parent, folder), daemon=True).start()
        bridge.run()
    except KeyboardInterrupt:
        pass
    finally:
        _remove(folder)


if __name__ == "__main__":
    main()
