"""Inverse kinematics, smoothing differentiation and whole-body kinematic quantities.

* :func:`solve_ik`: joint angles from marker trajectories, one weighted least-squares problem per
  frame solved by Levenberg-Marquardt on the marker residual, warm-started from the previous
  frame. Each frame's iterations run compiled (Numba: the model's kinematic tree as arrays, its
  forward kinematics and Jacobians equal to Pinocchio's to round-off, and the Gauss-Newton
  system factorised along the tree); the marker residual (RMS, mm) is reported per frame.
* :func:`differentiate_motion`: q(t) -> smoothed q, v, a (zero-lag Butterworth, then central
  differences) in Pinocchio's conventions (free-flyer velocity in the pelvis frame).
* :func:`body_trajectory`: q, v, a -> markers, COM position / velocity / acceleration and
  centroidal momentum and its rate: what a digital-twin generator needs from a motion;
  :func:`align_com` moves a motion's pelvis so that its COM follows a prescribed (SLIP) path.
* :func:`synthetic_motion`: a smooth whole-body motion with exact derivatives (tests, benchmarks).

(About 700 lines, on purpose: the four parts are one chain, markers -> q -> (q, v, a) -> COM and
momentum, sharing :class:`MarkerKinematics` and :class:`Motion`; the signal processing itself is
:mod:`rspopt.signal`.)
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
import pinocchio as pin

try:  # threadpoolctl is a requested dependency; without it IK still runs, slower under load
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - depends on the environment
    def threadpool_limits(limits: int, user_api: str) -> contextlib.AbstractContextManager:
        return contextlib.nullcontext()

from ..accounting import timed
from ..errors import InputError, SolverFailure
from ..signal import butterworth, savgol_derivative
from .human import LAB_FROM_MODEL, HumanModel

__all__ = [
    "BodyTrajectory",
    "align_com",
    "IKResult",
    "IKSettings",
    "Motion",
    "MarkerKinematics",
    "body_trajectory",
    "differentiate_motion",
    "differentiate_samples",
    "solve_ik",
    "synthetic_motion",
]

_PELVIS_MARKERS = ("RASI", "LASI", "RPSI", "LPSI", "SACR")


@dataclass(frozen=True)
class IKSettings:
    """Options of :func:`solve_ik`.

    Attributes
    ----------
    max_iterations:
        Levenberg-Marquardt iterations per frame (the first frame gets 10x as many).
    step_tolerance:
        Converged when the step's norm falls below this (rad or m).
    cost_tolerance:
        Also converged when a step lowers the weighted squared residual by less than this
        fraction of it.
    damping:
        Initial Levenberg-Marquardt damping, m^2 (tiny: it only steadies poorly observed axes,
        such as the spin of a toe about its one marker, at their warm-start value).
    max_rms_mm:
        A converged frame with a larger residual is still flagged as not converged.
    """

    max_iterations: int = 30
    step_tolerance: float = 1e-7
    damping: float = 1e-8
    cost_tolerance: float = 1e-9
    max_rms_mm: float = 50.0


@dataclass(frozen=True)
class IKResult:
    """Joint angles fitted to markers, with the per-frame fit quality.

    Attributes
    ----------
    q:
        ``(n_frames, nq)`` configurations (Pinocchio order; free-flyer quaternion x, y, z, w).
    rms_mm:
        ``(n_frames,)`` RMS marker residual over the markers seen in each frame, mm.
    max_mm:
        ``(n_frames,)`` largest marker residual in each frame, mm.
    marker_rms_mm:
        ``(n_markers,)`` RMS residual of each marker over the trial, mm.
    iterations:
        ``(n_frames,)`` Levenberg-Marquardt iterations used.
    converged:
        ``(n_frames,)`` whether the step tolerance was reached with rms <= ``max_rms_mm``.
    marker_names:
        Marker order of ``marker_rms_mm``.
    elapsed_s:
        Wall time of the solve, s.
    """

    q: np.ndarray
    rms_mm: np.ndarray
    max_mm: np.ndarray
    marker_rms_mm: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    marker_names: tuple[str, ...]
    elapsed_s: float

    @property
    def success(self) -> bool:
        """Whether every frame converged."""
        return bool(np.all(self.converged))

    def require_success(self) -> "IKResult":
        """Self, or :class:`SolverFailure` naming the frames that did not converge."""
        if not self.success:
            bad = np.flatnonzero(~self.converged)
            raise SolverFailure(
                "not_converged",
                f"inverse kinematics did not converge in {len(bad)} of {len(self.converged)} frames "
                f"(first: frame {bad[0]}, rms {self.rms_mm[bad[0]]:.2f} mm)",
            )
        return self


class MarkerKinematics:
    """Marker positions and their Jacobians for one model, vectorised over the markers.

    Built once per model; holds a Pinocchio ``Data`` (scratch), so use one instance per thread.

    Parameters
    ----------
    human:
        The model.
    """

    def __init__(self, human: HumanModel) -> None:
        model = human.model
        self.human = human
        self.model = model
        self.data = model.createData()
        frames = [model.frames[int(f)] for f in human.marker_frame_ids()]
        self.parent = np.array([f.parentJoint for f in frames], dtype=int)
        self.joints = np.unique(self.parent)
        self.slot = np.searchsorted(self.joints, self.parent)
        self.local = np.array([f.placement.translation for f in frames])
        # Columns of v that move each marker: the joints on the path from the root to its body.
        support = np.zeros((model.njoints, model.nv), dtype=bool)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            support[j] = support[model.parents[j]]
            support[j, joint.idx_v : joint.idx_v + joint.nv] = True
        self.mask = support[self.parent].astype(float)
        self._joint_ids = [int(j) for j in self.joints]

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(n_markers, 3) lab positions at ``q`` (runs forward kinematics), m."""
        pin.forwardKinematics(self.model, self.data, q)
        return self._positions()

    def _positions(self) -> np.ndarray:
        # One 4x4 placement per joint: each access to ``data.oMi`` builds a Python object, and
        # reading rotation and translation separately doubled what IK spent here.
        oMi = self.data.oMi
        placement = np.array([oMi[j].homogeneous for j in self._joint_ids])[self.slot]
        return np.einsum("mij,mj->mi", placement[:, :3, :3], self.local) + placement[:, :3, 3]

    def positions_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n_markers, 3) and translational Jacobians (n_markers, 3, nv) at ``q``.

        ``J[k] @ v`` is marker k's velocity in the lab frame for the generalized velocity v.
        """
        jac = pin.computeJointJacobians(self.model, self.data, q)  # also runs forward kinematics
        p = self._positions()
        out = np.empty((len(p), 3, self.model.nv))
        _marker_jacobians(p, jac, self.mask, out)
        return p, out


@numba.njit(cache=True)
def _marker_jacobians(p: np.ndarray, jac: np.ndarray, mask: np.ndarray, out: np.ndarray) -> None:
    """``out[k] = (lin - p[k] x ang) * mask[k]`` for the world-frame joint Jacobian ``jac = (lin, ang)``.

    Velocity of a point p fixed on a body: v_lin(origin) + omega x p, with the world-frame
    spatial Jacobian; the mask keeps only the joints that carry the marker. Compiled, with the
    products and differences of ``np.cross`` in its order (the same bits): in NumPy the
    temporaries of this step were a third of IK's time.
    """
    for k in range(p.shape[0]):
        px, py, pz = p[k, 0], p[k, 1], p[k, 2]
        for c in range(jac.shape[1]):
            m = mask[k, c]
            out[k, 0, c] = (jac[0, c] - (py * jac[5, c] - pz * jac[4, c])) * m
            out[k, 1, c] = (jac[1, c] - (pz * jac[3, c] - px * jac[5, c])) * m
            out[k, 2, c] = (jac[2, c] - (px * jac[4, c] - py * jac[3, c])) * m


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors with the same products and differences (so the same bits),
    without its broadcasting overhead (tens of thousands of calls per trial)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _marker_array(human: HumanModel, markers_m: np.ndarray, labels: Sequence[str] | None, source: str | None) -> np.ndarray:
    markers_m = np.asarray(markers_m, dtype=float)
    if markers_m.ndim != 3 or markers_m.shape[2] != 3:
        raise InputError("marker array must have shape (n_frames, n_markers, 3)", file=source, field="markers", value=markers_m.shape)
    if labels is None:
        if markers_m.shape[1] != len(human.markers):
            raise InputError(
                f"without labels the array must have the model's {len(human.markers)} markers in order",
                file=source, field="markers", value=markers_m.shape)
        return markers_m
    if len(labels) != markers_m.shape[1]:
        raise InputError(f"{len(labels)} labels for {markers_m.shape[1]} marker columns", file=source, field="labels")
    return markers_m[:, human.markers.order_of(labels, source=source), :]


def _kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation taking points ``src`` onto ``dst`` (least squares)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


def _initial_guess(human: HumanModel, kin: MarkerKinematics, frame: np.ndarray) -> np.ndarray:
    """Neutral pose moved rigidly onto the pelvis markers of the first frame."""
    q = human.neutral_configuration()
    model_p = kin.positions(q)
    idx = [human.markers.index(n) for n in _PELVIS_MARKERS]
    seen = [i for i in idx if np.all(np.isfinite(frame[i]))]
    if len(seen) >= 3:
        rot, trans = _kabsch(model_p[seen], frame[seen])
    else:
        ok = np.all(np.isfinite(frame), axis=1)
        rot, trans = np.eye(3), frame[ok].mean(0) - model_p[ok].mean(0)
    q[:3] = rot @ q[:3] + trans
    q[3:7] = pin.Quaternion(rot @ pin.Quaternion(q[3:7]).matrix()).normalized().coeffs()
    return q


@timed("solver")  # a Levenberg-Marquardt solve per frame, in the run's accounting
def solve_ik(
    human: HumanModel,
    markers_m: np.ndarray,
    *,
    labels: Sequence[str] | None = None,
    weights: np.ndarray | None = None,
    q0: np.ndarray | None = None,
    settings: IKSettings | None = None,
    source: str | None = None,
) -> IKResult:
    """Joint angles that best fit the markers, frame by frame.

    Minimises ``sum_k w_k |p_k(q) - m_k|^2`` over q for each frame by Levenberg-Marquardt steps
    ``q <- q (+) dq`` on the configuration manifold (``pin.integrate``), with the markers'
    analytic Jacobians, starting from the previous frame's solution. Markers that are NaN in a
    frame (occluded) are left out of that frame. The iterations are compiled
    (:func:`_fit_frame_compiled`): a Python loop with Pinocchio's Jacobians took 2-3 ms per
    frame, most of it in building small arrays, and gives the same iterates to round-off
    (``tests/test_kinematics.py`` compares them frame by frame on recorded markers).

    Parameters
    ----------
    human:
        The model whose marker set the data follow.
    markers_m:
        ``(n_frames, n_markers, 3)`` marker positions in the lab frame, m.
    labels:
        Labels of the columns of ``markers_m`` (e.g. from a C3D). Every model marker must be
        present; extra labels are ignored. Without labels the columns must be the model's
        marker set in order.
    weights:
        ``(n_model_markers,)`` non-negative weights (default 1).
    q0:
        Starting configuration for the first frame (default: neutral pose fitted rigidly to the
        pelvis markers).
    settings:
        Iteration options.
    source:
        File name for error messages.

    Raises
    ------
    InputError
        If model markers are missing from ``labels`` (all of them are named), or shapes are wrong.
    """
    settings = IKSettings() if settings is None else settings
    start = time.perf_counter()
    data = _marker_array(human, markers_m, labels, source)
    n_frames, n_markers = data.shape[:2]
    w = np.ones(n_markers) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (n_markers,) or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise InputError(f"weights must be {n_markers} finite values >= 0", field="weights")
    kin = MarkerKinematics(human)
    tree = _Tree(human).args()
    q = _initial_guess(human, kin, data[0]) if q0 is None else np.asarray(q0, float).copy()
    qs = np.empty((n_frames, human.model.nq))
    rms = np.empty(n_frames)
    worst = np.empty(n_frames)
    iters = np.zeros(n_frames, dtype=int)
    conv = np.zeros(n_frames, dtype=bool)
    sq = np.zeros(n_markers)
    count = np.zeros(n_markers)
    # The per-frame systems are small (70 x 70): a threaded LAPACK only adds contention, which
    # on a loaded machine made the solve ten times slower.
    with threadpool_limits(limits=1, user_api="blas"):
        for f in range(n_frames):
            # Warm start from the previous frame; the first frame, from a rough guess, gets more.
            q, it, done, error_m, seen = _fit_frame_compiled(
                *tree, np.ascontiguousarray(data[f]), w, q, settings.max_iterations * (10 if f == 0 else 1),
                settings.step_tolerance, settings.cost_tolerance, settings.damping)
            e_seen = error_m[seen]
            rms[f] = 1e3 * float(np.sqrt(np.mean(e_seen**2))) if e_seen.size else np.nan
            worst[f] = 1e3 * float(e_seen.max()) if e_seen.size else np.nan
            iters[f] = it
            conv[f] = done and rms[f] <= settings.max_rms_mm
            sq += np.where(seen, error_m**2, 0.0)
            count += seen
            qs[f] = q
    with np.errstate(invalid="ignore", divide="ignore"):
        marker_rms = 1e3 * np.sqrt(sq / count)
    return IKResult(qs, rms, worst, marker_rms, iters, conv, human.markers.names, time.perf_counter() - start)


# --------------------------------------------------------------------------------------------
# Compiled Levenberg-Marquardt: the kinematic tree as arrays, one frame's fit in Numba


_FREE_FLYER, _REVOLUTE_X, _REVOLUTE_Y, _REVOLUTE_Z = 0, 1, 2, 3
_JOINT_CODES = {"JointModelFreeFlyer": _FREE_FLYER, "JointModelRX": _REVOLUTE_X, "JointModelRY": _REVOLUTE_Y,
                "JointModelRZ": _REVOLUTE_Z}


class _Tree:
    """A model's kinematic tree and marker set as plain arrays, for :func:`_fit_frame_compiled`.

    The models of :mod:`rspopt.wholebody.human` have a free-flyer root and revolute joints about
    a local x, y or z axis; forward kinematics is ``oMi[j] = oMi[parent] * placement[j] *
    joint(q)``, as in Pinocchio. Each marker keeps the list of velocity columns that move it
    (its support): the Gauss-Newton matrix is summed marker by marker over those columns only.
    """

    def __init__(self, human: HumanModel) -> None:
        model = human.model
        names = [model.joints[j].shortname() for j in range(1, model.njoints)]
        unknown = sorted({n for n in names if n not in _JOINT_CODES})
        if unknown or names[0] != "JointModelFreeFlyer" or any(model.parents[j] >= j for j in range(1, model.njoints)):
            raise InputError("compiled IK needs a free-flyer root, revolute x/y/z joints and parents before children",
                             field="model.joints", value=unknown or names[:1])
        n = model.njoints
        self.nv = model.nv
        self.kind = np.array([-1] + [_JOINT_CODES[s] for s in names], dtype=np.int64)
        self.parent = np.array(list(model.parents), dtype=np.int64)
        self.idx_q = np.array([model.joints[j].idx_q if j else 0 for j in range(n)], dtype=np.int64)
        self.idx_v = np.array([model.joints[j].idx_v if j else 0 for j in range(n)], dtype=np.int64)
        self.rot = np.array([model.jointPlacements[j].rotation for j in range(n)])
        self.trans = np.array([model.jointPlacements[j].translation for j in range(n)])
        kin = MarkerKinematics(human)
        self.marker_joint = kin.parent.astype(np.int64)
        self.marker_local = np.ascontiguousarray(kin.local, dtype=float)
        support = kin.mask.astype(bool)
        self.support_count = support.sum(axis=1).astype(np.int64)
        self.support = np.zeros((len(support), int(self.support_count.max())), dtype=np.int64)
        for k, row in enumerate(support):
            cols = np.flatnonzero(row)
            self.support[k, :len(cols)] = cols
        # Each velocity column's parent column (-1 at the root): the free flyer's six columns are
        # a chain (its 6 x 6 block is dense), a joint's column hangs from its parent's last one.
        dof_parent = np.full(model.nv, -1, dtype=np.int64)
        for j in range(1, n):
            v, p = model.joints[j].idx_v, model.parents[j]
            dof_parent[v] = model.joints[p].idx_v + model.joints[p].nv - 1 if p > 0 else -1
            for c in range(1, model.joints[j].nv):
                dof_parent[v + c] = v + c - 1
        # ... listed once per column, nearest first (the factorisation walks them).
        chains = []
        for c in range(model.nv):
            chain, a = [], dof_parent[c]
            while a != -1:
                chain.append(a)
                a = dof_parent[a]
            chains.append(chain)
        self.depth = np.array([len(ch) for ch in chains], dtype=np.int64)
        self.ancestors = np.zeros((model.nv, max(1, int(self.depth.max()))), dtype=np.int64)
        for c, chain in enumerate(chains):
            self.ancestors[c, :len(chain)] = chain
        # Markers on one body share its support: grouped, their Gauss-Newton terms are summed
        # in one small dense block per body before they are scattered into the 70 x 70 matrix.
        self.group_order = np.argsort(self.marker_joint, kind="stable").astype(np.int64)
        starts = np.flatnonzero(np.diff(self.marker_joint[self.group_order])) + 1
        self.group_start = np.concatenate([[0], starts, [len(self.marker_joint)]]).astype(np.int64)

    def args(self) -> tuple:
        """The arrays, in the order the compiled functions take them."""
        return (self.kind, self.parent, self.idx_q, self.idx_v, self.rot, self.trans, self.marker_joint,
                self.marker_local, self.support, self.support_count, self.ancestors, self.depth, self.group_order,
                self.group_start)


@numba.njit(cache=True)
def _mm3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for 3 x 3 matrices, written out (Numba's ``@`` calls BLAS: slow at this size)."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out


@numba.njit(cache=True)
def _mv3(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``a @ x`` for a 3 x 3 matrix and a 3-vector, written out."""
    out = np.empty(3)
    for i in range(3):
        out[i] = a[i, 0] * x[0] + a[i, 1] * x[1] + a[i, 2] * x[2]
    return out


@numba.njit(cache=True)
def _quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Eigen's ``Quaternion::toRotationMatrix`` (the same products, unnormalised input as is)."""
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    r = np.empty((3, 3))
    r[0, 0], r[0, 1], r[0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    r[1, 0], r[1, 1], r[1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    r[2, 0], r[2, 1], r[2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
    return r


@numba.njit(cache=True)
def _matrix_quaternion(m: np.ndarray) -> np.ndarray:
    """Eigen's quaternion of a rotation matrix (Shepperd's method), as ``(x, y, z, w)``."""
    out = np.empty(4)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0.0:
        t = np.sqrt(t + 1.0)
        out[3] = 0.5 * t
        t = 0.5 / t
        out[0] = (m[2, 1] - m[1, 2]) * t
        out[1] = (m[0, 2] - m[2, 0]) * t
        out[2] = (m[1, 0] - m[0, 1]) * t
    else:
        i = 0
        if m[1, 1] > m[0, 0]:
            i = 1
        if m[2, 2] > m[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = np.sqrt(m[i, i] - m[j, j] - m[k, k] + 1.0)
        out[i] = 0.5 * t
        t = 0.5 / t
        out[3] = (m[k, j] - m[j, k]) * t
        out[j] = (m[j, i] + m[i, j]) * t
        out[k] = (m[k, i] + m[i, k]) * t
    return out


@numba.njit(cache=True)
def _integrate(kind: np.ndarray, idx_q: np.ndarray, idx_v: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """``pin.integrate`` for a free-flyer root and revolute joints: ``M0 exp6(dq)`` on the root
    (its quaternion kept in the previous one's hemisphere, then normalised to first order),
    plain sums on the angles. Written with scalars and loops: array expressions took seconds
    to compile."""
    out = q.copy()
    for j in range(1, len(kind)):
        if kind[j] != 0:
            out[idx_q[j]] = q[idx_q[j]] + dq[idx_v[j]]
            continue
        iq, iv = idx_q[j], idx_v[j]
        r0 = _quaternion_matrix(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6])
        wx_, wy_, wz_ = dq[iv + 3], dq[iv + 4], dq[iv + 5]
        t2 = wx_ * wx_ + wy_ * wy_ + wz_ * wz_
        t = np.sqrt(t2)
        # exp6: R = I + a [w] + b [w]^2, translation V lin with V = I + b [w] + c [w]^2
        if t < 1e-4:  # Taylor series (the closed forms lose digits)
            a, b, c = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
        else:
            a, b, c = np.sin(t) / t, (1.0 - np.cos(t)) / t2, (t - np.sin(t)) / (t2 * t)
        wx = np.zeros((3, 3))
        wx[0, 1], wx[0, 2], wx[1, 0], wx[1, 2], wx[2, 0], wx[2, 1] = -wz_, wy_, wz_, -wx_, -wy_, wx_
        wx2 = _mm3(wx, wx)
        rexp = np.empty((3, 3))
        pexp = np.zeros(3)
        for r in range(3):
            for s in range(3):
                e = 1.0 if r == s else 0.0
                rexp[r, s] = e + a * wx[r, s] + b * wx2[r, s]
                pexp[r] += (e + b * wx[r, s] + c * wx2[r, s]) * dq[iv + s]
        r1 = _mm3(r0, rexp)
        p1 = _mv3(r0, pexp)
        quat = _matrix_quaternion(r1)
        if quat[0] * q[iq + 3] + quat[1] * q[iq + 4] + quat[2] * q[iq + 5] + quat[3] * q[iq + 6] < 0.0:
            for r in range(4):
                quat[r] = -quat[r]
        scale = (3.0 - (quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3])) / 2.0
        for r in range(3):
            out[iq + r] = q[iq + r] + p1[r]
        for r in range(4):
            out[iq + 3 + r] = quat[r] * scale
    return out


@numba.njit(cache=True)
def _forward(kind: np.ndarray, parent: np.ndarray, idx_q: np.ndarray, rot: np.ndarray, trans: np.ndarray,
             q: np.ndarray, o_rot: np.ndarray, o_pos: np.ndarray) -> None:
    """Every joint's world rotation ``o_rot (n_joints, 3, 3)`` and origin ``o_pos (n_joints, 3)``
    at ``q``, written in place (no temporaries: at this size allocation is most of the cost)."""
    for a in range(3):
        o_pos[0, a] = 0.0
        for b in range(3):
            o_rot[0, a, b] = 0.0
    for i in range(3):
        o_rot[0, i, i] = 1.0
    placed = np.empty((3, 3))
    for j in range(1, len(kind)):
        p = parent[j]
        for a in range(3):
            o_pos[j, a] = o_pos[p, a] + o_rot[p, a, 0] * trans[j, 0] + o_rot[p, a, 1] * trans[j, 1] + o_rot[p, a, 2] * trans[j, 2]
            for b in range(3):
                placed[a, b] = o_rot[p, a, 0] * rot[j, 0, b] + o_rot[p, a, 1] * rot[j, 1, b] + o_rot[p, a, 2] * rot[j, 2, b]
        i = idx_q[j]
        if kind[j] == 0:
            local = _quaternion_matrix(q[i + 3], q[i + 4], q[i + 5], q[i + 6])
            for a in range(3):
                o_pos[j, a] += placed[a, 0] * q[i] + placed[a, 1] * q[i + 1] + placed[a, 2] * q[i + 2]
            for a in range(3):
                for b in range(3):
                    o_rot[j, a, b] = placed[a, 0] * local[0, b] + placed[a, 1] * local[1, b] + placed[a, 2] * local[2, b]
            continue
        # A revolute joint about local axis e: columns e stay, the other two rotate by q.
        c, s = np.cos(q[i]), np.sin(q[i])
        e = kind[j] - 1
        u, v = (e + 1) % 3, (e + 2) % 3
        for a in range(3):
            o_rot[j, a, e] = placed[a, e]
            o_rot[j, a, u] = placed[a, u] * c + placed[a, v] * s
            o_rot[j, a, v] = placed[a, v] * c - placed[a, u] * s


@numba.njit(cache=True)
def _positions_into(marker_joint: np.ndarray, marker_local: np.ndarray, o_rot: np.ndarray, o_pos: np.ndarray,
                    pos: np.ndarray) -> None:
    """Marker positions ``(n_markers, 3)`` from the joints' placements, in place."""
    for k in range(len(marker_joint)):
        j = marker_joint[k]
        for a in range(3):
            pos[k, a] = (o_pos[j, a] + o_rot[j, a, 0] * marker_local[k, 0] + o_rot[j, a, 1] * marker_local[k, 1]
                         + o_rot[j, a, 2] * marker_local[k, 2])


@numba.njit(cache=True)
def _jacobian_into(kind: np.ndarray, idx_v: np.ndarray, support: np.ndarray, support_count: np.ndarray,
                   o_rot: np.ndarray, o_pos: np.ndarray, pos: np.ndarray, lin: np.ndarray, ang: np.ndarray,
                   jac: np.ndarray) -> None:
    """Each marker's translational Jacobian on its support columns, ``jac (n_markers, 3, max_support)``
    (``jac[k, :, s]`` is the column ``support[k, s]``), in place.

    Each velocity column's world axis (``ang``) and the velocity it gives the world origin
    (``lin``): Pinocchio's world-frame joint Jacobian. A point p fixed on a moved body then
    moves by ``lin + ang x p``.
    """
    for j in range(1, len(kind)):
        v = idx_v[j]
        if kind[j] == 0:  # free flyer: pelvis-frame linear, then angular velocity
            for c in range(3):
                for a in range(3):
                    lin[v + c, a] = o_rot[j, a, c]
                    ang[v + c, a] = 0.0
                    ang[v + 3 + c, a] = o_rot[j, a, c]
            first, count = v + 3, 3
        else:
            for a in range(3):
                ang[v, a] = o_rot[j, a, kind[j] - 1]
            first, count = v, 1
        for c in range(first, first + count):
            lin[c, 0] = o_pos[j, 1] * ang[c, 2] - o_pos[j, 2] * ang[c, 1]
            lin[c, 1] = o_pos[j, 2] * ang[c, 0] - o_pos[j, 0] * ang[c, 2]
            lin[c, 2] = o_pos[j, 0] * ang[c, 1] - o_pos[j, 1] * ang[c, 0]
    for k in range(len(support_count)):
        px, py, pz = pos[k, 0], pos[k, 1], pos[k, 2]
        for s in range(support_count[k]):
            c = support[k, s]
            jac[k, 0, s] = lin[c, 0] + (ang[c, 1] * pz - ang[c, 2] * py)
            jac[k, 1, s] = lin[c, 1] + (ang[c, 2] * px - ang[c, 0] * pz)
            jac[k, 2, s] = lin[c, 2] + (ang[c, 0] * py - ang[c, 1] * px)


@numba.njit(cache=True)
def _markers_compiled(kind, parent, idx_q, idx_v, rot, trans, marker_joint, marker_local, support, support_count,
                      ancestors, depth, group_order, group_start, q):
    """Marker positions ``(n_markers, 3)`` and Jacobians ``(n_markers, 3, nv)`` at ``q``, as
    :meth:`MarkerKinematics.positions_and_jacobians` (what the tests compare with Pinocchio)."""
    n, m, nv = len(kind), len(marker_joint), len(q) - 1
    o_rot, o_pos = np.empty((n, 3, 3)), np.empty((n, 3))
    pos = np.empty((m, 3))
    lin, ang = np.zeros((nv, 3)), np.zeros((nv, 3))
    compact = np.zeros((m, 3, support.shape[1]))
    _forward(kind, parent, idx_q, rot, trans, q, o_rot, o_pos)
    _positions_into(marker_joint, marker_local, o_rot, o_pos, pos)
    _jacobian_into(kind, idx_v, support, support_count, o_rot, o_pos, pos, lin, ang, compact)
    jac = np.zeros((m, 3, nv))
    for k in range(m):
        for s in range(support_count[k]):
            jac[k, :, support[k, s]] = compact[k, :, s]
    return pos, jac


@numba.njit(cache=True)
def _weighted_cost(pos: np.ndarray, target: np.ndarray, w: np.ndarray, seen: np.ndarray) -> float:
    """``sum_k w_k |p_k - m_k|^2`` over the markers seen."""
    total = 0.0
    for k in range(len(pos)):
        if seen[k]:
            for i in range(3):
                total += w[k] * (pos[k, i] - target[k, i]) ** 2
    return total


@numba.njit(cache=True)
def _tree_cholesky_solve(h: np.ndarray, ancestors: np.ndarray, depth: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``h^-1 b`` for a symmetric positive definite ``h`` with the sparsity of a kinematic tree.

    ``h[i, j]`` (lower triangle, ``j < i``) is non-zero only where column j moves what column i
    moves, that is where j is i or one of its ancestors (``ancestors[i, :depth[i]]``, nearest
    first): so is J^T J. Factorised ``h = L^T L`` from the leaves up, such a matrix fills in
    nowhere (Featherstone's LTL factorisation, Rigid Body Dynamics Algorithms, 2008, 6.5): a few
    thousand operations instead of the dense 70^3 / 6. ``h`` is overwritten by L.
    """
    n = len(b)
    for k in range(n - 1, -1, -1):
        d = np.sqrt(h[k, k])
        h[k, k] = d
        for p in range(depth[k]):
            h[k, ancestors[k, p]] /= d
        for p in range(depth[k]):
            i = ancestors[k, p]
            hki = h[k, i]
            for r in range(p, depth[k]):
                h[i, ancestors[k, r]] -= hki * h[k, ancestors[k, r]]
    x = b.copy()
    for k in range(n - 1, -1, -1):  # L^T y = b
        x[k] /= h[k, k]
        for p in range(depth[k]):
            x[ancestors[k, p]] -= h[k, ancestors[k, p]] * x[k]
    for k in range(n):  # L x = y
        for p in range(depth[k]):
            x[k] -= h[k, ancestors[k, p]] * x[ancestors[k, p]]
        x[k] /= h[k, k]
    return x


@numba.njit(cache=True)
def _fit_frame_compiled(kind, parent, idx_q, idx_v, rot, trans, marker_joint, marker_local, support, support_count,
                        ancestors, depth, group_order, group_start, target, w, q, max_iterations, step_tolerance,
                        cost_tolerance, damping):
    """Levenberg-Marquardt on one frame (see :func:`solve_ik`): returns the configuration, the
    iterations used, whether a tolerance was reached, each marker's distance from its target
    (from the origin if not seen) and which markers were seen."""
    n, m, nv = len(kind), len(marker_joint), len(q) - 1
    seen = np.empty(m, dtype=np.bool_)
    for k in range(m):
        seen[k] = np.isfinite(target[k, 0]) and np.isfinite(target[k, 1]) and np.isfinite(target[k, 2])
    o_rot, o_pos = np.empty((n, 3, 3)), np.empty((n, 3))
    pos, pos_new = np.empty((m, 3)), np.empty((m, 3))
    lin, ang = np.zeros((nv, 3)), np.zeros((nv, 3))
    jac = np.zeros((m, 3, support.shape[1]))
    hess, lhs, grad = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv)
    block, block_grad = np.zeros((support.shape[1], support.shape[1])), np.zeros(support.shape[1])
    _forward(kind, parent, idx_q, rot, trans, q, o_rot, o_pos)
    _positions_into(marker_joint, marker_local, o_rot, o_pos, pos)
    _jacobian_into(kind, idx_v, support, support_count, o_rot, o_pos, pos, lin, ang, jac)
    cost = _weighted_cost(pos, target, w, seen)
    lam = damping
    done = False
    it = 0
    dq = np.zeros(nv)
    for it in range(1, max_iterations + 1):
        # J^T W J (its lower triangle) and J^T W r over the columns that move each body's
        # markers (a support is one branch of the tree, in increasing order), body by body.
        hess[:] = 0.0
        grad[:] = 0.0
        for g in range(len(group_start) - 1):
            cols = support[group_order[group_start[g]]]
            s = support_count[group_order[group_start[g]]]
            block[:s, :s] = 0.0
            block_grad[:s] = 0.0
            for member in range(group_start[g], group_start[g + 1]):
                k = group_order[member]
                if not seen[k] or w[k] == 0.0:
                    continue
                for i in range(3):
                    r = w[k] * (pos[k, i] - target[k, i])
                    for a in range(s):
                        ja = jac[k, i, a]
                        block_grad[a] += ja * r
                        wa = w[k] * ja
                        for b in range(a, s):
                            block[a, b] += wa * jac[k, i, b]
            for a in range(s):
                grad[cols[a]] += block_grad[a]
                for b in range(a, s):
                    hess[cols[b], cols[a]] += block[a, b]
        while True:
            lhs[:] = hess
            for a in range(nv):
                lhs[a, a] += lam
            dq = -_tree_cholesky_solve(lhs, ancestors, depth, grad)
            q_new = _integrate(kind, idx_q, idx_v, q, dq)
            _forward(kind, parent, idx_q, rot, trans, q_new, o_rot, o_pos)
            _positions_into(marker_joint, marker_local, o_rot, o_pos, pos_new)
            cost_new = _weighted_cost(pos_new, target, w, seen)
            if cost_new <= cost or lam > 1e6:
                break
            lam *= 10.0  # the Gauss-Newton step overshot: lean towards gradient descent
        q = q_new
        pos, pos_new = pos_new, pos
        step = np.sqrt(np.sum(dq * dq))
        gain = cost - cost_new
        cost = cost_new
        lam = max(lam / 10.0, damping)
        # Converged on a small step, or when a step no longer lowers the cost (noisy markers:
        # Gauss-Newton then creeps linearly towards the same minimum).
        if step < step_tolerance or 0.0 <= gain <= cost_tolerance * cost:
            done = True
            break
        _jacobian_into(kind, idx_v, support, support_count, o_rot, o_pos, pos, lin, ang, jac)
    err = np.empty(m)
    for k in range(m):
        if seen[k]:
            err[k] = np.sqrt((pos[k, 0] - target[k, 0]) ** 2 + (pos[k, 1] - target[k, 1]) ** 2
                             + (pos[k, 2] - target[k, 2]) ** 2)
        else:
            err[k] = np.sqrt(pos[k, 0] ** 2 + pos[k, 1] ** 2 + pos[k, 2] ** 2)
    return q, it, done, err, seen


# --------------------------------------------------------------------------------------------
# Differentiation


@dataclass(frozen=True)
class Motion:
    """A whole-body motion sampled at a fixed rate, in Pinocchio's conventions.

    Attributes
    ----------
    t_s:
        ``(n,)`` sample times, s.
    q:
        ``(n, nq)`` configurations.
    v:
        ``(n, nv)`` generalized velocities (free-flyer part: pelvis-frame linear and angular
        velocity), m/s and rad/s.
    a:
        ``(n, nv)`` their time derivatives, m/s^2 and rad/s^2.
    """

    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


STENCIL_HALF_WIDTH = 2
"""Frames either side of a sample that its derivatives depend on (:func:`differentiate_samples`)."""


def _derivative(x: np.ndarray, dt_s: float, deriv: int) -> np.ndarray:
    """``deriv``-th time derivative by the five-point stencils (error O(dt^4) inside).

    The Savitzky-Golay filter of window 5 and degree 4 interpolates the five samples, so inside
    the record it is exactly the fourth-order central stencils ((1, -8, 0, 8, -1) / 12 dt and
    (-1, 16, -30, 16, -1) / 12 dt^2) and at the two samples of each end the same degree-4
    polynomial through the end's five samples. The three-point stencils left up to 4 % body
    weight of floating-base residual on the noise-free digital twin (a sprint's joints move
    fast enough for the dt^2 x^(4) / 12 error of a 200 Hz second difference to show).
    """
    return savgol_derivative(x, dt_s, deriv=deriv, window=2 * STENCIL_HALF_WIDTH + 1, polyorder=2 * STENCIL_HALF_WIDTH)


def differentiate_samples(
    x: np.ndarray,
    dt_s: float,
    *,
    cutoff_hz: float | None = 15.0,
    order: int = 4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The filter and stencils of :func:`differentiate_motion`, applied to plain samples.

    Zero-lag Butterworth low-pass (``order`` overall; none when ``cutoff_hz`` is ``None``),
    then fourth-order central differences along axis 0 (five-point stencils, :data:`STENCIL_HALF_WIDTH`
    samples either side). Any signal processed by this function is treated exactly like the
    coordinates of a motion: for example the double integral of a force-plate signal, so that
    the force and the kinematic acceleration see the same filter and the same differencing
    window (a stencil's second difference of a position is a weighted mean of its acceleration
    over the stencil's width).

    Parameters
    ----------
    x:
        ``(n, ...)`` samples at a fixed rate (n >= 4).
    dt_s:
        Sample interval, s.
    cutoff_hz, order:
        As in :func:`differentiate_motion`.

    Returns
    -------
    filtered, first, second:
        The filtered samples and their first and second time derivatives.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim < 1 or len(x) < 4:
        raise InputError("needs at least 4 samples", field="x", value=x.shape)
    if not dt_s > 0:
        raise InputError("must be > 0 s", field="dt_s", value=dt_s)
    # Odd (point-symmetric) extension continues a signal's value and slope across each end.
    xf = x if cutoff_hz is None else butterworth(x, 1.0 / dt_s, cutoff_hz, order=order, padtype="odd")
    return xf, _derivative(xf, dt_s, 1), _derivative(xf, dt_s, 2)


def differentiate_motion(
    human: HumanModel,
    q: np.ndarray,
    dt_s: float,
    *,
    cutoff_hz: float | None = 15.0,
    order: int = 4,
    t0_s: float = 0.0,
) -> Motion:
    """Smooth a configuration trajectory and differentiate it twice.

    The pelvis orientation is expressed as a rotation vector about a reference orientation (the
    middle frame's), the position and all joint angles are plain coordinates; every coordinate
    is low-pass filtered with a zero-lag Butterworth filter (``order`` overall, as biomechanics
    reports it, applied forwards and backwards) and differentiated by fourth-order central
    differences (:func:`differentiate_samples`). Velocities are then mapped to Pinocchio's free-flyer convention
    (pelvis-frame linear and angular velocity).

    Parameters
    ----------
    human:
        The model.
    q:
        ``(n, nq)`` configurations at a fixed rate (n >= 5).
    dt_s:
        Sample interval, s.
    cutoff_hz:
        Filter cut-off, Hz; ``None`` differentiates without filtering.
    order:
        Overall (two-pass) filter order, even.
    t0_s:
        Time of the first sample, s.
    """
    q = np.asarray(q, dtype=float)
    model = human.model
    if q.ndim != 2 or q.shape[1] != model.nq or len(q) < 5:
        raise InputError(f"must have shape (n >= 5, {model.nq})", field="q", value=q.shape)
    if not dt_s > 0:
        raise InputError("must be > 0 s", field="dt_s", value=dt_s)
    n = len(q)
    rots = np.array([pin.Quaternion(qq[3:7]).normalized().matrix() for qq in q])
    ref = rots[n // 2]
    chart = np.column_stack([q[:, :3], np.array([pin.log3(ref.T @ r) for r in rots]), q[:, 7:]])
    x, xd, xdd = differentiate_samples(chart, dt_s, cutoff_hz=cutoff_hz, order=order)
    q_out = np.empty_like(q)
    v = np.empty((n, model.nv))
    a = np.empty((n, model.nv))
    omega = np.empty((n, 3))
    for k in range(n):
        rot = ref @ pin.exp3(x[k, 3:6])
        q_out[k, :3] = x[k, :3]
        q_out[k, 3:7] = pin.Quaternion(rot).normalized().coeffs()
        q_out[k, 7:] = x[k, 6:]
        # d/dt (ref exp(phi)) = R [Jexp3(phi) phi_dot]^: the body-frame angular velocity.
        omega[k] = pin.Jexp3(x[k, 3:6]) @ xd[k, 3:6]
        v[k, :3] = rot.T @ xd[k, :3]
        v[k, 6:] = xd[k, 6:]
        a[k, 6:] = xdd[k, 6:]
    v[:, 3:6] = omega
    # Body-frame components: d/dt(omega_b) is the angular acceleration; d/dt(R^T p_dot) =
    # R^T p_ddot - omega x (R^T p_dot), which is the free-flyer's linear "acceleration" in
    # Pinocchio (the derivative of the spatial velocity's components).
    a[:, 3:6] = _derivative(omega, dt_s, 1)
    for k in range(n):
        rot = pin.Quaternion(q_out[k, 3:7]).matrix()
        a[k, :3] = rot.T @ xdd[k, :3] - _cross3(omega[k], v[k, :3])
    return Motion(t0_s + dt_s * np.arange(n), q_out, v, a)


# --------------------------------------------------------------------------------------------
# Whole-body quantities of a motion


@dataclass(frozen=True)
class BodyTrajectory:
    """Kinematic and momentum quantities of a whole-body motion (lab frame, SI units).

    Attributes
    ----------
    marker_positions_m:
        ``(n, n_markers, 3)`` in marker-set order (``None`` when not asked for).
    marker_names:
        The marker labels.
    com_m, com_velocity_m_per_s, com_acceleration_m_per_s2:
        ``(n, 3)`` centre of mass and its derivatives.
    centroidal_momentum:
        ``(n, 6)`` linear momentum (kg m/s) and angular momentum about the COM (kg m^2/s),
        lab axes.
    centroidal_momentum_rate:
        ``(n, 6)`` their time derivatives (N, N m): the total external wrench about the COM,
        gravity included.
    mass_kg:
        Total mass.
    """

    marker_positions_m: np.ndarray | None
    marker_names: tuple[str, ...]
    com_m: np.ndarray
    com_velocity_m_per_s: np.ndarray
    com_acceleration_m_per_s2: np.ndarray
    centroidal_momentum: np.ndarray
    centroidal_momentum_rate: np.ndarray
    mass_kg: float


def body_trajectory(human: HumanModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, *,
                    markers: bool = True) -> BodyTrajectory:
    """Markers, COM kinematics and centroidal momentum along a motion ``(q, v, a)``.

    Parameters
    ----------
    human:
        The model.
    q, v, a:
        ``(n, nq)``, ``(n, nv)``, ``(n, nv)`` (e.g. a :class:`Motion`'s fields).
    markers:
        Whether to compute the marker positions (a third of the time, and not needed for the
        COM alone).
    """
    model = human.model
    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    if q.shape[1] != model.nq or v.shape[1] != model.nv or a.shape[1] != model.nv or not len(q) == len(v) == len(a):
        raise InputError(f"q, v, a must be (n, {model.nq}), (n, {model.nv}), (n, {model.nv})", field="motion")
    data = model.createData()
    kin = MarkerKinematics(human) if markers else None
    n = len(q)
    positions = np.empty((n, len(human.markers), 3)) if markers else None
    com, vcom, acom = (np.empty((n, 3)) for _ in range(3))
    h, dh = np.empty((n, 6)), np.empty((n, 6))
    for k in range(n):
        pin.centerOfMass(model, data, q[k], v[k], a[k])
        com[k], vcom[k], acom[k] = data.com[0], data.vcom[0], data.acom[0]
        pin.computeCentroidalMomentumTimeVariation(model, data, q[k], v[k], a[k])
        h[k] = data.hg.vector
        dh[k] = data.dhg.vector
        if positions is not None:
            positions[k] = kin.positions(q[k])
    return BodyTrajectory(positions, human.markers.names, com, vcom, acom, h, dh, human.total_mass_kg)


def synthetic_motion(
    human: HumanModel,
    t_s: np.ndarray,
    *,
    speed_m_per_s: float = 0.0,
    stride_hz: float = 2.0,
    amplitude_rad: float = 0.25,
    seed: int = 0,
) -> Motion:
    """A smooth whole-body motion with exact v and a, for tests, benchmarks and examples.

    The pelvis moves forward (lab x) at ``speed_m_per_s``, bobs (lab y) at twice the stride
    frequency and sways sideways (lab z); it rotates a little about the upright pose; every
    joint angle is a sum of two sinusoids (stride frequency and its second harmonic) with
    random phases and amplitudes up to ``amplitude_rad`` (seeded, reproducible). It is not a
    sprint: it is a motion whose derivatives are known exactly.
    """
    t = np.asarray(t_s, dtype=float)
    rng = np.random.default_rng(seed)
    model = human.model
    w = 2 * np.pi * stride_hz
    n_ang = model.nq - 7
    amp = amplitude_rad * rng.uniform(0.2, 1.0, size=(2, n_ang))
    phase = rng.uniform(0, 2 * np.pi, size=(2, n_ang))
    base_amp = np.array([0.02, 0.01, 0.02])  # forward, vertical, lateral, m
    rot_amp = np.array([0.05, 0.08, 0.10])
    height0 = human.bones[0].origin_m[2]

    def angles(tt: np.ndarray, d: int) -> np.ndarray:
        out = 0.0
        for h in (0, 1):
            k = (h + 1) * w
            out = out + amp[h] * k**d * np.sin(k * tt[:, None] + phase[h] + d * np.pi / 2)
        return out

    def base(tt: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
        arg = np.column_stack([w * tt, 2 * w * tt, w * tt + 1.0])
        s = w ** d * np.array([1, 2 ** d, 1]) * np.sin(arg + d * np.pi / 2)
        pos = base_amp * s
        pos[:, 0] += speed_m_per_s * (tt if d == 0 else (1.0 if d == 1 else 0.0))
        if d == 0:
            pos[:, 1] += height0
        phi = rot_amp * w ** d * np.sin(np.column_stack([w * tt + 0.3, w * tt + 2.0, w * tt]) + d * np.pi / 2)
        return pos, phi

    def omega(tt: np.ndarray) -> np.ndarray:
        _, phi = base(tt, 0)
        _, phid = base(tt, 1)
        return np.array([pin.Jexp3(p) @ pd for p, pd in zip(phi, phid)])

    n = len(t)
    q = np.empty((n, model.nq))
    v = np.empty((n, model.nv))
    a = np.empty((n, model.nv))
    pos, phi = base(t, 0)
    posd, _ = base(t, 1)
    posdd, _ = base(t, 2)
    om = omega(t)
    eps = 1e-5  # the derivative of Jexp3 by a central difference: O(eps^2) ~ 1e-10 relative
    omd = (omega(t + eps) - omega(t - eps)) / (2 * eps)
    for k in range(n):
        rot = LAB_FROM_MODEL @ pin.exp3(phi[k])
        q[k, :3] = pos[k]
        q[k, 3:7] = pin.Quaternion(rot).coeffs()
        v[k, :3] = rot.T @ posd[k]
        v[k, 3:6] = om[k]
        a[k, :3] = rot.T @ posdd[k] - np.cross(om[k], v[k, :3])
        a[k, 3:6] = omd[k]
    q[:, 7:], v[:, 6:], a[:, 6:] = angles(t, 0), angles(t, 1), angles(t, 2)
    return Motion(t, q, v, a)


def align_com(
    human: HumanModel,
    motion: Motion,
    com_m: np.ndarray,
    com_velocity_m_per_s: np.ndarray,
    com_acceleration_m_per_s2: np.ndarray,
) -> Motion:
    """The same motion with the pelvis translated so that the COM follows a prescribed path.

    Translating the whole body by d moves its COM by exactly d, so the correction is exact in
    one step: the pelvis position, velocity and acceleration are shifted by the COM's errors.
    A digital-twin generator uses it to make a whole-body motion carry the SLIP's COM (then
    the consistent ground force, :func:`rspopt.wholebody.inverse_dynamics.ground_wrench_from_motion`, is
    m (a_com + g): zero in flight if the prescribed COM is ballistic there).

    Parameters
    ----------
    human:
        The model.
    motion:
        Joint angles, pelvis orientation and their derivatives (the pelvis position is replaced).
    com_m, com_velocity_m_per_s, com_acceleration_m_per_s2:
        ``(n, 3)`` prescribed COM position, velocity and acceleration, lab frame.
    """
    model = human.model
    targets = [np.atleast_2d(np.asarray(x, dtype=float)) for x in (com_m, com_velocity_m_per_s, com_acceleration_m_per_s2)]
    n = len(motion.q)
    if any(t.shape != (n, 3) for t in targets):
        raise InputError(f"COM position, velocity and acceleration must each be ({n}, 3)", field="com_m")
    data = model.createData()
    q, v, a = motion.q.copy(), motion.v.copy(), motion.a.copy()
    for k in range(n):
        pin.centerOfMass(model, data, q[k], v[k], a[k])
        dp = targets[0][k] - data.com[0]
        dv = targets[1][k] - data.vcom[0]
        da = targets[2][k] - data.acom[0]
        rot = pin.Quaternion(q[k, 3:7]).matrix()
        omega = v[k, 3:6]
        q[k, :3] += dp
        # Free-flyer: v_lin = R^T p_dot and a_lin = R^T p_ddot - omega x v_lin (pelvis frame).
        v[k, :3] += rot.T @ dv
        a[k, :3] += rot.T @ da - _cross3(omega, rot.T @ dv)
    return Motion(motion.t_s, q, v, a)


def compile_ik() -> tuple[float, str]:
    """Compile the inverse kinematics into Numba's on-disk cache, now (see
    :func:`rspopt.slip.simulate.compile_simulator`, which ``rspopt warm-up`` calls with it): a
    few frames of the paper's amputee following a synthetic motion, fitted with and without an
    occluded marker and with weights, so that every compiled branch is built.

    Returns
    -------
    tuple
        Seconds it took and the cache folder.
    """
    from ..params import paper_subject
    from .human import build_human

    t0 = time.perf_counter()
    human = build_human(paper_subject())
    motion = synthetic_motion(human, np.arange(3) * 0.005, speed_m_per_s=7.11, amplitude_rad=0.1, seed=0)
    markers = body_trajectory(human, motion.q, motion.v, motion.a).marker_positions_m.copy()
    solve_ik(human, markers)
    markers[1, 0] = np.nan  # an occluded marker
    solve_ik(human, markers, weights=np.linspace(0.5, 1.5, markers.shape[1]))
    folder = getattr(getattr(_fit_frame_compiled, "_cache", None), "_cache_path", "Numba's cache")
    return time.perf_counter() - t0, str(folder)
