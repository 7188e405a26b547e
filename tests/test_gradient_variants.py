"""Gradient variants of the MJX rollout: cycle windows and backward-only contact smoothing.

Horizons are 0.2 s (50 control steps); each test compiles one or two gradients, and the
plain rollout's gradient they compare with is compiled once for the module.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quad_jax.core.errors import ConfigError
from quad_jax.opt.config import load_optimize_config
from quad_jax.robot.loader import load_robot
from quad_jax.sim.rollout import SimConfig, Simulator

pytestmark = pytest.mark.slow
SHORT = SimConfig(duration=0.2)


@pytest.fixture(scope="module")
def planar():
    return load_robot("planar")


def _distance_fn(sim: Simulator, windowed: bool):
    base = sim.default_gait(step_time=0.5, step_length=0.12)

    def distance(step_length):
        params = base._replace(step_length=step_length)
        if windowed:
            return sim.windowed_rollout(params, key=jax.random.PRNGKey(0))[1]["distance"]
        return sim.rollout(params)[1]["distance"]

    return distance


@pytest.fixture(scope="module")
def full_gradient(planar):
    """The plain rollout's distance and its gradient in the step length at 0.12 m."""
    value, grad = jax.jit(jax.value_and_grad(_distance_fn(Simulator(planar, SHORT), False)))(
        jnp.float32(0.12))
    return float(value), float(grad)


def test_one_window_over_the_whole_rollout_is_full_backpropagation(planar, full_gradient):
    whole = Simulator(planar, dataclasses.replace(SHORT, window_steps=50, window_count=1))
    assert whole.gradient_rollout_cost == 2.0
    x0 = jnp.float32(0.12)
    v_full, g_full = full_gradient
    windowed = _distance_fn(whole, True)
    v_win, g_win = jax.jit(jax.value_and_grad(windowed))(x0)
    np.testing.assert_allclose(float(v_win), float(v_full), rtol=1e-5)
    np.testing.assert_allclose(float(g_win), float(g_full), rtol=1e-3)
    f = jax.jit(windowed)
    for eps in (1e-3, 5e-4):  # central differences, as for the plain rollout's gradient
        fd = (f(x0 + eps) - f(x0 - eps)) / (2 * eps)
        np.testing.assert_allclose(float(g_win), float(fd), rtol=0.05, atol=1e-5)


def test_windows_keep_values_and_carry_their_displacement(planar, full_gradient):
    """Two windows of 25 steps: the metrics are the plain rollout's, and the gradient of the
    distance is not lost where the second window starts from a saved state."""
    config = dataclasses.replace(SHORT, window_steps=25, window_count=2)
    sim = Simulator(planar, config)
    assert list(sim.eligible_windows) == [0, 1]
    assert sim.gradient_rollout_cost == pytest.approx(1.0 + 2 * 25 / 50)
    params = sim.default_gait(step_time=0.5, step_length=0.12)
    plain = jax.jit(lambda p: sim.rollout(p)[1])(params)
    windowed = jax.jit(lambda p: sim.windowed_rollout(p, key=jax.random.PRNGKey(3))[1])(params)
    for name in ("distance", "cost_of_transport", "foot_slip", "fall_risk"):
        np.testing.assert_allclose(float(windowed[name]), float(plain[name]), rtol=1e-5,
                                   atol=1e-7, err_msg=name)
    x0 = jnp.float32(0.12)
    g_win = jax.jit(jax.grad(_distance_fn(sim, True)))(x0)
    g_full = full_gradient[1]
    # Truncation changes the gradient, not the sign of a longer stride's effect.
    assert np.isfinite(float(g_win)) and float(g_win) * float(g_full) > 0


def test_window_settings_are_checked(planar):
    with pytest.raises(ValueError, match="window_count = 5 windows of 25 control steps"):
        Simulator(planar, dataclasses.replace(SHORT, warmup=0.1, window_steps=25,
                                              window_count=5))
    with pytest.raises(ValueError, match="window_steps must be >= 1"):
        SimConfig(window_steps=0)
    with pytest.raises(ValueError, match="windowed_rollout needs SimConfig.window_steps"):
        Simulator(planar, SHORT).windowed_rollout(Simulator(planar, SHORT).default_gait())
    with pytest.raises(ConfigError, match="set at most one of them"):
        load_optimize_config(None, ["sim.window_steps=25", "sim.truncation_window=25"])


def test_backward_contact_smoothing_keeps_values_and_changes_only_gradients(planar,
                                                                           full_gradient):
    own = float(planar.mj_model.geom_solref[0, 0])
    same = Simulator(planar, dataclasses.replace(SHORT, backward_contact_timeconst=own))
    soft = Simulator(planar, dataclasses.replace(SHORT, backward_contact_timeconst=0.1,
                                                 backward_contact_margin=0.01))
    x0 = jnp.float32(0.12)
    v, g = full_gradient
    v_same, g_same = jax.jit(jax.value_and_grad(_distance_fn(same, False)))(x0)
    v_soft, g_soft = jax.jit(jax.value_and_grad(_distance_fn(soft, False)))(x0)
    np.testing.assert_allclose([float(v_same), float(v_soft)], float(v), rtol=1e-6)
    np.testing.assert_allclose(float(g_same), float(g), rtol=1e-4)
    assert np.isfinite(float(g_soft)) and abs(float(g_soft) - float(g)) > 1e-3 * abs(float(g))


def test_phase_time_keeps_the_value_and_freezes_the_phase_before_t0():
    from quad_jax.sim.rollout import phase_time

    t, t0, period = jnp.float32(2.3), jnp.float32(2.0), jnp.float32(0.5)
    assert float(phase_time(t, t0, period)) == pytest.approx(2.3, abs=1e-6)
    dphase = jax.grad(lambda T: phase_time(t, t0, T) / T)(period)
    np.testing.assert_allclose(float(dphase), -(2.3 - 2.0) / 0.5**2, rtol=1e-5)
    plain = jax.grad(lambda T: t / T)(period)  # the whole drift since t = 0
    np.testing.assert_allclose(float(plain), -2.3 / 0.5**2, rtol=1e-5)
