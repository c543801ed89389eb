"""Where the viewer's meshcat commands go: meshcat's own scene tree in-process, or a live server.

A ``meshcat.Visualizer`` sends every command to its window. :class:`RecordingWindow` hands them to
meshcat's own ZeroMQ-to-WebSocket bridge run in-process without its servers, which keeps meshcat's scene
tree and answers ``get_scene`` with meshcat's standalone page (what ``Visualizer.static_html()`` returns):
no server is needed to export a page. :class:`LiveWindow` sends them to dexmanip's meshcat server
(:mod:`dexmanip.viz.server`), each preceded by the session's token frame, and asks that server for the
page.
"""

from __future__ import annotations

import warnings
import webbrowser
from typing import Any

import umsgpack

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    from meshcat.servers.tree import SceneTree
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

from ..errors import VisualizationError


def command_frames(command: Any) -> list[bytes]:
    """Meshcat's three ZeroMQ frames of a command (type, path, msgpack body), as ``ViewerWindow.send`` writes."""
    data = command.lower()
    return [data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)]


class _Reply:
    """Stands in for the bridge's ZeroMQ reply socket: keeps the last reply."""

    def __init__(self) -> None:
        self.last = b""

    def send(self, data: bytes) -> None:
        self.last = data


class SceneBridge(ZMQWebSocketBridge):
    """meshcat's bridge without its web and ZeroMQ servers: its scene tree and its ``get_scene`` page.

    ``ZMQWebSocketBridge.__init__`` binds sockets and starts tornado, so it is not called; the bridge's
    command handling (:meth:`handle`) only needs its tree, its (empty) pool of browsers and a reply socket.
    """

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.websocket_pool: set[Any] = set()
        self.zmq_socket = _Reply()

    def forward_to_websockets(self, frames: list[bytes]) -> None:
        """No browser is attached."""

    def handle(self, frames: list[bytes]) -> bytes:
        """Run one meshcat command (ZeroMQ frames) and return the bridge's reply."""
        self.handle_zmq(frames)
        return bytes(self.zmq_socket.last)


class RecordingWindow:
    """A meshcat window with no server: commands build meshcat's scene tree, ``get_scene`` its page."""

    web_url: str | None = None

    def __init__(self) -> None:
        self.bridge = SceneBridge()

    def send(self, command: Any) -> None:
        """Apply a meshcat command to the scene tree."""
        self.bridge.handle(command_frames(command))

    def get_scene(self) -> str:
        """Meshcat's standalone page of the scene."""
        return self.bridge.handle([b"get_scene"]).decode("utf-8")

    def close(self) -> None:
        """Nothing to close."""


class LiveWindow:
    """A meshcat window on dexmanip's server: every command preceded by the session token frame.

    A reply starting with ``error`` (the server refused the command) or no reply within ``timeout`` seconds
    is a :class:`VisualizationError`.
    """

    def __init__(self, zmq_url: str, token: bytes, web_url: str, timeout: float = 30.0) -> None:
        import zmq

        self.web_url: str | None = web_url
        self.token = token
        self.timeout = timeout
        socket: Any = zmq.Context.instance().socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
        socket.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
        socket.connect(zmq_url)
        self.live: Any = socket

    def request(self, frames: list[bytes]) -> bytes:
        """Send the token and ``frames``; the server's reply."""
        import zmq

        if self.live is None:
            raise VisualizationError("the viewer is closed")
        try:
            self.live.send_multipart([self.token, *frames])
            reply = bytes(self.live.recv())
        except zmq.Again as exc:
            self.close()
            raise VisualizationError(f"the meshcat server did not answer within {self.timeout:.0f} s") from exc
        if reply.startswith(b"error"):
            raise VisualizationError(f"the meshcat server refused a command: {reply.decode('utf-8', 'replace')}")
        return reply

    def send(self, command: Any) -> None:
        """Send a meshcat command to the server."""
        self.request(command_frames(command))

    def get_scene(self) -> str:
        """Meshcat's standalone page of the server's scene."""
        return self.request([b"get_scene"]).decode("utf-8")

    def open(self) -> None:
        """Open the viewer in the default web browser."""
        if self.web_url:
            webbrowser.open(self.web_url, new=2)

    def close(self) -> None:
        """Close the connection (the server keeps running)."""
        if self.live is not None:
            self.live.close(linger=0)
            self.live = None
