"""Screenshots of a viewer page (static HTML or the live server) with headless Chromium.

WebGL without a GPU: Chromium renders three.js through SwiftShader (a CPU implementation bundled with
Debian's ``chromium``). Its silent fallback to SwiftShader is deprecated, so the flags opt in explicitly
(``--use-angle=swiftshader --enable-unsafe-swiftshader``); the page is trusted local content.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

from ..errors import ConfigurationError, VisualizationError

#: Where Debian's chromium package installs its launcher (``scripts/install_browser.sh``).
DEFAULT_CHROMIUM = "/usr/bin/chromium"

#: Flags for a headless, sandbox-free (root in CI), offline, software-WebGL Chromium.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--mute-audio",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--force-device-scale-factor=1",
)


def find_chromium() -> str | None:
    """Path of a Chromium executable: ``$DEXMANIP_CHROMIUM``, /usr/bin/chromium, or one on PATH."""
    candidates = [os.environ.get("DEXMANIP_CHROMIUM"), DEFAULT_CHROMIUM]
    candidates += [shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")]
    return next((c for c in candidates if c and os.path.isfile(c) and os.access(c, os.X_OK)), None)


def screenshot(
    page: str | os.PathLike[str],
    out_png: str | os.PathLike[str],
    *,
    width: int = 1000,
    height: int = 700,
    budget_ms: int = 4000,
    timeout: float = 90.0,
    chromium: str | None = None,
) -> Path:
    """Load ``page`` (a URL or an HTML file) in headless Chromium and save a ``width`` x ``height`` PNG.

    Parameters
    ----------
    page
        ``http://...`` URL, or the path of an HTML file.
    out_png
        Where to write the screenshot.
    width, height
        Window size [px] (device scale factor 1, so the PNG has exactly this size).
    budget_ms
        Virtual time the page gets to load and render before the screenshot [ms].
    timeout
        Wall-clock limit for Chromium [s].
    chromium
        Chromium executable (default: :func:`find_chromium`).

    Raises
    ------
    VisualizationError
        No Chromium, Chromium failed or timed out, or no screenshot was written.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise VisualizationError(
            "Chromium not found (looked at $DEXMANIP_CHROMIUM, /usr/bin/chromium and PATH); "
            "run scripts/install_browser.sh or install chromium"
        )
    if width <= 0 or height <= 0 or budget_ms < 0:
        raise ConfigurationError(f"bad screenshot size {width} x {height} or budget {budget_ms} ms")
    text = str(page)
    url = text if text.startswith(("http://", "https://", "file://")) else Path(text).resolve().as_uri()
    out = Path(out_png).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    profile = tempfile.mkdtemp(prefix="dexmanip-chromium-")
    cmd = [
        exe,
        *CHROMIUM_FLAGS,
        f"--user-data-dir={profile}",
        f"--window-size={width},{height}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={out}",
        url,
    ]
    try:
        try:
            proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            )
        except OSError as exc:
            raise VisualizationError(f"cannot run Chromium {exe!r}: {exc.strerror or exc}") from exc
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise VisualizationError(f"Chromium did not finish within {timeout:.0f} s loading {url}") from None
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    if proc.returncode != 0 or not out.is_file():
        tail = output.decode("utf-8", "replace").strip().splitlines()[-6:]
        raise VisualizationError(
            f"Chromium (exit code {proc.returncode}) wrote no screenshot of {url}: {' | '.join(tail)}"
        )
    return out
