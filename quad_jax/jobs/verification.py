"""Verifying gaits: scores on ``evaluation.num_rollouts`` unseen randomised models with
pushes (:func:`verify_gaits`), the MJX-vs-native MuJoCo cross-check on the nominal model
(:func:`native_agreement`), and whether a verification result is finite.
"""

from __future__ import annotations

import math

import jax

from quad_jax.core import xla_options
from quad_jax.opt.config import OptimizeConfig
from quad_jax.opt.evaluate import make_verification, summarize_verification
from quad_jax.opt.optimizer import GaitOptimizer, build_simulator, push_ranges_from_config


def verify_gaits(cfg: OptimizeConfig, opt: GaitOptimizer, gaits: dict) -> tuple:
    """Score named gaits on ``evaluation.num_rollouts`` unseen randomised models with pushes."""
    ev = cfg.evaluation
    sim = build_simulator(cfg, duration=ev.seconds, robot=opt.sim.robot)
    pushes = push_ranges_from_config(ev.push, sim)
    verify = xla_options.jit(make_verification(sim, opt.objective, opt.ranges, pushes,
                                               ev.num_rollouts))
    key = jax.random.PRNGKey(ev.seed)
    out = {}
    for name, params in gaits.items():
        costs, metrics = verify(params, key)
        out[name] = summarize_verification(costs, metrics, cfg.objective.target_speed)
    return out, sim


def native_agreement(sim, params) -> dict:
    """MJX vs native MuJoCo on the nominal model over the whole evaluation horizon."""
    from quad_jax.sim import native

    c = native.compare_mjx_native(sim, params, seconds=sim.num_steps * sim.control_dt)
    keep = ("seconds", "mjx_mean_forward_velocity", "native_mean_forward_velocity",
            "velocity_diff", "mjx_fell", "native_fell", "fell_agree", "base_pos_max")
    out = {k: c[k] for k in keep if k in c}
    vm, vn = out["mjx_mean_forward_velocity"], out["native_mean_forward_velocity"]
    out["velocity_relative_diff"] = abs(vm - vn) / max(abs(vn), 1e-6)
    return out


def _is_finite_result(evaluation: dict) -> bool:
    keys = ("objective", "mean_forward_velocity", "cost_of_transport")
    return all(isinstance(evaluation.get(k), (int, float)) and math.isfinite(evaluation[k])
               for k in keys)
