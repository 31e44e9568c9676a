"""Inverse kinematics, differentiation and whole-body kinematic quantities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rspopt.errors import InputError, SolverFailure
from rspopt.params import paper_subject
from rspopt.wholebody.human import build_human, marker_positions
from rspopt.wholebody.kinematics import (
    IKSettings,
    MarkerKinematics,
    align_com,
    body_trajectory,
    differentiate_motion,
    solve_ik,
    synthetic_motion,
)

DT = 0.005  # 200 Hz, as the study's motion capture


@pytest.fixture(scope="module")
def amputee():
    return build_human(paper_subject())


@pytest.fixture(scope="module")
def motion(amputee):
    return synthetic_motion(amputee, np.arange(40) * DT, speed_m_per_s=7.11, amplitude_rad=0.15, seed=3)


@pytest.fixture(scope="module")
def trajectory(amputee, motion):
    return body_trajectory(amputee, motion.q, motion.v, motion.a)


def test_marker_jacobian_matches_finite_differences(amputee, motion):
    kin = MarkerKinematics(amputee)
    q = motion.q[7]
    p, jac = kin.positions_and_jacobians(q)
    rng = np.random.default_rng(0)
    dq = rng.normal(size=amputee.model.nv)
    eps = 1e-6
    fd = (kin.positions(pin.integrate(amputee.model, q, eps * dq)) - kin.positions(pin.integrate(amputee.model, q, -eps * dq))) / (2 * eps)
    np.testing.assert_allclose(jac @ dq, fd, atol=1e-7)
    np.testing.assert_allclose(p, marker_positions(amputee, q), atol=1e-13)


def test_ik_recovers_the_joint_angles_of_a_known_motion(amputee, motion, trajectory):
    result = solve_ik(amputee, trajectory.marker_positions_m).require_success()
    assert result.rms_mm.max() < 1e-6
    err = np.array([pin.difference(amputee.model, a, b) for a, b in zip(result.q, motion.q)])
    assert np.abs(err).max() < 1e-7
    assert result.iterations[1:].max() <= 10  # warm start: a few steps per frame


def test_ik_with_noisy_markers_reports_the_noise_and_stays_close(amputee, motion, trajectory):
    rng = np.random.default_rng(1)
    noisy = trajectory.marker_positions_m[:10] + rng.normal(scale=0.002, size=trajectory.marker_positions_m[:10].shape)
    result = solve_ik(amputee, noisy)
    assert result.success
    # A least-squares fit of 70 coordinates to 231 noisy values leaves sqrt(161/231) of the
    # 2 mm * sqrt(3) per-marker noise.
    expected = 2.0 * np.sqrt(3) * np.sqrt((231 - 70) / 231)
    assert 0.7 * expected < np.median(result.rms_mm) < 1.2 * expected
    err = np.array([pin.difference(amputee.model, a, b) for a, b in zip(result.q, motion.q[:10])])
    assert np.abs(err[:, :3]).max() < 0.01  # pelvis position within 1 cm


def test_ik_reads_labelled_columns_in_any_order_and_skips_occluded_markers(amputee, motion, trajectory):
    names = list(amputee.markers.names)
    order = np.random.default_rng(2).permutation(len(names))
    data = trajectory.marker_positions_m[:5, order].copy()
    labels = [names[i] for i in order] + ["FP1"]
    data = np.concatenate([data, np.zeros((5, 1, 3))], axis=1)
    data[2, 0] = np.nan  # one marker occluded in one frame
    result = solve_ik(amputee, data, labels=labels)
    assert result.success and result.rms_mm.max() < 1e-6
    err = np.array([pin.difference(amputee.model, a, b) for a, b in zip(result.q, motion.q[:5])])
    assert np.abs(err).max() < 1e-7


def test_missing_markers_are_named(amputee, trajectory):
    names = list(amputee.markers.names)
    keep = [i for i, n in enumerate(names) if n not in ("RTRAG", "RBL10")]
    with pytest.raises(InputError, match="RTRAG, RBL10"):
        solve_ik(amputee, trajectory.marker_positions_m[:2, keep], labels=[names[i] for i in keep], source="sprint.c3d")
    with pytest.raises(InputError, match="shape"):
        solve_ik(amputee, np.zeros((3, 77)))


def test_unconverged_ik_is_reported_as_failed(amputee, trajectory):
    result = solve_ik(amputee, trajectory.marker_positions_m[:2] * 1.5, settings=IKSettings(max_iterations=1))
    assert not result.success
    with pytest.raises(SolverFailure):
        result.require_success()


def test_differentiation_recovers_velocities_and_accelerations(amputee, motion):
    m = differentiate_motion(amputee, motion.q, DT, cutoff_hz=None)
    inner = slice(2, -2)
    scale_v = np.abs(motion.v).max()
    scale_a = np.abs(motion.a).max()
    # Central differences at 200 Hz of a 2 + 4 Hz motion: errors ~(w dt)^2 / 6 of the amplitude.
    assert np.abs(m.v - motion.v)[inner].max() < 2e-3 * scale_v
    assert np.abs(m.a - motion.a)[inner].max() < 5e-3 * scale_a
    err = np.array([pin.difference(amputee.model, a, b) for a, b in zip(m.q, motion.q)])
    assert np.abs(err).max() < 1e-12
    with pytest.raises(InputError, match="cutoff_hz"):
        differentiate_motion(amputee, motion.q, DT, cutoff_hz=150.0)


def test_body_trajectory_is_consistent_with_its_own_derivatives(amputee, motion, trajectory):
    # COM velocity and acceleration against central differences of the COM position, linear
    # momentum = m v_com, and the markers are the forward kinematics.
    com = trajectory.com_m
    fd_v = (com[2:] - com[:-2]) / (2 * DT)
    np.testing.assert_allclose(trajectory.com_velocity_m_per_s[1:-1], fd_v, atol=2e-3 * np.abs(fd_v).max())
    fd_a = (com[2:] - 2 * com[1:-1] + com[:-2]) / DT**2
    np.testing.assert_allclose(trajectory.com_acceleration_m_per_s2[1:-1], fd_a, atol=5e-3 * np.abs(fd_a).max())
    np.testing.assert_allclose(trajectory.centroidal_momentum[:, :3], trajectory.mass_kg * trajectory.com_velocity_m_per_s, atol=1e-9)
    np.testing.assert_allclose(trajectory.centroidal_momentum_rate[:, :3], trajectory.mass_kg * trajectory.com_acceleration_m_per_s2, atol=1e-8)
    np.testing.assert_allclose(trajectory.marker_positions_m[5], marker_positions(amputee, motion.q[5]), atol=1e-12)
    assert abs(trajectory.mass_kg - 66.5) < 1e-9


def test_align_com_puts_the_com_exactly_on_a_prescribed_path(amputee, motion):
    t = motion.t_s
    # A ballistic flight path: constant forward speed, parabola in lab y.
    com = np.column_stack([7.0 * t, 1.0 + 0.5 * t - 0.5 * 9.81 * t**2, 0.01 + 0 * t])
    vel = np.column_stack([7.0 + 0 * t, 0.5 - 9.81 * t, 0 * t])
    acc = np.column_stack([0 * t, -9.81 + 0 * t, 0 * t])
    moved = align_com(amputee, motion, com, vel, acc)
    traj = body_trajectory(amputee, moved.q, moved.v, moved.a)
    np.testing.assert_allclose(traj.com_m, com, atol=1e-12)
    np.testing.assert_allclose(traj.com_velocity_m_per_s, vel, atol=1e-10)
    np.testing.assert_allclose(traj.com_acceleration_m_per_s2, acc, atol=1e-9)
    np.testing.assert_allclose(moved.q[:, 7:], motion.q[:, 7:])  # the joints are untouched


def test_ik_on_the_able_bodied_model():
    able = build_human(paper_subject(able_bodied=True))
    m = synthetic_motion(able, np.arange(8) * DT, speed_m_per_s=5.0, amplitude_rad=0.15, seed=4)
    markers = body_trajectory(able, m.q, m.v, m.a).marker_positions_m
    result = solve_ik(able, markers).require_success()
    err = np.array([pin.difference(able.model, a, b) for a, b in zip(result.q, m.q)])
    assert np.abs(err).max() < 1e-7


def test_a_real_c3d_with_another_marker_set_names_what_is_missing(amputee):
    from pathlib import Path

    from rspopt.identification.measured import read_c3d

    path = Path(__file__).resolve().parents[2] / "shared" / "data" / "pyorerun-running" / "Running_0002.c3d"
    if not path.exists():
        pytest.skip(f"shared running data not found at {path}")
    trial = read_c3d(path)
    markers = trial.require_markers()
    with pytest.raises(InputError, match="missing from the data") as err:
        solve_ik(amputee, markers.positions_m[:2], labels=markers.labels, source=str(path))
    assert "Running_0002.c3d" in str(err.value) and "RTRAG" in str(err.value)


# --------------------------------------------------------------------------------------------
# The compiled IK against Pinocchio and against a plain per-frame Levenberg-Marquardt


def _reference_fit(kin, target, w, q, settings, max_iterations):
    """The per-frame Levenberg-Marquardt that solve_ik compiles, in NumPy with Pinocchio's
    kinematics, Jacobians and integration (the implementation it replaced)."""
    model = kin.model
    seen = np.all(np.isfinite(target), axis=1)
    wf = np.where(seen, w, 0.0)
    tgt = np.where(seen[:, None], target, 0.0)
    lam = settings.damping
    p, jac = kin.positions_and_jacobians(q)
    res = p - tgt
    cost = float(np.sum(wf[:, None] * res**2))
    done, it = False, 0
    for it in range(1, max_iterations + 1):
        jflat = (jac * np.sqrt(wf)[:, None, None]).reshape(-1, model.nv)
        rflat = (res * np.sqrt(wf)[:, None]).reshape(-1)
        hess, grad = jflat.T @ jflat, jflat.T @ rflat
        while True:
            dq = -np.linalg.solve(hess + lam * np.eye(model.nv), grad)
            q_new = pin.integrate(model, q, dq)
            p_new, jac_new = kin.positions_and_jacobians(q_new)
            cost_new = float(np.sum(wf[:, None] * (p_new - tgt) ** 2))
            if cost_new <= cost or lam > 1e6:
                break
            lam *= 10.0
        q, jac, res = q_new, jac_new, p_new - tgt
        step, gain, cost = float(np.linalg.norm(dq)), cost - cost_new, cost_new
        lam = max(lam / 10.0, settings.damping)
        if step < settings.step_tolerance or 0 <= gain <= settings.cost_tolerance * cost:
            done = True
            break
    return q, it, done, np.linalg.norm(res, axis=1)


@pytest.fixture(scope="module")
def recorded_twin():
    """The shipped whole-body run's Xtreme twin: its model and 30 frames of its noisy C3D markers."""
    from pathlib import Path

    from rspopt.identification.measured import read_c3d
    from rspopt.wholebody.twin import twin_human

    path = Path(__file__).resolve().parents[1] / "results" / "wholebody_sprinter" / "twin_xtreme.c3d"
    human = twin_human("xtreme")
    markers = read_c3d(path).require_markers()
    return human, markers.positions_m[100:130, human.markers.order_of(markers.labels), :]


def test_compiled_marker_kinematics_and_integration_are_pinocchios(recorded_twin):
    from rspopt.wholebody.kinematics import _integrate, _markers_compiled, _Tree

    human, _ = recorded_twin
    model, tree = human.model, _Tree(human).args()
    kin = MarkerKinematics(human)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = human.neutral_configuration()
        q[:3] += rng.normal(0, 1.0, 3)
        q[3:7] = rng.normal(size=4) / 2  # any orientation, quaternion near unit
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] += rng.normal(0, 0.6, model.nq - 7)
        p, jac = _markers_compiled(*tree, q)
        p_ref, jac_ref = kin.positions_and_jacobians(q)
        np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(jac, jac_ref, rtol=0, atol=1e-14)
        for scale in (0.5, 1e-6, 0.0):  # large steps and the small-angle series
            dq = scale * rng.normal(size=model.nv)
            np.testing.assert_allclose(_integrate(tree[0], tree[2], tree[3], q, dq), pin.integrate(model, q, dq),
                                       rtol=0, atol=1e-14)


def test_compiled_ik_equals_the_per_frame_numpy_solution_on_recorded_frames(recorded_twin):
    # Oracle: the NumPy Levenberg-Marquardt on Pinocchio's kinematics, frame by frame from the
    # same warm start. Same iterations and the same minimum to round-off: also with an
    # occluded marker and unequal weights (the weighted and the NaN branches).
    from rspopt.wholebody.kinematics import _initial_guess

    human, frames = recorded_twin
    frames = frames.copy()
    frames[7, 3] = np.nan
    weights = np.ones(len(human.markers))
    weights[::5] = 2.0
    settings = IKSettings()
    kin = MarkerKinematics(human)
    for w in (None, weights):
        result = solve_ik(human, frames, weights=w, settings=settings)
        assert result.success
        q = _initial_guess(human, kin, frames[0])
        for f, target in enumerate(frames):
            q, it, done, err = _reference_fit(kin, target, np.ones(len(weights)) if w is None else w, q, settings,
                                              settings.max_iterations * (10 if f == 0 else 1))
            seen = np.all(np.isfinite(target), axis=1)
            assert done and it == result.iterations[f]
            np.testing.assert_allclose(result.q[f], q, rtol=0, atol=1e-10)
            assert abs(result.rms_mm[f] - 1e3 * np.sqrt(np.mean(err[seen] ** 2))) < 1e-9
