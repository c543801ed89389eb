"""``dexmanip view``, ``plot`` and ``plot-study``: pictures."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from .common import (
    _html_path,
    _inputs,
    _load_analysis,
    _opt_camera,
    _opt_contact_friction,
    _opt_coupling,
    _opt_force,
    _opt_model,
    _opt_package_dir,
    _output_path,
    _run_viewer,
    _user_errors,
    cli,
)

if TYPE_CHECKING:
    pass


@cli.command()
@click.argument("grasp_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    "--html",
    "html_out",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the scene as one standalone HTML FILE (opens in any browser, no server) and exit.",
)
@click.option("--no-browser", is_flag=True, help="Do not open a web browser (headless server).")
@_opt_camera
@_opt_model
@_opt_coupling
@click.option(
    "--scale",
    "fraction",
    type=click.FloatRange(min=0.01, max=100.0),
    default=1.5,
    show_default=True,
    help="Display scale: each ellipsoid's longest finite semi-axis is drawn this many object sizes.",
)
@click.option(
    "--capacity",
    "capacity_kind",
    type=click.Choice(["force", "velocity"]),
    default=None,
    help="Also draw this capacity polytope about the reference point: every resultant force [N] (or "
    "translation speed [m/s]) the joint limits allow, as LPs (see `dexmanip capacity`); scaled like the ellipsoids.",
)
@_opt_contact_friction
@_opt_force
@_opt_package_dir
@_user_errors
def view(
    grasp_files: tuple[str, ...],
    html_out: str | None,
    no_browser: bool,
    camera: str,
    model: str | None,
    coupling: str,
    fraction: float,
    capacity_kind: str | None,
    friction: float,
    cone_edges: int,
    torsional_friction: float,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Show grasps in meshcat: hand, object, contacts, reference point, ellipsoids, best/worst axes.

    The server listens on 127.0.0.1 only; several GRASP_FILES are shown side by side. Ctrl-C stops it.
    With --capacity, each grasp's force (or velocity) capacity polytope is drawn too, translucent.
    """
    from ..viz import export_html, show

    results = [_load_analysis(path, model, coupling, package_dirs) for path in grasp_files]
    polytopes = None
    if capacity_kind is not None:
        from ..capacity import build_capacity, capacity_polytope

        polytopes = []
        for r in results:
            problem = build_capacity(
                r.grasp, friction=friction, cone_edges=cone_edges, torsional_friction=torsional_friction
            )
            polytopes.append(capacity_polytope(problem, capacity_kind))
            p = polytopes[-1]
            click.echo(
                f"{r.name}: {capacity_kind} capacity polytope from {len(p.directions)} + {len(p.test_directions)} "
                f"LPs ({problem.model.value}, mu {friction:g}, {cone_edges} edges) in {p.seconds:.2f} s"
            )
    if html_out is not None:
        info = export_html(
            results,
            _html_path(html_out, "-o"),
            fraction=fraction,
            inputs=_inputs(*grasp_files),
            force=force,
            camera=camera,
            polytopes=polytopes,
            show_polytopes=polytopes is not None,  # asked for: shown at first
        )
        click.echo("\n".join(info.legend_lines()))
        size = "" if info.size_bytes is None else f", {info.size_bytes / 1e6:.2f} MB"
        click.echo(f"scene written to {html_out} (standalone: open it in any browser{size})")
        return
    viewer = show(
        results,
        open_browser=not no_browser,
        fraction=fraction,
        camera=camera,
        polytopes=polytopes,
        show_polytopes=polytopes is not None,
    )
    _run_viewer(viewer, viewer.scene.legend_lines())


#: Most grid points a plot may evaluate unless --max-grid-points raises it.
MAX_GRID_POINTS = 2_000_000  # 1.6M points: 0.2 GB; 3.8M points took 3.8 GB in matplotlib


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output PNG FILE.")
@click.option("--step", "step_deg", type=float, default=2.0, show_default=True, help="Grid step [deg].")
@click.option("--dpi", type=int, default=100, show_default=True, help="Resolution of the PNG [dots per inch].")
@click.option(
    "--max-grid-points",
    type=int,
    default=MAX_GRID_POINTS,
    show_default=True,
    help="Budget: the most (alpha, beta) grid points the plot may evaluate.",
)
@_opt_model
@_opt_coupling
@_opt_force
@_opt_package_dir
@_user_errors
def plot(
    grasp_file: str,
    output: str,
    step_deg: float,
    dpi: int,
    max_grid_points: int,
    model: str | None,
    coupling: str,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Plot M_v, M_f and M_w over (alpha, beta): 3-D surfaces and heat maps with the exact optimum."""
    from ..errors import ConfigurationError

    if not (step_deg > 0) or step_deg > 90:
        raise ConfigurationError(f"--step must be in (0, 90] degrees, got {step_deg}")
    points = (180.0 / step_deg + 1) * (360.0 / step_deg + 1)
    if points > max_grid_points:
        raise ConfigurationError(
            f"--step {step_deg} deg gives {points:.3g} grid points, over the budget of {max_grid_points}; "
            "use a coarser step or raise --max-grid-points"
        )
    if not (10 <= dpi <= 1200):
        raise ConfigurationError(f"--dpi must be within [10, 1200], got {dpi}")
    from ..viz.plots import plot_surfaces

    result = _load_analysis(grasp_file, model, coupling, package_dirs)
    info = plot_surfaces(
        result, _output_path(output), step_deg=step_deg, dpi=dpi, inputs=_inputs(grasp_file), force=force
    )
    width, height = info.size_px
    click.echo(f"surfaces written to {output} ({width} x {height} px)")
    for kind, (alpha, beta) in info.optimum_deg.items():
        click.echo(f"  {kind}: best axis at (alpha, beta) = ({alpha:.2f}, {beta:.2f}) deg")
        for note in info.notes[kind]:
            click.echo(f"    note: {note}")


@cli.command("plot-study")
@click.argument("study_dir", type=click.Path(file_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output PNG FILE.")
@click.option("--x", "x_var", default=None, metavar="VAR", help="Design variable on the x axis [default: the first].")
@click.option("--y", "y_var", default=None, metavar="VAR", help="Design variable on the y axis [default: the second].")
@click.option("--dpi", type=click.IntRange(10, 1200), default=120, show_default=True, help="Resolution [dpi].")
@_opt_force
@_user_errors
def plot_study_command(
    study_dir: str, output: str, x_var: str | None, y_var: str | None, dpi: int, force: bool
) -> None:
    """Plot a study's objective over two design variables (heat map or scatter), the best design marked."""
    from ..viz.study_plot import plot_study

    info = plot_study(study_dir, _output_path(output), x=x_var, y=y_var, force=force, dpi=dpi, inputs=_inputs())
    click.echo(f"{info.kind} of {info.points} points written to {output}")
    if info.best_design is None:
        click.echo("no design is ok: nothing to mark")
    else:
        bx, by = info.best_xy or (None, None)
        where = f"{info.x} = {bx:.6g}" + ("" if by is None else f", {info.y} = {by:.6g}")
        click.echo(f"best design: {info.best_design} ({where})")
    for note in info.notes:
        click.echo(f"  note: {note}")
