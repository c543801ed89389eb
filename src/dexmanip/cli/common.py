"""What every ``dexmanip`` command shares: the group, the one-line errors, the shared options, helpers.

The same option means the same thing on every command: ``--model``, ``--coupling``, ``--task-direction``,
``--metric``, ``--format``, ``-o FILE`` (one output file), ``--out-dir DIR`` (a folder of outputs),
``--package-dir`` and ``--force``. Every user error (:class:`dexmanip.DexmanipError`) becomes a one-line
message on stderr and exit code 2. Only click is imported to print ``--help``; each command imports what
it needs.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Sequence
from functools import wraps
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

if TYPE_CHECKING:
    import numpy as np

    from ..analysis import GraspAnalysis
    from ..hand import Hand

F = TypeVar("F", bound=Callable[..., Any])

# The vocabulary's spellings, repeated here so that `--help` imports click alone (tests/test_cli.py checks
# that these equal dexmanip.vocabulary's choices).
MODELS = ("paper", "hard_finger", "soft_finger", "complete")
COUPLINGS = ("pure", "free")
METRICS = ("velocity", "angular", "force")
FORMATS = ("table", "markdown", "csv", "json")
# The library's budgets and table formats, repeated for the same reason (and checked the same way).
TABLES = ("parquet", "csv")  # dexmanip.io.tables.TABLE_FORMATS
MAX_CANDIDATES = 2_000_000  # dexmanip.studies.sweep.MAX_CANDIDATES
MAX_IK_RESTARTS = 64  # dexmanip.io.sweeps.MAX_IK_RESTARTS
MAX_DESIGNS = 100_000  # dexmanip.io.studies.MAX_DESIGNS
MAX_WORK = 2_000_000  # dexmanip.io.optimizations.MAX_WORK


def _user_errors(func: F) -> F:
    """A command whose user errors are one line on stderr and exit code 2.

    Python warnings the command meets (numpy's ``RuntimeWarning: overflow`` on a hostile file's 1e308, say)
    are held until it ends: after a user error the one-line message is all stderr shows (the error names
    the culprit those warnings came from); otherwise they are shown then, as Python would have shown them.
    """

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from ..errors import DexmanipError

        held: list[warnings.WarningMessage] = []
        show = True
        try:
            with warnings.catch_warnings(record=True) as held:  # the filters in force still apply
                return func(*args, **kwargs)
        except DexmanipError as exc:
            show = False
            message = " ".join(str(exc).split())  # one line, whatever the underlying parser printed
            click.echo(f"dexmanip: error: {message}", err=True)
            sys.exit(2)
        except MemoryError:
            show = False
            click.echo("dexmanip: error: out of memory; reduce the problem size or raise no budget", err=True)
            sys.exit(2)
        except RecursionError:
            show = False
            click.echo("dexmanip: error: input nested too deeply", err=True)
            sys.exit(2)
        finally:
            for w in held if show else ():
                warnings.showwarning(w.message, w.category, w.filename, w.lineno, w.file, w.line)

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


def _opt_budget(flag: str, default: int, what: str, *, minimum: int = 1) -> Callable[[F], F]:
    """A budget option: ``flag`` N (an integer >= ``minimum``, ``default`` unless given), "Budget: ``what``"."""
    return click.option(
        flag, type=click.IntRange(min=minimum), default=default, show_default=True, help=f"Budget: {what}"
    )


def _opt_out_dir(help_text: str) -> Callable[[F], F]:
    """``--out-dir`` / ``-o`` DIR, the same flag on every command that writes a folder of results."""
    return click.option("--out-dir", "-o", "out_dir", type=click.Path(file_okay=False), default=None, help=help_text)


def _opt_no_progress(f: F) -> F:
    """``--no-progress``: no progress bar (one shows only on a terminal anyway)."""
    return click.option("--no-progress", is_flag=True, help="No progress bar (it is shown only on a terminal anyway).")(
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


def _opt_contact_friction(f: F) -> F:
    """``--friction``, ``--cone-edges`` and ``--torsional-friction`` of the capacity LPs (``capacity``, ``view``).

    The defaults are :data:`dexmanip.capacity.generators.DEFAULT_FRICTION` and its neighbours, repeated
    here so that ``--help`` imports click alone.
    """
    f = click.option(
        "--torsional-friction",
        type=click.FloatRange(min=0),
        default=1e-3,
        show_default=True,
        help="Soft finger: torsion per newton of normal force [m].",
    )(f)
    f = click.option("--cone-edges", type=click.IntRange(min=3), default=8, show_default=True, help="Pyramid edges.")(f)
    return click.option("--friction", type=click.FloatRange(min=0), default=0.5, show_default=True, help="Coulomb mu.")(
        f
    )


def _opt_metric(f: F) -> F:
    return click.option(
        "--metric",
        "metric_kind",
        type=click.Choice(METRICS),
        default=None,
        help="Metric to rank by, overriding the file's: velocity (M_v), angular (M_w) or force (M_f).",
    )(f)


def _opt_camera(f: F) -> F:
    return click.option(
        "--camera",
        type=click.Choice(["auto", "palm", "top", "front", "side"]),
        default="auto",
        show_default=True,
        help="Initial view: auto = from the side the palm faces, framing hand and object.",
    )(f)


def _html_path(html_out: str, flag: str) -> Path:
    """The standalone page's path (``.html`` or ``.htm``), its folder created; else a one-line error."""
    if Path(html_out).suffix.lower() not in (".html", ".htm"):
        from ..errors import ConfigurationError

        raise ConfigurationError(f"{flag} {html_out}: the view is one standalone HTML file; name it .html")
    return _output_path(html_out)


def _run_viewer(viewer: Any, legend: Sequence[str]) -> None:
    """Print the legend and the live viewer's address, and serve until Ctrl-C (or SIGTERM); then stop it."""
    import signal

    def _interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, _interrupt)
        click.echo("\n".join(legend))
        click.echo(f"meshcat viewer: {viewer.url}  (Ctrl-C to stop)")
        viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    click.echo("viewer stopped")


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
    from ..errors import OutputError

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
    from ..io.outputs import atomic_write

    atomic_write(
        _output_path(output), text if text.endswith("\n") else text + "\n", inputs=_inputs(*inputs), force=force
    )
    click.echo(f"{what} written to {output}", err=True)


def _load_analysis(
    path: str, model: str | None, coupling: str = "pure", package_dirs: Sequence[str] = ()
) -> GraspAnalysis:
    from ..analysis import analyze
    from ..io.files import load_grasp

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
    from ..placement import posture_with_joints

    return posture_with_joints(hand, q, given, what="the joints given by --joints " + " ".join(joint_values))


# ---------------------------------------------------------------------- commands
@click.group(cls=_OneLineErrorsGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="dexmanip")
@click.option(
    "--trust-model",
    is_flag=True,
    help="Let model files read outside their folder and package folders (xacro $(env), load_yaml, ../ meshes).",
)
@_opt_budget("--max-joints", 200, "the most joints a hand model may have.")
@click.option(
    "--max-xacro-seconds",
    type=click.FloatRange(min=0.1),
    default=30.0,
    show_default=True,
    help="Budget: the longest a model expansion (xacro, URDF check, MJCF compile) may take in its child process [s].",
)
@click.pass_context
def cli(ctx: click.Context, trust_model: bool, max_joints: int, max_xacro_seconds: float) -> None:
    """Directional manipulability of multi-fingered grasps (SI units, world = the hand model's world frame).

    Model files are untrusted by default: they may read files only in their own folder (and its parent)
    and the package folders, within the budgets above; see the README's "Trust and limits".
    """
    from ..hand.policy import ModelPolicy, using_policy
    from ..untrusted import recording_reads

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
