"""How much a gait's held-out score moves between draws of the held-out models.

``compare_optimisers.py`` scores every method's gaits on the same ``--held-out-models``
randomised models (seeded by the run's seed). This script takes fixed gaits (by default the
robot's shipped gait and the optimiser's starting gait), scores them on ``--draws``
independent draws of ``N`` held-out models for each ``N`` of ``--models``, and reports for
each gait the spread of its score over the draws (standard deviation, min, max) and the
spread of the paired difference between the gaits (both scored on the same draw). The
training objective and randomisation are the config's, as in ``compare_optimisers.py``.
Writes ``held_out_noise.json``.

    python experiments/held_out_noise.py --out results/held_out_noise
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FIRST_SEED = 50_000  # held-out draws use seeds FIRST_SEED, FIRST_SEED + 1, ...


def spread(values) -> dict:
    values = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(values)), "std": float(np.std(values, ddof=1)),
            "min": float(np.min(values)), "max": float(np.max(values))}


def gaits_to_score(opt, gait_file: str | None) -> dict:
    """The named gaits: the robot's shipped gait (or ``gait_file``) and the starting gait."""
    from quad_jax.gait import config as gait_config
    from quad_jax.opt.start_gait import initial_gait
    from quad_jax.robot.shipped_gaits import shipped_gait_of

    path = gait_file or shipped_gait_of(opt.sim.robot)
    gaits = {"starting": initial_gait(opt.sim, opt.cfg)}
    if path is not None:
        gaits["given" if gait_file else "shipped"] = gait_config.gait_params(
            gait_config.load_gait_file(path).gait)
    return gaits


def measure(opt, gaits: dict, models: int, draws: int) -> dict:
    from compare_optimisers import score_gaits

    names = list(gaits)
    scores = np.array([score_gaits(opt, [gaits[n] for n in names], models, FIRST_SEED + d,
                                   chunk=len(names))[0] for d in range(draws)])  # (draws, gaits)
    out = {"models": models, "draws": draws,
           "scores": {n: spread(scores[:, i]) for i, n in enumerate(names)}}
    if len(names) > 1:
        out["paired_difference"] = {f"{names[0]}_minus_{names[1]}": spread(scores[:, 0] - scores[:, 1])}
    return out


def main(argv=None) -> int:
    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.core.files import prepare_output_dir, write_json
    from quad_jax.opt.config import load_optimize_config
    from quad_jax.opt.optimizer import GaitOptimizer

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--config", default=None, help="optimiser YAML (default: built-in)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--gait", default=None, help="gait YAML (default: the shipped gait)")
    parser.add_argument("--models", type=int, nargs="+", default=[8, 32])
    parser.add_argument("--draws", type=int, default=16)
    args = parser.parse_args(argv)
    enable_compilation_cache()
    out = prepare_output_dir(args.out)
    opt = GaitOptimizer(load_optimize_config(args.config, args.set))
    gaits = gaits_to_score(opt, args.gait)
    rows = [measure(opt, gaits, n, args.draws) for n in args.models]
    for row in rows:
        parts = [f"{name} {s['mean']:.4f} +- {s['std']:.4f} ({s['min']:.4f}-{s['max']:.4f})"
                 for name, s in row["scores"].items()]
        parts += [f"{name} {s['mean']:+.4f} +- {s['std']:.4f}"
                  for name, s in row.get("paired_difference", {}).items()]
        print(f"{row['models']} held-out models, {row['draws']} draws: " + "; ".join(parts))
    command = "python experiments/held_out_noise.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_json(out / "held_out_noise.json", {"command": command, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
