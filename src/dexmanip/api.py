"""The Python API of every command: load, place, analyse, compare and sweep in a few lines.

Each function takes objects or files and returns the result objects the command line prints::

    import dexmanip as dm

    grasp = dm.load_grasp("models/grasps/paper_s1.yaml")     # a description: nothing solved yet
    result = dm.analyze(grasp)                               # IK if needed, then every metric
    ranking = dm.compare("models/comparisons/paper_s1_vs_s2.yaml", task_direction=[1, 0, 0])
    print(ranking.render("markdown"))
    print(dm.capacity("models/grasps/paper_s1.yaml", [0, 0, 1]).force.value)   # [N], under the joint limits
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .collision import PENETRATION_TOLERANCE
from .errors import ConfigurationError
from .grasp import Grasp, PlacedGrasp
from .io.comparisons import comparison_of_files, load_comparison
from .io.files import load_grasp
from .io.sweeps import MAX_CANDIDATES, MAX_IK_RESTARTS, load_sweep
from .io.tables import TABLE_FORMATS, write_sweep
from .studies.compare import ComparisonResult, SetFailure
from .studies.compare import compare as compare_grasps
from .studies.study import StudyProblem, StudyResult
from .studies.sweep import SweepProblem, SweepResult, solve_sweep
from .vocabulary import Coupling, Metric

__all__ = ["capacity", "compare", "load_grasp", "optimize", "sweep", "trajectory"]


def compare(
    source: str | Path | Sequence[str | Path | Grasp | PlacedGrasp | Any],
    *,
    task_direction: Sequence[float] | np.ndarray | None = None,
    metric: Metric | str | None = None,
    coupling: Coupling | str | None = None,
    penetration_tolerance: float | None = None,
    package_dirs: tuple[str, ...] = (),
    name: str | None = None,
) -> ComparisonResult:
    """Rank contact sets by M(p_task): a comparison file, or grasps (files or objects) given directly.

    Parameters
    ----------
    source
        A comparison file (see :mod:`dexmanip.io.comparisons`), or a list of grasp files,
        :class:`~dexmanip.grasp.Grasp`, :class:`~dexmanip.grasp.PlacedGrasp` or analyses.
    task_direction, metric, coupling, penetration_tolerance
        Override the file's values (defaults without a file: no direction, velocity, pure, 0.2 mm).
    package_dirs
        Extra folders for ``package://`` paths of the hands.
    name
        The comparison's name (default: the file's).

    Returns
    -------
    ComparisonResult
        One row per set, ranked by M(p_task) when there is a task direction; ``render(fmt)`` prints it.
    """
    if penetration_tolerance is not None and not (
        isinstance(penetration_tolerance, int | float) and 0.0 <= float(penetration_tolerance) < float("inf")
    ):
        raise ConfigurationError(
            f"penetration_tolerance must be a finite length >= 0 [m], got {penetration_tolerance!r}"
        )
    if not isinstance(source, str | Path):
        if not isinstance(source, Sequence) or isinstance(source, bytes):
            raise ConfigurationError(
                f"compare takes a comparison file or a list of grasps (files or objects), got {type(source).__name__}"
            )
        if not source:
            raise ConfigurationError("compare needs at least one contact set (a comparison file or grasps)")
    if isinstance(source, str | Path):
        cmp = load_comparison(source)
    elif all(isinstance(s, str | Path) for s in source):
        cmp = comparison_of_files([Path(str(s)) for s in source], name=name or "comparison")
    else:
        items: list[Any] = []
        for s in source:
            items.append(load_grasp(s, package_dirs=package_dirs) if isinstance(s, str | Path) else s)
        return compare_grasps(
            items,
            task_direction=task_direction,
            metric=metric or Metric.VELOCITY,
            coupling=coupling or Coupling.PURE,
            penetration_tolerance=PENETRATION_TOLERANCE if penetration_tolerance is None else penetration_tolerance,
            name=name or "comparison",
        )
    entries: list[Grasp | SetFailure] = cmp.build(package_dirs)
    return compare_grasps(
        entries,
        task_direction=cmp.task_direction if task_direction is None else task_direction,
        metric=cmp.metric if metric is None else metric,
        coupling=cmp.coupling if coupling is None else coupling,
        penetration_tolerance=cmp.penetration_tolerance if penetration_tolerance is None else penetration_tolerance,
        name=name or cmp.name,
        names=[r.name for r in cmp.recipes],
    )


def sweep(
    source: str | Path | SweepProblem,
    *,
    out_dir: str | Path | None = None,
    table_format: str = "parquet",
    top_k: int | None = None,
    task_directions: Sequence[Sequence[float]] | np.ndarray | None = None,
    metric: Metric | str | None = None,
    seed: int | None = None,
    coupling: Coupling | str = Coupling.PURE,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    package_dirs: tuple[str, ...] = (),
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = False,
    force: bool = False,
) -> SweepResult:
    """Solve a sweep (a sweep file or a built problem) and, with ``out_dir``, write its results.

    The folder gets ``candidates.parquet`` (or ``.csv`` with ``table_format="csv"``), the top-k grasp
    files with explicit joints and ``summary.json``, through a claimed output folder (atomic files, a
    manifest; a second concurrent run into the same folder is refused).

    With ``workers`` (local Dask worker processes, >= 1) or ``scheduler`` (an existing Dask cluster's
    address) the IK of the point tuples and the metrics of the candidates run on Dask
    (:mod:`dexmanip.distributed`); the result is the serial run's. The workers rebuild the sweep from its
    file, so this needs a file, not a built problem. ``workers=0`` (or neither) runs here.

    Returns
    -------
    SweepResult
        Status and metrics of every candidate, ranked.
    """
    if table_format not in TABLE_FORMATS:
        raise ConfigurationError(f"table_format must be {' or '.join(map(repr, TABLE_FORMATS))}, got {table_format!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 0):
        raise ConfigurationError(f"workers must be an integer >= 0 (0: in this process), got {workers!r}")
    on_dask = scheduler is not None or (workers is not None and workers > 0)
    load: dict[str, Any] = {}
    if isinstance(source, SweepProblem):
        if on_dask:
            raise ConfigurationError("a sweep on Dask needs its sweep file: each worker rebuilds the sweep from it")
        problem = source
        inputs: tuple[str | Path, ...] = ()
    else:
        dirs = None if task_directions is None else [list(map(float, d)) for d in np.atleast_2d(task_directions)]
        load = {
            "max_candidates": max_candidates,
            "max_ik_restarts": max_ik_restarts,
            "coupling": str(Coupling.parse(coupling, "coupling")),
            "package_dirs": tuple(str(Path(d).resolve()) for d in package_dirs),
            "metric": None if metric is None else str(metric),
            "task_direction": dirs,
            "top_k": top_k,
            "seed": seed,
        }
        problem = load_sweep(source, **load)
        inputs = problem.inputs or (source,)
    if on_dask:
        from .distributed import solve_sweep_on, sweep_recipe

        assert not isinstance(source, SweepProblem)
        result = solve_sweep_on(
            problem, sweep_recipe(source, **load), scheduler=scheduler, workers=workers, progress=progress
        )
    else:
        result = solve_sweep(problem, progress=progress)
    if out_dir is not None:
        write_sweep(result, out_dir, fmt=table_format, top_k=top_k, inputs=inputs, force=force)
    return result


def optimize(
    source: str | Path | Any,
    *,
    out_dir: str | Path | None = None,
    task_directions: Sequence[Sequence[float]] | np.ndarray | None = None,
    metric: Metric | str | None = None,
    seed: int | None = None,
    starts: int | None = None,
    package_dirs: tuple[str, ...] = (),
    progress: bool | None = False,
    force: bool = False,
) -> Any:
    """Problem 2: the best grasp for the task direction(s), under constraints.

    ``source`` is an optimisation file or a built problem; with ``out_dir`` the run writes ``best.yaml``
    and ``result.json`` there (see :mod:`dexmanip.studies.optimize`).

    Returns
    -------
    OptimizationResult
        The best grasp (explicit joints), its value, the base's, the constraint report, every start.
    """
    from .io.optimizations import load_optimization, write_optimization
    from .studies.optimize import OptimizationProblem
    from .studies.optimize import optimize as solve_optimization

    inputs: tuple[str | Path, ...] = ()
    if isinstance(source, OptimizationProblem):
        problem = source
    else:
        dirs = None if task_directions is None else [list(map(float, d)) for d in np.atleast_2d(task_directions)]
        problem = load_optimization(
            source,
            package_dirs=package_dirs,
            task_direction=dirs,
            metric=None if metric is None else str(metric),
            seed=seed,
            starts=starts,
        )
        inputs = problem.inputs or (source,)
    result = solve_optimization(problem, progress=progress)
    if out_dir is not None:
        write_optimization(result, out_dir, inputs=inputs, force=force)
    return result


def trajectory(
    source: str | Path | Any,
    *,
    out_dir: str | Path | None = None,
    metric: Metric | str | None = None,
    package_dirs: tuple[str, ...] = (),
    force: bool = False,
    **settings: Any,
) -> Any:
    """Follow a known object trajectory: the contacts stay, the posture follows (:mod:`dexmanip.trajectory`).

    ``source`` is a trajectory file (:mod:`dexmanip.io.trajectories`) or a built
    :class:`~dexmanip.trajectory.TrajectoryProblem`; ``metric`` and ``settings`` (``max_joint_step``,
    ``penetration_tolerance``, ...) override the file's. With ``out_dir`` the run writes ``trajectory.json``
    there (the command line adds the plot).

    Returns
    -------
    TrajectoryResult
        The waypoints up to the first failure: posture, M along the tangent, quality, margins, status.
    """
    from .io.trajectories import load_trajectory, write_trajectory
    from .trajectory.follow import TrajectoryProblem, follow

    inputs: tuple[str | Path, ...] = ()
    if isinstance(source, TrajectoryProblem):
        problem = source
    else:
        problem = load_trajectory(
            source, package_dirs=package_dirs, metric=None if metric is None else str(metric), **settings
        )
        inputs = problem.inputs or (source,)
    result = follow(problem)
    if out_dir is not None:
        write_trajectory(result, out_dir, inputs=inputs, force=force)
    return result


def study(
    source: str | Path | StudyProblem,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    top_k: int | None = None,
    max_designs: int | None = None,
    max_candidates: int = MAX_CANDIDATES,
    max_ik_restarts: int = MAX_IK_RESTARTS,
    package_dirs: tuple[str, ...] = (),
    progress: bool | None = False,
    force: bool = False,
) -> StudyResult:
    """Run a hand-design study (a study file or a built problem) into ``out_dir``; resumes an earlier run there.

    Every design's sweep runs as a Dask task (:mod:`dexmanip.distributed`): on a new local cluster of
    ``workers`` processes (None: one per CPU; 0: in this process, no Dask) or on the cluster at
    ``scheduler``. ``out_dir`` gets the designs table (Parquet partitions, written as results arrive), the
    best designs' grasp files and ``summary.json``.

    Returns
    -------
    StudyResult
        Every design's row (earlier runs' included), the top designs and where they ran.
    """
    from .distributed import run_study
    from .io.studies import MAX_DESIGNS, load_study

    if isinstance(source, StudyProblem):
        problem = source
    else:
        problem = load_study(
            source,
            max_designs=MAX_DESIGNS if max_designs is None else max_designs,
            max_candidates=max_candidates,
            max_ik_restarts=max_ik_restarts,
            package_dirs=package_dirs,
            top_k=top_k,
        )
    return run_study(problem, out_dir, scheduler=scheduler, workers=workers, progress=progress, force=force)


def capacity(
    grasp: str | Path | Grasp | PlacedGrasp,
    direction: Sequence[float] | np.ndarray,
    *,
    axis: Sequence[float] | np.ndarray | None = None,
    model: str | None = None,
    friction: float | None = None,
    cone_edges: int | None = None,
    torsional_friction: float | None = None,
    package_dirs: tuple[str, ...] = (),
) -> Any:
    """The force [N], moment [N m], velocity [m/s] and angular velocity [rad/s] capacities along a direction.

    Each is an exact LP under the hand's effort and velocity limits (the model's, or the grasp file's
    ``limits``) and friction pyramids: see :mod:`dexmanip.capacity`. ``grasp`` is a grasp file or object;
    ``direction`` d (world frame, normalised) is that of the force and the translation, ``axis`` k (default
    d) that of the moment and the rotation. ``model`` defaults to the grasp's contact model, or
    ``hard_finger`` when that is ``paper``; ``friction`` 0.5, ``cone_edges`` 8 and ``torsional_friction``
    1 mm unless given.

    Returns
    -------
    dexmanip.capacity.GraspCapacity
        ``.force``, ``.torque``, ``.velocity``, ``.angular_velocity`` (value, limiting joints, the contact
        forces or joint speeds that reach it); ``dexmanip.capacity.present.render_capacity`` prints it.
    """
    from .capacity.lp import DEFAULT_CONE_EDGES, DEFAULT_FRICTION, DEFAULT_TORSIONAL_FRICTION
    from .capacity.lp import capacity as capacity_of_grasp

    g = load_grasp(grasp, package_dirs=package_dirs) if isinstance(grasp, str | Path) else grasp
    return capacity_of_grasp(
        g,
        direction,
        axis=axis,
        model=model,
        friction=DEFAULT_FRICTION if friction is None else friction,
        cone_edges=DEFAULT_CONE_EDGES if cone_edges is None else cone_edges,
        torsional_friction=DEFAULT_TORSIONAL_FRICTION if torsional_friction is None else torsional_friction,
    )
