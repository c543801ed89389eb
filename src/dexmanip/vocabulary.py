"""The words dexmanip uses, named once: metrics, contact models, couplings, statuses, object shapes.

Every table, label, JSON key and CLI choice reads from these enums. Each member is a ``str`` (its value
is what files and the command line say), so ``Metric("velocity") is Metric.VELOCITY`` and members compare
equal to their values.
"""

from __future__ import annotations

from enum import Enum
from typing import TypeVar

W = TypeVar("W", bound="_Word")


class _Word(str, Enum):
    """A vocabulary word: a str enum whose value is its spelling in files and on the command line."""

    def __str__(self) -> str:
        return str(self.value)

    @classmethod
    def parse(cls: type[W], value: object, what: str | None = None) -> W:
        """The member spelled ``value``; else :class:`~dexmanip.errors.UnknownChoice` with the valid spellings."""
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            from .errors import UnknownChoice

            raise UnknownChoice(what or cls.__name__, value, cls.choices()) from None

    @classmethod
    def choices(cls) -> list[str]:
        """Every valid spelling, in declaration order."""
        return [m.value for m in cls]


class Metric(_Word):
    """A directional manipulability metric.

    ``VELOCITY``: M_v(p) = squared object speed along p per squared joint-speed norm [m^2 per (rad/s)^2].
    ``ANGULAR``: M_w(k) = squared angular speed about k per squared joint-speed norm [dimensionless].
    ``FORCE``: M_f(p) = squared resultant force along p per squared joint-torque norm [N^2/(N m)^2 = m^-2].
    """

    VELOCITY = "velocity"
    ANGULAR = "angular"
    FORCE = "force"

    @property
    def symbol(self) -> str:
        """Short symbol: M_v, M_w or M_f."""
        return {"velocity": "M_v", "angular": "M_w", "force": "M_f"}[self.value]

    @property
    def argument(self) -> str:
        """The direction's letter in the paper: p for translations and forces, k for rotations."""
        return "k" if self is Metric.ANGULAR else "p"

    @property
    def units(self) -> str:
        """Units of the metric: m^2, 1 or m^-2."""
        return {"velocity": "m^2", "angular": "1", "force": "m^-2"}[self.value]

    @property
    def semi_axis_units(self) -> str:
        """Units of the ellipsoid's semi-axes (the square root of the metric's): m, 1 or m^-1."""
        return {"velocity": "m", "angular": "1", "force": "m^-1"}[self.value]

    @property
    def matrix_name(self) -> str:
        """The paper's name of the metric matrix: J_Cv, J_Cw or J_Cf."""
        return {"velocity": "J_Cv", "angular": "J_Cw", "force": "J_Cf"}[self.value]

    @property
    def matrix_units(self) -> str:
        """Units of the metric matrix (the inverse of the metric's): m^-2, 1 or m^2."""
        return {"velocity": "m^-2", "angular": "1", "force": "m^2"}[self.value]

    @property
    def units_text(self) -> str:
        """Units for prose: ``dimensionless`` for the angular metric."""
        return "dimensionless" if self.units == "1" else self.units

    @property
    def description(self) -> str:
        """One line: what the metric measures, with units."""
        return {
            "velocity": "M_v(p): squared CoM speed along p per squared joint-speed norm [m^2 per (rad/s)^2]",
            "angular": "M_w(k): squared angular speed about k per squared joint-speed norm [dimensionless]",
            "force": "M_f(p): squared resultant force along p per squared joint-torque norm [N^2/(N m)^2 = m^-2]",
        }[self.value]

    @property
    def label(self) -> str:
        """Axis label for plots and tables, e.g. ``M_v(p) [m^2]``."""
        return f"{self.symbol}({self.argument}) [{self.units_text}]"


class ContactModel(_Word):
    """How a contact constrains the relative twist of finger and object.

    ``PAPER``: the seed paper's model (the object moves rigidly with every fingertip frame, with separate
    linear, angular and force ellipsoids); ``HARD_FINGER``: point contact with friction (3 linear rows);
    ``SOFT_FINGER``: plus the torsion about the normal (4 rows); ``COMPLETE``: all 6 components.
    """

    PAPER = "paper"
    HARD_FINGER = "hard_finger"
    SOFT_FINGER = "soft_finger"
    COMPLETE = "complete"

    @property
    def description(self) -> str:
        """One line."""
        return {
            "paper": "the seed paper's model: the object turns and moves with every fingertip",
            "hard_finger": "point contact with friction: 3 linear components constrained",
            "soft_finger": "hard finger plus torsion about the contact normal: 4 components",
            "complete": "welded contact: all 6 components constrained",
        }[self.value]


class Coupling(_Word):
    """How the other half of the object's twist behaves in a standard contact model's metrics.

    ``PURE``: pure translation (w = 0) for M_v, pure rotation for M_w (the slice of the twist form);
    ``FREE``: the other half moves freely (the projection: a Schur complement). The paper model has
    neither: it is reported as no coupling.
    """

    PURE = "pure"
    FREE = "free"

    @property
    def description(self) -> str:
        """One line."""
        return {
            "pure": "pure translation / pure rotation (the slice of the twist form)",
            "free": "the other half of the twist moves freely (the Schur complement)",
        }[self.value]


class Status(_Word):
    """The outcome for one grasp of a comparison, sweep, optimisation or study."""

    OK = "ok"
    SINGULAR = "singular"
    COLLIDING = "colliding"
    UNREACHABLE = "unreachable"
    INVALID = "invalid"
    FAILED = "failed"
    LOST = "lost"

    @property
    def description(self) -> str:
        """One line."""
        return {
            "ok": "analysed and ranked",
            "singular": "the metric is zero along the task direction (outside the reachable subspace)",
            "colliding": "a finger enters the object or another finger beyond the tolerance",
            "unreachable": "inverse kinematics cannot bring a contact onto the object",
            "invalid": "the grasp could not be built (file, hand or field error)",
            "failed": "an unexpected error while solving (the reason says which)",
            "lost": "the task did not return (its worker died, the scheduler lost it): a resume runs it again",
        }[self.value]


class WaypointStatus(_Word):
    """The outcome of one waypoint of a known object trajectory (:mod:`dexmanip.trajectory`).

    A trajectory stops at its first waypoint that is not ``ok``; the shared spellings (``unreachable``,
    ``colliding``, ``singular``) mean what they mean in :class:`Status`.
    """

    OK = "ok"
    UNREACHABLE = "unreachable"
    JOINT_LIMIT = "joint_limit"
    JOINT_JUMP = "joint_jump"
    COLLIDING = "colliding"
    NO_FORCE_CLOSURE = "no_force_closure"
    SINGULAR = "singular"

    @property
    def description(self) -> str:
        """One line."""
        return {
            "ok": "the posture follows the object; every check passed",
            "unreachable": "inverse kinematics cannot keep a contact on its point of the object (workspace)",
            "joint_limit": "keeping the contacts needs a joint at or beyond its limit",
            "joint_jump": "a joint moves more than the bound between waypoints (a branch change, or too coarse a path)",
            "colliding": "a finger enters the object or another finger beyond the tolerance",
            "no_force_closure": "the contacts no longer hold the object in force closure",
            "singular": "the metric along the tangent is zero, or the posture is next to a kinematic singularity",
        }[self.value]


class Shape(_Word):
    """A grasped object's shape."""

    SPHERE = "sphere"
    BOX = "box"
    CYLINDER = "cylinder"

    @property
    def description(self) -> str:
        """One line with the parameters it takes."""
        return {
            "sphere": "sphere of radius r [m]",
            "box": "box of edge lengths size = [x, y, z] [m]",
            "cylinder": "cylinder of radius r and length l [m] along its z axis",
        }[self.value]


class OutputFormat(_Word):
    """How a command prints its results."""

    TABLE = "table"
    MARKDOWN = "markdown"
    CSV = "csv"
    JSON = "json"


class Capacity(_Word):
    """A directional capacity: what the hand's motors can do along a direction, under the model's limits.

    ``FORCE``: the largest resultant force along d [N] (zero moment at the reference point);
    ``TORQUE``: the largest moment about k [N m] (zero force); both under the effort limits and friction.
    ``VELOCITY``: the largest speed of pure translation along d [m/s]; ``ANGULAR_VELOCITY``: the largest
    angular speed of pure rotation about k [rad/s]; both under the velocity limits, the contacts held.
    Each is an LP (:mod:`dexmanip.capacity`). The values are also the JSON keys.
    """

    FORCE = "force"
    TORQUE = "torque"
    VELOCITY = "velocity"
    ANGULAR_VELOCITY = "angular_velocity"

    @property
    def units(self) -> str:
        """Units of the capacity: N, N m, m/s or rad/s."""
        return {"force": "N", "torque": "N m", "velocity": "m/s", "angular_velocity": "rad/s"}[self.value]

    @property
    def argument(self) -> str:
        """The direction's letter: d for forces and translations, k for moments and rotations."""
        return "k" if self in (Capacity.TORQUE, Capacity.ANGULAR_VELOCITY) else "d"

    @property
    def limit(self) -> str:
        """Which joint limits bound it: ``effort`` (force, torque) or ``velocity``."""
        return "effort" if self in (Capacity.FORCE, Capacity.TORQUE) else "velocity"

    @property
    def is_static(self) -> bool:
        """True for the force and torque capacities (contact forces and joint torques), False for speeds."""
        return self.limit == "effort"

    @property
    def description(self) -> str:
        """One line, with units."""
        return {
            "force": "largest resultant force along d at the reference point, zero moment [N]",
            "torque": "largest moment about k at the reference point, zero force [N m]",
            "velocity": "largest object speed along d, pure translation, contacts held [m/s]",
            "angular_velocity": "largest object angular speed about k, pure rotation, contacts held [rad/s]",
        }[self.value]

    @property
    def label(self) -> str:
        """Label for tables, e.g. ``force along d [N]``."""
        along = "about" if self.argument == "k" else "along"
        return f"{self.value} {along} {self.argument} [{self.units}]"
