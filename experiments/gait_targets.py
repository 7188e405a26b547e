"""Does the optimiser beat a grid search at the same rollout budget? (speed, falls, CoT)

For one robot and commanded speed this script
  1. runs the gait optimiser (the default config, robot/speed overridden),
  2. runs a grid search over (period, step length, step height) with the SAME
     number of rollouts and the same objective, and gives its best points the
     optimiser's final selection (as many candidates, the same held-out models),
  3. verifies both best gaits on the same unseen randomised models with pushes
     (``evaluation.num_rollouts``, default 32), and
  4. with ``--seeds``, repeats 1 and 3 for other optimiser seeds (other initial
     populations and training draws; the grid, seeded by the config's seed, and the
     unseen models stay the same)
     and judges the targets on the median over seeds, and
  5. optionally optimises for higher speeds to find the top speed at which the
     gait still tracks within 5 % without a fall.

Writes ``DIR/targets.json`` (with where each gait's energy goes: joint x stance/swing x
positive/negative work, on the nominal model) and prints a table.

Usage:
    python experiments/gait_targets.py --robot planar --speed 1.0 --top-speeds 1.5,1.6 \
        --top-set randomization.num_models=4 --top-set objective.weights.fall=20 --out results/targets_planar
    python experiments/gait_targets.py --robot go1 --speed 0.8 --out results/targets_go1
    python experiments/gait_targets.py --seeds 0,1,2 --out results/targets_planar_seeds
    python experiments/gait_targets.py --quick --out /tmp/targets
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def optimise_and_verify(cfg, grid: bool, grid_models: int | None = None,
                        grid_seed: int | None = None, gait_dir: Path | None = None):
    """Optimise with ``cfg`` (and run the grid search), then verify the gaits.

    ``grid_seed`` seeds the grid's training draws (default ``cfg.seed``), so that runs
    over other optimiser seeds can compare against the same grid gait. With ``gait_dir``
    the gaits are written there as gait YAMLs (``optimiser_{speed}mps_seed{seed}.yaml``,
    ``grid_{speed}mps.yaml``) that ``quad-jax simulate --gait`` and
    ``experiments/energy_by_phase.py --gait`` accept.
    """
    import jax

    from quad_jax.opt import baselines
    from quad_jax.core import xla_options
    from quad_jax.gait.config import leg_config, write_gait_file
    from quad_jax.opt.optimizer import GaitOptimizer
    from quad_jax.jobs.optimize import select_best, selection_scores, verify_gaits
    from quad_jax.opt.search_space import SCALAR_FIELDS
    from quad_jax.sim.energy import energy_breakdown

    t0 = time.perf_counter()
    opt = GaitOptimizer(cfg)
    state, history = opt.run()
    best, _, _, _ = select_best(opt, state, cfg.evaluation.selection_models,
                                cfg.evaluation.seed + 1, cfg.evaluation.selection_seconds)
    t_opt = time.perf_counter() - t0
    gaits = {"optimiser": best}
    out = {"optimiser": {"rollouts": state.rollouts, "wall_s": t_opt,
                         "final_training_objective": state.best_value,
                         "best_found_at_iteration": _best_iteration(history),
                         "history": [{k: h[k] for k in HISTORY_KEYS} for h in history]}}
    if grid:
        t0 = time.perf_counter()
        ev = cfg.evaluation
        # the grid's best points get the optimiser's final selection (as many candidates)
        n_final = jax.tree.leaves(opt.candidates(state))[0].shape[0]
        grid_seed = cfg.seed if grid_seed is None else grid_seed
        grid_opt = opt if grid_seed == cfg.seed else GaitOptimizer(
            cfg.model_copy(update={"seed": grid_seed}))
        g = baselines.grid_search(grid_opt, state.rollouts, num_models=grid_models, keep=n_final)
        finalists = jax.tree.map(lambda *x: jax.numpy.stack(x), *g.final_population)
        scores = selection_scores(grid_opt, finalists, ev.selection_models, ev.seed + 1,
                                  ev.selection_seconds)
        gaits["grid"] = g.final_population[int(scores.argmin())]
        out["grid"] = {"seed": grid_seed, "rollouts": g.curve[-1][0],
                       "wall_s": time.perf_counter() - t0,
                       "final_training_objective": g.best_value,
                       "num_models": grid_models or cfg.randomization.num_models,
                       "selected_rank": int(scores.argmin()),
                       "gait": {k: float(getattr(gaits["grid"], k)) for k in
                                ("step_time", "step_length", "step_height")}}
    verification, sim_eval = verify_gaits(cfg, opt, gaits)
    nominal = xla_options.jit(sim_eval.rollout)
    for name, v in verification.items():
        out[name]["verification"] = v
        # where the energy goes, on the nominal model without pushes
        log, metrics = nominal(gaits[name])
        parts = energy_breakdown(log, metrics, sim_eval, gaits[name])
        out[name]["energy_breakdown_nominal"] = {
            "cost_of_transport": float(metrics["cost_of_transport"]),
            **{k: float(x) for k, x in parts.items()}}
    out["optimiser"]["gait"] = {k: float(getattr(best, k)) for k in SCALAR_FIELDS}
    if gait_dir is not None:
        spec = opt.sim.robot.spec
        speed = f"{cfg.objective.target_speed:g}mps"
        files = {"optimiser": f"optimiser_{speed}_seed{cfg.seed}.yaml",
                 "grid": f"grid_{speed}.yaml"}
        for name, params in gaits.items():
            path = write_gait_file(Path(gait_dir) / files[name], params,
                                   swing=opt.sim.config.swing_type,
                                   leg=leg_config(spec.l1, spec.l2))
            out[name]["gait_file"] = str(path)
    return out


HISTORY_KEYS = ("iteration", "best_value", "pop_min", "pop_median", "speed", "cot")


def _best_iteration(history: list) -> int:
    """The iteration whose training value became the final best-so-far."""
    values = [h["best_value"] for h in history]
    return values.index(values[-1]) + 1 if values else 0


def seed_summary(seed: int, run: dict, grid_cot: float) -> dict:
    """One optimiser seed's verified speed, falls and CoT ratio against the grid gait."""
    v = run["verification"]
    return {"seed": seed, "mean_forward_velocity": v["mean_forward_velocity"],
            "speed_error_fraction": v["speed_error_fraction"], "falls": v["falls"],
            "cost_of_transport": v["cost_of_transport"],
            "cot_ratio_vs_grid": v["cost_of_transport"] / grid_cot,
            "final_training_objective": run["final_training_objective"],
            "best_found_at_iteration": run["best_found_at_iteration"], "gait": run["gait"],
            "history": run["history"]}


def experiment_config(args):
    """The run's config and the overrides every run shares (``--set``, ``--robot``).

    ``--robot`` and ``--speed`` override the config only when given, so
    ``--config configs/optimize_trot_go1.yaml`` alone runs go1 at its 0.8 m/s.
    """
    from quad_jax.opt.optimizer import with_robot_speed
    from quad_jax.opt.config import load_optimize_config
    from quad_jax.robot.loader import load_robot

    base = list(args.set) + ([f"robot={args.robot}"] if args.robot else [])
    speed = [f"objective.target_speed={args.speed}"] if args.speed is not None else []
    cfg = load_optimize_config(args.config, base + speed)
    return with_robot_speed(cfg, load_robot(cfg.robot)), base


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default=None,
                        help="robot (default: the config's, planar without --config)")
    parser.add_argument("--speed", type=float, default=None,
                        help="commanded speed, m/s (default: the config's target_speed)")
    parser.add_argument("--top-speeds", default="", help="comma-separated higher speeds to try")
    parser.add_argument("--config", default=None)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--top-set", action="append", default=[], metavar="KEY=VALUE",
                        help="extra overrides for the top-speed runs only")
    parser.add_argument("--grid-models", type=int, default=2,
                        help="randomised models per grid point (the grid's own setting; default 2)")
    parser.add_argument("--seeds", default="",
                        help="comma-separated optimiser seeds (default: the config's seed); "
                             "the targets are judged on the median over them")
    parser.add_argument("--out", default="results/targets")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.quick:
        args.set = list(args.set) + [
            "sim.duration=0.4", "sim.warmup=0.1", "sim.window_steps=25", "population.size=2",
            "randomization.num_models=1", "estimator.name=zeroth_order", "estimator.num_pairs=1",
            "optimizer.iterations=2", "evaluation.num_rollouts=2", "evaluation.seconds=0.6",
            "evaluation.selection_models=1", "evaluation.selection_seconds=0.6",
            "evaluation.native=false", "randomization.push=null",
            "evaluation.push.start=[0.2, 0.3]"]
        args.grid_models = 1

    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.opt.config import load_optimize_config

    enable_compilation_cache()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, base = experiment_config(args)
    robot, commanded = cfg.robot, cfg.objective.target_speed
    result = {"robot": robot, "commanded_speed": commanded, "config": cfg.model_dump()}
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()] or [cfg.seed]
    # the grid always uses the config's seed: every --seeds batch meets the same grid gait
    grid_seed = cfg.seed
    cfg = cfg.model_copy(update={"seed": seeds[0]})
    gait_dir = out_dir / "gaits"
    result["comparison"] = optimise_and_verify(cfg, grid=True, grid_models=args.grid_models,
                                               grid_seed=grid_seed, gait_dir=gait_dir)
    grid_cot = result["comparison"]["grid"]["verification"]["cost_of_transport"]
    runs = [seed_summary(seeds[0], result["comparison"]["optimiser"], grid_cot)]
    for seed in seeds[1:]:
        r = optimise_and_verify(cfg.model_copy(update={"seed": seed}), grid=False,
                                gait_dir=gait_dir)["optimiser"]
        runs.append(seed_summary(seed, r, grid_cot))
        print(f"seed {seed}: v={runs[-1]['mean_forward_velocity']:.3f}, falls {runs[-1]['falls']}, "
              f"CoT {runs[-1]['cost_of_transport']:.3f} ({runs[-1]['cot_ratio_vs_grid']:.3f}x grid)",
              flush=True)
    ratio = float(np.median([r["cot_ratio_vs_grid"] for r in runs]))
    result["seeds"] = runs
    result["cot_ratio_optimiser_vs_grid"] = ratio
    result["targets"] = {
        "tracks_within_5_percent": all(r["speed_error_fraction"] <= 0.05 for r in runs),
        "zero_falls": all(r["falls"] == 0 for r in runs),
        "cot_at_most_0.7x_grid": ratio <= 0.7,
    }
    top = []
    for speed in [float(s) for s in args.top_speeds.split(",") if s.strip()]:
        cfg_s = load_optimize_config(args.config, base + list(args.top_set)
                                     + [f"objective.target_speed={speed}"])
        r = optimise_and_verify(cfg_s, grid=False, gait_dir=gait_dir)["optimiser"]
        v = r["verification"]
        top.append({"commanded_speed": speed, "mean_forward_velocity": v["mean_forward_velocity"],
                    "falls": v["falls"], "tracks_within_5_percent": v["tracks_within_5_percent"],
                    "cost_of_transport": v["cost_of_transport"], "gait": r["gait"]})
    if top:
        ok = [t["mean_forward_velocity"] for t in top if t["falls"] == 0]
        result["top_speed_overrides"] = list(args.top_set)
        result["top_speed_runs"] = top
        result["top_speed_without_falls"] = max(ok) if ok else None
    (out_dir / "targets.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")

    print(f"\n{robot} at {commanded} m/s, {cfg.evaluation.num_rollouts} unseen rollouts:")
    print(f"{'method':>10} | {'rollouts':>8} | {'v (m/s)':>8} | {'speed err':>9} | {'falls':>5} | "
          f"{'CoT':>6}")
    for name in ("optimiser", "grid"):
        r = result["comparison"][name]
        v = r["verification"]
        print(f"{name:>10} | {r['rollouts']:8g} | {v['mean_forward_velocity']:8.3f} | "
              f"{100 * v['speed_error_fraction']:8.1f}% | {v['falls']:5d} | "
              f"{v['cost_of_transport']:6.3f}")
    if len(runs) > 1:
        print(f"{'seed':>10} | {'v (m/s)':>8} | {'falls':>5} | {'CoT':>6} | {'x grid':>6}")
        for r in runs:
            print(f"{r['seed']:>10} | {r['mean_forward_velocity']:8.3f} | {r['falls']:5d} | "
                  f"{r['cost_of_transport']:6.3f} | {r['cot_ratio_vs_grid']:6.3f}")
    print(f"CoT ratio optimiser / grid{' (median over seeds)' if len(runs) > 1 else ''}: "
          f"{result['cot_ratio_optimiser_vs_grid']:.3f}")
    print("energy breakdown, nominal model, share of CoT (joint phase: +work / -work):")
    for name in ("optimiser", "grid"):
        e = result["comparison"][name]["energy_breakdown_nominal"]
        cells = [f"{k[:-9]} {e[k]:.3f}/{e[k[:-9] + '_negative']:.3f}"
                 for k in e if k.endswith("_positive")]
        print(f"{name:>10} | CoT {e['cost_of_transport']:.3f} | " + " | ".join(cells))
    for t in top:
        print(f"top speed try {t['commanded_speed']} m/s: v={t['mean_forward_velocity']:.3f}, "
              f"falls {t['falls']}, CoT {t['cost_of_transport']:.3f}")
    print(f"targets: {result['targets']}")
    print(f"wrote {out_dir / 'targets.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
