"""Scoring gaits on batches of randomised models: the shared harness.

The optimiser, the baselines and the verification all score candidates with
the same function: a gait's cost is the objective averaged over randomised
models (common random numbers: one key -> the same models for every
candidate). Verification re-evaluates a gait on unseen seeds with pushes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.opt.objectives import Objective
from quad_jax.gait.planner import GaitParams
from quad_jax.sim.randomize import (DomainRanges, PushRanges, push_in_axes, random_pushes,
                                randomize_models)
from quad_jax.sim.rollout import Simulator


def make_gait_loss(sim: Simulator, objective: Objective, ranges: DomainRanges, num_models: int,
                   push_ranges: PushRanges | None = None, windowed: bool = False):
    """``loss(params, key) -> (cost, (terms, metrics))`` averaged over randomised models.

    Args:
      sim: the simulator (static horizon and robot).
      objective: cost terms and weights.
      ranges: domain randomisation ranges.
      num_models: randomised models per evaluation (the expected cost over them).
      push_ranges: if given, each rollout also gets one random push on the base.
      windowed: score with :meth:`Simulator.windowed_rollout` (the same values; the
        gradient of a few windows per rollout, drawn from the key).

    Returns:
      A pure function of one gait and a PRNG key (vmap over gaits with the key
      shared for common random numbers).
    """
    base_id = sim.robot.base_body_id

    def loss(params: GaitParams, key):
        models, axes = randomize_models(sim.model, key, num_models, ranges, base_id)
        if push_ranges is None:
            pushes, push_axes = None, None
        else:
            # fold_in keeps the models identical to the push-free loss for the same key.
            pushes = random_pushes(jax.random.fold_in(key, 1), num_models, push_ranges)
            push_axes = push_in_axes()
        if windowed:
            window_keys = jax.random.split(jax.random.fold_in(key, 2), num_models)
            _, metrics = jax.vmap(sim.windowed_rollout, in_axes=(None, axes, push_axes, 0))(
                params, models, pushes, window_keys)
        else:
            _, metrics = jax.vmap(sim.rollout, in_axes=(None, axes, push_axes))(
                params, models, pushes)
        target = sim.target_base_height(params)
        costs, terms = jax.vmap(lambda m: objective(m, target))(metrics)
        mean = lambda d: {k: jnp.mean(v) for k, v in d.items()}  # noqa: E731
        return jnp.mean(costs), (mean(terms), mean(metrics))

    return loss


def make_verification(sim: Simulator, objective: Objective, ranges: DomainRanges,
                      push_ranges: PushRanges, num_rollouts: int):
    """``verify(params, key) -> (costs, metrics)`` per rollout on randomised models + pushes."""
    base_id = sim.robot.base_body_id

    def verify(params: GaitParams, key):
        k_model, k_push = jax.random.split(key)
        models, axes = randomize_models(sim.model, k_model, num_rollouts, ranges, base_id)
        pushes = random_pushes(k_push, num_rollouts, push_ranges)
        _, metrics = jax.vmap(sim.rollout, in_axes=(None, axes, push_in_axes()))(
            params, models, pushes)
        target = sim.target_base_height(params)
        costs, _ = jax.vmap(lambda m: objective(m, target))(metrics)
        return costs, metrics

    return verify


def summarize_verification(costs, metrics, target_speed: float) -> dict:
    """Plain-Python summary of per-rollout verification results."""
    m = {k: np.asarray(v, dtype=float) for k, v in metrics.items()}
    v = m["mean_forward_velocity"]
    ok = m["fell"] < 0.5
    return {
        "num_rollouts": int(v.shape[0]),
        "falls": int(np.sum(~ok)),
        "mean_forward_velocity": float(np.mean(v)),
        "mean_forward_velocity_std": float(np.std(v)),
        "min_forward_velocity": float(np.min(v)),
        "max_forward_velocity": float(np.max(v)),
        "speed_error_fraction": float(abs(np.mean(v) - target_speed) / target_speed),
        "worst_speed_error_fraction": float(np.max(np.abs(v - target_speed)) / target_speed),
        "cost_of_transport": float(np.mean(m["cost_of_transport"])),
        "cost_of_transport_median": float(np.median(m["cost_of_transport"])),
        "roll_rms": float(np.mean(m["roll_rms"])),
        "pitch_rms": float(np.mean(m["pitch_rms"])),
        "foot_slip": float(np.mean(m["foot_slip"])),
        # the heading the open-loop gait loses (pushes, uneven friction) costs forward speed
        "mean_abs_yaw_drift": float(np.mean(np.abs(m["yaw_drift"]))),
        "max_abs_yaw_drift": float(np.max(np.abs(m["yaw_drift"]))),
        "max_torque_fraction": float(np.max(m["max_torque_fraction"])),
        "objective": float(np.mean(np.asarray(costs, dtype=float))),
        "tracks_within_5_percent": bool(abs(np.mean(v) - target_speed) <= 0.05 * target_speed),
    }
