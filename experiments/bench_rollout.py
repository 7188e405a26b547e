"""How many physics steps/s do MJX rollouts reach against native MuJoCo, per batch size?

    PYTHONPATH=. python experiments/bench_rollout.py [--robot planar|go1] [--quick]
        [--out results]          # writes results/bench_rollout.json, .md and .png

Physics throughput (steps/s = batch * horizon / wall time) of open-loop rollouts on
the same model, horizon, initial states and controls (``bench_problems.py``) for
* ``mjx_cpu`` (``mjx_gpu`` on a GPU): ``jit(vmap(scan(mjx.step)))`` on one JAX device,
* ``mjx_sharded_2dev``: the same with the batch sharded over 2 forced host devices
  (``--xla_force_host_platform_device_count=2``; a worker subprocess, because the
  flag must be set before JAX starts),
* ``native_1t`` / ``native_2t``: ``mujoco.rollout`` (a persistent
  ``mujoco.rollout.Rollout`` pool; ``nthread=0`` runs on the calling thread),
* ``*_ynn_on``: both MJX rows with XLA's own choice of YNN fusions (the library
  turns them off, ``quad_jax.core.xla_options``) at the preset's ``ynn_batches``,
timed interleaved (batch by batch, method order rotated every repeat), plus the
ratios to ``native_2t`` and a check that MJX and native end states agree. Every
timed call also records its process CPU time. Target: MJX >= 0.6x native (2 threads)
at every batch >= 256, on 1 device or sharded. On a GPU: batches up to 16384.

Compile times: ``bench_compile.py``; gradient cost: ``bench_gradient.py``; the
closed-loop ``Simulator.rollout``: ``bench_closed_loop.py``.

``--quick`` is a smoke run: batches 1 and 16, horizon 50, XLA's backend optimisation
level 0 (faster compiles, slower code: its numbers are not benchmarks).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_harness as bh  # noqa: E402
import bench_rollout_parts as parts  # noqa: E402
from bench_problems import (  # noqa: E402
    CONTROLS, INITIAL_STATE, batch_tree, make_open_loop_fn, make_problem)

FULL = dict(batches=[1, 4, 16, 64, 256, 1024], horizon=200, repeats=5, min_time=0.2,
            check_steps=25, ynn_batches=[256, 1024])
QUICK = dict(batches=[1, 16], horizon=50, repeats=2, min_time=0.05, check_steps=25,
             ynn_batches=[16])
GPU_EXTRA_BATCHES = [4096, 16384]
TARGETS = {"mjx_cpu_vs_native_2t": 0.6}  # MJX CPU >= 0.6x native (2 threads), batch >= 256
YNN_ON = parts.YNN_ON


def worker_sharded(cfg: dict) -> None:
    """MJX with the batch sharded over 2 forced host devices; serves timing requests."""
    os.environ["JAX_PLATFORMS"] = "cpu"
    from quad_jax.core.parallel import force_host_devices

    force_host_devices(cfg["devices"])
    import jax
    import jax.numpy as jnp
    import numpy as np
    from quad_jax.sim.rollout import mjx  # imported quietly there (no Warp notice)

    from quad_jax.core.parallel import shard_leading_axis

    bh.enable_cache(cfg["cache_dir"])
    ndev = len(jax.devices())
    robot, d0, _, ctrl_all = make_problem(cfg["robot"], max(cfg["batches"]), cfg["horizon"])
    model = mjx.put_model(robot.mj_model, impl="jax")
    data0 = mjx.put_data(robot.mj_model, d0, impl="jax")
    fns = {"library": make_open_loop_fn(model), YNN_ON: make_open_loop_fn(model, ynn="on")}
    # jaxlib 0.10.2: the batched LAPACK Cholesky (mjx.step's mass matrix and Newton
    # solver) splits batches over the intra-op thread pool and blocks on them; with 2
    # devices both pool threads block and the run deadlocks (seen at 512 rows per device,
    # fine at 256). Batches above max_call_batch therefore run as sequential calls.
    maxcall = cfg["max_call_batch"]
    runs, compiles, exes, call_batch = {}, {}, {}, {}
    for b in cfg["batches"]:
        cb = min(b, maxcall)
        if b % ndev or cb % ndev or b % cb:
            continue
        chunks = [shard_leading_axis((batch_tree(data0, cb),
                                      jnp.asarray(ctrl_all[i * cb:(i + 1) * cb], jnp.float32)))
                  for i in range(b // cb)]
        for variant in ["library"] + ([YNN_ON] if b in cfg["ynn_batches"] else []):
            if (variant, cb) not in exes:
                key = f"{b}" + ("" if variant == "library" else f"_{variant}")
                exes[variant, cb], compiles[key] = bh.compile_timed(fns[variant], *chunks[0])
            exe = exes[variant, cb]
            jax.block_until_ready([exe(*a) for a in chunks])  # warm-up
            runs[b, variant] = (exe, chunks)
        call_batch[b] = cb
    bh.emit("ready", {"devices": [str(d) for d in jax.devices()], "compile": compiles,
                      "shardable_batches": sorted(call_batch), "call_batch": call_batch,
                      "ynn_on_batches": sorted(b for b, v in runs if v == YNN_ON)})
    for line in sys.stdin:
        cmd = line.split()
        if not cmd or cmd[0] == "quit":
            break
        b = int(cmd[1])
        exe, chunks = runs[b, cmd[3] if len(cmd) > 3 else "library"]
        if cmd[0] == "run":
            wall, cpu = bh.time_call(
                lambda: jax.block_until_ready([exe(*a) for a in chunks]), float(cmd[2]))
            bh.emit("run", {"batch": b, "wall_s": wall, "cpu_s": cpu})
        elif cmd[0] == "check":
            qpos = np.concatenate([np.asarray(exe(*a)[0]) for a in chunks])
            bh.emit("check", {"batch": b, "final_qpos": qpos.tolist()})


def run(args) -> dict:
    preset = dict(QUICK if args.quick else FULL)
    preset["horizon"] = args.horizon or preset["horizon"]
    preset["repeats"] = args.repeats or preset["repeats"]
    info = bh.machine_info()
    on_gpu = info["jax_platform"] == "gpu"
    batches = list(preset["batches"]) + (GPU_EXTRA_BATCHES if on_gpu and not args.quick else [])
    native_batches = [b for b in batches if b <= args.native_max_batch]
    result = {
        "config": dict(preset, robot=args.robot, batches=batches, native_batches=native_batches,
                       quick=args.quick, native_max_batch=args.native_max_batch,
                       dtype_mjx="float32", dtype_native="float64", controls=CONTROLS,
                       initial_state=INITIAL_STATE),
        "machine": info, "notes": [bh.QUICK_NOTE] if args.quick else [],
    }
    with bh.temp_cache("bench_rollout_jax_cache_", args.keep_cache) as cache_dir:
        bh.enable_cache(cache_dir)
        bench = parts.PhysicsBench(args, preset, batches, native_batches, on_gpu,
                                   result["notes"], bh.progress_log())
        try:
            if not args.no_sharded:  # compiles in its own process while this one compiles
                bench.sharded = bh.Worker(__file__, "sharded", dict(
                    robot=args.robot, horizon=preset["horizon"], cache_dir=cache_dir,
                    ynn_batches=preset["ynn_batches"], devices=2,
                    batches=[b for b in batches if b <= 1024],
                    max_call_batch=args.sharded_max_call_batch))
                result["notes"].append(
                    "MJX compiled while 2 processes (this one and the sharded worker) "
                    "compiled concurrently on the shared CPUs (wall inflated; cpu_s is the "
                    "process CPU time)")
            bench.compile()
            bench.wait_for_sharded()
            result["config"].update(bench.model_config())
            result["physics"] = bench.measure()
        finally:
            bench.close()
    result["targets"] = evaluate_targets(result)
    return result


def evaluate_targets(result) -> dict:
    """Issue targets, judged on medians (``value``); best-of-repeats shown for context."""
    ph = result["physics"]
    t = {}
    big = [str(b) for b in ph["batches"] if b >= 256]
    thr = TARGETS["mjx_cpu_vs_native_2t"]
    for meth in ("mjx_cpu", "mjx_sharded_2dev"):
        per = {b: ph["ratios_vs_native_2t"].get(meth, {}).get(b) for b in big}
        per_best = {b: ph["ratios_vs_native_2t_best"].get(meth, {}).get(b) for b in big}
        vals = [v for v in per.values() if v is not None]
        vals_best = [v for v in per_best.values() if v is not None]
        t[f"{meth}_vs_native_2t_batch_ge_256"] = {
            "target": f">= {thr}x native 2 threads at every batch >= 256",
            "robot": result["config"]["robot"],
            "value": min(vals) if vals else None,
            "value_best_of_repeats": min(vals_best) if vals_best else None,
            "per_batch": per, "per_batch_best_of_repeats": per_best,
            "met": (min(vals) >= thr) if vals else None,
        }
    keys = list(t)
    t["mjx_cpu_best_config_vs_native_2t"] = {
        "target": f">= {thr}x with the better of 1 device / 2 sharded host devices",
        "value": max((t[k]["value"] for k in keys if t[k]["value"] is not None), default=None),
        "met": None if all(t[k]["met"] is None for k in keys) else
        any(bool(t[k]["met"]) for k in keys),
    }
    return t


def report(result) -> list[str]:
    ph = result["physics"]
    mk, fmt = ph["mjx_key"], bh.fmt
    cols = (mk, "mjx_sharded_2dev", "native_1t", "native_2t")
    rows = []
    for b in map(str, ph["batches"]):
        def cell(m):
            x = ph["methods"][m].get(b)
            return f"{fmt(x['median_steps_per_s'])} ({fmt(x['best_steps_per_s'])})" if x else "-"

        def ratio(m):
            r1 = ph["ratios_vs_native_2t"].get(m, {}).get(b)
            r2 = ph["ratios_vs_native_2t_best"].get(m, {}).get(b)
            return f"{fmt(r1, '{:.2f}')} ({fmt(r2, '{:.2f}')})" if r1 is not None else "-"

        rows.append((b, *map(cell, cols), ratio(mk), ratio("mjx_sharded_2dev")))
    head = ("batch", *(f"{m} med (best)" for m in cols), "mjx / n2", "2dev / n2")
    bl = str(ph["batches"][-1])
    lines = [f"Physics throughput, robot {result['config']['robot']}, horizon {ph['horizon']}, "
             f"{result['config']['repeats']} interleaved repeats; steps/s as median (best); "
             f"ratio = / native_2t; device {result['machine']['device_kind']}",
             bh.markdown_table(head, rows),
             f"At batch {bl}, steps per CPU-second / cores used: " + ", ".join(
                 f"{m} {fmt(ph['methods'][m][bl]['median_steps_per_cpu_s'])} / "
                 f"{ph['methods'][m][bl]['median_cores_used']:.2f}"
                 for m in cols if bl in ph["methods"][m])]
    if any(ph.get("ynn_off_speedup", {}).values()):
        lines.append("YNN fusions off (the library's choice) vs on (XLA's), median steps/s "
                     "ratio: " + "; ".join(
                         f"{m} " + ", ".join(f"batch {b} {r:.2f}x" for b, r in per.items())
                         for m, per in ph["ynn_off_speedup"].items() if per))
    lines.append(parts.agreement_text(ph["agreement"]))
    return lines + [bh.targets_markdown(result["targets"])]


def plot(result, path) -> None:
    ph = result["physics"]
    labels = {ph["mjx_key"]: f"MJX ({result['machine']['jax_platform']}, 1 device)",
              "mjx_sharded_2dev": "MJX CPU, batch sharded over 2 host devices",
              "native_1t": "native mujoco.rollout, 1 thread",
              "native_2t": "native mujoco.rollout, 2 threads"}
    series = [(lab, ph["methods"][meth], "o", "-") for meth, lab in labels.items()]
    for meth in (f"{ph['mjx_key']}_{YNN_ON}", f"mjx_sharded_2dev_{YNN_ON}"):
        if ph["methods"].get(meth):
            series.append((labels[meth.removesuffix("_" + YNN_ON)] + ", YNN fusions on",
                           ph["methods"][meth], "x", ":"))
    bh.plot_steps_per_s(path, series, f"{result['config']['robot']}: rollout throughput, "
                        f"horizon {ph['horizon']} ({result['machine']['cpu_count']} CPUs)")


def add_args(parser) -> None:
    parser.add_argument("--robot", default="planar", help="built-in robot or YAML spec path")
    parser.add_argument("--horizon", type=int, default=None, help="open-loop steps")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats")
    parser.add_argument("--native-max-batch", type=int, default=4096,
                        help="largest batch for native rollouts")
    parser.add_argument("--sharded-max-call-batch", type=int, default=512,
                        help="larger sharded batches run as sequential calls of this size "
                             "(works around a jaxlib 0.10.2 LAPACK thread-pool deadlock)")
    parser.add_argument("--no-sharded", action="store_true", help="skip the 2-device worker")
    parser.add_argument("--keep-cache", action="store_true", help="keep the temp JAX cache")


def main(argv=None) -> int:
    return bh.bench_main(argv, name="bench_rollout", doc=__doc__, run=run, report=report,
                         add_args=add_args, plot=plot, workers={"sharded": worker_sharded})


if __name__ == "__main__":
    sys.exit(main())
