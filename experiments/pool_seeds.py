"""Pool the seeds of several ``gait_targets.py`` runs: medians per config, and what goes with a bad run.

``gait_targets.py --seeds`` judges the CoT target on the median over the seeds of one run.
Seed-to-seed spread is large, so a lever measured on six seeds is best checked on six
fresh ones in a second run; this script puts such runs together. Runs are grouped by their
config (``seed`` aside; a key a run's config lacks, one added to the project after the
run, counts with its current default, which keeps the behaviour from before it existed);
within a group every seed must appear once and every run must share the grid gait's CoT
(the ratios' denominator). Per group it reports the median CoT ratio, how many seeds meet
0.7x and how many fell at least once on the unseen rollouts; over all runs, the Pearson
correlation of the ratio with the gait's period, duty and swing time ``(1 - duty) T``, and
with the run's best training value over the runs whose objective weights equal the first
run's (other weights put the objective on another scale).

Writes ``--out`` (JSON) and prints a table.

Usage:
    python experiments/pool_seeds.py results/targets_s012 results/targets_s345 \
        results/targets_s6to11 --out results/pooled.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TARGET_RATIO = 0.7
GRID_COT_RTOL = 1e-6


def load_run(path: Path) -> dict:
    """A run's ``targets.json`` (``path`` is the file or its folder)."""
    path = Path(path)
    file = path / "targets.json" if path.is_dir() else path
    if not file.is_file():
        raise FileNotFoundError(f"no targets.json at {path} (a gait_targets.py --out folder)")
    run = json.loads(file.read_text(encoding="utf-8"))
    for key in ("config", "seeds", "comparison"):
        if key not in run:
            raise ValueError(f"{file} has no {key!r}: not written by experiments/gait_targets.py")
    run["path"] = str(file)
    run["config"] = with_defaults(run["config"], _default_config())
    return run


def _default_config() -> dict:
    from quad_jax.opt.config import OptimizeConfig

    return OptimizeConfig().model_dump()


def with_defaults(config: dict, defaults: dict) -> dict:
    """``config`` with the keys it lacks taken from ``defaults`` (recursively)."""
    out = dict(defaults)
    for key, value in config.items():
        if isinstance(value, dict) and isinstance(defaults.get(key), dict):
            out[key] = with_defaults(value, defaults[key])
        else:
            out[key] = value
    return out


def config_differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two config dicts (keys in both)."""
    out = []
    for key in sorted(set(a) & set(b)):
        name = f"{prefix}{key}"
        if isinstance(a[key], dict) and isinstance(b[key], dict):
            out += config_differences(a[key], b[key], name + ".")
        elif a[key] != b[key] and name != "seed":
            out.append(name)
    return out


def group_runs(runs: list[dict]) -> list[list[dict]]:
    """Runs with equal configs (see :func:`config_differences`), in input order."""
    groups: list[list[dict]] = []
    for run in runs:
        for group in groups:
            if not config_differences(group[0]["config"], run["config"]):
                group.append(run)
                break
        else:
            groups.append([run])
    return groups


def _grid_cot(run: dict) -> float:
    return float(run["comparison"]["grid"]["verification"]["cost_of_transport"])


def pool_group(group: list[dict]) -> dict:
    """One config's seeds pooled over its runs.

    Raises:
      ValueError: if a seed appears twice or the runs' grid gaits differ in CoT.
    """
    grid = _grid_cot(group[0])
    seen: dict[int, str] = {}
    rows = []
    for run in group:
        if not np.isclose(_grid_cot(run), grid, rtol=GRID_COT_RTOL, atol=0.0):
            raise ValueError(f"{run['path']}: grid CoT {_grid_cot(run):.6f} differs from "
                             f"{group[0]['path']}'s {grid:.6f}; pool only runs against the same grid")
        for s in run["seeds"]:
            if s["seed"] in seen:
                raise ValueError(f"seed {s['seed']} appears in both {seen[s['seed']]} and "
                                 f"{run['path']} with the same config; pool each seed once")
            seen[s["seed"]] = run["path"]
            rows.append({"seed": s["seed"], "cot_ratio_vs_grid": s["cot_ratio_vs_grid"],
                         "mean_forward_velocity": s["mean_forward_velocity"], "falls": s["falls"]})
    rows.sort(key=lambda r: r["seed"])
    ratios = [r["cot_ratio_vs_grid"] for r in rows]
    return {"runs": [run["path"] for run in group], "grid_cot": grid, "seeds": rows,
            "median_cot_ratio": float(np.median(ratios)),
            "seeds_meeting": int(sum(r <= TARGET_RATIO for r in ratios)),
            "seeds_with_falls": int(sum(r["falls"] > 0 for r in rows)),
            "num_seeds": len(rows)}


def _pearson(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def correlations(runs: list[dict]) -> dict:
    """Pearson r of each run-seed's CoT ratio with gait fields and the training value."""
    rows = [(s, run) for run in runs for s in run["seeds"]]
    ratio = [s["cot_ratio_vs_grid"] for s, _ in rows]
    fields = {
        "step_time": [s["gait"]["step_time"] for s, _ in rows],
        "duty": [s["gait"]["duty"] for s, _ in rows],
        "swing_time": [s["gait"]["step_time"] * (1 - s["gait"]["duty"]) for s, _ in rows],
    }
    out = {f"r_{k}": _pearson(v, ratio) for k, v in fields.items()}
    out["num_runs"] = len(rows)
    weights = runs[0]["config"]["objective"]["weights"]
    same = [(s, run) for s, run in rows if run["config"]["objective"]["weights"] == weights]
    out["r_training_value"] = _pearson([s["final_training_objective"] for s, _ in same],
                                       [s["cot_ratio_vs_grid"] for s, _ in same])
    out["num_runs_training_value"] = len(same)
    return out


def pool(paths) -> dict:
    """Every group's pooled seeds and the correlations over all runs."""
    runs = [load_run(p) for p in paths]
    groups = group_runs(runs)
    first = groups[0][0]["config"]
    pooled = []
    for group in groups:
        p = pool_group(group)
        p["differs_from_first_at"] = config_differences(first, group[0]["config"])
        pooled.append(p)
    return {"groups": pooled, "correlations": correlations(runs)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="gait_targets.py --out folders (or targets.json)")
    parser.add_argument("--out", default="results/pooled_seeds.json")
    args = parser.parse_args(argv)
    try:
        result = pool(args.runs)
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"{'seeds':>5} | {'meet 0.7x':>9} | {'with falls':>10} | {'median CoT / grid':>17} | "
          "config")
    for g in result["groups"]:
        name = ", ".join(g["differs_from_first_at"]) or "the first run's"
        print(f"{g['num_seeds']:5d} | {g['seeds_meeting']:9d} | {g['seeds_with_falls']:10d} | "
              f"{g['median_cot_ratio']:17.4f} | {name}")
    c = result["correlations"]
    print(f"Pearson r with the CoT ratio over {c['num_runs']} runs: period {c['r_step_time']:.2f}, "
          f"duty {c['r_duty']:.2f}, swing time {c['r_swing_time']:.2f}; best training value "
          f"{c['r_training_value']:.2f} ({c['num_runs_training_value']} runs)")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
