"""The ``dexmanip`` command line: a thin layer over the Python API.

Every user error (:class:`dexmanip.DexmanipError`) becomes a one-line message on stderr and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, TypeVar

import click

from .errors import DexmanipError

F = TypeVar("F", bound=Callable[..., Any])


def _user_errors(func: F) -> F:
    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DexmanipError as exc:
            click.echo(f"dexmanip: error: {exc}", err=True)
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


def _load_analysis(path: str, model: str | None, coupling: str = "pure"):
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


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="dexmanip")


if __name__ == "__main__":
    main()
