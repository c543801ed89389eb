"""Display maths of a capacity polytope in the viewer: its scale, colour and legend line (no meshcat here).

A force polytope's points are forces [N], a velocity polytope's velocities [m/s]: neither is a length in the
scene. Like an ellipsoid (:mod:`dexmanip.viz.scene`), the polytope is scaled on its own so that its farthest
vertex is drawn ``fraction`` times the object's size, centred at the reference point A: a point x of the
polytope is drawn at p_A + s x, with s [m per N or m per m/s] stated in the legend. It is drawn as a
translucent triangle mesh (:data:`POLYTOPE_OPACITY`), each triangle with its own three vertices so that its
facets are shaded flat.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..capacity.polytope import CapacityPolytope
from ..errors import ConfigurationError
from .scene import FORCE_COLOR, VELOCITY_COLOR, tint

__all__ = [
    "POLYTOPE_COLORS",
    "POLYTOPE_KINDS",
    "POLYTOPE_OPACITY",
    "PolytopeDisplay",
    "Polytopes",
    "polytope_display",
    "polytopes_per_grasp",
]

#: The capacities whose polytope the viewer draws (about the reference point, in the scene's metres).
POLYTOPE_KINDS = ("force", "velocity")
#: Colour of each polytope: its ellipsoid's, paler (0xRRGGBB).
POLYTOPE_COLORS = {"force": tint(FORCE_COLOR, 0.3), "velocity": tint(VELOCITY_COLOR, 0.3)}
#: Opacity of the polytope's faces (the ellipsoids, hand and object show through).
POLYTOPE_OPACITY = 0.3
#: Capacity polytopes of the grasps drawn: one per grasp (or a sequence of them, or None), in order.
Polytopes = CapacityPolytope | Sequence[CapacityPolytope | Sequence[CapacityPolytope] | None] | None


@dataclass(frozen=True)
class PolytopeDisplay:
    """How one capacity polytope is drawn.

    Attributes
    ----------
    kind
        ``"force"`` or ``"velocity"``.
    path
        meshcat path of the layer (``<group>/capacity/<kind>``).
    units
        Units of the polytope's points: ``N`` or ``m/s``.
    scale
        s, display metres per unit (m per N, m per m/s); NaN when nothing is drawn.
    display_vertices
        The vertices drawn, s x_k, about the reference point, world axes, (m, 3) [m].
    triangles
        Indices into ``display_vertices``, (t, 3), counter-clockwise seen from outside.
    visible
        Whether the layer is shown at first.
    up, down
        The capacity along +z and -z [N or m/s] (exact: both poles are lattice directions).
    gap
        The inner approximation's measured gap (:attr:`~dexmanip.capacity.polytope.CapacityPolytope.gap`).
    status
        The polytope's status: ``"bounded"`` (drawn), ``"unbounded"`` or ``"flat"`` (not drawn).
    settings
        The LPs' contact model (and friction, for forces), e.g. ``hard_finger, mu 0.5, 8-edge pyramids``.
    opacity, color
        How the faces are drawn.
    """

    kind: str
    path: str
    units: str
    scale: float
    display_vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    visible: bool
    up: float
    down: float
    gap: float
    status: str
    settings: str = ""
    opacity: float = POLYTOPE_OPACITY
    color: int = 0

    @property
    def drawn(self) -> bool:
        """Whether there is a mesh to draw (a bounded, 3-D polytope)."""
        return self.status == "bounded"

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (3 t, 3) [m] and faces (t, 3) of the drawn mesh: each triangle its own three vertices."""
        v = self.display_vertices[self.triangles].reshape(-1, 3)
        return v, np.arange(len(v)).reshape(-1, 3)

    def describe(self, short: bool = False) -> str:
        """One legend line: the scale, the capacity up and down, the vertices and the gap."""
        u = self.units
        name = f"{self.kind} capacity polytope"
        if not self.drawn:
            why = "a joint without a limit" if self.status == "unbounded" else "it spans less than 3-D"
            return f"{name}: {self.status} ({why}), not drawn"
        hidden = "" if self.visible else " (hidden at first)"
        mm = 1e3 * self.scale
        if short:
            return f"{name}{hidden}: 1 {u} = {mm:.3g} mm; up {self.up:.4g} {u}, down {self.down:.4g} {u}"
        return (
            f"{name} ({self.settings}){hidden}: 1 {u} drawn {mm:.4g} mm about the reference point; "
            f"up {self.up:.4g} {u}, down {self.down:.4g} {u}; {len(self.display_vertices)} vertices, inner "
            f"approximation within {100.0 * self.gap:.2g} % (measured)"
        )


def polytope_display(polytope: CapacityPolytope, target: float, path: str, visible: bool = True) -> PolytopeDisplay:
    """Scale a capacity polytope for display: its farthest vertex drawn ``target`` [m] (module notes).

    Parameters
    ----------
    polytope
        The force or velocity polytope (:func:`~dexmanip.capacity.polytope.capacity_polytope`).
    target
        Drawn distance of the farthest vertex from the reference point [m] (``fraction`` x object size).
    path
        meshcat path of the layer.
    visible
        Whether the layer is shown at first.
    """
    kind = polytope.kind.value
    if kind not in POLYTOPE_KINDS:
        raise ConfigurationError(f"the viewer draws the {' and '.join(POLYTOPE_KINDS)} polytopes, not {kind!r}")
    reach = float(np.max(np.linalg.norm(polytope.vertices, axis=1), initial=0.0))
    scale = target / reach if polytope.is_bounded and reach > 0 else float("nan")
    drawn = polytope.vertices * scale if polytope.is_bounded and reach > 0 else np.zeros((0, 3))
    return PolytopeDisplay(
        kind=kind,
        path=path,
        units=polytope.units,
        scale=scale,
        display_vertices=drawn,
        triangles=polytope.triangles if len(drawn) else np.zeros((0, 3), dtype=int),
        visible=visible,
        up=polytope.up,
        down=polytope.down,
        gap=polytope.gap,
        status=polytope.status if reach > 0 or not polytope.is_bounded else "flat",
        settings=_settings(polytope),
        color=POLYTOPE_COLORS[kind],
    )


def _settings(polytope: CapacityPolytope) -> str:
    """The contact model of the polytope's LPs, and its friction pyramids for forces."""
    pb = polytope.problem
    if not polytope.kind.is_static:
        return f"{pb.model.value} contacts held"
    return f"{pb.model.value}, mu {pb.friction:g}, {pb.cone_edges}-edge pyramids"


def polytopes_per_grasp(polytopes: Polytopes, n: int) -> list[list[CapacityPolytope]]:
    """The polytopes of each of ``n`` grasps: one (or a sequence, or None) per grasp, in order."""
    if polytopes is None:
        return [[] for _ in range(n)]
    items = [polytopes] if isinstance(polytopes, CapacityPolytope) else list(polytopes)
    if len(items) != n:
        raise ConfigurationError(f"give the capacity polytopes of each of the {n} grasps (or None), got {len(items)}")
    out = []
    for item in items:
        group = [] if item is None else [item] if isinstance(item, CapacityPolytope) else list(item)
        for p in group:
            if not isinstance(p, CapacityPolytope):
                raise ConfigurationError(
                    f"expected CapacityPolytope objects (capacity_polytope), got {type(p).__name__}"
                )
        out.append(group)
    return out
