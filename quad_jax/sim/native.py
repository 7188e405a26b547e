"""The MJX controller stepping native MuJoCo (C, CPU): one rollout, for checks and replay.

:func:`native_rollout` runs the loop of :meth:`quad_jax.sim.rollout.Simulator.rollout` with
the same functions -- same start state (``sim.settled_data``), the same controller
(:mod:`quad_jax.sim.control`: joint commands with ramp and per-step gains, PD with torque
limits, push window), the same per-step :class:`~quad_jax.sim.metrics.StepRecord` turned into
the log by the same :func:`quad_jax.sim.metrics.derive_log` (roll/pitch/yaw, velocity,
contacts, fall rule) and the same :func:`quad_jax.sim.metrics.rollout_metrics` -- but steps
the model with ``mujoco.mj_step`` in float64, so an MJX and a native run of one gait
are directly comparable (:func:`compare_mjx_native`).

Because the planner is open-loop in time, the joint commands for every control step
are computed up front in ONE jitted, vmapped call over ``t`` (float32, as in MJX, then
widened to float64), and the push force for every physics step in one call. Per step
the loop calls the jitted :func:`quad_jax.sim.control.pd_torques` in float64 and
``mujoco.mj_step`` (~6-9k control steps/s on this project's 2 CPU cores, i.e. 25-35x
real time at 250 Hz; the jitted call costs ~30 us a step), fast enough to watch in real
time through ``mujoco.viewer.launch_passive``.
"""

from __future__ import annotations

import copy
import dataclasses
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from quad_jax.sim import control
from quad_jax.gait import kinematics
from quad_jax.core import xla_options
from quad_jax.core.compiled import cached, is_cached
from quad_jax.gait.planner import GaitParams
from quad_jax.sim.rollout import JointCommands, Push, RolloutLog, Simulator, StepRecord, derive_log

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
    return cached(sim, ("rollout", _aval_key((params, push))),
                  lambda: xla_options.jit(sim.rollout).lower(params, None, push).compile())


def is_compiled(sim: Simulator, params: GaitParams, push: Push | None = None) -> bool:
    """Whether :func:`compiled_rollout` has these shapes compiled already."""
    return is_cached(sim, ("rollout", _aval_key((params, push))))


def mjx_rollout(sim: Simulator, params: GaitParams, push: Push | None = None):
    """The MJX rollout ``(log, metrics)`` through the cached compiled function."""
    return compiled_rollout(sim, params, push)(params, None, push)


def _commands_fn(sim: Simulator):
    return cached(sim, "commands", lambda: jax.jit(jax.vmap(sim.joint_commands,
                                                            in_axes=(None, 0))))


def _metrics_fn(sim: Simulator):
    return cached(sim, "metrics", lambda: jax.jit(sim.metrics))


@jax.jit
def _pd_torques(commands, q, qd, limits):
    """:func:`quad_jax.sim.control.pd_torques` of one row ``(5, J)`` of the command table,
    stacked ``(2, J)``: raw, limited (one array in, one out: a cheap call)."""
    return jnp.stack(control.pd_torques(JointCommands(*commands), q, qd, limits))


_derive_log = jax.jit(derive_log, static_argnames=("dt", "contact_threshold", "fall_tilt"))


def joint_command_table(sim: Simulator, params: GaitParams,
                        num_steps: int | None = None) -> JointCommands:
    """The controller's commands (:class:`~quad_jax.sim.rollout.JointCommands`, each ``(T, J)``)
    for every control step, as NumPy float64.

    Exactly the times the MJX rollout uses (``t_i = i * control_dt``), in one call.
    """
    n = sim.num_steps if num_steps is None else int(num_steps)
    dtype = jnp.asarray(params.step_time).dtype
    t = jnp.arange(n).astype(dtype) * sim.control_dt
    return JointCommands(*(np.asarray(x, dtype=float) for x in _commands_fn(sim)(params, t)))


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
      ``(log, metrics)``: a :class:`~quad_jax.sim.metrics.RolloutLog` of NumPy arrays (same
      fields, shapes and fall rule as the MJX rollout) and a dict of plain floats from
      :func:`quad_jax.sim.metrics.rollout_metrics`. From a step at which MuJoCo found the
      accelerations unstable (it then resets the state) ``log.qpos`` is NaN, as in a
      diverged MJX rollout, and the rollout has fallen there.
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


def _push_forces(sim: Simulator, push: Push | None, num_steps: int) -> np.ndarray:
    """:func:`quad_jax.sim.control.push_force` at every physics step ``(num_steps,
    decimation, 3)``, in float64 (times ``i * control_dt + k * physics_dt``)."""
    push = control.no_push() if push is None else push
    push = Push(*(np.array(x, dtype=float) for x in push))  # copies (see _run)
    times = (np.arange(num_steps)[:, None] * sim.control_dt
             + np.arange(sim.config.control_decimation)[None, :] * sim.physics_dt)
    with jax.enable_x64(True):
        return np.asarray(control.push_force(times, push))


def _run(sim, params, data, push, realtime, viewer, num_steps, observer=None):
    """Step ``data`` through the rollout; returns ``(log, metrics)`` as native_rollout."""
    m, cfg = sim.mj_model, sim.config
    n = sim.num_steps if num_steps is None else int(num_steps)
    commands = np.stack(joint_command_table(sim, params, n), axis=1)  # (n, 5, J)
    forces = _push_forces(sim, push, n)
    qadr, vadr, act, feet, base_id = sim._qadr, sim._vadr, sim._act, sim._feet, sim._base
    # Copies: the float64 (x64) calls below must not get a NumPy array that float32 code
    # (the MJX rollout, the metrics) uses as a constant: JAX 0.10 may then hand them a
    # float32 buffer of it when it retraces.
    limits, radius = np.array(sim._limits, dtype=float), np.array(sim._foot_radius, dtype=float)
    dt_c = sim.control_dt

    def physics(i, tau):
        data.ctrl[act] = tau
        for k in range(cfg.control_decimation):
            data.xfrc_applied[base_id, :3] = forces[i, k]
            mujoco.mj_step(m, data)

    nj = len(qadr)
    rec = StepRecord(
        t=np.arange(n) * dt_c + dt_c, base_pos=np.zeros((n, 3)), base_quat=np.zeros((n, 4)),
        base_up=np.zeros(n), feet_pos=np.zeros((n, 4, 3)), q=np.zeros((n, nj)),
        qd=np.zeros((n, nj)), q_des=commands[:, 0].copy(), tau=np.zeros((n, nj)),
        tau_raw=np.zeros((n, nj)), qpos=np.zeros((n, m.nq)))
    base0 = data.xpos[base_id].copy()
    wall0 = time.perf_counter()
    watching = viewer is not None
    # MuJoCo resets a state whose accelerations are unstable (and its warnings, then
    # counts this one): a count above 0 means the rollout diverged.
    unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
    unstable.number, diverged_at = 0, None
    for i in range(n):
        q, qd = data.qpos[qadr].copy(), data.qvel[vadr].copy()
        with jax.enable_x64(True):
            tau_raw, tau = np.asarray(_pd_torques(commands[i], q, qd, limits))
        if watching:
            with viewer.lock():
                physics(i, tau)
        else:
            physics(i, tau)
        rec.base_pos[i] = data.xpos[base_id]
        rec.base_quat[i] = data.xquat[base_id]
        rec.base_up[i] = data.xmat[base_id][8]
        rec.feet_pos[i] = data.geom_xpos[feet]
        rec.q[i], rec.qd[i], rec.tau[i], rec.tau_raw[i] = q, qd, tau, tau_raw
        rec.qpos[i] = data.qpos
        if diverged_at is None and unstable.number:
            diverged_at = i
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
    if diverged_at is not None:
        # MuJoCo reset the diverged state and went on; as in MJX (where it turns NaN),
        # the rollout has no state from that step on, so it counts as a fall there.
        rec.qpos[diverged_at:] = np.nan
    fall_height = cfg.fall_height_fraction * float(np.asarray(sim.target_base_height(params)))
    with jax.enable_x64(True):
        log = _derive_log(rec, base0, dt=dt_c, foot_radius=radius,
                          contact_threshold=cfg.contact_threshold, fall_height=fall_height,
                          fall_tilt=cfg.fall_tilt)
        log = RolloutLog(*(np.array(x) for x in log))  # writable NumPy copies
    # The metrics in JAX's default float dtype (float32 unless x64 is on), as for MJX.
    jlog = jax.tree.map(jnp.asarray, log)
    metrics = _metrics_fn(sim)(jlog, params, jnp.asarray(base0))
    return log, {k: float(np.asarray(v)) for k, v in metrics.items()}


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
    with jax.enable_x64(True):
        dq = np.asarray(kinematics.angle_diff(mlog.q, nlog.q))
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
