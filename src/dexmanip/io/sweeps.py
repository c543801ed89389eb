"""Sweep files: a base grasp and regions of candidate contact points, read into a sweep problem.

.. code-block:: yaml

    name: s1_heights
    base: ../grasps/paper_s1.yaml      # grasp file (relative to this file) or an inline mapping
    metric: velocity                   # velocity | angular | force
    task_direction: [0, 0, 1]          # one direction, or a list of them (world frame)
    seed: 0                            # seeds the random samples and the IK restarts
    top_k: 5
    ik_restarts: 4                     # seeded random IK restarts after the first start fails
    penetration_tolerance: 2.0e-4      # [m]
    regions:                           # by contact name; contacts not listed keep their base point
      c1: {azimuth_deg: [150, 210], elevation_deg: [-30, 40], grid: [7, 8]}
      c2: {azimuth_deg: [270, 330], elevation_deg: [-30, 40], samples: 20}

The file cannot raise its own budgets: the number of candidates and of IK restarts are bounded by the
caller (``--max-candidates``, ``--max-ik-restarts`` on the command line), checked before anything is
sampled. See :mod:`dexmanip.studies.sweep` for what a region is and how candidates are scored.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..directions import normalize_directions
from ..errors import ConfigurationError, GraspSpecError, InvalidDirection
from ..studies.sweep import MAX_CANDIDATES, Region, SweepProblem, sweep_problem
from ..vocabulary import Coupling
from .files import base_grasp, files_read, read_data_with_overrides, refuse_other_kind
from .schemas import SweepSpec, validate

__all__ = [
    "MAX_CANDIDATES",
    "MAX_IK_RESTARTS",
    "directions_array",
    "load_sweep",
    "read_sweep_spec",
    "regions_from_specs",
    "task_directions",
]

#: Default budget of IK restarts a file may ask for (raised on the command line, never by the file); the
#: candidates' budget is :data:`dexmanip.studies.sweep.MAX_CANDIDATES`.
MAX_IK_RESTARTS = 64


def directions_array(value: Any) -> np.ndarray:
    """Task directions (m, 3), unit, from one 3-vector or a list of them."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise InvalidDirection(f"expected [x, y, z] or a list of them, got shape {arr.shape}")
    return normalize_directions(arr)


def task_directions(value: Any, label: str, field: str) -> np.ndarray:
    """:func:`directions_array` of a file's ``field``; a :class:`GraspSpecError` naming it when invalid."""
    try:
        return directions_array(value)
    except InvalidDirection as exc:
        raise GraspSpecError(label, field, str(exc)) from None


def read_sweep_spec(
    data: object, label: str, *, prefix: str = "", max_ik_restarts: int = MAX_IK_RESTARTS
) -> tuple[SweepSpec, np.ndarray | None]:
    """A sweep's fields (a file, or a mapping at ``prefix`` inside one) validated, with its task directions.

    Its IK restarts are checked against the caller's budget ``max_ik_restarts``; the directions are unit
    vectors (m, 3), or None without ``task_direction``.

    Raises
    ------
    GraspSpecError
        Naming the file, the field and what was expected (also when the budget is exceeded).
    """
    spec: SweepSpec = validate(SweepSpec, data, label, prefix=prefix)

    def field(name: str) -> str:
        return ".".join(p for p in (prefix, name) if p)

    if spec.ik_restarts > max_ik_restarts:
        raise GraspSpecError(
            label,
            field("ik_restarts"),
            f"{spec.ik_restarts} exceeds the budget of {max_ik_restarts}; raise --max-ik-restarts",
        )
    dirs = None if spec.task_direction is None else task_directions(spec.task_direction, label, field("task_direction"))
    return spec, dirs


def regions_from_specs(specs: Mapping[str, Any]) -> dict[str, Region]:
    """Validated region specs (``azimuth_deg``, ``elevation_deg``, ``grid`` | ``samples``) as :class:`Region`."""
    return {
        name: Region(
            azimuth_deg=(r.azimuth_deg[0], r.azimuth_deg[1]),
            elevation_deg=(r.elevation_deg[0], r.elevation_deg[1]),
            grid=None if r.grid is None else (r.grid[0], r.grid[1]),
            samples=r.samples,
        )
        for name, r in specs.items()
    }


def load_sweep(
    path: str | Path,
    *,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    coupling: Coupling | str = Coupling.PURE,
    package_dirs: tuple[str, ...] = (),
    **overrides: Any,
) -> SweepProblem:
    """Read a sweep file into a :class:`~dexmanip.studies.sweep.SweepProblem`.

    ``overrides`` replace top-level fields (e.g. ``seed=3``, ``task_direction=[1, 0, 0]``).

    Raises
    ------
    GraspSpecError
        Naming the file, the field and what was expected (also when a budget is exceeded).
    """
    label = str(path)
    data = read_data_with_overrides(path, overrides)
    refuse_other_kind(data, label, "sweep")
    spec, dirs = read_sweep_spec(data, label, max_ik_restarts=max_ik_restarts)
    base, grasp_label, prefix = base_grasp(spec.base, label, package_dirs=package_dirs)
    regions = regions_from_specs(spec.regions)
    try:
        return sweep_problem(
            base,
            regions,
            name=spec.name or Path(path).stem,
            metric=spec.metric,
            task_directions=dirs,
            seed=spec.seed,
            top_k=spec.top_k,
            ik_restarts=spec.ik_restarts,
            penetration_tolerance=spec.penetration_tolerance,
            coupling=coupling,
            max_candidates=max_candidates,
            source=label,
            inputs=files_read(path, grasp_label, bool(prefix), base),
        )
    except ConfigurationError as exc:
        raise GraspSpecError(label, "regions", str(exc)) from None
