"""The local, continuous stage: SLSQP (or trust-constr) over q from one start.

The contact point is the link point c_i(q), held on the surface by sdf(c_i(q)) = 0 (a rolling contact: its
shape's signed distance d_i(q) = 0); with ``objective="min"`` over several axes the epigraph form is solved
(maximise s subject to M(p_j) >= s). Each solve keeps its best feasible iterate, and a failed solve is run
once more from its best point.

Stall. A solve stops early (``callback`` raises ``StopIteration``, scipy's documented way) after
:data:`STALL_ITERATIONS` iterations in a row that neither raise the best feasible value F* by more than
:data:`STALL_RELATIVE` |F*| nor visit an iterate whose F is above F* by as much (an infeasible iterate above
F* may still lead to a better feasible one), or after :data:`STALL_FEASIBLE` iterations without a better
feasible value whatever the iterates: SLSQP on the non-smooth constraints (stability, a fingertip rolling
over its shape's edges) can circle the optimum until ``max_iterations`` without improving it. The best
feasible iterate is what the solve returns either way; it also stops at a deadline (``--max-seconds``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .constraints import (
    FORCE_CLOSURE_MARGIN,
    constraint_values,
    couplings,
    finger_distances,
    geometry_constraints,
    object_clearance,
    regions,
    stability,
    surface,
)
from .evaluator import _Evaluator

__all__: list[str] = []

_FEASIBLE = 1e-6  # largest scaled constraint violation of an iterate counted as feasible (polished later)
#: Iterations in a row without progress (see the module docstring) after which a local solve stops.
STALL_ITERATIONS = 10
#: Progress means a best feasible value, or an iterate's value, above the best by this fraction of it.
STALL_RELATIVE = 1e-9
#: Iterations in a row without a better feasible value (infeasible iterates above it included) after which a
#: local solve stops, once it has a feasible iterate.
STALL_FEASIBLE = 3 * STALL_ITERATIONS


class _Local:
    """One local solve's functions of x = q (or (q, s) in the epigraph form), cached per x."""

    def __init__(self, ev: _Evaluator, scale: float, epigraph: bool) -> None:
        self.ev = ev
        self.scale = scale
        self.epigraph = epigraph
        self.n = ev.n
        c = ev.problem.constraints
        self.stable = c.stable
        self.fingers = c.finger_collisions
        self._v: tuple[bytes, dict[str, Any]] | None = None
        self._g: tuple[bytes, dict[str, Any]] | None = None
        self.best_value = -math.inf
        self.best_q: np.ndarray | None = None
        self._stalled = 0
        self._unimproved = 0  # iterations since the best feasible value last rose
        self._reference = -math.inf  # the best feasible value when progress was last seen
        self.stopped = ""  # why the callback stopped the solve ("stalled", "deadline"), else ""

    def callback(self, x: np.ndarray, deadline: float | None) -> None:
        """After each iteration: stop at the deadline, or when the solve stalls (module docstring)."""
        if deadline is not None and time.perf_counter() >= deadline:
            self.stopped = "deadline"
            raise StopIteration
        value = self.values(x)["value"]
        ref = self._reference
        tol = STALL_RELATIVE * abs(ref) if math.isfinite(ref) else 0.0
        improved = not math.isfinite(ref) or self.best_value > ref + tol
        self._unimproved = 0 if improved else self._unimproved + 1
        if improved or value > max(ref, self.best_value) + tol:
            self._stalled = 0
        else:
            self._stalled += 1
        self._reference = max(ref, self.best_value) if improved else ref
        if self._stalled >= STALL_ITERATIONS or (math.isfinite(self.best_value) and self._unimproved >= STALL_FEASIBLE):
            self.stopped = "stalled"
            raise StopIteration

    def _q(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[: self.n], dtype=float)

    def values(self, x: np.ndarray) -> dict[str, Any]:
        """The rows at x (cached), ``ineq`` >= 0 and ``eq`` = 0; the best feasible iterate is kept."""
        key = np.asarray(x, float).tobytes()
        if self._v is not None and self._v[0] == key:
            return self._v[1]
        out, ineq, epigraph = self._rows(x)
        if out["violation"] <= _FEASIBLE and out["value"] > self.best_value:  # the best feasible iterate seen
            self.best_value, self.best_q = out["value"], np.array(self._q(x))
        if self.epigraph:
            ineq.append(epigraph - x[-1])
        out["ineq"] = np.concatenate(ineq) if ineq else np.zeros(0)
        self._v = (key, out)
        return out

    def _rows(self, x: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray], np.ndarray]:
        """The values at x (``violation`` and F ``value`` included), the inequality rows, M / scale per axis."""
        ev = self.ev
        kin = ev._kinematics(self._q(x))
        m, fast = ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        out: dict[str, Any] = {"kin": kin, "m": m[0], "fast": bool(fast[0])}
        out["eq"], ineq, stable = constraint_values(ev, kin)
        if stable is not None:
            g, out["hull"] = stable
            ineq.append(np.array([(g - ev.problem.constraints.min_quality - FORCE_CLOSURE_MARGIN)]))
        plain = np.concatenate(ineq) if ineq else np.zeros(0)
        out["violation"] = max(float(np.max(np.abs(out["eq"]), initial=0.0)), -float(np.min(plain, initial=0.0)))
        out["value"] = float(ev.objective(m[0]))
        return out, ineq, m[0] / self.scale

    def gradients(self, x: np.ndarray) -> dict[str, Any]:
        """Jacobians of the rows of :meth:`values` in x (cached)."""
        key = np.asarray(x, float).tobytes()
        if self._g is not None and self._g[0] == key:
            return self._g[1]
        out, rows, epigraph = self._jacobians(x)
        if self.epigraph:
            rows.append(np.hstack([epigraph, -np.ones((epigraph.shape[0], 1))]))
        nx = len(x)
        out["ineq"] = np.vstack(rows) if rows else np.zeros((0, nx))
        assert out["ineq"].shape[1] == nx and out["eq"].shape[1] == nx
        self._g = (key, out)
        return out

    def _jacobians(self, x: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray], np.ndarray]:
        """The Jacobians at x (``m``, ``eq``), the inequality rows' (in x), dM / dq / scale per axis."""
        ev = self.ev
        v = self.values(x)
        kin = v["kin"]
        G = ev.gradient(kin, v["m"], v["fast"])  # (m_u, n)
        pad = self.pad
        out: dict[str, Any] = {"m": G}
        out["eq"] = pad(np.vstack([surface(ev, kin)[1], couplings(ev, kin)[1]]))
        rows = [pad(regions(ev, kin)[1]), pad(object_clearance(ev, kin)[1])]
        if self.fingers:
            rows.append(pad(finger_distances(ev, kin)[1]))
        rows.append(pad(geometry_constraints(ev, kin)[1]))
        if self.stable:
            _, g, _ = stability(ev, kin, hull=v["hull"])
            rows.append(pad(g[None, :]))
        return out, rows, G / self.scale

    def start(self, q0: np.ndarray) -> np.ndarray:
        """x0: q0, and in the epigraph form s_0 = min_j M(p_j; q0) / scale."""
        if not self.epigraph:
            return q0
        return np.append(q0, float(np.min(self.values(q0)["m"])) / self.scale)

    def scipy_constraints(self, x0: np.ndarray) -> list[dict[str, Any]]:
        """The constraint dicts for scipy: the equalities, and the inequalities when :meth:`has_inequalities`."""
        eq = {"type": "eq", "fun": lambda x: self.values(x)["eq"], "jac": lambda x: self.gradients(x)["eq"]}
        ineq = {"type": "ineq", "fun": lambda x: self.values(x)["ineq"], "jac": lambda x: self.gradients(x)["ineq"]}
        return [eq, ineq] if self.has_inequalities(x0) else [eq]

    def has_inequalities(self, x0: np.ndarray) -> bool:
        """Whether there are inequality rows (counted at x0)."""
        return bool(len(self.values(x0)["ineq"]))

    def pad(self, M: np.ndarray) -> np.ndarray:
        """Rows in q -> rows in x (a zero column for s in the epigraph form)."""
        return np.hstack([M, np.zeros((M.shape[0], 1))]) if self.epigraph else M

    # scipy callbacks
    def fun(self, x: np.ndarray) -> float:
        if self.epigraph:
            return -float(x[-1])
        return -float(self.ev.objective(self.values(x)["m"])) / self.scale

    def jac(self, x: np.ndarray) -> np.ndarray:
        if self.epigraph:
            g = np.zeros(len(x))
            g[-1] = -1.0
            return g
        G = self.gradients(x)["m"]
        ev = self.ev
        if ev.problem.objective == "min":  # one axis (the epigraph handles several)
            return -G[0] / self.scale
        return -(ev.weights @ G) / self.scale


def _solve_local(ev: _Evaluator, q0: np.ndarray, scale: float, deadline: float | None = None) -> tuple[np.ndarray, Any]:
    """Run the local solver from q0 (objective divided by ``scale``); return the final q and scipy's result.

    The best feasible iterate seen is kept when the solver ends infeasible or below it, and a solve that
    fails (SLSQP's line search, iteration limit, a stall) is run once more from its best point, rescaled to its
    value (not after the deadline, ``time.perf_counter()`` seconds, at which a solve stops).
    """
    q, res, value = _solve_once(ev, q0, scale, deadline)
    if not res.success and value > 0 and (deadline is None or time.perf_counter() < deadline):
        q2, res2, value2 = _solve_once(ev, q, value, deadline)
        if value2 >= value:
            return q2, res2
    return q, res


def _solve_once(
    ev: _Evaluator, q0: np.ndarray, scale: float, deadline: float | None = None
) -> tuple[np.ndarray, Any, float]:
    epigraph = ev.problem.objective == "min" and len(ev.axes) > 1
    return _minimize(_Local(ev, scale, epigraph), q0, deadline)


def _minimize(local: _Local, q0: np.ndarray, deadline: float | None = None) -> tuple[np.ndarray, Any, float]:
    """The one SLSQP (or trust-constr) driver: from q0, the final (or best feasible) q, scipy's result, its F.

    ``local`` gives the functions of x (a single instant's :class:`_Local`, or a path's), the start
    x0 (:meth:`_Local.start`) and the constraints passed to scipy (:meth:`_Local.scipy_constraints`).
    """
    from scipy.optimize import minimize

    ev = local.ev
    s = ev.problem.search
    lo, hi = ev.hand.lower_limits, ev.hand.upper_limits
    q0 = np.clip(q0, lo, hi)
    bounds: list[tuple[float | None, float | None]] = [
        (float(a) if np.isfinite(a) else None, float(b) if np.isfinite(b) else None)
        for a, b in zip(lo, hi, strict=True)
    ]
    x0 = local.start(q0)
    if local.epigraph:
        bounds.append((None, None))
    if s.method == "SLSQP":
        options: dict[str, Any] = {"maxiter": s.max_iterations, "ftol": s.ftol}
    else:
        options = {"maxiter": s.max_iterations, "gtol": s.ftol, "xtol": 1e-12, "verbose": 0}
    res = minimize(
        local.fun,
        x0,
        jac=local.jac,
        bounds=bounds,
        constraints=local.scipy_constraints(x0),
        method=s.method,
        options=options,
        callback=lambda x, *_: local.callback(np.asarray(x, dtype=float), deadline),
    )
    if local.stopped:
        res.message = f"stopped: {local.stopped} ({res.message})"
    q = np.clip(np.asarray(res.x[: ev.n], float), lo, hi)
    final = local.values(np.concatenate([q, res.x[ev.n :]]))
    value = final["value"] if final["violation"] <= _FEASIBLE else -math.inf
    if local.best_q is not None and local.best_value > value:
        q, value = local.best_q, local.best_value  # the solver ended infeasible or below an iterate it visited
    return q, res, value
