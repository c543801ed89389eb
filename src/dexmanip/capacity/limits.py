"""Joint limits for capacities: effort limits on the independent coordinates z, velocity limits on the joints.

The hand's joints are q = q0 + B z (:mod:`dexmanip.hand.couplings`). Capacities need

- **effort limits per independent coordinate** z_k: tau_z = B^T tau is the generalised force on z, and
  lower_k <= tau_z,k <= upper_k [N m for a revolute coordinate, N for a prismatic one];
- **velocity limits per joint** j: |q_dot_j| = |(B z_dot)_j| <= v_j [rad/s or m/s] (a follower joint's speed is
  bounded too).

Where they come from, in order (a later source replaces an earlier one, coordinate by coordinate):

URDF (and xacro)
    ``<limit effort velocity>`` as Pinocchio reads them (``model.effortLimit``, ``model.velocityLimit``, per
    velocity index). The effort of an independent joint bounds its coordinate: |tau_z,k| <= effort of the
    joint z_k names (one actuator per independent joint; a ``<mimic>`` follower's effort is not used). A
    value <= 0, non-finite or Pinocchio's "no limit" (1.797e308) counts as none.
MJCF (through MuJoCo's compiled ``MjModel``; MuJoCo has no joint velocity limits)
    Each actuator a has a force (or torque) range [F_lo, F_hi]: its ``forcerange`` when
    ``actuator_forcelimited``; for a motor (fixed gain g, no bias) with a ``ctrlrange``, also g x ctrlrange;
    and the ``actuatorfrcrange`` of every joint it drives (``jnt_actfrclimited``), divided by its moment arm
    there. Its moment arms on the joints are m = gear (e_j) for a joint transmission and m_j = gear c_j for a
    fixed tendon L = sum_j c_j q_j, so it adds tau = m F to the joints and B^T m F to z. When B^T m has one
    nonzero entry b_k the actuator bounds coordinate k by b_k [F_lo, F_hi] (sorted), and several actuators on
    one coordinate add their ranges. (Menagerie's Shadow hand: the tendon actuator ``rh_A_FFJ0``, forcerange
    [-1, 1], gear 1, tendon rh_FFJ0 = rh_FFJ1 + rh_FFJ2 with q[rh_FFJ1] = q[rh_FFJ2] = z: moment arm
    1 + 1 = 2 on z, so tau_z in [-2, 2] N m.) A coordinate that no actuator drives, in a model that has
    actuators, is passive: tau_z = 0. A model with no actuator has no effort limits. Not modelled, and said
    in ``notes``: a position servo's posture-dependent force kp (ctrl - q) when it has no ``forcerange``, an
    actuator acting on several independent coordinates, spatial tendons, sliders-cranks and sites.
The grasp file
    ``limits: {effort: {coordinate: N m or [lower, upper]}, velocity: {joint: rad/s}}``; a single number
    instead of a mapping applies to every coordinate (joint). Effort keys are independent coordinates (the
    names ``dexmanip info`` lists under ``independent``), velocity keys joint names.

Missing limits are infinite: a capacity they would bound is reported as unbounded, naming them.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError
from ..hand import Hand
from ..hand.couplings import CouplingMap

__all__ = ["JointLimits", "LimitOverrides", "joint_limits"]

#: Pinocchio's "no limit" (std::numeric_limits<double>::max()) and anything beyond this reads as none.
_NO_LIMIT = 1e300


@dataclass(frozen=True)
class LimitOverrides:
    """Limits given in a grasp file (``limits:``), replacing the model's.

    Attributes
    ----------
    effort
        ``(coordinate, lower, upper)`` [N m or N]; a coordinate named ``"*"`` applies to every coordinate.
    velocity
        ``(joint, limit)`` [rad/s or m/s], limit > 0; ``"*"`` applies to every joint.
    """

    effort: tuple[tuple[str, float, float], ...] = ()
    velocity: tuple[tuple[str, float], ...] = ()

    @classmethod
    def from_data(cls, data: Mapping[str, Any] | None) -> LimitOverrides | None:
        """From the grasp file's ``limits`` mapping (already schema-checked): numbers or ``[lower, upper]``."""
        if not data:
            return None
        effort: list[tuple[str, float, float]] = []
        velocity: list[tuple[str, float]] = []
        for key, value in _items(data.get("effort")):
            lo, hi = (-float(value), float(value)) if isinstance(value, int | float) else map(float, value)
            if not lo <= hi or (isinstance(value, int | float) and value <= 0):
                raise ConfigurationError(
                    f"limits.effort {key!r}: expected a limit > 0 or [lower, upper] with lower <= upper [N m], "
                    f"got {value!r}"
                )
            effort.append((key, lo, hi))
        for key, value in _items(data.get("velocity")):
            if not isinstance(value, int | float) or not value > 0:
                raise ConfigurationError(f"limits.velocity {key!r}: expected a speed > 0 [rad/s or m/s], got {value!r}")
            velocity.append((key, float(value)))
        return cls(tuple(effort), tuple(velocity))

    def check(self, hand: Hand) -> None:
        """Refuse names the hand does not have (listing the valid ones)."""
        coords, joints = hand.coupling_map.independent, _joint_columns(hand)
        for what, names, valid in (
            ("effort", [k for k, _, _ in self.effort], coords),
            ("velocity", [k for k, _ in self.velocity], joints),
        ):
            for name in names:
                if name != "*" and name not in valid:
                    kind = "independent coordinates" if what == "effort" else "joints"
                    raise ConfigurationError(
                        f"limits.{what}: the hand has no {kind[:-1]} {name!r}; its {kind}: {', '.join(valid)}"
                    )

    def to_data(self) -> dict[str, dict[str, Any]]:
        """The grasp-file mapping this was read from (symmetric efforts as one number)."""
        out: dict[str, dict[str, Any]] = {}
        if self.effort:
            out["effort"] = {k: (hi if lo == -hi else [lo, hi]) for k, lo, hi in self.effort}
        if self.velocity:
            out["velocity"] = dict(self.velocity)
        return out


def _items(value: Any) -> list[tuple[str, Any]]:
    if value is None:
        return []
    if isinstance(value, Mapping):
        return [(str(k), v) for k, v in value.items()]
    return [("*", value)]


@dataclass(frozen=True)
class JointLimits:
    """Effort limits on the independent coordinates and velocity limits on the joints (module notes).

    Attributes
    ----------
    coordinates
        Names of the independent coordinates z, length n_z (``hand.coupling_map.independent``).
    effort_lower, effort_upper
        Bounds of tau_z = B^T tau, shape (n_z,) [N m, or N for prismatic coordinates]; -inf / inf: none.
    effort_sources
        Where each coordinate's bounds come from, length n_z (``"none"`` when there are none).
    joints
        Names of the joint velocity coordinates, length n_v (the rows of B).
    velocity
        |q_dot_j| <= velocity[j], shape (n_v,) [rad/s or m/s]; inf: none.
    velocity_sources
        Where each joint's speed limit comes from, length n_v.
    B
        d q / d z, shape (n_v, n_z): joint speeds q_dot = B z_dot.
    notes
        What the model declares that is not modelled, and where it has no limits.
    """

    coordinates: tuple[str, ...]
    effort_lower: np.ndarray
    effort_upper: np.ndarray
    effort_sources: tuple[str, ...]
    joints: tuple[str, ...]
    velocity: np.ndarray
    velocity_sources: tuple[str, ...]
    B: np.ndarray = field(repr=False)
    notes: tuple[str, ...] = ()

    @property
    def has_effort(self) -> bool:
        """True when some coordinate has a finite effort bound."""
        return bool(np.isfinite(self.effort_lower).any() or np.isfinite(self.effort_upper).any())

    @property
    def has_velocity(self) -> bool:
        """True when some joint has a finite speed limit."""
        return bool(np.isfinite(self.velocity).any())

    def with_overrides(self, overrides: LimitOverrides | None) -> JointLimits:
        """These limits with a grasp file's values in their place (names checked by the caller)."""
        if overrides is None:
            return self
        lo, hi, src = self.effort_lower.copy(), self.effort_upper.copy(), np.array(self.effort_sources, object)
        for name, a, b in overrides.effort:
            i = slice(None) if name == "*" else self.coordinates.index(name)
            lo[i], hi[i], src[i] = a, b, "grasp file"
        vel, vsrc = self.velocity.copy(), np.array(self.velocity_sources, object)
        for name, v in overrides.velocity:
            i = slice(None) if name == "*" else self.joints.index(name)
            vel[i], vsrc[i] = v, "grasp file"
        return JointLimits(
            self.coordinates, _ro(lo), _ro(hi), tuple(src), self.joints, _ro(vel), tuple(vsrc), self.B, self.notes
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: per coordinate and joint, with units and sources (``null`` for no limit)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "units": {"effort": "N m (N for prismatic)", "velocity": "rad/s (m/s for prismatic)"},
            "effort": [
                {"coordinate": n, "lower": num(a), "upper": num(b), "source": s}
                for n, a, b, s in zip(
                    self.coordinates, self.effort_lower, self.effort_upper, self.effort_sources, strict=True
                )
            ],
            "velocity": [
                {"joint": n, "limit": num(v), "source": s}
                for n, v, s in zip(self.joints, self.velocity, self.velocity_sources, strict=True)
            ],
            "notes": list(self.notes),
        }

    def describe(self) -> str:
        """Lines for ``dexmanip info``: effort per coordinate, speed per joint, and where there are none."""
        lines = ["effort limits on the independent coordinates (tau_z = B^T tau) [N m]:"]
        if not self.has_effort:
            lines.append("  none: the model declares no effort limits (give them in the grasp file, limits: effort:)")
        else:
            for n, a, b, s in zip(
                self.coordinates, self.effort_lower, self.effort_upper, self.effort_sources, strict=True
            ):
                lines.append(f"  {n:<24} [{_fmt(a)}, {_fmt(b)}]  {s}")
        lines.append("velocity limits on the joints [rad/s]:")
        if not self.has_velocity:
            lines.append(
                "  none: the model declares no velocity limits (give them in the grasp file, limits: velocity:)"
            )
        else:
            for n, v, s in zip(self.joints, self.velocity, self.velocity_sources, strict=True):
                lines.append(f"  {n:<24} {_fmt(v)}  {s}")
        lines += [f"  note: {note}" for note in self.notes]
        return "\n".join(lines)


def _fmt(x: float) -> str:
    return f"{x:g}" if math.isfinite(x) else ("none" if x > 0 else "-none")


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    a.flags.writeable = False
    return a


def _joint_columns(hand: Hand) -> tuple[str, ...]:
    """Names of the velocity coordinates (rows of B): joint names, ``name:k`` within multi-DoF joints."""
    return CouplingMap.identity(hand.model).independent


_CACHE: weakref.WeakKeyDictionary[Hand, JointLimits] = weakref.WeakKeyDictionary()


def joint_limits(hand: Hand, overrides: LimitOverrides | None = None) -> JointLimits:
    """The hand's effort and velocity limits (module notes), with a grasp file's ``overrides`` in place.

    The model's limits are read once per hand (an MJCF file is compiled again by MuJoCo, without meshes,
    for its actuators); overrides are checked against the hand's names.

    Raises
    ------
    ConfigurationError
        An override naming a coordinate or joint the hand does not have.
    """
    base = _CACHE.get(hand)
    if base is None:
        base = _model_limits(hand)
        _CACHE[hand] = base
    if overrides is not None:
        overrides.check(hand)
    return base.with_overrides(overrides)


def _model_limits(hand: Hand) -> JointLimits:
    model, cmap = hand.model, hand.coupling_map
    joints = _joint_columns(hand)
    B = np.array(cmap.B, dtype=float)
    n_z = B.shape[1]
    velocity = np.full(model.nv, np.inf)
    vsrc = ["none"] * model.nv
    notes: list[str] = []
    source = hand.source.lower()
    is_mjcf = source.endswith(".xml") or source.endswith(".mjcf")
    if is_mjcf:
        lo, hi, src, more = _mjcf_efforts(hand, B)
        notes += more
        notes.append("MJCF declares no joint velocity limits")
    else:
        lo, hi, src = np.full(n_z, -np.inf), np.full(n_z, np.inf), ["none"] * n_z
        effort = np.array(model.effortLimit, dtype=float)
        vel = np.array(model.velocityLimit, dtype=float)
        for iv in range(model.nv):
            if 0 < vel[iv] < _NO_LIMIT:
                velocity[iv], vsrc[iv] = vel[iv], "URDF <limit velocity>"
        for k in range(n_z):
            col = np.flatnonzero(B[:, k])
            if cmap.synergies is not None or len(col) == 0:
                continue
            iv = int(col[0])  # the coordinate's own joint: the first row of its column (couplings keep it 1)
            if B[iv, k] == 1.0 and 0 < effort[iv] < _NO_LIMIT:
                lo[k], hi[k], src[k] = -effort[iv], effort[iv], "URDF <limit effort>"
        if cmap.synergies is not None:
            notes.append("synergy coordinates: no effort limits are derived (give them in the grasp file)")
    missing = [joints[i] for i in range(model.nv) if not np.isfinite(velocity[i]) and B[i].any()]
    if missing and not is_mjcf:
        notes.append(f"no velocity limit for {_names(missing)}")
    no_effort = [cmap.independent[k] for k in range(n_z) if not (np.isfinite(lo[k]) or np.isfinite(hi[k]))]
    if no_effort and (np.isfinite(lo).any() or np.isfinite(hi).any()):
        notes.append(f"no effort limit for {_names(no_effort)}")
    return JointLimits(
        coordinates=tuple(cmap.independent),
        effort_lower=_ro(lo),
        effort_upper=_ro(hi),
        effort_sources=tuple(src),
        joints=joints,
        velocity=_ro(velocity),
        velocity_sources=tuple(vsrc),
        B=_ro(B),
        notes=tuple(notes),
    )


def _names(names: Sequence[str], most: int = 8) -> str:
    return ", ".join(names[:most]) + (f" ... ({len(names)} in all)" if len(names) > most else "")


def _mjcf_efforts(hand: Hand, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """Effort bounds on z from the MJCF actuators (module notes): lower, upper, sources, notes."""
    import mujoco

    from ..hand.policy import model_policy
    from ..sandbox import compile_mjcf

    seconds = model_policy().xacro_seconds
    mj = compile_mjcf(Path(hand.source), label=hand.source, load_visuals=False, seconds=seconds).model
    model = hand.model
    n_z = B.shape[1]
    names = [hand.coupling_map.independent[k] for k in range(n_z)]
    if mj.nu == 0:
        return (
            np.full(n_z, -np.inf),
            np.full(n_z, np.inf),
            ["none"] * n_z,
            ["the MJCF declares no actuators: no effort limits"],
        )
    lo, hi = np.zeros(n_z), np.zeros(n_z)
    parts: list[list[str]] = [[] for _ in range(n_z)]
    notes: list[str] = []
    trn = mujoco.mjtTrn
    for a in range(mj.nu):
        aname = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}"
        gear = float(mj.actuator_gear[a, 0])
        kind, target = int(mj.actuator_trntype[a]), int(mj.actuator_trnid[a, 0])
        moment = np.zeros(model.nv)
        if kind in (int(trn.mjTRN_JOINT), int(trn.mjTRN_JOINTINPARENT)):
            iv = _pin_dof(mj, model, target)
            if iv is None:
                notes.append(
                    f"actuator {aname!r} drives a joint that is not a hinge or slide of the hand: not modelled"
                )
                continue
            moment[iv] = gear
            via = f"joint, gear {gear:g}"
        elif kind == int(trn.mjTRN_TENDON) and _is_fixed_tendon(mj, target):
            adr, num = int(mj.tendon_adr[target]), int(mj.tendon_num[target])
            for w in range(adr, adr + num):
                iv = _pin_dof(mj, model, int(mj.wrap_objid[w]))
                if iv is not None:
                    moment[iv] += gear * float(mj.wrap_prm[w])
            tname = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_TENDON, target) or f"tendon{target}"
            via = f"tendon {tname!r}, gear {gear:g}"
        else:
            notes.append(f"actuator {aname!r}: transmission not modelled (spatial tendon, site, slider-crank)")
            continue
        f_lo, f_hi, why = _force_range(mj, model, a, moment)
        b = B.T @ moment
        hit = np.flatnonzero(np.abs(b) > 1e-12)
        if len(hit) == 0:
            continue
        if len(hit) > 1:
            notes.append(
                f"actuator {aname!r} acts on several independent coordinates ({_names([names[k] for k in hit])}): "
                "its range is not a box in z and is not modelled"
            )
            continue
        k = int(hit[0])
        ends = sorted((b[k] * f_lo, b[k] * f_hi))  # b[k] != 0: an infinite end stays infinite, never NaN
        lo[k] += ends[0]
        hi[k] += ends[1]
        if not math.isfinite(f_lo) and not math.isfinite(f_hi):
            notes.append(f"actuator {aname!r} ({via}): {why}")
        parts[k].append(f"MJCF actuator {aname!r} ({via}, {why}, moment arm {b[k]:g})")
    src = ["; ".join(p) if p else "no actuator (passive: tau_z = 0)" for p in parts]
    return lo, hi, src, notes


def _is_fixed_tendon(mj: Any, t: int) -> bool:
    import mujoco

    adr, num = int(mj.tendon_adr[t]), int(mj.tendon_num[t])
    return num > 0 and all(int(mj.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for w in range(adr, adr + num))


def _pin_dof(mj: Any, model: pin.Model, j: int) -> int | None:
    """The Pinocchio velocity index of MuJoCo joint j (a hinge or slide kept in the hand), else None."""
    import mujoco

    if int(mj.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
        return None
    name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j)
    if not name:  # dexmanip.hand.mjcf names an unnamed joint <body>_joint<k>
        b = int(mj.jnt_bodyid[j])
        body = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        name = f"{body}_joint{j - int(mj.body_jntadr[b])}"
    if not model.existJointName(name):
        return None
    return int(model.idx_vs[model.getJointId(name)])


def _force_range(mj: Any, model: pin.Model, a: int, moment: np.ndarray) -> tuple[float, float, str]:
    """[F_lo, F_hi] of actuator a [N or N m, before gear] and how it was found."""
    import mujoco

    lo, hi, why = -np.inf, np.inf, []
    if mj.actuator_forcelimited[a]:
        lo, hi = float(mj.actuator_forcerange[a, 0]), float(mj.actuator_forcerange[a, 1])
        why.append(f"forcerange [{lo:g}, {hi:g}]")
    fixed = int(mj.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
    unbiased = int(mj.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
    if fixed and unbiased and mj.actuator_ctrllimited[a]:
        g = float(mj.actuator_gainprm[a, 0])
        c_lo, c_hi = sorted((g * float(mj.actuator_ctrlrange[a, 0]), g * float(mj.actuator_ctrlrange[a, 1])))
        lo, hi = max(lo, c_lo), min(hi, c_hi)
        why.append(f"gain {g:g} x ctrlrange")
    for iv in np.flatnonzero(moment):
        jid = _mj_joint_of_dof(mj, model, int(iv))
        if jid is not None and mj.jnt_actfrclimited[jid]:
            r_lo, r_hi = float(mj.jnt_actfrcrange[jid, 0]), float(mj.jnt_actfrcrange[jid, 1])
            m = float(moment[iv])
            b_lo, b_hi = sorted((r_lo / m, r_hi / m))
            lo, hi = max(lo, b_lo), min(hi, b_hi)
            why.append(f"actuatorfrcrange of {model.names[_pin_joint_of_dof(model, int(iv))]}")
    if not why:
        why.append("no force range (a position servo's force kp (ctrl - q) is not a limit here)")
    return lo, hi, ", ".join(why)


def _pin_joint_of_dof(model: pin.Model, iv: int) -> int:
    return next(j for j in range(1, model.njoints) if model.idx_vs[j] <= iv < model.idx_vs[j] + model.nvs[j])


def _mj_joint_of_dof(mj: Any, model: pin.Model, iv: int) -> int | None:
    import mujoco

    jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, str(model.names[_pin_joint_of_dof(model, iv)]))
    return None if jid < 0 else int(jid)
