"""MJX physics steps per second: built-in go1 vs third-party models, prepared or not.

For each robot spec: the model as loaded (prepared for MJX, ``quad_jax.robot.mjx_prepare``)
and, for the third-party fixtures, the same spec with ``prepare_for_mjx: false`` and the
MJCF's own timestep, and a "native" variant of the MJCF (every geom colliding, elliptic
cones, 100 solver iterations, feet with condim 6: how models written for native MuJoCo
look) loaded both ways. Each is timed as a jitted scan of ``--steps`` ``mjx.step`` calls
(median of ``--repeats``, after compiling) and reported with its ratio to go1's steps/s
and to go1's simulated seconds per wall second. Writes JSON.

Usage:
    python experiments/bench_robot_models.py --out results/bench_robot_models.json
        [--steps 100] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import mujoco
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout
from quad_jax.robot.loader import load_robot  # noqa: E402
from quad_jax.jobs.robot_check import mjx_steps_per_second  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "tests" / "fixture_specs"
FIXTURES = ("go2", "anymal_c")


def _native_variant(spec_path: Path, folder: Path) -> Path:
    """The spec's MJCF with every geom colliding, elliptic cones, 100 solver iterations
    and condim-6 feet, beside a copy of the spec that points at it."""
    spec = yaml.safe_load(spec_path.read_text())
    mjcf = (spec_path.parent / spec["mjcf"]).resolve()
    mj = mujoco.MjSpec.from_file(str(mjcf))
    mj.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    mj.option.iterations, mj.option.ls_iterations = 100, 50
    for geom in mj.geoms:
        if geom.type != mujoco.mjtGeom.mjGEOM_PLANE:
            geom.contype, geom.conaffinity, geom.condim = 1, 1, 6
    xml = folder / f"{spec_path.stem}_native.xml"
    xml.write_text(mj.to_xml())
    out = folder / f"{spec_path.stem}_native.yaml"
    out.write_text(yaml.safe_dump({**spec, "mjcf": xml.name}))
    return out


def _unprepared(spec_path: Path, folder: Path, name: str) -> Path:
    spec = yaml.safe_load(spec_path.read_text())
    spec["mjcf"] = str((spec_path.parent / spec["mjcf"]).resolve())
    out = folder / f"{name}_unprepared.yaml"
    out.write_text(yaml.safe_dump({**spec, "prepare_for_mjx": False}))
    return out


def _measure(label: str, ref, steps: int, repeats: int) -> dict:
    robot = load_robot(ref)
    rate = mjx_steps_per_second(robot, steps, repeats)
    dt = float(robot.mj_model.opt.timestep)
    m = robot.mj_model
    colliding = sum(bool(m.geom_contype[g] or m.geom_conaffinity[g]) for g in range(m.ngeom))
    print(f"{label:28s} {rate:9.0f} steps/s  dt {dt:g}  {colliding} colliding geoms", flush=True)
    return {"label": label, "steps_per_s": rate, "timestep": dt,
            "simulated_s_per_s": rate * dt, "colliding_geoms": colliding,
            "iterations": int(m.opt.iterations), "cone": int(m.opt.cone),
            "prepared": list(robot.prepared)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()}", flush=True)
    rows = [_measure("go1 (built-in)", "go1", args.steps, args.repeats)]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in FIXTURES:
            spec = SPECS / f"{name}.yaml"
            if not (spec.parent / yaml.safe_load(spec.read_text())["mjcf"]).is_file():
                print(f"{name}: fixture absent, skipped")
                continue
            native = _native_variant(spec, folder)
            for label, ref in ((f"{name} prepared", spec),
                               (f"{name} as is", _unprepared(spec, folder, name)),
                               (f"{name} native-style prepared", native),
                               (f"{name} native-style as is",
                                _unprepared(native, folder, f"{name}_native"))):
                rows.append(_measure(label, ref, args.steps, args.repeats))
    go1 = rows[0]
    for row in rows:
        row["steps_ratio_vs_go1"] = row["steps_per_s"] / go1["steps_per_s"]
        row["simulated_time_ratio_vs_go1"] = row["simulated_s_per_s"] / go1["simulated_s_per_s"]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"load_average": os.getloadavg(), "steps": args.steps,
                                          "repeats": args.repeats, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
