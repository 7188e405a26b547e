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
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from quad_jax import gait_config
from quad_jax import xla_options
from quad_jax.budget import check_optimizer_memory
from quad_jax.compiled import cached
from quad_jax.console import say
from quad_jax.evaluate import make_gait_loss, make_verification, summarize_verification
from quad_jax.files import atomic_write_text, prepare_output_dir, strict_json, write_json
from quad_jax.optimize import (CHECKPOINT_NAME, GaitOptimizer, build_simulator,
                               push_ranges_from_config)
from quad_jax.optimize_config import SELECTION_METRICS, OptimizeConfig, dump_config
from quad_jax.errors import ConfigError, RunFailed
from quad_jax.planner import GaitParams, leg_params, swing_is_per_leg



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


def select_best(opt: GaitOptimizer, state, num_models: int, seed: int,
                seconds: float | None = None):
    """Re-score the final population and the archive (see :func:`selection_scores`).

    Returns:
      ``(best GaitParams, scores of every candidate, index of the best, objective of
      every candidate)``.
    """
    candidates = opt.candidates(state)
    scores, objectives = selection_scores(opt, jax.vmap(opt.space.to_params)(candidates),
                                          num_models, seed, seconds, with_objective=True)
    i = int(np.argmin(scores))
    return opt.params_of(jax.tree.map(lambda x: x[i], candidates)), scores, i, objectives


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
    from quad_jax import native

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
    from quad_jax import swing
    from quad_jax.gaits import LEG_NAMES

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
    from quad_jax import plots, simulate
    from quad_jax.demo import sample_trajectories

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
    log, _ = xla_options.jit(sim_eval.rollout)(best)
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
    from quad_jax.simulate import check_standing

    try:
        opt = GaitOptimizer(cfg, robot=robot)
    except ValueError as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(f"config does not fit robot {cfg.robot!r}: {err}") from None
    check_standing(opt.sim)
    return opt


def _optimise(opt: GaitOptimizer, ckpt: Path, start, progress: bool):
    """The optimisation loop with a progress bar; returns ``(state, history)``."""
    cfg = opt.cfg
    say(progress, f"[optimize] robot {cfg.robot}, target {cfg.objective.target_speed} m/s, "
                   f"estimator {cfg.estimator.name}, population {cfg.population.size}, "
                   f"{cfg.optimizer.iterations} iterations, {opt.rollouts_per_iteration} "
                   f"rollouts/iteration of {cfg.sim.duration:g} s on {cfg.devices} device(s)"
                   + (" (population sharded)" if opt.mesh is not None else ""))
    if start is not None:
        say(progress, f"[optimize] resuming from {ckpt} at iteration {start[0].iteration}")
    say(progress, "[optimize] compiling the training step and running the first iteration "
                   "(about a minute on a laptop CPU, seconds when the compilation cache has it)...")
    t_compile = time.perf_counter()
    last = {"rollouts": start[0].rollouts if start else 0, "t": t_compile, "bar": None}

    def on_iteration(stats, elapsed):
        now = time.perf_counter()
        if last["bar"] is None:  # the bar (and its ETA) starts after the compilation
            say(progress, f"[optimize]   first iteration done in {now - t_compile:.0f} s")
            last["bar"] = tqdm(total=cfg.optimizer.iterations, initial=stats["iteration"],
                               disable=not progress, unit="it", dynamic_ncols=True)
        bar = last["bar"]
        rate = (stats["rollouts"] - last["rollouts"]) / max(now - last["t"], 1e-9)
        last.update(rollouts=stats["rollouts"], t=now)
        bar.update(stats["iteration"] - bar.n)
        bar.set_postfix(best=f"{stats['best_value']:.3f}", v=f"{stats['speed']:.2f}",
                        cot=f"{stats['cot']:.2f}", falls=f"{stats['falls']:.2f}",
                        rollouts_s=f"{rate:.1f}")

    state, history = opt.run(checkpoint_path=ckpt, progress=on_iteration, start=start)
    if last["bar"] is not None:
        last["bar"].close()
    return state, history


def _write_outputs(cfg, opt, history, best, out_dir: Path, sim_eval, progress: bool) -> dict:
    """Plots and the video of the best gait (per ``cfg.output``)."""
    if not cfg.output.plots:
        return {}
    say(progress, "[optimize] writing plots...")
    files, log_dict = write_run_plots(opt, history, best, out_dir, sim_eval)
    if cfg.output.video:
        from quad_jax import render, simulate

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


def run_optimization(cfg: OptimizeConfig, out_dir, resume: bool = False, progress: bool = True,
                     robot=None, force: bool = False) -> dict:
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

    Raises:
      ConfigError: bad config, robot, folder or checkpoint (nothing written).
      RunFailed: the chosen gait's verification is not finite (summary.json says so).
    """
    if str(out_dir).strip() == "":
        raise ConfigError("--out must name a folder, got an empty path")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {str(out_dir)!r} is a file, not a folder")
    t_start = time.perf_counter()
    cfg = with_device_count(cfg)
    check_run_folder(out_dir, resume, force)
    opt = build_optimizer(cfg, robot)
    check_optimizer_memory(opt)
    ckpt = out_dir / CHECKPOINT_NAME
    start = opt.load_checkpoint(ckpt) if resume else None
    prepare_output_dir(out_dir)
    if force and not resume:
        _clear_previous_run(out_dir)
    dump_config(cfg, out_dir / "config.yaml")
    state, history = _optimise(opt, ckpt, start, progress)
    files = write_history(history, out_dir)
    best, index, objectives, verification, sim_eval, native = _select_and_verify(
        cfg, opt, state, progress)
    finite = _is_finite_result(verification["best"])
    if finite:
        files["best_gait"] = str(gait_config.write_gait_file(
            out_dir / "best_gait.yaml", best, swing="bezier",
            leg=gait_config.LegConfig(l1=opt.sim.robot.spec.l1, l2=opt.sim.robot.spec.l2),
            robot=opt.sim.robot.spec.name, commanded_speed=cfg.objective.target_speed))
        files.update(_write_outputs(cfg, opt, history, best, out_dir, sim_eval, progress))
    summary = _summary(cfg, state, history, verification, objectives, index, best, native,
                       files, time.perf_counter() - t_start, finite)
    write_json(out_dir / "summary.json", summary)
    if not finite:
        raise RunFailed(f"the chosen gait's verification is not finite (objective "
                        f"{verification['best'].get('objective')}); no gait was written; "
                        f"see {out_dir / 'summary.json'}")
    _report(cfg, verification["best"], native, out_dir, progress)
    return summary


def _select_and_verify(cfg, opt, state, progress: bool):
    """Final selection on held-out models, verification with pushes, native cross-check."""
    ev = cfg.evaluation
    n_candidates = cfg.population.size + ev.selection_archive
    say(progress, f"[optimize] selecting the best of {n_candidates} candidates on "
                   f"{ev.selection_models} held-out models"
                   + (f" ({ev.selection_seconds:g} s rollouts)..." if ev.selection_seconds
                      else "..."))
    best, _, index, objectives = select_best(opt, state, ev.selection_models, ev.seed + 1,
                                             ev.selection_seconds)
    say(progress, f"[optimize] verifying on {ev.num_rollouts} unseen randomised "
                   f"rollouts of {ev.seconds:g} s with pushes...")
    # the start gait in the search space's swing layout: one compile scores both
    verification, sim_eval = verify_gaits(cfg, opt, {"initial": opt.space.base, "best": best})
    native = None
    if ev.native and _is_finite_result(verification["best"]):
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
    "max_torque_fraction": "1 (of the torque limit)", "objective": "1 (weighted cost)",
}
SUMMARY_UNITS = {
    "commanded_speed": "m/s", "rollouts": "count (simulated rollouts charged)",
    "wall_time_s": "s", "objectives.*": "1 (weighted cost, lower is better)",
    **{f"evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    **{f"initial_gait_evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    "mjx_vs_native.*_velocity": "m/s", "mjx_vs_native.velocity_diff": "m/s",
    "mjx_vs_native.base_pos_max": "m", "mjx_vs_native.seconds": "s",
    "best_gait": "see best_gait.yaml",
}


def _summary(cfg, state, history, verification, objectives, index, best, native, files,
             wall_time: float, finite: bool) -> dict:
    first = history[0] if history else {}
    return {
        "status": "ok" if finite else "failed: the chosen gait's verification is not finite",
        "robot": cfg.robot,
        "commanded_speed": cfg.objective.target_speed,
        "estimator": cfg.estimator.name,
        "iterations": state.iteration,
        "rollouts": state.rollouts,
        "objectives": {  # the objective (lower is better) at each stage of the run
            "first_iteration_best": first.get("pop_min"),  # training models, iteration 1
            "best_training": state.best_value,  # lowest training value of any iteration
            "selected_on_held_out": float(objectives[index]),  # final selection models
            "verification": verification["best"]["objective"],  # unseen models, pushes
            "initial_gait_verification": verification["initial"]["objective"],
        },
        "selection_metric": cfg.evaluation.selection_metric,
        "selected_candidate": index,
        "best_gait": gait_config.gait_config_from_params(best, "bezier").model_dump()
        if finite else None,
        "evaluation": verification["best"],
        "initial_gait_evaluation": verification["initial"],
        "mjx_vs_native": native,
        "wall_time_s": wall_time,
        "devices": [str(d) for d in jax.devices()],
        "files": files,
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
