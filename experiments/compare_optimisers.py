"""Compare gradient estimators and baselines at the same rollout budget, over seeds.

Methods: first_order, zeroth_order, hybrid (optax + the population optimiser),
cmaes (evosax), random search, grid search over (period, step length, step
height), and the tutorial's default parameters. Every method uses the same
objective, robot, randomisation and rollout accounting; every best-so-far gait
of each method is re-scored on the same held-out randomised models.

Writes ``DIR/results.json`` (per method and seed: curves of best training and
held-out score vs rollouts, final held-out score, speed, CoT; medians, spreads
and rollouts to reach CMA-ES's final score) and ``DIR/compare_optimisers.png``.

Usage:
    python experiments/compare_optimisers.py --out results/compare [--seeds 3] [--first-seed 0] \
        [--budget 960]
    python experiments/compare_optimisers.py --quick --out /tmp/cmp
    # gradient estimators planned for half the baselines' rollouts (their schedules anneal
    # within it): do they still reach CMA-ES's final score?
    python experiments/compare_optimisers.py --methods first_order,cmaes --gradient-budget 0.5
    # every method ends by re-scoring its final gaits on 2 fresh models (rollouts counted)
    python experiments/compare_optimisers.py --methods first_order,cmaes --final-selection 2
    python experiments/compare_optimisers.py --resummarize --out results/compare
    # blocks of seeds summarised together (paired statistics over all their seeds)
    python experiments/compare_optimisers.py --pool results/a results/b --out results/ab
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

# "optimize": the config's own estimator and settings (the default config: exactly what
# quad-jax optimize runs); the others override estimator.name.
GRADIENT_METHODS = ("optimize", "first_order", "zeroth_order", "hybrid")
ALL_METHODS = GRADIENT_METHODS + ("cmaes", "random", "grid", "default")


def run_method(method: str, cfg, budget: int, seed: int, baseline_batch: int = 16,
               grid_models: int | None = None) -> dict:
    """Run one method with ``budget`` rollouts; returns its curve, best gait, every new
    best (``improvements``, whose last entry is the best gait) and, for the population
    methods, the gaits it ended with (``final_population``: the gradient methods'
    candidates after their last step, CMA-ES's mean and last generation)."""
    import jax

    from quad_jax.opt import baselines
    from quad_jax.opt.optimizer import GaitOptimizer, with_iterations

    t0 = time.perf_counter()
    cfg = cfg.model_copy(update={"seed": seed})
    elapsed = []
    if method in GRADIENT_METHODS:
        if method != "optimize":
            cfg = cfg.model_copy(update={"estimator": cfg.estimator.model_copy(
                update={"name": method})})
        per_iter = GaitOptimizer(cfg).rollouts_per_iteration
        cfg = with_iterations(cfg, max(1, int(budget // per_iter)))
        opt = GaitOptimizer(cfg)
        state, curve, improvements = opt.init_state(), [], []
        t_start = time.perf_counter()
        while state.iteration < cfg.optimizer.iterations:
            previous = state.best_value
            state, stats = opt.step(state)
            curve.append((stats["rollouts"], stats["best_value"]))
            elapsed.append(time.perf_counter() - t_start)
            if state.best_value < previous:
                improvements.append((state.rollouts, opt.params_of(state.best_theta)))
        best = opt.params_of(state.best_theta)
        best_value = state.best_value
        final_population = tuple(opt.params_of(jax.tree.map(lambda x: x[i], state.theta))
                                 for i in range(cfg.population.size))
    else:
        opt = GaitOptimizer(cfg)
        if method == "cmaes":
            r = baselines.cmaes(opt, budget, population=baseline_batch, seed=seed)
        elif method == "random":
            r = baselines.random_search(opt, budget, batch=baseline_batch, seed=seed)
        elif method == "grid":
            r = baselines.grid_search(opt, budget, num_models=grid_models)
        else:
            r = baselines.default_gait(opt)
        curve, best, best_value, improvements = r.curve, r.best_params, r.best_value, r.improvements
        final_population, elapsed = r.final_population, list(r.elapsed)
    improvements = list(improvements) or [(curve[-1][0], best)]  # last entry: the final gait
    return {"opt": opt, "curve": curve, "best": best, "train_value": best_value,
            "improvements": improvements, "final_population": final_population,
            "wall_s": time.perf_counter() - t0, **compile_excluded(curve, elapsed)}


def compile_excluded(curve: list, elapsed: list) -> dict:
    """Wall seconds at each curve point without the first round's compilation.

    The first round's time minus the median of the later rounds' times is taken as
    compile time (``compile_s``); ``wall_curve`` is ``[(rollouts, seconds)]`` with it
    removed, and ``run_s`` the whole run's time without it.
    """
    if not elapsed:
        return {"compile_s": float("nan"), "run_s": float("nan"), "wall_curve": []}
    rounds = np.diff(np.concatenate([[0.0], elapsed]))
    compile_s = float(max(rounds[0] - np.median(rounds[1:]), 0.0)) if len(rounds) > 1 else 0.0
    seconds = np.asarray(elapsed) - compile_s
    return {"compile_s": compile_s, "run_s": float(seconds[-1]),
            "wall_curve": [(float(n), float(t)) for (n, _), t in zip(curve, seconds)]}


def method_budget(method: str, budget: int, gradient_fraction: float = 1.0) -> int:
    """Rollouts a method may use: ``budget``, or ``gradient_fraction`` of it for the
    gradient estimators (at least 1).

    Raises:
      ValueError: if ``gradient_fraction`` is not in (0, 1].
    """
    if not 0.0 < gradient_fraction <= 1.0:
        raise ValueError(f"--gradient-budget = {gradient_fraction}; allowed: a fraction in (0, 1]")
    if method in GRADIENT_METHODS:
        return max(1, int(round(budget * gradient_fraction)))
    return budget


def score_gaits(opt, gaits: list, num_models: int, seed: int, chunk: int = 8) -> tuple:
    """Objective of each gait on the same ``num_models`` randomised models (keyed by ``seed``).

    Returns:
      ``(values, terms, metrics)``: arrays with one entry per gait (terms and metrics dicts).
    """
    import jax
    import jax.numpy as jnp

    from quad_jax.core import xla_options

    loss = opt.make_loss(num_models)
    score = xla_options.jit(jax.vmap(loss, in_axes=(0, None)))
    key, parts = jax.random.PRNGKey(seed), []
    for start in range(0, len(gaits), chunk):
        sub = list(gaits[start:start + chunk])
        sub += [sub[-1]] * (chunk - len(sub))  # one shape: one compile
        values, (terms, metrics) = score(jax.tree.map(lambda *x: jnp.stack(x), *sub), key)
        parts.append(jax.tree.map(np.asarray, (values, terms, metrics)))
    values, terms, metrics = jax.tree.map(lambda *x: np.concatenate(x)[:len(gaits)], *parts)
    return values, terms, metrics


def final_candidates(run: dict, count: int) -> list:
    """Gaits a final selection chooses from: the method's best-so-far gait and its final
    population, or (methods without one) its last ``count`` best-so-far gaits."""
    population = list(run["final_population"])
    if population:
        return [run["best"]] + population
    return [g for _, g in run["improvements"][-count:]]


def rollouts_per_round(method: str, cfg, baseline_batch: int, grid_models: int) -> int:
    """Rollouts of one iteration / generation / batch of a method (its smallest budget)."""
    from quad_jax.opt import estimators

    models = cfg.randomization.num_models
    if method in GRADIENT_METHODS:
        name = cfg.estimator.name if method == "optimize" else method
        return int(np.ceil(cfg.population.size * models
                           * estimators.rollouts_per_estimate(name, cfg.estimator.num_pairs)))
    if method in ("cmaes", "random"):
        return baseline_batch * models
    if method == "grid":
        return 8 * grid_models  # two points per axis
    return models


def selection_reserve(method: str, cfg, baseline_batch: int, models: int) -> int:
    """Rollouts to hold back for :func:`select_final` (``models`` per candidate)."""
    if models <= 0 or method == "default":
        return 0
    if method in GRADIENT_METHODS:
        return (cfg.population.size + 1) * models
    if method == "cmaes":
        return (baseline_batch + 2) * models  # best, mean and the last generation
    return (baseline_batch + 1) * models


def select_final(run: dict, candidates: list, models: int, seed: int) -> dict:
    """Re-score ``candidates`` on ``models`` fresh randomised models and make the best the
    run's final gait (appended to ``improvements`` and ``curve`` after the rollouts spent).

    A best-so-far gait is the minimum over noisy draws; choosing among the method's
    final gaits on a common fresh draw is cheaper than a wrong final pick.

    Returns:
      the selection's record: models, rollouts, scores and the chosen candidate's index.
    """
    values, _, _ = score_gaits(run["opt"], candidates, models, seed, chunk=len(candidates))
    values = np.where(np.isfinite(values), values, np.inf)
    chosen = int(np.argmin(values))
    used = run["curve"][-1][0] + len(candidates) * models
    run["improvements"].append((used, candidates[chosen]))
    run["curve"].append((used, run["curve"][-1][1]))
    run["best"] = candidates[chosen]
    return {"models": models, "rollouts": len(candidates) * models, "chosen": chosen,
            "scores": [float(v) for v in values]}


def held_out_scores(opt, improvements: list, num_models: int, seed: int,
                    chunk: int = 8) -> tuple[list, dict]:
    """Held-out scores of every best-so-far gait, and the last one's metrics.

    Training values are minima over noisy draws (a method that scores more or noisier
    candidates gets luckier minima); re-scoring each best-so-far gait on the same
    held-out models (the same for every method) makes the curves comparable.

    Args:
      opt: the method's GaitOptimizer (its loss, randomisation and pushes).
      improvements: ``[(rollouts, GaitParams)]``, the best gait each time it changed;
        the last entry is the method's final gait.
      num_models: held-out randomised models.
      seed: PRNG seed of the held-out models.

    Returns:
      ``([(rollouts, score)], final)`` where ``final`` holds the last gait's score,
      ``mean_forward_velocity``, ``cost_of_transport``, ``fell`` and every cost term.
    """
    values, terms, metrics = score_gaits(opt, [g for _, g in improvements], num_models, seed,
                                         chunk)
    curve = [(n, float(v)) for (n, _), v in zip(improvements, values)]
    final = {"score": curve[-1][1]}
    for k in ("mean_forward_velocity", "cost_of_transport", "fell"):
        final[k] = float(metrics[k][-1])
    final["terms"] = {k: float(v[-1]) for k, v in terms.items()}
    return curve, final


def summarize(results: dict, budget: int | None = None) -> dict:
    """Median and spread over seeds of the held-out score, and rollouts to reach CMA-ES.

    With ``budget``, also the median held-out score of the best-so-far gait after half
    of it (``held_out_at_half_budget_median``; NaN where a method had no gait yet).
    """
    table = {}
    for method, runs in results.items():
        scores = np.array([r["held_out"]["score"] for r in runs])
        half = [_step_values(r["held_out_curve"], [budget / 2])[0] for r in runs
                if budget and r.get("held_out_curve")]
        table[method] = {
            "held_out_median": float(np.median(scores)),
            "held_out_min": float(np.min(scores)), "held_out_max": float(np.max(scores)),
            "speed_median": float(np.median([r["held_out"]["mean_forward_velocity"] for r in runs])),
            "cot_median": float(np.median([r["held_out"]["cost_of_transport"] for r in runs])),
            "wall_s_median": float(np.median([r["wall_s"] for r in runs])),
            "run_s_median": float(np.median([r.get("run_s", np.nan) for r in runs])),
            "compile_s_median": float(np.median([r.get("compile_s", np.nan) for r in runs])),
            "rollouts_median": float(np.median([r["curve"][-1][0] for r in runs])),
        }
        if half:
            table[method]["held_out_at_half_budget_median"] = (
                float(np.nanmedian(half)) if np.isfinite(half).any() else float("nan"))
    if "cmaes" in results:
        cma_used = np.median([r["curve"][-1][0] for r in results["cmaes"]])
        # CMA-ES's whole run without compilation (older results.json: its wall time)
        cma_run = np.median([r.get("run_s", r["wall_s"]) for r in results["cmaes"]])
        targets = {"": np.median([r["curve"][-1][1] for r in results["cmaes"]]),
                   "_held_out": np.median([r["held_out"]["score"] for r in results["cmaes"]])}
        for method in GRADIENT_METHODS:
            if method not in results:
                continue
            for suffix, target in targets.items():
                curve_key = "held_out_curve" if suffix else "curve"
                needed = [_first_reaching(r.get(curve_key) or [], target)
                          for r in results[method]]
                med = float(np.median(needed))
                table[method][f"rollouts_to_cmaes_final{suffix}"] = med
                table[method][f"rollouts_ratio_vs_cmaes{suffix}"] = med / cma_used
                seconds = [_wall_at(r.get("wall_curve") or [], n) for r, n in
                           zip(results[method], needed)]
                table[method][f"wall_to_cmaes_final{suffix}"] = float(np.median(seconds))
                table[method][f"wall_ratio_vs_cmaes{suffix}"] = float(np.median(seconds)) / cma_run
    if len(results) > 1:
        table["paired"] = paired_differences(results)
    return table


BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


def paired_differences(results: dict) -> dict:
    """For every pair of methods ``a``, ``b``, the per-seed held-out score difference
    ``a - b`` on the seeds both ran (the same seed means the same held-out models), the
    seeds each wins (lower score), and the median difference with a bootstrap 95 % interval
    (resampling seeds, :data:`BOOTSTRAP_RESAMPLES` times, seeded)."""
    scores = {m: {r["seed"]: r["held_out"]["score"] for r in runs} for m, runs in results.items()}
    paired = {}
    methods = list(results)
    for i, a in enumerate(methods):
        for b in methods[i + 1:]:
            seeds = sorted(set(scores[a]) & set(scores[b]))
            if not seeds:
                continue
            d = np.array([scores[a][s] - scores[b][s] for s in seeds])
            low, high = bootstrap_median_interval(d)
            paired[f"{a}_minus_{b}"] = {
                "seeds": seeds, "differences": [float(v) for v in d],
                f"{a}_wins": int(np.sum(d < 0)), f"{b}_wins": int(np.sum(d > 0)),
                "ties": int(np.sum(d == 0)), "median_difference": float(np.median(d)),
                "ci95_low": low, "ci95_high": high}
    return paired


def bootstrap_median_interval(values: np.ndarray) -> tuple[float, float]:
    """The 2.5 and 97.5 percentiles of the median of ``values`` resampled with replacement."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    draws = rng.choice(values, size=(BOOTSTRAP_RESAMPLES, len(values)), replace=True)
    low, high = np.percentile(np.median(draws, axis=1), [2.5, 97.5])
    return float(low), float(high)


def _wall_at(wall_curve: list, rollouts: float) -> float:
    """Seconds (compile excluded) at which a run had used ``rollouts`` (inf if never)."""
    if not np.isfinite(rollouts) or not wall_curve:
        return float("inf")
    for n, t in wall_curve:
        if n >= rollouts - 1e-9:
            return t
    return wall_curve[-1][1]  # a final selection's rollouts come after the last round


def _first_reaching(curve: list, target: float) -> float:
    """Rollouts at which a ``[(rollouts, score)]`` curve first reaches ``target`` (inf: never)."""
    hit = [n for n, v in curve if v <= target]
    return hit[0] if hit else float("inf")


def _step_values(curve: list, grid) -> np.ndarray:
    """A ``[(rollouts, score)]`` step curve read at ``grid`` (NaN before its first point)."""
    n, v = np.array(curve, dtype=float).T
    idx = np.searchsorted(n, grid, side="right") - 1
    return np.where(idx >= 0, v[np.maximum(idx, 0)], np.nan)


def plot(results: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(20, 5))
    first = fig.add_subplot(1, 3, 1)
    axes = [first, fig.add_subplot(1, 3, 2, sharey=first)]
    panels = (("curve", "best training objective", "training (min over noisy draws)"),
              ("held_out_curve", "held-out objective of the best-so-far gait", "held-out"))
    for ax, (key, ylabel, title) in zip(axes, panels):
        for method, runs in results.items():
            # a best-so-far gait holds until the run's last rollout
            curves = [r[key] + [(r["curve"][-1][0], r[key][-1][1])] for r in runs if r.get(key)]
            if not curves:
                continue
            grid = np.unique(np.concatenate([[n for n, _ in c] for c in curves]))
            vals = np.array([_step_values(c, grid) for c in curves])
            med = np.nanmedian(vals, axis=0)
            line, = ax.plot(grid, med, label=method, drawstyle="steps-post",
                            marker="o" if len(grid) == 1 else None)
            if len(curves) > 1:
                ax.fill_between(grid, np.nanmin(vals, 0), np.nanmax(vals, 0), alpha=0.15,
                                color=line.get_color(), step="post")
        ax.set_xlabel("rollouts")
        ax.set_ylabel(ylabel)
        ax.set_yscale("log")
        ax.set_title(f"{title}: median over seeds, band min-max")
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    _plot_paired(fig.add_subplot(1, 3, 3), paired_differences(results))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _plot_paired(ax, paired: dict) -> None:
    """Each pair's per-seed held-out differences (dots), median and bootstrap 95 % interval."""
    for i, (pair, row) in enumerate(paired.items()):
        d = np.asarray(row["differences"])
        jitter = np.linspace(-0.15, 0.15, len(d)) if len(d) > 1 else np.zeros(1)
        ax.plot(i + jitter, d, "o", alpha=0.6)
        ax.errorbar(i + 0.3, row["median_difference"],
                    yerr=[[row["median_difference"] - row["ci95_low"]],
                          [row["ci95_high"] - row["median_difference"]]], fmt="ks", capsize=4)
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set_xticks(range(len(paired)), [p.replace("_minus_", " - ") for p in paired],
                  rotation=20, fontsize=8)
    ax.set_ylabel("held-out score difference per seed (< 0: first method better)")
    ax.set_title("paired by seed: dots, median and 95 % interval (square)")
    ax.grid(True, alpha=0.3)


def print_table(table: dict) -> None:
    print(f"\n{'method':>12} | {'held-out median':>15} | {'min':>7} | {'max':>7} | "
          f"{'at 1/2':>6} | {'v':>5} | {'CoT':>5} | {'rollouts':>8} | {'to CMA-ES':>9} | "
          f"{'held-out':>8} | {'wall':>5}")
    fmt = lambda x, spec: "" if x is None else format(x, spec)  # noqa: E731
    for m, row in ((m, row) for m, row in table.items() if m != "paired"):
        print(f"{m:>12} | {row['held_out_median']:15.4f} | {row['held_out_min']:7.4f} | "
              f"{row['held_out_max']:7.4f} | {fmt(row.get('held_out_at_half_budget_median'), '6.4f')} | "
              f"{row['speed_median']:5.2f} | {row['cot_median']:5.2f} | "
              f"{row['rollouts_median']:8.0f} | {fmt(row.get('rollouts_ratio_vs_cmaes'), '9.2f')} | "
              f"{fmt(row.get('rollouts_ratio_vs_cmaes_held_out'), '8.2f')} | "
              f"{fmt(row.get('wall_ratio_vs_cmaes_held_out'), '5.2f')}")
    for pair, row in table.get("paired", {}).items():
        wins = ", ".join(f"{k[:-5]} {v}" for k, v in row.items() if k.endswith("_wins"))
        print(f"paired {pair} over {len(row['seeds'])} seeds: median {row['median_difference']:+.4f} "
              f"(95 % interval {row['ci95_low']:+.4f} to {row['ci95_high']:+.4f}); wins: {wins}")


def resummarize(out: Path) -> int:
    """Recompute the summary and plot of an existing ``out/results.json``."""
    path = out / "results.json"
    payload = json.loads(path.read_text(encoding="utf-8"))
    payload["summary"] = summarize(payload["results"], payload["budget"])
    path.write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    plot(payload["results"], out / "compare_optimisers.png")
    print_table(payload["summary"])
    print(f"rewrote {path} and {out / 'compare_optimisers.png'}")
    return 0


def pool(out: Path, folders: list[str]) -> int:
    """Merge the runs of several ``results.json`` (blocks of seeds, same methods and budget)
    into ``out/results.json`` and summarise them together."""
    payloads = [json.loads((Path(f) / "results.json").read_text(encoding="utf-8")) for f in folders]
    budgets = {p["budget"] for p in payloads}
    methods = {tuple(sorted(p["results"])) for p in payloads}
    if len(budgets) != 1 or len(methods) != 1:
        raise SystemExit(f"error: --pool needs the same budget and methods in every folder; got "
                         f"budgets {sorted(budgets)} and methods {sorted(methods)}")
    results = {m: [r for p in payloads for r in p["results"][m]] for m in payloads[0]["results"]}
    out.mkdir(parents=True, exist_ok=True)
    payload = {"budget": budgets.pop(), "pooled_from": folders, "results": results,
               "summary": summarize(results, payloads[0]["budget"])}
    (out / "results.json").write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    plot(results, out / "compare_optimisers.png")
    print_table(payload["summary"])
    print(f"wrote {out / 'results.json'} and {out / 'compare_optimisers.png'}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/compare")
    parser.add_argument("--config", default=None, help="optimiser YAML (default: built-in)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0,
                        help="seeds run are first-seed .. first-seed + seeds - 1 (keep the seeds "
                             "used to tune settings apart from those that report them)")
    parser.add_argument("--budget", type=int, default=960, help="rollouts per method and seed")
    parser.add_argument("--methods", default=",".join(ALL_METHODS))
    parser.add_argument("--gradient-budget", type=float, default=1.0, metavar="FRACTION",
                        help="the gradient estimators get this fraction of --budget (their "
                             "schedules anneal within it); baselines get all of it")
    parser.add_argument("--final-selection", type=int, default=0, metavar="MODELS",
                        help="each method ends by re-scoring its final gaits (best-so-far and "
                             "final population) on MODELS fresh models and keeps the best; "
                             "the rollouts come out of its budget (0: the best-so-far gait)")
    parser.add_argument("--held-out-models", type=int, default=8)
    parser.add_argument("--baseline-batch", type=int, default=16,
                        help="candidates per generation of CMA-ES and per batch of random search")
    parser.add_argument("--grid-models", type=int, default=2,
                        help="randomised models per grid point (the grid's own setting)")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run")
    parser.add_argument("--resummarize", action="store_true",
                        help="only recompute the summary and plot of --out/results.json")
    parser.add_argument("--pool", nargs="+", metavar="DIR", default=None,
                        help="only merge these folders' results.json into --out and summarise")
    args = parser.parse_args(argv)
    if args.resummarize:
        return resummarize(Path(args.out))
    if args.pool:
        return pool(Path(args.out), args.pool)

    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.opt.config import load_optimize_config

    enable_compilation_cache()
    overrides = list(args.set)
    if args.quick:
        overrides += ["sim.duration=0.4", "sim.warmup=0.1", "sim.window_steps=25", "population.size=2",
                      "randomization.num_models=1", "estimator.num_pairs=1",
                      "randomization.push=null", "evaluation.push.start=[0.2, 0.3]"]
        args.seeds, args.budget, args.held_out_models, args.baseline_batch = 1, 20, 1, 4
        args.grid_models = 1
    cfg = load_optimize_config(args.config, overrides)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = sorted(set(methods) - set(ALL_METHODS))
    if unknown:
        parser.error(f"unknown method(s) {unknown}; allowed: {', '.join(ALL_METHODS)}")
    if args.final_selection < 0:
        parser.error(f"--final-selection = {args.final_selection}; allowed: 0 (off) or a "
                     "number of models >= 1")
    try:
        budgets = {m: method_budget(m, args.budget, args.gradient_budget) for m in methods}
    except ValueError as err:
        parser.error(str(err))
    reserves = {m: selection_reserve(m, cfg, args.baseline_batch, args.final_selection)
                for m in methods}
    for m in methods:
        needed = rollouts_per_round(m, cfg, args.baseline_batch, args.grid_models)
        if budgets[m] - reserves[m] < needed:
            parser.error(f"--budget = {args.budget} leaves {m} {budgets[m] - reserves[m]} "
                         f"rollouts after --final-selection = {args.final_selection} "
                         f"({reserves[m]}); one round of it needs {needed}: allowed: a larger "
                         "--budget or fewer selection models")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {m: [] for m in methods}
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for method in methods:
            r = run_method(method, cfg, budgets[method] - reserves[method], seed,
                           args.baseline_batch, args.grid_models)
            selection = None
            candidates = final_candidates(r, args.baseline_batch + 1) if reserves[method] else []
            if len(candidates) > 1:
                selection = select_final(r, candidates, args.final_selection, 20_000 + seed)
            held_curve, held = held_out_scores(r["opt"], r["improvements"],
                                               args.held_out_models, 10_000 + seed)
            results[method].append({"seed": seed, "curve": r["curve"],
                                    "held_out_curve": held_curve,
                                    "train_value": r["train_value"], "held_out": held,
                                    "final_selection": selection, "wall_s": r["wall_s"],
                                    "compile_s": r["compile_s"], "run_s": r["run_s"],
                                    "wall_curve": r["wall_curve"]})
            print(f"seed {seed} {method:>12}: held-out {held['score']:.4f} "
                  f"v={held['mean_forward_velocity']:.3f} CoT={held['cost_of_transport']:.3f} "
                  f"rollouts={r['curve'][-1][0]:g} ({r['wall_s']:.0f} s, of which "
                  f"{r['compile_s']:.0f} s compiling)", flush=True)
    table = summarize(results, args.budget)
    print_table(table)
    payload = {"config": cfg.model_dump(), "budget": args.budget,
               "gradient_budget_fraction": args.gradient_budget,
               "final_selection_models": args.final_selection, "seeds": args.seeds,
               "first_seed": args.first_seed,
               "results": results, "summary": table}
    (out / "results.json").write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    plot(results, out / "compare_optimisers.png")
    print(f"wrote {out / 'results.json'} and {out / 'compare_optimisers.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
