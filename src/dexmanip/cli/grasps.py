"""``dexmanip analyze``, ``metric``, ``capacity`` and ``reproduce``: one grasp's numbers."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from .common import (
    _emit,
    _finite_directions,
    _inputs,
    _load_analysis,
    _opt_contact_friction,
    _opt_coupling,
    _opt_force,
    _opt_format,
    _opt_model,
    _opt_output,
    _opt_package_dir,
    _opt_task_direction,
    _output_path,
    _user_errors,
    cli,
)

if TYPE_CHECKING:
    pass


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@_opt_model
@_opt_coupling
@click.option("--json", "as_json", is_flag=True, help="Same as --format json.")
@_opt_format
@_opt_output
@_opt_force
@_opt_package_dir
@_user_errors
def analyze(
    grasp_file: str,
    model: str | None,
    coupling: str,
    as_json: bool,
    fmt: str,
    output: str | None,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Analyse a grasp file: matrices, directional metrics, optima, ellipsoids, warnings."""
    result = _load_analysis(grasp_file, model, coupling, package_dirs)
    if as_json or fmt == "json":
        import json

        text = json.dumps(result.to_dict(), indent=2)
    elif fmt == "csv":  # one row per metric: Problem 1 and the global measures
        from ..present import render_records
        from ..report import analysis_values

        text = render_records(analysis_values(result), "csv")
    elif fmt == "markdown":
        from ..report import analysis_markdown

        text = analysis_markdown(result)
    else:
        from ..report import analysis_report

        text = analysis_report(result)
    _emit(text, output, [grasp_file], force, "analysis")


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@click.option(
    "--task-direction",
    "--direction",
    "direction",
    nargs=3,
    type=float,
    required=True,
    metavar="X Y Z",
    help="Direction p (or rotation axis k) in the world frame (normalised; not zero).",
)
@_opt_model
@_opt_coupling
@_opt_format
@_opt_output
@_opt_force
@_opt_package_dir
@_user_errors
def metric(
    grasp_file: str,
    direction: tuple[float, float, float],
    model: str | None,
    coupling: str,
    fmt: str,
    output: str | None,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Print M_v(p), M_w(k) and M_f(p) of a grasp along one direction."""
    from ..directions import normalize_directions
    from ..report import metric_report, metric_values

    p = normalize_directions(direction)
    result = _load_analysis(grasp_file, model, coupling, package_dirs)
    if fmt == "table":
        text = metric_report(result, p)
    else:
        from ..present import render_records

        text = render_records(metric_values(result, p), fmt)
    _emit(text, output, [grasp_file], force, "metrics")


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@_opt_task_direction()
@click.option(
    "--axis",
    nargs=3,
    type=float,
    default=None,
    callback=_finite_directions,
    metavar="X Y Z",
    help="Axis k of the moment and rotation capacities [default: the task direction].",
)
@_opt_contact_friction
@_opt_model
@_opt_format
@_opt_output
@_opt_force
@_opt_package_dir
@_user_errors
def capacity(
    grasp_file: str,
    task_direction: tuple[float, ...] | None,
    axis: tuple[float, ...] | None,
    friction: float,
    cone_edges: int,
    torsional_friction: float,
    model: str | None,
    fmt: str,
    output: str | None,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Force [N], moment [N m], speed [m/s] and angular speed [rad/s] the grasp can reach along a direction.

    Exact LPs under the joints' effort and velocity limits (`dexmanip info` lists them; a grasp file's
    `limits:` replaces them) and friction pyramids. Default contact model: the file's, hard_finger for paper.
    """
    from ..api import capacity as capacity_of
    from ..capacity.present import render_capacity

    if not task_direction:
        raise click.UsageError("give --task-direction X Y Z (world frame)")
    result = capacity_of(
        grasp_file,
        task_direction,
        axis=axis or None,
        model=model,
        friction=friction,
        cone_edges=cone_edges,
        torsional_friction=torsional_friction,
        package_dirs=package_dirs,
    )
    _emit(render_capacity(result, fmt), output, [grasp_file], force, "capacities")


#: Where `dexmanip reproduce` writes its JSON unless -o says otherwise (its own file: rewritten freely).
REPRODUCTION_JSON = Path("out") / "reproduction.json"


@cli.command()
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help=f"Where to write the JSON version of the table [default: {REPRODUCTION_JSON}].",
)
@_opt_format
@_opt_force
@_user_errors
def reproduce(output: str | None, fmt: str, force: bool) -> None:
    """The seed paper's S1/S2 table beside dexmanip's numbers, with the erratum for each difference."""
    import json

    from ..io.outputs import atomic_write
    from ..present import render_records
    from ..reproduce import reproduce_paper

    report = reproduce_paper()
    data = report.to_dict()
    if fmt == "json":
        click.echo(json.dumps(data, indent=2))
    elif fmt == "csv":
        click.echo(render_records(data["rows"], "csv"))  # type: ignore[arg-type]
    else:
        click.echo(report.render(fmt))
    target = _output_path(str(REPRODUCTION_JSON if output is None else output))
    atomic_write(target, json.dumps(data, indent=2) + "\n", inputs=_inputs(), force=force, owned=output is None)
    click.echo(f"JSON written to {target}", err=True)
