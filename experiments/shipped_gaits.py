"""Do the shipped gaits walk? Each built-in robot's shipped gait on unseen pushed rollouts.

For every built-in robot with a shipped gait (``quad_jax/robot/models/<name>_gait.yaml``, the
gait ``quad-jax simulate`` and ``replay`` run without ``--gait``) this script simulates
the gait with MJX on N randomised models with one random base push each, as
``quad-jax optimize``'s verification does (:func:`quad_jax.opt.evaluate.make_verification`
with the randomisation ranges, verification pushes, horizon and objective of the config
that produced the gait), but on another seed (``--seed``, default 7; the optimiser's
verification uses 2024 and its selection 2025), so the models and pushes are unseen.

Writes ``DIR/shipped_gaits.json`` (per robot: commanded speed; per-rollout speeds, falls
and pushes; the speeds' median/min/max; falls; tracking error of the mean and median speed
vs the commanded one; the verification summary of
:func:`quad_jax.opt.evaluate.summarize_verification`; wall time) and prints a Markdown table.

Usage:
    python experiments/shipped_gaits.py --out results/shipped_gaits            # 32 rollouts
    python experiments/shipped_gaits.py --out /tmp/sg --robots planar --seeds 2 --seconds 1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# The optimiser config that produced each shipped gait (its header comment names the command).
PRODUCED_BY = {
    "planar": ROOT / "configs" / "optimize_trot.yaml",
    "go1": ROOT / "configs" / "optimize_trot_go1.yaml",
}
TRACKING_TOLERANCE = 0.05  # of the commanded speed


def verify_shipped(robot_name: str, num_rollouts: int, seed: int,
                   seconds: float | None = None) -> dict:
    """Verify one built-in robot's shipped gait on ``num_rollouts`` unseen pushed models.

    Args:
      robot_name: a built-in robot with a shipped gait.
      num_rollouts: randomised models, one random push each.
      seed: PRNG seed of the models and pushes.
      seconds: rollout length, s (default: the producing config's ``evaluation.seconds``).

    Returns:
      A JSON-ready dict (see the module doc).
    """
    import jax

    from quad_jax.gait import config as gait_config
    from quad_jax.robot import shipped_gaits
    from quad_jax.core import xla_options
    from quad_jax.opt.evaluate import make_verification, summarize_verification
    from quad_jax.opt.objectives import Objective
    from quad_jax.opt.optimizer import build_simulator, push_ranges_from_config, ranges_from_config
    from quad_jax.opt.config import load_optimize_config
    from quad_jax.sim.randomize import random_pushes
    from quad_jax.robot.loader import load_robot

    robot = load_robot(robot_name)
    path = shipped_gaits.shipped_gait_of(robot)
    if path is None:
        raise ValueError(f"robot {robot_name!r} has no shipped gait")
    gait_file = gait_config.load_gait_file(path)
    if gait_file.gait.swing not in (None, "bezier"):
        raise ValueError(f"{path}: swing {gait_file.gait.swing!r}; the verification runs bezier")
    cfg = load_optimize_config(PRODUCED_BY[robot_name])
    commanded = gait_file.commanded_speed
    if commanded is None or cfg.robot != robot_name:
        raise ValueError(f"{path}: no commanded_speed, or {PRODUCED_BY[robot_name]} is not "
                         f"the config of robot {robot_name!r}")
    ev = cfg.evaluation
    seconds = float(seconds or ev.seconds)
    if seconds < 2 * cfg.sim.warmup:  # a short check: no start-up left out (as simulate)
        cfg = cfg.model_copy(update={"sim": cfg.sim.model_copy(update={"warmup": 0.0})})
    t0 = time.perf_counter()
    sim = build_simulator(cfg, duration=seconds, robot=robot)
    pushes = push_ranges_from_config(ev.push, sim)
    objective = Objective(commanded, cfg.objective.weights)
    verify = xla_options.jit(make_verification(sim, objective, ranges_from_config(cfg), pushes,
                                               num_rollouts))
    params = gait_config.gait_params(gait_file.gait)
    key = jax.random.PRNGKey(seed)
    costs, metrics = jax.block_until_ready(verify(params, key))
    # the pushes verify() drew (make_verification splits the key into models, pushes)
    push = random_pushes(jax.random.split(key)[1], num_rollouts, pushes)
    wall = time.perf_counter() - t0
    summary = summarize_verification(costs, metrics, commanded)
    v = np.asarray(metrics["mean_forward_velocity"], dtype=float)
    median = float(np.median(v))
    return {
        "robot": robot_name,
        "gait_file": shipped_gaits.display_path(path),
        "config": str(PRODUCED_BY[robot_name].relative_to(ROOT)),
        "commanded_speed": commanded,
        "num_rollouts": num_rollouts,
        "seed": seed,
        "seconds": seconds,
        "warmup": sim.config.warmup,
        "push": ev.push.model_dump() if ev.push is not None else None,
        "speeds": [float(x) for x in v],
        "fell": [bool(x > 0.5) for x in np.asarray(metrics["fell"], dtype=float)],
        "pushes": {"start": np.asarray(push.start, float).round(4).tolist(),
                   "duration": np.asarray(push.duration, float).round(4).tolist(),
                   "force": np.asarray(push.force, float).round(3).tolist()},
        "speed_median": median,
        "speed_min": float(np.min(v)),
        "speed_max": float(np.max(v)),
        "speed_mean": float(np.mean(v)),
        "falls": summary["falls"],
        "tracking_error_mean": summary["speed_error_fraction"],
        "tracking_error_median": abs(median - commanded) / commanded,
        "tracking_error_worst": summary["worst_speed_error_fraction"],
        "tracks_within_5_percent": bool(abs(median - commanded) <= TRACKING_TOLERANCE * commanded
                                        and summary["tracks_within_5_percent"]),
        "verification": summary,
        "wall_time_s": wall,
    }


def table(results: list[dict]) -> str:
    """The Markdown table of docs/results.md ("Shipped gaits")."""
    lines = ["| robot | commanded | median speed | min speed | tracking error (median / mean) "
             "| falls | CoT | within 5 % |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(
            f"| {r['robot']} | {r['commanded_speed']:.2f} m/s | {r['speed_median']:.3f} m/s "
            f"| {r['speed_min']:.3f} m/s | {100 * r['tracking_error_median']:.1f} % / "
            f"{100 * r['tracking_error_mean']:.1f} % | {r['falls']}/{r['num_rollouts']} "
            f"| {r['verification']['cost_of_transport']:.3f} "
            f"| {'yes' if r['tracks_within_5_percent'] and r['falls'] == 0 else 'no'} |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder")
    ap.add_argument("--seeds", type=int, default=32, metavar="N",
                    help="unseen randomised, pushed rollouts per robot (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=7,
                    help="PRNG seed of those models and pushes (default: %(default)s)")
    ap.add_argument("--seconds", type=float, default=None,
                    help="rollout length, s (default: the config's evaluation.seconds)")
    ap.add_argument("--robots", default=None,
                    help="comma-separated built-in robots (default: all with a shipped gait)")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from quad_jax.robot import shipped_gaits
    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.core.files import write_json
    from quad_jax.robot.loader import BUILTIN_ROBOTS

    if args.seeds < 1:
        print(f"--seeds must be at least 1, got {args.seeds}", file=sys.stderr)
        return 2
    names = ([n.strip() for n in args.robots.split(",") if n.strip()] if args.robots
             else [n for n in BUILTIN_ROBOTS if shipped_gaits.shipped_gait_path(n)])
    unknown = [n for n in names if n not in PRODUCED_BY or not shipped_gaits.shipped_gait_path(n)]
    if unknown:
        print(f"no shipped gait for {', '.join(unknown)}", file=sys.stderr)
        return 2
    enable_compilation_cache()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for name in names:
        print(f"[shipped_gaits] {name}: {args.seeds} unseen pushed rollouts...", flush=True)
        r = verify_shipped(name, args.seeds, args.seed, args.seconds)
        print(f"[shipped_gaits]   median {r['speed_median']:.3f} m/s (commanded "
              f"{r['commanded_speed']:g}), min {r['speed_min']:.3f}, falls {r['falls']}/"
              f"{r['num_rollouts']}, {r['wall_time_s']:.0f} s", flush=True)
        results.append(r)
    command = "python experiments/shipped_gaits.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    path = write_json(out_dir / "shipped_gaits.json", {"command": command, "robots": results})
    print(table(results))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
