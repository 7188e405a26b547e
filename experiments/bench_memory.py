"""XLA's memory of compiled training steps vs the estimate that refuses oversized runs.

For each case (robot, estimator, population, horizon) the training step is lowered
and compiled (not run) and ``memory_analysis()`` gives the bytes XLA plans to use;
:func:`quad_jax.opt.budget.rollout_bytes` gives the estimate checked before compiling.
The estimate must stay above the measurement (ratio >= 1) and not far above it.

    python experiments/bench_memory.py --out results/bench_memory [--quick]

Writes ``DIR/bench_memory.json`` and ``DIR/bench_memory.md`` (default DIR: results).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_harness as bh  # noqa: E402
from quad_jax.opt import budget  # noqa: E402
from quad_jax.opt.optimizer import GaitOptimizer  # noqa: E402
from quad_jax.opt.config import load_optimize_config  # noqa: E402

CASES = [  # robot, estimator, population, seconds
    ("planar", "first_order", 2, 1.5),
    ("planar", "first_order", 4, 1.5),
    ("planar", "first_order", 2, 3.0),
    ("planar", "zeroth_order", 4, 3.0),
    ("go1", "first_order", 2, 1.5),
]
QUICK_CASES = CASES[:2]


def measure(robot: str, estimator: str, population: int, seconds: float) -> dict:
    """Compile one training step; XLA's planned bytes next to the estimate."""
    cfg = load_optimize_config(None, [f"robot={robot}", f"estimator.name={estimator}",
                                      f"population.size={population}",
                                      f"sim.duration={seconds}", "sim.warmup=0.5",
                                      "randomization.push.start=[0.5, 1.0]",
                                      "population.shard=false"])
    opt = GaitOptimizer(cfg)
    state = opt.init_state()
    t0 = time.perf_counter()
    compiled = opt._step.lower(state.theta, state.opt_state, opt.iteration_key(0)).compile()
    mem = compiled.memory_analysis()
    xla_bytes = (mem.temp_size_in_bytes + mem.argument_size_in_bytes
                 + mem.output_size_in_bytes)
    estimate = budget.rollout_bytes(opt.sim, opt.rollouts_per_iteration,
                                    estimator != "zeroth_order")
    return {"robot": robot, "estimator": estimator, "population": population,
            "seconds": seconds, "rollouts": opt.rollouts_per_iteration,
            "physics_steps": opt.sim.num_steps * opt.sim.config.control_decimation,
            "state_bytes": budget.state_bytes(opt.sim), "xla_bytes": int(xla_bytes),
            "estimate_bytes": estimate, "estimate_over_xla": estimate / xla_bytes,
            "compile_s": time.perf_counter() - t0}


def run(args) -> dict:
    machine, rows = bh.machine_info(), []
    for case in QUICK_CASES if args.quick else CASES:
        rows.append(measure(*case))
        r = rows[-1]
        print(f"{r['robot']:7s} {r['estimator']:13s} P={r['population']:<3d} "
              f"{r['seconds']:4.1f} s: XLA {r['xla_bytes'] / 2**20:8.1f} MiB, estimate "
              f"{r['estimate_bytes'] / 2**20:8.1f} MiB ({r['estimate_over_xla']:.2f}x)",
              flush=True)
    return {"machine": machine,
            "constants": {"TAPE_STATES_PER_STEP": budget.TAPE_STATES_PER_STEP,
                          "LOG_STATES_PER_STEP": budget.LOG_STATES_PER_STEP,
                          "FIXED_STATES": budget.FIXED_STATES},
            "cases": rows}


def report(record) -> list[str]:
    rows = [(r["robot"], r["estimator"], r["population"], f"{r['seconds']} s",
             f"{r['xla_bytes'] / 2**20:.1f}", f"{r['estimate_bytes'] / 2**20:.1f}",
             f"{r['estimate_over_xla']:.2f}") for r in record["cases"]]
    return ["XLA's planned memory of one training step vs the estimate checked before "
            "compiling:", bh.markdown_table(("robot", "estimator", "population", "rollout",
                                             "XLA (MiB)", "estimate (MiB)", "estimate / XLA"),
                                            rows)]


def main(argv=None) -> int:
    return bh.bench_main(argv, name="bench_memory", doc=__doc__, run=run, report=report,
                         fast_quick=False)


if __name__ == "__main__":
    sys.exit(main())
