"""The rollouts the MJX benchmarks time (bench_rollout, bench_compile, bench_gradient,
bench_closed_loop): every process builds the same model, initial state and controls.

* open loop: ``jit(vmap(scan(mjx.step)))`` over fixed controls (hold torques + small
  sinusoids + noise), against native ``mujoco.rollout`` on the same states and controls;
* closed loop: ``jit(vmap(Simulator.rollout))`` (planner + IK + PD + ``mjx.step``) of a
  batch of default gaits, forward and ``value_and_grad``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run without installing

CONTROLS = ("hold torques (PD settle) + 2 N m sinusoid 2 Hz (random phase) + 0.5 N m "
            "Gaussian noise, clipped to ctrlrange")
INITIAL_STATE = "robot.make_data() (nominal stance, feet touching)"


def hold_torques(robot, seconds: float = 0.5):
    """Joint torques that hold the nominal stance: mean PD torque over the last 0.1 s of
    the library's native PD settle from ``robot.make_data()`` (:func:`quad_jax.robot.standing.settle`),
    as controls ``(nu,)`` (used as the open-loop bias)."""
    import numpy as np

    from quad_jax.robot.standing import settle

    ctrl = np.zeros(robot.mj_model.nu)
    ctrl[np.array(robot.actuator_ids)] = settle(robot, seconds, hold_window=0.1)[1]
    return ctrl


def make_problem(robot_name: str, batch: int, horizon: int, seed: int = 0):
    """Robot, nominal MjData, native initial states ``(B, nstate)`` and open-loop
    controls ``(B, H, nu)`` (float64): hold torques + small sinusoids + noise."""
    import mujoco
    import numpy as np

    from quad_jax.robot.loader import load_robot

    robot = load_robot(robot_name)
    m = robot.mj_model
    d0 = robot.make_data()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d0, state0, spec)
    init = np.ascontiguousarray(np.tile(state0, (batch, 1)))
    rng = np.random.default_rng(seed)
    bias = hold_torques(robot)
    t = np.arange(horizon) * m.opt.timestep
    amp, freq, noise = 2.0, 2.0, 0.5  # N m, Hz, N m
    phase = rng.uniform(0, 2 * np.pi, size=(batch, 1, m.nu))
    ctrl = (bias[None, None, :]
            + amp * np.sin(2 * np.pi * freq * t[None, :, None] + phase)
            + noise * rng.standard_normal((batch, horizon, m.nu)))
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    limited = m.actuator_ctrllimited.astype(bool)
    ctrl = np.where(limited, np.clip(ctrl, lo, hi), ctrl)
    return robot, d0, init, np.ascontiguousarray(ctrl)


def batch_tree(tree, batch: int):
    import jax
    import jax.numpy as jnp

    return jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (batch,) + jnp.shape(x)),
                        tree)


def jit_with(fn, emitters: str = "library", differentiates: bool = False,
             ynn: str | None = None):
    """``jax.jit`` with XLA's code emitters chosen as ``quad_jax.core.xla_options`` does
    (``library``: legacy CPU emitters for forward-only rollouts, XLA's defaults where
    MJX is differentiated) or the same for every function (``default`` / ``legacy``);
    ``ynn``: YNN fusions ``off`` / ``on`` (default: the library's choice, off)."""
    from quad_jax.core import xla_options

    choice = "auto" if emitters == "library" else emitters
    return xla_options.jit(fn, differentiates=differentiates, choice=choice, ynn=ynn)


def make_open_loop_fn(mjx_model, emitters: str = "library", ynn: str | None = None):
    """``jit(vmap(rollout))``: scan ``mjx.step`` over ``ctrl[t]``; returns the final
    qpos, qvel and the qpos trajectory ``(B, H, nq)``."""
    import jax
    from quad_jax.sim.rollout import mjx  # imported quietly there (no Warp notice)

    def open_loop_rollout(data, ctrl):
        def step(d, u):
            d = mjx.step(mjx_model, d.replace(ctrl=u))
            return d, d.qpos

        d, qpos = jax.lax.scan(step, data, ctrl)
        return d.qpos, d.qvel, qpos

    return jit_with(jax.vmap(open_loop_rollout), emitters, ynn=ynn)


def open_loop_inputs(robot_name: str, batch: int, horizon: int):
    """MJX model and the batched ``(data, float32 controls)`` of :func:`make_problem`."""
    import jax.numpy as jnp
    from quad_jax.sim.rollout import mjx  # imported quietly there (no Warp notice)

    robot, d0, _, ctrl = make_problem(robot_name, batch, horizon)
    model = mjx.put_model(robot.mj_model, impl="jax")
    data = batch_tree(mjx.put_data(robot.mj_model, d0, impl="jax"), batch)
    return model, (data, jnp.asarray(ctrl, "float32"))


def make_closed_loop_fns(sim, emitters: str = "library"):
    """Batched closed-loop functions of a Simulator: forward distance, value_and_grad of
    the distance w.r.t. the GaitParams, and the full metrics dict (see :func:`jit_with`
    for ``emitters``)."""
    import jax

    def closed_loop_distance(params):
        return sim.rollout(params)[1]["distance"]

    def closed_loop_metrics(params):
        return sim.rollout(params)[1]

    return {
        "forward": jit_with(jax.vmap(closed_loop_distance), emitters),
        "value_and_grad": jit_with(jax.vmap(jax.value_and_grad(closed_loop_distance)),
                                   emitters, differentiates=True),
        "metrics": jit_with(jax.vmap(closed_loop_metrics), emitters),
    }


def gait_batch(sim, batch: int):
    """``batch`` default gaits with step lengths spread over 0.5x..1.5x the default."""
    import jax.numpy as jnp

    base = sim.default_gait()
    params = batch_tree(base, batch)
    scale = jnp.linspace(0.5, 1.5, batch) if batch > 1 else jnp.ones(1)
    return params._replace(step_length=(params.step_length * scale).astype(base.step_length.dtype))


def make_sim(robot_name: str, duration: float, **sim_config):
    from quad_jax.robot.loader import load_robot
    from quad_jax.sim.rollout import SimConfig, Simulator

    return Simulator(load_robot(robot_name), SimConfig(duration=duration, **sim_config))


def native_qpos(m, states):
    """qpos ``(N, nq)`` of native FULLPHYSICS states ``(N, nstate)``."""
    import mujoco
    import numpy as np

    d = mujoco.MjData(m)
    out = np.empty((len(states), m.nq))
    for i, s in enumerate(states):
        mujoco.mj_setState(m, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        out[i] = d.qpos
    return out
