"""Reproduce the tutorial's plot_demo.py with the JAX planner and IK.

    PYTHONPATH=. python experiments/seed_demo.py [--out results/seed_demo] [--config configs/gait_config.yaml]

Writes foot_trajectories.png, joint_angles.png, gait_diagram.png and demo.json
under --out and prints the joint angles at t = 1.25 s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run without installing


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/seed_demo", help="output folder")
    parser.add_argument("--config", default=None,
                        help="gait YAML in the tutorial's format (e.g. configs/gait_config.yaml)")
    args = parser.parse_args(argv)

    from quad_jax.gait.config import ConfigError
    from quad_jax.jobs.demo import run_seed_demo

    try:
        result = run_seed_demo(args.out, config_path=args.config)
    except ConfigError as err:
        print(err, file=sys.stderr)
        return 2
    print(f"wrote {', '.join(result['files'].values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
