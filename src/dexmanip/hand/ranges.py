"""Effective ranges of the independent coordinates: every joint's limits seen through q = q0 + B z.

A coordinate z_k of a :class:`~dexmanip.hand.couplings.CouplingMap` moves every joint i with
B[i, k] != 0. Each such 1-DoF joint, q_i = q0_i + b_i . z, stays within its limits [lo_i, hi_i] only on
part of the z space. When every row that z_k moves depends on z_k alone (couplings, locks: q_i = q0_i +
b z_k), the effective range is the intersection of the intervals

    z_k in [(lo_i - q0_i) / b, (hi_i - q0_i) / b]   (ends swapped for b < 0)

over those rows: the leader's own limits narrowed by every follower's. Otherwise (loop closures,
synergies: a joint moved by several coordinates) it is the range z_k takes over the whole polytope
{z : lo <= q0 + B z <= hi}, two linear programs (min and max z_k). Joints with more than one coordinate
(ball, free flyer) and unlimited ends (-inf, inf) constrain nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .couplings import CouplingMap

__all__ = ["CoordinateRange", "effective_ranges"]


@dataclass(frozen=True)
class CoordinateRange:
    """The values an independent coordinate can take with every joint within its limits.

    Attributes
    ----------
    name
        The coordinate (an independent joint or a synergy).
    lower, upper
        The range [rad, m, or synergy units]; -inf / inf when unbounded; lower > upper when no value of
        z_k keeps every joint within its limits.
    lower_from, upper_from
        The joint whose limit gives each end ("" for an unbounded end).
    """

    name: str
    lower: float
    upper: float
    lower_from: str = ""
    upper_from: str = ""

    @property
    def is_empty(self) -> bool:
        """True when no value keeps every joint within its limits."""
        return self.lower > self.upper


def _limited_rows(cmap: CouplingMap) -> list[tuple[str, int, float, float, float]]:
    """(joint name, velocity row, q0, lower, upper) of every 1-DoF joint with a finite limit."""
    model = cmap.model
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    rows = []
    for j in range(1, model.njoints):
        if model.nqs[j] != 1 or model.nvs[j] != 1:
            continue
        iq, iv = int(model.idx_qs[j]), int(model.idx_vs[j])
        if math.isfinite(lo[iq]) or math.isfinite(hi[iq]):
            rows.append((str(model.names[j]), iv, float(cmap.q0[iq]), float(lo[iq]), float(hi[iq])))
    return rows


def effective_ranges(cmap: CouplingMap) -> tuple[CoordinateRange, ...]:
    """The effective range of each independent coordinate of ``cmap``, in its order (module docstring)."""
    B = cmap.B
    rows = _limited_rows(cmap)
    separable = all(np.count_nonzero(B[iv]) <= 1 for _, iv, *_ in rows)
    out = []
    for k, name in enumerate(cmap.independent):
        if separable:
            out.append(_interval(name, k, B, rows))
        else:
            out.append(_polytope(name, k, B, rows))
    return tuple(out)


def _interval(name: str, k: int, B: np.ndarray, rows: list[tuple[str, int, float, float, float]]) -> CoordinateRange:
    lower, upper, lower_from, upper_from = -math.inf, math.inf, "", ""
    for joint, iv, q0, lo, hi in rows:
        b = float(B[iv, k])
        if b == 0.0:
            continue
        ends = ((lo - q0) / b, (hi - q0) / b)
        z_lo, z_hi = (ends[0], ends[1]) if b > 0 else (ends[1], ends[0])
        if z_lo > lower:
            lower, lower_from = z_lo, joint
        if z_hi < upper:
            upper, upper_from = z_hi, joint
    return CoordinateRange(name, lower, upper, lower_from, upper_from)


def _polytope(name: str, k: int, B: np.ndarray, rows: list[tuple[str, int, float, float, float]]) -> CoordinateRange:
    """Min and max of z_k subject to lo <= q0 + B z <= hi (HiGHS), with the joint tight at each optimum."""
    n_z = B.shape[1]
    A, b, who = [], [], []
    for joint, iv, q0, lo, hi in rows:
        if math.isfinite(hi):
            A.append(B[iv])
            b.append(hi - q0)
            who.append(joint)
        if math.isfinite(lo):
            A.append(-B[iv])
            b.append(q0 - lo)
            who.append(joint)
    ends: list[tuple[float, str]] = []
    from scipy.optimize import linprog  # lazily: its import is ~80 ms of start-up

    for sign in (1.0, -1.0):
        c = np.zeros(n_z)
        c[k] = sign
        res = linprog(c, A_ub=np.array(A) if A else None, b_ub=np.array(b) if b else None, bounds=(None, None))
        if res.status == 3:  # unbounded
            ends.append((-sign * math.inf, ""))
        elif res.status == 2:  # infeasible: no z keeps every joint within its limits
            return CoordinateRange(name, math.inf, -math.inf)
        else:
            slack = np.asarray(b) - np.asarray(A) @ res.x
            ends.append((sign * float(res.fun), who[int(np.argmin(slack))]))
    (lower, lower_from), (upper, upper_from) = ends
    return CoordinateRange(name, lower, upper, lower_from, upper_from)
