"""Sweeps: generate candidate contact sets on the object's surface, solve, filter, rank.

A *sweep file* extends a base grasp file: for some of its contacts it bounds a region of the object's
surface, and every combination of one candidate point per contact is a candidate grasp. Each candidate
is solved by inverse kinematics, discarded when a contact is unreachable or a finger's link centre line
enters the object (:mod:`dexmanip.collision`), and ranked by a directional metric along the task
direction(s).

.. code-block:: yaml

    name: s1_heights
    base: ../grasps/paper_s1.yaml      # grasp file (relative to this file) or an inline mapping
    metric: velocity                   # velocity | angular | force
    task_direction: [0, 0, 1]          # one direction, or a list of them (world frame)
    seed: 0                            # seeds the random samples and the IK restarts
    top_k: 5
    ik_restarts: 4                     # seeded random IK restarts after the first start fails
    penetration_tolerance: 2.0e-4      # [m]
    regions:                           # by contact name; contacts not listed keep their base point
      c1: {azimuth_deg: [150, 210], elevation_deg: [-30, 40], grid: [7, 8]}
      c2: {azimuth_deg: [270, 330], elevation_deg: [-30, 40], samples: 20}

A region is a patch of directions seen from the object's CoM, in the *object frame*:
d(az, el) = (cos el cos az, cos el sin az, sin el), and the candidate point is where the ray from the CoM
along d leaves the surface (sphere: R d; box and cylinder: the first face hit). ``grid: [n_az, n_el]``
takes evenly spaced angles, both ends included (n = 1 takes the middle of the range; a full azimuth
circle leaves out its duplicate end); ``samples: n`` draws n seeded random directions, uniform in solid
angle on the patch.

Score. With task directions p_1..p_m the score is min_j M(p_j), the bottleneck along a task that needs
all of them (M(p_task) for one direction). Without a task direction it is the metric's minimum over
all directions (the worst-direction guarantee). Candidates are ranked by score, largest first (ties
keep candidate order). The metric is that of :func:`dexmanip.analysis.analyze` with ``coupling="pure"``,
equal to it to rounding (tests/test_sweep.py checks this on every top-k grasp). For redundant fingers
(the Allegro hand) it is the metric of the minimum-norm joint motion; see :mod:`dexmanip.compare`.

Statuses (one per candidate, in the CSV): ``ok``; ``unreachable`` (a contact's IK residual exceeds the base
grasp's ``ik_tolerance`` after ``ik_restarts`` seeded restarts); ``colliding`` (a finger's link centre
line is deeper than ``penetration_tolerance`` inside the object, :mod:`dexmanip.collision`). Only ``ok``
candidates are ranked. The IK of a candidate starts from the base's ``ik_start`` (else the base grasp's
posture); for redundant fingers another start may find another posture for the same contacts.

How the work is shared. Fingers that share no joints are independent: the IK of (contact, candidate
point) does not depend on the other contacts. Contacts are grouped by shared joints (one group per
finger when the hand has no wrist); each group's IK is solved once per tuple of its candidate points and
cached with its forward kinematics, contact Jacobians and collision check, and candidates are the
combinations of group solutions. The constraint Jacobian A of the metric is block-diagonal over groups,
so Q = S^T (A A^T)^{-1} S is the sum of per-group terms Q_g = S_g^T (A_g A_g^T)^{-1} S_g, each computed
once; a candidate's 3 x 3 metric matrix is a sum of cached blocks, and its eigen-decomposition is batched
over candidates with numpy. Candidates whose blocks are rank-deficient or whose metric matrix is
ill-conditioned (the exact reachable-subspace rules of :class:`dexmanip.manipulability.Form` matter
there) take the exact path: A and S are stacked from the cached blocks and passed to ``Form``.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
import yaml
from pydantic import Field, ValidationError, model_validator

from .collision import PENETRATION_TOLERANCE, finger_clearances
from .compare import pydantic_error
from .contacts import Contact, constraint_rows
from .directions import normalize_directions
from .errors import (
    ConfigurationError,
    DexmanipError,
    FrameNotFound,
    GraspSpecError,
    InvalidDirection,
    ModelLoadError,
)
from .formatting import csv_number
from .grasp import Grasp, contact_twist_map, object_jacobian, skew
from .hand import LOCAL_WORLD_ALIGNED, Hand, load_hand
from .ik import solve_position_ik
from .manipulability import RANK_RTOL, Form, extrema
from .objects import GraspedObject
from .resources import BUILTIN_HANDS
from .spec import GraspSpec, StrictModel, _resolve_hand_source, grasp_from_spec, parse_grasp_spec, read_yaml
from .vocabulary import Metric

STATUSES = ("ok", "unreachable", "colliding")
#: A candidate takes the batched path when every singular value of A and every eigenvalue of its metric
#: matrix exceeds FAST_MARGIN * RANK_RTOL times the largest; others take the exact ``Form`` path.
FAST_MARGIN = 1e3
_CHUNK = 65536
_E_V = np.vstack([np.eye(3), np.zeros((3, 3))])
_E_W = np.vstack([np.zeros((3, 3)), np.eye(3)])


# ---------------------------------------------------------------------- the sweep file
class RegionSpec(StrictModel):
    """A patch of directions from the object's CoM (object frame, degrees) and how to sample it."""

    azimuth_deg: list[float] = Field(min_length=2, max_length=2)
    elevation_deg: list[float] = Field(min_length=2, max_length=2)
    grid: list[int] | None = Field(default=None, min_length=2, max_length=2)
    samples: int | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _check(self) -> RegionSpec:
        if (self.grid is None) == (self.samples is None):
            raise ValueError("give exactly one of grid: [n_azimuth, n_elevation] or samples: n")
        if self.grid is not None and min(self.grid) < 1:
            raise ValueError(f"grid counts must be >= 1, got {self.grid}")
        lo, hi = self.elevation_deg
        if not (-90.0 <= lo <= hi <= 90.0):
            raise ValueError(f"elevation_deg must be [low, high] within [-90, 90], got {self.elevation_deg}")
        a, b = self.azimuth_deg
        if not (a <= b <= a + 360.0):
            raise ValueError(f"azimuth_deg must be [low, high] with low <= high <= low + 360, got {self.azimuth_deg}")
        return self


class SweepSpec(StrictModel):
    """A whole sweep file."""

    name: str | None = None
    description: str | None = None
    base: str | dict[str, Any]
    metric: Literal["velocity", "angular", "force"] = "velocity"
    task_direction: Any = None
    regions: dict[str, RegionSpec] = Field(min_length=1)
    seed: int = 0
    top_k: int = Field(default=5, ge=0)
    ik_restarts: int = Field(default=4, ge=0)
    penetration_tolerance: float = Field(default=PENETRATION_TOLERANCE, ge=0)
    max_candidates: int = Field(default=2_000_000, ge=1)


def _directions_array(value: Any) -> np.ndarray:
    """Task directions (m, 3), unit, from one 3-vector or a list of them."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise InvalidDirection(f"expected [x, y, z] or a list of them, got {value!r}")
    return normalize_directions(arr)


def surface_points(obj: GraspedObject, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Object-frame points [m] where rays from the CoM along d(az, el) leave the surface, shape (..., 3).

    d = (cos el cos az, cos el sin az, sin el), angles [rad] in the object frame. Sphere: R d; box: the
    first face hit, t = min_i (size_i / 2) / |d_i|; cylinder (axis z): t = min(R / |d_xy|, (L / 2) / |d_z|).
    """
    az, el = np.broadcast_arrays(np.asarray(azimuth, float), np.asarray(elevation, float))
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    with np.errstate(divide="ignore"):
        if obj.shape == "sphere":
            t = np.full(az.shape, obj.radius)
        elif obj.shape == "box":
            assert obj.size is not None
            t = np.min((obj.size / 2.0) / np.abs(d), axis=-1)
        else:
            t = np.minimum(obj.radius / np.linalg.norm(d[..., :2], axis=-1), (obj.length / 2.0) / np.abs(d[..., 2]))
    return d * t[..., None]


def sample_region(region: RegionSpec, rng: np.random.Generator) -> np.ndarray:
    """(azimuth, elevation) pairs [deg] of a region's candidates, shape (n, 2) (grid or seeded random)."""
    a0, a1 = region.azimuth_deg
    e0, e1 = region.elevation_deg
    if region.grid is not None:
        na, ne = region.grid
        full = a1 - a0 >= 360.0 - 1e-9
        az = np.array([(a0 + a1) / 2]) if na == 1 else np.linspace(a0, a1, na, endpoint=not full)
        el = np.array([(e0 + e1) / 2]) if ne == 1 else np.linspace(e0, e1, ne)
        A, E = np.meshgrid(az, el, indexing="ij")
        return np.stack([A.ravel(), E.ravel()], axis=1)
    assert region.samples is not None
    az = rng.uniform(a0, a1, region.samples)
    s = rng.uniform(np.sin(np.radians(e0)), np.sin(np.radians(e1)), region.samples)
    return np.stack([az, np.degrees(np.arcsin(s))], axis=1)


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class SweepProblem:
    """A sweep, built and validated: the base grasp, candidate points per contact, what to rank by.

    Build one with :meth:`from_file` or :meth:`from_spec`; solve it with :func:`solve_sweep`.

    Attributes
    ----------
    name
        Sweep name (prefix of the top-k grasp names).
    base
        The validated base grasp spec.
    base_grasp
        The base grasp (hand, object, contacts, posture).
    hand
        The hand as loaded (no contact frames; the sweep's kinematics run on it).
    candidates
        Per contact of the base, candidate points in the object frame [m], shape (n_i, 3).
    angles_deg
        Per contact, (azimuth, elevation) [deg] of each candidate (NaN for a fixed contact), (n_i, 2).
    metric
        ``velocity``, ``angular`` or ``force``.
    task_directions
        Unit task directions (m, 3), world frame, or None.
    q_start
        Where each IK starts: the base's ``ik_start``, else the base grasp's posture, shape (n_q,).
    hand_source
        The base hand as a built-in name or a resolved path (for writing grasp files).
    """

    name: str
    base: GraspSpec
    base_grasp: Grasp
    hand: Hand
    candidates: tuple[np.ndarray, ...]
    angles_deg: tuple[np.ndarray, ...]
    metric: str = "velocity"
    task_directions: np.ndarray | None = None
    q_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hand_source: str = ""
    seed: int = 0
    top_k: int = 5
    ik_restarts: int = 4
    penetration_tolerance: float = PENETRATION_TOLERANCE
    source: str = ""

    @property
    def obj(self) -> GraspedObject:
        """The grasped object."""
        return self.base_grasp.obj

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The base grasp's contacts (their links; points come from ``candidates``)."""
        return tuple(self.base_grasp.contacts)

    @property
    def n_candidates(self) -> int:
        """Number of contact-set candidates: the product of the per-contact counts."""
        return int(np.prod([len(c) for c in self.candidates]))

    @classmethod
    def from_file(cls, path: str | Path, **overrides: Any) -> SweepProblem:
        """Read and validate a sweep file; ``overrides`` replace top-level fields (e.g. ``seed=3``).

        Raises
        ------
        GraspSpecError
            Naming the file, the field and what was expected.
        """
        data = read_yaml(path)
        if not isinstance(data, dict):
            raise GraspSpecError(str(path), "(top level)", "expected a mapping of fields")
        data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
        return cls.from_spec(data, str(path), base_dir=Path(path).resolve().parent)

    @classmethod
    def from_spec(cls, data: Mapping[str, Any], path: str = "", *, base_dir: Path | None = None) -> SweepProblem:
        """Validate sweep-file data (relative paths start at ``base_dir``, default: the working folder)."""
        here = Path.cwd() if base_dir is None else base_dir
        try:
            spec = SweepSpec.model_validate(dict(data))
        except ValidationError as exc:
            raise pydantic_error(path, exc, "", SweepSpec) from None
        dirs = None
        if spec.task_direction is not None:
            try:
                dirs = _directions_array(spec.task_direction)
            except InvalidDirection as exc:
                raise GraspSpecError(path, "task_direction", str(exc)) from None
        if isinstance(spec.base, str):
            base_file = here / spec.base
            if not base_file.is_file():
                raise GraspSpecError(path, "base", f"grasp file {spec.base!r} not found (relative to the sweep file)")
            base_data, base_label, base_dir_ = read_yaml(base_file), str(base_file), base_file.resolve().parent
        else:
            base_data, base_label, base_dir_ = spec.base, path, here
        try:
            base = parse_grasp_spec(base_data, base_label)
        except GraspSpecError as exc:
            if isinstance(spec.base, str):
                raise
            raise GraspSpecError(path, f"base.{exc.field}", exc.reason) from None
        hand_source = _resolve_hand_source(base.hand, base_dir_)
        try:
            hand = load_hand(hand_source, fingers=base.fingers, xacro_args=base.hand_args, load_visuals=False)
        except (ModelLoadError, FrameNotFound) as exc:
            raise GraspSpecError(base_label, "hand", str(exc)) from exc
        base_grasp = grasp_from_spec(base, base_label, base_dir=base_dir_, hand=hand)
        names = [c.name for c in base_grasp.contacts]
        unknown = sorted(set(spec.regions) - set(names))
        if unknown:
            raise GraspSpecError(
                path,
                f"regions.{unknown[0]}",
                f"the base grasp has no contact {unknown[0]!r}; contacts: {', '.join(names)}",
            )
        # count before generating anything: Python ints, so a huge product cannot overflow
        counts = {
            name: math.prod(reg.grid) if reg.grid is not None else int(reg.samples or 0)
            for name, reg in spec.regions.items()
        }
        total = math.prod(counts.values()) if counts else 1
        if total > spec.max_candidates:
            raise GraspSpecError(
                path, "regions", f"{total} candidates exceed max_candidates = {spec.max_candidates}; shrink the regions"
            )
        rng = np.random.default_rng(spec.seed)
        candidates, angles = [], []
        for c in base_grasp.contacts:
            region = spec.regions.get(c.name)
            if region is None:
                candidates.append(np.asarray(c.p_object, float).reshape(1, 3))
                angles.append(np.full((1, 2), np.nan))
                continue
            ang = sample_region(region, rng)
            candidates.append(surface_points(base_grasp.obj, np.radians(ang[:, 0]), np.radians(ang[:, 1])))
            angles.append(ang)
        n = math.prod(len(c) for c in candidates)
        if n > spec.max_candidates:
            raise GraspSpecError(
                path, "regions", f"{n} candidates exceed max_candidates = {spec.max_candidates}; shrink the regions"
            )
        q_start = base_grasp.configuration if base_grasp.ik_start is None else np.array(base_grasp.ik_start)
        return cls(
            name=spec.name or (Path(path).stem if path else "sweep"),
            base=base,
            base_grasp=base_grasp,
            candidates=tuple(candidates),
            angles_deg=tuple(angles),
            metric=spec.metric,
            task_directions=dirs,
            q_start=q_start,
            hand=hand,
            hand_source=hand_source,
            seed=spec.seed,
            top_k=spec.top_k,
            ik_restarts=spec.ik_restarts,
            penetration_tolerance=spec.penetration_tolerance,
            source=path,
        )


# ---------------------------------------------------------------------- per-group cache
@dataclass
class _GroupTable:
    """IK, Jacobian blocks and collision results of one group of contacts, one entry per point tuple."""

    contacts: list[int]  # indices into the problem's contacts
    idx_q: np.ndarray  # q indices the group's IK moves
    idx_v: np.ndarray
    fingers: list[str]
    tuples: list[tuple[int, ...]]  # point index of each contact of the group
    status: list[str] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)
    depth: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    A: list[list[np.ndarray]] = field(default_factory=list)  # per tuple, per contact: (m_c, n_v)
    S: list[list[np.ndarray]] = field(default_factory=list)  # per tuple, per contact: (m_c, d)
    C: list[np.ndarray] = field(default_factory=list)  # per tuple: (d, d), NaN when A_g is rank-deficient
    s_min: list[float] = field(default_factory=list)
    s_max: list[float] = field(default_factory=list)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def finalize(self) -> None:
        """Stack the per-tuple results into arrays indexed by tuple."""
        codes = {"ok": 0, "unreachable": 1, "colliding": 2}
        self.arrays = {
            "code": np.array([codes[s] for s in self.status], dtype=int),
            "residual": np.array(self.residual, dtype=float),
            "depth": np.array(self.depth, dtype=float),
            "C": np.stack(self.C),
            "s_min": np.array(self.s_min, dtype=float),
            "s_max": np.array(self.s_max, dtype=float),
        }


def _contact_groups(hand: Hand, contacts: Sequence[Contact]) -> list[list[int]]:
    """Contacts grouped by shared joints (connected components), in contact order."""
    model = hand.model
    joint_sets = []
    for c in contacts:
        j = model.frames[hand.frame_id(c.link)].parentJoint
        joint_sets.append({int(i) for i in model.supports[j] if i > 0 and model.nvs[i] > 0})
    parent = list(range(len(contacts)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, j in itertools.combinations(range(len(contacts)), 2):
        if joint_sets[i] & joint_sets[j]:
            parent[find(j)] = find(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(contacts)):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


def _blocks(
    kind: str, model: str, J_point: np.ndarray, r: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rows (A_c, S_c) one contact adds to the metric's constraint ``A q_dot = S u`` (as in analyze)."""
    if model == "paper":
        if kind == "force":
            return J_point[:3], np.eye(3)
        JC = object_jacobian(J_point, r)
        return (JC[:3] if kind == "velocity" else JC[3:]), np.eye(3)
    H = constraint_rows(model, normal)
    return H @ J_point, H @ contact_twist_map(r)


def _exact(kind: str, model: str, A: np.ndarray, S: np.ndarray) -> Form:
    """The metric's form from the stacked constraints, exactly as :func:`dexmanip.analysis.analyze`."""
    if model == "paper":
        form = Form.from_constraints(A, S)
        return form.dual() if kind == "force" else form
    twist = Form.from_constraints(A, S)
    form = twist.slice(_E_W if kind == "angular" else _E_V)
    return form.dual() if kind == "force" else form


def _canonical_signs(V: np.ndarray) -> np.ndarray:
    """Flip each row vector (..., 3) so its last entry of magnitude > 1e-12 is positive (as extrema does)."""
    big = np.abs(V) > 1e-12
    last = 2 - np.argmax(big[..., ::-1], axis=-1)
    sign = np.sign(np.take_along_axis(V, last[..., None], axis=-1))
    sign[sign == 0] = 1.0
    return V * sign


# ---------------------------------------------------------------------- results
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
    metric: str = "velocity"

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
        metric = self.metric
        best = (
            "none"
            if self.best_score is None
            else f"{self.best_score:.4e} {Metric(metric).units} (candidate {self.best_index})"
        )
        return "\n".join(
            [
                f"evaluated {self.evaluated} candidates: {self.ok} ok, {self.unreachable} unreachable, "
                f"{self.colliding} colliding",
                f"best score: {best}",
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
    status
        ``ok``, ``unreachable`` or ``colliding``, (N,).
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
    status: np.ndarray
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
    _groups: list[_GroupTable] = field(repr=False)
    _group_index: np.ndarray = field(repr=False)  # (N, G) tuple index of each group

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def top(self, k: int | None = None) -> np.ndarray:
        """Candidate indices of the k best (default: the sweep's top_k), best first."""
        k = self.problem.top_k if k is None else k
        ranked = np.flatnonzero(self.rank > 0)
        return ranked[np.argsort(self.rank[ranked])][:k]

    def q(self, i: int) -> np.ndarray:
        """Joint configuration [rad] of candidate i, shape (n_q,)."""
        q = np.array(self.problem.q_start, dtype=float)
        for g, table in enumerate(self._groups):
            q[table.idx_q] = table.q[int(self._group_index[i, g])]
        return q

    def points_object(self, i: int) -> np.ndarray:
        """Contact points [m] of candidate i in the object frame, shape (k, 3)."""
        return np.stack([c[int(j)] for c, j in zip(self.problem.candidates, self.point_indices[i], strict=True)])

    def reason(self, i: int) -> str:
        """Why candidate i is unreachable or colliding (empty when ok)."""
        msgs = []
        for g, table in enumerate(self._groups):
            t = int(self._group_index[i, g])
            if table.reason[t]:
                msgs.append(table.reason[t])
        return "; ".join(msgs)

    def grasp_data(self, i: int, name: str | None = None, out_dir: Path | None = None) -> dict[str, Any]:
        """Full grasp-file data of candidate i, with explicit ``joints:`` (hand paths relative to out_dir)."""
        p = self.problem
        base = p.base
        hand = p.hand
        q = self.q(i)
        joints: dict[str, Any] = {f.name: [float(q[j]) for j in f.idx_q] for f in hand.fingers}
        covered = {j for f in hand.fingers for j in f.idx_q}
        for jname in hand.joint_names:
            jid = hand.model.getJointId(jname)
            iq = int(hand.model.idx_qs[jid])
            if hand.model.nqs[jid] == 1 and iq not in covered:
                joints[jname] = float(q[iq])
        hand_field = base.hand
        if base.hand not in BUILTIN_HANDS:
            hand_field = p.hand_source if out_dir is None else os.path.relpath(p.hand_source, out_dir.resolve())
        pts = self.points_object(i)
        data: dict[str, Any] = {
            "name": name or f"{p.name}_candidate{i}",
            "hand": hand_field,
            "hand_args": dict(base.hand_args),
        }
        if base.fingers is not None:
            data["fingers"] = dict(base.fingers)
        data["object"] = base.object.model_dump(exclude_none=True)
        data["contacts"] = [
            {"name": c.name, "link": c.link, "point": [float(x) for x in pt]}
            for c, pt in zip(p.contacts, pts, strict=True)
        ]
        data["joints"] = joints
        data["model"] = base.model
        data["reference_point"] = base.reference_point
        data["surface_tolerance"] = base.surface_tolerance
        data["ik_tolerance"] = base.ik_tolerance
        return data

    def grasp(self, i: int) -> Grasp:
        """Candidate i as a :class:`Grasp` with its joints (built through the grasp-file validator)."""
        spec = parse_grasp_spec(self.grasp_data(i))
        return grasp_from_spec(spec, hand=self.problem.hand)

    def write_top_k(self, out_dir: str | Path, k: int | None = None) -> list[Path]:
        """Write the k best candidates as grasp files ``<name>_top01.yaml`` ... into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        p = self.problem
        for i in self.top(k):
            r = int(self.rank[i])
            name = f"{p.name}_top{r:02d}"
            data = self.grasp_data(int(i), name=name, out_dir=out)
            dirs = "" if p.task_directions is None else f" along {np.round(p.task_directions, 6).tolist()}"
            header = (
                f"# dexmanip sweep {p.name!r}: rank {r} of {int(np.sum(self.rank > 0))} candidates kept "
                f"(candidate {int(i)}).\n"
                f"# score ({p.metric} metric{dirs}) = {float(self.score[i]):.10e} {Metric(p.metric).units}; "
                f"max = {float(self.maximum[i]):.10e}; IK residual {float(self.ik_residual[i]):.1e} m.\n"
                "# Joints are explicit: `dexmanip analyze` reproduces the sweep's numbers.\n"
            )
            path = out / f"{name}.yaml"
            path.write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
            paths.append(path)
        return paths

    def write_csv(self, path: str | Path) -> Path:
        """Write every evaluated candidate (status, scores, points, joints) as CSV."""
        p = self.problem
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        n_dir = self.task_values.shape[1]
        cols = ["candidate", "rank", "status", "score"]
        cols += [f"M_task_{j + 1}" for j in range(n_dir)]
        cols += ["max", "max_axis_x", "max_axis_y", "max_axis_z", "min", "isotropy", "reachable_dim"]
        cols += ["ik_residual_max_m", "penetration_max_m"]
        for c in p.contacts:
            cols += [
                f"{c.name}_azimuth_deg",
                f"{c.name}_elevation_deg",
                f"{c.name}_x_m",
                f"{c.name}_y_m",
                f"{c.name}_z_m",
            ]
        cols += [f"q_{j}" for j in p.hand.joint_names] + ["reason"]
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for i in range(len(self)):
                ok = self.status[i] == "ok"
                row: list[Any] = [i, int(self.rank[i]) or "", self.status[i], csv_number(self.score[i])]
                row += [csv_number(x) for x in self.task_values[i]]
                if ok:
                    row += [csv_number(self.maximum[i]), *(csv_number(x) for x in self.max_axis[i])]
                    row += [csv_number(self.minimum[i]), csv_number(self.isotropy[i]), int(self.reachable_dim[i])]
                else:
                    row += [""] * 7
                row += [csv_number(self.ik_residual[i]), csv_number(self.penetration[i])]
                pts = self.points_object(i)
                for ci, j in enumerate(self.point_indices[i]):
                    az, el = p.angles_deg[ci][int(j)]
                    row += [csv_number(az), csv_number(el), *(csv_number(x) for x in pts[ci])]
                q = self.q(i)
                row += [csv_number(q[p.hand.joint_q_index(j)]) for j in p.hand.joint_names]
                row.append(self.reason(i))
                w.writerow(row)
        return path

    def table(self, k: int | None = None) -> str:
        """The top-k candidates as aligned text."""
        p = self.problem
        sym = {"velocity": "M_v", "angular": "M_w", "force": "M_f"}[p.metric]
        cols = ["rank", "candidate", f"score [{Metric(p.metric).units}]", f"max {sym}", "max axis (world)", "isotropy"]
        cols += [f"{c.name} (az, el) [deg]" for c in p.contacts]
        body = []
        for i in self.top(k):
            ax = " ".join(f"{x:+.3f}" for x in np.where(np.abs(self.max_axis[i]) < 5e-4, 0.0, self.max_axis[i]))
            row = [str(int(self.rank[i])), str(int(i)), f"{self.score[i]:.4e}", f"{self.maximum[i]:.4e}", f"[{ax}]"]
            row.append(f"{self.isotropy[i]:.4f}")
            for c in range(len(p.contacts)):
                az, el = p.angles_deg[c][int(self.point_indices[i, c])]
                row.append("fixed" if np.isnan(az) else f"{az:.1f}, {el:.1f}")
            body.append(row)
        widths = [max(len(c), *(len(r[j]) for r in body)) if body else len(c) for j, c in enumerate(cols)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip()]
        lines.append("  ".join("-" * w for w in widths))
        lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in body]
        return "\n".join(lines)


# ---------------------------------------------------------------------- solving
@dataclass
class _Metrics:
    """Per-candidate metric arrays being filled (NaN until computed)."""

    task_values: np.ndarray
    maximum: np.ndarray
    max_axis: np.ndarray
    minimum: np.ndarray
    min_axis: np.ndarray
    isotropy: np.ndarray
    reachable_dim: np.ndarray

    @classmethod
    def empty(cls, n: int, n_dir: int) -> _Metrics:
        nan = np.full(n, np.nan)
        return cls(
            task_values=np.full((n, n_dir), np.nan),
            maximum=nan.copy(),
            max_axis=np.full((n, 3), np.nan),
            minimum=nan.copy(),
            min_axis=np.full((n, 3), np.nan),
            isotropy=nan.copy(),
            reachable_dim=np.zeros(n, dtype=int),
        )


def solve_sweep(problem: SweepProblem, *, progress: bool | None = False) -> SweepResult:
    """Evaluate every candidate of a sweep (see the module docstring for how the work is shared).

    Parameters
    ----------
    problem
        The sweep.
    progress
        Show tqdm progress bars on stderr: True, False, or None (only on a terminal).

    Returns
    -------
    SweepResult
        Status and metrics of every candidate, ranked.
    """
    from tqdm import tqdm

    p = problem
    hand = p.hand
    if hand.nq != hand.nv:
        raise ConfigurationError(f"sweeps need n_q == n_v (revolute/prismatic joints); {hand.source} has not")
    kind, cmodel = p.metric, p.base.model
    if kind not in Metric.choices():
        raise DexmanipError(f"unknown metric {kind!r}; expected one of {', '.join(Metric.choices())}")
    contacts = p.contacts
    obj = p.obj
    p_ref = p.base_grasp.p_world_reference()
    groups = _contact_groups(hand, contacts)
    for members in groups:
        links = [contacts[c].link for c in members]
        if len(set(links)) != len(links):
            raise ConfigurationError(
                f"two contacts on one link among {[contacts[c].name for c in members]}: IK cannot bring one frame to "
                "two points; sweep one of them only"
            )
    tables = []
    model = hand.model
    for members in groups:
        jids = sorted(
            {
                int(i)
                for c in members
                for i in model.supports[model.frames[hand.frame_id(contacts[c].link)].parentJoint]
                if i > 0 and model.nvs[i] > 0
            }
        )
        idx_q = np.array([int(model.idx_qs[j]) for j in jids], dtype=int)
        idx_v = np.array([int(model.idx_vs[j]) for j in jids], dtype=int)
        fingers = [f.name for f in hand.fingers if set(f.idx_v) & set(idx_v.tolist())]
        tuples = list(itertools.product(*(range(len(p.candidates[c])) for c in members)))
        tables.append(_GroupTable(contacts=members, idx_q=idx_q, idx_v=idx_v, fingers=fingers, tuples=tuples))
    grouped_fingers = {f for t in tables for f in t.fingers}
    static = [f.name for f in hand.fingers if f.name not in grouped_fingers]
    static_reason = ""
    if static:
        pen = [
            c for c in finger_clearances(hand, obj, p.q_start, fingers=static) if c.penetrates(p.penetration_tolerance)
        ]
        static_reason = "; ".join(c.describe() for c in pen)

    # ---- per-group IK, kinematics, blocks, collisions (once per group and point tuple)
    t0 = time.perf_counter()
    n_solves = sum(len(t.tuples) for t in tables)
    bar = tqdm(total=n_solves, desc="IK + Jacobians", unit="solve", file=sys.stderr, disable=_disable(progress))
    for table in tables:
        for tup in table.tuples:
            _solve_group(p, table, tup, p_ref, kind, cmodel)
            bar.update(1)
        table.finalize()
    bar.close()
    t1 = time.perf_counter()

    # ---- combinations
    shape = tuple(len(t.tuples) for t in tables)
    N = int(np.prod(shape))
    gidx = np.indices(shape).reshape(len(shape), -1).T  # (N, G), last group fastest
    k = len(contacts)
    point_idx = np.zeros((N, k), dtype=int)
    for g, table in enumerate(tables):
        tup_arr = np.array(table.tuples, dtype=int).reshape(len(table.tuples), len(table.contacts))
        point_idx[:, table.contacts] = tup_arr[gidx[:, g]]
    code = np.zeros(N, dtype=int)  # 0 ok, 1 unreachable, 2 colliding
    residual = np.zeros(N)
    depth = np.zeros(N)
    for g, table in enumerate(tables):
        st = table.arrays["code"][gidx[:, g]]
        code = np.where(st == 1, 1, np.where((st == 2) & (code == 0), 2, code))
        residual = np.maximum(residual, table.arrays["residual"][gidx[:, g]])
        depth = np.maximum(depth, table.arrays["depth"][gidx[:, g]])
    if static_reason:
        code = np.where(code == 0, 2, code)
    n_dir = 0 if p.task_directions is None else p.task_directions.shape[0]
    out = _Metrics.empty(N, n_dir)
    ok_idx = np.flatnonzero(code == 0)
    n_exact = 0
    bar = tqdm(total=len(ok_idx), desc="metrics", unit="cand", file=sys.stderr, disable=_disable(progress))
    for start in range(0, len(ok_idx), _CHUNK):
        idx = ok_idx[start : start + _CHUNK]
        exact = _batched(p, tables, gidx[idx], idx, out)
        for i in exact:
            _exact_candidate(p, tables, gidx[i], int(i), out)
        n_exact += len(exact)
        bar.update(len(idx))
    bar.close()
    t2 = time.perf_counter()

    score = np.full(N, np.nan)
    if n_dir:
        score[ok_idx] = out.task_values[ok_idx].min(axis=1)
    else:
        score[ok_idx] = out.minimum[ok_idx]
    rank = np.zeros(N, dtype=int)
    if len(ok_idx):
        order = ok_idx[np.lexsort((ok_idx, -score[ok_idx]))]
        rank[order] = np.arange(1, len(order) + 1)
    status = np.array(STATUSES)[code]
    best = int(np.flatnonzero(rank == 1)[0]) if len(ok_idx) else None
    summary = SweepSummary(
        evaluated=N,
        ok=int(np.sum(code == 0)),
        unreachable=int(np.sum(code == 1)),
        colliding=int(np.sum(code == 2)),
        best_score=None if best is None else float(score[best]),
        best_index=best,
        ik_solves=n_solves,
        seconds_ik=t1 - t0,
        seconds_metrics=t2 - t1,
        exact_path=n_exact,
        metric=kind,
    )
    if static_reason:
        for t in tables:
            t.reason = [r or f"a finger without contact collides: {static_reason}" for r in t.reason]
    return SweepResult(
        problem=p,
        point_indices=point_idx,
        status=status,
        ik_residual=residual,
        penetration=depth,
        task_values=out.task_values,
        score=score,
        maximum=out.maximum,
        max_axis=out.max_axis,
        minimum=out.minimum,
        min_axis=out.min_axis,
        isotropy=out.isotropy,
        reachable_dim=out.reachable_dim,
        rank=rank,
        summary=summary,
        _groups=tables,
        _group_index=gidx,
    )


def _disable(progress: bool | None) -> bool | None:
    return None if progress is None else not progress


def _solve_group(
    p: SweepProblem, table: _GroupTable, tup: tuple[int, ...], p_ref: np.ndarray, kind: str, cmodel: str
) -> None:
    """IK of one group at one point tuple, then its Jacobian blocks, metric block and collision check."""
    hand, obj = p.hand, p.obj
    d = 3 if cmodel == "paper" else 6
    contacts = [p.contacts[c] for c in table.contacts]
    p_world = [obj.to_world(p.candidates[c][j]) for c, j in zip(table.contacts, tup, strict=True)]
    targets = {c.link: pw for c, pw in zip(contacts, p_world, strict=True)}
    res = solve_position_ik(
        hand,
        targets,
        p.q_start,
        tolerance=p.base.ik_tolerance,
        restarts=p.ik_restarts,
        seed=p.seed,
        raise_on_failure=False,
    )
    q = np.array(p.q_start, dtype=float)
    q[table.idx_q] = res.q[table.idx_q]
    table.q.append(q[table.idx_q].copy())
    table.residual.append(res.max_residual)
    if not res.is_feasible():
        worst = max(res.residuals, key=lambda n: res.residuals[n])
        who = next(c.name for c in contacts if c.link == worst)
        table.status.append("unreachable")
        table.reason.append(
            f"contact {who!r} (link {worst}) unreachable: best distance {res.residuals[worst]:.3e} m "
            f"> tolerance {p.base.ik_tolerance:.1e} m"
        )
        table.depth.append(0.0)
        table.A.append([])
        table.S.append([])
        table.C.append(np.full((d, d), np.nan))
        table.s_min.append(0.0)
        table.s_max.append(0.0)
        return
    hand.forward_kinematics(q)
    model, data = hand.model, hand.data
    A_rows, S_rows = [], []
    for c, pw in zip(contacts, p_world, strict=True):
        fid = hand.frame_id(c.link)
        J = np.array(pin.getFrameJacobian(model, data, fid, LOCAL_WORLD_ALIGNED))
        J[:3] -= skew(pw - data.oMf[fid].translation) @ J[3:]  # the point pw welded to the link
        normal = obj.normal(pw)
        A_c, S_c = _blocks(kind, cmodel, J, pw - p_ref, normal)
        A_rows.append(A_c)
        S_rows.append(S_c)
    A_g = np.vstack(A_rows)[:, table.idx_v]
    S_g = np.vstack(S_rows)
    u, s, _ = np.linalg.svd(A_g, full_matrices=False)
    s_max = float(s[0]) if s.size else 0.0
    s_min = float(s[-1]) if s.size and A_g.shape[0] <= A_g.shape[1] else 0.0
    if s_min > 0.0:
        W = (u.T @ S_g) / s[:, None]
        C = W.T @ W
    else:
        C = np.full((d, d), np.nan)
    table.A.append(A_rows)
    table.S.append(S_rows)
    table.C.append(C)
    table.s_min.append(s_min)
    table.s_max.append(s_max)
    clear = finger_clearances(hand, obj, None, fingers=table.fingers)
    bad = [c for c in clear if c.penetrates(p.penetration_tolerance)]
    table.depth.append(max((c.depth for c in clear), default=0.0))
    if bad:
        table.status.append("colliding")
        table.reason.append("; ".join(c.describe() for c in bad))
    else:
        table.status.append("ok")
        table.reason.append("")


def _batched(
    p: SweepProblem, tables: list[_GroupTable], gidx: np.ndarray, idx: np.ndarray, out: _Metrics
) -> np.ndarray:
    """Metrics of candidates ``idx`` from summed cached blocks; returns those needing the exact path."""
    kind, cmodel = p.metric, p.base.model
    s_min = np.full(len(idx), np.inf)
    s_max = np.zeros(len(idx))
    C = None
    for g, table in enumerate(tables):
        Cg = table.arrays["C"][gidx[:, g]]
        C = Cg if C is None else C + Cg
        s_min = np.minimum(s_min, table.arrays["s_min"][gidx[:, g]])
        s_max = np.maximum(s_max, table.arrays["s_max"][gidx[:, g]])
    assert C is not None
    fast = (s_min > FAST_MARGIN * RANK_RTOL * s_max) & np.all(np.isfinite(C), axis=(1, 2))
    if cmodel != "paper":
        C = C[:, 3:, 3:] if kind == "angular" else C[:, :3, :3]
    C = 0.5 * (C + np.swapaxes(C, 1, 2))
    Cf = np.where(fast[:, None, None], C, np.eye(3))
    w, V = np.linalg.eigh(Cf)
    fast &= w[:, 0] > FAST_MARGIN * RANK_RTOL * w[:, 2]
    sel = idx[fast]
    w, V = w[fast], V[fast]
    if kind == "force":  # the dual: cost C^{-1}, eigenvalues 1 / w (reversed), same axes
        out.maximum[sel], out.minimum[sel] = w[:, 2], w[:, 0]
        out.max_axis[sel] = _canonical_signs(V[:, :, 2])
        out.min_axis[sel] = _canonical_signs(V[:, :, 0])
        if p.task_directions is not None:
            proj = np.einsum("nik,ji->njk", V, p.task_directions)  # (n, m, 3): p_j . v_k
            out.task_values[sel] = 1.0 / np.einsum("njk,nk->nj", proj**2, 1.0 / w)
    else:
        out.maximum[sel], out.minimum[sel] = 1.0 / w[:, 0], 1.0 / w[:, 2]
        out.max_axis[sel] = _canonical_signs(V[:, :, 0])
        out.min_axis[sel] = _canonical_signs(V[:, :, 2])
        if p.task_directions is not None:
            out.task_values[sel] = 1.0 / np.einsum("ji,nik,jk->nj", p.task_directions, Cf[fast], p.task_directions)
    out.isotropy[sel] = w[:, 0] / w[:, 2]
    out.reachable_dim[sel] = 3
    return idx[~fast]


def _exact_candidate(p: SweepProblem, tables: list[_GroupTable], gi: np.ndarray, i: int, out: _Metrics) -> None:
    """Metrics of candidate i through :class:`Form` on the stacked blocks (contact order, as analyze)."""
    kind, cmodel = p.metric, p.base.model
    rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for g, table in enumerate(tables):
        t = int(gi[g])
        for c, A_c, S_c in zip(table.contacts, table.A[t], table.S[t], strict=True):
            rows[c] = (A_c, S_c)
    A = np.vstack([rows[c][0] for c in range(len(p.contacts))])
    S = np.vstack([rows[c][1] for c in range(len(p.contacts))])
    form = _exact(kind, cmodel, A, S)
    ex = extrema(form)
    out.maximum[i], out.minimum[i] = ex.max, ex.min
    out.max_axis[i], out.min_axis[i] = ex.max_axis, ex.min_axis
    out.isotropy[i] = form.ellipsoid().isotropy
    out.reachable_dim[i] = form.reachable_dim
    if p.task_directions is not None:
        with np.errstate(over="ignore"):  # Form.metric computes 1/cost before choosing inf where cost = 0
            out.task_values[i] = form.metric(p.task_directions)


def run_sweep(path: str | Path, *, progress: bool | None = False, **overrides: Any) -> SweepResult:
    """Read a sweep file (``overrides``: metric, task_direction, seed, top_k, ...) and solve it."""
    return solve_sweep(SweepProblem.from_file(path, **overrides), progress=progress)
