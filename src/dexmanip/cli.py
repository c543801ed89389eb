"""The ``dexmanip`` command line: a thin layer over the Python API.

Every user error (:class:`dexmanip.DexmanipError`) becomes a one-line message on stderr and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import TYPE_CHECKING, Any, TypeVar

import click

from .errors import DexmanipError

if TYPE_CHECKING:
    from .analysis import GraspAnalysis

F = TypeVar("F", bound=Callable[..., Any])


def _user_errors(func: F) -> F:
    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DexmanipError as exc:
            message = " ".join(str(exc).split())  # one line, whatever the underlying parser printed
            click.echo(f"dexmanip: error: {message}", err=True)
            sys.exit(2)

    return wrapper  # type: ignore[return-value]


def _parse_xacro_args(pairs: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"expected NAME=VALUE, got {pair!r}", param_hint="--arg")
        out[key] = value
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="dexmanip")
def cli() -> None:
    """Directional manipulability of multi-fingered grasps (SI units, world = palm frame)."""


@cli.command()
@click.argument("source")
@click.option("--arg", "xacro_args", multiple=True, metavar="NAME=VALUE", help="xacro argument.")
@_user_errors
def info(source: str, xacro_args: tuple[str, ...]) -> None:
    """Print a hand's joints (with limits), fingers with their tip frames, and frames.

    SOURCE is a built-in name (three_finger, allegro_right, allegro_left) or a .urdf/.xacro/.xml path.
    """
    from .hand import load_hand

    hand = load_hand(source, xacro_args=_parse_xacro_args(xacro_args))
    click.echo(hand.describe())


_MODEL_CHOICE = click.Choice(["paper", "hard_finger", "soft_finger", "complete"])


def _load_analysis(path: str, model: str | None, coupling: str = "pure") -> GraspAnalysis:
    from .grasp import Grasp

    overrides = {} if model is None else {"model": model}
    return Grasp.from_file(path, **overrides).analyze(coupling=coupling)


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print plain JSON instead of the report.")
@click.option("--model", type=_MODEL_CHOICE, default=None, help="Override the file's contact model.")
@click.option(
    "--coupling",
    type=click.Choice(["pure", "free"]),
    default="pure",
    show_default=True,
    help="Standard models: pure translation/rotation, or the other part free (Schur complement).",
)
@_user_errors
def analyze(grasp_file: str, as_json: bool, model: str | None, coupling: str) -> None:
    """Analyse a grasp file: matrices, directional metrics, optima, ellipsoids, warnings."""
    import json

    from .report import analysis_report

    result = _load_analysis(grasp_file, model, coupling)
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2))
    else:
        click.echo(analysis_report(result))


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@click.option(
    "--direction",
    nargs=3,
    type=float,
    required=True,
    metavar="X Y Z",
    help="Direction in the world frame (normalised; not zero).",
)
@click.option("--model", type=_MODEL_CHOICE, default=None, help="Override the file's contact model.")
@_user_errors
def metric(grasp_file: str, direction: tuple[float, float, float], model: str | None) -> None:
    """Print M_v, M_w and M_f of a grasp along one direction."""
    from .directions import normalize_directions
    from .report import metric_report

    p = normalize_directions(direction)
    click.echo(metric_report(_load_analysis(grasp_file, model), p))


@cli.command()
@click.option(
    "--json-out",
    type=click.Path(dir_okay=False),
    default="out/reproduction.json",
    show_default=True,
    help="Where to write the JSON version of the table.",
)
@_user_errors
def reproduce(json_out: str) -> None:
    """The seed paper's S1/S2 table beside dexmanip's numbers, with the erratum for each difference."""
    from .reproduce import reproduce_paper

    report = reproduce_paper()
    click.echo(report.markdown())
    report.write_json(json_out)
    click.echo(f"\nJSON written to {json_out}")


@cli.command()
@click.argument("grasp_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--html",
    "html_out",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the scene as one standalone HTML file (opens in any browser, no server) and exit.",
)
@click.option("--no-browser", is_flag=True, help="Do not open a web browser (headless server).")
@click.option("--model", type=_MODEL_CHOICE, default=None, help="Override the files' contact model.")
@click.option(
    "--scale",
    "fraction",
    type=float,
    default=1.5,
    show_default=True,
    help="Display scale: each ellipsoid's longest finite semi-axis is drawn this many object sizes.",
)
@_user_errors
def view(
    grasp_files: tuple[str, ...], html_out: str | None, no_browser: bool, model: str | None, fraction: float
) -> None:
    """Show grasps in meshcat: hand, object, contacts, reference point, ellipsoids, best/worst axes.

    The server listens on 127.0.0.1 only; several GRASP_FILES are shown side by side. Ctrl-C stops it.
    """
    import signal

    from .viz import export_html, show

    results = [_load_analysis(path, model) for path in grasp_files]
    if html_out is not None:
        info = export_html(results, html_out, fraction=fraction)
        click.echo("\n".join(info.legend_lines()))
        click.echo(f"scene written to {html_out} (standalone: open it in any browser)")
        return
    viewer = show(results, open_browser=not no_browser, fraction=fraction)

    def _interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, _interrupt)
        click.echo("\n".join(viewer.scene.legend_lines()))
        click.echo(f"meshcat viewer: {viewer.url}  (Ctrl-C to stop)")
        viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    click.echo("viewer stopped")


@cli.command()
@click.argument("grasp_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output PNG file.")
@click.option("--step", "step_deg", type=float, default=2.0, show_default=True, help="Grid step [deg].")
@click.option("--dpi", type=int, default=100, show_default=True, help="Resolution of the PNG.")
@click.option("--model", type=_MODEL_CHOICE, default=None, help="Override the file's contact model.")
@_user_errors
def plot(grasp_file: str, output: str, step_deg: float, dpi: int, model: str | None) -> None:
    """Plot M_v, M_f and M_w over (alpha, beta): 3-D surfaces and heat maps with the exact optimum."""
    from .viz.plots import plot_surfaces

    info = plot_surfaces(_load_analysis(grasp_file, model), output, step_deg=step_deg, dpi=dpi)
    width, height = info.size_px
    click.echo(f"surfaces written to {output} ({width} x {height} px)")
    for kind, (alpha, beta) in info.optimum_deg.items():
        click.echo(f"  {kind}: best axis at (alpha, beta) = ({alpha:.2f}, {beta:.2f}) deg")
        for note in info.notes[kind]:
            click.echo(f"    note: {note}")


_METRIC_CHOICE = click.Choice(["velocity", "force", "angular"])


@cli.command()
@click.argument("comparison_file", type=click.Path(dir_okay=False))
@click.option(
    "--task-direction",
    nargs=3,
    type=float,
    default=None,
    metavar="X Y Z",
    help="Task direction in the world frame (overrides the file's); rows are ranked by M along it.",
)
@click.option("--metric", "metric_kind", type=_METRIC_CHOICE, default=None, help="Override the file's metric.")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["table", "markdown", "csv", "json"]),
    default="table",
    show_default=True,
)
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="Write here instead of stdout.")
@_user_errors
def compare(
    comparison_file: str,
    task_direction: tuple[float, float, float] | None,
    metric_kind: str | None,
    fmt: str,
    output: str | None,
) -> None:
    """Compare contact sets: one row per set (M along the task direction, maxima, isotropy, IK, status)."""
    from pathlib import Path

    from .compare import run_comparison

    result = run_comparison(comparison_file, task_direction=task_direction, metric=metric_kind)
    text = result.render(fmt)
    if output is None:
        click.echo(text)
    else:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(text if text.endswith("\n") else text + "\n")
        click.echo(f"comparison written to {output}", err=True)


@cli.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option(
    "--task-direction",
    nargs=3,
    type=float,
    multiple=True,
    metavar="X Y Z",
    help="Task direction (world frame), overrides the file's; repeat it: the score is the smallest M over them.",
)
@click.option("--metric", "metric_kind", type=_METRIC_CHOICE, default=None, help="Override the file's metric.")
@click.option("--top-k", type=int, default=None, help="How many best candidates to write as grasp files.")
@click.option("--seed", type=int, default=None, help="Override the file's seed (random samples, IK restarts).")
@click.option(
    "-o",
    "--out-dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for candidates.csv and the top-k grasp files [default: out/sweeps/<sweep name>].",
)
@click.option("--no-progress", is_flag=True, help="No progress bar (it is shown only on a terminal anyway).")
@_user_errors
def sweep(
    sweep_file: str,
    task_direction: tuple[tuple[float, float, float], ...],
    metric_kind: str | None,
    top_k: int | None,
    seed: int | None,
    out_dir: str | None,
    no_progress: bool,
) -> None:
    """Sweep candidate contacts: IK, discard unreachable/colliding, rank, write CSV and top-k grasp files."""
    from pathlib import Path

    from .sweep import SweepProblem, solve_sweep

    problem = SweepProblem.from_file(
        sweep_file,
        metric=metric_kind,
        task_direction=[list(d) for d in task_direction] or None,
        top_k=top_k,
        seed=seed,
    )
    result = solve_sweep(problem, progress=False if no_progress else None)
    out = Path(out_dir) if out_dir is not None else Path("out") / "sweeps" / problem.name
    csv_path = result.write_csv(out / "candidates.csv")
    top = result.write_top_k(out)
    click.echo(f"Sweep {problem.name!r}: {problem.metric} metric, hand {problem.hand.source}")
    if problem.task_directions is not None:
        dirs = ", ".join("[" + " ".join(f"{x:+.3f}" for x in d) + "]" for d in problem.task_directions)
        click.echo(f"task direction(s) (world): {dirs}; score = smallest M over them")
    else:
        click.echo("no task direction: score = the metric's minimum over all directions")
    click.echo(result.summary.describe())
    if len(top):
        click.echo("")
        click.echo(result.table())
    click.echo("")
    click.echo(f"all candidates: {csv_path}")
    for path in top:
        click.echo(f"top grasp file: {path}")


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="dexmanip")


if __name__ == "__main__":
    main()
