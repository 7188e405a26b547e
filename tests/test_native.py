"""Native MuJoCo rollouts (quad_jax.sim.native) and their agreement with the MJX rollout."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from quad_jax.sim import native
from quad_jax.jobs.simulate import simulator_for
from quad_jax.robot.loader import load_robot
from quad_jax.sim.rollout import METRIC_NAMES, Push, RolloutLog, SimConfig, Simulator

SECONDS = 1.0


@pytest.fixture(scope="module")
def planar_sim():
    # The same (cached) Simulator as tests/test_simulate.py's 1 s planar runs, so the
    # compiled MJX rollout is shared between the files.
    return simulator_for(load_robot("planar"), SimConfig(duration=SECONDS))


@pytest.fixture(scope="module")
def planar_native(planar_sim):
    params = planar_sim.default_gait()
    return native.native_rollout(planar_sim, params)


def test_native_log_shapes_and_metrics_finite(planar_sim, planar_native):
    log, metrics = planar_native
    assert isinstance(log, RolloutLog)
    n, nj = planar_sim.num_steps, planar_sim.num_joints
    assert log.t.shape == (n,) and log.q.shape == (n, nj) and log.tau.shape == (n, nj)
    assert log.feet_pos.shape == (n, 4, 3) and log.contacts.shape == (n, 4)
    assert log.qpos.shape == (n, planar_sim.mj_model.nq)
    assert all(isinstance(v, np.ndarray) for v in log)
    np.testing.assert_allclose(log.t[-1], SECONDS, atol=1e-9)
    assert set(METRIC_NAMES) <= set(metrics)
    assert all(isinstance(v, float) and math.isfinite(v) for v in metrics.values())
    # The default trot walks forward without falling, inside the torque limits.
    assert metrics["fell"] == 0.0 and log.valid.all()
    assert metrics["mean_forward_velocity"] > 0.05
    assert 0.0 < metrics["max_torque_fraction"] <= 1.0


def test_native_is_deterministic_and_does_not_touch_the_start_state(planar_sim, planar_native):
    qpos0 = planar_sim.settled_data.qpos.copy()
    log2, metrics2 = native.native_rollout(planar_sim, planar_sim.default_gait())
    np.testing.assert_array_equal(planar_native[0].qpos, log2.qpos)
    assert metrics2 == planar_native[1]
    np.testing.assert_array_equal(planar_sim.settled_data.qpos, qpos0)


def test_native_uses_the_simulator_commands(planar_sim, planar_native):
    log, _ = planar_native
    cmd = native.joint_command_table(planar_sim, planar_sim.default_gait())
    np.testing.assert_allclose(log.q_des, cmd.q)
    assert cmd.qd.shape == cmd.q.shape == cmd.tau_ff.shape == cmd.kp.shape == cmd.kd.shape
    # Torques are the PD law, clipped to the limits.
    limits = np.asarray(planar_sim.robot.spec.torque_limits)
    assert np.all(np.abs(log.tau) <= limits + 1e-9)
    np.testing.assert_allclose(log.tau, np.clip(log.tau_raw, -limits, limits))


def test_native_push_knocks_the_robot_down(planar_sim, planar_native):
    push = Push(np.asarray(0.3), np.asarray(0.2), np.array([0.0, 0.0, -3000.0]))
    log, metrics = native.native_rollout(planar_sim, planar_sim.default_gait(), push=push)
    assert metrics["fell"] == 1.0
    assert 0.3 < metrics["fall_time"] < SECONDS
    assert not log.valid[-1]
    # identical before the push starts
    before = int(round(0.3 / planar_sim.control_dt))
    np.testing.assert_array_equal(log.qpos[:before], planar_native[0].qpos[:before])


def test_native_rollouts_of_other_lengths_after_the_metrics(planar_sim, planar_native):
    # After a full rollout (its float32 metrics use the simulator's NumPy constants) the
    # float64 calls retrace for new lengths; they must not get float32 buffers of them.
    for steps in (30,):
        log, metrics = native.native_rollout(planar_sim, planar_sim.default_gait(),
                                             num_steps=steps)
        assert log.base_pos.shape == (steps, 3) and log.base_pos.dtype == np.float64
        # (the command table for another length is another compile: float32 rounding)
        np.testing.assert_allclose(log.qpos, planar_native[0].qpos[:steps], atol=1e-6)
        assert metrics["fall_time"] == pytest.approx(steps * planar_sim.control_dt)


def test_native_realtime_and_viewer_sync(planar_sim):
    class FakeViewer:
        """Stands in for mujoco.viewer.Handle (no window needed)."""

        def __init__(self, data):
            self.d, self.syncs, self.locks = data, 0, 0

        def is_running(self):
            return True

        def sync(self):
            self.syncs += 1

        def lock(self):
            viewer = self

            class _Lock:
                def __enter__(self):
                    viewer.locks += 1

                def __exit__(self, *exc):
                    return False

            return _Lock()

    steps = 50  # 0.2 s
    viewer = FakeViewer(native.make_native_data(planar_sim))
    t0 = time.perf_counter()
    log, _ = native.native_rollout(planar_sim, planar_sim.default_gait(), realtime=True,
                                   viewer=viewer, num_steps=steps)
    wall = time.perf_counter() - t0
    assert wall >= 0.95 * steps * planar_sim.control_dt
    assert viewer.syncs == steps and viewer.locks >= steps
    np.testing.assert_array_equal(viewer.d.qpos, log.qpos[-1])  # it stepped the viewer's data


@pytest.mark.slow
def test_planar_mjx_and_native_agree(planar_sim):
    result = native.compare_mjx_native(planar_sim, planar_sim.default_gait(), seconds=SECONDS)
    assert result["steps"] == planar_sim.num_steps
    assert result["within_tolerance"], result
    # measured ~1e-7 m / rad: MJX (float32) and native (float64) follow the same path
    assert result["base_pos_max"] < 1e-3
    assert result["pitch_max"] < 0.01 and result["joint_max"] < 0.02
    assert result["velocity_diff"] < 5e-3
    assert not result["mjx_fell"] and not result["native_fell"]


@pytest.mark.slow
def test_native_follows_the_stance_gains(planar_sim, planar_native):
    params = planar_sim.default_gait()._replace(stance_stiffness=np.float32(0.6),
                                                stance_damping=np.float32(1.5))
    log, _ = native.native_rollout(planar_sim, params)
    cmd = native.joint_command_table(planar_sim, params)
    error = np.arctan2(np.sin(cmd.q - log.q), np.cos(cmd.q - log.q))
    expected = cmd.kp * error + cmd.kd * (cmd.qd - log.qd) + cmd.tau_ff
    np.testing.assert_allclose(log.tau_raw, expected, rtol=1e-9, atol=1e-9)
    assert not np.allclose(log.tau_raw, planar_native[0].tau_raw)
    # the MJX rollout (the same compiled function: gains are traced values) agrees
    result = native.compare_mjx_native(planar_sim, params, seconds=SECONDS)
    assert result["within_tolerance"], result
    assert result["base_pos_max"] < 1e-3


@pytest.mark.slow
def test_go1_mjx_and_native_agree():
    sim = Simulator(load_robot("go1"), SimConfig(duration=SECONDS))
    result = native.compare_mjx_native(sim, sim.default_gait(), seconds=SECONDS)
    assert result["within_tolerance"], result
    assert result["base_pos_max"] < native.POSITION_TOLERANCE
    assert max(result["roll_max"], result["pitch_max"]) < native.ANGLE_TOLERANCE
    assert result["fell_agree"]


def test_a_native_rollout_whose_physics_diverges_falls_where_mujoco_resets_it(planar_spec):
    from conftest import DIVERGING_PLANAR

    sim = Simulator(load_robot(planar_spec(**DIVERGING_PLANAR)), SimConfig(duration=2.0))
    log, metrics = native.native_rollout(sim, sim.default_gait(step_time=0.4, step_length=0.16))
    bad = ~np.all(np.isfinite(log.qpos), axis=-1)
    first = int(np.argmax(bad))
    assert bad.any() and bad[first:].all()  # NaN from the step MuJoCo reset the state
    assert not log.valid[first:].any() and metrics["fell"] == 1.0
    assert np.isfinite(metrics["mean_forward_velocity"])
