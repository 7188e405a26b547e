"""MJX rollouts: planner -> safe IK -> PD with torque limits -> ``mjx.step``.

A :class:`Simulator` holds the static structure (robot, horizon, control rate,
swing type) and the start-up state; :meth:`Simulator.rollout` is a pure
function of the traced inputs (gait parameters, an ``mjx.Model`` and a push), so
it composes with ``jit``, ``vmap`` (over parameters AND over randomised
models, see :mod:`quad_jax.sim.randomize`) and ``grad``::

    sim = Simulator(load_robot("planar"), SimConfig(duration=2.0))
    log, metrics = jax.jit(sim.rollout)(sim.default_gait())
    batch_rollout = jax.jit(jax.vmap(sim.rollout, in_axes=(0, model_axes)))

Rollouts have a fixed length (``lax.scan``); after a fall the remaining steps
are masked out (``log.valid``) instead of ending early.

The controller (joint commands, PD, push) is :mod:`quad_jax.sim.control`; each control
step records a :class:`~quad_jax.sim.metrics.StepRecord`, and
:mod:`quad_jax.sim.metrics` turns the records into the log and the metrics, as it does for
the native MuJoCo rollout (:mod:`quad_jax.sim.native`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.sim import control, mjx_grad
from quad_jax.core.mjx_import import mjx
from quad_jax.sim.control import GRAVITY, JointCommands, Push, no_push  # noqa: F401 (re-exported)
from quad_jax.gait.planner import GaitParams
from quad_jax.robot.standing import settle
from quad_jax.sim.config import REMAT_MODES, SimConfig  # noqa: F401 (re-exported)
from quad_jax.robot.spec import Robot
from quad_jax.sim.metrics import (METRIC_NAMES, RolloutLog, StepRecord,  # noqa: F401
                                  derive_log, metrics_to_python, quat_to_rpy, rollout_metrics)


def _zero_tied_to(dtype, *trees):
    """``0`` of ``dtype``, computed from every non-empty leaf of ``trees``.

    Added to a scan's initial carry it makes the carry batched wherever an input is
    batched and gives it tangents wherever an input has them. ``lax.scan`` finds
    which carry entries are batched (under ``vmap``) and which have non-zero
    tangents (under ``grad``) by a fixpoint: a carry that starts unbatched and
    tangent-free but is not after one step makes it transform the body twice.
    Tied to the inputs it does so once: tracing a vmapped rollout takes ~1.5x less
    time and its ``value_and_grad`` ~1.3x less; values and gradients are unchanged.
    """
    terms = []
    for x in jax.tree.leaves(trees):
        if np.size(x) == 0:
            continue
        v = jnp.ravel(x)[0]
        if jnp.issubdtype(v.dtype, jnp.inexact):
            v = jnp.where(jnp.isfinite(v), v, 0).astype(dtype)
            terms.append(v - v)  # exactly 0 with a tangent
        else:
            terms.append(((v > 0) & False).astype(dtype))
    return jnp.sum(jnp.stack(terms))


@functools.cache
def physics_step_fn(dot_matmul_jvp: bool = True):
    """``mjx.step``, traced with :mod:`quad_jax.sim.mjx_grad`'s dot-product JVP or without.

    One function object per setting: ``jax.checkpoint`` caches its traces per
    function and argument types, so with ``mjx.step`` itself a rollout traced after
    one with the other setting would reuse that one's trace.
    """
    def physics_step(model: mjx.Model, data: mjx.Data) -> mjx.Data:
        with mjx_grad.matmul_jvp_with_dots(dot_matmul_jvp):
            return mjx.step(model, data)

    return physics_step


class Simulator:
    """Static simulation set-up for one robot; :meth:`rollout` is the pure scorer.

    Args:
      robot: a loaded robot (:func:`quad_jax.robot.loader.load_robot`).
      config: static rollout settings.
    """

    def __init__(self, robot: Robot, config: SimConfig = SimConfig()):
        self.robot = robot
        self.config = config
        spec = robot.spec
        self.mj_model = robot.mj_model
        self.model = mjx.put_model(self.mj_model, impl="jax")
        self.settled_data = settle(robot, config.settle_time)[0]
        self.init_data = mjx.put_data(self.mj_model, self.settled_data, impl="jax")
        self.geometry = spec.leg_geometry()
        self.physics_dt = float(self.mj_model.opt.timestep)
        self.control_dt = self.physics_dt * config.control_decimation
        self.num_steps = max(1, int(round(config.duration / self.control_dt)))
        if config.truncation_window and self.num_steps % config.truncation_window:
            raise ValueError(
                f"SimConfig.truncation_window = {config.truncation_window} control steps must "
                f"divide the horizon of {self.num_steps} steps")
        self.eligible_windows = self._eligible_windows()
        self.total_mass = float(robot.total_mass)
        self.num_joints = len(spec.joint_names)
        self._qadr = np.array(robot.qpos_joint_adr)
        self._vadr = np.array(robot.qvel_joint_adr)
        self._act = np.array(robot.actuator_ids)
        self._feet = np.array(robot.foot_geom_ids)
        self._foot_radius = np.array(self.mj_model.geom_size[self._feet, 0])
        self._base = robot.base_body_id
        self._kp = np.array(spec.kp)
        self._kd = np.array(spec.kd)
        self._limits = np.array(spec.torque_limits)
        self._q_settled = np.array(self.settled_data.qpos[self._qadr])
        # Base height = z_base + foot radius - hip height in the base frame, with the
        # feet on the floor.
        hip_z = np.mean([p[2] for p in spec.hip_positions])
        self._base_height_offset = float(np.mean(self._foot_radius) - hip_z)
        self.controller = control.Controller(
            self.geometry, config.swing_type, config.ramp_time, self._q_settled, self._kp,
            self._kd, self.total_mass, config.gravity_feedforward)
        self._stepped_types = {}

    def _eligible_windows(self) -> np.ndarray:
        """Indices of the whole windows of ``window_steps`` control steps that end after
        the warm-up, so that the metrics count some of their steps (the windows
        :meth:`windowed_rollout` may backpropagate through).

        Raises:
          ValueError: fewer of them than ``window_count``.
        """
        cfg = self.config
        if cfg.window_steps is None:
            return np.zeros(0, int)
        warmup_steps = int(round(cfg.warmup / self.control_dt))
        ends = (np.arange(self.num_steps // cfg.window_steps) + 1) * cfg.window_steps
        eligible = np.flatnonzero(ends > warmup_steps)
        if eligible.size < cfg.window_count:
            raise ValueError(
                f"SimConfig.window_count = {cfg.window_count} windows of {cfg.window_steps} "
                f"control steps do not fit in a {cfg.duration} s rollout of {self.num_steps} "
                f"steps after its {cfg.warmup} s warm-up ({eligible.size} fit): shorten "
                "sim.window_steps or set it to null (backpropagate through the whole rollout)")
        return eligible

    # ------------------------------------------------------------------ gaits
    def default_gait(self, name: str = "trot", **overrides) -> GaitParams:
        """A named gait at this robot's nominal stance depth (the robot's default trot).

        Unless overridden, the tutorial's step time, length and height are used.
        """
        kwargs = {"z_base": self.robot.spec.nominal_z_base, **overrides}
        return GaitParams.from_gait(name, **kwargs)

    def target_base_height(self, params: GaitParams):
        """Base height above the floor that a gait's ``z_base`` asks for, m."""
        return params.z_base + self._base_height_offset

    # --------------------------------------------------------------- control
    def joint_commands(self, params: GaitParams, t) -> JointCommands:
        """:func:`quad_jax.sim.control.joint_commands` of this simulator's controller."""
        return control.joint_commands(self.controller, params, t)

    def weight_feedforward(self, q, stance, axial=0.0):
        """:func:`quad_jax.sim.control.weight_feedforward` for this robot's legs and mass."""
        return control.weight_feedforward(self.geometry, self.total_mass, q, stance, axial)

    def metrics(self, log: RolloutLog, params: GaitParams, base0) -> dict:
        """:func:`rollout_metrics` of a log of this set-up (its time step, warm-up,
        mass, feet and torque limits; the gait's target base height)."""
        return rollout_metrics(
            log, base0, dt=self.control_dt, warmup=self.config.warmup,
            total_mass=self.total_mass, z_base=params.z_base,
            height_offset=self._base_height_offset, foot_radius=self._foot_radius,
            limits=self._limits)

    # --------------------------------------------------------------- rollout
    def _stepped_data_types(self, model: mjx.Model):
        """Shapes and dtypes of ``mjx.step``'s output data (int64 indices under
        ``jax_enable_x64``), so that the scan carry starts with them.

        Tracing ``mjx.step`` takes seconds, so without x64 (where every field
        already has the 32-bit dtype that ``mjx.step`` gives it; a test checks this)
        it is skipped, and otherwise the result is kept per model leaf dtypes
        (randomised models share the nominal structure).
        """
        if not jax.config.jax_enable_x64:
            return self.init_data
        key = tuple(jnp.result_type(x) for x in jax.tree.leaves(model))
        if key not in self._stepped_types:
            self._stepped_types[key] = jax.eval_shape(
                lambda m, d: mjx.step(m, d), model, self.init_data)
        return self._stepped_types[key]

    def _control_step(self, params: GaitParams, model: mjx.Model, push: Push, phase_from=None):
        """``(data, i) -> (data, StepRecord)``: control step ``i`` (planner, IK, PD,
        ``control_decimation`` physics steps) of this gait on this model.

        With ``phase_from`` (a time, s) the gait phase at that time is data: the same
        commands, but their gradient sees the period only through the time elapsed since
        then (see :func:`phase_time`)."""
        cfg = self.config
        dtype = params.step_time.dtype
        step = physics_step_fn(cfg.dot_matmul_jvp)
        if cfg.backward_contact_timeconst is not None:
            step = _straight_through(step, _soft_contacts(
                model, cfg.backward_contact_timeconst, cfg.backward_contact_margin))
        if cfg.remat == "physics":
            # Matrix products are kept (cheap to store, costly to redo); inside a scan
            # the CSE guard is not needed.
            step = jax.checkpoint(step, prevent_cse=False,
                                  policy=jax.checkpoint_policies.dots_saveable)

        def physics_step(data, t):
            force = control.push_force(t, push)
            xfrc = data.xfrc_applied.at[self._base, :3].set(force)
            return step(model, data.replace(xfrc_applied=xfrc)), None

        def control_step(data, i):
            t = i.astype(dtype) * self.control_dt
            q, qd = data.qpos[self._qadr], data.qvel[self._vadr]
            t_gait = t if phase_from is None else phase_time(t, phase_from, params.step_time)
            cmd = control.joint_commands(self.controller, params, t_gait)
            tau_raw, tau = control.pd_torques(cmd, q, qd, self._limits)
            data = data.replace(ctrl=data.ctrl.at[self._act].set(tau.astype(data.ctrl.dtype)))
            if cfg.control_decimation == 1:  # no inner loop to trace, batch and compile
                data, _ = physics_step(data, t)
            else:
                sub_t = t + jnp.arange(cfg.control_decimation) * self.physics_dt
                data, _ = jax.lax.scan(physics_step, data, sub_t)
            record = StepRecord(
                t=t + self.control_dt, base_pos=data.xpos[self._base],
                base_quat=data.xquat[self._base], base_up=data.xmat[self._base][2, 2],
                feet_pos=data.geom_xpos[self._feet], q=q, qd=qd, q_des=cmd.q, tau=tau,
                tau_raw=tau_raw, qpos=data.qpos)
            return data, record

        if cfg.remat == "control":
            control_step = jax.checkpoint(control_step, prevent_cse=False,
                                          policy=jax.checkpoint_policies.dots_saveable)
        return control_step

    def _start_data(self, params: GaitParams, model: mjx.Model, push: Push):
        """The settled start state in the dtypes ``mjx.step`` gives, tied to the inputs
        (see :func:`_zero_tied_to`)."""
        data0 = jax.tree.map(lambda x, s: jnp.asarray(x, s.dtype), self.init_data,
                             self._stepped_data_types(model))
        zero = _zero_tied_to(params.step_time.dtype, params, model, push)
        return jax.tree.map(lambda x: x + zero.astype(x.dtype), data0)

    def _finish(self, record: StepRecord, params: GaitParams, base0):
        """``(RolloutLog, metrics)`` of a whole rollout's records."""
        cfg = self.config
        log = derive_log(
            record, base0, dt=self.control_dt, foot_radius=self._foot_radius,
            contact_threshold=cfg.contact_threshold,
            fall_height=cfg.fall_height_fraction * self.target_base_height(params),
            fall_tilt=cfg.fall_tilt)
        return log, self.metrics(log, params, base0)

    def rollout(self, params: GaitParams, model: mjx.Model | None = None,
                push: Push | None = None):
        """Simulate one gait; returns ``(RolloutLog, metrics dict)``.

        Args:
          params: gait parameters (one set; vmap for batches).
          model: an ``mjx.Model`` (e.g. one element of a randomised batch);
            default: the robot's nominal model.
          push: an external force on the base; default none.

        Returns:
          The per-step :class:`RolloutLog` and a dict of scalar metrics
          (see :func:`rollout_metrics`).
        """
        model = self.model if model is None else model
        push = no_push() if push is None else push
        control_step = self._control_step(params, model, push)
        data0 = self._start_data(params, model, push)
        steps = jnp.arange(self.num_steps)
        window = self.config.truncation_window
        if window is None:
            _, record = jax.lax.scan(control_step, data0, steps)
        else:
            def run_window(data, idx):
                return jax.lax.scan(control_step, jax.lax.stop_gradient(data), idx)

            _, record = jax.lax.scan(run_window, data0, steps.reshape(-1, window))
            record = _merge_windows(record)
        return self._finish(record, params, data0.xpos[self._base])

    def windowed_rollout(self, params: GaitParams, model: mjx.Model | None = None,
                         push: Push | None = None, key=None):
        """:meth:`rollout` whose gradient comes from a few short windows on the gait's cycle.

        The whole rollout runs once without a gradient tape, in windows of
        ``config.window_steps`` control steps, keeping each window's start state.
        ``config.window_count`` of the windows that end after the warm-up (drawn with ``key``;
        evenly spaced without one) are run again from their saved start states with
        the gradient flowing, and take their place in the log: values are those of
        :meth:`rollout`, while the gradient is that of truncated backpropagation
        through those windows only, scaled by (eligible windows / ``window_count``)
        so that over random draws it estimates the gradient through all of them.
        Each window's gait phase at its start is data too (:func:`phase_time`).

        Raises:
          ValueError: ``config.window_steps`` is not set.
        """
        cfg = self.config
        if cfg.window_steps is None:
            raise ValueError("Simulator.windowed_rollout needs SimConfig.window_steps")
        model = self.model if model is None else model
        push = no_push() if push is None else push
        frozen = jax.lax.stop_gradient((params, model, push))
        data0 = self._start_data(*frozen)
        num_windows = self.num_steps // cfg.window_steps
        steps = jnp.arange(num_windows * cfg.window_steps).reshape(num_windows, -1)
        forward = self._control_step(*frozen)

        def run_window(data, idx):
            end, record = jax.lax.scan(forward, data, idx)
            return end, (data, record)

        end, (starts, records) = jax.lax.scan(run_window, data0, steps)
        _, rest = jax.lax.scan(forward, end, jnp.arange(steps.size, self.num_steps))
        chosen = self._chosen_windows(key)
        zero = _zero_tied_to(params.step_time.dtype, params, model, push)
        again = jax.vmap(lambda d, idx: jax.lax.scan(self._control_step(
            params, model, push, idx[0].astype(zero.dtype) * self.control_dt), d, idx)[1])(
            jax.tree.map(lambda x: x[chosen] + zero.astype(x.dtype), starts), steps[chosen])
        scale = self.eligible_windows.size / cfg.window_count
        again = jax.tree.map(
            lambda r: jax.lax.stop_gradient(r) + scale * (r - jax.lax.stop_gradient(r)), again)
        records = jax.tree.map(lambda full, part: full.at[chosen].set(part), records, again)
        records, rest = _carry_translation(records, rest, again.base_pos[:, -1, :2], chosen)
        record = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), _merge_windows(records), rest)
        return self._finish(record, params, data0.xpos[self._base])

    def _chosen_windows(self, key):
        """Indices of the ``window_count`` windows that :meth:`windowed_rollout` backpropagates."""
        eligible, count = self.eligible_windows, self.config.window_count
        if key is None:
            pick = np.linspace(0, eligible.size - 1, count).round().astype(int)
            return jnp.asarray(eligible[pick])
        return jax.random.permutation(key, jnp.asarray(eligible))[:count]

    @property
    def gradient_rollout_cost(self) -> float:
        """Rollouts one gradient of :meth:`windowed_rollout` is charged (a full forward
        pass plus the re-run windows' steps), or 1 for :meth:`rollout`."""
        cfg = self.config
        if cfg.window_steps is None:
            return 1.0
        return 1.0 + cfg.window_count * cfg.window_steps / self.num_steps


def phase_time(t, t0, period):
    """``t`` (the same value) whose phase ``t / period`` depends on ``period`` only through
    ``t - t0``: ``period * stop_gradient(t0 / period) + (t - t0)``.

    A window re-run from a saved state keeps the phase it had at its start ``t0`` as
    data, like the state itself; otherwise the period's gradient would carry the phase
    drift of everything before the window (``-t0 / period^2`` per unit of period), which
    shifts every later touchdown and makes the loss ripple finely in the period.
    """
    return period * jax.lax.stop_gradient(t0 / period) + (t - t0)


def _soft_contacts(model: mjx.Model, timeconst: float, margin: float) -> mjx.Model:
    """``model`` with every geom's solref time constant set to ``timeconst`` and its
    margin increased by ``margin``."""
    solref = model.geom_solref.at[:, 0].set(timeconst)
    return model.replace(geom_solref=solref, geom_margin=model.geom_margin + margin)


def _straight_through(step, soft_model: mjx.Model):
    """``step(model, data)``'s value with the gradient of ``step(soft_model, data)``."""
    def straight_through_step(model, data):
        exact = jax.lax.stop_gradient(step(model, data))
        smooth = step(soft_model, data)
        def value_of_a_gradient_of_b(a, b):
            if not jnp.issubdtype(a.dtype, jnp.inexact):
                return a
            return a + (b - jax.lax.stop_gradient(b))

        return jax.tree.map(value_of_a_gradient_of_b, exact, smooth)

    return straight_through_step


def _carry_translation(records: StepRecord, rest: StepRecord, ends, chosen):
    """Shift every step after a re-run window by (the gradient of) its end's horizontal
    base position.

    On a flat floor the dynamics do not change under horizontal translation, so to first
    order a window that ends ``d`` further ahead moves the rest of the rollout by ``d``.
    Without the shift the windows' gradients would cancel in every metric made of
    differences of consecutive positions (the distance, the feet's slip): the step after
    a window starts from the saved state, whose position has no gradient. Values are
    unchanged (the shift is ``x - stop_gradient(x)``).

    Args:
      records: per-window records, leading ``(windows, steps)`` axes.
      rest: records of the steps after the last whole window (leading time axis).
      ends: ``(len(chosen), 2)`` horizontal base position at the end of each re-run window.
      chosen: indices of the re-run windows.
    """
    shift = ends - jax.lax.stop_gradient(ends)
    per_window = jnp.zeros((records.base_pos.shape[0], 2), ends.dtype).at[chosen].set(shift)
    before = jnp.cumsum(per_window, axis=0) - per_window  # shifts of earlier windows only
    total = jnp.sum(per_window, axis=0)

    def moved(r: StepRecord, offset_base, offset_feet):
        return r._replace(base_pos=r.base_pos.at[..., :2].add(offset_base),
                          feet_pos=r.feet_pos.at[..., :2].add(offset_feet))

    records = moved(records, before[:, None, :], before[:, None, None, :])
    return records, moved(rest, total, total)


def _merge_windows(record):
    """Records with leading ``(windows, steps)`` axes as one time axis."""
    return jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), record)


def stand_still_gait(sim: Simulator) -> GaitParams:
    """Feet fixed under the hips at the nominal stance depth (duty 1 in effect)."""
    return sim.default_gait(step_length=0.0, step_height=0.0)


def step_in_place_gait(sim: Simulator, step_height: float = 0.05, **overrides) -> GaitParams:
    """A trot with zero stride: the feet lift and land where they are."""
    return sim.default_gait(step_length=0.0, step_height=step_height, **overrides)

