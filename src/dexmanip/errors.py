"""Exceptions raised for user errors.

Every error dexmanip raises on bad input derives from :class:`DexmanipError`, so a caller (and the CLI)
can catch one class. Messages name the culprit (the file, the frame, the field, the value) and, where
there is a finite set of valid choices, list them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np


class DexmanipError(Exception):
    """Base class of every error dexmanip raises on bad input or an infeasible request."""


class ModelLoadError(DexmanipError):
    """A hand model could not be found, parsed or built (missing file, malformed XML, xacro error)."""


class FrameNotFound(DexmanipError):
    """A frame (or link) name that the hand does not have."""

    def __init__(self, name: str, available: Iterable[str], kind: str = "frame") -> None:
        self.name = name
        self.available = list(available)
        shown = ", ".join(self.available[:40])
        more = f" ... ({len(self.available)} in all)" if len(self.available) > 40 else ""
        super().__init__(f"unknown {kind} {name!r}; the hand has: {shown}{more}")


class FingerNotFound(FrameNotFound):
    """A finger name that the hand does not have."""

    def __init__(self, name: str, available: Iterable[str]) -> None:
        super().__init__(name, available, kind="finger")


class NoFingerFound(ModelLoadError):
    """No leaf of the kinematic tree qualifies as a fingertip: the caller must name the tip frames."""

    def __init__(self, source: str, candidates: Iterable[str]) -> None:
        self.source = source
        self.candidates = list(candidates)
        if self.candidates:
            shown = ", ".join(self.candidates[:40])
            more = f" ... ({len(self.candidates)} in all)" if len(self.candidates) > 40 else ""
            found = (
                f"the leaves moved by a joint are {shown}{more} (none taken: sensor or dummy names, or side branches)"
            )
        else:
            found = "no leaf frame of the kinematic tree is moved by a joint"
        super().__init__(
            f"{source}: no finger found: {found}; pass the tip frames with --fingers TIP[,TIP...] (fingers= in the API)"
        )


class ConfigurationError(DexmanipError):
    """A joint configuration (or other numeric input) of the wrong shape, non-finite, or out of limits."""


class NotWithinJointLimits(ConfigurationError):
    """Joints outside their position limits, each with its value and limits (as pink's NotWithinConfigurationLimits).

    Attributes: ``joints`` (names), ``values``, ``lower``, ``upper`` (arrays, one entry per joint) [rad for
    revolute, m for prismatic joints]; ``context`` what put them there.
    """

    def __init__(
        self,
        joints: Sequence[str],
        values: Sequence[float] | np.ndarray,
        lower: Sequence[float] | np.ndarray,
        upper: Sequence[float] | np.ndarray,
        context: str = "joint outside its limits",
    ) -> None:
        self.joints = tuple(joints)
        self.values = np.asarray(values, dtype=float).reshape(-1)
        self.lower = np.asarray(lower, dtype=float).reshape(-1)
        self.upper = np.asarray(upper, dtype=float).reshape(-1)
        self.context = context
        parts = [
            f"{j} = {v:.6g} not in [{lo:.6g}, {hi:.6g}]"
            for j, v, lo, hi in zip(self.joints, self.values, self.lower, self.upper, strict=True)
        ]
        super().__init__(f"{context}: " + "; ".join(parts))


class UnknownChoice(ConfigurationError):
    """A word outside a finite vocabulary (a metric, a contact model, a format, a status, ...).

    Attributes: ``what`` the option or field it was given for, ``value`` what was given, ``choices`` every
    valid spelling, in order.
    """

    def __init__(self, what: str, value: object, choices: Sequence[str]) -> None:
        self.what = what
        self.value = value
        self.choices = tuple(choices)
        super().__init__(f"{what} {value!r} unknown; expected one of {', '.join(self.choices)}")


class InvalidDirection(DexmanipError):
    """A direction vector of zero length, wrong shape, or with non-finite entries."""


class GraspSpecError(DexmanipError):
    """A grasp or comparison file with a missing, unknown or invalid field."""

    def __init__(self, path: object, field: str, reason: str) -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        where = f"{self.path}: " if self.path else ""
        super().__init__(f"{where}field '{field}': {reason}")


class UnreachableContact(DexmanipError):
    """Inverse kinematics could not bring a frame to its target within tolerance."""

    def __init__(
        self,
        contact: str,
        target: Sequence[float] | np.ndarray,
        distance: float,
        tolerance: float,
    ) -> None:
        self.contact = contact
        self.target = np.asarray(target, dtype=float)
        self.distance = float(distance)
        self.tolerance = float(tolerance)
        t = ", ".join(f"{x:.6g}" for x in self.target)
        super().__init__(
            f"contact {contact!r} cannot reach target [{t}] m: best distance "
            f"{self.distance:.3e} m > tolerance {self.tolerance:.1e} m"
        )


class CollidingGrasp(DexmanipError):
    """No grasp near the posture touches the object without the hand entering it (or a finger another).

    Attributes: ``deepest`` the report's line for the deepest geometry, ``depth`` [m] how deep it is,
    ``tolerance`` [m] the penetration tolerance it exceeds.
    """

    def __init__(self, deepest: str, depth: float, tolerance: float) -> None:
        self.deepest = deepest
        self.depth = float(depth)
        self.tolerance = float(tolerance)
        super().__init__(
            f"when every chosen fingertip touches the object, {deepest} (tolerance {self.tolerance * 1e3:.3f} mm)"
        )


class SingularGrasp(DexmanipError):
    """A grasp whose matrices are too degenerate to give the requested quantity."""


class VisualizationError(DexmanipError):
    """The viewer could not be started, or a scene or plot could not be drawn or saved."""


def check_finite(name: str, value: np.ndarray | Sequence[float] | float) -> np.ndarray:
    """Return ``value`` as a float array, raising :class:`ConfigurationError` if any entry is NaN or inf.

    Parameters
    ----------
    name
        What the value is, for the message (e.g. ``"q"``).
    value
        Array-like of numbers.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be numeric, got {value!r}") from exc
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = [int(i) for i in np.flatnonzero(bad)[:6]]
        raise ConfigurationError(f"{name} has non-finite entries (NaN or inf) at index {idx}")
    return arr


# ---------------------------------------------------------------------- files at the edge (dexmanip.io)
def _printable(text: str, limit: int = 200) -> str:
    """``text`` with control and other non-printable characters as ``?``, cut to ``limit`` characters."""
    clean = "".join(c if c.isprintable() else "?" for c in text)
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."


class InputFileError(DexmanipError):
    """A file that could not be read or parsed safely: unreadable, too large, not UTF-8, malformed, over a limit.

    Raised by :mod:`dexmanip.untrusted` as one of its two subclasses, so that existing handlers keep working:
    :class:`ModelFileError` (also a :class:`ModelLoadError`) for hand models, :class:`DataFileError` (also a
    :class:`GraspSpecError`, field ``"(file)"``) for grasp, comparison and sweep files. Catch this class for
    both. The message is one line, ``"<what> <path>:<line>:<column>: <reason>"`` (line and column when known,
    1-based), and never quotes more than a short, sanitised piece of the file.

    Attributes
    ----------
    path
        The file (or the label the caller gave for text that came from elsewhere).
    reason
        What is wrong, without the location.
    what
        What the file is meant to be (``"grasp file"``, ``"URDF"``), or ``""``.
    line, column
        1-based location of the problem, or ``None``.
    """

    def __init__(
        self, path: object, reason: str, *, what: str = "", line: int | None = None, column: int | None = None
    ) -> None:
        self.path = str(path)
        self.reason = reason
        self.what = what
        self.line = line
        self.column = column
        where = _printable(self.path, 300)
        if line is not None:
            where += f":{line}" + (f":{column}" if column is not None else "")
        # DexmanipError.__init__ directly: the subclasses also derive from classes with other signatures.
        DexmanipError.__init__(self, f"{what} {where}: {reason}" if what else f"{where}: {reason}")

    def __reduce__(self) -> tuple[object, ...]:
        return (_rebuild_input_error, (type(self), self.path, self.reason, self.what, self.line, self.column))


def _rebuild_input_error(
    cls: type[InputFileError], path: str, reason: str, what: str, line: int | None, column: int | None
) -> InputFileError:
    return cls(path, reason, what=what, line=line, column=column)


class ModelFileError(InputFileError, ModelLoadError):
    """A hand model file (URDF, xacro, MJCF) that could not be read or parsed safely."""


class DataFileError(InputFileError, GraspSpecError):
    """A grasp, comparison or sweep file that could not be read or parsed safely (``field`` is ``"(file)"``)."""

    field = "(file)"


class OutputError(DexmanipError):
    """An output that dexmanip refuses to write, or cannot write.

    Attributes
    ----------
    path
        The file or folder that was to be written.
    reason
        Why not, and what to do.
    """

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot write {_printable(self.path, 300)}: {reason}")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.path, self.reason))
