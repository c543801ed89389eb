"""Which pairs of an MJCF hand's geoms MuJoCo never collides: its broad-phase filters, as names.

Two geoms are filtered when their contype/conaffinity bits do not meet
((contype_1 & conaffinity_2) | (contype_2 & conaffinity_1) == 0), their bodies are welded together or
(``filterparent``, on by default) one's weld body is the parent of the other's, or a ``<contact><exclude>``
names their bodies (MuJoCo's signature (min body << 16) + max body); an explicit ``<contact><pair>``
overrides all of them. The collision check (:mod:`dexmanip.geometry_collision`) does not measure such pairs
against each other: the model says they pass through each other.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco


def never_colliding(mj: mujoco.MjModel, geoms: Sequence[int], name: Callable[[int], str]) -> frozenset[frozenset[str]]:
    """The name pairs (``name(g)``) among the colliding ones of ``geoms`` that MuJoCo never collides."""
    kept = [g for g in geoms if mj.geom_contype[g] or mj.geom_conaffinity[g]]
    excluded = {int(x) for x in mj.exclude_signature[: mj.nexclude]}
    paired = {frozenset((int(a), int(b))) for a, b in zip(mj.pair_geom1, mj.pair_geom2, strict=True)}
    filterparent = not (mj.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT))
    weld, parent = mj.body_weldid, mj.body_parentid
    out = set()
    for i, g1 in enumerate(kept):
        for g2 in kept[i + 1 :]:
            if frozenset((g1, g2)) in paired:
                continue
            b1, b2 = int(mj.geom_bodyid[g1]), int(mj.geom_bodyid[g2])
            w1, w2 = int(weld[b1]), int(weld[b2])
            bits = (mj.geom_contype[g1] & mj.geom_conaffinity[g2]) | (mj.geom_contype[g2] & mj.geom_conaffinity[g1])
            family = filterparent and w1 != 0 and w2 != 0 and (w1 == weld[parent[w2]] or w2 == weld[parent[w1]])
            if not bits or w1 == w2 or family or ((min(b1, b2) << 16) + max(b1, b2)) in excluded:
                out.add(frozenset((name(g1), name(g2))))
    return frozenset(out)
