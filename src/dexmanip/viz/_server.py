"""A meshcat server bound to 127.0.0.1 only (run as ``python -m dexmanip.viz._server``).

meshcat's own ``ZMQWebSocketBridge`` binds its ZeroMQ socket to 127.0.0.1 but its web server to every
interface (tornado's ``listen(port)`` with no address). This subclass binds the web server to 127.0.0.1 too,
serves the viewer page with dexmanip's legend overlay (sent by the client with the ``dexmanip_overlay``
command), and exits when the process that started it dies.

Protocol on stdout, as meshcat's: ``zmq_url=...`` and ``web_url=...``, one line each; everything else the
server prints goes to stderr.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import warnings
from typing import Any

import tornado.web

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
OVERLAY_COMMAND = b"dexmanip_overlay"


class _IndexHandler(tornado.web.RequestHandler):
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


class LocalBridge(ZMQWebSocketBridge):
    """meshcat's ZeroMQ-to-WebSocket bridge, with its web server listening on 127.0.0.1 only."""

    def __init__(self) -> None:
        self.overlay = ""
        super().__init__(host=HOST)

    def make_app(self) -> tornado.web.Application:
        """Meshcat's routes plus the overlaid index page; ``listen`` binds to 127.0.0.1."""
        app = tornado.web.Application(
            [
                (r"/static/(?:index\.html)?", _IndexHandler, {"bridge": self}),
                (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
                (r"/", WebSocketHandler, {"bridge": self}),
            ]
        )
        listen = app.listen

        def listen_local(port: int, **kwargs: Any) -> Any:
            return listen(port, address=HOST, **kwargs)

        app.listen = listen_local  # type: ignore[method-assign,assignment]
        return app

    def handle_zmq(self, frames: list[bytes]) -> None:
        """Meshcat's commands, plus ``dexmanip_overlay`` (frames: command, HTML)."""
        if frames and frames[0] == OVERLAY_COMMAND:
            self.overlay = frames[1].decode("utf-8") if len(frames) > 1 else ""
            self.zmq_socket.send(b"ok")
            return
        super().handle_zmq(frames)


def _exit_with_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(0)
        time.sleep(0.5)


def main() -> None:
    """Start the server, print its URLs on stdout, and serve until killed."""
    parent = os.getppid()
    bridge = LocalBridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = sys.stderr  # the client stops reading stdout after the two URL lines
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
