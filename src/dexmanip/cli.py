"""The ``dexmanip`` command line: a thin layer over the Python API (:mod:`dexmanip.api`).

The same option means the same thing on every command: ``--model``, ``--coupling``, ``--task-direction``,
``--metric``, ``--format``, ``-o FILE`` (one output file), ``--out-dir DIR`` (a folder of outputs),
``--package-dir`` and ``--force``. Every user error (:class:`dexmanip.DexmanipError`) becomes a one-line
message on stderr and exit code 2. Only click is imported to print ``--help``; each command imports what
it needs.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from functools import wraps
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

if TYPE_CHECKING:
    import numpy as np

    from .analysis import GraspAnalysis
    from .hand import Hand

F = TypeVar("F", bound=Callable[..., Any])

# The vocabulary's spellings, repeated here so that `--help` imports click alone (tests/test_cli.py checks
# that these equal dexmanip.vocabulary's choices).
MODELS = ("paper", "hard_finger", "soft_finger", "complete")
COUPLINGS = ("pure", "free")
METRICS = ("velocity", "angular", "force")
FORMATS = ("table", "markdown", "csv", "json")


def _user_errors(func: F) -> F:
    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from .errors import DexmanipError

        try:
            return func(*args, **kwargs)
        except DexmanipError as exc:
            message = " ".join(str(exc).split())  # one line, whatever the underlying parser printed
            click.echo(f"dexmanip: error: {message}", err=True)
            sys.exit(2)
        except MemoryError:
            click.echo("dexmanip: error: out of memory; reduce the problem size or raise no budget", err=True)
            sys.exit(2)
        except RecursionError:
            click.echo("dexmanip: error: input nested too deeply", err=True)
            sys.exit(2)

    return wrapper  # type: ignore[return-value]


class _OneLineUsageError(click.ClickException):
    """A click usage error (bad option value, unknown option, missing argument) shown as one line, exit 2."""

    exit_code = 2

    def __init__(self, command_path: str, message: str) -> None:
        super().__init__(" ".join(message.split()))
        self.command_path = command_path

    def show(self, file: Any = None) -> None:
        """Print ``<command>: error: <message> (see '<command> --help')`` on stderr."""
        hint = f"see '{self.command_path} --help'"
        click.echo(f"{self.command_path}: error: {self.format_message()} ({hint})", err=True)


def _one_line(exc: click.UsageError, command_path: str) -> click.ClickException:
    """``exc`` as a :class:`_OneLineUsageError` naming the command (``dexmanip sweep``) it came from."""
    if isinstance(exc, click.exceptions.NoArgsIsHelpError):  # `dexmanip` alone prints the help, as click does
        return exc
    path = exc.ctx.command_path if exc.ctx is not None else command_path
    return _OneLineUsageError(path, exc.format_message())


def _path_of(info_name: str | None, parent: click.Context | None) -> str:
    name = info_name or "dexmanip"
    return f"{parent.command_path} {name}" if parent is not None else name


class _OneLineErrorsCommand(click.Command):
    """A ``dexmanip`` command whose usage errors (bad option value, unknown option, ...) are one line."""

    def make_context(
        self, info_name: str | None, args: list[str], parent: click.Context | None = None, **extra: Any
    ) -> click.Context:
        """Parse the command's options and arguments; a usage error is one line naming the command."""
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except click.UsageError as exc:
            raise _one_line(exc, _path_of(info_name, parent)) from None

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command; a usage error it raises (``click.BadParameter`` of a flag it parses) is one line."""
        try:
            return super().invoke(ctx)
        except click.UsageError as exc:
            raise _one_line(exc, ctx.command_path) from None


class _OneLineErrorsGroup(_OneLineErrorsCommand, click.Group):
    """The ``dexmanip`` group: click's 3-line usage block for an option error becomes one line (exit 2)."""

    command_class = _OneLineErrorsCommand


# ---------------------------------------------------------------------- shared options
def _opt_model(f: F) -> F:
    return click.option(
        "--model",
        type=click.Choice(MODELS),
        default=None,
        help="Contact model, overriding the file's: paper (the seed paper's), hard_finger, soft_finger, complete.",
    )(f)


_COUPLING_HELP = "Standard models: pure translation/rotation (slice), or the other half of the twist free (Schur)."


def _opt_coupling(f: F) -> F:
    return click.option(
        "--coupling", type=click.Choice(COUPLINGS), default="pure", show_default=True, help=_COUPLING_HELP
    )(f)


def _opt_coupling_over_file(f: F) -> F:
    """``--coupling`` of a command whose file has a ``coupling:``: None unless given (then it overrides the file's)."""
    return click.option(
        "--coupling",
        type=click.Choice(COUPLINGS),
        default=None,
        help=f"{_COUPLING_HELP} [default: the file's, else pure]",
    )(f)


def _opt_fingers(help_text: str) -> Callable[[F], F]:
    return click.option("--fingers", default=None, metavar="NAME[,NAME...]", help=help_text)


def _names(text: str | None) -> list[str] | None:
    """A comma-separated list (``--fingers``), None when not given."""
    return None if text is None else [n.strip() for n in text.split(",") if n.strip()]


def _opt_format(f: F) -> F:
    return click.option(
        "--format",
        "fmt",
        type=click.Choice(FORMATS),
        default="table",
        show_default=True,
        help="How to print the results: aligned text, a Markdown table, CSV or JSON.",
    )(f)


def _opt_output(f: F) -> F:
    return click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False),
        default=None,
        help="Write the output to this FILE (atomically; never over an input) instead of stdout.",
    )(f)


def _opt_force(f: F) -> F:
    return click.option("--force", is_flag=True, help="Overwrite an existing output file (never an input of the run).")(
        f
    )


def _opt_package_dir(f: F) -> F:
    return click.option(
        "--package-dir",
        "package_dirs",
        multiple=True,
        type=click.Path(file_okay=False),
        help="Folder holding ROS packages, for package:// paths (repeatable; ROS_PACKAGE_PATH is read too).",
    )(f)


def _finite_directions(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
    """``--task-direction X Y Z``: finite numbers, not all zero (each one, when repeated)."""
    import math

    for d in [] if value is None else [value] if not value or not isinstance(value[0], tuple) else value:
        if d and (not all(math.isfinite(x) for x in d) or not any(d)):
            raise click.BadParameter(
                f"{' '.join(f'{x:g}' for x in d)}: expected 3 finite numbers, not all zero (world frame)"
            )
    return value


def _opt_task_direction(multiple: bool = False) -> Callable[[F], F]:
    def deco(f: F) -> F:
        return click.option(
            "--task-direction",
            "task_direction",
            nargs=3,
            type=float,
            multiple=multiple,
            default=None,
            callback=_finite_directions,
            metavar="X Y Z",
            help="Task direction p in the world frame (normalised; not zero)"
            + ("; repeat it for a path of directions (score: the smallest M over them)." if multiple else "."),
        )(f)

    return deco


def _opt_metric(f: F) -> F:
    return click.option(
        "--metric",
        "metric_kind",
        type=click.Choice(METRICS),
        default=None,
        help="Metric to rank by, overriding the file's: velocity (M_v), angular (M_w) or force (M_f).",
    )(f)


def _parse_xacro_args(pairs: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"expected NAME=VALUE, got {pair!r}", param_hint="--arg")
        out[key] = value
    return out


def _output_path(output: str) -> Path:
    """The output file's path, its folder created if missing (one-line error if it cannot be)."""
    from .errors import OutputError

    path = Path(output)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(path, f"cannot create its folder: {exc.strerror or exc}") from None
    return path


def _emit(text: str, output: str | None, inputs: Sequence[str], force: bool, what: str) -> None:
    """Print ``text``, or write it atomically to ``output`` (never over an input file)."""
    if output is None:
        click.echo(text)
        return
    from .io.outputs import atomic_write

    atomic_write(
        _output_path(output), text if text.endswith("\n") else text + "\n", inputs=_inputs(*inputs), force=force
    )
    click.echo(f"{what} written to {output}", err=True)


def _load_analysis(
    path: str, model: str | None, coupling: str = "pure", package_dirs: Sequence[str] = ()
) -> GraspAnalysis:
    from .analysis import analyze
    from .io.files import load_grasp

    grasp = load_grasp(path, package_dirs=tuple(package_dirs), model=model)
    return analyze(grasp, coupling=coupling)


def _posture_with_joints(hand: Hand, q: np.ndarray, joint_values: Sequence[str]) -> np.ndarray:
    """The posture q with the ``--joints NAME=V[,V...]`` values put in.

    Parsed here (a finger name takes its joints in chain order, a joint name one value), placed by
    :func:`dexmanip.placement.posture_with_joints`.
    """
    given: dict[str, list[float] | float] = {}
    fingers = {f.name: f for f in hand.fingers}
    for pair in joint_values:
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise click.BadParameter(f"expected NAME=V[,V...], got {pair!r}", param_hint="--joints")
        try:
            vals = [float(v) for v in value.split(",")]
        except ValueError:
            raise click.BadParameter(
                f"{pair!r}: the values must be numbers [rad or m] separated by commas (one --joints per finger "
                "or joint)",
                param_hint="--joints",
            ) from None
        if key in given:
            raise click.BadParameter(f"{key!r} is given twice", param_hint="--joints")
        if key not in fingers and len(vals) != 1:
            raise click.BadParameter(
                f"{pair!r}: {key!r} is a joint, not a finger: it takes one value "
                f"(fingers: {', '.join(fingers) or 'none'})",
                param_hint="--joints",
            )
        given[key] = vals if key in fingers else vals[0]
    from .placement import posture_with_joints

    return posture_with_joints(hand, q, given, what="the joints given by --joints " + " ".join(joint_values))


# ---------------------------------------------------------------------- commands
@click.group(cls=_OneLineErrorsGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="dexmanip")
@click.option(
    "--trust-model",
    is_flag=True,
    help="Let model files read outside their folder and package folders (xacro $(env), load_yaml, ../ meshes).",
)
@click.option(
    "--max-joints",
    type=click.IntRange(min=1),
    default=200,
    show_default=True,
    help="Budget: the most joints a hand model may have.",
)
@click.option(
    "--max-xacro-seconds",
    type=click.FloatRange(min=0.1),
    default=30.0,
    show_default=True,
    help="Budget: the longest a xacro expansion may take [s].",
)
@click.pass_context
def cli(ctx: click.Context, trust_model: bool, max_joints: int, max_xacro_seconds: float) -> None:
    """Directional manipulability of multi-fingered grasps (SI units, world = the hand model's world frame).

    Model files are untrusted by default: they may read files only in their own folder (and its parent)
    and the package folders, within the budgets above; see the README's "Trust and limits".
    """
    from .hand.policy import ModelPolicy, using_policy
    from .untrusted import recording_reads

    policy = ModelPolicy(trust_model=trust_model, max_joints=max_joints, xacro_seconds=max_xacro_seconds)
    ctx.with_resource(using_policy(policy))
    ctx.meta[_READS] = ctx.with_resource(recording_reads())  # every file the command reads: never an output


#: Where the command's list of files read lives (``click.Context.meta``).
_READS = "dexmanip.files_read"


def _inputs(*given: str | Path) -> list[str]:
    """The command's inputs: the files named on the command line and every file it has read so far."""
    ctx = click.get_current_context(silent=True)
    reads = ctx.meta.get(_READS, []) if ctx is not None else []
    return [str(p) for p in given] + list(reads)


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
    from .capacity.limits import joint_limits
    from .hand import load_hand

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
    from .io.files import dump_grasp_text
    from .io.outputs import atomic_write
    from .placement import hand_with_fingers, named_posture, place_object

    args = {"xacro_args": _parse_xacro_args(xacro_args), "package_dirs": package_dirs}
    hand, touching = hand_with_fingers(source, _names(fingers), **args)
    q = named_posture(hand, posture, keyframes)
    if joint_values:
        q = _posture_with_joints(hand, q, joint_values)
    out = _output_path(output)
    from .errors import ConfigurationError, UnreachableContact

    try:
        result = place_object(
            hand,
            q,
            fingers=touching if fingers is None or touching else [],  # [] says "no finger chosen"
            shape=shape,
            name=name or out.stem,
            model=model or "paper",
        )
    except UnreachableContact as exc:
        others = "--object sphere, " if shape != "sphere" else ""
        raise ConfigurationError(
            f"{exc}: the pads cannot all touch a {shape} fitted through them at this posture; try {others}"
            "other --fingers or another --posture"
        ) from None
    command = f"dexmanip place {source} --posture {posture!r}"
    command += f" --keyframes {keyframes}" if keyframes else ""
    command += "".join(f" --joints {pair}" for pair in joint_values)
    command += f" --fingers {fingers}" if fingers else ""
    header = (
        f"Placed by `{command} --object {shape}`: the {shape} fitted through\n"
        f"the fingertips of {', '.join(c.name for c in result.grasp.contacts)}, each tip's shape tangent to it; "
        "joints by IK from that posture.\n"
        f"Fit residual {result.fit_residual * 1e3:.3f} mm before IK; "
        f"largest joint change {result.joint_change:.4f} rad."
    )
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
        from .present import render_records
        from .report import analysis_values

        text = render_records(analysis_values(result), "csv")
    elif fmt == "markdown":
        from .report import analysis_markdown

        text = analysis_markdown(result)
    else:
        from .report import analysis_report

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
    from .directions import normalize_directions
    from .report import metric_report, metric_values

    p = normalize_directions(direction)
    result = _load_analysis(grasp_file, model, coupling, package_dirs)
    if fmt == "table":
        text = metric_report(result, p)
    else:
        from .present import render_records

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
@click.option("--friction", type=click.FloatRange(min=0), default=0.5, show_default=True, help="Coulomb mu.")
@click.option("--cone-edges", type=click.IntRange(min=3), default=8, show_default=True, help="Pyramid edges.")
@click.option(
    "--torsional-friction",
    type=click.FloatRange(min=0),
    default=1e-3,
    show_default=True,
    help="Soft finger: torsion per newton of normal force [m].",
)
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
    from .api import capacity as capacity_of
    from .capacity.present import render_capacity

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

    from .io.outputs import atomic_write
    from .present import render_records
    from .reproduce import reproduce_paper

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
@click.option(
    "--camera",
    type=click.Choice(["auto", "palm", "top", "front", "side"]),
    default="auto",
    show_default=True,
    help="Initial view: auto = from the side the palm faces, framing hand and object.",
)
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
    force: bool,
    package_dirs: tuple[str, ...],
) -> None:
    """Show grasps in meshcat: hand, object, contacts, reference point, ellipsoids, best/worst axes.

    The server listens on 127.0.0.1 only; several GRASP_FILES are shown side by side. Ctrl-C stops it.
    """
    import signal

    from .viz import export_html, show

    results = [_load_analysis(path, model, coupling, package_dirs) for path in grasp_files]
    if html_out is not None and Path(html_out).suffix.lower() not in (".html", ".htm"):
        from .errors import ConfigurationError

        raise ConfigurationError(f"-o {html_out}: the view is one standalone HTML file; name it .html")
    if html_out is not None:
        info = export_html(
            results, _output_path(html_out), fraction=fraction, inputs=_inputs(*grasp_files), force=force, camera=camera
        )
        click.echo("\n".join(info.legend_lines()))
        size = "" if info.size_bytes is None else f", {info.size_bytes / 1e6:.2f} MB"
        click.echo(f"scene written to {html_out} (standalone: open it in any browser{size})")
        return
    viewer = show(results, open_browser=not no_browser, fraction=fraction, camera=camera)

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
    from .errors import ConfigurationError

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
    from .viz.plots import plot_surfaces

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
    from .api import compare as compare_sets
    from .io.files import read_data_file

    first = read_data_file(files[0]) if len(files) == 1 else None
    source: str | list[str] = files[0] if isinstance(first, dict) and "sets" in first else list(files)
    if isinstance(source, list):  # grasp files compared as they are: refuse the other kinds of file
        from .errors import ConfigurationError, DexmanipError
        from .io.files import refuse_other_kind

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
@click.option(
    "--out-dir",
    "-o",
    "out_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for the candidate table, top-k grasp files and summary [default: out/sweeps/<sweep name>].",
)
@click.option(
    "--table",
    "table_format",
    type=click.Choice(["parquet", "csv"]),
    default="parquet",
    show_default=True,
    help="Candidate table format: Parquet (columnar, compact) or CSV.",
)
@_opt_format
@click.option(
    "--max-candidates",
    type=click.IntRange(min=1),
    default=2_000_000,
    show_default=True,
    help="Budget: the most candidates a sweep file may ask for.",
)
@click.option(
    "--max-ik-restarts",
    type=click.IntRange(min=0),
    default=64,
    show_default=True,
    help="Budget: the most IK restarts a sweep file may ask for.",
)
@_opt_cluster("none: no Dask, in this process")
@click.option("--no-progress", is_flag=True, help="No progress bar (it is shown only on a terminal anyway).")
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

    from .api import sweep as run_sweep
    from .formatting import shown_path
    from .io.outputs import safe_name
    from .io.tables import sweep_summary, write_sweep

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
@click.option(
    "--out-dir",
    "-o",
    "out_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for best.yaml and result.json [default: out/optimizations/<optimisation name>].",
)
@_opt_format
@click.option(
    "--max-starts",
    type=click.IntRange(min=0),
    default=64,
    show_default=True,
    help="Budget: the most starts a file may ask for.",
)
@click.option(
    "--max-candidates",
    type=click.IntRange(min=1),
    default=2_000_000,
    show_default=True,
    help="Budget: the most coarse candidates (product of the per-contact samples) a file may ask for.",
)
@click.option(
    "--max-ik-restarts",
    type=click.IntRange(min=0),
    default=64,
    show_default=True,
    help="Budget: the most IK restarts a file may ask for.",
)
@click.option("--no-progress", is_flag=True, help="No progress bar (it is shown only on a terminal anyway).")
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

    from .io.optimizations import load_optimization, optimization_summary, write_optimization
    from .io.outputs import safe_name
    from .present import render_records
    from .studies.optimize import optimize as solve_optimization

    problem = load_optimization(
        optimization_file,
        max_starts=max_starts,
        max_candidates=max_candidates,
        max_ik_restarts=max_ik_restarts,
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
    if not result.is_feasible():
        sys.exit(1)


@cli.command()
@click.argument("study_file", type=click.Path(dir_okay=False))
@click.option(
    "--out-dir",
    "-o",
    "out_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for the designs table, top-k grasp files and summary [default: out/studies/<study name>]. "
    "A rerun into the same folder resumes: only the designs not done yet run.",
)
@_opt_cluster("one per CPU")
@click.option(
    "--top-k", type=click.IntRange(0, 1000), default=None, help="How many best designs' grasp files to write."
)
@click.option(
    "--max-designs",
    type=click.IntRange(min=1),
    default=100_000,
    show_default=True,
    help="Budget: the most designs a study file may ask for.",
)
@click.option(
    "--max-candidates",
    type=click.IntRange(min=1),
    default=2_000_000,
    show_default=True,
    help="Budget: the most candidates each design's sweep may ask for.",
)
@click.option(
    "--max-ik-restarts",
    type=click.IntRange(min=0),
    default=64,
    show_default=True,
    help="Budget: the most IK restarts the base sweep may ask for.",
)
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

    from .api import study as run_study
    from .errors import ConfigurationError
    from .io.outputs import safe_name
    from .io.studies import load_study
    from .present import render_records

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
    from .viz.study_plot import plot_study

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


def main() -> None:
    """Console-script entry point."""
    # this process validates its own files only: pydantic's plugin discovery (it scans every installed
    # package's entry points, ~20-30 ms) is skipped unless the user's environment says otherwise
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    cli(prog_name="dexmanip")


if __name__ == "__main__":
    main()
