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


def main() -> None:
    """Console-script entry point."""
    cli(prog_name="dexmanip")


if __name__ == "__main__":
    main()
