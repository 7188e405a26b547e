"""The MJX controller stepping native MuJoCo (C, CPU): one rollout, for checks and replay.

:func:`native_rollout` runs exactly the loop of :meth:`quad_jax.sim.Simulator.rollout`
-- same start state (``sim.settled_data``), same open-loop joint commands
(``sim.joint_commands``, ramp and per-step gains included), same PD (``Kp angle_diff +
Kd``, torque limits), same push, same logged fields and fall rule -- but steps the model with
``mujoco.mj_step`` in float64. Metrics come from the same
:func:`quad_jax.sim.rollout_metrics`, so an MJX and a native run of one gait are
directly comparable (:func:`compare_mjx_native`).

Because the planner is open-loop in time, the joint commands for every control step
are computed up front in ONE jitted, vmapped call over ``t``; the loop itself is
plain NumPy + MuJoCo (~5-7k control steps/s on this project's CPUs, i.e. 20-30x real
time at 250 Hz), fast enough to watch in real time through ``mujoco.viewer.launch_passive``.
"""

from __future__ import annotations

import copy
import dataclasses
import time
import weakref

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from quad_jax import xla_options
from quad_jax.planner import GaitParams
from quad_jax.sim import JointCommands, Push, RolloutLog, Simulator, rollout_metrics

# Caches of compiled functions per Simulator (the Simulator is static structure; one
# compile per Simulator instead of one per call).
_COMMANDS_CACHE: "weakref.WeakKeyDictionary[Simulator, object]" = weakref.WeakKeyDictionary()
_ROLLOUT_CACHE: "weakref.WeakKeyDictionary[Simulator, object]" = weakref.WeakKeyDictionary()
_METRICS_CACHE: "weakref.WeakKeyDictionary[Simulator, object]" = weakref.WeakKeyDictionary()

# MJX (float32, impl="jax") vs native (float64) over the FIRST SECOND of a trot; measured
# values (5-5000x below these) in compare_mjx_native's docstring.
POSITION_TOLERANCE = 5e-3  # m, max |base position difference|
ANGLE_TOLERANCE = 0.02  # rad, max |base pitch/roll difference|
JOINT_TOLERANCE = 0.05  # rad, max |joint angle difference|
VELOCITY_TOLERANCE = 0.01  # m/s, |difference of mean forward velocities|


def _aval_key(tree):
    leaves, treedef = jax.tree.flatten(tree)
    return treedef, tuple((np.shape(x), jnp.result_type(x)) for x in leaves)


def compiled_rollout(sim: Simulator, params: GaitParams, push: Push | None = None):
    """``sim.rollout`` compiled ahead of time for these argument shapes, cached per Simulator.

    Call it as ``compiled_rollout(sim, params, push)(params, None, push)``; repeated
    requests for the same Simulator and shapes return the same executable (no re-trace).
    """
    fns = _ROLLOUT_CACHE.setdefault(sim, {})
    key = _aval_key((params, push))
    if key not in fns:
        fns[key] = xla_options.jit(sim.rollout).lower(params, None, push).compile()
    return fns[key]


def is_compiled(sim: Simulator, params: GaitParams, push: Push | None = None) -> bool:
    """Whether :func:`compiled_rollout` has these shapes compiled already."""
    return _aval_key((params, push)) in _ROLLOUT_CACHE.get(sim, {})


def mjx_rollout(sim: Simulator, params: GaitParams, push: Push | None = None):
    """The MJX rollout ``(log, metrics)`` through the cached compiled function."""
    return compiled_rollout(sim, params, push)(params, None, push)


def _commands_fn(sim: Simulator):
    fn = _COMMANDS_CACHE.get(sim)
    if fn is None:
        fn = jax.jit(jax.vmap(sim.joint_commands, in_axes=(None, 0)))
        _COMMANDS_CACHE[sim] = fn
    return fn


def _metrics_fn(sim: Simulator, num_steps: int):
    fns = _METRICS_CACHE.setdefault(sim, {})
    if num_steps not in fns:
        # rollout_metrics normalises by the horizon: give it one of the right length.
        view = sim if num_steps == sim.num_steps else _HorizonView(sim, num_steps)
        fns[num_steps] = jax.jit(lambda log, params, base0: rollout_metrics(log, view, params, base0))
    return fns[num_steps]


def joint_command_table(sim: Simulator, params: GaitParams,
                        num_steps: int | None = None) -> JointCommands:
    """The controller's commands (:class:`~quad_jax.sim.JointCommands`, each ``(T, J)``)
    for every control step, as NumPy float64.

    Exactly the times the MJX rollout uses (``t_i = i * control_dt``), in one call.
    """
    n = sim.num_steps if num_steps is None else int(num_steps)
    dtype = jnp.asarray(params.step_time).dtype
    t = jnp.arange(n).astype(dtype) * sim.control_dt
    return JointCommands(*(np.asarray(x, dtype=float) for x in _commands_fn(sim)(params, t)))


def _angle_diff(target, current):
    d = target - current
    return np.arctan2(np.sin(d), np.cos(d))


def _quat_to_rpy(quat) -> np.ndarray:
    w, x, y, z = quat
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_p = np.clip(2.0 * (w * y - z * x), -1.0, 1.0)
    pitch = np.arctan2(sin_p, np.sqrt(max(1.0 - sin_p * sin_p, 0.0)))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def native_rollout(sim: Simulator, params: GaitParams, push: Push | None = None,
                   realtime: bool = False, viewer=None, num_steps: int | None = None,
                   observer=None):
    """Run the simulator's controller on native MuJoCo for one rollout.

    Args:
      sim: the simulator whose robot, config, start state and controller to use.
      params: one (un-batched) gait parameter set.
      push: an external base force (as for :meth:`Simulator.rollout`); default none.
      realtime: sleep so that wall-clock time keeps up with (not ahead of) sim time.
      viewer: a passive viewer handle (``mujoco.viewer.launch_passive(sim.mj_model,
        data)``, see :func:`launch_viewer`): the rollout steps the viewer's own
        ``MjData`` (reset to the settled start state first) and syncs the viewer every
        control step. Once the window is closed the rollout finishes without syncing
        or sleeping.
      num_steps: control steps to run (default ``sim.num_steps``).
      observer: ``observer(i, data)`` called after control step ``i`` with the stepped
        ``MjData`` (read it, e.g. contact forces; do not modify it).

    Returns:
      ``(log, metrics)``: a :class:`~quad_jax.sim.RolloutLog` of NumPy arrays (same
      fields, shapes and fall rule as the MJX rollout) and a dict of plain floats from
      :func:`quad_jax.sim.rollout_metrics`.
    """
    data = getattr(viewer, "d", None) if viewer is not None else None
    if data is None:
        data = make_native_data(sim)
    else:
        with viewer.lock():
            _copy_state(sim.settled_data, data, sim.mj_model)
    return _run(sim, params, data, push, realtime, viewer, num_steps, observer)


def make_native_data(sim: Simulator) -> mujoco.MjData:
    """A fresh copy of the simulator's settled start state."""
    return copy.copy(sim.settled_data)


def foot_normal_forces(sim: Simulator, data: mujoco.MjData) -> np.ndarray:
    """Normal contact force on each foot ``(4,)`` in N (legs FR, FL, RR, RL).

    Sums ``mujoco.mj_contactForce``'s normal component over the contacts that
    involve a foot geom (contact forces are those of the last ``mj_step``).
    """
    forces = np.zeros(len(sim._feet))
    wrench = np.zeros(6)
    for c in range(data.ncon):
        geoms = data.contact[c].geom
        for leg, foot in enumerate(sim._feet):
            if foot in geoms:
                mujoco.mj_contactForce(sim.mj_model, data, c, wrench)
                forces[leg] += wrench[0]
    return forces


def launch_viewer(sim: Simulator):
    """Open a passive viewer on a copy of the start state (needs a display).

    Returns the viewer handle; pass it to :func:`native_rollout` as ``viewer`` and
    ``close()`` it when done.
    """
    import mujoco.viewer

    return mujoco.viewer.launch_passive(sim.mj_model, make_native_data(sim))


def _copy_state(src: mujoco.MjData, dst: mujoco.MjData, model: mujoco.MjModel) -> None:
    dst.time = src.time
    dst.qpos[:] = src.qpos
    dst.qvel[:] = src.qvel
    dst.act[:] = src.act
    dst.ctrl[:] = src.ctrl
    dst.qacc_warmstart[:] = src.qacc_warmstart
    dst.xfrc_applied[:] = src.xfrc_applied
    dst.qfrc_applied[:] = src.qfrc_applied
    mujoco.mj_forward(model, dst)


def _run(sim, params, data, push, realtime, viewer, num_steps, observer=None):
    m = sim.mj_model
    cfg = sim.config
    n = sim.num_steps if num_steps is None else int(num_steps)
    cmd = joint_command_table(sim, params, n)
    qadr, vadr, act, feet = sim._qadr, sim._vadr, sim._act, sim._feet
    base_id = sim._base
    lim = np.asarray(sim._limits, dtype=float)
    radius = np.asarray(sim._foot_radius, dtype=float)
    fall_z = cfg.fall_height_fraction * float(np.asarray(sim.target_base_height(params)))
    cos_tilt = np.cos(cfg.fall_tilt)
    if push is None:
        p_start, p_dur, p_force = 0.0, 0.0, np.zeros(3)
    else:
        p_start, p_dur = float(np.asarray(push.start)), float(np.asarray(push.duration))
        p_force = np.asarray(push.force, dtype=float)
    dt_c, dt_p = sim.control_dt, sim.physics_dt

    def _physics(m, data, tau, t):
        data.ctrl[act] = tau
        for k in range(cfg.control_decimation):
            ts = t + k * dt_p
            active = p_start <= ts < p_start + p_dur
            data.xfrc_applied[base_id, :3] = p_force if active else 0.0
            mujoco.mj_step(m, data)

    nj, nq = len(qadr), m.nq
    log = {
        "t": np.zeros(n), "base_pos": np.zeros((n, 3)), "base_rpy": np.zeros((n, 3)),
        "base_vel": np.zeros((n, 3)), "q": np.zeros((n, nj)), "qd": np.zeros((n, nj)),
        "q_des": cmd.q.copy(), "tau": np.zeros((n, nj)), "tau_raw": np.zeros((n, nj)),
        "feet_pos": np.zeros((n, 4, 3)), "contacts": np.zeros((n, 4), bool),
        "qpos": np.zeros((n, nq)), "valid": np.zeros(n, bool),
    }
    base0 = data.xpos[base_id].copy()
    prev_base = base0.copy()
    fallen = False
    wall0 = time.perf_counter()
    watching = viewer is not None
    for i in range(n):
        t = i * dt_c
        q, qd = data.qpos[qadr].copy(), data.qvel[vadr].copy()
        tau_raw = (cmd.kp[i] * _angle_diff(cmd.q[i], q) + cmd.kd[i] * (cmd.qd[i] - qd)
                   + cmd.tau_ff[i])
        tau = np.clip(tau_raw, -lim, lim)
        if watching:
            with viewer.lock():
                _physics(m, data, tau, t)
        else:
            _physics(m, data, tau, t)
        base = data.xpos[base_id].copy()
        feet_pos = data.geom_xpos[feet].copy()
        upright = data.xmat[base_id][8]
        fell_now = base[2] < fall_z or upright < cos_tilt
        log["t"][i] = t + dt_c
        log["base_pos"][i] = base
        log["base_rpy"][i] = _quat_to_rpy(data.xquat[base_id])
        log["base_vel"][i] = (base - prev_base) / dt_c
        log["q"][i], log["qd"][i] = q, qd
        log["tau"][i], log["tau_raw"][i] = tau, tau_raw
        log["feet_pos"][i] = feet_pos
        log["contacts"][i] = feet_pos[:, 2] - radius < cfg.contact_threshold
        log["qpos"][i] = data.qpos
        log["valid"][i] = not fallen
        fallen = fallen or fell_now
        prev_base = base
        if observer is not None:
            observer(i, data)
        if watching:
            if not viewer.is_running():
                watching, realtime = False, False
            else:
                viewer.sync()
        if realtime:
            ahead = wall0 + (i + 1) * dt_c - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
    data.xfrc_applied[base_id, :3] = 0.0
    rlog = RolloutLog(**log)
    # The metrics in JAX's default float dtype (float32 unless x64 is on), as for MJX.
    jlog = jax.tree.map(jnp.asarray, rlog)
    metrics = _metrics_fn(sim, n)(jlog, params, jnp.asarray(base0))
    return rlog, {k: float(np.asarray(v)) for k, v in metrics.items()}


class _HorizonView:
    """A Simulator stand-in with a different ``num_steps`` (for rollout_metrics only)."""

    def __init__(self, sim: Simulator, num_steps: int):
        self._sim = sim
        self.num_steps = num_steps

    def __getattr__(self, name):
        return getattr(self._sim, name)


def _with_duration(sim: Simulator, seconds: float) -> Simulator:
    steps = max(1, int(round(seconds / sim.control_dt)))
    if steps == sim.num_steps:
        return sim
    return Simulator(sim.robot, dataclasses.replace(sim.config, duration=float(seconds)))


def compare_mjx_native(sim: Simulator, params: GaitParams, seconds: float = 1.0,
                       push: Push | None = None) -> dict:
    """Run one gait on MJX and on native MuJoCo and report how far they drift apart.

    MJX runs the compiled ``sim.rollout`` (:func:`mjx_rollout`, cached per Simulator) on ``sim`` if its horizon is
    ``seconds``, else on a Simulator with the same robot and config but
    ``duration=seconds`` (one more compile). Native runs :func:`native_rollout` for the
    same number of control steps.

    Measured agreement (MJX float32 ``impl="jax"`` vs native float64, control at 250 Hz,
    2-core CPU, mujoco 4.0.1 / mujoco-mjx 3.17.0):

    ==========================================  =========  ==========  ===========  ==========
    run (first ``seconds``)                     base pos   pitch/roll  joints       mean v
    ==========================================  =========  ==========  ===========  ==========
    planar default trot, 1 s (and 4 s)          7e-8 m     9e-8 rad    4e-7 rad     3e-8 m/s
    planar T 0.4 L 0.2 h 0.08, 1 s              3e-7 m     1e-7 rad    6e-7 rad     2e-7 m/s
    planar T 0.3 L 0.2 h 0.05, 1 s              1.0 mm     1.8e-3 rad  9e-3 rad     1e-3 m/s
    go1 default trot, 1 s                       3e-7 m     9e-7 rad    1e-6 rad     3e-7 m/s
    go1 default trot, 2 s / 4 s                 4.9/5.3mm  0.010 rad   0.030 rad    1e-3 m/s
    ==========================================  =========  ==========  ===========  ==========

    The two engines run the same algorithm, so they agree to float32 round-off until a
    contact event is decided differently (a foot touching down one step earlier); after
    that contact dynamics amplify the difference (go1 after ~1.5 s, the fast planar trot
    within the first second). Over the first second the tolerances
    :data:`POSITION_TOLERANCE` (5 mm), :data:`ANGLE_TOLERANCE` (0.02 rad),
    :data:`JOINT_TOLERANCE` (0.05 rad) and :data:`VELOCITY_TOLERANCE` (0.01 m/s) hold
    with margin; ``within_tolerance`` checks them together with equal fall flags. For
    longer horizons compare the metrics (velocity, fall), not the trajectories.

    Returns:
      Dict of plain floats/bools: ``base_pos_max``/``base_pos_rms`` (m, over the 3
      coordinates), ``pitch_max``/``pitch_rms``, ``roll_max``/``roll_rms`` (rad),
      ``joint_max``/``joint_rms`` (rad), ``mjx_mean_forward_velocity``,
      ``native_mean_forward_velocity``, ``velocity_diff`` (m/s), ``mjx_fell``,
      ``native_fell``, ``fell_agree``, ``seconds``, ``steps``, ``within_tolerance``, and
      the ``tolerances`` used.
    """
    msim = _with_duration(sim, seconds)
    mlog, mmetrics = mjx_rollout(msim, params, push)
    mlog = jax.tree.map(np.asarray, mlog)
    nlog, nmetrics = native_rollout(msim, params, push=push)
    dpos = mlog.base_pos - nlog.base_pos
    drpy = mlog.base_rpy - nlog.base_rpy
    dq = _angle_diff(mlog.q, nlog.q)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    amax = lambda x: float(np.max(np.abs(x)))  # noqa: E731
    vm = float(np.asarray(mmetrics["mean_forward_velocity"]))
    vn = nmetrics["mean_forward_velocity"]
    fm, fn = bool(np.asarray(mmetrics["fell"]) > 0.5), bool(nmetrics["fell"] > 0.5)
    out = {
        "seconds": float(msim.num_steps * msim.control_dt), "steps": int(msim.num_steps),
        "base_pos_max": amax(dpos), "base_pos_rms": rms(dpos),
        "base_x_max": amax(dpos[:, 0]), "base_z_max": amax(dpos[:, 2]),
        "roll_max": amax(drpy[:, 0]), "roll_rms": rms(drpy[:, 0]),
        "pitch_max": amax(drpy[:, 1]), "pitch_rms": rms(drpy[:, 1]),
        "joint_max": amax(dq), "joint_rms": rms(dq),
        "mjx_mean_forward_velocity": vm, "native_mean_forward_velocity": vn,
        "velocity_diff": abs(vm - vn),
        "mjx_fell": fm, "native_fell": fn, "fell_agree": fm == fn,
        "tolerances": {"base_pos": POSITION_TOLERANCE, "angle": ANGLE_TOLERANCE,
                       "joint": JOINT_TOLERANCE, "velocity": VELOCITY_TOLERANCE},
    }
    out["within_tolerance"] = bool(
        out["base_pos_max"] <= POSITION_TOLERANCE
        and max(out["roll_max"], out["pitch_max"]) <= ANGLE_TOLERANCE
        and out["joint_max"] <= JOINT_TOLERANCE
        and out["velocity_diff"] <= VELOCITY_TOLERANCE
        and out["fell_agree"])
    return out


__all__ = [
    "native_rollout", "compare_mjx_native", "joint_command_table", "compiled_rollout",
    "mjx_rollout", "is_compiled",
    "make_native_data", "launch_viewer",
]
