"""Sweeps: candidate contact sets on the object's surface, solved, filtered and ranked.

A sweep bounds, for some contacts of a base grasp, a region of the object's surface; every combination of
one candidate point per contact is a candidate grasp. Each candidate is solved by inverse kinematics,
discarded when a contact is unreachable or a finger's link centre line enters the object
(:mod:`dexmanip.collision`), and ranked by a directional metric along the task direction(s). Sweep files
are read by :mod:`dexmanip.io.sweeps`; results are written by :mod:`dexmanip.io.tables`.

The package, by concept: :mod:`.problem` (regions, candidate points, the built problem), :mod:`.groups`
(contact groups, their IK, kinematics and collisions), :mod:`.metrics` (the groups' cost blocks and the
metric of chunks of candidates), :mod:`.solve` (the two stages on an executor, the ranking) and
:mod:`.result` (the table of every candidate).

Score. With task directions p_1..p_m the score is min_j M(p_j), the bottleneck along a task that needs
all of them (M(p_task) for one direction). Without a task direction it is the metric's minimum over
all directions (the worst-direction guarantee). Candidates are ranked by score, largest first (ties
keep candidate order). The metric is that of :func:`dexmanip.analysis.analyze` with the problem's coupling:
both come from :func:`dexmanip.manipulability.assembly.finish` (tests/test_studies_sweep.py checks every top-k
grasp against ``analyze``). For redundant fingers (the Allegro hand) it is the metric of the minimum-norm
joint motion.

Statuses: ``ok``; ``unreachable`` (a contact's IK residual exceeds the base grasp's ``ik_tolerance``
after ``ik_restarts`` seeded restarts); ``colliding`` (a finger's collision geometry is deeper than
``penetration_tolerance`` inside the object (the touching tips too: IK puts them tangent at their
contacts), or two fingers overlap by more:
:mod:`dexmanip.geometry_collision`). Fingers of one contact group are checked with every candidate of the
group; fingers of different groups meet only in a combination, so their overlaps are checked down the
ranking, best first, until ``top_k`` candidates are free of them (candidates further down are not checked
for finger-finger overlaps). Only ``ok`` candidates are ranked. The IK of a candidate
starts from the base's ``ik_start`` (else the base grasp's joints, else the neutral posture).

How the work is shared. Contacts are grouped by shared joints (one group per finger when the hand has
no wrist); each group's IK is solved once per tuple of its candidate points, with its kinematics, contact
Jacobians and collision check. The constraint Jacobian A of the metric is block-diagonal over groups, so
the unreduced cost Q = S^T (A A^T)^{-1} S is the sum of per-group costs Q_g (each from
:func:`~dexmanip.manipulability.assembly.constraint_cost`, batched over the group's tuples); a candidate's
Q is a sum of cached blocks, and :func:`~dexmanip.manipulability.assembly.finish` reduces, decomposes and,
where a block is rank deficient, takes the exact path on the stacked blocks.
"""

from .groups import GroupRows, GroupTable, contact_groups, plan_groups, solve_group_rows
from .metrics import CHUNK, ChunkMetrics, CostBlock, MetricInputs, metric_chunk
from .problem import MAX_CANDIDATES, Region, SweepProblem, sample_region, surface_points, sweep_problem
from .result import STATUS_CODES, SweepResult, SweepSummary
from .solve import GroupTask, Planned, SweepSource, metric_inputs, solve_sweep, split_tasks

__all__ = [
    "CHUNK",
    "MAX_CANDIDATES",
    "STATUS_CODES",
    "ChunkMetrics",
    "CostBlock",
    "GroupRows",
    "GroupTable",
    "GroupTask",
    "MetricInputs",
    "Planned",
    "Region",
    "SweepProblem",
    "SweepResult",
    "SweepSource",
    "SweepSummary",
    "contact_groups",
    "metric_chunk",
    "metric_inputs",
    "plan_groups",
    "sample_region",
    "solve_group_rows",
    "solve_sweep",
    "split_tasks",
    "surface_points",
    "sweep_problem",
]
