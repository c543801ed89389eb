"""The ``dexmanip`` command line: a thin layer over the Python API (:mod:`dexmanip.api`).

The same option means the same thing on every command: ``--model``, ``--coupling``, ``--task-direction``,
``--metric``, ``--format``, ``-o FILE`` (one output file), ``--out-dir DIR`` (a folder of outputs),
``--package-dir`` and ``--force``. Every user error (:class:`dexmanip.DexmanipError`) becomes a one-line
message on stderr and exit code 2. Only click is imported to print ``--help``; each command imports what
it needs. The commands live by group: :mod:`.hands` (info, place), :mod:`.grasps` (analyze, metric,
capacity, reproduce), :mod:`.views` (view, plot, plot-study), :mod:`.studies` (compare, sweep, optimize,
study), :mod:`.trajectory` (trajectory); :mod:`.common` holds the group and what they share.
"""

from __future__ import annotations

import os

from . import grasps, hands, studies, trajectory, views  # noqa: F401 (each registers its commands on the group)
from .common import COUPLINGS, FORMATS, METRICS, MODELS, cli

__all__ = ["COUPLINGS", "FORMATS", "METRICS", "MODELS", "cli", "main"]


def main() -> None:
    """Console-script entry point."""
    # this process validates its own files only: pydantic's plugin discovery (it scans every installed
    # package's entry points, ~20-30 ms) is skipped unless the user's environment says otherwise
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    # no command renders with MuJoCo (the viewer is meshcat's): its GL library is not loaded (~15 ms of an
    # MJCF command) unless the user's environment names one
    os.environ.setdefault("MUJOCO_GL", "disable")
    cli(prog_name="dexmanip")
