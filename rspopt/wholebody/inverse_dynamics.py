"""Inverse dynamics of the whole body with Pinocchio's RNEA and measured or simulated contacts.

Given a motion (q, v, a; :func:`rspopt.wholebody.kinematics.differentiate_motion` makes one from inverse
kinematics) and the contact wrenches (force plates' force, centre of pressure and free moment for
measured trials; the SLIP's leg force at its COP for simulated ones), :func:`inverse_dynamics`
returns

* every joint's generalized force (the three y-x-z components of a ball joint, the knee's one),
* the internal moment vector at each joint, so the **bending moment along the blade** is the
  moment about the blade's lateral axis at each blade joint,
* the **residual wrench at the floating base**: what the world would have to apply to the pelvis,
  on top of gravity and the given contacts, to produce the motion. Zero for dynamically
  consistent data; biomechanists report it as % of body weight.

:func:`ground_wrench_from_motion` is the inverse problem: the one ground wrench (force, COP on
the floor, free moment) that makes a motion dynamically consistent (Newton-Euler for the whole
body). A digital-twin generator uses it to write force plates that agree with the markers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pinocchio as pin

from ..accounting import timed
from ..errors import InputError
from ..params import GRAVITY_M_PER_S2
from .human import HumanModel
from .kinematics import Motion, _cross3

__all__ = [
    "ExternalWrench",
    "InverseDynamicsResult",
    "contact_bodies",
    "ground_wrench_from_motion",
    "inverse_dynamics",
    "slip_contact",
]


def contact_bodies(human: HumanModel, leg: str) -> tuple[str, ...]:
    """Bodies that can touch the ground on one leg.

    Parameters
    ----------
    human:
        The model.
    leg:
        ``"left"``, ``"right"``, ``"prosthetic"`` or ``"intact"``.

    Returns
    -------
    The foot and toes of an intact leg, the blade segments of the prosthetic one.
    """
    side = {"left": "l", "right": "r"}.get(leg)
    if leg in ("prosthetic", "intact"):
        if human.prosthesis is None:
            raise InputError("the able-bodied model has no prosthetic or intact leg; use left/right", field="leg", value=leg)
        p = human.prosthetic_prefix
        side = p if leg == "prosthetic" else ("l" if p == "r" else "r")
    if side is None:
        raise InputError('must be "left", "right", "prosthetic" or "intact"', field="leg", value=leg)
    return tuple(b for b in human.contact_lines if b.startswith(f"{side}_"))


@dataclass(frozen=True)
class ExternalWrench:
    """A contact wrench over a trial, in the lab frame.

    Attributes
    ----------
    force_n:
        ``(n, 3)`` force on the body, N. Rows with NaN or a force below ``threshold_n`` in
        magnitude are no contact (flight, unloaded plate).
    point_m:
        ``(n, 3)`` point of application (centre of pressure), m.
    bodies:
        Candidate bodies (see :func:`contact_bodies`); in each frame the force is put on the one
        whose contact line (sole, blade segment chord) lies nearest to the point, so that the
        internal moments distal to the contact are right.
    free_moment_n_m:
        ``(n, 3)`` free moment (a couple), N m; ``None`` for none.
    label:
        Name for reports (``"plate 3"``, ``"SLIP prosthetic"``).
    threshold_n:
        Force magnitude below which a frame counts as no contact, N.
    """

    force_n: np.ndarray
    point_m: np.ndarray
    bodies: tuple[str, ...]
    free_moment_n_m: np.ndarray | None = None
    label: str = "contact"
    threshold_n: float = 1e-9

    def __post_init__(self) -> None:
        force = np.atleast_2d(np.asarray(self.force_n, dtype=float))
        point = np.atleast_2d(np.asarray(self.point_m, dtype=float))
        if force.shape[1:] != (3,) or point.shape != force.shape:
            raise InputError("force and point must both be (n, 3)", field=f"{self.label}.force_n", value=(force.shape, point.shape))
        moment = np.zeros_like(force) if self.free_moment_n_m is None else np.atleast_2d(np.asarray(self.free_moment_n_m, float))
        if moment.shape != force.shape:
            raise InputError("free moment must be (n, 3) like the force", field=f"{self.label}.free_moment_n_m", value=moment.shape)
        if not self.bodies:
            raise InputError("needs at least one candidate body", field=f"{self.label}.bodies")
        object.__setattr__(self, "force_n", force)
        object.__setattr__(self, "point_m", point)
        object.__setattr__(self, "free_moment_n_m", moment)
        object.__setattr__(self, "bodies", tuple(self.bodies))

    def active(self) -> np.ndarray:
        """(n,) whether the contact carries load in each frame."""
        ok = np.all(np.isfinite(self.force_n), axis=1) & np.all(np.isfinite(self.point_m), axis=1)
        mag = np.linalg.norm(np.where(np.isfinite(self.force_n), self.force_n, 0.0), axis=1)
        return ok & (mag > self.threshold_n)


def slip_contact(
    human: HumanModel,
    leg: str,
    com_m: np.ndarray,
    cop_m: np.ndarray,
    force_n: np.ndarray,
    *,
    lateral_m: float | None = None,
    label: str | None = None,
) -> ExternalWrench:
    """The SLIP's leg force as a contact wrench on the whole-body model (simulated trials).

    The SLIP pushes along its leg: the force on the body is ``F (P_COP - P_COM) / L`` (the
    paper's stance equations, F < 0 in compression), applied at the COP; no free moment.

    Parameters
    ----------
    human:
        The model.
    leg:
        Which leg is in stance (see :func:`contact_bodies`).
    com_m, cop_m:
        ``(n, 2)`` SLIP COM and COP in the sagittal plane (x forward, y up = lab x, y), m.
    force_n:
        ``(n,)`` signed leg force F of the SLIP, N; frames with F >= 0 or NaN carry no load
        (flight, or the other leg's stance).
    lateral_m:
        Lab z of the COP, m; default the leg's hip joint centre's in the neutral pose.
    label:
        Name of the wrench (default ``"SLIP <leg>"``).
    """
    com, cop = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (com_m, cop_m))
    f = np.asarray(force_n, dtype=float).reshape(-1)
    if com.shape != (len(f), 2) or cop.shape != (len(f), 2):
        raise InputError(f"COM and COP must be ({len(f)}, 2) like the force", field="slip.com_m", value=(com.shape, cop.shape))
    bodies = contact_bodies(human, leg)
    if lateral_m is None:
        hip = next(b for b in human.bones if b.joint == f"{bodies[0][0]}_hip")
        lateral_m = -float(hip.origin_m[1])  # model y (left) is lab -z
    leg_vec = cop - com
    length = np.linalg.norm(leg_vec, axis=1)
    loaded = np.isfinite(f) & (f < 0) & (length > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        planar = np.where(loaded[:, None], f[:, None] * leg_vec / length[:, None], np.nan)
    force = np.column_stack([planar, np.where(loaded, 0.0, np.nan)])
    point = np.column_stack([cop, np.full(len(f), lateral_m)])
    return ExternalWrench(force, point, bodies, None, label=label or f"SLIP {leg}")


@dataclass(frozen=True)
class InverseDynamicsResult:
    """Joint torques, internal moments and the floating-base residual along a trial.

    Attributes
    ----------
    tau:
        ``(n, nv)`` generalized forces from RNEA with the contacts; the first six are the
        residual wrench at the pelvis in the pelvis frame (force N, moment N m).
    joint_wrench:
        ``(n, njoints, 6)`` spatial force (force, moment about the joint centre) that each
        Pinocchio joint transmits from the parent to the child's subtree, in the child's joint
        frame (for a ball joint, its ``_z`` joint's frame = the distal bone's frame), N and N m.
    residual_force_n:
        ``(n, 3)`` residual force at the floating base, lab axes, N.
    residual_moment_n_m:
        ``(n, 3)`` residual moment about the whole-body COM, lab axes, N m.
    weight_n:
        Body weight m g, N.
    contact_body:
        ``{label: (n,) body names}`` where each contact was applied ("" when unloaded).
    blade_bending_moment_n_m:
        ``(n, n_blade_joints)`` internal moment about the blade's lateral (y) axis at each blade
        joint, top first, exerted by the proximal part on the distal part; empty for the
        able-bodied model.
    blade_joint_arc_m:
        Arc length of each blade joint from the blade's top, m.
    """

    tau: np.ndarray
    joint_wrench: np.ndarray
    residual_force_n: np.ndarray
    residual_moment_n_m: np.ndarray
    weight_n: float
    contact_body: dict[str, np.ndarray]
    blade_bending_moment_n_m: np.ndarray
    blade_joint_arc_m: tuple[float, ...]
    _human: HumanModel = field(repr=False, compare=False)

    @property
    def residual_force_pct_bw(self) -> np.ndarray:
        """(n,) magnitude of the residual force, % of body weight."""
        return 100.0 * np.linalg.norm(self.residual_force_n, axis=1) / self.weight_n

    def torque(self, joint: str) -> np.ndarray:
        """(n, k) generalized forces of a joint (ball: about the parent's y, then x, then z axes), N m."""
        return self.tau[:, self._human.v_index(joint)]

    def hip_torque(self, leg: str) -> np.ndarray:
        """(n, 3) hip torques of ``"left"``, ``"right"``, ``"prosthetic"`` or ``"intact"``, N m.

        Column 0 is about the pelvis' y (medio-lateral) axis: positive is a hip *extensor*
        moment (it turns the thigh's distal end backwards); columns 1, 2 the x and z components.
        """
        prefix = _side_prefix(self._human, leg)
        return self.torque(f"{prefix}_hip")

    def joint_moment(self, joint: str) -> np.ndarray:
        """(n, 3) internal moment at a joint centre, in the distal bone's frame, N m."""
        return self.joint_wrench[:, self._human.wrench_joint_id(joint), 3:]


def _side_prefix(human: HumanModel, leg: str) -> str:
    if leg in ("left", "right"):
        return leg[0]
    if leg in ("prosthetic", "intact") and human.prosthesis is not None:
        p = human.prosthetic_prefix
        return p if leg == "prosthetic" else ("l" if p == "r" else "r")
    raise InputError('must be "left", "right" (or "prosthetic"/"intact" for an amputee)', field="leg", value=leg)


def _body_joint(human: HumanModel, body: str) -> int:
    bone = human.bone(body)
    if bone.parent is None:
        return human.model.getJointId("root_joint")
    return human.wrench_joint_id(bone.joint)


def _nearest_body(data: pin.Data, lines: Sequence[tuple[int, np.ndarray, np.ndarray]], point: np.ndarray,
                  candidates: Sequence[int] | None = None) -> int:
    """Index of the contact line nearest to ``point`` (lines: joint id, local p0, local p1), of
    ``candidates`` (indices into ``lines``, in order; default all)."""
    best, best_d = 0 if candidates is None else candidates[0], np.inf
    oMi = data.oMi  # once: each ``data.oMi`` builds a new view, and indexing a fresh one is slow
    for i in range(len(lines)) if candidates is None else candidates:
        jid, p0, p1 = lines[i]
        m = oMi[jid]
        a, b = m.act(p0), m.act(p1)
        ab = b - a
        t = np.clip(np.dot(point - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
        d = np.linalg.norm(point - (a + t * ab))
        if d < best_d:
            best, best_d = i, d
    return best


class _ContactLines:
    """One wrench's candidate contact lines, for :func:`_nearest_body` on all of them and all
    frames at once."""

    def __init__(self, lines: Sequence[tuple[int, np.ndarray, np.ndarray]]) -> None:
        self.lines = lines
        self.joints = [int(jid) for jid, _, _ in lines]
        self.p0 = np.array([p0 for _, p0, _ in lines])
        self.p1 = np.array([p1 for _, _, p1 in lines])

    def nearest(self, placements: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, dict[int, list[int]]]:
        """:func:`_nearest_body` at every frame, vectorised over frames and lines.

        ``placements`` is ``(n, n_lines, 4, 4)``: each line's joint placement at each frame;
        ``points`` is ``(n, 3)``. Returns the pick per frame, -1 where two lines are nearly as
        near (a point beyond the shared end of two segments is exactly as near to both), with
        those frames' near-tied lines: there the scalar loop decides, so that the pick is the
        loop's to the last bit (none listed: a NaN point, the loop over all lines).
        """
        rot, trans = placements[:, :, :3, :3], placements[:, :, :3, 3]
        a = np.einsum("klij,lj->kli", rot, self.p0) + trans
        ab = np.einsum("klij,lj->kli", rot, self.p1) + trans - a
        rel = points[:, None, :] - a
        t = np.clip(np.sum(rel * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-18), 0.0, 1.0)
        d = np.sqrt(np.sum((points[:, None, :] - (a + t[:, :, None] * ab)) ** 2, axis=2))
        with np.errstate(invalid="ignore"):
            near = d <= d.min(axis=1, keepdims=True) * (1.0 + 1e-9) + 1e-18
        single = near.sum(axis=1) == 1
        picks = np.where(single, np.argmax(near, axis=1), -1)
        ties = {int(k): np.flatnonzero(near[k]).tolist() for k in np.flatnonzero(~single)}
        return picks, ties


def _motion_arrays(human: HumanModel, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    model = human.model
    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    if q.shape[1] != model.nq or v.shape[1] != model.nv or a.shape[1] != model.nv or not len(q) == len(v) == len(a):
        raise InputError(f"q, v, a must be (n, {model.nq}), (n, {model.nv}), (n, {model.nv})", field="motion")
    return q, v, a


@timed("processing")  # Newton-Euler over the reconstructed motion, in the run's accounting
def inverse_dynamics(
    human: HumanModel,
    motion: Motion,
    wrenches: Sequence[ExternalWrench] = (),
) -> InverseDynamicsResult:
    """Joint torques and the floating-base residual of a motion under contact wrenches.

    Parameters
    ----------
    human:
        The model.
    motion:
        q, v, a (a :class:`rspopt.wholebody.kinematics.Motion`).
    wrenches:
        Contacts (each ``(n, 3)`` over the same frames as the motion).

    Examples
    --------
    >>> from rspopt.params import paper_subject
    >>> from rspopt.wholebody.human import build_human
    >>> from rspopt.wholebody.kinematics import synthetic_motion
    >>> human = build_human(paper_subject())
    >>> motion = synthetic_motion(human, np.linspace(0, 0.1, 5))
    >>> force, cop, free = ground_wrench_from_motion(human, motion)
    >>> contact = ExternalWrench(force, cop, contact_bodies(human, "intact"), free)
    >>> result = inverse_dynamics(human, motion, [contact])
    >>> bool(result.residual_force_pct_bw.max() < 1e-6)
    True
    """
    model = human.model
    q, v, a = _motion_arrays(human, motion.q, motion.v, motion.a)
    n = len(q)
    for w in wrenches:
        if len(w.force_n) != n:
            raise InputError(f"has {len(w.force_n)} frames, the motion {n}", field=f"{w.label}.force_n")
    data = model.createData()
    lines = {}
    for w in wrenches:
        lines[w.label] = [(_body_joint(human, b), np.array(human.contact_lines[b][0]), np.array(human.contact_lines[b][1]))
                          if b in human.contact_lines else (_body_joint(human, b), np.zeros(3), np.zeros(3))
                          for b in w.bodies]
    nearest = {label: _ContactLines(ls) for label, ls in lines.items()}
    active = {w.label: w.active() for w in wrenches}
    contact_body = {w.label: np.full(n, "", dtype=object) for w in wrenches}
    tau = np.empty((n, model.nv))
    wrench = np.empty((n, model.njoints, 6))
    res_f = np.empty((n, 3))
    res_m = np.empty((n, 3))
    root = model.getJointId("root_joint")
    no_force = pin.StdVec_Force()
    for _ in range(model.njoints):
        no_force.append(pin.Force.Zero())
    # Each wrench's contact body at every loaded frame, from the candidate joints' placements
    # gathered in one pass (per frame and wrench, the small array operations of the pick were
    # half of the inverse dynamics' time).
    joints = sorted({j for c in nearest.values() for j in c.joints})
    loaded = np.flatnonzero(np.any([active[w.label] for w in wrenches], axis=0)) if wrenches else np.empty(0, int)
    placements = np.empty((n, len(joints), 4, 4))
    for k in loaded:
        pin.forwardKinematics(model, data, q[k])
        oMi = data.oMi
        placements[k] = [oMi[j].homogeneous for j in joints]
    picks, ties = {}, {}
    for w in wrenches:
        on = np.flatnonzero(active[w.label])
        c = nearest[w.label]
        picked, tied = c.nearest(placements[on][:, [joints.index(j) for j in c.joints]], w.point_m[on])
        picks[w.label] = np.full(n, -1)
        picks[w.label][on] = picked
        ties[w.label] = {int(on[i]): cand for i, cand in tied.items()}
    for k in range(n):
        pin.forwardKinematics(model, data, q[k])
        fext = no_force.copy()  # a copy of the zero forces: cheaper than building the vector per frame
        for w in wrenches:
            if not active[w.label][k]:
                continue
            pick = int(picks[w.label][k])
            if pick < 0:
                pick = _nearest_body(data, lines[w.label], w.point_m[k], ties[w.label][k] or None)
            jid = lines[w.label][pick][0]
            contact_body[w.label][k] = w.bodies[pick]
            f = w.force_n[k]
            # The wrench about the lab origin, then into the joint's frame (RNEA's fext convention).
            world = pin.Force(f, _cross3(w.point_m[k], f) + w.free_moment_n_m[k])
            fext[jid] = fext[jid] + data.oMi[jid].actInv(world)
        tau[k] = pin.rnea(model, data, q[k], v[k], a[k], fext)
        wrench[k] = [f.vector for f in data.f]  # iterate over one view of data.f, not one per joint
        base = data.oMi[root].act(pin.Force(tau[k, :6]))
        com = pin.centerOfMass(model, data, q[k], False)
        res_f[k] = base.linear
        res_m[k] = base.angular - _cross3(com, base.linear)
    blade_ids = [human.wrench_joint_id(j) for j in human.blade_joints]
    bending = wrench[:, blade_ids, 4] if blade_ids else np.empty((n, 0))
    return InverseDynamicsResult(tau, wrench, res_f, res_m, human.total_mass_kg * GRAVITY_M_PER_S2,
                                 contact_body, bending, human.blade_joint_arc_m, human)


def ground_wrench_from_motion(
    human: HumanModel,
    motion: Motion,
    *,
    ground_height_m: float = 0.0,
    min_vertical_force_n: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The single ground wrench that makes a motion obey Newton-Euler for the whole body.

    Force F = dp/dt - m g; the centre of pressure (on the floor, lab y = ``ground_height_m``)
    and a vertical (lab y) free moment are chosen so that the moment about the COM equals the
    rate of change of the centroidal angular momentum.

    Returns
    -------
    force_n, cop_m, free_moment_n_m:
        ``(n, 3)`` each, lab frame. Where the vertical force is below ``min_vertical_force_n``
        (the body is not supported: flight) the COP and free moment are NaN.
    """
    model = human.model
    q, v, a = _motion_arrays(human, motion.q, motion.v, motion.a)
    data = model.createData()
    n = len(q)
    force, cop, free = np.empty((n, 3)), np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    mg = human.total_mass_kg * np.array([0.0, -GRAVITY_M_PER_S2, 0.0])
    for k in range(n):
        pin.computeCentroidalMomentumTimeVariation(model, data, q[k], v[k], a[k])
        c = data.com[0]
        dh = data.dhg
        f = dh.linear - mg
        m = dh.angular
        force[k] = f
        if f[1] < min_vertical_force_n:
            continue
        # r = COP - COM with r_y fixed by the floor: solve m = r x F + (0, tau, 0) for r_x, r_z, tau.
        ry = ground_height_m - c[1]
        rz = (ry * f[2] - m[0]) / f[1]
        rx = (m[2] + ry * f[0]) / f[1]
        cop[k] = c + [rx, ry, rz]
        free[k] = [0.0, m[1] - (rz * f[0] - rx * f[2]), 0.0]
    return force, cop, free
