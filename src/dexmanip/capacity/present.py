"""Capacities as text, Markdown, CSV and JSON (``dexmanip capacity``).

JSON (``to_dict``): the settings, then one key per capacity, ``force`` [N], ``torque`` [N m], ``velocity``
[m/s] and ``angular_velocity`` [rad/s], each with its value (``"inf"`` when unbounded, ``null`` when
infeasible), direction, the limiting joints with their dual values, and the contact forces (by contact,
world axes [N]) and joint torques (by independent coordinate [N m]) or the joint speeds (by joint
[rad/s]) that reach it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..formatting import fmt_value, json_number, json_vector
from ..present import render_records
from ..vocabulary import OutputFormat
from .lp import CapacityValue, GraspCapacity

__all__ = ["capacity_dict", "capacity_records", "render_capacity"]


def _value(v: CapacityValue) -> float | str | None:
    return None if math.isnan(v.value) else json_number(v.value)


def capacity_records(result: GraspCapacity) -> list[dict[str, object]]:
    """One record per capacity: value, units, direction (world), status, limiting joints."""
    return [
        {
            "capacity": kind.value,
            "value": fmt_value(v.value, ".4g") if not math.isnan(v.value) else "infeasible",
            "units": kind.units,
            "direction": " ".join(f"{x:+.3f}" for x in v.direction),
            "status": v.status,
            "limiting": ", ".join(f"{n} ({s:.3g})" for n, s in zip(v.limiting, v.sensitivities, strict=True)) or "-",
        }
        for kind, v in result.values.items()
    ]


def capacity_dict(result: GraspCapacity) -> dict[str, Any]:
    """The JSON-able result (module notes)."""
    pb = result.problem
    lim = pb.limits
    out: dict[str, Any] = {
        "grasp": pb.name,
        "model": pb.model.value,
        "friction": pb.friction,
        "cone_edges": pb.cone_edges,
        "torsional_friction_m": pb.torsional_friction,
        "reference_point_world_m": json_vector(pb.p_world_reference),
        "frame": "world; wrenches [f; m] and twists [v; w] at the reference point",
    }
    for kind, v in result.values.items():
        entry: dict[str, Any] = {
            "value": _value(v),
            "units": kind.units,
            "direction": json_vector(v.direction),
            "status": v.status,
            "limiting": [
                {"name": n, "dual": s, "units": f"{kind.units} per {'N m' if kind.is_static else 'rad/s'}"}
                for n, s in zip(v.limiting, v.sensitivities, strict=True)
            ],
        }
        if v.contact_forces is not None and v.joint_torques is not None:
            entry["contact_forces_N"] = {
                c: json_vector(f) for c, f in zip(pb.contact_names, v.contact_forces, strict=True)
            }
            if v.contact_couples is not None and np.any(v.contact_couples):
                entry["contact_couples_N_m"] = {
                    c: json_vector(m) for c, m in zip(pb.contact_names, v.contact_couples, strict=True)
                }
            entry["joint_torques_N_m"] = dict(zip(lim.coordinates, map(float, v.joint_torques), strict=True))
        if v.joint_speeds is not None:
            entry["joint_speeds_rad_s"] = dict(zip(lim.joints, map(float, v.joint_speeds), strict=True))
        out[kind.value] = entry
    out["limits"] = lim.to_dict()
    return out


def render_capacity(result: GraspCapacity, fmt: OutputFormat | str = OutputFormat.TABLE) -> str:
    """The result as an aligned ``table`` (with a header), ``markdown``, ``csv`` or ``json``."""
    import json

    fmt = OutputFormat.parse(fmt, "format")
    if fmt is OutputFormat.JSON:
        return json.dumps(capacity_dict(result), indent=2)
    table = render_records(capacity_records(result), fmt)
    if fmt is OutputFormat.CSV:
        return table
    pb = result.problem
    edges = f", pyramids of {pb.cone_edges} edges" if pb.friction > 0 and pb.model.value != "complete" else ""
    torsion = f", torsional friction {pb.torsional_friction * 1e3:g} mm" if pb.model.value == "soft_finger" else ""
    ref = ", ".join(f"{x * 1e3:.3f}" for x in pb.p_world_reference)
    head = [
        f"Capacity of grasp '{pb.name}': contact model {pb.model.value}, friction mu = {pb.friction:g}{edges}{torsion}",
        f"  at the reference point [{ref}] mm (world); limiting joints with d capacity / d limit in brackets",
    ]
    unbounded = [k.value for k, v in result.values.items() if v.status == "unbounded"]
    if unbounded:
        head.append(f"  unbounded ({', '.join(unbounded)}): no limit of the model bounds them; see `dexmanip info`")
    zero = [k.value for k, v in result.values.items() if v.status == "optimal" and v.value == 0.0 and not v.limiting]
    if zero:
        head.append(f"  zero ({', '.join(zero)}): the contacts cannot produce it at all (outside the grasp's cone)")
    for note in pb.limits.notes:
        head.append(f"  note: {note}")
    if fmt is OutputFormat.MARKDOWN:
        return "\n".join([head[0], "", table])
    return "\n".join([*head, "", table])
