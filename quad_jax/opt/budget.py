"""Memory estimates of batched rollouts, checked before anything compiles.

A run whose rollouts cannot fit in memory should be refused with the numbers,
not compiled for minutes and then killed by the allocator. The estimate is
linear in what XLA keeps alive:

- a forward rollout keeps its state and one log row per control step;
- a differentiated rollout keeps the tape: about one simulator state per
  physics step (``remat`` recomputes the rest).

The factors below are about twice XLA's own ``memory_analysis()`` of compiled
training steps (first order: ~0.75 states per physics step including the fixed
part, on ``planar`` and ``go1``; zeroth order: ~15 states per rollout), so the
check refuses runs that cannot fit, not runs near the limit
(``experiments/bench_memory.py`` measures the ratio).
"""

from __future__ import annotations

import os

import jax

from quad_jax.opt import estimators
from quad_jax.core.yaml_io import ConfigError

TAPE_STATES_PER_STEP = 1.5  # simulator states kept per differentiated physics step
LOG_STATES_PER_STEP = 0.1  # one log row per control step, in simulator states
FIXED_STATES = 32.0  # states per rollout independent of the horizon (buffers, solver)
HEADROOM = 0.8  # share of the available memory a run may plan to use


def available_memory_bytes() -> int:
    """Memory this process may use: ``$QUAD_JAX_MEMORY_LIMIT`` (bytes) or MemAvailable."""
    env = os.environ.get("QUAD_JAX_MEMORY_LIMIT")
    if env:
        return int(float(env))
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def state_bytes(sim) -> int:
    """Bytes of one simulator state (``mjx.Data``) of ``sim``."""
    return int(sum(x.nbytes for x in jax.tree.leaves(sim.init_data)))


def rollout_bytes(sim, rollouts: int, differentiate: bool) -> float:
    """Estimated peak bytes of ``rollouts`` rollouts of ``sim``'s horizon in one program."""
    physics_steps = sim.num_steps * sim.config.control_decimation
    per_step = TAPE_STATES_PER_STEP if differentiate else 0.0
    states = FIXED_STATES + per_step * physics_steps + LOG_STATES_PER_STEP * sim.num_steps
    return float(rollouts) * states * state_bytes(sim)


def check_memory(what: str, needed: float, hint: str) -> None:
    """Raise :class:`ConfigError` if ``needed`` bytes exceed the usable memory."""
    limit = HEADROOM * available_memory_bytes()
    if needed > limit:
        raise ConfigError(f"{what} needs about {needed / 2**30:.1f} GiB, more than the "
                          f"{limit / 2**30:.1f} GiB this machine can give it; {hint}")


def check_optimizer_memory(opt) -> None:
    """Refuse an optimiser whose training step, selection or verification cannot fit."""
    cfg = opt.cfg
    differentiate = cfg.estimator.name != "zeroth_order"
    # rollouts in one step's program (rollouts_per_iteration also charges gradient windows);
    # a windowed gradient's tape is sized as if it spanned the whole rollout (an upper bound)
    in_flight = int(cfg.population.size * cfg.randomization.num_models
                    * estimators.rollouts_per_estimate(cfg.estimator.name, cfg.estimator.num_pairs))
    check_memory(f"a training step ({in_flight} rollouts of {cfg.sim.duration:g} s)",
                 rollout_bytes(opt.sim, in_flight, differentiate),
                 "lower population.size, randomization.num_models, estimator.num_pairs or "
                 "sim.duration")
    ev = cfg.evaluation
    selection = (cfg.population.size + ev.selection_archive) * ev.selection_models
    seconds = ev.selection_seconds or cfg.sim.duration
    scale = max(seconds, ev.seconds) / cfg.sim.duration
    check_memory(f"the final selection ({selection} rollouts of {seconds:g} s)",
                 scale * rollout_bytes(opt.sim, selection, False),
                 "lower evaluation.selection_models or evaluation.selection_archive")
    check_memory(f"the verification ({ev.num_rollouts} rollouts of {ev.seconds:g} s)",
                 scale * rollout_bytes(opt.sim, ev.num_rollouts, False),
                 "lower evaluation.num_rollouts or evaluation.seconds")
