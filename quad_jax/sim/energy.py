"""Where a rollout's energy goes: joint work by role, phase and sign, as shares of its CoT.

Both functions split ``sum |tau qdot| dt / (m g d)`` (the ``cost_of_transport``
metric of :func:`quad_jax.sim.metrics.rollout_metrics`, with its warm-up and fall mask) so
that their parts sum to the metric.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from quad_jax.gait import gaits
from quad_jax.gait.phase import in_stance, leg_phases
from quad_jax.sim.control import GRAVITY
from quad_jax.gait.planner import GaitParams
from quad_jax.sim.rollout import RolloutLog, Simulator


def energy_breakdown(log: RolloutLog, metrics: dict, sim: Simulator, params: GaitParams) -> dict:
    """Where a rollout's cost of transport goes: joint x planned phase x sign of work.

    Splits ``sum |tau qdot| dt / (m g d)`` (the ``cost_of_transport`` metric, same
    warm-up and fall mask) by joint role within the legs (``hip``, ``knee``; 3-DOF legs
    add ``abduction``), by the planner's stance/swing schedule, and into positive
    (motor drives the joint) and negative (motor brakes it) work.

    Args:
      log, metrics: one rollout's output (:meth:`Simulator.rollout`).
      sim, params: the simulator and gait that produced it.

    Returns:
      Dict ``{"<role>_<stance|swing>_<positive|negative>": CoT share}`` whose values
      sum to ``metrics["cost_of_transport"]``.
    """
    power, roles, phases = _cot_power(log, metrics, sim, params)
    stance = in_stance(phases, params.duty)
    out = {}
    for j, role in enumerate(roles):
        for phase, mask in (("stance", stance), ("swing", ~stance)):
            p = power[:, :, j] * mask
            out[f"{role}_{phase}_positive"] = jnp.sum(jnp.maximum(p, 0.0))
            out[f"{role}_{phase}_negative"] = jnp.sum(jnp.maximum(-p, 0.0))
    return out


def energy_by_phase(log: RolloutLog, metrics: dict, sim: Simulator, params: GaitParams,
                    bins: int = 20) -> dict:
    """The cost of transport resolved over the gait cycle: where in its phase each leg works.

    Like :func:`energy_breakdown`, but each joint's work is binned by its own leg's
    phase ``(t / step_time + offset) mod 1`` (stance on ``[0, duty)``) instead of
    split into stance and swing, the four legs summed.

    Args:
      log, metrics: one rollout's output (:meth:`Simulator.rollout` or
        :func:`quad_jax.sim.native.native_rollout`).
      sim, params: the simulator and gait that produced it.
      bins: equal phase bins over ``[0, 1)``.

    Returns:
      Dict ``{"<role>_<positive|negative>": (bins,) CoT shares}`` (roles as in
      :func:`energy_breakdown`) whose entries sum to ``metrics["cost_of_transport"]``.
    """
    power, roles, phases = _cot_power(log, metrics, sim, params)
    one_hot = jax.nn.one_hot(jnp.clip(jnp.floor(phases * bins).astype(jnp.int32), 0, bins - 1),
                             bins, dtype=power.dtype)  # (T, 4, bins)
    out = {}
    for j, role in enumerate(roles):
        for sign, work in (("positive", jnp.maximum(power[:, :, j], 0.0)),
                           ("negative", jnp.maximum(-power[:, :, j], 0.0))):
            out[f"{role}_{sign}"] = jnp.einsum("tl,tlb->b", work, one_hot)
    return out


def _cot_power(log: RolloutLog, metrics: dict, sim: Simulator, params: GaitParams):
    """Joint power as CoT shares per step, with the joints' roles and the legs' phases.

    Returns:
      ``(power, roles, phases)``: ``tau qdot dt / (m g d)`` of shape ``(T, 4, joints per
      leg)``, zero outside the ``cost_of_transport`` metric's window (warm-up, after a
      fall); the role names of a leg's joints; each leg's phase ``(T, 4)`` at the start
      of the step (when its command was computed).
    """
    dt = sim.control_dt
    valid = log.valid.astype(log.tau.dtype) * (log.t > sim.config.warmup + 0.5 * dt)
    scale = dt / (sim.total_mass * GRAVITY * jnp.maximum(jnp.abs(metrics["distance"]), 1e-2))
    phases = jax.vmap(lambda t: leg_phases(t, params.step_time, params.offsets))(log.t - dt)
    per_leg = sim.num_joints // gaits.NUM_LEGS
    roles = ("hip", "knee") if per_leg == 2 else ("abduction", "hip", "knee")
    power = (log.tau * log.qd).reshape(log.t.shape[0], gaits.NUM_LEGS, per_leg)
    return power * (valid * scale)[:, None, None], roles, phases
