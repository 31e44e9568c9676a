"""Inverse dynamics against Newton-Euler for the whole body, blade statics and the full pipeline."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from rspopt.errors import InputError
from rspopt.params import GRAVITY_M_PER_S2, paper_subject
from rspopt.wholebody.human import LAB_FROM_MODEL, build_human
from rspopt.wholebody.inverse_dynamics import (
    ExternalWrench,
    contact_bodies,
    ground_wrench_from_motion,
    inverse_dynamics,
    slip_contact,
)
from rspopt.wholebody.kinematics import (
    Motion,
    body_trajectory,
    differentiate_motion,
    solve_ik,
    synthetic_motion,
)

DT = 0.005


@pytest.fixture(scope="module")
def amputee():
    return build_human(paper_subject())


@pytest.fixture(scope="module")
def motion(amputee):
    return synthetic_motion(amputee, np.arange(60) * DT, speed_m_per_s=7.11, amplitude_rad=0.1, seed=5)


def _momentum_by_bodies(human, q, v):
    """Linear and angular (about the COM) momentum summed body by body, with numpy only."""
    model = human.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    masses, coms, vels, spins = [], [], [], []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass == 0:
            continue
        placement = data.oMi[j]
        rot = placement.rotation
        omega = rot @ data.v[j].angular
        com = placement.translation + rot @ inertia.lever
        vel = rot @ data.v[j].linear + np.cross(omega, rot @ inertia.lever)
        masses.append(inertia.mass)
        coms.append(com)
        vels.append(vel)
        spins.append(rot @ inertia.inertia @ rot.T @ omega)
    m = np.array(masses)
    c = (m[:, None] * np.array(coms)).sum(0) / m.sum()
    lin = (m[:, None] * np.array(vels)).sum(0)
    ang = sum(mi * np.cross(ci - c, vi) + si for mi, ci, vi, si in zip(m, coms, vels, spins))
    return lin, ang


def test_rnea_residual_equals_the_rate_of_whole_body_momentum(amputee):
    """Without contacts, the residual at the floating base is the whole external wrench: it must
    equal dh/dt - m g, with h summed body by body and differentiated in time numerically."""
    t = np.array([0.13, 0.21])
    eps = 1e-5
    for tk in t:
        mid = synthetic_motion(amputee, np.array([tk]), speed_m_per_s=7.0, seed=9)
        plus = synthetic_motion(amputee, np.array([tk + eps]), speed_m_per_s=7.0, seed=9)
        minus = synthetic_motion(amputee, np.array([tk - eps]), speed_m_per_s=7.0, seed=9)
        lp, ap = _momentum_by_bodies(amputee, plus.q[0], plus.v[0])
        lm, am = _momentum_by_bodies(amputee, minus.q[0], minus.v[0])
        dlin, dang = (lp - lm) / (2 * eps), (ap - am) / (2 * eps)
        result = inverse_dynamics(amputee, mid)
        weight = np.array([0, -amputee.total_mass_kg * GRAVITY_M_PER_S2, 0])  # lab y is up
        np.testing.assert_allclose(result.residual_force_n[0], dlin - weight, atol=1e-4 * np.abs(dlin).max() + 1e-6)
        np.testing.assert_allclose(result.residual_moment_n_m[0], dang, atol=1e-4 * np.abs(dang).max() + 1e-6)
        # Pinocchio's own centroidal dynamics say the same.
        data = amputee.model.createData()
        pin.computeCentroidalMomentumTimeVariation(amputee.model, data, mid.q[0], mid.v[0], mid.a[0])
        np.testing.assert_allclose(result.residual_force_n[0], data.dhg.linear - weight, atol=1e-9)
        np.testing.assert_allclose(result.residual_moment_n_m[0], data.dhg.angular, atol=1e-9)


def test_consistent_ground_wrench_leaves_no_residual(amputee, motion):
    force, cop, free = ground_wrench_from_motion(amputee, motion)
    assert np.all(force[:, 1] > 0) and np.allclose(cop[:, 1], 0.0)  # pushed up, COP on the floor
    assert np.allclose(free[:, [0, 2]], 0.0)  # the free moment is about the vertical
    contact = ExternalWrench(force, cop, contact_bodies(amputee, "prosthetic"), free, label="blade")
    result = inverse_dynamics(amputee, motion, [contact])
    assert result.residual_force_pct_bw.max() < 1e-9
    assert np.abs(result.residual_moment_n_m).max() < 1e-8
    # Total external force = m (a_com + g): Newton for the whole body.
    traj = body_trajectory(amputee, motion.q, motion.v, motion.a)
    np.testing.assert_allclose(force, traj.mass_kg * (traj.com_acceleration_m_per_s2 + [0, GRAVITY_M_PER_S2, 0]), atol=1e-8)
    # The same load on the foot instead changes the joints, not the balance of the whole body.
    on_foot = inverse_dynamics(amputee, motion, [dataclasses.replace(contact, bodies=contact_bodies(amputee, "intact"))])
    assert on_foot.residual_force_pct_bw.max() < 1e-9
    assert np.abs(on_foot.hip_torque("prosthetic") - result.hip_torque("prosthetic")).max() > 1.0


def test_ik_to_id_pipeline_residual_below_one_percent_of_body_weight(amputee, motion):
    """Markers -> IK -> differentiation -> RNEA with the consistent contact: < 1 % BW."""
    traj = body_trajectory(amputee, motion.q, motion.v, motion.a)
    force, cop, free = ground_wrench_from_motion(amputee, motion)
    ik = solve_ik(amputee, traj.marker_positions_m).require_success()
    estimated = differentiate_motion(amputee, ik.q, DT, cutoff_hz=None)
    contact = ExternalWrench(force, cop, contact_bodies(amputee, "prosthetic"), free)
    result = inverse_dynamics(amputee, estimated, [contact])
    assert result.residual_force_pct_bw[2:-2].max() < 1.0
    exact = inverse_dynamics(amputee, motion, [contact])
    hip = result.hip_torque("prosthetic")[2:-2]
    assert np.abs(hip - exact.hip_torque("prosthetic")[2:-2]).max() < 0.02 * np.abs(exact.hip_torque("prosthetic")).max() + 1.0


def test_blade_bending_moment_is_the_cantilever_moment_of_the_ground_force(amputee):
    """Static blade, no gravity: the internal moment at each blade joint balances the moment of
    the ground force about that joint (the distal part is in equilibrium)."""
    model = pin.Model(amputee.model)
    model.gravity = pin.Motion.Zero()
    weightless = dataclasses.replace(amputee, model=model)
    q = amputee.neutral_configuration()
    still = Motion(np.zeros(1), q[None], np.zeros((1, model.nv)), np.zeros((1, model.nv)))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    point = data.oMf[model.getFrameId("r_blade_bottom")].translation
    force = np.array([[-100.0, 1800.0, -20.0]])  # lab: backwards, up, a little medial
    contact = ExternalWrench(force, point[None], contact_bodies(amputee, "prosthetic"))
    result = inverse_dynamics(weightless, still, [contact])
    assert result.contact_body["contact"][0] == amputee.sites["r_blade_bottom"][0]
    carrying = int(amputee.sites["r_blade_bottom"][0].split("_")[-1])
    for k, joint in enumerate(amputee.blade_joints):
        centre = data.oMi[amputee.wrench_joint_id(joint)].translation
        expected_lab = -np.cross(point - centre, force[0]) if k < carrying else np.zeros(3)
        expected = LAB_FROM_MODEL.T @ expected_lab  # body frames are the model frame here
        np.testing.assert_allclose(result.joint_moment(joint)[0], expected, atol=1e-9)
        assert abs(result.blade_bending_moment_n_m[0, k] - expected[1]) < 1e-9
    # Loading the blade bends it (a mostly vertical force ahead of the attachment).
    assert abs(result.blade_bending_moment_n_m[0, 0]) > 50.0


def test_contact_goes_to_the_blade_segment_under_the_cop(amputee):
    q = amputee.neutral_configuration()
    data = amputee.model.createData()
    pin.forwardKinematics(amputee.model, data, q)
    still = Motion(np.zeros(1), q[None], np.zeros((1, amputee.model.nv)), np.zeros((1, amputee.model.nv)))
    for seg in (3, 5, 6):
        body = f"r_blade_{seg}"
        p0, p1 = (np.array(p) for p in amputee.contact_lines[body])
        jid = amputee.wrench_joint_id(amputee.bone(body).joint)
        mid = data.oMi[jid].act(0.5 * (p0 + p1))
        contact = ExternalWrench(np.array([[0.0, 0.0, 500.0]]), mid[None], contact_bodies(amputee, "prosthetic"))
        assert inverse_dynamics(amputee, still, [contact]).contact_body["contact"][0] == body


def test_bad_wrench_input_is_named(amputee, motion):
    with pytest.raises(InputError, match="blade.force_n"):
        ExternalWrench(np.zeros((3, 2)), np.zeros((3, 2)), ("r_blade_6",), label="blade")
    with pytest.raises(InputError, match="frames"):
        inverse_dynamics(amputee, motion, [ExternalWrench(np.ones((2, 3)), np.zeros((2, 3)), ("l_foot",))])
    with pytest.raises(InputError, match="leg"):
        contact_bodies(amputee, "middle")
    able = build_human(paper_subject(able_bodied=True))
    with pytest.raises(InputError, match="able-bodied"):
        contact_bodies(able, "prosthetic")
    assert contact_bodies(able, "left") == ("l_foot", "l_toes")


def test_slip_force_becomes_a_push_along_the_leg(amputee):
    com = np.array([[0.0, 0.95], [0.1, 0.93], [0.2, 0.96]])
    cop = np.array([[0.3, 0.0], [0.3, 0.0], [0.3, 0.0]])
    force = np.array([-1500.0, -2000.0, 10.0])  # the last frame is in tension: lifted off
    w = slip_contact(amputee, "prosthetic", com, cop, force)
    assert w.bodies == contact_bodies(amputee, "prosthetic")
    np.testing.assert_array_equal(w.active(), [True, True, False])
    for k in range(2):
        direction = np.append(com[k] - cop[k], 0.0)
        direction /= np.linalg.norm(direction)
        np.testing.assert_allclose(w.force_n[k], -force[k] * direction, atol=1e-9)  # pushes the COM away
    assert w.point_m[0, 2] == pytest.approx(-amputee.bone("r_residual_thigh").origin_m[1])
    assert w.point_m[0, 2] > 0  # the right leg is on lab +z


def test_contact_pick_over_all_frames_is_the_scalar_loops_on_recorded_frames():
    # Oracle: the per-frame scalar loop over the contact lines, at every loaded frame of the
    # shipped Xtreme twin's plates (through IK of its recorded markers), including the frames
    # where two lines are near-tied and the loop decides.
    from pathlib import Path

    from rspopt.identification.measured import read_c3d
    from rspopt.wholebody.inverse_dynamics import _ContactLines, _body_joint, _nearest_body
    from rspopt.wholebody.twin import twin_human

    path = Path(__file__).resolve().parents[1] / "results" / "wholebody_sprinter" / "twin_xtreme.c3d"
    human = twin_human("xtreme")
    trial = read_c3d(path)
    markers, forces = trial.require_markers(), trial.require_forces()
    frames = slice(None)
    ik = solve_ik(human, markers.positions_m[frames, human.markers.order_of(markers.labels)])
    at = np.round((markers.time_s[frames] - forces.start_s) * forces.rate_hz).astype(int)
    bodies = contact_bodies(human, "prosthetic") + contact_bodies(human, "intact")
    lines = [(_body_joint(human, b), np.array(human.contact_lines[b][0]), np.array(human.contact_lines[b][1]))
             for b in bodies]
    contact = _ContactLines(lines)
    model, data = human.model, human.model.createData()
    placements = np.empty((len(ik.q), len(lines), 4, 4))
    for k, q in enumerate(ik.q):
        pin.forwardKinematics(model, data, q)
        placements[k] = [data.oMi[j].homogeneous for j in contact.joints]
    checked = 0
    for plate in range(forces.force_n.shape[1]):
        loaded = np.linalg.norm(forces.force_n[at, plate], axis=1) > 50.0
        points = np.nan_to_num(forces.cop_m[at, plate])
        picks, ties = contact.nearest(placements[loaded], points[loaded])
        for i, k in enumerate(np.flatnonzero(loaded)):
            pin.forwardKinematics(model, data, ik.q[k])
            scalar = _nearest_body(data, lines, points[k])
            assert (picks[i] if picks[i] >= 0 else _nearest_body(data, lines, points[k], ties[i] or None)) == scalar
            checked += 1
    assert checked >= 100  # every stance frame of the seven plates
