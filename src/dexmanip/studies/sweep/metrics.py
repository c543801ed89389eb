"""The metric stage of a sweep: each group's cost blocks, summed per candidate and finished in chunks.

The constraint Jacobian A of the metric is block-diagonal over contact groups, so a candidate's unreduced
cost Q = S^T (A A^T)^{-1} S is the sum of its groups' blocks Q_g; :func:`metric_chunk` sums them for a
chunk of candidates and :func:`~dexmanip.manipulability.assembly.finish` reduces and decomposes them (the
exact path on the stacked blocks where a block is rank deficient). Plain arrays only: a chunk crosses
process boundaries.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...manipulability.assembly import constraint_cost, finish, metric_constraints
from ...vocabulary import ContactModel, Coupling, Metric

#: Candidates per metric chunk (the batched assembly's batch).
CHUNK = 65536


@dataclass(frozen=True)
class CostBlock:
    """One contact group's metric blocks at T point tuples (or solutions): what a combination sums.

    Attributes
    ----------
    contacts
        The group's contacts (indices into the problem's contacts, in the rows' order).
    idx_cols
        The columns of the full constraint matrix its rows occupy (joints, or z on a coupled hand).
    A, S
        Constraint blocks (T, m_g, len(idx_cols)) and (T, m_g, d) (:func:`metric_constraints`).
    Q, fast
        Their unreduced costs (T, d, d) (:func:`constraint_cost`) and where those are batched (T,).
    """

    contacts: Sequence[int]
    idx_cols: np.ndarray
    A: np.ndarray
    S: np.ndarray
    Q: np.ndarray
    fast: np.ndarray

    @classmethod
    def build(
        cls,
        metric: Metric,
        model: ContactModel,
        contacts: Sequence[int],
        idx_cols: np.ndarray,
        J_contacts: np.ndarray,
        r_ref_contacts: np.ndarray,
        normals_world: np.ndarray,
    ) -> CostBlock:
        """The group's blocks from its contacts' Jacobians (T, k_g, 6, n), r and normals (T, k_g, 3).

        ``metric_constraints`` on the group's contacts, cut to its columns ``idx_cols``, then their costs
        from one batched SVD (``constraint_cost``).
        """
        A, S = metric_constraints(metric, model, J_contacts, r_ref_contacts, normals_world)
        A = np.ascontiguousarray(A[:, :, idx_cols])
        S = np.ascontiguousarray(np.broadcast_to(S, (A.shape[0], *S.shape[-2:])) if S.ndim == 2 else S)
        Q, fast = constraint_cost(A, S)
        return cls(contacts, idx_cols, A, S, Q, fast)


@dataclass(frozen=True)
class MetricInputs:
    """What the metric stage needs, as plain arrays (no hand): the groups' cost blocks.

    A candidate's unreduced cost is the sum of its groups' blocks Q_g (see the module docstring); the exact
    path stacks the groups' constraint blocks A_g, S_g. ``shape`` is the number of entries per group; a
    candidate's index is its position in the C-order grid of one entry per group.
    """

    metric: Metric
    model: ContactModel
    coupling: Coupling
    task_directions: np.ndarray | None
    n_contacts: int
    n_columns: int
    shape: tuple[int, ...]
    blocks: tuple[CostBlock, ...]


@dataclass(frozen=True)
class ChunkMetrics:
    """The metric at candidates ``index`` (their extrema, task values and how many took the exact path)."""

    index: np.ndarray
    maximum: np.ndarray
    max_axis: np.ndarray
    minimum: np.ndarray
    min_axis: np.ndarray
    isotropy: np.ndarray
    reachable_dim: np.ndarray
    task_values: np.ndarray
    n_exact: int


def metric_chunk(inputs: MetricInputs, index: np.ndarray) -> ChunkMetrics:
    """The metric at candidates ``index`` (all reachable and clear): sums of group blocks, then ``finish``.

    Each candidate's numbers depend on that candidate alone, so any split into chunks gives the same table.
    """
    idx = np.asarray(index, dtype=np.int64)
    gi = np.stack(np.unravel_index(idx, inputs.shape), axis=1) if len(idx) else np.zeros((0, len(inputs.shape)), int)
    tables = inputs.blocks
    Q = sum(t.Q[gi[:, g]] for g, t in enumerate(tables))
    fast = np.logical_and.reduce([t.fast[gi[:, g]] for g, t in enumerate(tables)])

    def stacked(i: int) -> tuple[np.ndarray, np.ndarray]:
        return _stacked_constraints(tables, gi[i], inputs.n_contacts, inputs.n_columns)

    batch = finish(inputs.metric, inputs.model, inputs.coupling, np.asarray(Q), fast, stacked)
    dirs = inputs.task_directions
    return ChunkMetrics(
        index=idx,
        maximum=batch.maximum,
        max_axis=batch.max_axis,
        minimum=batch.minimum,
        min_axis=batch.min_axis,
        isotropy=batch.isotropy,
        reachable_dim=batch.reachable_dim,
        task_values=np.zeros((len(idx), 0)) if dirs is None else batch.values(dirs).reshape(len(idx), -1),
        n_exact=batch.n_exact,
    )


def _stacked_constraints(
    tables: Sequence[CostBlock], gi: np.ndarray, n_contacts: int, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    """The full (A, S) of one candidate, in contact order, from its groups' cached blocks (exact path).

    ``nv`` is the number of Jacobian columns (joints, or independent coordinates of a coupled hand).
    """
    rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for g, table in enumerate(tables):
        t = int(gi[g])
        m_c = table.A.shape[1] // len(table.contacts)
        for j, c in enumerate(table.contacts):
            A_c = np.zeros((m_c, nv))
            A_c[:, table.idx_cols] = table.A[t, j * m_c : (j + 1) * m_c]
            rows[c] = (A_c, table.S[t, j * m_c : (j + 1) * m_c])
    A = np.vstack([rows[c][0] for c in range(n_contacts)])
    S = np.vstack([rows[c][1] for c in range(n_contacts)])
    return A, S
