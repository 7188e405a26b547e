"""Gradient quality: how well each gradient variant estimates the training gradient, and at what cost.

The target is the gradient of the Gaussian-smoothed training loss
``f(theta) = E_{eps, model, push}[loss(theta + sigma eps)]`` at a gait, in the
optimiser's unconstrained search space (``sigma`` = ``estimator.sigma``). Its
reference is a large antithetic estimate, one randomised model and push per pair.
Each variant's estimate is the mean of first-order gradients taken at ``--samples``
perturbed gaits, each on its own model and push (the same draws for every variant).
Per variant the script reports:

* ``cosine``: between the variant's mean gradient and the reference, and
  ``cosine_ceiling``: between the two halves of the reference (how well two estimates
  with no bias agree at that sample size; read cosines against it);
* ``sign_agreement``: fraction of coordinates whose sign matches the reference, among
  those where the reference is more than two standard errors from zero;
* ``norm_ratio``: |mean gradient| / |reference| (a short window sees less of the effect);
* ``relative_variance``: trace of the per-sample covariance over the squared norm of
  the mean (the spread across models and pushes), and the median per-sample cosine;
* ``cost_forward_units``: wall time of one gradient over that of one forward rollout
  without gradient (medians of repeated batched calls, compile excluded), and ``charged_rollouts``: the
  rollouts the optimiser charges for it.

With ``--terms N``, each weighted cost term's gradient (full backpropagation, ``N``
samples) is compared with that term's part of the reference: where the bias comes from.

Variants: full backpropagation (float32 and float64), truncated backpropagation,
cycle windows (``sim.window_steps`` x ``sim.window_count``: a tape-free forward pass,
then backpropagation through a few windows from its saved states), and backward-only
contact smoothing (exact forward physics, the gradient of softer contacts:
``SimConfig.backward_contact_timeconst`` / ``backward_contact_margin``).

Writes ``DIR/results.json`` and ``DIR/gradient_quality.png``.

Usage:
    python experiments/gradient_quality.py --out results/gradient_quality
    python experiments/gradient_quality.py --quick --out /tmp/gq
    python experiments/gradient_quality.py --gait runs/trot_planar/best_gait.yaml --out DIR
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# name -> SimConfig changes (and "x64": float64 for the whole gradient pass).
VARIANTS = {
    "full": {},
    "full_f64": {"x64": True},
    "truncated_125": {"truncation_window": 125},
    "windows_25x4": {"window_steps": 25, "window_count": 4},
    "windows_50x2": {"window_steps": 50, "window_count": 2},
    "windows_125x1": {"window_steps": 125, "window_count": 1},
    "windows_125x2": {"window_steps": 125, "window_count": 2},
    "soft_backward_0.05": {"backward_contact_timeconst": 0.05},
    "soft_backward_0.1_margin": {"backward_contact_timeconst": 0.1,
                                 "backward_contact_margin": 0.01},
}
QUICK_VARIANTS = ("full", "windows_25x4")
QUICK_OVERRIDES = ["sim.duration=0.4", "sim.warmup=0.0", "sim.window_steps=null",
                   "randomization.push=null", "evaluation.push.start=[0.2, 0.3]"]


def coordinate_names(theta) -> list:
    """Names of the flattened ``theta``'s coordinates (``swing_controls[3]`` etc.)."""
    from jax.flatten_util import ravel_pytree

    names = []
    for key in sorted(theta):  # ravel_pytree flattens a dict in sorted key order
        size = int(np.size(theta[key]))
        names += [key] if size == 1 else [f"{key}[{i}]" for i in range(size)]
    assert len(names) == ravel_pytree(theta)[0].shape[0]
    return names


def cosine(a, b) -> float:
    return float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-30))


def timed(fn, *args, repeats: int = 3):
    """``(result, compile_and_first_s, median_s)`` of a jitted call."""
    import jax

    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return out, first, float(np.median(times))


def draws(theta, key, count: int):
    """``count`` perturbation directions and loss keys (shared by every variant)."""
    import jax
    from jax.flatten_util import ravel_pytree

    flat, _ = ravel_pytree(theta)
    k_eps, k_loss = jax.random.split(key)
    eps = jax.random.normal(k_eps, (count, flat.shape[0]), flat.dtype)
    return eps, jax.random.split(k_loss, count)


def reference_gradient(loss, theta, sigma: float, pairs: int, key, chunk: int = 64):
    """Antithetic estimate with one model and push per pair.

    Returns:
      ``(grad, (half_a, half_b), stderr, term_grads, seconds)``: the estimate, those of
      the two halves of the pairs, its per-coordinate standard error, the estimate of
      each weighted cost term's part (they sum to ``grad``) and the wall time.
    """
    import jax
    from jax.flatten_util import ravel_pytree

    flat, unravel = ravel_pytree(theta)
    eps, keys = draws(theta, key, pairs)

    def value_and_terms(e, k):
        value, (terms, _) = loss(unravel(flat + sigma * e), k)
        return value, terms

    evaluate = jax.jit(jax.vmap(value_and_terms))
    samples, term_samples, t0 = [], {}, time.perf_counter()
    for i in range(0, pairs, chunk):
        e, k = eps[i:i + chunk], keys[i:i + chunk]
        (v_plus, t_plus), (v_minus, t_minus) = evaluate(e, k), evaluate(-e, k)
        e = np.asarray(e)
        samples.append(((np.asarray(v_plus) - np.asarray(v_minus)) / (2 * sigma))[:, None] * e)
        for name in t_plus:
            diff = (np.asarray(t_plus[name]) - np.asarray(t_minus[name])) / (2 * sigma)
            term_samples.setdefault(name, []).append(diff[:, None] * e)
    samples = np.concatenate(samples)
    terms = {k: np.concatenate(v).mean(0) for k, v in term_samples.items()}
    half = pairs // 2
    return (samples.mean(0), (samples[:half].mean(0), samples[half:].mean(0)),
            samples.std(0) / np.sqrt(pairs), terms, time.perf_counter() - t0)


def term_gradients(opt, theta, eps, keys, sigma: float) -> dict:
    """Mean first-order gradient of each weighted cost term (full backpropagation)."""
    import jax
    from jax.flatten_util import ravel_pytree

    flat, unravel = ravel_pytree(theta)

    def terms_at(f, k):
        return opt.loss(unravel(f), k)[1][0]

    jac = jax.jit(jax.vmap(lambda e, k: jax.jacrev(terms_at)(flat + sigma * e, k)))
    grads = jac(eps, keys)
    return {name: np.asarray(g, dtype=float).mean(0) for name, g in grads.items()}


def variant_loss(opt, changes: dict):
    """The training loss of ``opt`` with a variant's rollout settings: ``(loss, sim)``."""
    from quad_jax.opt.evaluate import make_gait_loss
    from quad_jax.sim.rollout import Simulator

    # every variant starts from whole-rollout backpropagation
    sim_changes = {"window_steps": None, "truncation_window": None,
                   **{k: v for k, v in changes.items() if k != "x64"}}
    sim = Simulator(opt.sim.robot, dataclasses.replace(opt.sim.config, **sim_changes))
    gait_loss = make_gait_loss(sim, opt.objective, opt.ranges, 1, opt.push_ranges,
                               windowed=sim.config.window_steps is not None)
    return (lambda theta, key: gait_loss(opt.space.to_params(theta), key)), sim


def measure_variant(opt, changes: dict, theta, eps, keys, sigma: float, reference: dict) -> dict:
    """A variant's gradient quality and cost (see the module docstring)."""
    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    loss, sim = variant_loss(opt, changes)
    flat, unravel = ravel_pytree(theta)
    dtype = jnp.float64 if changes.get("x64") else flat.dtype
    flat, eps = flat.astype(dtype), eps.astype(dtype)

    def grad_at(e, k):
        g = jax.grad(lambda f: loss(unravel(f), k)[0])(flat + sigma * e)
        return g

    grads_fn = jax.jit(jax.vmap(grad_at))
    plain = opt.loss if not changes.get("x64") else variant_loss(opt, {})[0]  # values only
    forward_fn = jax.jit(jax.vmap(lambda e, k: plain(unravel(flat + sigma * e), k)[0]))
    grads, compile_s, grad_s = timed(grads_fn, eps, keys)
    _, _, forward_s = timed(forward_fn, eps, keys)
    grads = np.asarray(grads, dtype=float)
    finite = np.all(np.isfinite(grads), axis=1)
    grads = grads[finite]
    mean = grads.mean(0)
    g_ref, stderr = reference["grad"], reference["stderr"]
    significant = np.abs(g_ref) > 2.0 * stderr
    spread = np.sum(np.var(grads, axis=0)) / (np.dot(mean, mean) + 1e-30)
    return {
        "changes": changes,
        "samples": int(finite.sum()), "non_finite": int((~finite).sum()),
        "cosine": cosine(mean, g_ref),
        "cosine_per_sample_median": float(np.median([cosine(g, g_ref) for g in grads])),
        "sign_agreement": float(np.mean(np.sign(mean[significant]) == np.sign(g_ref[significant])))
        if significant.any() else float("nan"),
        "significant_coordinates": int(significant.sum()),
        "norm_ratio": float(np.linalg.norm(mean) / (np.linalg.norm(g_ref) + 1e-30)),
        "relative_variance": float(spread),
        "cost_forward_units": grad_s / forward_s,
        "charged_rollouts": sim.gradient_rollout_cost,
        "grad_batch_s": grad_s, "forward_batch_s": forward_s, "compile_s": compile_s,
        "grad": mean.tolist(),
    }


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quad_jax.core.files import atomic_path

    names = list(result["variants"])
    rows = [result["variants"][n] for n in names]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    y = np.arange(len(names))
    axes[0].barh(y, [r["cosine"] for r in rows], color="tab:blue")
    axes[0].axvline(result["reference"]["cosine_ceiling"], color="k", ls="--",
                    label="reference halves (noise ceiling)")
    axes[0].set_yticks(y, names)
    axes[0].set_xlabel("cosine with the reference gradient")
    axes[0].legend(loc="lower right", fontsize=8)
    for r, name in zip(rows, names):
        axes[1].scatter(r["cost_forward_units"], r["cosine"], s=30)
        axes[1].annotate(name, (r["cost_forward_units"], r["cosine"]), fontsize=8,
                         xytext=(3, 3), textcoords="offset points")
    axes[1].set_xlabel("cost of one gradient (forward rollouts)")
    axes[1].set_ylabel("cosine with the reference")
    axes[1].grid(alpha=0.3)
    fig.suptitle(f"gradient quality at the {result['gait']} gait "
                 f"({result['samples']} samples, reference {result['reference']['pairs']} pairs)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--config", default=None, help="optimiser YAML (default: built-in)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--gait", default=None, help="gait YAML to probe (default: start gait)")
    parser.add_argument("--samples", type=int, default=32, help="gradients per variant")
    parser.add_argument("--pairs", type=int, default=512, help="antithetic pairs, reference")
    parser.add_argument("--variants", default=None, help=f"comma list of {', '.join(VARIANTS)}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--terms", type=int, default=0, metavar="N",
                        help="also split full backpropagation's gradient into the cost terms "
                             "on N samples (one backward pass per term) and compare each with "
                             "its part of the reference")
    parser.add_argument("--quick", action="store_true", help="small smoke run")
    args = parser.parse_args(argv)

    import jax

    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.core.files import write_json
    from quad_jax.gait.config import gait_params, load_gait_file
    from quad_jax.opt.optimizer import GaitOptimizer
    from quad_jax.opt.config import load_optimize_config

    enable_compilation_cache()
    overrides = list(args.set) + (QUICK_OVERRIDES if args.quick else [])
    names = args.variants.split(",") if args.variants else (
        list(QUICK_VARIANTS) if args.quick else list(VARIANTS))
    unknown = sorted(set(names) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variant(s) {unknown}; allowed: {', '.join(VARIANTS)}")
    if args.quick:
        args.samples, args.pairs = min(args.samples, 4), min(args.pairs, 32)
    cfg = load_optimize_config(args.config, overrides)
    cfg = cfg.model_copy(update={"randomization": cfg.randomization.model_copy(
        update={"num_models": 1})})
    opt = GaitOptimizer(cfg)
    params = opt.start_gait if args.gait is None else gait_params(
        load_gait_file(args.gait).gait, dtype=opt.start_gait.step_time.dtype)
    theta = opt.space.from_params(params)
    sigma = cfg.estimator.sigma
    key = jax.random.PRNGKey(args.seed)
    g_ref, (half_a, half_b), stderr, ref_terms, ref_s = reference_gradient(
        opt.loss, theta, sigma, args.pairs, jax.random.fold_in(key, 1))
    reference = {"grad": g_ref, "stderr": stderr}
    result = {"config": cfg.model_dump(), "gait": "start" if args.gait is None else args.gait,
              "sigma": sigma, "samples": args.samples,
              "coordinates": coordinate_names(theta),
              "reference": {"pairs": args.pairs, "cosine_ceiling": cosine(half_a, half_b),
                            "grad": g_ref.tolist(), "stderr": stderr.tolist(), "wall_s": ref_s},
              "variants": {}}
    print(f"reference: {args.pairs} pairs in {ref_s:.0f} s, halves agree at cosine "
          f"{result['reference']['cosine_ceiling']:.3f}", flush=True)
    eps, keys = draws(theta, jax.random.fold_in(key, 2), args.samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.terms:
        fo_terms = term_gradients(opt, theta, eps[:args.terms], keys[:args.terms], sigma)
        result["terms"] = {name: {
            "reference_norm": float(np.linalg.norm(ref_terms[name])),
            "first_order_norm": float(np.linalg.norm(fo_terms[name])),
            "cosine": cosine(fo_terms[name], ref_terms[name]),
            "cosine_first_order_vs_reference_total": cosine(fo_terms[name], g_ref)}
            for name in ref_terms}
        print(f"per term, full backpropagation on {args.terms} samples vs the reference:")
        for name, row in result["terms"].items():
            print(f"{name:>18}: |ref| {row['reference_norm']:8.3f}  |fo| "
                  f"{row['first_order_norm']:8.3f}  cosine {row['cosine']:+.3f}", flush=True)
        write_json(out / "results.json", result)
    for name in names:
        changes = VARIANTS[name]
        if changes.get("x64"):
            with jax.enable_x64(True):
                row = measure_variant(opt, changes, theta, eps, keys, sigma, reference)
        else:
            row = measure_variant(opt, changes, theta, eps, keys, sigma, reference)
        result["variants"][name] = row
        print(f"{name:>15}: cosine {row['cosine']:+.3f}  sign {row['sign_agreement']:.2f}  "
              f"norm {row['norm_ratio']:.2f}  rel.var {row['relative_variance']:.1f}  "
              f"cost {row['cost_forward_units']:.2f} fwd  charged {row['charged_rollouts']:.2f}"
              f"  (compile {row['compile_s']:.0f} s)", flush=True)
        write_json(out / "results.json", result)
    plot(result, out / "gradient_quality.png")
    print(f"wrote {out / 'results.json'} and {out / 'gradient_quality.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
