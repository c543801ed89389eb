"""A solved sweep: every candidate with its status and metrics, ranked, and its counts and timing."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...formatting import axis_text
from ...grasp import Grasp
from ...present import render_records
from ...vocabulary import Metric, OutputFormat, Status
from .groups import GroupTable
from .problem import SweepProblem

#: What ``status_code`` indexes: candidate statuses by code (0 ok, 1 unreachable, 2 colliding).
STATUS_CODES = (Status.OK, Status.UNREACHABLE, Status.COLLIDING)


@dataclass(frozen=True)
class SweepSummary:
    """Counts and timing of a sweep."""

    evaluated: int
    ok: int
    unreachable: int
    colliding: int
    best_score: float | None
    best_index: int | None
    ik_solves: int
    seconds_ik: float
    seconds_metrics: float
    exact_path: int
    metric: Metric = Metric.VELOCITY

    def best_text(self) -> str:
        """The best score and its candidate, or ``none``."""
        if self.best_score is None:
            return "none"
        return f"{self.best_score:.4e} {self.metric.units} (candidate {self.best_index})"

    @property
    def seconds(self) -> float:
        """Total solve time [s]."""
        return self.seconds_ik + self.seconds_metrics

    @property
    def candidates_per_second(self) -> float:
        """Evaluated candidates per second of solve time."""
        return self.evaluated / self.seconds if self.seconds > 0 else math.inf

    def describe(self) -> str:
        """A few lines for the terminal."""
        return "\n".join(
            [
                f"evaluated {self.evaluated} candidates: {self.ok} ok, {self.unreachable} unreachable, "
                f"{self.colliding} colliding",
                f"best score: {self.best_text()}",
                f"{self.ik_solves} IK solves (one per group and point tuple) in {self.seconds_ik:.2f} s; metrics in "
                f"{self.seconds_metrics:.3f} s ({self.exact_path} on the exact path); "
                f"{self.candidates_per_second:.0f} candidates/s",
            ]
        )


@dataclass(frozen=True)
class SweepResult:
    """Every candidate of a sweep with its status and metrics (arrays over candidates, shape (N, ...)).

    Attributes
    ----------
    problem
        The sweep.
    point_indices
        Candidate point index of each contact, (N, k).
    status_code
        Index into (ok, unreachable, colliding) per candidate, (N,) int8; :attr:`status` spells it.
    ik_residual
        Largest IK distance [m] over the contacts, (N,).
    penetration
        Deepest link centre line inside the object [m] (0: none), (N,).
    task_values
        M along each task direction, (N, m) (NaN unless ok; m = 0 without task directions).
    score
        min_j M(p_j), or the metric's minimum without task directions; NaN unless ok.
    maximum, max_axis, minimum, min_axis, isotropy, reachable_dim
        The metric's extrema (axes (N, 3), world frame), M_min / M_max and reachable dimension.
    rank
        1 for the best candidate, 0 for candidates not ranked.
    """

    problem: SweepProblem
    point_indices: np.ndarray
    status_code: np.ndarray
    ik_residual: np.ndarray
    penetration: np.ndarray
    task_values: np.ndarray
    score: np.ndarray
    maximum: np.ndarray
    max_axis: np.ndarray
    minimum: np.ndarray
    min_axis: np.ndarray
    isotropy: np.ndarray
    reachable_dim: np.ndarray
    rank: np.ndarray
    summary: SweepSummary
    groups: tuple[GroupTable, ...] = field(repr=False)
    group_index: np.ndarray = field(repr=False)  # (N, G) tuple index of each group
    overlaps: dict[int, str] = field(default_factory=dict, repr=False)  # candidate -> fingers overlapping

    def __len__(self) -> int:
        return int(self.status_code.shape[0])

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"SweepResult({self.problem.name!r}, {s.evaluated} candidates: {s.ok} ok, {s.unreachable} unreachable, "
            f"{s.colliding} colliding; best {s.best_text()})"
        )

    @property
    def status(self) -> np.ndarray:
        """Status of each candidate (``ok``, ``unreachable``, ``colliding``), (N,) strings."""
        return np.array([str(s) for s in STATUS_CODES])[self.status_code]

    def top(self, k: int | None = None) -> np.ndarray:
        """Candidate indices of the k best (default: the sweep's top_k), best first."""
        k = self.problem.top_k if k is None else k
        ranked = np.flatnonzero(self.rank > 0)
        return ranked[np.argsort(self.rank[ranked])][:k]

    def joint_configurations(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Joint configurations [rad] of candidates ``idx`` (default: all), shape (n, n_q)."""
        idx = np.arange(len(self)) if idx is None else np.asarray(idx)
        q = np.tile(np.asarray(self.problem.q_start, dtype=float), (len(idx), 1))
        for g, table in enumerate(self.groups):
            q[:, table.idx_q] = table.q[self.group_index[idx, g]]
        return q

    def q(self, i: int) -> np.ndarray:
        """Joint configuration [rad] of candidate i, shape (n_q,)."""
        return self.joint_configurations(np.array([i]))[0]

    def points_object(self, i: int) -> np.ndarray:
        """Contact points [m] of candidate i in the object frame, shape (k, 3)."""
        return np.stack([c[int(j)] for c, j in zip(self.problem.candidates, self.point_indices[i], strict=True)])

    def reason(self, i: int) -> str:
        """Why candidate i is unreachable or colliding (empty when ok)."""
        msgs = [t.reason[int(self.group_index[i, g])] for g, t in enumerate(self.groups)]
        msgs.append(self.overlaps.get(int(i), ""))
        return "; ".join(m for m in msgs if m)

    def why_none_ok(self) -> str:
        """Why no candidate is ok ("" when some is): the counts, and the first unreachable or colliding one."""
        s = self.summary
        if s.ok or not len(self):
            return ""
        code = 1 if s.unreachable else 2
        first = int(np.flatnonzero(self.status_code == code)[0])
        return (
            f"no candidate is ok: {s.unreachable} of {s.evaluated} unreachable, {s.colliding} colliding; "
            f"e.g. candidate {first}: {self.reason(first)}"
        )

    def grasp(self, i: int, name: str | None = None) -> Grasp:
        """Candidate i as a :class:`Grasp` with its explicit joints (what the top-k files hold)."""
        from dataclasses import replace as dc_replace

        base = self.problem.base
        pts = self.points_object(i)
        contacts = [dc_replace(c, p_object=np.array(pt)) for c, pt in zip(base.contacts, pts, strict=True)]
        return dc_replace(
            base, contacts=contacts, q=self.q(i), ik_start=None, name=name or f"{self.problem.name}_candidate{i}"
        )

    def record_columns(self) -> list[str]:
        """The columns of :meth:`records`."""
        p = self.problem
        cols = ["rank", "candidate", f"score [{p.metric.units}]", f"max {p.metric.symbol}", "max axis (world)"]
        return cols + ["isotropy"] + [f"{c.name} (az, el) [deg]" for c in p.contacts]

    def records(self, k: int | None = None) -> list[dict[str, str]]:
        """The top-k candidates as rows of text cells (rank, candidate, score, max M and axis, isotropy, points)."""
        p = self.problem
        cols = self.record_columns()
        rows = []
        for i in self.top(k):
            cells = [str(int(self.rank[i])), str(int(i)), f"{self.score[i]:.4e}", f"{self.maximum[i]:.4e}"]
            cells += [axis_text(self.max_axis[i]), f"{self.isotropy[i]:.4f}"]
            for c in range(len(p.contacts)):
                az, el = p.angles_deg[c][int(self.point_indices[i, c])]
                cells.append("fixed" if np.isnan(az) else f"{az:.1f}, {el:.1f}")
            rows.append(dict(zip(cols, cells, strict=True)))
        return rows

    def table(self, k: int | None = None, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
        """The top-k candidates as aligned text (or ``markdown``, ``csv``, ``json``); a header when there is none."""
        return render_records(self.records(k), fmt, columns=self.record_columns())
