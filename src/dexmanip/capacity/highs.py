"""One small dense LP solved by HiGHS, with as little call overhead as scipy allows.

    minimise c^T x  s.t.  A_eq x = b_eq,  A_ub x <= b_ub,  lower <= x <= upper

The capacity LPs are tiny (tens of variables) and solved by the thousand in a sweep, so the cost of a call
matters more than the solve: ``scipy.optimize.linprog`` spends about as long validating its inputs and
its options as HiGHS spends solving. When scipy bundles HiGHS's Python core (``scipy.optimize._highspy.
_core``, scipy >= 1.15) the model goes to it directly (presolve off: it costs more than it saves at this
size); otherwise, or if that core is missing anything used here, ``linprog(method="highs")`` solves it.
Both give the same optimum (``tests/test_capacity.py`` checks them against each other); on a degenerate
LP the dual values may be another of the optimal dual solutions.

The result is a ``scipy.optimize.OptimizeResult`` with linprog's fields (``x``, ``fun``, ``status`` 0
optimal / 2 infeasible / 3 unbounded, ``message``, ``ineqlin.marginals``, ``eqlin.marginals``) and
``solver``: ``"highs core"`` or ``"linprog"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult, linprog

__all__ = ["solve_lp"]

try:  # scipy's bundled HiGHS bindings: a private module, used only if it has everything used here
    from scipy.optimize._highspy import _core as _hc

    _MODEL = _hc.HighsModelStatus
    _CORE = all(hasattr(_hc, n) for n in ("HighsLp", "_Highs", "MatrixFormat")) and all(
        hasattr(_MODEL, n) for n in ("kOptimal", "kInfeasible", "kUnbounded", "kUnboundedOrInfeasible")
    )
except ImportError:  # pragma: no cover - older scipy
    _CORE = False


def solve_lp(
    c: np.ndarray,
    A_eq: np.ndarray,
    b_eq: np.ndarray,
    A_ub: np.ndarray,
    b_ub: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    core: bool | None = None,
) -> OptimizeResult:
    """Solve the LP of the module docstring (dense arrays; ``lower`` / ``upper`` may hold -inf / inf).

    ``core``: True forces scipy's HiGHS core, False ``linprog``; None (default) takes the core when present.
    """
    c, lower, upper = (np.asarray(a, dtype=float) for a in (c, lower, upper))
    A_eq, b_eq, A_ub, b_ub = (np.asarray(a, dtype=float) for a in (A_eq, b_eq, A_ub, b_ub))
    if core is None:
        core = _CORE
    if core and _CORE:
        return _solve_core(c, A_eq, b_eq, A_ub, b_ub, lower, upper)
    bounds = [
        (float(lo) if np.isfinite(lo) else None, float(hi) if np.isfinite(hi) else None)
        for lo, hi in zip(lower, upper, strict=True)
    ]
    res = linprog(
        c,
        A_ub=A_ub if len(b_ub) else None,
        b_ub=b_ub if len(b_ub) else None,
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
        options={"presolve": False},
    )
    res.solver = "linprog"
    return res


def _solve_core(
    c: np.ndarray,
    A_eq: np.ndarray,
    b_eq: np.ndarray,
    A_ub: np.ndarray,
    b_ub: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> OptimizeResult:
    A = np.vstack([A_eq, A_ub])
    n_eq = len(b_eq)
    rows, cols = A.shape
    mask = A != 0.0
    counts = mask.sum(axis=0)
    start = np.zeros(cols + 1, dtype=np.int32)
    np.cumsum(counts, out=start[1:])
    index = np.nonzero(mask.T)  # column-major order: (column, row) pairs
    lp = _hc.HighsLp()
    lp.num_col_, lp.num_row_ = cols, rows
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = cols, rows
    lp.a_matrix_.format_ = _hc.MatrixFormat.kColwise
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.asarray(lower, dtype=float)
    lp.col_upper_ = np.asarray(upper, dtype=float)
    lp.row_lower_ = np.concatenate([b_eq, np.full(len(b_ub), -np.inf)])
    lp.row_upper_ = np.concatenate([b_eq, b_ub])
    lp.a_matrix_.start_ = start
    lp.a_matrix_.index_ = index[1].astype(np.int32)
    lp.a_matrix_.value_ = A.T[mask.T]
    highs = _hc._Highs()
    highs.setOptionValue("output_flag", False)
    highs.setOptionValue("presolve", "off")
    highs.passModel(lp)
    highs.run()
    status = highs.getModelStatus()
    out: dict[str, Any] = {"solver": "highs core", "message": highs.modelStatusToString(status)}
    if status == _MODEL.kOptimal:
        sol = highs.getSolution()
        dual = np.asarray(sol.row_dual, dtype=float)
        x = np.asarray(sol.col_value, dtype=float)
        out |= {
            "status": 0,
            "x": x,
            "fun": float(np.dot(c, x)),
            "eqlin": OptimizeResult(marginals=dual[:n_eq]),
            "ineqlin": OptimizeResult(marginals=dual[n_eq:]),
        }
    elif status == _MODEL.kInfeasible:
        out |= {"status": 2, "x": None}
    elif status == _MODEL.kUnbounded or (
        # x = 0 is feasible for every capacity LP whose limits contain 0: "unbounded or infeasible" is unbounded
        status == _MODEL.kUnboundedOrInfeasible
        and bool(np.all(b_eq == 0) and np.all(b_ub >= 0) and np.all(lower <= 0) and np.all(upper >= 0))
    ):
        out |= {"status": 3, "x": None}
    else:  # HiGHS could not tell, or failed outright: linprog (with presolve) decides, in its words
        return solve_lp(c, A_eq, b_eq, A_ub, b_ub, lower, upper, core=False)
    return OptimizeResult(out)
