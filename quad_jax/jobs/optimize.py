"""The main job: optimise a gait, select and verify the best, write a results folder.

``run_optimization(cfg, out_dir)`` writes::

    config.yaml        the fully resolved config (re-run it to reproduce)
    checkpoint.npz     data-only state every ``checkpoint_every`` iterations (``--resume``)
    history.csv/.json  per-iteration statistics and cost terms
    best_gait.yaml     the best gait (accepted by ``quad-jax simulate --gait``)
    summary.json       objective before/after, verification on unseen seeds,
                       MJX-vs-native agreement
    *.png, video.mp4   learning curves, swing before/after, gait diagram, rollout plots

This module drives the run: setup, the training loop, stops and ``--resume``, the final
stages and the report. The final selection is in :mod:`quad_jax.jobs.selection`, the
verification in :mod:`quad_jax.jobs.verification`, the history and summary records in
:mod:`quad_jax.jobs.run_summary`, the plots and video in :mod:`quad_jax.jobs.run_plots`
and the results folder's checks in :mod:`quad_jax.jobs.run_folder`.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np
from tqdm.auto import tqdm

from quad_jax.core.console import say
from quad_jax.core.errors import ConfigError, RunFailed
from quad_jax.core.files import prepare_output_dir, write_json
from quad_jax.core.stop import StopGuard
from quad_jax.gait import config as gait_config
from quad_jax.jobs.run_folder import _clear_previous_run, check_run_folder
from quad_jax.jobs.run_plots import _write_outputs
from quad_jax.jobs.run_summary import (_summary, _training_summary, robot_model_record,
                                       write_history)
from quad_jax.jobs.selection import (SELECTION_SHARE, SelectionPlan, plan_selection,
                                     select_best)
from quad_jax.jobs.selection import UNQUALIFIED_OFFSET as UNQUALIFIED_OFFSET  # re-exported
from quad_jax.jobs.selection import rank_for_selection as rank_for_selection  # re-exported
from quad_jax.jobs.selection import selection_scores as selection_scores  # re-exported
from quad_jax.jobs.verification import _is_finite_result, native_agreement, verify_gaits
from quad_jax.opt.budget import check_optimizer_memory
from quad_jax.opt.config import OptimizeConfig, dump_config
from quad_jax.opt.optimizer import CHECKPOINT_NAME, GaitOptimizer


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


def _report(cfg, ev: dict, native, out_dir: Path, progress: bool) -> None:
    say(progress, f"[optimize] best gait on unseen seeds: v = {ev['mean_forward_velocity']:.3f} "
                   f"m/s (target {cfg.objective.target_speed}), falls {ev['falls']}/"
                   f"{ev['num_rollouts']}, CoT {ev['cost_of_transport']:.3f}")
    if native is not None:
        say(progress, f"[optimize] MJX vs native: v {native['mjx_mean_forward_velocity']:.3f} vs "
                       f"{native['native_mean_forward_velocity']:.3f} m/s, falls "
                       f"{native['mjx_fell']} vs {native['native_fell']}")
    say(progress, f"[optimize] results in {out_dir}/ (summary.json, best_gait.yaml, plots)")
