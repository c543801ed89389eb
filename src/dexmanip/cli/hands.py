"""``dexmanip info`` and ``dexmanip place``: a hand, and a first grasp on it."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import click

from .common import (
    _inputs,
    _names,
    _opt_fingers,
    _opt_force,
    _opt_model,
    _opt_package_dir,
    _output_path,
    _parse_xacro_args,
    _posture_with_joints,
    _user_errors,
    cli,
)

if TYPE_CHECKING:
    pass


@cli.command()
@click.argument("source")
@click.option("--arg", "xacro_args", multiple=True, metavar="NAME=VALUE", help="xacro argument (repeatable).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON (n_q, n_v, fingers, joints, frames).")
@_opt_fingers("The hand's fingers, by their tip frames [default: the leaves of the kinematic tree moved by a joint].")
@_opt_package_dir
@_user_errors
def info(
    source: str, xacro_args: tuple[str, ...], as_json: bool, fingers: str | None, package_dirs: tuple[str, ...]
) -> None:
    """Print a hand's joints, couplings, closures, coordinate ranges, fingers with their tip frames, frames.

    Each independent coordinate's effective range is its own limits narrowed by every joint it moves.

    SOURCE is a built-in name (three_finger, allegro_right, allegro_left) or a .urdf/.xacro/.xml path.
    """
    from ..capacity.limits import joint_limits
    from ..hand import load_hand

    hand = load_hand(
        source, fingers=_names(fingers), xacro_args=_parse_xacro_args(xacro_args), package_dirs=package_dirs
    )
    limits = joint_limits(hand)
    if as_json:
        import json

        click.echo(json.dumps({**hand.to_dict(), "limits": limits.to_dict()}, indent=2))
    else:
        click.echo(hand.describe() + "\n" + limits.describe())


@cli.command()
@click.argument("source")
@click.option(
    "--posture",
    default="mid",
    show_default=True,
    help="Posture: neutral, mid (middle of every joint range) or an MJCF keyframe name (see --keyframes).",
)
@click.option("--keyframes", type=click.Path(dir_okay=False), default=None, help="MJCF file with <key> postures.")
@click.option(
    "--joints",
    "joint_values",
    multiple=True,
    metavar="NAME=V[,V...]",
    help="Joint angles [rad] by finger (comma-separated, chain order) or by joint name, over the posture.",
)
@_opt_fingers(
    "Fingers whose pads touch the object, by name or tip frame [default: all]; tip frames that are no finger of "
    "the hand are its fingers (a model whose tips are not found)."
)
@click.option(
    "--object",
    "shape",
    type=click.Choice(["sphere", "box", "cylinder"]),
    default="sphere",
    show_default=True,
    help="Shape fitted through the pads.",
)
@_opt_model
@click.option("--name", default=None, help="Grasp name [default: the output file's stem].")
@click.option("--arg", "xacro_args", multiple=True, metavar="NAME=VALUE", help="xacro argument (repeatable).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="The grasp FILE to write.")
@_opt_force
@_opt_package_dir
@_user_errors
def place(
    source: str,
    posture: str,
    keyframes: str | None,
    joint_values: tuple[str, ...],
    fingers: str | None,
    shape: str,
    model: str | None,
    name: str | None,
    xacro_args: tuple[str, ...],
    output: str,
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Fit an object through a hand's fingertip pads at a posture and write the grasp file.

    SOURCE is a built-in hand or a .urdf/.xacro/.xml path. The contacts are the pads' nearest points on the
    fitted object; IK moves the pads onto them; the file has explicit joints, so `dexmanip analyze` reads it.
    """
    from ..io.files import dump_grasp_text
    from ..io.outputs import atomic_write
    from ..placement import hand_with_fingers, named_posture, place_object

    args = {"xacro_args": _parse_xacro_args(xacro_args), "package_dirs": package_dirs}
    hand, touching = hand_with_fingers(source, _names(fingers), **args)
    q = named_posture(hand, posture, keyframes)
    if joint_values:
        q = _posture_with_joints(hand, q, joint_values)
    out = _output_path(output)
    from ..errors import CollidingGrasp, ConfigurationError, UnreachableContact

    try:
        result = place_object(
            hand,
            q,
            fingers=touching if fingers is None or touching else [],  # [] says "no finger chosen"
            shape=shape,
            name=name or out.stem,
            model=model or "paper",
        )
    except (UnreachableContact, CollidingGrasp) as exc:
        others = "--object sphere, " if shape != "sphere" else ""
        why = "cannot all touch" if isinstance(exc, UnreachableContact) else "cannot touch, the hand clear of it,"
        raise ConfigurationError(
            f"{exc}: the fingertips {why} a {shape} fitted through them near this posture; try {others}"
            "other --fingers or another --posture"
        ) from None
    command = f"dexmanip place {source} --posture {posture!r}"
    command += f" --keyframes {keyframes}" if keyframes else ""
    command += "".join(f" --joints {pair}" for pair in joint_values)
    command += f" --fingers {fingers}" if fingers else ""
    command += f" --model {model}" if model else ""
    text = (
        f"Placed by `{command} --object {shape}`: the {shape} fitted through the pads of "
        f"{', '.join(c.name for c in result.grasp.contacts)}, then it and the joints solved together so that "
        f"each tip's shape is tangent to it. The first fit missed the pads by {result.fit_residual * 1e3:.3f} mm; "
        f"largest joint change {result.joint_change:.4f} rad. {result.placed.collisions.summary()}."
    )
    header = textwrap.fill(text, width=112, break_on_hyphens=False, break_long_words=False)
    hand_path = None if hand.origin.is_builtin else Path(hand.origin.source)
    atomic_write(
        out,
        dump_grasp_text(result.grasp, out_dir=out.resolve().parent, header=header),
        inputs=_inputs(*[p for p in (hand_path, Path(keyframes) if keyframes else None) if p is not None]),
        force=force,
    )
    click.echo(f"{result.grasp.obj.describe()}")
    click.echo(f"grasp written to {output} ({len(result.grasp.contacts)} contacts, explicit joints)")
    click.echo(f"collision check: {result.placed.collisions.summary()}")
    for w in result.warnings:
        click.echo(f"  warning: {w}")
