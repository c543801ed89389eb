"""The result types of the collision check: the signed distance of a pair of shapes, and a posture's report.

:class:`PairDistance` (two shapes, their signed distance [m] and witness points, world frame) and
:class:`CollisionReport` (every finger-object and finger-finger pair at one posture, with the checks and
the lines a person reads). :mod:`dexmanip.geometry_collision` makes them (and re-exports them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .collision import PENETRATION_TOLERANCE

__all__ = ["OBJECT", "CollisionReport", "PairDistance"]

#: Name of the object in the report's pairs.
OBJECT = "object"


@dataclass(frozen=True, slots=True)
class PairDistance:
    """The signed distance between two shapes: a finger's geometry and the object, or two fingers' geometry.

    Attributes
    ----------
    a, b
        Geometry object names (``b`` is ``"object"`` for a finger-object pair). In a centre-line report
        ``a`` names the segment, e.g. ``"f1_joint3 -> f1_tip"``.
    distance
        Signed distance [m]: > 0 apart, < 0 overlapping (minus the penetration depth).
    p_world_a, p_world_b
        The points of ``a`` and ``b`` that realise the distance, world frame [m], shape (3,).
    finger_a, finger_b
        The fingers the shapes belong to (``finger_b`` is None for the object).
    link_a, link_b
        The links (body frames) carrying the shapes (``link_b`` is ``"object"`` for the object).

    Two pair distances compare equal when their names, fingers, links and distance are (not the points).
    """

    a: str
    b: str
    distance: float
    p_world_a: np.ndarray = field(repr=False, compare=False)
    p_world_b: np.ndarray = field(repr=False, compare=False)
    finger_a: str | None = None
    finger_b: str | None = None
    link_a: str = ""
    link_b: str = ""

    @property
    def depth(self) -> float:
        """Penetration depth [m]: max(0, -distance)."""
        return max(0.0, -self.distance)

    def penetrates(self, tolerance: float = PENETRATION_TOLERANCE) -> bool:
        """True when the shapes overlap by more than ``tolerance`` [m]."""
        return self.distance < -tolerance

    def describe(self) -> str:
        """One line, e.g. ``finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)``."""
        mm = abs(self.distance) * 1e3
        if self.b == OBJECT:
            what = f"link {self.link_a}" if self.link_a else self.a
            detail = f"geometry {self.a}" if self.link_a else "link centre line"
            who = "hand" if self.finger_a is None else f"finger {self.finger_a!r}"
            if mm < 0.0005:  # shown as 0.000 mm either way: it touches
                return f"{who}: {what} touches the object (|d| = {mm * 1e3:.3f} um, {detail})"
            if self.distance < 0:
                return f"{who}: {what} is {mm:.3f} mm inside the object ({detail})"
            return f"{who}: {what} is {mm:.3f} mm from the object ({detail})"
        pair = f"fingers {self.finger_a!r} and {self.finger_b!r}: links {self.link_a} and {self.link_b}"
        detail = f"geometry {self.a} and {self.b}"
        if self.distance < 0:
            return f"{pair} overlap by {mm:.3f} mm ({detail})"
        return f"{pair} are {mm:.3f} mm apart ({detail})"


@dataclass(frozen=True)
class CollisionReport:
    """Signed distances of a hand's fingers to the object and to each other at one posture.

    Attributes
    ----------
    finger_object
        Every geometry object of the hand (fingers and palm) against the object, in geometry order.
    finger_finger
        Every pair of geometry objects of different fingers, in geometry order.
    tolerance
        Penetration tolerance [m] used by the checks below when they are given none.
    method
        ``"geometry"`` (coal) or ``"centre lines"`` (the fallback without collision geometry).
    note
        What the reader should know about how the report was made (empty when nothing).
    """

    finger_object: tuple[PairDistance, ...]
    finger_finger: tuple[PairDistance, ...]
    tolerance: float = PENETRATION_TOLERANCE
    method: str = "geometry"
    note: str = ""

    def deepest(self) -> PairDistance | None:
        """The geometry of the hand that is deepest in the object or another finger (None: nothing checked)."""
        return min((*self.finger_object, *self.finger_finger), key=lambda d: d.distance, default=None)

    def min_finger_object(self) -> PairDistance | None:
        """The finger-object pair of smallest signed distance (None when no finger was checked)."""
        return min(self.finger_object, key=lambda d: d.distance, default=None)

    def min_finger_finger(self) -> PairDistance | None:
        """The finger-finger pair of smallest signed distance (None when no pair was checked)."""
        return min(self.finger_finger, key=lambda d: d.distance, default=None)

    def closest_per_finger(self) -> tuple[PairDistance, ...]:
        """For each finger, its finger-object pair of smallest signed distance, in first-seen finger order."""
        return tuple(d for d in self.closest_per_part() if d.finger_a is not None)

    def closest_per_part(self) -> tuple[PairDistance, ...]:
        """:meth:`closest_per_finger`, then the closest pair of the geometry of no finger (palm), if any."""
        best: dict[str | None, PairDistance] = {}
        for d in self.finger_object:
            if d.finger_a not in best or d.distance < best[d.finger_a].distance:
                best[d.finger_a] = d
        palm = best.pop(None, None)
        return (*best.values(), *(() if palm is None else (palm,)))

    def closest_per_finger_pair(self) -> tuple[PairDistance, ...]:
        """For each pair of fingers, its pair of shapes of smallest signed distance, in first-seen order."""
        best: dict[tuple[str | None, str | None], PairDistance] = {}
        for d in self.finger_finger:
            key = (d.finger_a, d.finger_b)
            if key not in best or d.distance < best[key].distance:
                best[key] = d
        return tuple(best.values())

    @property
    def depth(self) -> float:
        """Deepest penetration of a finger into the object [m] (0: none)."""
        worst = self.min_finger_object()
        return 0.0 if worst is None else worst.depth

    @property
    def overlap(self) -> float:
        """Deepest overlap between two fingers [m] (0: none)."""
        worst = self.min_finger_finger()
        return 0.0 if worst is None else worst.depth

    def penetrating(self, tolerance: float | None = None) -> tuple[PairDistance, ...]:
        """The finger-object pairs overlapping by more than ``tolerance`` [m] (default: the report's)."""
        tol = self.tolerance if tolerance is None else tolerance
        return tuple(d for d in self.finger_object if d.penetrates(tol))

    def overlapping(self, tolerance: float | None = None) -> tuple[PairDistance, ...]:
        """The finger-finger pairs overlapping by more than ``tolerance`` [m] (default: the report's)."""
        tol = self.tolerance if tolerance is None else tolerance
        return tuple(d for d in self.finger_finger if d.penetrates(tol))

    def penetrates(self, tolerance: float | None = None) -> bool:
        """True when a finger enters the object deeper than ``tolerance`` [m] (default: the report's)."""
        return bool(self.penetrating(tolerance))

    def overlaps(self, tolerance: float | None = None) -> bool:
        """True when two fingers overlap by more than ``tolerance`` [m] (default: the report's)."""
        return bool(self.overlapping(tolerance))

    def collides(self, tolerance: float | None = None) -> bool:
        """True when a finger enters the object or another finger deeper than ``tolerance`` [m]."""
        return self.penetrates(tolerance) or self.overlaps(tolerance)

    def summary(self) -> str:
        """One line: clean or colliding at the report's tolerance, and the deepest geometry with its distance."""
        worst = self.deepest()
        tol = f"tolerance {self.tolerance * 1e3:.3f} mm"
        if worst is None:
            return f"nothing measured ({self.method})"
        verdict = "colliding" if self.collides() else "clean"
        return f"{verdict} ({tol}, {self.method}); deepest: {worst.describe()}"

    def to_dict(self) -> dict[str, object]:
        """JSON-able: method, tolerance [m], clean, and the deepest pair (geometry, link, finger, distance [m])."""
        worst = self.deepest()
        deepest = None
        if worst is not None:
            deepest = {
                "geometry": worst.a,
                "link": worst.link_a,
                "finger": worst.finger_a,
                "against": worst.b,
                "distance_m": worst.distance,
            }
        return {
            "method": self.method,
            "tolerance_m": self.tolerance,
            "clean": not self.collides(),
            "deepest": deepest,
        }

    def describe(self) -> list[str]:
        """Lines for a person: each finger's (then the palm's) closest shape to the object, each finger pair's.

        E.g. ``finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)``, then the
        note, when there is one.
        """
        lines = [d.describe() for d in self.closest_per_part()]
        lines += [d.describe() for d in self.closest_per_finger_pair()]
        if self.note:
            lines.append(self.note)
        return lines
