"""The main job: optimise a gait, select and verify the best, write a results folder.

``run_optimization(cfg, out_dir)`` writes::

    config.yaml        the fully resolved config (re-run it to reproduce)
    checkpoint.npz     data-only state every ``checkpoint_every`` iterations (``--resume``)
    history.csv/.json  per-iteration statistics and cost terms
    best_gait.yaml     the best gait (accepted by ``quad-jax simulate --gait``)
    summary.json       objective before/after, verification on unseen seeds,
                       MJX-vs-native agreement
    *.png, video.mp4   learning curves, swing before/after, gait diagram, rollout plots
"""

from __future__ import annotations

import csv
import io
import math
import signal
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from quad_jax.gait import config as gait_config
from quad_jax.core import xla_options
from quad_jax.opt.budget import check_optimizer_memory
from quad_jax.core.compiled import cached
from quad_jax.core.console import say
from quad_jax.opt.evaluate import make_gait_loss, make_verification, summarize_verification
from quad_jax.core.files import atomic_write_text, prepare_output_dir, strict_json, write_json
from quad_jax.opt.optimizer import (CHECKPOINT_NAME, GaitOptimizer, build_simulator,
                               push_ranges_from_config)
from quad_jax.opt.config import SELECTION_METRICS, OptimizeConfig, dump_config
from quad_jax.core.errors import ConfigError, RunFailed
from quad_jax.gait.planner import GaitParams, leg_params, swing_is_per_leg
from quad_jax.core.stop import StopGuard



def write_history(history: list, out_dir: Path) -> dict:
    """``history.csv`` and ``history.json`` (one row per iteration)."""
    out_dir = Path(out_dir)
    csv_path, json_path = out_dir / "history.csv", out_dir / "history.json"
    if history:
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=list(history[0].keys()))
        writer.writeheader()
        writer.writerows(history)
        atomic_write_text(csv_path, text.getvalue())
    atomic_write_text(json_path, strict_json(history, indent=1))
    return {"history_csv": str(csv_path), "history_json": str(json_path)}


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


def _swing_curves(gaits: dict) -> tuple[dict, dict]:
    """Bezier swing curves ``(101, 2)`` and control polygons of named gaits, in metres;
    a gait with per-leg polygons gives one curve per leg (``"optimised FR"``, ...)."""
    from quad_jax.gait import swing
    from quad_jax.gait.gaits import LEG_NAMES

    s = jnp.linspace(0.0, 1.0, 101)
    curves, polygons = {}, {}
    for label, gait in gaits.items():
        legs = ([(f"{label} {name}", leg_params(gait, i)) for i, name in enumerate(LEG_NAMES)]
                if swing_is_per_leg(gait) else [(label, gait)])
        for name, p in legs:
            xz = jax.vmap(lambda u: jnp.stack(swing.bezier_swing_position(
                u, p.swing_controls, p.step_length, p.step_height, p.z_base, p.duty)))(s)
            curves[name] = np.asarray(xz)
            polygons[name] = np.asarray(swing.bezier_swing_control_points(
                p.swing_controls, p.step_length, p.step_height, p.z_base, p.duty))
    return curves, polygons


def write_run_plots(opt: GaitOptimizer, history: list, best, out_dir: Path, sim_eval) -> dict:
    """Learning curves, swing before/after, foot trajectories, gait diagram, rollout plots."""
    from quad_jax.sim import native
    from quad_jax.jobs import plots, simulate
    from quad_jax.jobs.demo import sample_trajectories

    files = {"learning_curves": str(plots.plot_learning_curves(history, out_dir / "learning_curves.png",
                                                               opt.cfg.objective.target_speed))}
    curves, polygons = _swing_curves({"initial": opt.start_gait, "optimised": best})
    files["swing"] = str(plots.plot_swing_curves(curves, out_dir / "swing_before_after.png",
                                                 polygons, ground_z=float(best.z_base)))
    period = float(best.step_time)
    t = jnp.linspace(0.0, 2 * period, 200, endpoint=False)
    feet, q = sample_trajectories(best, t, opt.sim.geometry, "bezier")
    files["foot_trajectories"] = str(plots.plot_foot_trajectories(
        np.asarray(t), np.asarray(feet)[..., [0, -1]], out_dir / "foot_trajectories.png",
        title="Optimised foot trajectories relative to the hips"))
    # the nominal rollout that native_agreement compiled (cached per simulator)
    log, _ = native.mjx_rollout(sim_eval, best)
    log_dict = jax.tree.map(np.asarray, log)._asdict()
    files.update(simulate.write_rollout_plots(log_dict, sim_eval, out_dir, best,
                                              opt.cfg.objective.target_speed))
    return files, log_dict


RESULT_FILES = ("config.yaml", "summary.json", "best_gait.yaml", "history.csv",
                "history.json", CHECKPOINT_NAME, "checkpoint.pkl")


def check_run_folder(out_dir: Path, resume: bool, force: bool) -> None:
    """Refuse to overwrite a run without ``force``, or to resume one without a checkpoint.

    Raises:
      ConfigError: naming the folder, what it holds and the options that apply.
    """
    shown = repr(str(out_dir))
    if resume:
        if not (out_dir / CHECKPOINT_NAME).is_file():
            legacy = " (checkpoint.pkl files are not read: loading them could run code)" \
                if (out_dir / "checkpoint.pkl").exists() else ""
            raise ConfigError(f"--resume: {shown} holds no {CHECKPOINT_NAME}{legacy}; "
                              "run without --resume to start afresh")
        return
    found = [name for name in RESULT_FILES if (out_dir / name).exists()]
    if found and not force:
        raise ConfigError(f"--out {shown} already holds a run ({', '.join(found)}); use "
                          "--resume to continue it, --force to overwrite it, or another --out")


def _clear_previous_run(out_dir: Path) -> None:
    for name in RESULT_FILES:
        (out_dir / name).unlink(missing_ok=True)


def with_device_count(cfg: OptimizeConfig) -> OptimizeConfig:
    """``cfg`` with ``devices`` set to the JAX device count this process runs on.

    Raises:
      ConfigError: the config asks for another device count than JAX has.
    """
    count = len(jax.devices())
    if cfg.devices not in (None, count):
        raise ConfigError(f"config field 'devices' is {cfg.devices} but JAX runs on {count} "
                          "device(s); use quad-jax optimize --devices, or set XLA_FLAGS="
                          "--xla_force_host_platform_device_count before JAX starts")
    return cfg.model_copy(update={"devices": count})


def build_optimizer(cfg: OptimizeConfig, robot=None) -> GaitOptimizer:
    """The optimiser of ``cfg``; a search space the robot cannot reach is a config error."""
    from quad_jax.jobs.simulate import check_standing

    try:
        opt = GaitOptimizer(cfg, robot=robot)
    except ValueError as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(f"config does not fit robot {cfg.robot!r}: {err}") from None
    iterations = int(opt.sim.mj_model.opt.iterations)
    if iterations != 1 and cfg.estimator.name != "zeroth_order":
        raise ConfigError(
            f"estimator.name = {cfg.estimator.name!r} needs gradients through the physics, "
            f"which MJX gives only for 1 solver iteration, but robot {cfg.robot!r} has "
            f"{iterations}: give its spec prepare_for_mjx: true, or use estimator.name = "
            "'zeroth_order'")
    check_standing(opt.sim)
    return opt


def _check_first_iteration(cfg: OptimizeConfig, stats: dict) -> None:
    """Raise :class:`RunFailed` if no candidate of the first iteration has a finite cost:
    every rollout diverged, so there is no gradient or ranking to go on."""
    if math.isfinite(stats["best_value"]):
        return
    raise RunFailed(
        f"every candidate's rollout on robot {cfg.robot!r} diverged in the first iteration "
        f"(no finite cost; falls {stats['falls']:.0%}): the simulation is unstable for this "
        "robot's gait, gains and solver settings, so the optimisation stopped; check the "
        "robot with quad-jax simulate --robot SPEC (the default trot) and quad-jax robot "
        "check SPEC")


def _optimise(opt: GaitOptimizer, ckpt: Path, start, progress: bool, stop=None):
    """The optimisation loop with a progress bar; returns ``(state, history)``.

    ``stop`` is :meth:`GaitOptimizer.run`'s (called after every iteration)."""
    cfg = opt.cfg
    say(progress, f"[optimize] robot {cfg.robot}, target {cfg.objective.target_speed} m/s, "
                   f"estimator {cfg.estimator.name}, population {cfg.population.size}, "
                   f"{cfg.optimizer.iterations} iterations, {opt.rollouts_per_iteration:g} "
                   f"rollouts/iteration of {cfg.sim.duration:g} s on {cfg.devices} device(s)"
                   + (" (population sharded)" if opt.mesh is not None else ""))
    if start is not None and start[0].iteration > 0:
        say(progress, f"[optimize] resuming from {ckpt} at iteration {start[0].iteration}")
    say(progress, "[optimize] compiling the training step and running the first iteration "
                   "(about a minute on a laptop CPU, seconds when the compilation cache has it)...")
    t_compile = time.perf_counter()
    last = {"rollouts": start[0].rollouts if start else 0, "t": t_compile, "bar": None}

    def on_iteration(stats, elapsed):
        now = time.perf_counter()
        if last["bar"] is None:  # the bar (and its ETA) starts after the compilation
            say(progress, f"[optimize]   first iteration done in {now - t_compile:.0f} s")
            _check_first_iteration(cfg, stats)
            last["bar"] = tqdm(total=cfg.optimizer.iterations, initial=stats["iteration"],
                               disable=not progress, unit="it", dynamic_ncols=True)
        bar = last["bar"]
        rate = (stats["rollouts"] - last["rollouts"]) / max(now - last["t"], 1e-9)
        last.update(rollouts=stats["rollouts"], t=now)
        bar.update(stats["iteration"] - bar.n)
        bar.set_postfix(best=f"{stats['best_value']:.3f}", v=f"{stats['speed']:.2f}",
                        cot=f"{stats['cot']:.2f}", falls=f"{stats['falls']:.2f}",
                        rollouts_s=f"{rate:.1f}")

    try:
        return opt.run(checkpoint_path=ckpt, progress=on_iteration, start=start, stop=stop)
    finally:
        if last["bar"] is not None:
            last["bar"].close()


def _write_outputs(cfg, opt, history, best, out_dir: Path, sim_eval, progress: bool) -> dict:
    """Plots and the video of the best gait (per ``cfg.output``)."""
    if not cfg.output.plots:
        return {}
    say(progress, "[optimize] writing plots...")
    files, log_dict = write_run_plots(opt, history, best, out_dir, sim_eval)
    if cfg.output.video:
        from quad_jax.sim import render
        from quad_jax.jobs import simulate

        try:
            files["video"] = str(render.render_video(
                opt.sim.robot.mj_model, log_dict["qpos"], 1.0 / sim_eval.control_dt,
                out_dir / "video.mp4", track_body=opt.sim.robot.base_body_id,
                overlay=simulate.speed_overlay(log_dict, sim_eval, cfg.objective.target_speed)))
        except render.RenderError as err:
            warnings.warn(f"video skipped: {err}", RuntimeWarning, stacklevel=2)
    return files


def _is_finite_result(evaluation: dict) -> bool:
    keys = ("objective", "mean_forward_velocity", "cost_of_transport")
    return all(isinstance(evaluation.get(k), (int, float)) and math.isfinite(evaluation[k])
               for k in keys)


class _RunInfo(NamedTuple):
    """What the stop writers of one run share."""

    out_dir: Path
    quick: bool
    t_start: float


def run_optimization(cfg: OptimizeConfig, out_dir, resume: bool = False, progress: bool = True,
                     robot=None, force: bool = False, quick: bool = False,
                     stop_on_signals: bool = True) -> dict:
    """Optimise, select, verify and write the results folder; returns the summary dict.

    Nothing is written before the config, the robot, the output folder and (with
    ``resume``) the checkpoint have been checked.

    Args:
      cfg: validated config.
      out_dir: results folder; one that holds a run needs ``resume`` or ``force``.
      resume: continue from ``out_dir/checkpoint.npz`` (which must exist and match cfg).
      progress: print progress and a progress bar.
      robot: a loaded robot instead of ``cfg.robot``.
      force: overwrite a run already in ``out_dir``.
      quick: the config is a smoke run (``--quick``): say so, and mark summary.json.
      stop_on_signals: while the job runs, SIGINT and SIGTERM stop it cleanly
        (:mod:`quad_jax.core.stop`): the checkpoint, history, best training gait and an
        ``"interrupted"`` summary are written and :class:`RunInterrupted` is raised, or,
        when the current computation does not end within ``STOP_GRACE_S`` (or on a
        second signal), the last iteration's outputs are written and the process exits
        with ``128 + signal``. The previous handlers are restored on return.

    Raises:
      ConfigError: bad config, robot, folder or checkpoint (nothing written).
      RunFailed: the chosen gait's verification is not finite (summary.json says so), or
        every rollout of the first iteration diverged.
      RunInterrupted: stopped by a signal (see ``stop_on_signals``).
    """
    if str(out_dir).strip() == "":
        raise ConfigError("--out must name a folder, got an empty path")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {str(out_dir)!r} is a file, not a folder")
    info = _RunInfo(out_dir, quick, time.perf_counter())
    cfg = with_device_count(cfg)
    check_run_folder(out_dir, resume, force)
    opt = build_optimizer(cfg, robot)
    cfg = opt.cfg  # with the robot's defaults filled in
    check_optimizer_memory(opt)
    ckpt = out_dir / CHECKPOINT_NAME
    start = opt.load_checkpoint(ckpt) if resume else (opt.init_state(), [])
    prepare_output_dir(out_dir)
    if force and not resume:
        _clear_previous_run(out_dir)
    dump_config(cfg, out_dir / "config.yaml")
    if quick:
        say(progress, "[optimize] --quick: a smoke run of the pipeline (few iterations, small "
                       "population, short rollouts); its gait is not a result")
    with StopGuard("quad-jax optimize", enabled=stop_on_signals) as guard:
        best_cache = {}

        def after_iteration(state, history) -> bool:
            guard.commit(_stop_writer(info, opt, state, history,
                                      _best_training(opt, state, best_cache), "training"))
            return guard.requested

        after_iteration(*start)
        state, history = _optimise(opt, ckpt, start, progress, after_iteration)
        guard.check()
        return _finish(info, opt, state, history, guard, progress)


def _best_training(opt: GaitOptimizer, state, cache: dict):
    """Host copy of the best training candidate's gait (None before any iteration);
    ``cache`` keeps it while the best value does not change."""
    if state.iteration == 0 or not math.isfinite(state.best_value):
        return None
    if cache.get("value") != state.best_value:
        cache.update(value=state.best_value,
                     params=jax.tree.map(np.asarray, opt.params_of(state.best_theta)))
    return cache["params"]


def _finish(info: _RunInfo, opt: GaitOptimizer, state, history, guard, progress: bool) -> dict:
    """Final selection, verification, best gait, plots and summary of a finished loop."""
    cfg, out_dir = opt.cfg, info.out_dir
    best_training = _best_training(opt, state, {})
    guard.commit(_stop_writer(info, opt, state, history, best_training, "selection"))
    files = write_history(history, out_dir)
    plan = plan_selection(cfg, state.rollouts)

    starts = {"selection": time.perf_counter()}  # the training loop ended just now

    def stage(name: str) -> None:
        starts[name] = time.perf_counter()
        guard.commit(_stop_writer(info, opt, state, history, best_training, name))
        guard.check()

    best, index, objectives, verification, sim_eval, native = _select_and_verify(
        cfg, opt, state, plan, progress, stage)
    starts["plots"] = time.perf_counter()
    finite = _is_finite_result(verification["best"])
    summary = _summary(cfg, state, history, verification, objectives, index, best, native,
                       plan, info.quick, finite)
    summary["robot_model"] = robot_model_record(opt.sim.robot)
    if finite:
        best_np = jax.tree.map(np.asarray, best)
        guard.commit(_stop_writer(info, opt, state, history, best_np, "plots", summary))
        files["best_gait"] = str(_write_best_gait(out_dir, opt, best_np))
        files.update(_write_outputs(cfg, opt, history, best, out_dir, sim_eval, progress))
        guard.check()
    guard.commit(None)
    t_end = time.perf_counter()
    summary.update(wall_time_s=t_end - info.t_start, files=files,
                   phase_seconds=_phase_seconds(info.t_start, starts, t_end))
    write_json(out_dir / "summary.json", summary)
    if not finite:
        raise RunFailed(f"the chosen gait's verification is not finite (objective "
                        f"{verification['best'].get('objective')}); no gait was written; "
                        f"see {out_dir / 'summary.json'}")
    _report(cfg, verification["best"], native, out_dir, progress)
    return summary


def _phase_seconds(t_start: float, starts: dict, t_end: float) -> dict:
    """Wall seconds of each phase: training (loading and compiling included) up to the
    first of ``starts``, then each phase until the next one starts (or ``t_end``)."""
    names = sorted(starts, key=starts.get)
    ends = [starts[n] for n in names[1:]] + [t_end]
    return {"training": starts[names[0]] - t_start,
            **{n: end - starts[n] for n, end in zip(names, ends)}}


def _write_best_gait(out_dir: Path, opt: GaitOptimizer, params) -> Path:
    spec = opt.sim.robot.spec
    return gait_config.write_gait_file(
        out_dir / "best_gait.yaml", params, swing="bezier",
        leg=gait_config.leg_config(spec.l1, spec.l2), robot=spec.name,
        commanded_speed=opt.cfg.objective.target_speed)


def _stop_writer(info: _RunInfo, opt: GaitOptimizer, state, history, best, stage: str,
                 summary: dict | None = None):
    """What a stop at ``stage`` writes (a :data:`quad_jax.core.stop.Writer`).

    The writer saves the checkpoint of ``state`` (``--resume`` continues from it), the
    history, ``best`` as best_gait.yaml (skipped while None) and summary.json with status
    ``"interrupted"``: ``summary`` (the finished run's, at stage ``"plots"``) or, before
    that, what training did (no selection or verification numbers). It uses host copies
    taken now, so the stop watcher can call it while the main thread computes.

    Args:
      stage: ``"training"``, ``"selection"``, ``"verification"``, ``"native"`` or
        ``"plots"``: what the run was doing.
    """
    state, history = jax.device_get(state), list(history)
    total = opt.cfg.optimizer.iterations

    def write(signum: int) -> str:
        files = {"checkpoint": str(opt.save_checkpoint(info.out_dir / CHECKPOINT_NAME,
                                                       state, history))}
        files.update({k: f for k, f in write_history(history, info.out_dir).items()
                      if Path(f).exists()})  # no history.csv before the first iteration
        if best is not None:
            files["best_gait"] = str(_write_best_gait(info.out_dir, opt, best))
        name = signal.Signals(signum).name
        out = dict(summary) if summary is not None else _training_summary(opt.cfg, state,
                                                                          history, best)
        out.update(status="interrupted", interrupted={
            "signal": name, "stage": stage,
            "resume": f"quad-jax optimize --resume --out {info.out_dir} (same config options)"},
            quick=info.quick, wall_time_s=time.perf_counter() - info.t_start, files=files)
        write_json(info.out_dir / "summary.json", out)
        where = (f"after {state.iteration}/{total} iterations" if stage == "training"
                 else f"during the final {stage}")
        wrote = ", ".join(Path(f).name for f in (*files.values(), "summary.json"))
        return (f"interrupted by {name} {where}; wrote {wrote} in {info.out_dir}; "
                "continue with --resume")

    return write


def robot_model_record(robot) -> dict:
    """What loading the robot derived, changed and warned about (for summary.json)."""
    spec = robot.spec
    return {"prepared_for_mjx": list(robot.prepared),
            "converted_actuators": len(robot.converted_actuators),
            "warnings": list(robot.notes), "timestep": spec.timestep,
            "kp": list(spec.kp), "kd": list(spec.kd), "torque_limits": list(spec.torque_limits),
            "l1": list(spec.l1), "l2": list(spec.l2),
            "abduction_offset": None if spec.abduction_offset is None else list(spec.abduction_offset),
            "depth_offsets": list(spec.depth_offsets),
            "kinematic_check_error_m": robot.fk_error}


def _training_summary(cfg: OptimizeConfig, state, history, best) -> dict:
    """The summary of a run stopped before its verification: what training did."""
    first = history[0] if history else {}
    return {
        "status": "interrupted",
        "robot": cfg.robot,
        "commanded_speed": cfg.objective.target_speed,
        "estimator": cfg.estimator.name,
        "iterations": int(state.iteration),
        "iterations_planned": cfg.optimizer.iterations,
        "rollouts": int(state.rollouts),
        "objectives": {"first_iteration_best": first.get("pop_min"),
                       "best_training": float(state.best_value)},
        # the best training candidate: no held-out selection or verification ran
        "best_gait": gait_config.gait_config_from_params(best, "bezier").model_dump()
        if best is not None else None,
        "devices": [str(d) for d in jax.devices()],
        "units": SUMMARY_UNITS,
    }


def _select_and_verify(cfg, opt, state, plan: SelectionPlan, progress: bool, stage):
    """Final selection on held-out models, verification with pushes, native cross-check.

    ``stage(name)`` is called before each phase (it commits that phase's stop outputs
    and stops there if a signal has arrived).
    """
    ev = cfg.evaluation
    stage("selection")
    if plan.reduced is not None:
        say(progress, f"[optimize] final selection reduced to {plan.rollouts} rollouts, "
                       f"within the {state.rollouts * cfg.sim.duration:g} rollout-s of training "
                       f"(SELECTION_SHARE {SELECTION_SHARE:g}): {plan.reduced}")
    if plan.candidates > 1:
        say(progress, f"[optimize] selecting the best of {plan.candidates} candidates on "
                       f"{plan.models} held-out models ({plan.seconds:g} s rollouts)...")
        best, _, index, objectives = select_best(opt, state, plan.models, ev.seed + 1,
                                                 ev.selection_seconds, plan.count)
    else:
        say(progress, "[optimize] the best training candidate is chosen without a selection")
        best, index, objectives = opt.params_of(state.best_theta), 0, None
    stage("verification")
    say(progress, f"[optimize] verifying on {ev.num_rollouts} unseen randomised "
                   f"rollouts of {ev.seconds:g} s with pushes...")
    # the start gait in the search space's swing layout: one compile scores both
    verification, sim_eval = verify_gaits(cfg, opt, {"initial": opt.space.base, "best": best})
    native = None
    if ev.native and _is_finite_result(verification["best"]):
        stage("native")
        say(progress, "[optimize] cross-checking the best gait in native MuJoCo...")
        native = native_agreement(sim_eval, best)
    return best, index, objectives, verification, sim_eval, native


# Units of the summary's quantities (a key path -> unit; "1" is dimensionless).
_EVALUATION_UNITS = {
    "num_rollouts": "count", "falls": "count", "mean_forward_velocity": "m/s",
    "mean_forward_velocity_std": "m/s", "min_forward_velocity": "m/s",
    "max_forward_velocity": "m/s", "speed_error_fraction": "1 (of commanded_speed)",
    "worst_speed_error_fraction": "1 (of commanded_speed)",
    "cost_of_transport": "1 (energy / (m g distance))", "cost_of_transport_median": "1",
    "roll_rms": "rad", "pitch_rms": "rad", "foot_slip": "m/s",
    "mean_abs_yaw_drift": "rad (mean yaw over the measured time)", "max_abs_yaw_drift": "rad",
    "max_torque_fraction": "1 (of the torque limit)", "objective": "1 (weighted cost)",
}
SUMMARY_UNITS = {
    "commanded_speed": "m/s", "rollouts": "count (simulated rollouts charged)",
    "robot_model.timestep": "s", "robot_model.kp": "N m/rad", "robot_model.kd": "N m s/rad",
    "robot_model.torque_limits": "N m", "robot_model.l1": "m", "robot_model.l2": "m",
    "robot_model.abduction_offset": "m", "robot_model.kinematic_check_error_m": "m",
    "wall_time_s": "s", "objectives.*": "1 (weighted cost, lower is better)",
    **{f"evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    **{f"initial_gait_evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    "mjx_vs_native.*_velocity": "m/s", "mjx_vs_native.velocity_diff": "m/s",
    "mjx_vs_native.base_pos_max": "m", "mjx_vs_native.seconds": "s",
    "best_gait": "see best_gait.yaml", "iterations_planned": "count",
    "selection.seconds": "s", "selection.training_rollout_seconds": "s (rollouts x seconds)",
    "phase_seconds.*": "s (wall clock)",
}


def _summary(cfg, state, history, verification, objectives, index, best, native,
             plan: SelectionPlan, quick: bool, finite: bool) -> dict:
    """The finished run's summary (``wall_time_s`` and ``files`` are added when written)."""
    first = history[0] if history else {}
    return {
        "status": "ok" if finite else "failed: the chosen gait's verification is not finite",
        "quick": quick,
        "robot": cfg.robot,
        "commanded_speed": cfg.objective.target_speed,
        "estimator": cfg.estimator.name,
        "iterations": state.iteration,
        "rollouts": state.rollouts,
        "objectives": {  # the objective (lower is better) at each stage of the run
            "first_iteration_best": first.get("pop_min"),  # training models, iteration 1
            "best_training": state.best_value,  # lowest training value of any iteration
            # final selection models (null: one candidate, chosen without a selection)
            "selected_on_held_out": None if objectives is None else float(objectives[index]),
            "verification": verification["best"]["objective"],  # unseen models, pushes
            "initial_gait_verification": verification["initial"]["objective"],
        },
        "selection_metric": cfg.evaluation.selection_metric,
        "selected_candidate": index,
        "selection": {**plan._asdict(), "share_of_training": SELECTION_SHARE,
                      "training_rollout_seconds": state.rollouts * cfg.sim.duration},
        "best_gait": gait_config.gait_config_from_params(best, "bezier").model_dump()
        if finite else None,
        "evaluation": verification["best"],
        "initial_gait_evaluation": verification["initial"],
        "mjx_vs_native": native,
        "devices": [str(d) for d in jax.devices()],
        "units": SUMMARY_UNITS,
    }


def _report(cfg, ev: dict, native, out_dir: Path, progress: bool) -> None:
    say(progress, f"[optimize] best gait on unseen seeds: v = {ev['mean_forward_velocity']:.3f} "
                   f"m/s (target {cfg.objective.target_speed}), falls {ev['falls']}/"
                   f"{ev['num_rollouts']}, CoT {ev['cost_of_transport']:.3f}")
    if native is not None:
        say(progress, f"[optimize] MJX vs native: v {native['mjx_mean_forward_velocity']:.3f} vs "
                       f"{native['native_mean_forward_velocity']:.3f} m/s, falls "
                       f"{native['mjx_fell']} vs {native['native_fell']}")
    say(progress, f"[optimize] results in {out_dir}/ (summary.json, best_gait.yaml, plots)")
