"""The seed paper's S1/S2 results beside dexmanip's, with the erratum that explains each difference.

Nothing is tuned to match a printed number: dexmanip's values come from :func:`dexmanip.analysis.analyze`
on ``models/grasps/paper_s1.yaml`` and ``paper_s2.yaml``. Two extra rows recompute S1 with the paper's
printed formulas (the Jacobian typo E1, the G_i sign E2) to show that they do not explain the printed
magnitudes either (E7).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .analysis import GraspAnalysis, analyze
from .hand.configuration import Configuration
from .io.files import load_grasp
from .manipulability import Form, extrema
from .manipulability.assembly import skew_batch
from .report import fmt_axis, fmt_span
from .resources import models_dir

ERRATA = {
    "E1": "Jacobian typo: entry (1,2) is printed -(l3 c23 + l2 s2) c1; d x / d theta2 is -(l3 s23 + l2 s2) c1.",
    "E2": "Sign of G_i: the printed [[I, -[r x]^T], [0, I]] gives v_i = v_C + r_i x w, wrong for r_i from C to C_i.",
    "E3": "p(alpha + 180, beta) = -p(alpha, beta) and M(p) = M(-p): alpha = 90 and 270 deg are the same "
    "axis, so 'best up, worst down' and the up/down velocity-force trade-off cannot hold.",
    "E4": "'M_Cw = 1/3 constant on the y-z plane' cannot hold for any inverse: a three-fold symmetric "
    "grasp gives diag(a, a, b), constant on that plane only if a = b.",
    "E5": "Force magnitudes: with G_if = I, M_Cf >= 556 m^-2 for any posture of this finger; 8.552e-6 and "
    "5.436e-6 are unreachable.",
    "E6": "Singular inverses: J_i J_i^T (rank 3) and J_iw J_iw^T (rank 2) are not invertible; unreachable "
    "directions get M = 0 and the reachable subspace is reported.",
    "E7": "Velocity magnitudes: under the adopted conventions S1 gives 2.0080e-4 m^2 (printed 4.244e-4); "
    "no combination of the unstated conventions reproduces the printed numbers.",
    "S2": "The printed S2 contact (-r, 0, r/2) lies 2.36 mm outside the sphere; dexmanip uses the "
    "sphere's points at height r/2 on the S1 azimuths, joints by IK.",
}


@dataclass(frozen=True)
class Row:
    """One line of the reproduction table."""

    grasp: str
    quantity: str
    paper: str
    dexmanip: str
    ratio: float | None
    agrees: bool
    erratum: str
    note: str = ""


@dataclass
class Reproduction:
    """The whole comparison: rows plus the numbers behind them."""

    rows: list[Row]
    numbers: dict[str, float] = field(default_factory=dict)

    def markdown(self) -> str:
        """The table in Markdown, followed by the errata it cites."""
        return self.render("markdown")

    def render(self, fmt: str = "table") -> str:
        """The table as aligned text (``table``) or ``markdown``, followed by the errata it cites."""
        from .present import render_records

        markdown = fmt == "markdown"
        records = [
            {
                "grasp": r.grasp,
                "quantity": r.quantity,
                "paper": r.paper,
                "dexmanip": r.dexmanip,
                "ratio (dexmanip / paper)": "" if r.ratio is None else f"{r.ratio:.4g}",
                "same?": "yes" if r.agrees else ("**no**" if markdown else "no"),
                "explained by": "; ".join(x for x in (r.erratum, r.note) if x),
            }
            for r in self.rows
        ]
        title = "The seed paper's results beside dexmanip's"
        out = [f"## {title}" if markdown else title, "", render_records(records, fmt)]
        cited = sorted({e.strip() for r in self.rows for e in r.erratum.split(",") if e.strip() in ERRATA})
        out += ["", "Errata (see shared paper-notes):", ""]
        out += [f"- **{e}** {ERRATA[e]}" if markdown else f"  {e}: {ERRATA[e]}" for e in cited]
        n_diff = sum(not r.agrees for r in self.rows)
        out += ["", f"{n_diff} of {len(self.rows)} rows differ from the paper; each names its erratum."]
        return "\n".join(out)

    def to_dict(self) -> dict[str, object]:
        """Plain JSON-able data."""
        return {"rows": [asdict(r) for r in self.rows], "numbers": self.numbers, "errata": ERRATA}

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON (creating the folder), atomically, over an earlier regular file.

        Raises
        ------
        OutputError
            If ``path`` is not a regular file (a folder, a symlink, a device) or the write fails (a full disk):
            one line naming it, the previous file intact.
        """
        from .errors import OutputError
        from .io.outputs import atomic_write

        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(p, f"cannot create its folder: {exc.strerror or exc}") from None
        atomic_write(p, json.dumps(self.to_dict(), indent=2), force=True)


def _axis_text(axis: np.ndarray, span: np.ndarray | None = None) -> str:
    return fmt_axis(axis) if span is None else fmt_span(span, axis)


def _measured(grasp: str, quantity: str, paper: float, ours: float, erratum: str) -> Row:
    """A printed value beside dexmanip's: both to 5 digits, their ratio, and whether np.isclose (rtol 1e-3) holds."""
    return Row(
        grasp, quantity, f"{paper:.4e}", f"{ours:.4e}", ours / paper, bool(np.isclose(ours, paper, rtol=1e-3)), erratum
    )


def _is_vertical(axis: np.ndarray) -> bool:
    return bool(abs(abs(axis[2]) - 1.0) < 1e-9)


def _velocity_form_variant(result: GraspAnalysis, *, printed_jacobian: bool, printed_sign: bool) -> Form:
    """M_v form of S1 with the paper's printed Jacobian (E1) and/or printed G_i sign (E2)."""
    grasp = result.grasp
    hand = grasp.hand
    q = grasp.q
    conf = grasp.configuration
    n = hand.nv
    blocks = []
    for s, J in zip(result.contacts, result.contact_jacobians, strict=True):
        r = s.p_world - result.p_world_reference
        Jv, Jw = J[:3].copy(), J[3:]
        if printed_jacobian:
            finger = next(f for f in hand.fingers if f.tip_frame == s.contact.link)
            t1, t2, t3 = q[list(finger.idx_q)]
            l2, l3 = _link_lengths(conf, finger.name)
            R = conf.placement(f"{finger.name}_base").rotation
            Jb = R.T @ Jv[:, list(finger.idx_v)]
            Jb[0, 1] = -(l3 * np.cos(t2 + t3) + l2 * np.sin(t2)) * np.cos(t1)
            Jv[:, list(finger.idx_v)] = R @ Jb
        sign = -1.0 if printed_sign else 1.0
        blocks.append(Jv + sign * skew_batch(r) @ Jw)
    return Form.from_constraints(np.vstack(blocks).reshape(-1, n), np.vstack([np.eye(3)] * len(blocks)))


def _link_lengths(conf: Configuration, finger: str) -> tuple[float, float]:
    p2 = conf.position(f"{finger}_link2")
    p3 = conf.position(f"{finger}_link3")
    tip = conf.position(f"{finger}_tip")
    return float(np.linalg.norm(p3 - p2)), float(np.linalg.norm(tip - p3))


def reproduce_paper(grasp_dir: str | Path | None = None) -> Reproduction:
    """Analyse S1 and S2 and lay the paper's printed results beside dexmanip's."""
    folder = Path(grasp_dir) if grasp_dir is not None else models_dir() / "grasps"
    s1 = analyze(load_grasp(folder / "paper_s1.yaml"))
    s2 = analyze(load_grasp(folder / "paper_s2.yaml"))
    rows: list[Row] = []
    nums: dict[str, float] = {}

    for label, res, paper_v, paper_f in (("S1", s1, 4.244e-4, 8.552e-6), ("S2", s2, 4.435e-5, 5.436e-6)):
        v, f = res.velocity.extrema, res.force.extrema
        nums[f"{label}_Mv_max"] = v.max
        nums[f"{label}_Mf_max"] = f.max
        nums[f"{label}_Mv_min"] = v.min
        nums[f"{label}_Mf_min"] = f.min
        same_axis = _is_vertical(f.max_axis) and _is_vertical(v.max_axis)
        rows += [
            _measured(label, "max M_Cv [m^2]", paper_v, v.max, "E7" if label == "S1" else "E7, S2"),
            Row(
                label,
                "best velocity axis",
                "alpha = 90 deg (vertical up)",
                _axis_text(v.max_axis),
                None,
                _is_vertical(v.max_axis),
                "" if _is_vertical(v.max_axis) else "E7",
                "same axis" if _is_vertical(v.max_axis) else "",
            ),
            Row(
                label,
                "worst velocity direction",
                "alpha = 270 deg (vertical down)",
                f"{v.min:.4e} m^2 on {_axis_text(v.min_axis, v.min_span)}; alpha = 270 is the best axis again",
                None,
                False,
                "E3",
            ),
            _measured(label, "max M_Cf [m^-2]", paper_f, f.max, "E5"),
            Row(
                label,
                "best force axis",
                "alpha = 270 deg (vertical down), the worst for velocity",
                _axis_text(f.max_axis) + ("; also the best velocity axis" if same_axis else ""),
                None,
                False,
                "E3",
                "no up/down trade-off" if same_axis else "",
            ),
        ]

    # angular metric of S1 on the y-z plane
    ang = s1.angular
    nums["S1_Mw_z"] = float(ang(np.array([0.0, 0.0, 1.0])))
    nums["S1_Mw_y"] = float(ang(np.array([0.0, 1.0, 0.0])))
    nums["S1_Mw_reachable_dim"] = float(ang.extrema.reachable_dim)
    P = sum(np.linalg.pinv(J[3:] @ J[3:].T) for J in s1.contact_jacobians)
    ks = np.array([[0.0, np.cos(t), np.sin(t)] for t in np.linspace(0, np.pi, 181)])
    pinv_vals = 1.0 / np.einsum("ij,jk,ik->i", ks, P, ks)
    nums["S1_Mw_plain_pinv_min_yz"] = float(pinv_vals.min())
    nums["S1_Mw_plain_pinv_max_yz"] = float(pinv_vals.max())
    rows.append(
        Row(
            "S1",
            "M_Cw on the y-z plane",
            "1/3, constant",
            f"{nums['S1_Mw_z']:.4g} on +-z, 0 on every other axis (reachable subspace "
            f"{ang.extrema.reachable_dim}-D); a plain pseudo-inverse would give "
            f"{pinv_vals.min():.4g} .. {pinv_vals.max():.4g}",
            None,
            False,
            "E4, E6",
        )
    )
    # the paper's S1/S2 contrast
    paper_ratio = 4.244e-4 / 4.435e-5
    ours_ratio = s1.velocity.extrema.max / s2.velocity.extrema.max
    nums["S1_over_S2_Mv_max"] = ours_ratio
    rows.append(
        Row(
            "S1 vs S2",
            "max M_Cv(S1) / max M_Cv(S2)",
            f"{paper_ratio:.3g} ('an order of magnitude')",
            f"{ours_ratio:.4g}",
            ours_ratio / paper_ratio,
            bool(np.isclose(ours_ratio, paper_ratio, rtol=1e-2)),
            "E7, S2",
        )
    )
    # the printed S2 contact is off the sphere
    r = s1.grasp.obj.radius
    off = float(np.linalg.norm([-r, 0.0, r / 2]) - r)
    nums["S2_printed_contact_off_surface_m"] = off
    rows.append(
        Row(
            "S2",
            "printed contact (-r, 0, r/2)",
            "on the sphere",
            f"{off * 1e3:.3f} mm outside the sphere; dexmanip uses (-r cos30, 0, r/2)",
            None,
            False,
            "S2",
        )
    )
    # what the printed formulas would give
    for key, label, jacobian, sign, err in (
        ("S1_Mv_max_printed_jacobian", "max M_Cv with the printed Jacobian", True, False, "E1"),
        ("S1_Mv_max_printed_sign", "max M_Cv with the printed G_i sign", False, True, "E2"),
    ):
        ex = extrema(_velocity_form_variant(s1, printed_jacobian=jacobian, printed_sign=sign))
        nums[key] = ex.max
        rows.append(
            Row(
                "S1",
                label,
                "4.244e-04",
                f"{ex.max:.4e} on {_axis_text(ex.max_axis)}",
                ex.max / 4.244e-4,
                bool(np.isclose(ex.max, 4.244e-4, rtol=1e-3)),
                f"{err}, E7",
                "the printed formula does not give the printed number either",
            )
        )
    return Reproduction(rows=rows, numbers=nums)
