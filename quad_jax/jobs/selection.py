"""Choosing the final gait: re-scoring the final population and the archive on held-out
randomised models, and planning how much of that selection fits the run.

:func:`select_best` picks the candidate with the lowest selection score
(:func:`selection_scores`, ranked by :func:`rank_for_selection` after
``evaluation.selection_metric``) among :func:`selection_candidates`;
:func:`plan_selection` sizes the selection to :data:`SELECTION_SHARE` of the training
rollouts (a :class:`SelectionPlan`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from quad_jax.core import xla_options
from quad_jax.core.compiled import cached
from quad_jax.gait.planner import GaitParams
from quad_jax.opt.config import SELECTION_METRICS, OptimizeConfig
from quad_jax.opt.evaluate import make_gait_loss
from quad_jax.opt.optimizer import GaitOptimizer, build_simulator, push_ranges_from_config


def _selection_scorer(opt: GaitOptimizer, num_models: int, seconds: float | None):
    """Jitted ``(gaits, key) -> (costs, mean metrics)``, built once per optimiser and setting."""
    return cached(opt, ("selection", num_models, seconds),
                  lambda: _build_selection_scorer(opt, num_models, seconds))


def _build_selection_scorer(opt: GaitOptimizer, num_models: int, seconds: float | None):
    if seconds is None:
        loss = opt.make_loss(num_models)
    else:
        sim = build_simulator(opt.cfg, duration=seconds, robot=opt.sim.robot)
        loss = make_gait_loss(sim, opt.objective, opt.ranges, num_models,
                              push_ranges_from_config(opt.cfg.evaluation.push, sim))

    def score(params, key):
        cost, (_, metrics) = loss(params, key)
        keep = ("mean_forward_velocity", "cost_of_transport", "fell")
        return cost, {k: metrics[k] for k in keep}

    return xla_options.jit(jax.vmap(score, in_axes=(0, None)))


# Score of a candidate that misses the constraints of the "cost_of_transport" selection:
# this plus its objective, so such candidates rank after every qualifying one.
UNQUALIFIED_OFFSET = 1e6


def rank_for_selection(objective, speed, cot, fell, metric: str, target_speed: float,
                       speed_tolerance: float) -> np.ndarray:
    """Selection scores (lower is better) of candidates from their held-out results.

    Args:
      objective, speed, cot, fell: ``(N,)`` mean objective, forward speed, cost of
        transport and fall fraction of each candidate over the selection models.
      metric: ``"objective"``: the objective itself; ``"cost_of_transport"``: the CoT
        of candidates within ``speed_tolerance`` (a fraction) of ``target_speed`` that
        fell on none of the models, ``UNQUALIFIED_OFFSET + objective`` for the others.
      target_speed: commanded forward speed, m/s.
      speed_tolerance: allowed relative speed error of a qualifying candidate.

    Returns:
      ``(N,)`` scores; inf where the objective is not finite.
    """
    objective = np.asarray(objective, dtype=float)
    if metric == "objective":
        scores = objective
    elif metric == "cost_of_transport":
        speed_ok = np.abs(np.asarray(speed) - target_speed) <= speed_tolerance * target_speed
        ok = speed_ok & (np.asarray(fell) == 0) & np.isfinite(np.asarray(cot, dtype=float))
        scores = np.where(ok, np.asarray(cot, dtype=float), UNQUALIFIED_OFFSET + objective)
    else:
        raise ValueError(f"selection metric {metric!r}; allowed: {', '.join(SELECTION_METRICS)}")
    return np.where(np.isfinite(objective), scores, np.inf)


def selection_scores(opt: GaitOptimizer, gaits: GaitParams, num_models: int, seed: int,
                     seconds: float | None = None, with_objective: bool = False):
    """Selection score of each gait of a batch on held-out randomised models.

    The score follows ``evaluation.selection_metric`` (see :func:`rank_for_selection`):
    the objective, or the cost of transport of gaits that track the commanded speed
    without a fall. The scoring function is traced once per optimiser, ``num_models``
    and ``seconds``, so scoring the optimiser's and the grid's finalists compiles it once.

    Args:
      opt: the optimiser (simulator, objective and randomisation ranges).
      gaits: gait parameters with a leading batch axis.
      num_models: randomised models per gait.
      seed: PRNG seed of those models (keep it apart from the verification's).
      seconds: rollout length; None scores with the training loss (its horizon and
        pushes), a number with rollouts that long and the evaluation's pushes.
      with_objective: also return each gait's objective on those models.

    Returns:
      ``(N,)`` scores, lower is better, inf where the objective is not finite (with
      ``with_objective``: ``(scores, objectives)``).
    """
    costs, metrics = _selection_scorer(opt, num_models, seconds)(gaits, jax.random.PRNGKey(seed))
    ev = opt.cfg.evaluation
    scores = rank_for_selection(costs, metrics["mean_forward_velocity"],
                                metrics["cost_of_transport"], metrics["fell"],
                                ev.selection_metric, opt.cfg.objective.target_speed,
                                ev.selection_speed_tolerance)
    return (scores, np.asarray(costs, dtype=float)) if with_objective else scores


def selection_candidates(opt: GaitOptimizer, state, count: int | None = None) -> dict:
    """The candidates of the final selection, stacked.

    Args:
      opt, state: the optimiser and its final state.
      count: None: the final population and then the archive (best training value
        first), :meth:`GaitOptimizer.candidates`; a number: the first ``count`` of the
        archive's filled slots (best training value first), then the final population
        (whose candidates have no training value since their last update), then the
        archive's empty slots.

    The candidates are host (NumPy) arrays, so the selection runs on one device whatever
    the training's sharding: its batch (candidates x models) is larger than
    :func:`quad_jax.core.parallel.max_rows_per_device` allows on several CPU devices.
    """
    if count is None:
        return jax.tree.map(np.asarray, opt.candidates(state))
    values = np.asarray(state.archive_value)
    order = np.argsort(values, kind="stable")
    filled, empty = order[np.isfinite(values[order])], order[~np.isfinite(values[order])]

    def stack(a, p):
        a = np.asarray(a)
        return np.concatenate([a[filled], np.asarray(p), a[empty]], 0)[:count]

    return jax.tree.map(stack, state.archive_theta, state.theta)


def select_best(opt: GaitOptimizer, state, num_models: int, seed: int,
                seconds: float | None = None, count: int | None = None):
    """Re-score the final population and the archive (see :func:`selection_scores`).

    Args:
      count: score only these many candidates (see :func:`selection_candidates`).

    Returns:
      ``(best GaitParams, scores of every candidate, index of the best, objective of
      every candidate)``.
    """
    candidates = selection_candidates(opt, state, count)
    scores, objectives = selection_scores(opt, jax.vmap(opt.space.to_params)(candidates),
                                          num_models, seed, seconds, with_objective=True)
    i = int(np.argmin(scores))
    return opt.params_of(jax.tree.map(lambda x: x[i], candidates)), scores, i, objectives


SELECTION_SHARE = 1.0
"""The final selection simulates at most this share of the rollout-seconds (rollouts x
simulated seconds) that the run's training iterations simulated. A training rollout costs
at least a selection rollout (it is differentiated, or one of an estimate's ES rollouts),
so the selection takes at most about as long as the iterations (plus its compilation).
The default jobs fit: planar, 40 x 16 training rollouts of 3 s (1920 rollout-s) against
17 x 8 selection rollouts of 5 s (680); go1, 1920 against 24 x 16 of 5 s (1920). The
verification (``evaluation.num_rollouts`` for the chosen and for the initial gait) is the
run's claim and is never reduced; it is counted in no budget (``--quick`` shrinks it)."""


class SelectionPlan(NamedTuple):
    """What the final selection scores (see :func:`plan_selection`)."""

    candidates: int  # candidates scored (1: none scored, the best training candidate wins)
    models: int  # held-out models per candidate
    seconds: float  # length of a selection rollout, s
    rollouts: int  # selection rollouts (0 when one candidate is left)
    reduced: str | None  # what SELECTION_SHARE reduced, None when nothing

    @property
    def count(self) -> int | None:
        """``count`` of :func:`select_best`: None when the selection was not reduced."""
        return None if self.reduced is None else self.candidates


def plan_selection(cfg: OptimizeConfig, training_rollouts: int) -> SelectionPlan:
    """The final selection that fits :data:`SELECTION_SHARE` of the training rollouts.

    The configured selection (``population.size + evaluation.selection_archive``
    candidates on ``evaluation.selection_models`` models) is kept when it fits; else
    the models are reduced to what fits every candidate, and when not even one model
    per candidate fits, the candidates to the best by training value (see
    :func:`selection_candidates`) on one model; one candidate left is chosen unscored.

    Args:
      cfg: the run's config.
      training_rollouts: rollouts the training iterations simulated (``state.rollouts``).
    """
    ev = cfg.evaluation
    seconds = ev.selection_seconds or cfg.sim.duration
    n, m = cfg.population.size + ev.selection_archive, ev.selection_models
    allowed = int(SELECTION_SHARE * training_rollouts * cfg.sim.duration / seconds + 1e-9)
    if n * m <= allowed:
        return SelectionPlan(n, m, seconds, n * m, None)
    if n <= allowed:
        models = allowed // n
        return SelectionPlan(n, models, seconds, n * models,
                             f"models {m} -> {models} (of {n} candidates)")
    k = max(1, allowed)
    rollouts = k if k > 1 else 0
    return SelectionPlan(k, 1, seconds, rollouts,
                         f"candidates {n} -> {k} (best training values first), models {m} -> 1")
