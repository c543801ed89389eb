"""The live viewer: dexmanip's meshcat server on 127.0.0.1 (:mod:`dexmanip.viz.server`) and the view on it.

The server answers only requests whose ``Host`` (and ``Origin``) name it, and takes scene commands only
with the secret token that it gives this process on its stdout pipe (never on a command line or in the
environment). :func:`show` starts it, draws the grasps through a ``meshcat.Visualizer`` on a
:class:`~dexmanip.viz.window.LiveWindow`, and returns the :class:`MeshcatView`.
"""

from __future__ import annotations

import atexit
import html
import os
import subprocess
import sys
import tempfile
import time
import warnings
import webbrowser
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat

from ..analysis import GraspAnalysis
from ..errors import VisualizationError
from .meshcat_view import SceneInfo, SceneOptions, as_list, build_scene, with_legend
from .server import OVERLAY_COMMAND
from .window import LiveWindow

if TYPE_CHECKING:
    from typing_extensions import Unpack


class MeshcatView:
    """A live meshcat viewer (server on 127.0.0.1) showing analysed grasps. Close it with :meth:`close`.

    Attributes
    ----------
    url
        The viewer's address, ``http://127.0.0.1:<port>/static/``.
    zmq_url
        The server's ZeroMQ address (``ipc://`` in a private folder, or ``tcp://127.0.0.1:<port>``). The
        server refuses commands that do not start with this session's secret token, which only
        ``visualizer`` holds: other meshcat clients cannot drive it.
    scene
        What was drawn (:class:`SceneInfo`).
    visualizer
        The ``meshcat.Visualizer``, to add to the scene. Geometry created outside :func:`build_scene`
        carries meshcat's default ``uuid1`` ids; wrap it in :func:`~dexmanip.viz.meshes.random_ids` before
        exporting a page.
    """

    def __init__(self, process: subprocess.Popen[bytes], window: LiveWindow, scene: SceneInfo, zmq_url: str) -> None:
        self._process = process
        self._window = window
        self.visualizer = meshcat.Visualizer(window=window)
        self.scene = scene
        self.url: str = window.web_url or ""
        self.zmq_url = zmq_url

    def _repr_html_(self) -> str:
        """The live viewer in a notebook cell (an iframe on the server's page)."""
        return (
            '<div style="height:520px;width:100%;resize:both;overflow:hidden">'
            f'<iframe src="{html.escape(self.url)}" style="width:100%;height:100%;border:none"></iframe></div>'
        )

    def static_html(self) -> str:
        """The current scene as a standalone HTML page (with the legend)."""
        return with_legend(self.scene, self.visualizer.static_html())

    def export_html(self, path: str | os.PathLike[str], *, force: bool = False) -> Path:
        """Write :meth:`static_html` to ``path`` (atomically; an existing file only with ``force``)."""
        from ..io.outputs import atomic_write

        return atomic_write(Path(path), self.static_html(), force=force)

    def open(self) -> None:
        """Open the viewer in the default web browser."""
        webbrowser.open(self.url, new=2)

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._process.poll() is None

    def wait(self) -> None:
        """Block until the server stops or the user presses Ctrl-C (then close, without a traceback)."""
        try:
            while self.running:
                time.sleep(0.25)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Stop the server."""
        self._window.close()
        _stop(self._process)

    def __enter__(self) -> MeshcatView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        names = ", ".join(g.name for g in self.scene.layers)
        state = "running" if self.running else "stopped"
        return f"MeshcatView({self.url!r}, grasps=[{names}], {state})"


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.stdout is not None:
        process.stdout.close()


def _line_waiter(stream: IO[bytes]) -> Any:
    """A function ``wait(seconds) -> bool``: whether ``stream`` has output to read within ``seconds``.

    POSIX ``select``; elsewhere it always says True (and ``readline`` blocks).
    """
    if os.name != "posix":
        return lambda seconds: True
    import select

    def wait(seconds: float) -> bool:
        readable, _, _ = select.select([stream], [], [], max(seconds, 0.0))
        return bool(readable)

    return wait


def _start_server(timeout: float = 30.0) -> tuple[subprocess.Popen[bytes], str, str, bytes]:
    """Start :mod:`dexmanip.viz.server`; return the process, its ZeroMQ URL, its web URL and the token.

    The token arrives on the server's stdout pipe, which only this process reads; it never appears on a
    command line or in the environment.
    """
    log: IO[bytes] = tempfile.TemporaryFile()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "dexmanip.viz.server"],
        bufsize=0,  # unbuffered: select() on the pipe then sees every line readline has not consumed
        stdout=subprocess.PIPE,
        stderr=log,
        stdin=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    found: dict[str, str] = {}
    ready = _line_waiter(proc.stdout)
    try:
        while time.monotonic() < deadline and "web_url" not in found:
            if not ready(deadline - time.monotonic()):
                continue  # nothing yet: the loop ends at the deadline
            line = proc.stdout.readline().decode("utf-8", "replace").strip()
            key, sep, value = line.partition("=")
            if sep and key in ("token", "zmq_url", "web_url"):
                found[key] = value
            if not line and proc.poll() is not None:
                log.seek(0)
                tail = log.read().decode("utf-8", "replace").strip().splitlines()[-5:]
                raise VisualizationError(
                    "the meshcat server exited at start-up (exit code "
                    f"{proc.returncode}): {' | '.join(tail) or 'no output'}"
                )
        if not {"token", "zmq_url", "web_url"} <= found.keys():
            raise VisualizationError(f"the meshcat server did not start within {timeout:.0f} s")
    except BaseException:
        _stop(proc)
        raise
    finally:
        log.close()
    return proc, found["zmq_url"], found["web_url"], found["token"].encode("ascii")


def show(
    results: GraspAnalysis | Sequence[GraspAnalysis], *, open_browser: bool = True, **options: Unpack[SceneOptions]
) -> MeshcatView:
    """Start a meshcat server on 127.0.0.1, draw the grasps, and return the live view.

    The server answers only requests that name it (``Host`` / ``Origin`` 127.0.0.1, localhost or [::1] with
    its port) and takes scene commands only from this process (see :mod:`dexmanip.viz.server`).

    Parameters
    ----------
    results
        One analysis or a list of them (drawn side by side).
    open_browser
        Open the viewer in the default web browser (False: headless server).
    **options
        ``fraction`` (display scale), ``trust_model``, ``camera`` (preset), ``polytopes`` and ``show_polytopes``
        (:class:`~dexmanip.viz.meshcat_view.SceneOptions`): as for :func:`build_scene`.

    Returns
    -------
    MeshcatView
        ``.url``, ``.scene``; ``.wait()`` blocks until Ctrl-C, ``.close()`` stops the server.
    """
    items = as_list(results)
    return serve(lambda vis: build_scene(vis, items, **options), open_browser=open_browser)


def serve(draw: Callable[[meshcat.Visualizer], SceneInfo], *, open_browser: bool = True) -> MeshcatView:
    """Start a meshcat server on 127.0.0.1, let ``draw`` build the scene on it, and return the live view.

    ``draw`` gets a ``meshcat.Visualizer`` on the server (:class:`~dexmanip.viz.window.LiveWindow`) and
    returns what it drew; its legend (:meth:`SceneInfo.overlay_html`, with its notes) is sent to the page.
    :func:`show` draws grasps with it, :func:`dexmanip.viz.trajectory_view.show_trajectory` an animation.
    """
    proc, zmq_url, web_url, token = _start_server()
    atexit.register(_stop, proc)
    try:
        window = LiveWindow(zmq_url, token, web_url)
        info = draw(meshcat.Visualizer(window=window))
        window.request([OVERLAY_COMMAND, info.overlay_html().encode("utf-8")])
        view = MeshcatView(proc, window, info, zmq_url)
    except BaseException:
        _stop(proc)
        raise
    if open_browser:
        view.open()
    return view
