"""Baselines in the optimiser's harness: CMA-ES, random search, grid search, defaults.

Every method scores candidates with the same loss (expected cost over the same
randomised models per generation, keyed like the gradient optimiser's
iterations) and counts rollouts the same way (one rollout = one candidate on one
randomised model), so curves of best score vs rollouts are comparable.
Each returns a :class:`BaselineResult`.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.core import xla_options
from quad_jax.core.errors import ConfigError
from quad_jax.opt.optimizer import GaitOptimizer
from quad_jax.gait.planner import GaitParams

BASELINES = ("cmaes", "random", "grid", "default")


class BaselineResult(NamedTuple):
    """Best gait found, the curve of (rollouts used, best score so far) and every new best."""

    name: str
    best_params: GaitParams
    best_value: float
    curve: list  # [(rollouts, best_value)]
    improvements: tuple = ()  # ((rollouts, GaitParams), ...): the best gait each time it changed
    final_population: tuple = ()  # (GaitParams, ...): CMA-ES's last mean and generation,
    # the grid's best points
    elapsed: tuple = ()  # wall seconds from the start at each curve point (compile included)


def _population_loss(opt: GaitOptimizer):
    return xla_options.jit(jax.vmap(lambda th, key: opt.loss(th, key)[0], in_axes=(0, None)))


def cmaes(opt: GaitOptimizer, budget: int, population: int = 16, sigma: float = 0.5,
          seed: int = 0) -> BaselineResult:
    """CMA-ES (evosax) on the unconstrained ``theta`` of the optimiser's search space.

    Raises:
      ConfigError: evosax is not installed (``pip install "quad_jax[baselines]"``).
    """
    from jax.flatten_util import ravel_pytree

    try:
        from evosax.algorithms import CMA_ES
    except ImportError:
        raise ConfigError('the CMA-ES baseline needs evosax: pip install "quad_jax[baselines]" '
                          '(or pip install -e ".[baselines]" in a checkout)') from None

    theta0 = opt.space.from_params(opt.start_gait)
    flat0, unravel = ravel_pytree(theta0)
    strategy = CMA_ES(population_size=population, solution=flat0)
    params = strategy.default_params.replace(std_init=sigma)
    key, k_init = jax.random.split(jax.random.PRNGKey(seed))
    state = strategy.init(k_init, flat0, params)
    score = _population_loss(opt)
    per_gen = population * opt.cfg.randomization.num_models
    best_value, best_flat, used, curve, improved = math.inf, flat0, 0, [], []
    t0, elapsed = time.perf_counter(), []
    for gen in range(max(1, budget // per_gen)):
        k_ask, k_tell = jax.random.split(jax.random.fold_in(key, gen))
        x, state = strategy.ask(k_ask, state, params)
        fitness = score(jax.vmap(unravel)(x), opt.iteration_key(gen))
        fitness = jnp.where(jnp.isfinite(fitness), fitness, 1e3)
        state, _ = strategy.tell(k_tell, x, fitness, state, params)
        used += per_gen
        i = int(jnp.argmin(fitness))
        if float(fitness[i]) < best_value:
            best_value, best_flat = float(fitness[i]), x[i]
            improved.append((used, opt.params_of(unravel(best_flat))))
        curve.append((used, best_value))
        elapsed.append(time.perf_counter() - t0)
    final = (state.mean,) + tuple(x)
    return BaselineResult("cmaes", opt.params_of(unravel(best_flat)), best_value, curve, improved,
                          tuple(opt.params_of(unravel(f)) for f in final), tuple(elapsed))


def random_search(opt: GaitOptimizer, budget: int, batch: int = 16, spread: float = 1.5,
                  seed: int = 0) -> BaselineResult:
    """Gaussian samples in ``theta`` around the start gait (sigmoid maps them into bounds)."""
    score = _population_loss(opt)
    per_batch = batch * opt.cfg.randomization.num_models
    key = jax.random.PRNGKey(seed)
    best_value, best_theta, used, curve, improved = math.inf, None, 0, [], []
    t0, elapsed = time.perf_counter(), []
    for i in range(max(1, budget // per_batch)):
        # Candidate 0 of each draw is the start gait itself: keep it in the first batch only.
        pop = opt.space.initial_population(jax.random.fold_in(key, i), batch + 1, spread)
        pop = jax.tree.map(lambda x: x[:batch] if i == 0 else x[1:], pop)
        values = np.asarray(score(pop, opt.iteration_key(i)))
        values = np.where(np.isfinite(values), values, np.inf)
        used += per_batch
        j = int(np.argmin(values))
        if values[j] < best_value:
            best_value, best_theta = float(values[j]), jax.tree.map(lambda x: x[j], pop)
            improved.append((used, opt.params_of(best_theta)))
        curve.append((used, best_value))
        elapsed.append(time.perf_counter() - t0)
    return BaselineResult("random", opt.params_of(best_theta), best_value, curve, improved,
                          elapsed=tuple(elapsed))


def grid_points(opt: GaitOptimizer, per_axis: int) -> list:
    """(step_time, step_length, step_height) grid inside the search bounds."""
    b = opt.space.bounds
    axes = [np.linspace(b.step_time.low, b.step_time.high, per_axis),
            np.linspace(max(b.step_length.low, 0.02), b.step_length.high, per_axis),
            np.linspace(b.step_height.low, b.step_height.high, per_axis)]
    return list(itertools.product(*axes))


def _grid_gait(base: GaitParams, point) -> GaitParams:
    """``base`` with a grid point's (step_time, step_length, step_height)."""
    t, length, h = (jnp.asarray(x, base.step_time.dtype) for x in point)
    return base._replace(step_time=t, step_length=length, step_height=h)


def grid_search(opt: GaitOptimizer, budget: int, chunk: int = 64,
                num_models: int | None = None, keep: int = 1) -> BaselineResult:
    """Grid over (period, step length, step height); other fields stay at the start gait.

    The grid has ``floor(cbrt(budget / num_models))`` points per axis; the
    start gait's Bezier swing, duty and body height are kept. Every point is scored
    on the same ``num_models`` randomised models (default: the config's
    ``randomization.num_models``); with one model the grid picks a gait tuned to
    that one draw, so fewer points on more models can be the stronger baseline.
    The ``keep`` best points are returned as ``final_population`` (best first).
    """
    k = num_models or opt.cfg.randomization.num_models
    per_axis = max(2, int(math.floor((budget / k) ** (1 / 3) + 1e-9)))
    points = grid_points(opt, per_axis)
    base = opt.start_gait
    loss = opt.make_loss(k)
    score = xla_options.jit(jax.vmap(lambda p, key: loss(p, key)[0], in_axes=(0, None)))
    key = opt.iteration_key(0)  # one set of models for the whole grid (common random numbers)
    best_value, best_params, used, curve, improved = math.inf, base, 0, [], []
    scored = []  # (value, point)
    for start in range(0, len(points), chunk):
        sub = points[start:start + chunk]
        sub = sub + [sub[-1]] * (chunk - len(sub))  # fixed batch shape: one compile
        batch = jax.tree.map(lambda *x: jnp.stack(x), *[_grid_gait(base, pt) for pt in sub])
        values = np.asarray(score(batch, key))
        n_real = min(chunk, len(points) - start)
        values = np.where(np.isfinite(values[:n_real]), values[:n_real], np.inf)
        scored += list(zip(values.tolist(), sub[:n_real]))
        used += n_real * k
        j = int(np.argmin(values))
        if values[j] < best_value:
            best_value = float(values[j])
            best_params = jax.tree.map(lambda x: x[j], batch)
            improved.append((used, best_params))
        curve.append((used, best_value))
    top = sorted(range(len(scored)), key=lambda i: scored[i][0])[:keep]
    final = tuple(_grid_gait(base, scored[i][1]) for i in top)
    return BaselineResult("grid", best_params, best_value, curve, improved, final)


def default_gait(opt: GaitOptimizer, tutorial: bool = True) -> BaselineResult:
    """The tutorial's parameters (T 1 s, L 0.06 m, h 0.05 m) at the robot's stance depth."""
    params = opt.sim.default_gait("trot", step_time=1.0, step_length=0.06, step_height=0.05) \
        if tutorial else opt.start_gait
    loss = opt.make_loss(opt.cfg.randomization.num_models)
    value = float(xla_options.jit(lambda p: loss(p, opt.iteration_key(0))[0])(params))
    n = opt.cfg.randomization.num_models
    return BaselineResult("default", params, value, [(n, value)], [(n, params)])
