"""Standing check for the robot specs (native MuJoCo, optional MJX), writes JSON.

For each robot: reset to the spec's nominal stance (feet just touching the floor), hold
the nominal joint angles with the spec's PD gains and torque limits (explicit numpy PD,
one torque update per physics step = 250 Hz at dt 0.004) for a few seconds, and record
base height drift, tilt, peak/steady torque fraction and joint tracking error. Optionally
sweeps timestep and ls_iterations, and checks MJX (jit of mjx.step) against native.

Usage:
    python experiments/robot_standing_check.py [--out results/robot_standing.json]
        [--seconds 2] [--mjx] [--sweep]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import sys

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout
from quad_jax.robot.loader import Robot, load_robot

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixture_specs"


def pd_torque(robot: Robot, data: mujoco.MjData) -> np.ndarray:
    s = robot.spec
    q = data.qpos[list(robot.qpos_joint_adr)]
    qd = data.qvel[list(robot.qvel_joint_adr)]
    tau = np.asarray(s.kp) * (np.asarray(s.nominal_joint_angles) - q) - np.asarray(s.kd) * qd
    lim = np.asarray(s.torque_limits)
    return np.clip(tau, -lim, lim)


def base_up_z(robot: Robot, data: mujoco.MjData) -> float:
    """z component of the base's up axis in the world (1 = upright)."""
    return float(data.xmat[robot.base_body_id].reshape(3, 3)[2, 2])


def stand(robot: Robot, seconds: float = 2.0) -> dict:
    m = robot.mj_model
    d = robot.make_data()
    lim = np.asarray(robot.spec.torque_limits)
    h0 = robot.spec.nominal_base_height
    n = int(round(seconds / m.opt.timestep))
    zs, ups, fr, err = [], [], [], []
    for _ in range(n):
        tau = pd_torque(robot, d)
        d.ctrl[list(robot.actuator_ids)] = tau
        mujoco.mj_step(m, d)
        zs.append(float(d.xpos[robot.base_body_id][2]))
        ups.append(base_up_z(robot, d))
        fr.append(float(np.max(np.abs(tau) / lim)))
        err.append(float(np.max(np.abs(
            d.qpos[list(robot.qpos_joint_adr)] - np.asarray(robot.spec.nominal_joint_angles)))))
    zs = np.asarray(zs)
    tail = slice(int(0.75 * n), n)
    return {
        "timestep": m.opt.timestep,
        "ls_iterations": int(m.opt.ls_iterations),
        "steps": n,
        "nominal_base_height": h0,
        "base_z_end": float(zs[-1]),
        "base_z_min": float(zs.min()),
        "base_z_max": float(zs.max()),
        "max_abs_drift": float(np.max(np.abs(zs - h0))),
        "min_up_z": float(np.min(ups)),
        "max_torque_fraction": float(np.max(fr)),
        "steady_torque_fraction": float(np.mean(np.asarray(fr)[tail])),
        "steady_joint_error_rad": float(np.mean(np.asarray(err)[tail])),
        "finite": bool(np.all(np.isfinite(d.qpos))),
    }


def mjx_check(robot: Robot, seconds: float = 1.0) -> dict:
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from quad_jax.robot.loader import mjx_model

    mx = mjx_model(robot)
    s = robot.spec
    qa, va, ai = (jnp.asarray(x) for x in (robot.qpos_joint_adr, robot.qvel_joint_adr, robot.actuator_ids))
    kp, kd, lim, q0 = (jnp.asarray(x) for x in (s.kp, s.kd, s.torque_limits, s.nominal_joint_angles))
    dx = mjx.make_data(mx, impl="jax").replace(qpos=jnp.asarray(robot.nominal_qpos))
    n = int(round(seconds / robot.mj_model.opt.timestep))

    def body(dx, _):
        tau = jnp.clip(kp * (q0 - dx.qpos[qa]) - kd * dx.qvel[va], -lim, lim)
        dx = mjx.step(mx, dx.replace(ctrl=dx.ctrl.at[ai].set(tau)))
        return dx, dx.xpos[robot.base_body_id, 2]

    run = jax.jit(lambda dx: jax.lax.scan(body, dx, None, length=n))
    t0 = time.perf_counter()
    _, zs = jax.block_until_ready(run(dx))
    t_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, zs = jax.block_until_ready(run(dx))
    t_run = time.perf_counter() - t0
    native = stand(robot, seconds)
    return {
        "steps": n,
        "compile_plus_run_s": t_compile,
        "run_s": t_run,
        "base_z_end_mjx": float(zs[-1]),
        "base_z_end_native": native["base_z_end"],
        "max_abs_drift_mjx": float(np.max(np.abs(np.asarray(zs) - s.nominal_base_height))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "robot_standing.json"))
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--mjx", action="store_true", help="also run a jitted mjx.step rollout")
    ap.add_argument("--sweep", action="store_true", help="sweep timestep and ls_iterations")
    args = ap.parse_args()

    robots = {"planar": "planar", "go1": "go1"}
    for f in ("go2", "go1_playground", "anymal_c"):
        p = FIXTURES / f"{f}.yaml"
        try:
            load_robot(p)
            robots[f] = str(p)
        except Exception as exc:  # fixture absent
            print(f"skip {f}: {exc}")
    out: dict = {}
    for name, src in robots.items():
        r = load_robot(src)
        res = {"spec": stand(r, args.seconds), "total_mass": r.total_mass}
        if args.sweep:
            sweep = []
            for dt in (0.002, 0.004, 0.005):
                for ls in (1, 4, 5):
                    rr = load_robot(src)
                    rr.mj_model.opt.timestep = dt
                    rr.mj_model.opt.ls_iterations = ls
                    sweep.append(stand(rr, args.seconds))
            res["sweep"] = sweep
        if args.mjx:
            res["mjx"] = mjx_check(r, min(args.seconds, 1.0))
        out[name] = res
        sp = res["spec"]
        print(f"{name:15s} mass {r.total_mass:6.2f} dt {sp['timestep']} h0 {sp['nominal_base_height']:.4f} "
              f"end {sp['base_z_end']:.4f} max|drift| {sp['max_abs_drift']:.4f} up {sp['min_up_z']:.4f} "
              f"tau_max {sp['max_torque_fraction']:.2f} tau_ss {sp['steady_torque_fraction']:.2f} "
              f"qerr {sp['steady_joint_error_rad']:.3f}")
        for s in res.get("sweep", []):
            print(f"    dt {s['timestep']} ls {s['ls_iterations']}: drift {s['max_abs_drift']:.4f} "
                  f"up {s['min_up_z']:.4f} tau_max {s['max_torque_fraction']:.2f} finite {s['finite']}")
        if "mjx" in res:
            print("    mjx", res["mjx"])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
