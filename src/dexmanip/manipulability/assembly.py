"""The one metric assembly: from contact Jacobians to directional metrics, for N postures at once.

Every command (``analyze``, ``compare``, ``sweep``, ``optimize``) computes its metrics here; nothing else
assembles a metric.

Step 1, constraints (:func:`metric_constraints`). For each posture, contact i contributes rows to the
constraint ``A q_dot = S u`` that ties the joint motion to the object quantity u (see
:mod:`dexmanip.manipulability.form`). With J_i the ``LOCAL_WORLD_ALIGNED`` Jacobian (6, n) of the contact
point welded to its link, r_i the vector from the reference point A to the contact [m] and n_i the
object's outward normal (world axes):

- paper model: velocity A_i = J_iCv = J_iv + [r_i x] J_iw, S_i = I_3; angular A_i = J_iw, S_i = I_3;
  force A_i = J_iv, S_i = I_3, dualised (each contact force adds to the resultant, G_if = I);
- standard models (hard / soft finger, complete): A_i = H_i J_i, S_i = H_i G_i with H_i the model's
  constraint rows and G_i = [[I, [r_i x]^T], [0, I]] (the 6-D twist u = [v; w] at A), then the metric's
  half of the twist form: the slice (``pure``) or the projection (``free``, a Schur complement) onto v
  for velocity and force, onto w for angular; force is the dual of the velocity form.

Step 2, forms (:func:`constraint_cost`, :func:`finish`). The cost Q = S^T (A A^T)^{-1} S is computed
for all postures at once from one batched SVD of A. A posture whose A is well conditioned (every singular
value above ``FAST_RTOL`` times the largest) and whose reduced 3 x 3 cost is too takes this batched path;
every other posture takes the exact path of :class:`~dexmanip.manipulability.form.Form` (explicit
reachable subspace, no thresholded eigenvalue), posture by posture. Both paths give the same numbers where
both apply (``tests/test_assembly.py``).

Joint couplings enter through the Jacobians: pass J B (the Jacobian in the hand's independent
coordinates z, ``q = q0 + B z``) and every metric is that of the coupled hand.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..vocabulary import ContactModel, Coupling, Metric
from .contact_maps import (
    constraint_rows,
    contact_twist_maps,
    grasp_matrix,
    shift_jacobian,
    skew_batch,
    stacked_identity,
)
from .form import RANK_RTOL, Ellipsoid, Extrema, Form, canonical_signs, extrema

#: A posture takes the batched path when its smallest singular value (and its reduced cost's smallest
#: eigenvalue) exceeds FAST_RTOL times the largest; otherwise the exact ``Form`` path decides ranks.
FAST_RTOL = 1e3 * RANK_RTOL
#: Below this ratio s_min / s_max of a constraint Jacobian's kept singular values the posture counts as next to
#: a kinematic singularity (M along some direction is 1e12 times M along another): see
#: :meth:`Assembly.near_singular`.
NEAR_SINGULAR_RTOL = 1e-6
_V = slice(0, 3)
_W = slice(3, 6)
_E_V = np.vstack([np.eye(3), np.zeros((3, 3))])
_E_W = np.vstack([np.zeros((3, 3)), np.eye(3)])
_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def metric_constraints(
    metric: Metric,
    model: ContactModel,
    J_contacts: np.ndarray,
    r_ref_contacts: np.ndarray,
    normals_world: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The constraint ``A q_dot = S u`` of a metric, stacked over contacts in their order.

    Parameters
    ----------
    metric, model
        Which metric, under which contact model (see the module docstring).
    J_contacts
        Contact-point Jacobians, ``LOCAL_WORLD_ALIGNED``, shape (..., k, 6, n) (n: joints, or independent
        coordinates z when the caller passed J B).
    r_ref_contacts
        Vectors from the reference point A to each contact [m], world axes, shape (..., k, 3).
    normals_world
        Object's outward unit normal at each contact, world axes, shape (..., k, 3).

    Returns
    -------
    A, S
        Shapes (..., m, n) and (..., m, d): d = 3 under the paper model, 6 (the twist [v; w] at A)
        under a standard model. Under the paper model S = [I; ...; I] is the same for every posture and
        comes as one (m, d) array (it broadcasts).
    """
    J = np.asarray(J_contacts, dtype=float)
    *lead, k, _, n = J.shape
    if model is ContactModel.PAPER:
        return _paper_rows((metric,), J, r_ref_contacts)[0], stacked_identity(k)
    H = constraint_rows(model, normals_world)  # (..., k, c, 6)
    c = H.shape[-2]
    A = (H @ J).reshape(*lead, k * c, n)
    S = (H @ contact_twist_maps(r_ref_contacts)).reshape(*lead, k * c, 6)
    return A, S


def _paper_rows(metrics: Sequence[Metric], J: np.ndarray, r_ref_contacts: np.ndarray) -> np.ndarray:
    """The paper model's A of each metric, stacked on a new first axis: (len(metrics), ..., 3 k, n).

    Velocity J_iCv = J_iv + [r_i x] J_iw (the contact link's point at A), angular J_iw, force J_iv.
    """
    *lead, k, _, n = J.shape
    out = np.empty((len(metrics), *lead, k, 3, n))
    for j, metric in enumerate(metrics):
        if metric is Metric.VELOCITY:
            np.add(J[..., :3, :], skew_batch(r_ref_contacts) @ J[..., 3:, :], out=out[j])
        else:
            out[j] = J[..., 3:, :] if metric is Metric.ANGULAR else J[..., :3, :]
    return out.reshape(len(metrics), *lead, 3 * k, n)


# ---------------------------------------------------------------------- step 2: forms
def constraint_cost(A: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q = S^T (A A^T)^{-1} S for N postures from one batched SVD of A, and where it is well conditioned.

    Parameters
    ----------
    A, S
        Shapes (N, m, n) and (N, m, d) (or (m, d), shared by every posture).

    Returns
    -------
    Q, fast
        Q (N, d, d) (NaN where A is rank deficient or ill conditioned) and the mask of postures whose A has
        full row rank with s_min > ``FAST_RTOL`` s_max. The others need the exact path.
    """
    Q, fast, _ = _constraint_cost_svd(A, S)
    return Q, fast


def _constraint_cost_svd(
    A: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """:func:`constraint_cost` and the SVD factors (U, s) it computed (None when it computed none)."""
    N, m, n = A.shape
    d = S.shape[-1]
    if m == 0 or m > n:
        return np.full((N, d, d), np.nan), np.zeros(N, dtype=bool), None
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    fast = s[:, -1] > FAST_RTOL * s[:, 0]
    W = (np.swapaxes(U, 1, 2) @ S) / np.where(fast[:, None], s, 1.0)[:, :, None]
    Q = np.swapaxes(W, 1, 2) @ W  # W^T W is symmetric to rounding: eigh reads one triangle
    if not fast.all():
        Q[~fast] = np.nan
    return Q, fast, (U, s)


def _well_conditioned(w: np.ndarray) -> np.ndarray:
    """Rows of ascending eigenvalues (N, d) whose smallest exceeds FAST_RTOL times the largest."""
    return w[:, 0] > FAST_RTOL * w[:, -1]


def _exact_form(
    metric: Metric,
    model: ContactModel,
    coupling: Coupling,
    A: np.ndarray,
    S: np.ndarray,
    svd: tuple[np.ndarray, np.ndarray] | None = None,
) -> Form:
    """The metric's form of one posture through :class:`Form` (explicit subspaces)."""
    form = Form.from_constraints(A, S, svd)
    if model is not ContactModel.PAPER:
        E = _E_W if metric is Metric.ANGULAR else _E_V
        form = form.slice(E) if coupling is Coupling.PURE else form.project(E)
    return form.dual() if metric is Metric.FORCE else form


@dataclass(frozen=True)
class MetricBatch:
    """One directional metric at N postures: its 3 x 3 cost where batched, exact forms elsewhere.

    M(p) = 1 / (p^T C p) on the reachable subspace (0 outside it, inf along a free direction).

    Attributes
    ----------
    metric
        Which metric.
    cost
        C (N, 3, 3) of the batched postures (NaN on the exact ones): J_Cv [m^-2], J_Cw [1] or J_Cf [m^2].
    batched
        (N,) True where ``cost`` holds the metric; False where ``exact_forms`` does.
    eigenvalues, axes
        Ascending eigenvalues (N, 3) of ``cost`` and their unit eigenvectors (N, 3, 3) as columns (NaN on
        the exact postures).
    exact_forms
        The :class:`Form` of each posture taken by the exact path, by posture index.

    Notes
    -----
    Problem 1 at every posture (computed on first use): ``maximum`` along ``max_axis`` (N, 3), ``minimum``
    along ``min_axis``, ``isotropy`` = M_min / M_max and ``reachable_dim``. Axes have the canonical sign of
    :func:`~dexmanip.manipulability.form.extrema` (M(p) = M(-p)).
    """

    metric: Metric
    cost: np.ndarray
    batched: np.ndarray
    eigenvalues: np.ndarray
    axes: np.ndarray
    exact_forms: dict[int, Form]

    def __len__(self) -> int:
        return int(self.batched.shape[0])

    @property
    def n_exact(self) -> int:
        """How many postures took the exact path."""
        return len(self.exact_forms)

    def form(self, i: int) -> Form:
        """The exact :class:`Form` of posture i (built from the batched cost when i was batched)."""
        if i in self.exact_forms:
            return self.exact_forms[i]
        return Form.well_conditioned(self.cost[i], self.eigenvalues[i], self.axes[i])

    def values(self, directions: np.ndarray | Sequence[float]) -> np.ndarray:
        """M along unit directions (m, 3) [or (3,)] at every posture: shape (N, m) [or (N,)]."""
        from ..directions import normalize_directions

        p = normalize_directions(directions, 3)
        single = p.ndim == 1
        P = p.reshape(-1, 3)
        cost = np.einsum("ji,nik,jk->nj", P, np.where(self.batched[:, None, None], self.cost, np.eye(3)), P)
        out = 1.0 / cost
        for i, form in self.exact_forms.items():
            out[i] = form.metric(P)
        return out[:, 0] if single else out

    @cached_property
    def _problem1(self) -> tuple[np.ndarray, ...]:
        fast = self.batched
        w = np.where(fast[:, None], self.eigenvalues, 1.0)
        maximum = np.where(fast, 1.0 / w[:, 0], np.nan)
        minimum = np.where(fast, 1.0 / w[:, 2], np.nan)
        isotropy = np.where(fast, w[:, 0] / w[:, 2], np.nan)
        max_axis = canonical_signs(self.axes[:, :, 0])
        min_axis = canonical_signs(self.axes[:, :, 2])
        reachable = np.where(fast, 3, 0)
        for i, form in self.exact_forms.items():
            ex = extrema(form)
            maximum[i], minimum[i] = ex.max, ex.min
            max_axis[i], min_axis[i] = ex.max_axis, ex.min_axis
            isotropy[i] = form.ellipsoid().isotropy
            reachable[i] = form.reachable_dim
        return maximum, max_axis, minimum, min_axis, isotropy, reachable

    @property
    def maximum(self) -> np.ndarray:
        """max_p M(p) at each posture, (N,)."""
        return self._problem1[0]

    @property
    def max_axis(self) -> np.ndarray:
        """The best axis at each posture (world frame), (N, 3)."""
        return self._problem1[1]

    @property
    def minimum(self) -> np.ndarray:
        """min_p M(p) at each posture (0 when the reachable subspace is not the whole space), (N,)."""
        return self._problem1[2]

    @property
    def min_axis(self) -> np.ndarray:
        """The worst axis at each posture (world frame), (N, 3)."""
        return self._problem1[3]

    @property
    def isotropy(self) -> np.ndarray:
        """M_min / M_max in [0, 1] at each posture, (N,)."""
        return self._problem1[4]

    @property
    def reachable_dim(self) -> np.ndarray:
        """Dimension of the reachable subspace at each posture, (N,)."""
        return self._problem1[5]


def _reduce(
    metric: Metric, model: ContactModel, coupling: Coupling, Q: np.ndarray, fast: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The metric's 3 x 3 cost C (N, 3, 3) from the unreduced Q in closed form, and where it stays batched.

    Paper model: Q itself; pure: the block Q_vv (Q_ww for angular); free: the Schur complement
    Q_vv - Q_vw Q_ww^{-1} Q_wv. Postures off the batched path get C = I (a placeholder for the eigh).
    """
    fast = np.asarray(fast, dtype=bool)
    if model is ContactModel.PAPER:
        C = Q
    else:
        keep, other = (_W, _V) if metric is Metric.ANGULAR else (_V, _W)
        C = Q[:, keep, keep]
        if coupling is Coupling.FREE:
            Qoo = np.where(fast[:, None, None], Q[:, other, other], _EYE3)
            fast = fast & _well_conditioned(np.linalg.eigvalsh(Qoo))
            Qko = Q[:, keep, other]
            X = np.linalg.solve(np.where(fast[:, None, None], Qoo, _EYE3), np.swapaxes(Qko, 1, 2))
            C = C - Qko @ X
    if not fast.all():
        C = np.where(fast[:, None, None], C, _EYE3)
    return C, fast


def _decomposed(
    metric: Metric,
    model: ContactModel,
    coupling: Coupling,
    C: np.ndarray,
    fast: np.ndarray,
    w: np.ndarray,
    V: np.ndarray,
    exact_constraints: Callable[[int], tuple[Any, ...]],
) -> MetricBatch:
    """The metric at every posture from its reduced cost C and C's eigen-decomposition (w ascending, V).

    ``fast`` marks the postures whose A and whose C are both well conditioned (the batched ones).
    """
    all_fast = bool(fast.all())
    if metric is Metric.FORCE:  # the dual: cost C^{-1}, eigenvalues 1 / w in reverse order, same axes
        w, V = 1.0 / w[:, ::-1], V[:, :, ::-1]
        C = (V * w[:, None, :]) @ np.swapaxes(V, 1, 2)
    exact = {}
    if not all_fast:
        C = np.where(fast[:, None, None], C, np.nan)
        w = np.where(fast[:, None], w, np.nan)
        V = np.where(fast[:, None, None], V, np.nan)
        for i in np.flatnonzero(~fast):
            exact[int(i)] = _exact_form(metric, model, coupling, *exact_constraints(int(i)))
    return MetricBatch(metric=metric, cost=C, batched=fast, eigenvalues=w, axes=V, exact_forms=exact)


def finish(
    metric: Metric,
    model: ContactModel,
    coupling: Coupling,
    Q: np.ndarray,
    fast: np.ndarray,
    exact_constraints: Callable[[int], tuple[Any, ...]],
) -> MetricBatch:
    """From the unreduced costs Q (N, d, d) to the metric at every posture.

    The batched postures are reduced in closed form (paper: Q itself; pure: the block Q_vv or Q_ww; free:
    the Schur complement Q_vv - Q_vw Q_ww^{-1} Q_wv; force: the inverse of the velocity cost) and
    eigen-decomposed together; a posture whose reduced cost is ill conditioned joins the exact path, which
    rebuilds its :class:`Form` from ``exact_constraints(i) -> (A, S)`` (or ``(A, S, (U, s))`` with A's SVD).
    """
    return _finish_together([(metric, Q, fast, exact_constraints)], model, coupling)[metric]


def _finish_together(
    parts: Sequence[tuple[Metric, np.ndarray, np.ndarray, Callable[[int], tuple[Any, ...]]]],
    model: ContactModel,
    coupling: Coupling,
) -> dict[Metric, MetricBatch]:
    """:func:`finish` of several metrics ``(metric, Q, fast, exact_constraints)`` with one batched eigh."""
    reduced = [_reduce(m, model, coupling, Q, fast) for m, Q, fast, _ in parts]
    C_all = reduced[0][0] if len(reduced) == 1 else np.concatenate([C for C, _ in reduced])
    w_all, V_all = np.linalg.eigh(C_all)  # reads one triangle: every C is symmetric to rounding
    conditioned = _well_conditioned(w_all)
    out: dict[Metric, MetricBatch] = {}
    start = 0
    for (m, _, _, rows), (C, fast) in zip(parts, reduced, strict=True):
        sl = slice(start, start + C.shape[0])
        start += C.shape[0]
        out[m] = _decomposed(m, model, coupling, C, fast & conditioned[sl], w_all[sl], V_all[sl], rows)
    return out


@dataclass(frozen=True)
class Assembly:
    """The metrics of N postures of one grasp set-up (contact model, coupling, reference point).

    Attributes
    ----------
    model, coupling
        Contact model and coupling (``coupling`` is None under the paper model).
    metrics
        The requested metrics, by :class:`~dexmanip.vocabulary.Metric`.
    twist_cost, twist_batched
        Under a standard model, the 6-D twist form Q = G (J J^T)^{-1} G^T (N, 6, 6) [v; w] at A and where
        it was batched (None under the paper model).
    twist_constraints
        ``i -> (A, S)`` of the twist form (standard models): the exact path's input.
    """

    model: ContactModel
    coupling: Coupling | None
    metrics: dict[Metric, MetricBatch]
    twist_cost: np.ndarray | None = None
    twist_batched: np.ndarray | None = None
    twist_constraints: Callable[[int], tuple[Any, ...]] | None = field(default=None, repr=False)
    singular_values: np.ndarray | None = field(default=None, repr=False)

    def conditioning(self, metric: Metric) -> np.ndarray:
        """s_min / s_max of the metric's constraint Jacobian A at every posture (N,), NaN where unknown.

        s_min is A's smallest singular value above the rank tolerance (``RANK_RTOL`` s_max): A has full rank
        in that count, yet M along some directions is (s_max / s_min)^2 times M along others.
        """
        if self.singular_values is None:  # no batched SVD (more constraint rows than joints)
            return np.full(len(self.metrics[metric]), np.nan)
        return _kept_ratio(self.singular_values[list(self.metrics).index(metric)])

    def near_singular(self, i: int, rtol: float = NEAR_SINGULAR_RTOL) -> dict[Metric, float]:
        """The metrics whose constraint Jacobian is nearly singular at posture i: s_min / s_max below ``rtol``.

        Such a posture is next to a kinematic singularity (a straight finger, say): M along some direction
        is (s_max / s_min)^2 times M along another, which describes the singular posture, not a grasp one can
        use. See :meth:`conditioning`.
        """
        if self.singular_values is None:
            return {}
        ratios = _kept_ratio(self.singular_values[:, i])  # every metric at once
        return {m: float(r) for m, r in zip(self.metrics, ratios, strict=True) if r < rtol}  # NaN: A = 0

    def __getitem__(self, metric: Metric | str) -> MetricBatch:
        return self.metrics[Metric.parse(metric, "metric")]  # type: ignore[index]

    def twist_form(self, i: int) -> Form | None:
        """The exact 6-D twist form of posture i (standard models; None under the paper model).

        Always through :meth:`Form.from_constraints` (from the stored SVD: cheap), so that twists the contacts
        leave unconstrained (``free``, M = inf) are found even where the posture was batched.
        """
        if self.twist_cost is None or self.twist_batched is None or self.twist_constraints is None:
            return None
        return Form.from_constraints(*self.twist_constraints(i))


def _row_getter(
    A: np.ndarray, S: np.ndarray, svd: tuple[np.ndarray, np.ndarray] | None = None
) -> Callable[[int], tuple[Any, ...]]:
    """``i -> (A[i], S[i], (U[i], s[i]))`` (S shared by every posture when it is 2-D; no SVD when None)."""

    def rows(i: int) -> tuple[Any, ...]:
        Si = S if S.ndim == 2 else S[i]
        return (A[i], Si) if svd is None else (A[i], Si, (svd[0][i], svd[1][i]))

    return rows


def assemble(
    J_contacts: np.ndarray,
    r_ref_contacts: np.ndarray,
    normals_world: np.ndarray,
    *,
    model: ContactModel | str = ContactModel.PAPER,
    coupling: Coupling | str = Coupling.PURE,
    metrics: Sequence[Metric | str] = tuple(Metric),
) -> Assembly:
    """Every requested metric at N postures: the one assembly behind analyze, compare, sweep and optimize.

    Parameters
    ----------
    J_contacts
        Contact-point Jacobians in ``LOCAL_WORLD_ALIGNED``, shape (N, k, 6, n) or (k, 6, n) for one posture.
    r_ref_contacts
        From the reference point A to each contact [m], world axes, (N, k, 3) or (k, 3).
    normals_world
        Object's outward unit normals at the contacts, world axes, (N, k, 3) or (k, 3).
    model, coupling
        Contact model and, for the standard models, ``pure`` or ``free`` (see the module docstring).
    metrics
        Which metrics to compute.
    """
    model = ContactModel.parse(model, "contact model")
    coupling = Coupling.parse(coupling, "coupling")
    if model is ContactModel.PAPER and coupling is Coupling.FREE:
        from ..errors import ConfigurationError

        raise ConfigurationError(
            "coupling 'free' is for the standard contact models (hard_finger, soft_finger, complete); the paper "
            "model has a constraint of its own per metric (use --model to choose a standard one)"
        )
    J = np.asarray(J_contacts, dtype=float)
    r = np.asarray(r_ref_contacts, dtype=float)
    nrm = np.asarray(normals_world, dtype=float)
    if not np.isfinite(J.sum() + r.sum() + nrm.sum()):  # an inf or NaN anywhere makes the sum non-finite
        from ..errors import ConfigurationError  # LAPACK would hang or fail on inf / NaN

        raise ConfigurationError("the contact Jacobians, points or normals have non-finite (or overflowing) entries")
    if J.ndim == 3:
        J, r, nrm = J[None], r[None], nrm[None]
    wanted = [m if isinstance(m, Metric) else Metric.parse(m, "metric") for m in metrics]
    if model is ContactModel.PAPER:  # one constraint per metric, all of the same shape: one batched SVD
        N = J.shape[0]
        A = _paper_rows(wanted, J, r).reshape(len(wanted) * N, 3 * J.shape[1], J.shape[-1])
        S = stacked_identity(J.shape[1])
        Q, fast, svd = _constraint_cost_svd(A, S)
        parts = []
        for j, m in enumerate(wanted):
            sl = slice(j * N, (j + 1) * N)
            part = None if svd is None else (svd[0][sl], svd[1][sl])
            parts.append((m, Q[sl], fast[sl], _row_getter(A[sl], S, part)))
        batches = _finish_together(parts, model, coupling)
        sv = None if svd is None else svd[1].reshape(len(wanted), N, -1)  # each metric's own A
        return Assembly(model=model, coupling=None, metrics=batches, singular_values=sv)
    A, S = metric_constraints(Metric.VELOCITY, model, J, r, nrm)
    Q, fast, svd = _constraint_cost_svd(A, S)
    rows = _row_getter(A, S, svd)
    out = _finish_together([(m, Q, fast, rows) for m in wanted], model, coupling)
    return Assembly(
        model=model,
        coupling=coupling,
        metrics=out,
        twist_cost=Q,
        twist_batched=fast,
        twist_constraints=rows,
        # one A (the twist's) for every metric
        singular_values=None if svd is None else np.broadcast_to(svd[1], (len(out), *svd[1].shape)),
    )


def _kept_ratio(s: np.ndarray) -> np.ndarray:
    """s_min / s_max over the last axis of singular values (descending order); NaN where s_max = 0.

    s_min is the smallest singular value above ``RANK_RTOL`` s_max (the ones the rank counts).
    """
    smax = s[..., 0]
    smin = np.where(s > RANK_RTOL * smax[..., None], s, np.inf).min(axis=-1)
    return np.divide(smin, smax, out=np.full_like(smax, np.nan), where=smax > 0)


__all__ = [
    "FAST_RTOL",
    "NEAR_SINGULAR_RTOL",
    "Assembly",
    "Ellipsoid",
    "Extrema",
    "MetricBatch",
    "assemble",
    "constraint_cost",
    "constraint_rows",
    "contact_twist_maps",
    "finish",
    "grasp_matrix",
    "metric_constraints",
    "shift_jacobian",
    "skew_batch",
]
