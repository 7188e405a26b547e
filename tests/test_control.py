"""The shared controller (quad_jax.sim.control) and the shared log derivation (rollout.derive_log)."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from quad_jax.sim import control, native
from quad_jax.sim.control import JointCommands, Push
from quad_jax.robot.loader import load_robot
from quad_jax.sim.rollout import RolloutLog, SimConfig, Simulator, StepRecord, derive_log, rollout_metrics

LIMITS = np.array([10.0, 20.0, 10.0, 20.0])


@pytest.fixture(scope="module")
def planar_sim():
    return Simulator(load_robot("planar"), SimConfig(duration=0.2))


def _commands(rng, n=4):
    return JointCommands(q=rng.uniform(-1, 1, n), qd=rng.uniform(-2, 2, n),
                         tau_ff=rng.uniform(-1, 1, n), kp=rng.uniform(5, 30, n),
                         kd=rng.uniform(0.1, 1, n))


def test_pd_torques_clip_at_the_limits_and_wrap_the_angle_error():
    rng = np.random.default_rng(0)
    cmd = _commands(rng)
    q, qd = rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4)
    with jax.enable_x64(True):
        tau_raw, tau = (np.asarray(x) for x in control.pd_torques(cmd, q, qd, LIMITS))
        # the error between +170 and -170 degrees is 20 degrees, not 340
        wrap = JointCommands(*(np.full(1, v) for v in (np.radians(170.0), 0.0, 0.0, 1.0, 0.0)))
        wrapped = float(control.pd_torques(wrap, np.radians([-170.0]), np.zeros(1),
                                           np.full(1, 10.0))[0][0])
    d = cmd.q - q
    expected = cmd.kp * np.arctan2(np.sin(d), np.cos(d)) + cmd.kd * (cmd.qd - qd) + cmd.tau_ff
    np.testing.assert_allclose(tau_raw, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(tau, np.clip(tau_raw, -LIMITS, LIMITS))
    assert np.any(np.abs(tau_raw) > LIMITS)  # the case is clipped somewhere ...
    assert np.all(np.abs(tau) <= LIMITS)  # ... and never beyond the limits
    assert wrapped == pytest.approx(np.radians(-20.0), abs=1e-12)


def test_pd_torques_gradients():
    rng = np.random.default_rng(1)
    with jax.enable_x64(True):
        cmd = JointCommands(*(jnp.asarray(x) for x in _commands(rng)))
        q, qd = jnp.asarray(rng.uniform(-1, 1, 4)), jnp.asarray(rng.uniform(-2, 2, 4))
        limits = jnp.full(4, 1e3)  # inside the limits: the PD law is smooth
        check_grads(jax.jit(lambda c, a, b: control.pd_torques(c, a, b, limits)[1]),
                    (cmd, q, qd), order=2, modes=("fwd", "rev"))


def test_push_window_is_half_open():
    push = Push(np.asarray(0.3), np.asarray(0.2), np.array([1.0, -2.0, 3.0]))
    t = np.array([0.0, 0.2999, 0.3, 0.4, 0.4999, 0.5, 0.7])
    with jax.enable_x64(True):
        f = np.asarray(control.push_force(t, push))
        one = np.asarray(control.push_force(0.35, push))
    active = np.array([False, False, True, True, True, False, False])
    assert f.shape == (7, 3) and one.shape == (3,)
    np.testing.assert_array_equal(f[active], np.tile(push.force, (active.sum(), 1)))
    np.testing.assert_array_equal(f[~active], 0.0)
    np.testing.assert_array_equal(one, push.force)
    none = np.asarray(control.push_force(jnp.asarray(t, jnp.float32), control.no_push()))
    np.testing.assert_array_equal(none, 0.0)
    # the force is linear in push.force, inside the window
    with jax.enable_x64(True):
        check_grads(lambda force: control.push_force(jnp.asarray(t), push._replace(force=force)),
                    (jnp.asarray(push.force),), order=1, modes=("fwd", "rev"))


def test_native_push_table_follows_the_physics_steps(planar_sim):
    sim = Simulator(planar_sim.robot, SimConfig(duration=0.2, control_decimation=2))
    push = Push(np.asarray(0.1), np.asarray(0.021), np.array([0.0, 0.0, -50.0]))
    table = native._push_forces(sim, push, sim.num_steps)
    assert table.shape == (sim.num_steps, 2, 3)
    times = np.arange(sim.num_steps)[:, None] * sim.control_dt + np.arange(2) * sim.physics_dt
    on = (times >= 0.1) & (times < 0.121)
    np.testing.assert_array_equal(table[on], np.tile(push.force, (on.sum(), 1)))
    np.testing.assert_array_equal(table[~on], 0.0)
    assert on.sum() == 6  # 0.1, 0.104, ..., 0.12: 0.021 s at 0.004 s per physics step
    np.testing.assert_array_equal(native._push_forces(sim, None, 3), 0.0)


def test_joint_command_gradients(planar_sim):
    sim = planar_sim
    with jax.enable_x64(True):
        # fresh float64 copies of the constants (a NumPy array used as a constant under
        # x64 must not be reused as one without it)
        ctrl = dataclasses.replace(sim.controller, q_start=np.array(sim.controller.q_start),
                                   kp=np.array(sim.controller.kp),
                                   kd=np.array(sim.controller.kd))
        params = jax.tree.map(lambda x: jnp.asarray(np.asarray(x), jnp.float64),
                              sim.default_gait(step_time=0.5))
        params = params._replace(stance_stiffness=jnp.float64(0.8), axial_support=jnp.float64(0.5))

        def commands(step_length, step_height, stiffness, axial, t):
            p = params._replace(step_length=step_length, step_height=step_height,
                                stance_stiffness=stiffness, axial_support=axial)
            return control.joint_commands(ctrl, p, t)

        # during the start-up ramp (0.25 s): the blend from the settled stance included
        check_grads(jax.jit(functools.partial(commands, t=jnp.float64(0.2))),
                    (params.step_length, params.step_height, params.stance_stiffness,
                     params.axial_support), order=1, modes=("fwd", "rev"), eps=1e-5)


def _record(rng, n, fall_at):
    """A synthetic float64 StepRecord: upright, feet alternating on and off the floor,
    the base dropping below the fall height at step ``fall_at``."""
    t = np.arange(1, n + 1) * 0.004
    base = np.stack([0.1 * t, 0.002 * np.sin(20 * t), np.full(n, 0.3)], axis=1)
    base[fall_at:, 2] = 0.05
    angles = rng.uniform(-0.2, 0.2, (n, 3))
    half = angles / 2
    quat = np.stack([np.cos(half[:, 0]), np.sin(half[:, 0]), np.zeros(n), np.zeros(n)], axis=1)
    quat[:, 2] = np.sin(half[:, 1]) * 0.1  # a unit-ish quaternion, normalised below
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    feet = rng.uniform(-0.5, 0.5, (n, 4, 3))
    feet[..., 2] = np.where(rng.uniform(size=(n, 4)) < 0.5, 0.02, 0.08)  # clear of the threshold
    nj = 8
    return StepRecord(t=t, base_pos=base, base_quat=quat, base_up=np.full(n, 0.99),
                      feet_pos=feet, q=rng.normal(size=(n, nj)), qd=rng.normal(size=(n, nj)),
                      q_des=rng.normal(size=(n, nj)), tau=rng.normal(size=(n, nj)),
                      tau_raw=rng.normal(size=(n, nj)), qpos=rng.normal(size=(n, 11)))


def test_native_and_mjx_derive_the_same_log(planar_sim):
    sim, cfg = planar_sim, planar_sim.config
    n, fall_at = 60, 37
    rec = _record(np.random.default_rng(3), n, fall_at)
    base0 = np.array([0.0, 0.0, 0.3])
    radius = np.asarray(sim._foot_radius, float)
    fall_height = 0.15
    kwargs = dict(dt=sim.control_dt, contact_threshold=cfg.contact_threshold,
                  fall_tilt=cfg.fall_tilt)
    # native: the jitted derive_log in float64 on the NumPy record
    with jax.enable_x64(True):
        nlog = native._derive_log(rec, base0, foot_radius=radius, fall_height=fall_height,
                                  **kwargs)
        nlog = RolloutLog(*(np.asarray(x) for x in nlog))
    # MJX: derive_log traced in float32 with the simulator's constants, as in rollout
    rec32 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), rec)
    mlog = jax.jit(lambda r, b0, h: derive_log(r, b0, foot_radius=sim._foot_radius,
                                                fall_height=h, **kwargs))(
        rec32, jnp.asarray(base0, jnp.float32), jnp.float32(fall_height))
    mlog = RolloutLog(*(np.asarray(x) for x in mlog))
    assert nlog.base_pos.dtype == np.float64 and mlog.base_pos.dtype == np.float32
    for name in RolloutLog._fields:
        m, v = getattr(mlog, name), getattr(nlog, name)
        assert m.shape == v.shape, name
        if v.dtype == bool:
            np.testing.assert_array_equal(m, v, err_msg=name)
        else:
            np.testing.assert_allclose(m, v, rtol=1e-5, atol=1e-5, err_msg=name)
    # and both are the per-step rule: valid up to and including the first fallen step
    assert nlog.valid[:fall_at + 1].all() and not nlog.valid[fall_at + 1:].any()
    np.testing.assert_array_equal(nlog.contacts, rec.feet_pos[..., 2] - radius < 0.01)
    prev = np.concatenate([base0[None], rec.base_pos[:-1]])
    np.testing.assert_allclose(nlog.base_vel, (rec.base_pos - prev) / sim.control_dt,
                               rtol=1e-12)
    w, x, y, z = rec.base_quat.T
    np.testing.assert_allclose(nlog.base_rpy[:, 0],
                               np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(nlog.base_rpy[:, 1], np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
                               rtol=1e-9, atol=1e-12)
    # a tilt beyond fall_tilt is a fall too
    tilted = rec._replace(base_pos=np.tile(rec.base_pos[0], (n, 1)),
                          base_up=np.where(np.arange(n) >= 10, np.cos(cfg.fall_tilt + 0.1), 1.0))
    with jax.enable_x64(True):
        valid = np.asarray(native._derive_log(tilted, base0, foot_radius=radius,
                                              fall_height=fall_height, **kwargs).valid)
    assert valid[:11].all() and not valid[11:].any()


def test_rollout_metrics_take_the_horizon_from_the_log(planar_sim):
    sim = planar_sim
    rec = _record(np.random.default_rng(4), 50, 29)
    with jax.enable_x64(True):
        log = native._derive_log(rec, np.array([0.0, 0.0, 0.3]),
                                 foot_radius=np.asarray(sim._foot_radius, float),
                                 fall_height=0.15, dt=sim.control_dt, contact_threshold=0.01,
                                 fall_tilt=1.0)
        log = RolloutLog(*(np.asarray(x) for x in log))
    jlog = jax.tree.map(jnp.asarray, log)
    metrics = jax.jit(functools.partial(
        rollout_metrics, dt=sim.control_dt, warmup=0.0, total_mass=sim.total_mass,
        height_offset=0.05, foot_radius=sim._foot_radius, limits=sim._limits))
    m = metrics(jlog, jnp.asarray([0.0, 0.0, 0.3]), z_base=jnp.float32(0.25))
    assert float(m["fell"]) == 1.0
    # 30 valid steps of 50 (the one that fell included)
    assert float(m["fall_time"]) == pytest.approx(30 * sim.control_dt)
    assert float(m["valid_time"]) == pytest.approx(30 * sim.control_dt)
    assert float(m["distance"]) == pytest.approx(rec.base_pos[29, 0], rel=1e-5)


def test_a_diverged_rollout_is_a_fall_with_finite_metrics(planar_sim):
    # The state turns NaN at step 25 (no earlier fall): the steps before it count, the
    # rollout has fallen, and no metric is NaN.
    sim = planar_sim
    rec = _record(np.random.default_rng(5), 50, 50)
    nan_from = 25
    rec = rec._replace(**{name: np.where(np.arange(50).reshape((-1,) + (1,) * (x.ndim - 1))
                                         >= nan_from, np.nan, x)
                          for name, x in rec._asdict().items() if name != "t"})
    log = jax.jit(lambda r: derive_log(
        r, jnp.asarray([0.0, 0.0, 0.3]), dt=sim.control_dt, foot_radius=sim._foot_radius,
        contact_threshold=0.01, fall_height=0.15, fall_tilt=1.0))(
        jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), rec))
    valid = np.asarray(log.valid)
    assert valid[:nan_from].all() and not valid[nan_from:].any()
    m = jax.jit(functools.partial(
        rollout_metrics, dt=sim.control_dt, warmup=0.0, total_mass=sim.total_mass,
        height_offset=0.05, foot_radius=sim._foot_radius, limits=sim._limits))(
        log, jnp.asarray([0.0, 0.0, 0.3]), z_base=jnp.float32(0.25))
    assert all(np.isfinite(float(v)) for v in m.values()), m
    assert float(m["fell"]) == 1.0
    assert float(m["valid_time"]) == pytest.approx(nan_from * sim.control_dt)
    assert float(m["distance"]) == pytest.approx(rec.base_pos[nan_from - 1, 0], rel=1e-5)
