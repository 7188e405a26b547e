"""Population gait optimisation: estimator -> optax update, vmapped over candidates.

``GaitOptimizer`` builds everything from an :class:`OptimizeConfig`: the
simulator, the search space (``theta`` <-> feasible gaits), the expected cost
over randomised models, the gradient estimator and the optax optimiser. The
population's ``theta`` and optimiser states carry a leading candidate axis and
are sharded over ``jax.devices()`` when there are several.

Determinism: iteration ``i`` uses ``fold_in(PRNGKey(seed), i)`` for its
randomised models and perturbations, so a run resumed from a checkpoint gives
the same result as an uninterrupted one, and the same seed gives the same result.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from quad_jax.core import checkpoint, parallel, xla_options
from quad_jax.opt import estimators
from quad_jax.core.errors import ConfigError
from quad_jax.opt.evaluate import make_gait_loss
from quad_jax.opt.objectives import Objective
from quad_jax.opt.config import OptimizeConfig
from quad_jax.gait.planner import GaitParams
from quad_jax.sim.randomize import DomainRanges, PushRanges
from quad_jax.opt.start_gait import initial_gait, with_stable_timestep  # noqa: F401
from quad_jax.robot.loader import load_robot
from quad_jax.opt.search_space import Bounds, SearchBounds, SearchSpace
from quad_jax.sim.rollout import Simulator, SimConfig

CHECKPOINT_NAME = checkpoint.CHECKPOINT_NAME


class PopulationState(NamedTuple):
    """Everything that changes during a run (checkpointed)."""

    theta: dict  # leading axis: candidates
    opt_state: object  # vmapped optax state
    best_theta: dict  # single candidate
    best_value: float
    iteration: int
    rollouts: float  # rollouts charged (see estimators.rollouts_per_estimate)
    # the best candidate of each of the iterations with the lowest training values
    # (leading axis: ``evaluation.selection_archive``; unfilled slots have value inf)
    archive_theta: dict
    archive_value: np.ndarray


def make_optimizer(cfg) -> optax.GradientTransformation:
    """The optax chain from the ``optimizer`` config section (clip -> optimiser)."""
    n, lr = cfg.iterations, cfg.learning_rate
    if cfg.schedule == "constant":
        schedule = optax.constant_schedule(lr)
    elif cfg.schedule == "cosine":
        schedule = optax.cosine_decay_schedule(lr, decay_steps=max(n, 1), alpha=0.1)
    else:
        schedule = optax.warmup_cosine_decay_schedule(
            0.0, lr, warmup_steps=max(cfg.warmup_iterations, 1), decay_steps=max(n, 2),
            end_value=0.1 * lr)
    base = {"adam": optax.adam, "adamw": optax.adamw, "sgd": optax.sgd, "lamb": optax.lamb}
    parts = [optax.clip_by_global_norm(cfg.clip_norm)] if cfg.clip_norm else []
    return optax.chain(*parts, base[cfg.name](schedule))


def population_step(loss_fn, estimator, optimizer, theta, opt_state, key,
                    common_random_numbers: bool = True):
    """One vmapped estimate + optax update of every candidate.

    A candidate whose loss or gradient is not finite keeps its ``theta`` and
    optimiser state unchanged, so it cannot poison the others or its own state.

    Args:
      loss_fn: ``(theta, key) -> (loss, aux)`` for one candidate.
      estimator: ``(loss_fn, theta, key) -> Estimate`` (see :mod:`quad_jax.opt.estimators`).
      optimizer: an optax gradient transformation.
      theta: population pytree with a leading candidate axis.
      opt_state: the vmapped optimiser state.
      key: this iteration's PRNG key.
      common_random_numbers: True: every candidate sees the same randomised models,
        pushes and perturbations (a fair ranking); False: candidate ``i`` uses
        ``fold_in(key, i)``, so the candidates' noise is independent.

    Returns:
      ``(new_theta, new_opt_state, estimate)`` with a leading candidate axis.
    """
    size = jax.tree.leaves(theta)[0].shape[0]
    if common_random_numbers:
        est = jax.vmap(lambda th: estimator(loss_fn, th, key))(theta)
    else:
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(size))
        est = jax.vmap(lambda th, k: estimator(loss_fn, th, k))(theta, keys)
    updates, new_opt = jax.vmap(optimizer.update)(est.grad, opt_state, theta)
    new_theta = optax.apply_updates(theta, updates)

    def keep_if_bad(new, old):
        if getattr(new, "ndim", 0) == 0:
            return new
        mask = est.finite.reshape(est.finite.shape + (1,) * (new.ndim - 1))
        return jnp.where(mask, new, old)

    new_theta = jax.tree.map(keep_if_bad, new_theta, theta)
    new_opt = jax.tree.map(keep_if_bad, new_opt, opt_state)
    return new_theta, new_opt, est


def select_population(theta, opt_state, values, key, fraction: float, jitter: float,
                      islands: int = 1):
    """Truncation selection: the worst candidates restart from jittered copies of the best.

    The population is split into ``islands`` equal blocks of consecutive candidates
    (``P / islands`` each); in every block the ``k = max(1, int(P / islands * fraction))``
    candidates with the highest ``values`` (non-finite values count as worst) take the
    ``theta`` and optimiser state of the block's ``k`` best, plus Gaussian noise of std
    ``jitter`` on ``theta`` so the copies explore apart. Copies never cross blocks, so one
    lineage cannot take the whole population. A block of one is left unchanged.

    Args:
      theta: population pytree with a leading candidate axis ``P``.
      opt_state: the vmapped optimiser state (leading axis ``P`` on every array leaf).
      values: ``(P,)`` losses that rank the candidates.
      key: PRNG key of the jitter.
      fraction: share of each island replaced, in (0, 1).
      jitter: noise std in the unconstrained search space.
      islands: number of blocks; must divide ``P``.

    Returns:
      ``(theta, opt_state)`` with the same structure and shapes.
    """
    size = values.shape[0]
    if size % islands:
        raise ValueError(f"population.islands = {islands} must divide population.size = {size}")
    block = size // islands
    if block < 2:
        return theta, opt_state
    k = max(1, int(block * fraction))
    ranked = jnp.where(jnp.isfinite(values), values, jnp.inf).reshape(islands, block)
    order = jnp.argsort(ranked, axis=1) + (block * jnp.arange(islands))[:, None]
    worst, best = order[:, block - k:].ravel(), order[:, :k].ravel()
    source = jnp.arange(size).at[worst].set(best)
    replaced = jnp.zeros(size, bool).at[worst].set(True)
    leaves, treedef = jax.tree.flatten(theta)
    keys = jax.random.split(key, len(leaves))

    def copy_and_jitter(x, leaf_key):
        noise = jitter * jax.random.normal(leaf_key, x.shape, x.dtype)
        mask = replaced.reshape((size,) + (1,) * (x.ndim - 1))
        return x[source] + jnp.where(mask, noise, 0.0)

    theta = jax.tree.unflatten(treedef, [copy_and_jitter(x, kk) for x, kk in zip(leaves, keys)])
    opt_state = jax.tree.map(lambda x: x[source] if getattr(x, "ndim", 0) else x, opt_state)
    return theta, opt_state


def update_archive(archive_theta: dict, archive_value: np.ndarray, theta: dict, value: float):
    """Put one iteration's best candidate into a fixed-size archive of the best ones.

    The candidate takes the slot of the archive's worst entry if its (finite) training
    value is lower; otherwise the archive is returned unchanged.

    Args:
      archive_theta: pytree of arrays with a leading archive axis ``K``.
      archive_value: ``(K,)`` training values (inf: empty slot).
      theta: the candidate (one entry, no leading axis).
      value: its training value.

    Returns:
      ``(archive_theta, archive_value)``, new arrays.
    """
    worst = int(np.argmax(archive_value))
    if not (np.isfinite(value) and value < archive_value[worst]):
        return archive_theta, archive_value
    values = np.array(archive_value, dtype=float)
    values[worst] = value

    def put(a, x):
        a = np.array(a)
        a[worst] = np.asarray(x)
        return a

    return jax.tree.map(put, archive_theta, theta), values


# Fields whose default bounds do not scale with the robot (SearchBounds holds them).
_FIXED_BOUND_FIELDS = ("step_time", "duty", "axial_support", "stance_stiffness",
                       "stance_damping", "swing_x", "swing_lift")


def default_bounds(sim: Simulator, cfg: OptimizeConfig) -> SearchBounds:
    """Search bounds scaled to the robot, overridden by the config's bounds.

    Body height, step length, step height and penetration default to ranges derived
    from the robot's legs (so that every candidate stays IK-reachable); the other
    fields default to :class:`SearchBounds`' values.

    Raises:
      ConfigError: given bounds that the robot cannot reach, or that leave a derived
        range empty (naming the fields that caused it).
    """
    given = cfg.search_space.bounds
    defaults = SearchBounds()
    fixed = {name: Bounds(*getattr(given, name)) if getattr(given, name)
             else getattr(defaults, name) for name in _FIXED_BOUND_FIELDS}
    degree = np.asarray(sim.default_gait().swing_controls).shape[-2] + 3
    scaled = _robot_scaled_bounds(sim.robot.spec, given, fixed, degree)
    return SearchBounds(**fixed, **{k: Bounds(*v) for k, v in scaled.items()})


def _robot_scaled_bounds(spec, given, fixed: dict, degree: int) -> dict:
    """``[low, high]`` of z_base, step_length, step_height and penetration for a robot."""
    z_nom = spec.nominal_z_base
    # Every leg must reach: the shortest outer and the largest inner radius, at the
    # deepest and the shallowest leg's stance (depth offsets).
    r_min, r_max = spec.reach
    r_max = r_max - 0.005 - max(spec.depth_offsets)
    r_min = r_min - min(spec.depth_offsets)
    if given.z_base and not r_min < given.z_base[0] <= given.z_base[1] < r_max:
        raise ConfigError(f"search_space.bounds.z_base = {given.z_base} m is outside the reach "
                          f"of robot {spec.name!r}'s legs: allowed ({r_min:.4f}, {r_max:.4f}) m")
    z = given.z_base or [round(0.85 * z_nom, 4), round(min(1.02 * z_nom, 0.97 * r_max), 4)]
    swing_x, duty_low = fixed["swing_x"], fixed["duty"].low
    x_hull = max(0.5 + (1 - duty_low) / (duty_low * degree), abs(swing_x.low), abs(swing_x.high))
    l_reach = math.sqrt(max(r_max**2 - z[1] ** 2, 0.0)) / x_hull
    h_reach = (z[0] - r_min - 0.01) / max(fixed["swing_lift"].high, 1.0)
    scaled = {
        "z_base": z,
        "step_length": given.step_length or [0.0, round(min(0.3, 0.98 * l_reach), 4)],
        "step_height": given.step_height or [0.02, round(min(0.3 * z_nom, h_reach), 4)],
        # Deeper mid-stance (the foot pressed along a constant-length arc), within reach.
        "penetration": given.penetration or [round(-0.02 * z_nom, 4),
                                             round(min(0.07 * z_nom, 0.99 * (r_max - z[1])), 4)],
    }
    causes = {"step_length": "z_base, swing_x, duty", "step_height": "z_base, swing_lift",
              "penetration": "z_base"}
    for name, cause in causes.items():
        low, high = scaled[name]
        if high < low:
            raise ConfigError(
                f"search_space.bounds ({cause}) leave no room for {name} on robot "
                f"{spec.name!r}: its robot-scaled bounds would be {[low, high]}; widen those "
                f"bounds or give search_space.bounds.{name}")
    return scaled


def build_simulator(cfg: OptimizeConfig, duration: float | None = None, robot=None) -> Simulator:
    """The rollout simulator for a config (``duration`` overrides ``sim.duration``)."""
    robot = with_stable_timestep(robot or load_robot(cfg.robot))
    s = cfg.sim
    return Simulator(robot, SimConfig(
        duration=duration or s.duration, control_decimation=s.control_decimation,
        swing_type="bezier", warmup=s.warmup, truncation_window=s.truncation_window,
        window_steps=s.window_steps, window_count=s.window_count,
        gravity_feedforward=s.gravity_feedforward, remat=s.remat))


START_MARGIN = 0.05  # of a bound's width: how far inside its bounds the start must lie


def start_inside_bounds(start: GaitParams, bounds: SearchBounds,
                        fields) -> tuple[GaitParams, list[str]]:
    """``start`` with each optimised scalar field moved to within :data:`START_MARGIN` of
    its bounds' width inside them, and one line per field moved. On the bounds the
    search space's sigmoid saturates (no gradient moves the field); a start gait written
    for a larger robot can lie beyond a small robot's robot-scaled bounds."""
    moved, notes = {}, []
    for name in fields:
        b = getattr(bounds, name, None)
        if b is None or b.high <= b.low:
            continue
        value = float(np.asarray(getattr(start, name)))
        margin = START_MARGIN * (b.high - b.low)
        inside = min(max(value, b.low + margin), b.high - margin)
        if inside != value:
            moved[name] = jnp.asarray(inside, getattr(start, name).dtype)
            notes.append(f"initial_gait.{name} {value:g} is at or beyond its search bounds "
                         f"[{b.low:g}, {b.high:g}]; starting from {inside:.4g}")
    return start._replace(**moved), notes


def with_robot_speed(cfg: OptimizeConfig, robot) -> OptimizeConfig:
    """``cfg`` with an unset ``objective.target_speed`` set to the robot's walking speed."""
    if cfg.objective.target_speed is not None:
        return cfg
    objective = cfg.objective.model_copy(update={"target_speed": robot.spec.walking_speed})
    return cfg.model_copy(update={"objective": objective})


def objective_from_config(cfg: OptimizeConfig) -> Objective:
    return Objective(cfg.objective.target_speed,
                     cfg.objective.weights)


def ranges_from_config(cfg: OptimizeConfig) -> DomainRanges:
    r = cfg.randomization
    return DomainRanges(**r.model_dump(include=set(DomainRanges.model_fields)))


def push_ranges_from_config(push, sim: Simulator) -> PushRanges | None:
    """Push ranges of a config's push section (None: no pushes); lateral on free bases."""
    if push is None:
        return None
    return PushRanges(**push.model_dump(), lateral=sim.robot.spec.base_joints == "free")


class GaitOptimizer:
    """A configured optimisation run (static parts built once, compiled once).

    Args:
      cfg: validated config.
      robot: optional pre-loaded robot (else ``cfg.robot`` is loaded).
    """

    def __init__(self, cfg: OptimizeConfig, robot=None):
        self.sim = build_simulator(cfg, robot=robot)
        self.cfg = cfg = with_robot_speed(cfg, self.sim.robot)
        bounds = default_bounds(self.sim, cfg)
        optimised = SearchSpace.optimised_fields(tuple(cfg.search_space.optimise))
        self.start_gait, moved = start_inside_bounds(initial_gait(self.sim, cfg), bounds,
                                                     optimised)
        for note in moved:
            warnings.warn(note, stacklevel=2)
        self.space = SearchSpace(self.start_gait, self.sim.geometry, bounds,
                                 tuple(cfg.search_space.optimise))
        self.objective = objective_from_config(cfg)
        self.ranges = ranges_from_config(cfg)
        self.push_ranges = push_ranges_from_config(cfg.randomization.push, self.sim)
        gait_loss = self.make_loss(cfg.randomization.num_models)
        self.loss = lambda theta, key: gait_loss(self.space.to_params(theta), key)
        est = cfg.estimator
        options = {} if est.name == "first_order" else {"num_pairs": est.num_pairs,
                                                          "sigma": est.sigma}
        if est.name == "hybrid":
            options["bias_tolerance"] = est.bias_tolerance
        self.estimator = estimators.get_estimator(est.name, **options)
        # Gradient estimators differentiate the windowed loss when sim.window_steps is set:
        # the same values, the gradient of a few windows per rollout.
        windowed = est.name != "zeroth_order" and self.sim.config.window_steps is not None
        gradient_loss = self.make_loss(cfg.randomization.num_models, windowed)
        self.gradient_loss = lambda theta, key: gradient_loss(self.space.to_params(theta), key)
        self.rollouts_per_iteration = (
            cfg.population.size * cfg.randomization.num_models
            * estimators.rollouts_per_estimate(est.name, est.num_pairs,
                                               self.sim.gradient_rollout_cost))
        self.optimizer = make_optimizer(cfg.optimizer)
        self.mesh = None
        n_dev = len(jax.devices())
        if cfg.population.shard and n_dev > 1 and cfg.population.size % n_dev == 0:
            nv = int(self.sim.mj_model.nv)
            if parallel.sharding_is_safe(self.rollouts_per_iteration, nv=nv):
                self.mesh = parallel.batch_mesh()
            else:
                warnings.warn(
                    f"population not sharded: {self.rollouts_per_iteration} rollouts per step "
                    f"over {n_dev} CPU devices is more than "
                    f"{parallel.max_rows_per_device(nv)} per device, where jaxlib's batched "
                    "LAPACK Cholesky can deadlock; running on one device (quad-jax optimize "
                    "--devices 1 avoids the split, a smaller population keeps it)",
                    stacklevel=2)
        # Zeroth order only evaluates rollouts; the others backpropagate through MJX.
        self._step = xla_options.jit(self._step_impl,
                                     differentiates=est.name != "zeroth_order")
        pop = cfg.population
        self._select = jax.jit(lambda th, st, v, k: select_population(
            th, st, v, k, pop.select_fraction, pop.select_jitter, pop.islands))

    def make_loss(self, num_models: int, windowed: bool = False):
        """The training loss on gaits: ``loss(params, key)`` over ``num_models`` models
        (``windowed``: its gradient from :meth:`Simulator.windowed_rollout`)."""
        return make_gait_loss(self.sim, self.objective, self.ranges, num_models, self.push_ranges,
                              windowed)

    # ---------------------------------------------------------------- state
    def init_state(self) -> PopulationState:
        key = jax.random.PRNGKey(self.cfg.seed)
        theta = self.space.initial_population(jax.random.fold_in(key, 10**6),
                                              self.cfg.population.size, self.cfg.population.spread)
        opt_state = jax.vmap(self.optimizer.init)(theta)
        best = jax.tree.map(lambda x: x[0], theta)
        size = self.cfg.evaluation.selection_archive
        archive = jax.tree.map(lambda x: np.repeat(np.asarray(x)[None], size, 0), best)
        return self._place(PopulationState(theta, opt_state, best, math.inf, 0, 0.0,
                                           archive, np.full(size, np.inf)))

    def _place(self, state: PopulationState) -> PopulationState:
        if self.mesh is None:
            return state
        theta = parallel.shard_leading_axis(state.theta, self.mesh)
        opt_state = parallel.shard_leading_axis(state.opt_state, self.mesh)
        return state._replace(theta=theta, opt_state=opt_state)

    # ----------------------------------------------------------------- step
    def _step_impl(self, theta, opt_state, key):
        return population_step(self.gradient_loss, self.estimator, self.optimizer, theta, opt_state, key,
                               self.cfg.population.common_random_numbers)

    def iteration_key(self, iteration: int):
        return jax.random.fold_in(jax.random.PRNGKey(self.cfg.seed), iteration)

    def step(self, state: PopulationState):
        """One iteration; returns the new state and this iteration's statistics."""
        theta, opt_state, est = self._step(state.theta, state.opt_state,
                                           self.iteration_key(state.iteration))
        values = np.asarray(est.value, dtype=float)
        i_best = int(np.argmin(values))
        best_theta, best_value = state.best_theta, state.best_value
        winner = jax.tree.map(lambda x: np.asarray(x[i_best]), state.theta)
        if values[i_best] < best_value:
            best_value, best_theta = float(values[i_best]), winner
        archive_theta, archive_value = update_archive(state.archive_theta, state.archive_value,
                                                      winner, values[i_best])
        terms, metrics = est.aux
        stats = {
            "iteration": state.iteration + 1,
            "best_value": best_value,
            "pop_min": float(values.min()), "pop_median": float(np.median(values)),
            "pop_max": float(values.max()),
            "speed": float(np.asarray(metrics["mean_forward_velocity"])[i_best]),
            "cot": float(np.asarray(metrics["cost_of_transport"])[i_best]),
            "falls": float(np.mean(np.asarray(metrics["fell"]))),
            "finite_fraction": float(np.mean(np.asarray(est.finite))),
            "alpha": float(np.mean(np.asarray(est.alpha))),
            **{f"term_{k}": float(np.asarray(v)[i_best]) for k, v in terms.items()},
        }
        every = self.cfg.population.select_every
        if every is not None and (state.iteration + 1) % every == 0:
            theta, opt_state = self._select(
                theta, opt_state, est.value,
                jax.random.fold_in(self.iteration_key(state.iteration), 1))
        new = self._place(PopulationState(theta, opt_state, best_theta, best_value,
                                          state.iteration + 1,
                                          state.rollouts + self.rollouts_per_iteration,
                                          archive_theta, archive_value))
        stats["rollouts"] = new.rollouts
        return new, stats

    # ------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path, state: PopulationState, history: list) -> Path:
        """Write a data-only checkpoint (:mod:`quad_jax.core.checkpoint`), atomically."""
        return checkpoint.save(path, self.cfg.model_dump(), state, history)

    def load_checkpoint(self, path):
        """Restore ``(state, history)``; the checkpoint's config must equal this run's.

        Raises:
          CheckpointError: a missing or corrupt file, another config (naming the
            differing keys), or arrays that do not fit this run's state.
        """
        s, history = checkpoint.load(path, self.cfg.model_dump(), self.init_state())
        arrays = lambda tree: jax.tree.map(jnp.asarray, tree)  # noqa: E731
        state = PopulationState(arrays(s.theta), arrays(s.opt_state), arrays(s.best_theta),
                                float(s.best_value), int(s.iteration), float(s.rollouts),
                                jax.tree.map(np.asarray, s.archive_theta),
                                np.asarray(s.archive_value))
        if not 0 <= state.iteration <= self.cfg.optimizer.iterations:
            raise checkpoint.CheckpointError(
                f"checkpoint {str(path)!r}: iteration {state.iteration} is outside "
                f"[0, {self.cfg.optimizer.iterations}]")
        return self._place(state), history

    # ------------------------------------------------------------------ run
    def run(self, checkpoint_path=None, resume: bool = False, progress=None,
            max_iterations: int | None = None, start=None, stop=None):
        """Optimise; returns ``(state, history)``.

        Args:
          checkpoint_path: where to save checkpoints every ``checkpoint_every``
            iterations (and at the end); None disables them.
          resume: continue from ``checkpoint_path`` (which must exist).
          progress: callable ``(stats, elapsed_s)`` called every iteration.
          max_iterations: stop after this many iterations in total (for tests of
            interrupted runs); default ``optimizer.iterations``.
          start: ``(state, history)`` to continue from, e.g. a loaded checkpoint
            (instead of ``resume``).
          stop: callable ``(state, history) -> bool`` called after every iteration,
            before that iteration's checkpoint; True ends the run there (unsaved).
        """
        if resume:
            if checkpoint_path is None:
                raise ValueError("resume=True needs a checkpoint_path")
            start = self.load_checkpoint(checkpoint_path)
        state, history = start if start is not None else (self.init_state(), [])
        history = list(history)
        total = self.cfg.optimizer.iterations if max_iterations is None else max_iterations
        t0 = time.perf_counter() - (history[-1]["elapsed_s"] if history else 0.0)
        while state.iteration < total:
            state, stats = self.step(state)
            stats["elapsed_s"] = time.perf_counter() - t0
            history.append(stats)
            if progress is not None:
                progress(stats, stats["elapsed_s"])
            if stop is not None and stop(state, history):
                break
            due = state.iteration % self.cfg.checkpoint_every == 0 or state.iteration == total
            if checkpoint_path is not None and due:
                self.save_checkpoint(checkpoint_path, state, history)
        return state, history

    def params_of(self, theta) -> GaitParams:
        """Gait parameters of one candidate's ``theta``."""
        return self.space.to_params(jax.tree.map(jnp.asarray, theta))

    def candidates(self, state: PopulationState) -> dict:
        """Final population plus the archive (best-so-far first), stacked (for selection).

        With ``evaluation.selection_archive = 1`` the archive is the best-so-far alone.
        """
        order = np.argsort(state.archive_value, kind="stable")
        archive = jax.tree.map(lambda x: jnp.asarray(np.asarray(x)[order]), state.archive_theta)
        return jax.tree.map(lambda p, a: jnp.concatenate([jnp.asarray(p), a], 0),
                            state.theta, archive)


def with_iterations(cfg: OptimizeConfig, iterations: int) -> OptimizeConfig:
    """A copy of ``cfg`` with another iteration count."""
    return cfg.model_copy(update={"optimizer": cfg.optimizer.model_copy(
        update={"iterations": iterations})})

