"""Third-party quadrupeds with default settings: does `quad-jax optimize` walk them?

For each robot, a spec that names only the legs and the feet, then
``quad-jax optimize --robot SPEC --out DIR`` with default settings in a fresh process
(cold compilation cache unless ``--warm-cache``), as a new user would run it. Robots: the
Menagerie fixtures (Go2, ANYmal C) and variants of them written with MjSpec that the
loader has to map: ``go2_mapped`` (knees hinged about the opposite axis, thighs tilted by
0.3 rad in the zero pose, and the settings of a model written for native MuJoCo: every
geom colliding, elliptic cones, 100 solver iterations, a 2 ms timestep). Reports per
robot the commanded and verified speed, the speed error, falls on the unseen pushed
rollouts and the wall time, against the targets (within 10 %, no fall, <= 15 min).
Writes JSON.

Further robots: ``--spec NAME=PATH`` (repeatable) adds a spec of your own, run after the
``--robots`` (``--robots ''`` runs only those).

Usage:
    python experiments/any_quadruped.py --out results/any_quadruped [--robots go2,anymal_c]
        [--spec a1=/path/to/a1.yaml ...] [--warm-cache] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import yaml

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "tests" / "fixture_specs"
TILT = 0.3  # rad
TARGETS = {"speed_error_fraction": 0.10, "falls": 0, "wall_minutes": 15.0}


def _fixture_spec(name: str) -> Path:
    return SPECS / f"{name}.yaml"


def _go2_mapped(folder: Path) -> Path:
    """Go2 with flipped knees, tilted thighs and native-MuJoCo settings, and its spec."""
    spec = yaml.safe_load(_fixture_spec("go2").read_text())
    mj = mujoco.MjSpec.from_file(str((SPECS / spec["mjcf"]).resolve()))
    key = mj.key("home")
    qpos = list(key.qpos)
    model = mj.compile()
    for leg in ("FR", "FL", "RR", "RL"):
        adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                   f"{leg}_calf_joint")]
        knee = mj.joint(f"{leg}_calf_joint")
        knee.axis = [-v for v in knee.axis]
        lo, hi = knee.range
        knee.range = [-hi, -lo]
        qpos[adr] = -qpos[adr]
        mj.body(f"{leg}_thigh").quat = [math.cos(TILT / 2), 0, math.sin(TILT / 2), 0]
        thigh = mj.joint(f"{leg}_thigh_joint")
        lo, hi = thigh.range
        thigh.range = [lo - TILT, hi - TILT]
        qpos[adr - 1] -= TILT
    key.qpos = qpos
    mj.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    mj.option.iterations, mj.option.ls_iterations, mj.option.timestep = 100, 50, 0.002
    for geom in mj.geoms:
        if geom.type != mujoco.mjtGeom.mjGEOM_PLANE:
            geom.contype, geom.conaffinity = 1, 1
    xml = folder / "go2_mapped.xml"
    xml.write_text(mj.to_xml())
    out = folder / "go2_mapped.yaml"
    out.write_text(yaml.safe_dump({"mjcf": xml.name, "legs": spec["legs"]}))
    return out


ROBOTS = {"go2": lambda folder: _fixture_spec("go2"),
          "anymal_c": lambda folder: _fixture_spec("anymal_c"),
          "go2_mapped": _go2_mapped}


def run_one(name: str, spec: Path, out: Path, env: dict, overrides: list[str]) -> dict:
    """``quad-jax optimize`` on one robot in a fresh process; its summary and wall time."""
    cmd = [sys.executable, "-m", "quad_jax.cli", "optimize", "--robot", str(spec),
           "--out", str(out), "--force"] + [a for o in overrides for a in ("--set", o)]
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    (out.parent / f"{name}.log").write_text(proc.stdout + proc.stderr)
    record = {"robot": name, "command": " ".join(cmd[2:]), "exit_code": proc.returncode,
              "wall_minutes": wall / 60}
    summary_path = out / "summary.json"
    if proc.returncode != 0 or not summary_path.is_file():
        record["error"] = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return record
    summary = json.loads(summary_path.read_text())
    best = summary["evaluation"]
    record.update(
        commanded_speed=summary["commanded_speed"],
        mean_forward_velocity=best["mean_forward_velocity"],
        speed_error_fraction=best["speed_error_fraction"],
        falls=best["falls"], rollouts=best["num_rollouts"],
        cost_of_transport=best["cost_of_transport"],
        prepared_for_mjx=summary["robot_model"]["prepared_for_mjx"],
        warnings=summary["robot_model"]["warnings"])
    record["meets_targets"] = (record["speed_error_fraction"] <= TARGETS["speed_error_fraction"]
                               and record["falls"] == TARGETS["falls"]
                               and record["wall_minutes"] <= TARGETS["wall_minutes"])
    return record


def _run_reported(name: str, spec: Path, out: Path, env: dict, overrides: list[str]) -> dict:
    print(f"{name}: load average {os.getloadavg()[0]:.2f}", flush=True)
    row = run_one(name, spec, out / name, env, overrides)
    print(json.dumps(row), flush=True)
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--warm-cache", action="store_true",
                        help="use the user's compilation cache (default: a cold, empty one)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override passed to every run (default: none)")
    parser.add_argument("--spec", action="append", default=[], metavar="NAME=PATH",
                        help="a further robot spec to run (default: none)")
    args = parser.parse_args(argv)
    extra = dict(item.split("=", 1) for item in args.spec)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        if not args.warm_cache:
            env["QUAD_JAX_CACHE_DIR"] = str(Path(tmp) / "cache")
        for name in [r for r in args.robots.split(",") if r]:
            fixture = _fixture_spec("anymal_c" if name == "anymal_c" else "go2")
            if not (fixture.parent / yaml.safe_load(fixture.read_text())["mjcf"]).is_file():
                print(f"{name}: model absent, skipped", flush=True)
                continue
            spec = ROBOTS[name](Path(tmp))
            rows.append(_run_reported(name, spec, out, env, args.set))
        for name, path in extra.items():
            rows.append(_run_reported(name, Path(path).resolve(), out, env, args.set))
    (out / "any_quadruped.json").write_text(json.dumps(
        {"targets": TARGETS, "cold_cache": not args.warm_cache, "overrides": args.set,
         "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
