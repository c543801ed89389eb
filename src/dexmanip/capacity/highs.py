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
from scipy.sparse import csc_array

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
    if not (core and _CORE):
        res = linprog(
            c,
            A_ub=A_ub if len(b_ub) else None,
            b_ub=b_ub if len(b_ub) else None,
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=np.column_stack([lower, upper]),
            method="highs",
            options={"presolve": False},
        )
        res.solver = "linprog"
        return res
    A = csc_array(np.vstack([A_eq, A_ub]))  # HiGHS's column-wise format: start_, index_, value_
    n_eq = len(b_eq)
    lp = _hc.HighsLp()
    lp.num_row_, lp.num_col_ = A.shape
    lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = A.shape
    lp.a_matrix_.format_ = _hc.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = A.indptr, A.indices, A.data
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = c, lower, upper
    lp.row_lower_ = np.concatenate([b_eq, np.full(len(b_ub), -np.inf)])
    lp.row_upper_ = np.concatenate([b_eq, b_ub])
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
    else:  # HiGHS could not tell, or failed outright: linprog decides, in its words
        return solve_lp(c, A_eq, b_eq, A_ub, b_ub, lower, upper, core=False)
    return OptimizeResult(out)
