"""``dexmanip trajectory FILE``: the object moves along a known path, the contacts stay, the posture follows."""

from __future__ import annotations

from pathlib import Path

import click

from .common import (
    _html_path,
    _inputs,
    _opt_camera,
    _opt_force,
    _opt_format,
    _opt_metric,
    _opt_out_dir,
    _opt_package_dir,
    _run_viewer,
    _user_errors,
    cli,
)


@cli.command("trajectory")
@click.argument("trajectory_file", type=click.Path(dir_okay=False))
@click.option(
    "--base",
    "base_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Follow the path from this grasp file instead of the file's base (e.g. an optimiser's best.yaml).",
)
@_opt_metric
@_opt_out_dir("Folder for trajectory.json and trajectory.png [default: out/trajectories/<trajectory name>].")
@click.option("--no-plot", is_flag=True, help="Do not draw trajectory.png.")
@click.option(
    "--html",
    "html_out",
    type=click.Path(dir_okay=False),
    default=None,
    help="Also write the hand and object moving along the path as one standalone HTML FILE (a meshcat "
    "animation, one frame per ok waypoint; `dexmanip view`'s --html; -o here is --out-dir).",
)
@click.option(
    "--view",
    "live",
    is_flag=True,
    help="Then show the animation in the live meshcat viewer (as `dexmanip view`; Ctrl-C stops it).",
)
@click.option("--no-browser", is_flag=True, help="With --view: do not open a web browser (headless server).")
@_opt_camera
@click.option(
    "--fps",
    type=click.IntRange(1, 120),
    default=5,
    show_default=True,
    help="Frames (waypoints) per second of the animation.",
)
@_opt_format
@click.option(
    "--max-waypoints",
    type=click.IntRange(min=2),
    default=10_000,
    show_default=True,
    help="Budget: the most waypoints a trajectory file may ask for.",
)
@_opt_force
@_opt_package_dir
@_user_errors
def trajectory(
    trajectory_file: str,
    base_file: str | None,
    metric_kind: str | None,
    out_dir: str | None,
    no_plot: bool,
    html_out: str | None,
    live: bool,
    no_browser: bool,
    camera: str,
    fps: int,
    fmt: str,
    max_waypoints: int,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Follow a known object path with the contacts fixed: IK waypoint by waypoint, M along the tangent.

    Each waypoint gets its posture, M along the path's tangent (M_v / M_f along the CoM's motion, M_w
    about the rotation axis), the grasp quality, joint-limit margins and the deepest collision. The run
    stops at the first failing waypoint and says why (a finding, exit code 0: JSON "completed": false).
    Writes trajectory.json and trajectory.png; --html writes the animation as a page, --view shows it live.
    """
    import json

    from ..io.outputs import safe_name
    from ..io.trajectories import load_trajectory, write_trajectory
    from ..present import render_records
    from ..trajectory.follow import follow

    html_path = None if html_out is None else _html_path(html_out, "--html")  # a bad name before the solve
    base = None if base_file is None else str(Path(base_file).resolve())  # relative to here, not to the file
    problem = load_trajectory(
        trajectory_file, max_waypoints=max_waypoints, package_dirs=package_dirs, metric=metric_kind, base=base
    )
    result = follow(problem)
    png = None
    if not no_plot:
        from ..viz.trajectory_plot import plot_trajectory

        png = plot_trajectory(result).png
    out = Path(out_dir) if out_dir is not None else Path("out") / "trajectories" / safe_name(problem.name)
    inputs = tuple(_inputs(*problem.inputs, trajectory_file))
    paths = write_trajectory(result, out, png=png, inputs=inputs, force=force)
    drawn = None
    if html_path is not None:
        from ..viz.trajectory_view import export_trajectory_html

        drawn = export_trajectory_html(result, html_path, inputs=inputs, force=force, fps=fps, camera=camera)
        paths = [*paths, html_path]
    if fmt == "json":
        click.echo(json.dumps({**result.to_dict(), "files": [str(p) for p in paths]}, indent=2))
    elif fmt == "csv":  # the waypoints alone, so that stdout is one CSV
        click.echo(render_records(result.records(), "csv"))
    else:
        click.echo(result.describe())
        click.echo("")
        click.echo(render_records(result.records(), fmt))
        click.echo("")
        kinds = {".png": "plot", ".html": "animation", ".htm": "animation"}
        for path in paths:
            click.echo(f"{kinds.get(path.suffix.lower(), 'result')}: {path}")
        if drawn is not None:
            size = "" if drawn.size_bytes is None else f", {drawn.size_bytes / 1e6:.2f} MB"
            click.echo(f"{drawn.summary()} (standalone page{size})")
    if live:
        from ..viz.trajectory_view import show_trajectory

        viewer = show_trajectory(result, open_browser=not no_browser, fps=fps, camera=camera)
        _run_viewer(viewer, viewer.scene.legend_lines())
