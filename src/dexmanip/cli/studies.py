"""``dexmanip compare``, ``sweep``, ``optimize`` and ``study``: many grasps."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import click

from .common import (
    MAX_CANDIDATES,
    MAX_DESIGNS,
    MAX_IK_RESTARTS,
    MAX_WORK,
    TABLES,
    F,
    _emit,
    _inputs,
    _opt_budget,
    _opt_coupling,
    _opt_coupling_over_file,
    _opt_force,
    _opt_format,
    _opt_metric,
    _opt_no_progress,
    _opt_out_dir,
    _opt_output,
    _opt_package_dir,
    _opt_task_direction,
    _user_errors,
    cli,
)

if TYPE_CHECKING:
    pass


@cli.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@_opt_task_direction()
@_opt_metric
@_opt_coupling_over_file
@_opt_format
@_opt_output
@_opt_force
@_opt_package_dir
@_user_errors
def compare(
    files: tuple[str, ...],
    task_direction: tuple[float, float, float] | None,
    metric_kind: str | None,
    coupling: str | None,
    fmt: str,
    output: str | None,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Compare contact sets: one row per set (M along the task direction, maxima, isotropy, IK, status).

    FILES is one comparison file (with `sets:`), or several grasp files compared as they are.
    """
    from ..api import compare as compare_sets
    from ..io.files import read_data_file

    first = read_data_file(files[0]) if len(files) == 1 else None
    source: str | list[str] = files[0] if isinstance(first, dict) and "sets" in first else list(files)
    if isinstance(source, list):  # grasp files compared as they are: refuse the other kinds of file
        from ..errors import ConfigurationError, DexmanipError
        from ..io.files import refuse_other_kind

        for f in files:
            try:
                data = first if first is not None else read_data_file(f)
            except DexmanipError:
                continue  # an unreadable file is its own `invalid` row; the others are compared
            if isinstance(data, dict) and "sets" in data:
                raise ConfigurationError(
                    f"{f} is a comparison file: it is compared alone (`dexmanip compare {f}`); several files "
                    "are grasp files compared as they are"
                )
            refuse_other_kind(data, f, "grasp")
    result = compare_sets(
        source,
        task_direction=task_direction,
        metric=metric_kind,
        coupling=coupling,
        package_dirs=package_dirs,
    )
    _emit(result.render(fmt), output, list(files), force, "comparison")


def _opt_cluster(default_workers: str) -> Callable[[F], F]:
    """``--scheduler ADDRESS`` and ``--workers N``: where the work runs (Dask), the same on every command."""

    def wrap(f: F) -> F:
        f = click.option(
            "--workers",
            type=click.IntRange(min=0),
            default=None,
            help=f"Worker processes of a local Dask cluster on 127.0.0.1 [default: {default_workers}]; "
            "0: no Dask, in this process.",
        )(f)
        return click.option(
            "--scheduler",
            default=None,
            metavar="ADDRESS",
            help="Run on an existing Dask cluster: its scheduler's address (tcp://host:port). Workers read "
            "the files by path: they need them at the same paths.",
        )(f)

    return wrap


@cli.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@_opt_task_direction(multiple=True)
@_opt_metric
@_opt_coupling
@click.option("--top-k", type=click.IntRange(0, 1000), default=None, help="How many best candidates to write.")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Override the file's seed (samples, IK).")
@_opt_out_dir("Folder for the candidate table, top-k grasp files and summary [default: out/sweeps/<sweep name>].")
@click.option(
    "--table",
    "table_format",
    type=click.Choice(TABLES),
    default=TABLES[0],
    show_default=True,
    help="Candidate table format: Parquet (columnar, compact) or CSV.",
)
@_opt_format
@_opt_budget("--max-candidates", MAX_CANDIDATES, "the most candidates a sweep file may ask for.")
@_opt_budget("--max-ik-restarts", MAX_IK_RESTARTS, "the most IK restarts a sweep file may ask for.", minimum=0)
@_opt_cluster("none: no Dask, in this process")
@_opt_no_progress
@_opt_force
@_opt_package_dir
@_user_errors
def sweep(
    sweep_file: str,
    task_direction: tuple[tuple[float, float, float], ...],
    metric_kind: str | None,
    coupling: str,
    top_k: int | None,
    seed: int | None,
    out_dir: str | None,
    table_format: str,
    fmt: str,
    max_candidates: int,
    max_ik_restarts: int,
    scheduler: str | None,
    workers: int | None,
    no_progress: bool,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Sweep candidate contacts: IK, discard unreachable/colliding, rank, write the table and top-k grasp files.

    With --workers N or --scheduler ADDRESS the IK and the metrics run on Dask; the table is the same.
    """
    import json

    from ..api import sweep as run_sweep
    from ..formatting import shown_path
    from ..io.outputs import safe_name
    from ..io.tables import sweep_summary, write_sweep

    try:
        result = run_sweep(
            sweep_file,
            task_directions=[list(d) for d in task_direction] or None,
            metric=metric_kind,
            top_k=top_k,
            seed=seed,
            coupling=coupling,
            max_candidates=max_candidates,
            max_ik_restarts=max_ik_restarts,
            package_dirs=package_dirs,
            scheduler=scheduler,
            workers=workers,
            progress=False if no_progress else None,
        )
        problem = result.problem
        out = Path(out_dir) if out_dir is not None else Path("out") / "sweeps" / safe_name(problem.name)
        paths = write_sweep(
            result, out, fmt=table_format, top_k=top_k, inputs=tuple(_inputs(*problem.inputs, sweep_file)), force=force
        )
    except KeyboardInterrupt:
        click.echo(
            "dexmanip: interrupted; no complete result was written (a folder already started says "
            "`complete: false` in its manifest). Run the same command again.",
            err=True,
        )
        sys.exit(130)
    if fmt == "json":
        click.echo(json.dumps({**sweep_summary(result), "files": [str(p) for p in paths]}, indent=2))
        return
    if fmt == "csv":  # the top-k table alone, so that stdout is one CSV
        click.echo(result.table(fmt="csv"))
        return
    click.echo(f"Sweep {problem.name!r}: {problem.metric} metric, hand {shown_path(problem.hand.source)}")
    if problem.task_directions is not None:
        dirs = ", ".join("[" + " ".join(f"{x:+.3f}" for x in d) + "]" for d in problem.task_directions)
        click.echo(f"task direction(s) (world): {dirs}; score = smallest M over them")
    else:
        click.echo("no task direction: score = the metric's minimum over all directions")
    click.echo(result.summary.describe())
    if result.why_none_ok():
        click.echo(result.why_none_ok())
    if len(result.top()):
        click.echo("")
        click.echo(result.table(fmt=fmt))
    click.echo("")
    click.echo(f"all candidates: {paths[0]}")
    for path in paths[1:-1]:
        click.echo(f"top grasp file: {path}")
    click.echo(f"summary: {paths[-1]}")


@cli.command()
@click.argument("optimization_file", type=click.Path(dir_okay=False))
@_opt_task_direction(multiple=True)
@_opt_metric
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Override the file's seed (samples, IK).")
@click.option("--starts", type=click.IntRange(min=0), default=None, help="Override the file's number of starts.")
@_opt_out_dir("Folder for best.yaml and result.json [default: out/optimizations/<optimisation name>].")
@_opt_format
@_opt_budget("--max-starts", 64, "the most starts a file may ask for.", minimum=0)
@_opt_budget("--max-candidates", MAX_CANDIDATES, "the most coarse candidates (the per-contact samples' product).")
@_opt_budget("--max-ik-restarts", MAX_IK_RESTARTS, "the most IK restarts a file may ask for.", minimum=0)
@_opt_budget("--max-work", MAX_WORK, "the run's work estimate (see the README's budgets).")
@_opt_no_progress
@click.option(
    "--max-seconds",
    type=click.FloatRange(min=0.0),
    default=None,
    help="Time budget [s]: stop there and return the best feasible grasp found so far (0: the base grasp).",
)
@_opt_force
@_opt_package_dir
@_user_errors
def optimize(
    optimization_file: str,
    task_direction: tuple[tuple[float, float, float], ...],
    metric_kind: str | None,
    seed: int | None,
    starts: int | None,
    out_dir: str | None,
    fmt: str,
    max_starts: int,
    max_candidates: int,
    max_ik_restarts: int,
    max_work: int,
    no_progress: bool,
    max_seconds: float | None,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Problem 2: the posture and contact points maximising M along the task direction(s), under constraints.

    Writes best.yaml (a grasp file with explicit joints: analyze, view and compare read it) and result.json
    (value, base value, constraint report, every start; max_seconds, budget_exhausted). Exit code 1 when no
    start satisfies the constraints (also when --max-seconds ran out before a feasible grasp was found).
    """
    import json

    from ..io.optimizations import load_optimization, optimization_summary, write_optimization
    from ..io.outputs import safe_name
    from ..present import render_records
    from ..studies.optimize import optimize as solve_optimization

    problem = load_optimization(
        optimization_file,
        max_starts=max_starts,
        max_candidates=max_candidates,
        max_ik_restarts=max_ik_restarts,
        max_work=max_work,
        package_dirs=package_dirs,
        task_direction=[list(d) for d in task_direction] or None,
        metric=metric_kind,
        seed=seed,
        starts=starts,
    )
    result = solve_optimization(problem, progress=False if no_progress else None, max_seconds=max_seconds)
    out = Path(out_dir) if out_dir is not None else Path("out") / "optimizations" / safe_name(problem.name)
    paths = write_optimization(
        result, out, inputs=tuple(_inputs(*result.problem.inputs, optimization_file)), force=force
    )
    if fmt == "json":
        click.echo(json.dumps({**optimization_summary(result), "files": [str(p) for p in paths]}, indent=2))
    elif fmt == "csv":  # the starts alone, so that stdout is one CSV
        click.echo(render_records(result.records(), "csv"))
    else:
        click.echo(result.describe(fmt))
        click.echo("")
        click.echo(f"best grasp: {paths[0]} (dexmanip analyze, view and compare read it)")
        click.echo(f"result: {paths[1]}")
        for path in paths[2:]:  # with a trajectory: best_trajectory.yaml
            click.echo(f"path: {path} (dexmanip trajectory follows the best grasp along it)")
    if not result.is_feasible():
        sys.exit(1)


@cli.command()
@click.argument("study_file", type=click.Path(dir_okay=False))
@_opt_out_dir(
    "Folder for the designs table, top-k grasp files and summary [default: out/studies/<study name>]. "
    "A rerun into the same folder resumes: only the designs not done yet run."
)
@_opt_cluster("one per CPU")
@click.option(
    "--top-k", type=click.IntRange(0, 1000), default=None, help="How many best designs' grasp files to write."
)
@_opt_budget("--max-designs", MAX_DESIGNS, "the most designs a study file may ask for.")
@_opt_budget("--max-candidates", MAX_CANDIDATES, "the most candidates each design's sweep may ask for.")
@_opt_budget("--max-ik-restarts", MAX_IK_RESTARTS, "the most IK restarts the base sweep may ask for.", minimum=0)
@click.option(
    "--no-progress",
    is_flag=True,
    help="No progress bar and no cluster addresses on stderr (they are shown only on a terminal anyway).",
)
@click.option(
    "--force",
    is_flag=True,
    help="Start over: discard the results already in the folder (also another study's) and overwrite files "
    "dexmanip did not write.",
)
@_opt_format
@_opt_package_dir
@_user_errors
def study(
    study_file: str,
    out_dir: str | None,
    scheduler: str | None,
    workers: int | None,
    top_k: int | None,
    max_designs: int,
    max_candidates: int,
    max_ik_restarts: int,
    no_progress: bool,
    force: bool,
    fmt: str,
    package_dirs: tuple[str, ...],
) -> None:
    """Run a hand-design study: every design's sweep on Dask, a resumable Parquet table, the best designs."""
    import json

    from ..api import study as run_study
    from ..errors import ConfigurationError
    from ..io.outputs import safe_name
    from ..io.studies import load_study
    from ..present import render_records

    if scheduler is not None and workers is not None:
        raise ConfigurationError("give --scheduler ADDRESS or --workers N, not both")
    problem = load_study(
        study_file,
        max_designs=max_designs,
        max_candidates=max_candidates,
        max_ik_restarts=max_ik_restarts,
        package_dirs=package_dirs,
        top_k=top_k,
    )
    out = Path(out_dir) if out_dir is not None else Path("out") / "studies" / safe_name(problem.name)
    try:
        result = run_study(
            problem, out, scheduler=scheduler, workers=workers, progress=False if no_progress else None, force=force
        )
    except KeyboardInterrupt:
        click.echo(
            f"dexmanip: interrupted; the designs finished so far are kept in {out}/designs. "
            "Run the same command again to resume.",
            err=True,
        )
        sys.exit(130)
    if fmt == "json":
        click.echo(json.dumps({**result.summary, "files": [str(p) for p in result.files]}, indent=2))
        return
    if fmt == "csv":  # the best designs alone, so that stdout is one CSV
        click.echo(render_records(result.records(), "csv", columns=result.record_columns()))
        return
    click.echo(result.describe(fmt))
    click.echo("")
    click.echo(f"designs table: {out / 'designs'} (one Parquet partition per batch of results)")
    for path in result.files[:-1]:
        click.echo(f"top design grasp file: {path}")
    click.echo(f"summary: {result.files[-1]}")
