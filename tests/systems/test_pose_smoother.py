"""Tests of the PoseSmoother (planar Kalman filter)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from drake_eddy.physics.geometry import wrap_angle
from drake_eddy.signals import pose_measurement
from drake_eddy.systems.pose_smoother import NEVER, PoseSmoother

P_MBO = np.array([0.0, 0.0, -0.04])


def run(measure, rate=30.0, frames=300, **kwargs):
    """Feeds measure(t) -> measurement at every frame; returns (times, estimates, staleness)."""
    smoother = PoseSmoother(P_MBO, period=1 / rate, **kwargs)
    context = smoother.CreateDefaultContext()
    simulator = Simulator(smoother, context)
    port = smoother.get_input_port()
    out, stale, times = [], [], []
    for k in range(frames):
        t = k / rate
        port.FixValue(context, measure(t))
        simulator.AdvanceTo(t + 0.5 / rate)
        times.append(t)
        out.append(smoother.GetOutputPort("estimated_state").Eval(context).copy())
        stale.append(smoother.GetOutputPort("staleness").Eval(context)[0])
    return np.array(times), np.array(out), np.array(stale)


def marker_at(x, y, yaw, t, valid=True, tilt=0.0):
    X_WM = RigidTransform(RollPitchYaw(tilt, 0, yaw), [x, y, 0.0105])
    # The measured marker is where the object at (x, y) puts it: p_WM = p_WBo - R_WM p_MBo.
    X_WM.set_translation([x, y, 0.0105] - X_WM.rotation().multiply(P_MBO) + [0, 0, P_MBO[2]])
    return pose_measurement(valid, t, X_WM)


def test_contract_and_initial_outputs():
    smoother = PoseSmoother(P_MBO)
    context = smoother.CreateDefaultContext()
    assert smoother.get_input_port().size() == 9
    np.testing.assert_array_equal(smoother.GetOutputPort("estimated_state").Eval(context), 0)
    assert smoother.GetOutputPort("staleness").Eval(context)[0] == NEVER
    assert not smoother.HasDirectFeedthrough(0, 0) and not smoother.HasDirectFeedthrough(0, 1)


def test_tracks_constant_velocity_and_estimates_velocity():
    v, w = np.array([5e-4, -3e-4]), 0.02
    rng = np.random.default_rng(0)

    def measure(t):
        noise = rng.normal(scale=[2e-4, 2e-4, 2e-3])
        return marker_at(0.01 + v[0] * t + noise[0], -0.02 + v[1] * t + noise[1], 0.3 + w * t + noise[2], t)

    times, est, stale = run(measure, frames=900)
    late = times > 20
    np.testing.assert_allclose(est[late, 3:5].mean(axis=0), v, atol=5e-5)
    assert est[late, 5].mean() == pytest.approx(w, abs=2e-3)
    truth_xy = np.array([0.01, -0.02]) + np.outer(times, v)
    assert np.sqrt(np.mean(np.sum((est[late, :2] - truth_xy[late]) ** 2, axis=1))) < 2e-4  # smoother than raw
    assert np.max(stale) < 1 / 30 + 1e-9


def test_object_centre_not_marker_when_tilted():
    """The estimate is the object centre p_WM + R_WM p_MBo, not the marker's position."""
    measurement = marker_at(0.05, 0.0, 0.0, 0.0, tilt=0.1)
    assert abs(measurement[3]) > 1e-3  # the tilt moves the marker off the object centre in y
    _, est, _ = run(lambda t: marker_at(0.05, 0.0, 0.0, t, tilt=0.1), frames=5)
    assert est[-1, 0] == pytest.approx(0.05, abs=1e-9) and est[-1, 1] == pytest.approx(0.0, abs=1e-9)


def test_yaw_wraps_without_a_jump():
    rate, w = 30.0, 0.1
    times, est, _ = run(lambda t: marker_at(0, 0, np.pi - 0.2 + w * t, t), rate=rate, frames=150)
    # The measured yaw jumps from +pi to -pi; the estimate is unwrapped and keeps increasing.
    assert np.all(np.diff(est[30:, 2]) > 0)
    assert est[-1, 2] > np.pi + 0.2


def test_missed_frames_predict_and_staleness_grows():
    def measure(t):
        valid = t < 2.0 or t >= 3.0
        return marker_at(1e-3 * t, 0, 0, t if valid else 1.999, valid=valid)

    times, est, stale = run(measure, frames=120)
    lost = (times >= 2.0) & (times < 3.0)
    assert np.all(np.isfinite(est))
    assert stale[lost].max() == pytest.approx(1.0, abs=0.05)
    assert np.all(np.diff(stale[lost]) > 0)
    np.testing.assert_allclose(est[lost, 0], 1e-3 * times[lost], atol=2e-4)  # predicted along
    assert stale[-1] < 0.05


def test_nan_measurement_is_ignored():
    def measure(t):
        m = marker_at(0.02, 0.01, 0.1, t)
        if 1.0 <= t < 1.5:
            m[2] = np.nan
        return m

    _, est, stale = run(measure, frames=90)
    assert np.all(np.isfinite(est))
    assert est[-1, 0] == pytest.approx(0.02, abs=1e-4)


@pytest.mark.parametrize("name", ["period", "position_noise_m", "yaw_noise_rad"])
def test_bad_construction(name):
    with pytest.raises(ValueError, match=name):
        PoseSmoother(P_MBO, **{name: 0.0})


def test_outliers_are_rejected_and_the_estimate_stays_bounded():
    rng = np.random.default_rng(5)

    def measure(t):
        x, y, yaw = 0.02 + 4e-4 * t, -0.01, 0.1
        if rng.uniform() < 0.1:  # one frame in ten is wild: 5 cm and 30 deg off
            x, yaw = x + 0.05 * rng.choice([-1, 1]), yaw + 0.5
        return marker_at(x, y, yaw, t)

    times, est, stale = run(measure, frames=600)
    truth = 0.02 + 4e-4 * times
    assert np.all(np.isfinite(est))
    assert np.max(np.abs(est[30:, 0] - truth[30:])) < 1e-3
    assert np.max(np.abs(est[30:, 2] - 0.1)) < 0.01
    assert np.max(stale) < 0.5  # the good frames keep it fresh


def test_reacquires_after_a_long_loss_even_far_away():
    def measure(t):
        if t < 2.0:
            return marker_at(0.0, 0.0, 0.0, t)
        if t < 4.0:
            return marker_at(0.0, 0.0, 0.0, 1.99, valid=False)
        return marker_at(0.08, 0.0, 0.3, t)  # the raft drifted 8 cm while the marker was hidden

    times, est, _ = run(measure, frames=150)
    assert est[-1, 0] == pytest.approx(0.08, abs=1e-3) and est[-1, 2] == pytest.approx(0.3, abs=0.01)


def spinning(rate, yaw0=0.3, seed=0, lost=None):
    """measure(t) of a raft at (0.02, -0.01) turning at ``rate`` [rad/s] from yaw0, with the ideal
    sensor's noise (0.2 mm, 2 mrad); frames in ``lost`` = (start, end) [s] are invalid."""
    rng = np.random.default_rng(seed)

    def measure(t):
        noise = rng.normal(scale=[2e-4, 2e-4, 2e-3])
        valid = lost is None or not lost[0] <= t < lost[1]
        return marker_at(0.02 + noise[0], -0.01 + noise[1], yaw0 + rate * t + noise[2], t, valid=valid)

    return measure


@pytest.mark.parametrize("rate", [0.0, 0.6, 1.0, 3.0, 6.0, -6.0])
def test_locks_onto_a_raft_already_turning_fast(rate):
    """Issue 20: the first frame meets a raft turning at up to 6 rad/s; the second frame fixes the
    rate (the rate's prior spans the largest physical rate), and every later frame is fused. With a
    0.1 rad/s prior the filter never locked on above about 0.6 rad/s."""
    times, est, stale = run(spinning(rate), frames=150)
    t_out = times + 0.5 / 30  # the outputs are read half a period after each frame
    late = times >= 1.0
    assert np.all(stale[1:] < 1 / 30 + 1e-9)  # every frame fused
    assert np.max(np.abs(est[late, 5] - rate)) < 0.05
    assert np.max(np.abs(est[late, 2] - (0.3 + rate * t_out[late]))) < 0.01  # unwrapped yaw
    np.testing.assert_allclose(est[late, :2], np.tile([0.02, -0.01], (late.sum(), 1)), atol=5e-4)


def test_reacquires_a_spinning_raft_after_a_loss():
    """The marker is hidden for 1.5 s (longer than reacquire_after) while the raft turns at 3 rad/s:
    the first frame back re-initialises, the second fixes the rate again."""
    times, est, stale = run(spinning(3.0, lost=(2.0, 3.5)), frames=180)
    back = np.flatnonzero(times >= 3.5)
    assert stale[back[0] - 1] > 1.4 and np.all(stale[back] < 1 / 30 + 1e-9)
    settled = back[5:]
    assert np.max(np.abs(est[settled, 5] - 3.0)) < 0.1
    assert np.max(np.abs(wrap_angle(est[settled, 2] - (0.3 + 3.0 * (times[settled] + 0.5 / 30))))) < 0.01


def test_follows_a_spin_up_from_rest():
    """At rest for 1 s, then spun up at 0.5 rad/s^2 to 4 rad/s: beyond what the yaw acceleration noise
    expects (about 0.1 rad/s^2 before the lag leaves the gate), so frames fail the gate, and the
    manoeuvre test (an unknown acceleration of up to 2 rad/s^2 since the last fused frame) fuses them
    after a few: the pose never goes stale for long and the rate follows."""
    rng = np.random.default_rng(3)

    def yaw_and_rate(t):
        s = np.clip(t - 1.0, 0.0, 8.0)  # spinning up over 1 s <= t <= 9 s
        return 0.5 * 0.5 * s**2 + 4.0 * max(t - 9.0, 0.0), 0.5 * s

    def measure(t):
        noise = rng.normal(scale=[2e-4, 2e-4, 2e-3])
        return marker_at(noise[0], noise[1], yaw_and_rate(t)[0] + noise[2], t)

    times, est, stale = run(measure, frames=360)
    truth = np.array([yaw_and_rate(t + 0.5 / 30) for t in times])
    yaw_error, rate_error = np.abs(est[:, 2] - truth[:, 0]).max(), np.abs(est[:, 5] - truth[:, 1]).max()
    print(f"\nspin-up at 0.5 rad/s^2: staleness max {stale.max():.3f} s, yaw error max {yaw_error:.4f} rad, "
          f"rate error max {rate_error:.3f} rad/s")
    assert stale.max() < 0.2
    assert np.max(np.abs(est[:, 2] - truth[:, 0])) < 0.05
    assert np.max(np.abs(est[30:, 5] - truth[30:, 1])) < 0.4
    settled = times > 10.0  # at constant rate again
    assert np.max(np.abs(est[settled, 5] - 4.0)) < 0.05


@pytest.mark.parametrize("delay", [1 / 30, 0.1])
def test_each_frame_is_fused_at_its_capture_time(delay):
    """Frames that reach the smoother ``delay`` s after their capture (one period: the ideal sensor's
    zero-order hold; more: a camera's latency) of a raft at constant velocity: the estimate at the
    output time is the true pose then, not the pose ``delay`` earlier (v * delay: 67-200 um, 17-50 mrad)."""
    v, w = np.array([2e-3, -1e-3]), 0.5
    smoother = PoseSmoother(P_MBO)
    context = smoother.CreateDefaultContext()
    simulator = Simulator(smoother, context)
    errors = []
    for k in range(150):
        t = k / 30
        t_capture = t - delay
        smoother.get_input_port().FixValue(context, marker_at(*(0.01 + v * t_capture), 0.2 + w * t_capture, t_capture))
        t_out = t + 0.5 / 30
        simulator.AdvanceTo(t_out)
        est = smoother.GetOutputPort("estimated_state").Eval(context)
        errors.append([*(est[:2] - (0.01 + v * t_out)), est[2] - (0.2 + w * t_out)])
    errors = np.abs(np.array(errors)[90:])  # after 3 s
    assert errors[:, :2].max() < 2e-6 and errors[:, 2].max() < 1e-4


def matrix_filter(frames, p_MBo, q, r, initial_rate_variance, max_acceleration, gate=25.0, reacquire_after=1.0):
    """The PoseSmoother's filter written with the generic matrix steps of its module
    (constant_velocity_prediction, unknown_acceleration_covariance, kalman_update with H = [I 0]): the
    posterior (x, P) after each of ``frames`` (measurement vectors), a second method for the closed forms
    per coordinate that the system uses."""
    from drake_eddy.signals import measurement_rotation
    from drake_eddy.systems.pose_smoother import (
        constant_velocity_prediction,
        kalman_update,
        unknown_acceleration_covariance,
    )

    H, R = np.hstack([np.eye(3), np.zeros((3, 3))]), np.diag(r)
    x, P, t_fused, out = np.zeros(6), np.eye(6), -np.inf, []
    paths = {"initialised": 0, "manoeuvre": 0, "outlier": 0}
    for m in frames:
        t = m[1]
        if m[0] > 0.5 and t > t_fused:
            R_WM = measurement_rotation(m)
            p = m[2:5] + R_WM @ p_MBo
            z = np.array([p[0], p[1], np.arctan2(R_WM[1, 0], R_WM[0, 0])])
            first, gap = not np.isfinite(t_fused), t - t_fused
            xp, Pp = x, P
            if not first:
                F, Q = constant_velocity_prediction(3, gap, q)
                xp, Pp = F @ x, F @ P @ F.T + Q
            innovation = z - xp[:3]
            innovation[2] = wrap_angle(innovation[2])
            fused = True
            if first or gap > reacquire_after:
                xp = np.array([z[0], z[1], z[2] if first else xp[2] + innovation[2], 0, 0, 0])
                Pp = np.diag([*r, *initial_rate_variance])
                paths["initialised"] += 1
            else:
                def within(P, innovation=innovation):
                    return innovation @ np.linalg.solve(H @ P @ H.T + R, innovation) <= gate
                if not within(Pp):
                    Pp = Pp + unknown_acceleration_covariance(3, gap, max_acceleration)
                    fused = within(Pp)
                    paths["manoeuvre" if fused else "outlier"] += 1
                if fused:
                    correction, Pp = kalman_update(Pp, innovation, H, R)
                    xp = xp + correction
            if fused:
                x, P, t_fused = xp, Pp, t
        out.append((x.copy(), P.copy()))
    return out, paths


def test_closed_forms_per_coordinate_equal_the_matrix_filter():
    """With diagonal noise the coordinates never couple, so the system's per-coordinate closed forms
    must give the matrix filter's posterior frame by frame: on a noisy, turning, accelerating raft with
    wild frames (the manoeuvre test and outliers), dropped frames and a long loss (re-initialisation)."""
    rng = np.random.default_rng(11)
    frames = []
    for k in range(400):
        t = k / 30.0
        x, y, yaw = 0.02 + 1e-3 * t + 2e-3 * t**2, -0.01 + 5e-4 * t, 0.3 + 0.8 * t + 0.2 * t**2
        noise = rng.normal(scale=[2e-4, 2e-4, 2e-3])
        if rng.uniform() < 0.05:
            noise += [0.03, 0.0, 0.4]  # wild
        frames.append(marker_at(x + noise[0], y + noise[1], yaw + noise[2], t,
                                valid=not (rng.uniform() < 0.1 or 6.0 <= t < 7.5)))
    smoother = PoseSmoother(P_MBO, period=1 / 30.0)
    context = smoother.CreateDefaultContext()
    port = smoother.get_input_port()
    expected, paths = matrix_filter(frames, P_MBO, q=[1e-9, 1e-9, 1e-5], r=[2e-4**2, 2e-4**2, 2e-3**2],
                             initial_rate_variance=[0.05**2, 0.05**2, 10.0**2], max_acceleration=[0.02, 0.02, 2.0])
    assert paths["initialised"] >= 2 and paths["manoeuvre"] > 0 and paths["outlier"] > 0  # every path taken
    for m, (x, P) in zip(frames, expected):
        context.SetTime(m[1] + 1e-3)
        port.FixValue(context, m)
        update = smoother.EvalUniquePeriodicDiscreteUpdate(context)
        for group in range(update.num_groups()):
            context.SetDiscreteState(group, update.get_vector(group).value())
        got_x, got_P, _ = smoother.posterior(context)
        np.testing.assert_allclose(got_x, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(got_P, P, rtol=1e-9, atol=1e-15 * np.abs(P).max())
