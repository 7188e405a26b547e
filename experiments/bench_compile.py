"""How long does a batched rollout take to compile, cold and from the persistent cache?

    PYTHONPATH=. python experiments/bench_compile.py [--robot planar|go1] [--quick]
        [--out results]          # writes results/bench_compile.json and .md

Trace+lower and XLA compile of a batched forward rollout, each in a fresh subprocess
on one temporary persistent compilation cache: the first subprocess runs on the
empty cache (cold), the second on what the first left there (warm). The functions:
``closed_loop`` (``jit(vmap(Simulator.rollout))`` returning all metrics, batch 256) and
``open_loop`` (``jit(vmap(scan(mjx.step)))``), compiled as the library does
(``quad_jax.core.xla_options``: XLA's legacy CPU emitters for forward-only rollouts) and,
in two more subprocesses, the headline function with XLA's default emitters (its
cache entries differ, so the first of those is cold too). Import and model set-up
are timed apart (``import_s``, ``setup_s``). Targets: cold <= 20 s, warm <= 5 s.

``--quick``: the open-loop rollout only, batch 16, horizon 50, XLA's backend
optimisation level 0 (its numbers are not benchmarks).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_harness as bh  # noqa: E402
from bench_problems import (  # noqa: E402
    gait_batch, make_closed_loop_fns, make_sim, make_open_loop_fn, open_loop_inputs)

FULL = dict(compile_batch=256, compile_what=["closed_loop", "open_loop"], horizon=200,
            cl_duration=0.4)
QUICK = dict(compile_batch=16, compile_what=["open_loop"], horizon=50, cl_duration=0.1)
TARGETS = {"cold_compile_s": 20.0, "warm_compile_s": 5.0}


def worker_compile(cfg: dict) -> None:
    """Cold / warm compile measurement with the persistent cache at cfg['cache_dir']."""
    t0 = time.perf_counter()
    import jax  # noqa: F401  (the import is part of import_s)
    from quad_jax.sim.rollout import mjx  # noqa: F401  imported quietly there (no Warp notice)

    bh.enable_cache(cfg["cache_dir"])
    out = {"import_s": time.perf_counter() - t0, "functions": {}}
    b = cfg["batch"]
    emitters = cfg.get("emitters", "library")
    for what in cfg["what"]:
        t1 = time.perf_counter()
        if what == "closed_loop":
            sim = make_sim(cfg["robot"], cfg["cl_duration"])
            fn, args = make_closed_loop_fns(sim, emitters)["metrics"], (gait_batch(sim, b),)
            desc = (f"vmapped closed-loop Simulator.rollout (all metrics), batch {b}, "
                    f"{sim.num_steps} steps")
        else:
            model, args = open_loop_inputs(cfg["robot"], b, cfg["horizon"])
            fn = make_open_loop_fn(model, emitters)
            desc = f"vmapped open-loop scan of mjx.step, batch {b}, {cfg['horizon']} steps"
        setup = time.perf_counter() - t1
        _, timing = bh.compile_timed(fn, *args)
        out["functions"][what] = dict(timing, setup_s=setup, description=desc,
                                      emitters=emitters)
    bh.emit("result", out)


def run(args) -> dict:
    preset = dict(QUICK if args.quick else FULL)
    if args.horizon:
        preset["horizon"] = args.horizon
    result = bh.new_record(args, preset)
    log = bh.progress_log()
    with bh.temp_cache("bench_compile_jax_cache_", args.keep_cache) as cache_dir:
        ccfg = dict(robot=args.robot, horizon=preset["horizon"], cache_dir=cache_dir,
                    cl_duration=preset["cl_duration"], batch=preset["compile_batch"],
                    what=preset["compile_what"])
        log(f"cold compile subprocess (empty cache {cache_dir}) ...")
        cold = bh.run_worker(__file__, "compile", ccfg)
        log("warm compile subprocess (same cache) ...")
        warm = bh.run_worker(__file__, "compile", ccfg)
        main_fn = preset["compile_what"][0]
        comp = {
            "cache_dir": cache_dir, "batch": preset["compile_batch"],
            "headline_function": main_fn, "cold": cold, "warm": warm,
            "cold_total_s": cold["functions"][main_fn]["total_s"],
            "warm_total_s": warm["functions"][main_fn]["total_s"],
            "definition": "total_s = trace+lower (lower_s) + XLA compile or cache load "
                          "(compile_s), in a fresh subprocess; import and model set-up "
                          "excluded (import_s, setup_s); emitters 'library' = "
                          "quad_jax.core.xla_options' choice",
        }
        # The same rollout with XLA's default emitters (its cache entries differ, so the
        # first one is cold too).
        dcfg = dict(ccfg, what=[main_fn], emitters="default")
        log("cold + warm compile subprocesses with XLA's default emitters ...")
        for which in ("cold", "warm"):
            comp[which + "_xla_default_emitters"] = bh.run_worker(__file__, "compile", dcfg)
    result["compile"] = comp
    result["targets"] = evaluate_targets(comp)
    return result


def evaluate_targets(comp: dict) -> dict:
    t = {}
    for which in ("cold", "warm"):
        fn = comp[which]["functions"][comp["headline_function"]]
        t[f"{which}_compile_s"] = {
            "target": f"<= {TARGETS[which + '_compile_s']} s",
            "function": comp["headline_function"], "value": fn["total_s"],
            "value_cpu_s": fn["cpu_s"], "met": fn["total_s"] <= TARGETS[which + "_compile_s"]}
    return t


def report(result) -> list[str]:
    c = result["compile"]
    rows = []
    runs = [("library", c["cold"], c["warm"]),
            ("XLA default", c["cold_xla_default_emitters"], c["warm_xla_default_emitters"])]
    for label, cold_run, warm_run in runs:
        for what, cold in cold_run["functions"].items():
            warm = warm_run["functions"][what]
            rows.append((what, label, *(f"{x:.1f}" for x in (
                cold["total_s"], cold["lower_s"], cold["compile_s"], cold["cpu_s"],
                warm["total_s"], warm["lower_s"], warm["compile_s"], warm["cpu_s"]))))
    head = ("function", "emitters", "cold s", "lower", "compile", "CPU s", "warm s", "lower",
            "load", "CPU s")
    return [f"Compile (trace+lower + compile, fresh subprocess, robot "
            f"{result['config']['robot']}, batch {c['batch']}):",
            bh.markdown_table(head, rows), bh.targets_markdown(result["targets"])]


def add_args(parser) -> None:
    parser.add_argument("--robot", default="planar", help="built-in robot or YAML spec path")
    parser.add_argument("--horizon", type=int, default=None, help="open-loop steps")
    parser.add_argument("--keep-cache", action="store_true", help="keep the temp JAX cache")


def main(argv=None) -> int:
    return bh.bench_main(argv, name="bench_compile", doc=__doc__, run=run,
                         report=report, add_args=add_args,
                         workers={"compile": worker_compile})


if __name__ == "__main__":
    sys.exit(main())
