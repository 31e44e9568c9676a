"""Layer C end to end: from a (twin) lab C3D to hip torques and blade bending for other blades.

:func:`analyse_trial` reads a C3D (markers and plates), checks its labels against the model's
marker set (every missing marker is named), runs inverse kinematics, identifies the SLIP legs
(layer A: COM from the force by double integration, its initial position and velocity fitted to
the IK model's COM over the trial; legs from the foot markers nearest the COP), fits the
reconstruction maps (Eq. 2-3: the paper's form and the general quadratic) and runs inverse
dynamics with the plates' forces. :func:`simulate_blade` applies a fitted map to a simulated
SLIP motion of another blade with the COP kinematic constraint, runs IK, shifts the pelvis so
that the model's COM is the SLIP's (:func:`rspopt.wholebody.kinematics.align_com`: the SLIP's contact force
is then consistent with the motion) and runs inverse dynamics with the SLIP's contact force.
The ``wholebody`` problem kind (:mod:`rspopt.kinds.wholebody`) makes the twins
(:mod:`rspopt.wholebody.twin`), runs both and writes the paper's Fig. 5 and Fig. 7.

Conventions
-----------
* Hip torque: the flexion-extension component of the prosthetic-side hip (about the pelvis'
  medio-lateral axis), positive = extensor (:meth:`InverseDynamicsResult.hip_torque`).
* Bending moment: the internal moment about the blade's lateral axis at each blade joint, exerted
  by the proximal on the distal part (:attr:`InverseDynamicsResult.blade_bending_moment_n_m`).
* Floating-base residual: the force the world would have to add at the pelvis, % body weight.
  The plates are processed exactly like the kinematics (:func:`plate_wrenches`: integrated
  twice, sampled at the frames, filtered and differenced with the same filter and stencil), so
  both see the same window; sampled at the frame times instead, the SLIP's force step at
  touchdown (its spring lands pre-compressed) left 20-200 % BW on the noise-free twins.
  What remains at a touchdown frame is the 2 kHz sampling of the step
  (:func:`step_sampling_bound_pct_bw`). The study checks the noise-free twins frame by frame
  (no filter: there is no noise; the first and last two frames, whose derivatives are
  one-sided, are cropped and reported) and reports the recorded (noisy, filtered) ones.
* Maps: one per twin recording, fitted on every twin of it (its own blade and twins with a
  scaled blade K, ``blade_K_scale``), on the sagittal SLIP state (:func:`sagittal_inputs`: the
  planar SLIP has no lateral state); the twins wear different blades, so a blade marker of one
  recording is not the same point on the other. Each simulated blade uses the legs, touchdown
  rule, speed, model and map of its ``base`` twin. Flight frames are mapped from the next
  stance's COP (:data:`FLIGHT_COP`).
* A map holds SLIP states outside its training range at the range's bounds; reconstructed frames
  that no rigid model fits (IK residual above ``max_ik_rms_mm``) are left out of the results and
  counted in the summary (and make the study fail).

(About 660 lines, on purpose: the trial's way and the simulated blade's way share the plate
processing, the SLIP inputs and the stance profiles, which must stay identical for the two to be
comparable.)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.integrate import cumulative_trapezoid

from ..errors import InputError
from ..identification.eq1 import identify_legs
from ..identification.measured import (
    ComFromForce,
    ForceData,
    read_c3d,
    stances_from_trial,
)
from ..params import GRAVITY_M_PER_S2, Biped
from ..signal import runs, true_runs
from .human import HumanModel
from .inverse_dynamics import ExternalWrench, contact_bodies, inverse_dynamics
from .kinematics import (
    STENCIL_HALF_WIDTH,
    IKSettings,
    align_com,
    body_trajectory,
    differentiate_motion,
    differentiate_samples,
    solve_ik,
)
from .marker_map import (
    ContactConstraint,
    SlipInputs,
    fit_marker_map,
    quadratic_terms,
    reconstruct,
)
from .twin import (
    TwinSettings,
    slip_samples,
    slip_sprint,
)

__all__ = [
    "FOOT_MARKERS",
    "CONTACT_MARKERS",
    "TrialAnalysis",
    "BladeRun",
    "SimBlade",
    "analyse_trial",
    "sagittal_inputs",
    "split_flights",
    "plate_wrenches",
    "simulate_blade",
    "stance_profile",
    "away_from_touchdowns",
    "joint_inputs",
    "step_sampling_bound_pct_bw",
]

FOOT_MARKERS = {"prosthetic": ("RBL10", "RBM10"), "intact": ("LMT1", "LMT5")}
"""Markers whose nearness to the COP names the stance leg (right transfemoral model)."""

CONTACT_MARKERS = {"stance:prosthetic": ("RBL10", "RBM10"), "stance:intact": ("LMT1", "LMT5")}
"""Markers held at their mean offset from the COP in stance when reconstructing (COP constraint)."""

_G = np.array([0.0, GRAVITY_M_PER_S2, 0.0])

FLIGHT_COP = "next"
"""Which stance's COP a flight frame is mapped from (see :meth:`SlipInputs.from_contacts`)."""


@dataclass(frozen=True)
class TrialAnalysis:
    """A lab trial through layers A and C.

    Attributes
    ----------
    source:
        The C3D file.
    t_s:
        Marker frame times, s.
    ik_rms_mm:
        IK marker residual per frame, mm.
    ik_success:
        Whether every IK frame converged.
    legs:
        Identified legs (:class:`rspopt.identification.eq1.LegFit`) by name.
    fits:
        Reconstruction fits by form (``"paper"``, ``"quadratic"``).
    inputs:
        The SLIP state per frame the maps were fitted on.
    markers_m:
        Measured markers on those frames (model order).
    residual_pct_bw:
        Floating-base residual force per frame with the plates' forces, % body weight.
    hip_torque_n_m:
        Prosthetic-side hip flexion-extension torque per frame (extensor +), N m.
    bending_n_m:
        Blade bending moment per frame and blade joint, N m.
    stance_leg:
        Stance leg per frame (``""`` in flight).
    residual_sampled_pct_bw:
        The floating-base residual with the plates sampled at the frame times instead of
        processed like the kinematics (:func:`plate_wrenches`), % body weight: what a force
        step within a frame interval does to the usual comparison.
    """

    source: Path
    t_s: np.ndarray
    ik_rms_mm: np.ndarray
    ik_success: bool
    legs: dict
    fits: dict
    inputs: SlipInputs
    markers_m: np.ndarray
    residual_pct_bw: np.ndarray
    hip_torque_n_m: np.ndarray
    bending_n_m: np.ndarray
    stance_leg: np.ndarray
    residual_sampled_pct_bw: np.ndarray


def away_from_touchdowns(stance_leg: np.ndarray, frames: int = 1) -> np.ndarray:
    """``(n,)`` True on stance frames more than ``frames`` frames from a touchdown.

    The SLIP's force steps at touchdown (a pre-compressed spring, K (L0 - H0 / sin(theta0))),
    which finite differences of 200 Hz markers cannot follow: the frame at a step carries half
    of it as a residual. Residuals are also reported away from those frames.
    """
    leg = np.asarray(stance_leg).astype(str)
    on = leg != ""
    keep = on.copy()
    for k in (r.start for r in runs(leg) if r.value != ""):
        keep[max(0, k - frames): k + frames + 1] = False
    return keep


def _frame_stance(t: np.ndarray, stances) -> np.ndarray:
    legs = np.full(len(t), "", dtype=object)
    for s in stances:
        legs[(t >= s.t_s[0] - 1e-9) & (t <= s.t_s[-1] + 1e-9)] = s.leg
    return legs


def analyse_trial(
    path: str | Path,
    human: HumanModel,
    *,
    cutoff_hz: float | None = 20.0,
    forms: tuple[str, ...] = ("paper", "quadratic"),
    features: tuple[str, ...] = ("position", "velocity"),
    bootstrap: int = 0,
    plate_threshold_n: float = 50.0,
) -> TrialAnalysis:
    """Layers A and C on one C3D trial (see the module docstring).

    Parameters
    ----------
    path:
        C3D with the model's 77 markers and force plates.
    human:
        The model the markers belong to.
    cutoff_hz:
        Low-pass cut-off of the IK joint angles before differentiation, Hz (``None``: no filter,
        for noise-free data).
    forms:
        Reconstruction forms to fit.
    features:
        Feature blocks of the general quadratic form (COM - COP and COM velocity by default:
        on the twin, 1.4 mm in stance against 7.6 mm with COM - COP alone).
    bootstrap:
        Bootstrap replicates of the identification.
    plate_threshold_n:
        A plate sample with a smaller force magnitude counts as unloaded, N (about 10 SD of the
        plates' noise; noise-free data can use a tiny value).

    Raises
    ------
    InputError
        Unreadable file, or marker labels missing from the file (all of them named).
    """
    trial = read_c3d(path)
    markers = trial.require_markers()
    forces = trial.require_forces()
    idx = human.markers.order_of(markers.labels, source=str(path))  # names every missing marker
    pos = markers.positions_m[:, idx, :]
    ik = solve_ik(human, pos, settings=IKSettings())
    dt = 1.0 / markers.rate_hz
    motion = differentiate_motion(human, ik.q, dt, cutoff_hz=cutoff_hz, t0_s=markers.start_s)
    bt = body_trajectory(human, motion.q, motion.v, motion.a, markers=False)
    # Layer A: COM from the force; its initial position and velocity are the least-squares fit of
    # the integrated COM to the IK model's COM over all frames (one frame's filtered velocity
    # biased K by -30 % through the drift it starts).
    com = ComFromForce(human.total_mass_kg, *_initial_com_state(forces, markers.time_s, bt.com_m, human.total_mass_kg))
    stances = stances_from_trial(trial, com=com, foot_markers=FOOT_MARKERS)
    legs = identify_legs(stances, bootstrap=bootstrap)
    # Plates at the marker frames (the analog sample at each frame's time).
    ratio = forces.rate_hz / markers.rate_hz
    at = np.clip(np.round((markers.time_s - forces.start_s) * forces.rate_hz).astype(int), 0, forces.n_samples - 1)
    if abs(ratio - round(ratio)) > 1e-9:
        raise InputError("analog rate must be an integer multiple of the marker rate", file=path, field="ANALOG:RATE", value=forces.rate_hz)
    t = markers.time_s
    stance_leg = _frame_stance(t, stances)
    total, cop = forces.total(cop_threshold_n=50.0)
    cop_f = cop[at]
    raw = SlipInputs.from_contacts(t, bt.com_m, np.where(np.isfinite(cop_f), cop_f, np.nan), list(stance_leg),
                                   com_velocity_m_per_s=bt.com_velocity_m_per_s, flight_cop=FLIGHT_COP, source=str(path))
    inputs = sagittal_inputs(raw)
    # Eq. 3 is per axis, (alpha (COM_j - COP_j) + beta)^2: its lateral axis needs the lateral
    # state as measured; the general quadratic uses the sagittal SLIP state (sagittal_inputs).
    # The paper's form keeps the paper's phases (a stance and a flight per leg); the general
    # quadratic splits each flight at its apex where the trial has the frames for it.
    fits = {f: fit_marker_map(pos[inputs.frame], raw if f == "paper" else
                              split_flights(inputs, min_phase_frames=quadratic_terms(inputs.dim, features)),
                              marker_names=human.markers.names, form=f, features=features)
            for f in forms}
    bodies = contact_bodies(human, "prosthetic") + contact_bodies(human, "intact")
    wrenches = plate_wrenches(forces, at, dt, bodies, mass_kg=human.total_mass_kg, cutoff_hz=cutoff_hz,
                              threshold_n=plate_threshold_n)
    res = inverse_dynamics(human, motion, wrenches)
    # The plates sampled at the frame times, for comparison: a force step between frames shows
    # up here as a residual, because the differenced kinematics cannot follow it.
    sampled = [ExternalWrench(forces.force_n[at, k], np.nan_to_num(forces.cop_m[at, k]), bodies,
                              label=f"plate {lab}", threshold_n=plate_threshold_n)
               for k, lab in enumerate(forces.labels)]
    res_sampled = inverse_dynamics(human, motion, sampled)
    return TrialAnalysis(Path(path), t, ik.rms_mm, ik.success, legs, fits, inputs, pos[inputs.frame],
                         res.residual_force_pct_bw, res.hip_torque("prosthetic")[:, 0], res.blade_bending_moment_n_m,
                         stance_leg, res_sampled.residual_force_pct_bw)


def plate_wrenches(
    forces,
    frame_samples: np.ndarray,
    dt_s: float,
    bodies: tuple[str, ...],
    *,
    mass_kg: float,
    cutoff_hz: float | None,
    order: int = 4,
    threshold_n: float = 50.0,
) -> list[ExternalWrench]:
    """The plates' wrenches at the marker frames, processed exactly like the kinematics.

    The kinematic accelerations are second differences of (filtered) frame samples: a stencil's
    second difference of a position is a weighted mean of its acceleration over the stencil's
    width (:data:`rspopt.wholebody.kinematics.STENCIL_HALF_WIDTH` frames either side), so a force that
    changes within a frame interval (a touchdown, a liftoff) is seen by the kinematics only
    through that window. Comparing it with the force *sampled*
    at the frame time leaves a residual of up to half a touchdown step (Bisseling & Hof 2006,
    "Handling of impact forces in inverse dynamics"). Here each plate's force and moment about
    the lab origin are integrated twice over the analog samples (trapezoid rule), sampled at
    the frames and passed through the same filter and stencils
    (:func:`rspopt.wholebody.kinematics.differentiate_samples`): force and motion see the same window.
    The processed wrench is applied at its centre of pressure (clipped to the loaded area) with
    the rest of its moment as a free moment, so the wrench itself is preserved exactly.

    Parameters
    ----------
    forces:
        :class:`rspopt.identification.measured.ForceData`.
    frame_samples:
        ``(n_frames,)`` index of the analog sample at each marker frame (an integer ratio).
    dt_s:
        Marker frame interval, s.
    bodies:
        Candidate contact bodies (:func:`rspopt.wholebody.inverse_dynamics.contact_bodies`).
    mass_kg:
        Body mass (gravity's share of each plate is processed with it), kg.
    cutoff_hz, order:
        The kinematics' low-pass filter (``None``: none).
    threshold_n:
        Analog samples of a plate with a smaller force magnitude are unloaded (their noise and
        meaningless centre of pressure are dropped), N.
    """
    t = forces.time_s
    n_plates = len(forces.labels)
    # Gravity is processed with the force (a share per plate, added back afterwards): the
    # kinematics' COM is a parabola in flight, and a filter treats a parabola near the ends
    # of the record differently from a constant; only the sum enters Newton's law.
    share = np.array([0.0, mass_kg * GRAVITY_M_PER_S2 / n_plates, 0.0])
    out = []
    for k, lab in enumerate(forces.labels):
        f = forces.force_n[:, k]
        loaded = np.all(np.isfinite(f), axis=1) & (np.linalg.norm(np.nan_to_num(f), axis=1) > threshold_n)
        f = np.where(loaded[:, None], f, 0.0)
        cop = np.where(loaded[:, None], np.nan_to_num(forces.cop_m[:, k]), 0.0)
        free = np.where(loaded[:, None], np.nan_to_num(forces.free_moment_nm[:, k]), 0.0)
        w = np.hstack([f - share, np.cross(cop, f) + free])  # force less gravity's share, moment about the origin
        pos = cumulative_trapezoid(cumulative_trapezoid(w, t, axis=0, initial=0.0), t, axis=0, initial=0.0)
        wf = differentiate_samples(pos[frame_samples], dt_s, cutoff_hz=cutoff_hz, order=order)[2]
        force, moment = wf[:, :3] + share, wf[:, 3:]
        # COP on the floor (y = 0): M = p x F gives p_x = M_z / F_y, p_z = -M_x / F_y.
        if loaded.any():
            lo, hi = cop[loaded].min(axis=0), cop[loaded].max(axis=0)
        else:
            lo = hi = np.zeros(3)
        with np.errstate(invalid="ignore", divide="ignore"):
            point = np.column_stack([moment[:, 2] / force[:, 1], np.zeros(len(force)), -moment[:, 0] / force[:, 1]])
        point = np.clip(np.where(np.isfinite(point), point, 0.5 * (lo + hi)), lo, hi)
        free_moment = moment - np.cross(point, force)
        out.append(ExternalWrench(force, point, bodies, free_moment, label=f"plate {lab}", threshold_n=1e-9))
    return out


def split_flights(inputs: SlipInputs, *, min_frames: int = 6, min_phase_frames: int = 0,
                  phases: Sequence[str] | None = None) -> SlipInputs:
    """Each flight phase split at its apex: ``"flight:L:rise"`` up to the highest COM frame of
    that flight, ``"flight:L:fall"`` after it (lab frame, y up).

    A swing leg travels a metre and more relative to the COM in one flight; one quadratic in the
    SLIP state over the whole flight fitted its ends worst (3.5 mm mean, up to 9 mm next to a
    contact). The apex is an event of the SLIP itself, so a simulated motion splits the same
    way.

    Parameters
    ----------
    inputs:
        The SLIP state per frame; a run of a phase ends at a label change or a time gap (the
        joint inputs of several trials).
    min_frames:
        A half of fewer frames (a flight cut by the record's start or end) joins the other
        half's label.
    min_phase_frames:
        A flight label is left whole when either of its halves would have fewer frames in all
        (a map needs as many frames per phase as it has coefficients).
    phases:
        Split only the labels whose two halves are among these (a fitted map's phases).
    """
    phase = list(inputs.phase)
    n = len(phase)
    dt = np.diff(inputs.t_s)
    gap = dt > 1.5 * float(np.median(dt)) if n > 2 else np.zeros(max(n - 1, 0), bool)
    for run in runs(phase, breaks=gap):
        k, j = run.start, run.stop - 1
        if run.value.startswith("flight:") and j > k:
            top = k + int(np.argmax(inputs.com_m[k:j + 1, 1]))
            if top - k + 1 < min_frames:
                top = k - 1
            elif j - top < min_frames:
                top = j
            for i in range(k, j + 1):
                phase[i] = f"{run.value}:{'rise' if i <= top else 'fall'}"
    for base in {p for p in inputs.phase if p.startswith("flight:")}:
        halves = (f"{base}:rise", f"{base}:fall")
        counts = [phase.count(h) for h in halves]
        if min(counts) < min_phase_frames or (phases is not None and not set(halves) <= set(phases)):
            phase = [base if p in halves else p for p in phase]
    return SlipInputs(inputs.t_s, inputs.com_m, inputs.cop_m, inputs.com_velocity_m_per_s, tuple(phase),
                      inputs.in_stance, inputs.frame, inputs.source)


def sagittal_inputs(inputs: SlipInputs, reference: SlipInputs | None = None) -> SlipInputs:
    """The SLIP state without its lateral part: the planar SLIP has no lateral state.

    The lateral COM - COP is set to its mean per phase (of ``reference``, default ``inputs``
    itself) and the lateral COM velocity to zero. On lab data those two are marker and plate
    noise of a millimetre; as features of the quadratic map they were fitted like signal, and a
    simulated SLIP (lateral COM velocity exactly 0) then sat outside their range or on their
    overfitted terms (metre errors at the swing foot in a long flight).
    """
    ref = inputs if reference is None else reference
    com, cop, vel = inputs.com_m.copy(), inputs.cop_m.copy(), inputs.com_velocity_m_per_s.copy()
    if inputs.dim == 3:
        vel[:, 2] = 0.0
        for ph in inputs.phase_names():
            m, mr = inputs.phase_mask(ph), ref.phase_mask(ph)
            if mr.any():
                # Both from the reference, so that the feature is the same number, to the last
                # bit, in the training data and in a reconstruction.
                cop[m, 2] = float(np.mean(ref.cop_m[mr, 2]))
                com[m, 2] = cop[m, 2] + float(np.mean(ref.com_m[mr, 2] - ref.cop_m[mr, 2]))
    return SlipInputs(inputs.t_s, com, cop, vel, inputs.phase, inputs.in_stance, inputs.frame, inputs.source)


def _initial_com_state(forces, t_frames: np.ndarray, com_m: np.ndarray, mass_kg: float) -> tuple[tuple, tuple]:
    """COM position and velocity at the first force sample that best match ``com_m`` at the frames."""
    t = forces.time_s
    acc = forces.force_n.sum(axis=1) / mass_kg - _G
    vel = cumulative_trapezoid(acc, t, axis=0, initial=0.0)
    pos = cumulative_trapezoid(vel, t, axis=0, initial=0.0)
    inside = (t_frames >= t[0]) & (t_frames <= t[-1])
    tf = t_frames[inside]
    integ = np.column_stack([np.interp(tf, t, pos[:, j]) for j in range(3)])
    A = np.column_stack([np.ones_like(tf), tf - t[0]])
    coef = np.linalg.lstsq(A, com_m[inside] - integ, rcond=None)[0]
    return tuple(float(c) for c in coef[0]), tuple(float(c) for c in coef[1])


@dataclass(frozen=True)
class SimBlade:
    """A blade to simulate: prosthetic leg stiffness (N/m) and damping (N s/m).

    ``base`` is the twin recording whose legs, touchdown rule, speed, whole-body model (blade
    shape) and reconstruction map the blade is simulated with (``""``: the study's
    ``map_recording``).
    """

    name: str
    K: float
    D: float
    label: str
    base: str = ""


@dataclass(frozen=True)
class BladeRun:
    """One simulated blade through reconstruction, IK and ID.

    Attributes
    ----------
    blade:
        The blade.
    t_s:
        Frame times, s.
    stance_leg:
        Per frame.
    ik_rms_mm:
        IK marker residual per frame, mm.
    ik_success:
        Every IK frame converged.
    residual_pct_bw:
        Floating-base residual force per frame with the SLIP contact force, after the pelvis
        shift that puts the model's COM on the SLIP's, % body weight.
    residual_before_alignment_pct_bw:
        The same for the IK motion as it is (the reconstruction's own dynamic consistency).
    com_error_mm:
        Distance of the reconstructed (IK) model's COM from the SLIP COM per frame, mm.
    hip_torque_n_m:
        Prosthetic hip flexion-extension torque per frame (extensor +), N m.
    bending_n_m:
        ``(n, n_blade_joints)`` blade bending moment, N m.
    outside_training_fraction:
        Frames whose SLIP state lies outside the map's training range.
    n_prosthetic_stances:
        Prosthetic stances in the run.
    step_lengths_m:
        Distances between successive COPs of the simulated SLIP, m (how regular its gait is).
    ik_failed_frames:
        Frames on which inverse kinematics did not converge.
    """

    blade: SimBlade
    t_s: np.ndarray
    stance_leg: np.ndarray
    ik_rms_mm: np.ndarray
    ik_success: bool
    residual_pct_bw: np.ndarray
    residual_before_alignment_pct_bw: np.ndarray
    com_error_mm: np.ndarray
    hip_torque_n_m: np.ndarray
    bending_n_m: np.ndarray
    outside_training_fraction: float
    n_prosthetic_stances: int
    step_lengths_m: tuple[float, ...]
    ik_failed_frames: int = 0
    q: np.ndarray | None = field(default=None, repr=False)


def simulate_blade(
    blade: SimBlade,
    base: Biped,
    human: HumanModel,
    fit,
    twin_inputs: SlipInputs,
    twin_markers_m: np.ndarray,
    *,
    settings: TwinSettings,
    n_stances: int = 4,
    rate_hz: float = 200.0,
    cutoff_hz: float | None = 20.0,
    ik_max_iterations: int = 1000,
    blend_frames: int = 3,
    markers_m: np.ndarray | None = None,
    sprint: tuple | None = None,
) -> BladeRun:
    """Simulate the SLIP with ``blade`` on ``base``'s legs, reconstruct, run IK and ID.

    The SLIP sprint follows the control strategy of the base twin's ``settings``
    (:func:`rspopt.wholebody.twin.slip_sprint`: by default every touchdown placed to hold the twin's
    speed and flight apex, so a softer or stiffer blade changes the touchdown, not the speed)
    and lasts ``n_stances`` stances, prosthetic leg first; the lateral COP of
    each leg is its mean in the training data and the lateral COM - COP the training data's mean
    in each phase (the planar SLIP has no lateral state); the COP constraint holds
    :data:`CONTACT_MARKERS` within 1 mm of their mean course over a stance in the twins.

    ``markers_m`` (frames from the same start, at ``rate_hz``) replaces the reconstruction: with
    the true markers of the twin that wore the blade, the run shows what a perfect
    reconstruction would give through the same IK, filter and ID. ``sprint`` is the blade's
    ``(steps, start)`` from :func:`rspopt.wholebody.twin.slip_sprint` when already made (the
    same for both ways of one blade).
    """
    biped = base.with_blade(K=blade.K, D=blade.D)
    g = GRAVITY_M_PER_S2
    try:
        steps, start = slip_sprint(biped, settings, n_stances, g=g) if sprint is None else sprint
    except InputError as err:
        raise InputError(err.reason, field=f"blades.{blade.name}", value=blade.K) from None
    t_end = float(steps.t_liftoff_s[n_stances - 1]) + 0.02
    t = np.arange(int(t_end * rate_hz) + 1) / rate_hz
    s = slip_samples(biped, steps, t, start, g)
    names = np.array(["", "prosthetic", "intact"], dtype=object)
    legs = names[s["leg"] + 1]
    lat = {leg: float(np.mean(twin_inputs.cop_m[[p == f"stance:{leg}" for p in twin_inputs.phase], 2])) for leg in ("prosthetic", "intact")}
    com = np.column_stack([s["state"][:, :2], np.zeros(len(t))])
    vel = np.column_stack([s["state"][:, 2:], np.zeros(len(t))])
    cop = np.column_stack([s["cop_x"], np.zeros(len(t)), [lat.get(l, 0.0) for l in legs]])
    inputs = SlipInputs.from_contacts(t, com, cop, list(legs), com_velocity_m_per_s=vel, flight_cop=FLIGHT_COP,
                                      source=f"SLIP {blade.name}")
    # The planar SLIP has no lateral state: its lateral COM - COP is the training data's in each
    # phase (see sagittal_inputs).
    inputs = sagittal_inputs(split_flights(inputs, phases=fit.map.phase_names()), twin_inputs)
    if markers_m is None:
        contact = ContactConstraint.from_data(twin_markers_m, twin_inputs, marker_names=fit.map.marker_names,
                                              contact_markers=CONTACT_MARKERS)
        rec = reconstruct(fit.map, inputs, contact=contact, blend_frames=blend_frames)
        positions, outside = np.asarray(rec.markers_m), rec.outside_training_fraction
    else:
        if len(markers_m) < inputs.n_frames:
            raise InputError(f"needs at least {inputs.n_frames} frames", field="markers_m", value=len(markers_m))
        positions, outside = np.asarray(markers_m)[inputs.frame], 0.0
    # Reconstructed markers are not a rigid body: Gauss-Newton on a least-squares problem with
    # a non-zero residual converges linearly, so a frame may need more than the 30 iterations
    # that suffice for measured markers; the convergence test itself is unchanged.
    ik = solve_ik(human, positions, settings=IKSettings(max_iterations=ik_max_iterations))
    motion = differentiate_motion(human, ik.q, 1.0 / rate_hz, cutoff_hz=cutoff_hz, t0_s=float(inputs.t_s[0]))
    k = inputs.frame
    dt = 1.0 / rate_hz
    bt = body_trajectory(human, motion.q, motion.v, motion.a, markers=False)
    com_error_mm = 1e3 * np.linalg.norm(bt.com_m - com[k], axis=1)
    # The SLIP's contact force goes through the same processing as a lab's plates
    # (plate_wrenches: integrated twice at 2 kHz, sampled at the frames, filtered and
    # differenced like the kinematics), and the pelvis is shifted so that the model's COM
    # follows the SLIP COM through that same filter (the kinodynamic step): force and motion
    # then see one window. With the force sampled raw and the COM unfiltered, the force step at
    # touchdown met filtered limb motion and put 100-250 N m into the hip at touchdown and liftoff.
    ratio = 10
    tf = np.arange(len(t) * ratio) / (rate_hz * ratio)
    sf = slip_samples(biped, steps, tf, start, g)
    force = np.zeros((len(tf), 2, 3))
    point = np.zeros((len(tf), 2, 3))
    for j, leg in enumerate(("prosthetic", "intact")):
        on = sf["leg"] == j
        force[on, j] = sf["ground_force"][on]
        point[on, j] = np.column_stack([sf["cop_x"][on], np.zeros(on.sum()), np.full(on.sum(), lat[leg])])
    slip_force = ForceData(("SLIP prosthetic", "SLIP intact"), rate_hz * ratio, force, point, np.zeros_like(force))
    bodies = contact_bodies(human, "prosthetic") + contact_bodies(human, "intact")
    wrenches = plate_wrenches(slip_force, k * ratio, dt, bodies, mass_kg=human.total_mass_kg, cutoff_hz=cutoff_hz,
                              threshold_n=1e-6)
    com_f, vel_f, acc_f = differentiate_samples(com[k], dt, cutoff_hz=cutoff_hz)
    aligned = align_com(human, motion, com_f, vel_f, acc_f)
    raw = inverse_dynamics(human, motion, wrenches)
    idr = inverse_dynamics(human, aligned, wrenches)
    return BladeRun(blade, inputs.t_s, legs[k], ik.rms_mm, ik.success, idr.residual_force_pct_bw, raw.residual_force_pct_bw,
                    com_error_mm,
                    idr.hip_torque("prosthetic")[:, 0], idr.blade_bending_moment_n_m, outside,
                    int(sum(1 for l in steps.leg[:n_stances] if l == "prosthetic")),
                    tuple(float(d) for d in np.diff(steps.cop_x_m[:n_stances])), int(np.sum(~ik.converged)), ik.q)


def stance_profile(values: np.ndarray, stance_leg: np.ndarray, leg: str = "prosthetic", n: int = 51) -> np.ndarray:
    """Mean of ``values`` (n_frames, ...) over the complete stances of ``leg``, on 0-100 % of stance.

    Returns ``(n, ...)``; NaN rows when the leg has no stance of at least 3 frames. NaN values
    (frames left out) are skipped in the mean over stances.
    """
    stances = true_runs(np.asarray(stance_leg) == leg, min_length=3)
    values = np.asarray(values, dtype=float)
    if not stances:
        return np.full((n,) + values.shape[1:], np.nan)
    u = np.linspace(0, 1, n)
    out = []
    for a, b in stances:
        x = np.linspace(0, 1, b - a)
        out.append(np.stack([np.interp(u, x, c) for c in values[a:b].reshape(b - a, -1).T], axis=1).reshape((n,) + values.shape[1:]))
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
            return np.nanmean(out, axis=0)


def joint_inputs(analyses: list[TrialAnalysis]) -> tuple[SlipInputs, np.ndarray]:
    """The SLIP inputs and markers of several trials as one training set (times shifted apart)."""
    t, parts, off = [], [a.inputs for a in analyses], 0.0
    for i in parts:
        t.append(i.t_s - i.t_s[0] + off)
        off = t[-1][-1] + 1.0
    joint = SlipInputs(np.concatenate(t), np.vstack([i.com_m for i in parts]), np.vstack([i.cop_m for i in parts]),
                       np.vstack([i.com_velocity_m_per_s for i in parts]), sum((i.phase for i in parts), ()),
                       np.concatenate([i.in_stance for i in parts]), np.concatenate([i.frame for i in parts]),
                       source=" + ".join(str(a.source.name) for a in analyses))
    return joint, np.concatenate([a.markers_m for a in analyses])


def step_sampling_bound_pct_bw(trial, t_frames_s: np.ndarray) -> np.ndarray:
    """``(n_frames,)`` what the plates' sampling of the twin's force steps can leave, % BW.

    The paper's SLIP lands pre-compressed, so its leg force steps at touchdown (and, with
    damping, a little at liftoff), at a time between two analog samples. Integrating the
    samples (trapezoid rule) puts the step at the middle of that sample interval, up to
    ``dt_a / 2`` from the truth: the doubly integrated force then differs from the truth by a
    ramp of slope ``|dF| dt_a / 2`` starting at the step. The bound is that ramp passed through
    the kinematics' own differentiation (:func:`rspopt.wholebody.kinematics.differentiate_samples`, no
    filter: the noise-free check), so it is exact for the stencil in use; it is zero on frames
    whose stencil does not reach a step.
    """
    cfg = trial.settings
    h, dta = 1.0 / cfg.marker_rate_hz, 1.0 / cfg.force_rate_hz
    weight = trial.biped.mass_kg * GRAVITY_M_PER_S2
    out = np.zeros(len(t_frames_s))
    ft = trial.force_t_s
    for i, (ta, tb) in enumerate(zip(trial.steps["t_touchdown_s"], trial.steps["t_liftoff_s"])):
        ja, jb = int(np.searchsorted(ft, ta)), int(np.searchsorted(ft, tb)) - 1  # first and last sample in stance
        for t0, j in ((ta, ja), (tb, jb)):
            if not 0 <= j < len(ft):
                continue
            jump = float(np.linalg.norm(trial.plate_force_true_n[j, i]))
            ramp = np.maximum(0.0, t_frames_s - t0)
            response = np.abs(differentiate_samples(ramp, h, cutoff_hz=None)[2])
            # A frame whose stencil does not reach the kink sees a straight line: exactly zero
            # (what is left there is round-off of the ramp's large values).
            response[np.abs(t_frames_s - t0) >= STENCIL_HALF_WIDTH * h] = 0.0
            out += 100.0 * jump * (dta / 2) * response / weight
    return out
