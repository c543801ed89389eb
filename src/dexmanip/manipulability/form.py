"""Manipulability forms, directional metrics and ellipsoids.

One mechanism serves every metric. A *constraint Jacobian* A (rows: what each contact must follow,
columns: all n_v joints) and a *selection* S (which object quantity u those rows must equal) say that a
joint motion q_dot produces the object quantity u when

    A q_dot = S u.

The least joint-speed norm that produces u is ||q_dot||^2 = u^T Q u with the *manipulability form*

    Q = S^T (A A^T)^{-1} S,

and the directional metric along a unit direction p is M(p) = 1 / (p^T Q p). For independent fingers
(A block-diagonal) Q is the paper's sum of inverses, sum_i (J_i J_i^T)^{-1}; shared joints (a wrist, a
palm joint) couple the blocks and the stacked form stays exact.

Rank deficiency (shared-notes convention): when A A^T is singular, u can be produced only if S u lies in
range(A). Those u form the *reachable subspace* R; on R the minimum-norm joint motion gives the cost
u^T S^T (A A^T)^+ S u (the pseudo-inverse restricted to range(A)), and a direction outside R gets M = 0.
This is never a silent pseudo-inverse over the whole space: :class:`Form` keeps R explicitly.

Unconstrained directions: a u with S u = 0 is produced with q_dot = 0 (two hard-finger contacts leave the
spin about the line through them free), so its cost is exactly 0 and M = inf. :meth:`Form.from_constraints`
finds them as the null space of S by a rank test that does not depend on units or on the hand's size
(``NULL_RTOL``, see :func:`unconstrained_directions`), never from a small computed eigenvalue of Q (rounding
leaves one of about 1e-16 of the largest, which read as M = 1e16).

The force metric is the dual: the least torque norm that produces a resultant f is f^T Q^{-1} f, so
M_f(p) = 1 / (p^T Q^{-1} p); directions the form cannot move in are resisted with no torque (M_f = inf).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..directions import normalize_directions

#: Relative tolerance on singular values and eigenvalues below which they count as zero.
RANK_RTOL = 1e-10
#: Largest distance of a unit direction from the reachable subspace that still counts as inside it.
SUBSPACE_TOL = 1e-9
#: Relative difference below which two eigenvalues count as equal (an optimum shared by a plane).
TIE_RTOL = 1e-8
#: Relative singular value of the unit-free selection (see :func:`unconstrained_directions`) at or below which
#: a direction counts as unconstrained (M = inf). Rounding of contact points and normals leaves about
#: max(m, d) eps ~ 1e-14 there; a genuine direction at 1e-9 would have M 1e18 times that of the others, a value
#: no contact placement (IK and surface tolerances of 1e-9 m and more on grasps of a few mm and more) resolves.
NULL_RTOL = 1e-9


def _orth_complement(B: np.ndarray, d: int) -> np.ndarray:
    """Orthonormal basis (d, d - k) of the orthogonal complement of the orthonormal columns of B."""
    if B.shape[1] == 0:
        return np.eye(d)
    u, _, _ = np.linalg.svd(B, full_matrices=True)
    return u[:, B.shape[1] :]


def _null_space(M: np.ndarray, scale: float | None, rtol: float = RANK_RTOL) -> np.ndarray:
    """Orthonormal basis of the null space of M (rows x d), singular values at or below rtol * scale.

    ``scale`` None: M's own largest singular value (its 2-norm), from the same SVD.
    """
    d = M.shape[1]
    if M.shape[0] == 0:
        return np.eye(d)
    _, s, vt = np.linalg.svd(M, full_matrices=M.shape[0] < d)  # vt is (d, d) either way
    if scale is None:
        scale = float(s[0]) if s.size else 0.0
    rank = int(np.count_nonzero(s > rtol * max(scale, 1e-300)))
    return vt[rank:].T.copy()


def unconstrained_directions(A: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Orthonormal basis (d, z) of null(S): the object quantities u that ``A q_dot = S u`` allows with q_dot = 0.

    null(S) is S's alone (A does not enter it). The rank test is made on a unit-free copy of S whose
    verdict does not change with a world rotation, the units or the size of the hand. For a twist
    selection (d = 6, u = [v; w]: a contact row is [t^T, (r x t)^T] with t a unit direction, a rotation row
    [0, n^T]) the v columns are multiplied by L, the RMS moment arm |r x t| of the rows that have a v part
    (scaling the hand by s scales L and every moment arm by s, and rotating the world rotates both blocks,
    so each row's direction is unchanged); otherwise each column is divided by its norm. Each row is then
    divided by its norm. The copy's singular values at or below ``NULL_RTOL`` times the largest count as
    zero. A is accepted for the signature's sake (the caller's constraint) and not read.

    Parameters
    ----------
    A
        Constraint Jacobian, shape (m, n_v).
    S
        Selection, shape (m, d).
    """
    S = np.asarray(S, dtype=float)
    d = S.shape[1]
    if S.shape[0] == 0:
        return np.eye(d)
    nonzero = S != 0.0
    if nonzero.sum(axis=1).max() <= 1 and nonzero.any(axis=0).all():
        # no row touches two columns (the paper model's S = [I; ...; I]): the unit-free copy's columns are
        # orthonormal, all its singular values 1, so null(S) = {0} with no SVD to decide it
        return np.zeros((d, 0))
    if d == 6:
        v_rows = np.sum(S[:, :3] ** 2, axis=1)
        w_rows = np.sum(S[:, 3:] ** 2, axis=1)
        linear = v_rows > 0
        arm = float(np.sqrt(np.sum(w_rows[linear]) / np.sum(v_rows[linear]))) if linear.any() else 0.0
        cols = np.r_[np.full(3, 1.0 / arm if arm > 0 else 1.0), np.ones(3)]
    else:
        cols = np.sqrt(np.sum(S * S, axis=0))
        cols = np.where(cols > 0, cols, 1.0)
    Sc = S / cols  # y = diag(cols) u
    rows = np.sqrt(np.sum(Sc * Sc, axis=1))
    Sh = Sc / np.where(rows > 0, rows, 1.0)[:, None]
    Y = _null_space(Sh, None, NULL_RTOL)  # null(Sh) in y, relative to its 2-norm
    if Y.shape[1] == 0:
        return Y
    return np.linalg.qr(Y / cols[:, None])[0]  # back to u, orthonormal


@dataclass(frozen=True)
class Form:
    """A quadratic cost c(x) = x^T C x on a reachable subspace R of R^d, and +inf outside R.

    Attributes
    ----------
    basis
        Orthonormal basis of R, shape (d, k).
    cost_reduced
        Symmetric positive semi-definite cost in the coordinates of ``basis``, shape (k, k).
    free
        Orthonormal basis (d, z) of the directions of R produced at no cost (z = 0 for velocity forms).
        They are kept explicitly, never guessed from small eigenvalues, so an ill-conditioned but
        full-rank form keeps its exact values.

    Notes
    -----
    A velocity form (cost of producing x, per unit joint speed squared) has M(p) = 1 / c(p): 0 outside
    R. A direction in ``free`` has M = inf: this happens for force forms, the duals of rank-deficient
    velocity forms (the hand resists those directions with no torque).
    """

    basis: np.ndarray
    cost_reduced: np.ndarray
    free: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        if self.free.shape[0] != self.basis.shape[0]:
            object.__setattr__(self, "free", np.zeros((self.basis.shape[0], 0)))

    # -------------------------------------------------------------- construction
    @classmethod
    def from_constraints(cls, A: np.ndarray, S: np.ndarray, svd: tuple[np.ndarray, np.ndarray] | None = None) -> Form:
        """The form Q = S^T (A A^T)^{-1} S of ``A q_dot = S u`` (see the module docstring).

        Two rank decisions: on the singular values of A (relative tolerance ``RANK_RTOL``) for the reachable
        subspace R, and on a unit-free copy of S (:func:`unconstrained_directions`) for the directions of R
        produced with no joint motion (``free``: cost exactly 0, M = inf).

        Parameters
        ----------
        A
            Constraint Jacobian, shape (m, n_v).
        S
            Selection, shape (m, d), full column rank.
        svd
            A's thin SVD factors (U, s) when the caller has them already (the batched assembly does).
        """
        S = np.asarray(S, dtype=float)
        if svd is None:
            u, s, _ = np.linalg.svd(np.asarray(A, dtype=float), full_matrices=False)
        else:
            u, s = svd
        smax = float(s[0]) if s.size else 0.0
        r = int(np.count_nonzero(s > RANK_RTOL * max(smax, 1e-300)))
        Ur = u[:, :r]
        UtS = Ur.T @ S
        off_range = S - Ur @ UtS  # component of S u outside range(A)
        B = _null_space(off_range, float(np.sqrt(np.sum(S * S))))  # Frobenius norm: the scale of S
        W = (UtS @ B) / s[:r, None]
        cost = W.T @ W
        F = unconstrained_directions(A, S)  # S F = 0: inside R (0 is in range(A))
        if F.shape[1] and B.shape[1]:
            Fc = np.linalg.qr(B.T @ F)[0]  # their coordinates in the basis of R
            P = np.eye(B.shape[1]) - Fc @ Fc.T
            cost = P @ cost @ P  # exactly no cost along them (rounding left ~1e-16 of the largest)
            return cls(basis=B, cost_reduced=0.5 * (cost + cost.T), free=B @ Fc)
        return cls(basis=B, cost_reduced=0.5 * (cost + cost.T))

    @classmethod
    def from_matrix(cls, C: np.ndarray) -> Form:
        """A form reachable everywhere with the symmetric PSD cost matrix C (d, d).

        Eigenvalues below ``RANK_RTOL`` times the largest count as zero (free directions).
        """
        C = np.asarray(C, dtype=float)
        C = 0.5 * (C + C.T)
        w, V = np.linalg.eigh(C)
        zero = w <= RANK_RTOL * max(float(np.abs(w).max(initial=0.0)), 1e-300)
        return cls(basis=np.eye(C.shape[0]), cost_reduced=C, free=V[:, zero])

    # -------------------------------------------------------------- properties
    @property
    def dim(self) -> int:
        """Dimension d of the ambient space."""
        return int(self.basis.shape[0])

    @property
    def reachable_dim(self) -> int:
        """Dimension k of the reachable subspace R."""
        return int(self.basis.shape[1])

    @property
    def free_dim(self) -> int:
        """Dimension of the subspace of R produced at no cost."""
        return int(self.free.shape[1])

    @property
    def cost_matrix(self) -> np.ndarray:
        """C = B C_R B^T, shape (d, d): the cost on R (meaningless outside R, where the cost is inf)."""
        return self.basis @ self.cost_reduced @ self.basis.T

    def _costly_basis(self) -> np.ndarray:
        """Orthonormal basis (d, k - z) of R minus its free directions."""
        if self.free_dim == 0:
            return self.basis
        coords = self.basis.T @ self.free  # free directions in basis coordinates (k, z)
        comp = _orth_complement(np.linalg.qr(coords)[0], self.reachable_dim)
        return self.basis @ comp

    @classmethod
    def well_conditioned(cls, C: np.ndarray, eigenvalues: np.ndarray, axes: np.ndarray) -> Form:
        """A form reachable everywhere, with no free direction, from a cost C (d, d) already decomposed.

        For the batched path of :mod:`dexmanip.manipulability.assembly`, which has checked that every
        eigenvalue of C exceeds its ``FAST_RTOL`` times the largest: ``eigenvalues`` (ascending, d) and
        ``axes`` (d, d, eigenvectors as columns) are kept, so :meth:`eig` costs nothing.
        """
        d = C.shape[0]
        form = cls(basis=np.eye(d), cost_reduced=np.array(C, dtype=float), free=np.zeros((d, 0)))
        form.__dict__["_eig"] = (np.array(eigenvalues, dtype=float), np.array(axes, dtype=float))
        return form

    def eig(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (ascending, k) and world-coordinate eigenvectors (d, k) of the cost on R.

        Free directions come first with eigenvalue exactly 0; the others are the eigen-decomposition of
        the cost restricted to the rest of R, without any thresholding. Computed once per form.
        """
        return self._eig

    @cached_property
    def _eig(self) -> tuple[np.ndarray, np.ndarray]:
        if self.reachable_dim == 0:
            return np.zeros(0), np.zeros((self.dim, 0))
        Bc = self._costly_basis()
        C = Bc.T @ self.cost_matrix @ Bc
        w, v = np.linalg.eigh(0.5 * (C + C.T))
        w = np.maximum(w, 0.0)
        return np.concatenate([np.zeros(self.free_dim), w]), np.hstack([self.free, Bc @ v])

    # -------------------------------------------------------------- metrics
    def metric(self, directions: np.ndarray | Sequence[float]) -> np.ndarray:
        """Directional metric M(p) = 1 / (p^T C p), vectorised over directions of shape (..., d).

        Directions are normalised first; 0 outside the reachable subspace, inf along free directions.
        """
        p = normalize_directions(directions, self.dim)
        B = self.basis
        coords = p @ B  # (..., k)
        outside = np.linalg.norm(p - coords @ B.T, axis=-1) > SUBSPACE_TOL
        cost = np.einsum("...i,ij,...j->...", coords, self.cost_reduced, coords)
        free = np.zeros(cost.shape, dtype=bool)
        if self.free_dim:
            F = self.free
            free = np.linalg.norm(p - (p @ F) @ F.T, axis=-1) <= SUBSPACE_TOL
        m = np.divide(1.0, cost, out=np.full(np.shape(cost), np.inf), where=(cost > 0) & ~free)
        return np.where(outside, 0.0, m)

    # -------------------------------------------------------------- operations
    def slice(self, E: np.ndarray) -> Form:
        """Restrict to the subspace x = E z (E of shape (d, m), orthonormal columns): a form in z.

        Pure translation of the object (w = 0) is the slice of a twist form by the linear rows.
        """
        E = np.asarray(E, dtype=float)
        B = self.basis
        N = _null_space(E - B @ (B.T @ E), 1.0)  # z with E z in R
        W = B.T @ E @ N
        cost = W.T @ self.cost_reduced @ W
        free = np.zeros((E.shape[1], 0))
        if self.free_dim and N.shape[1]:
            F = self.free
            EN = E @ N
            Nf = _null_space(EN - F @ (F.T @ EN), 1.0)  # coordinates of N whose image is free
            free = N @ Nf
        return Form(basis=N, cost_reduced=0.5 * (cost + cost.T), free=free)

    def dual(self) -> Form:
        """The polar form: c*(f) = sup_x (f . x)^2 / c(x).

        For an invertible cost this is C^{-1} everywhere. Directions outside R get cost 0 in the dual
        (M = inf); free directions of R become unreachable in the dual (M = 0). Exact: no eigenvalue is
        thresholded.
        """
        d = self.dim
        Bc = self._costly_basis()
        C = Bc.T @ self.cost_matrix @ Bc
        if Bc.shape[1]:
            try:
                C_inv = Bc @ np.linalg.inv(0.5 * (C + C.T)) @ Bc.T
            except np.linalg.LinAlgError:  # singular to rounding (cond ~ 1e16): the pseudo-inverse of its range
                C_inv = Bc @ np.linalg.pinv(0.5 * (C + C.T), hermitian=True) @ Bc.T
        else:
            C_inv = np.zeros((d, d))
        basis = _orth_complement(self.free, d) if self.free_dim else np.eye(d)
        cost = basis.T @ C_inv @ basis
        free = _orth_complement(self.basis, d)  # outside R: no cost in the dual
        return Form(basis=basis, cost_reduced=0.5 * (cost + cost.T), free=free)

    def project(self, E: np.ndarray) -> Form:
        """Project onto the coordinates z = E^T x (E of shape (d, m), orthonormal columns).

        The cost of z is min over the other coordinates: for an invertible cost, the Schur complement.
        Translation with free rotation is the projection of a twist form onto the linear rows.
        """
        return self.dual().slice(E).dual()

    # -------------------------------------------------------------- summaries
    def ellipsoid(self) -> Ellipsoid:
        """Principal axes and semi-axis lengths of {x : c(x) <= 1} (0 outside R, inf at zero cost)."""
        w, V = self.eig()
        lengths = np.where(w > 0, 1.0 / np.sqrt(np.where(w > 0, w, 1.0)), np.inf)
        if self.reachable_dim < self.dim:
            comp = _orth_complement(self.basis, self.dim)
            V = np.hstack([V, comp])
            lengths = np.concatenate([lengths, np.zeros(comp.shape[1])])
        axes = V
        order = np.argsort(-lengths, kind="stable")
        return Ellipsoid(axes=axes[:, order], semi_axes=lengths[order])


@dataclass(frozen=True)
class Ellipsoid:
    """Principal axes (columns, unit, world axes) and semi-axis lengths, longest first.

    For a velocity form a semi-axis length is the largest speed per unit joint speed along that axis,
    so M = length^2 along it. Global measures, reported beside the directional ones:

    - ``volume`` = product of semi-axes = sqrt(det Sigma) (Yoshikawa-like),
    - ``isotropy`` = M_min / M_max = (shortest / longest)^2,
    - ``min_semi_axis`` = the minimum singular value of the map from joint speeds.
    """

    axes: np.ndarray
    semi_axes: np.ndarray

    @property
    def volume(self) -> float:
        """Product of semi-axis lengths (0 if any is 0, inf if any is inf and none is 0)."""
        if np.any(self.semi_axes == 0):
            return 0.0
        return float(np.prod(self.semi_axes))

    @property
    def isotropy(self) -> float:
        """(shortest / longest semi-axis)^2 in [0, 1]."""
        longest, shortest = float(self.semi_axes[0]), float(self.semi_axes[-1])
        if longest == 0 or np.isinf(longest):
            return 0.0
        return (shortest / longest) ** 2

    @property
    def min_semi_axis(self) -> float:
        """Shortest semi-axis length (minimum singular value)."""
        return float(self.semi_axes[-1])


@dataclass(frozen=True)
class Extrema:
    """Problem 1 solved exactly: best and worst axes of a directional metric.

    ``max_axis`` and ``min_axis`` are unit vectors; since M(p) = M(-p) each stands for an axis.
    ``max_span`` and ``min_span`` (d, m) span every direction sharing the optimum (m = its multiplicity:
    m = 2 in 3-D means every axis of a plane is optimal; ``max_axis`` is then one of them).
    """

    max: float
    max_axis: np.ndarray
    min: float
    min_axis: np.ndarray
    reachable_dim: int
    dim: int
    max_span: np.ndarray
    min_span: np.ndarray

    @property
    def max_multiplicity(self) -> int:
        """Dimension of the set of optimal directions."""
        return int(self.max_span.shape[1])

    @property
    def min_multiplicity(self) -> int:
        """Dimension of the set of worst directions."""
        return int(self.min_span.shape[1])


def extrema(form: Form) -> Extrema:
    """Best and worst direction of M(p) = 1 / (p^T C p) by eigen-decomposition.

    max M = 1 / lambda_min(C_R) along its eigenvector (inf at a zero eigenvalue); min M = 1 / lambda_max
    when R is the whole space, else 0 along a direction orthogonal to R.
    """
    d, k = form.dim, form.reachable_dim
    w, V = form.eig()
    if k == 0:
        e = np.eye(d)
        return Extrema(0.0, e[:, 0], 0.0, e[:, 0], 0, d, e, e)
    lam_min = float(w[0])
    max_span = V[:, np.abs(w - lam_min) <= TIE_RTOL * abs(lam_min)]
    max_m = np.inf if lam_min == 0.0 else 1.0 / lam_min
    if k < d:
        min_span = _orth_complement(form.basis, d)
        min_m = 0.0
    else:
        lam_max = float(w[-1])
        min_span = V[:, np.abs(w - lam_max) <= TIE_RTOL * abs(lam_max)]
        min_m = np.inf if lam_max == 0.0 else 1.0 / lam_max
    return Extrema(
        max_m,
        _canonical_sign(_tidy(max_span)),
        min_m,
        _canonical_sign(_tidy(min_span)),
        k,
        d,
        max_span,
        min_span,
    )


def _tidy(span: np.ndarray) -> np.ndarray:
    """A representative unit axis of a span: its member closest to a coordinate axis (z, y, x first).

    The projections of the coordinate axes e_i onto the span are the columns of P = span span^T; the last
    one longer than 1e-6 (z before y before x) is taken.
    """
    if span.shape[1] == 1:
        return span[:, 0]
    P = span @ span.T
    lengths = np.sqrt(np.sum(P * P, axis=0))
    big = np.flatnonzero(lengths > 1e-6)
    if big.size == 0:
        return span[:, 0]
    return P[:, big[-1]] / lengths[big[-1]]


def canonical_signs(V: np.ndarray) -> np.ndarray:
    """Flip axes (..., d) so that the last entry of magnitude > 1e-12 (z, else y, else x) is positive.

    Entries below 1e-12 in magnitude become exactly 0 and axes are renormalised; NaN rows stay NaN. Since
    M(p) = M(-p), this picks one of the two unit vectors of an axis, the same way everywhere.
    """
    V = np.asarray(V, dtype=float)
    V = np.where(np.abs(V) < 1e-12, 0.0, V)
    norm = np.sqrt(np.sum(V * V, axis=-1, keepdims=True))
    V = np.divide(V, norm, out=np.full_like(V, np.nan), where=norm > 0)
    big = np.abs(V) > 1e-12
    last = V.shape[-1] - 1 - np.argmax(big[..., ::-1], axis=-1)
    sign = np.sign(np.take_along_axis(V, last[..., None], axis=-1))
    return V * np.where(sign == 0, 1.0, sign) + 0.0  # + 0.0: no negative zeros


def _canonical_sign(v: np.ndarray) -> np.ndarray:
    """One axis (d,), the rule of :func:`canonical_signs` (written for one short vector: no array calls)."""
    vals = [0.0 if abs(x) < 1e-12 else float(x) for x in np.asarray(v, dtype=float).tolist()]
    norm = sum(x * x for x in vals) ** 0.5
    if norm == 0.0:
        return np.array(vals)
    vals = [x / norm for x in vals]
    sign = next((1.0 if x > 0 else -1.0 for x in reversed(vals) if abs(x) > 1e-12), 1.0)
    return np.array([x * sign + 0.0 for x in vals])
