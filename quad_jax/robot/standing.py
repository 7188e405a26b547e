"""Standing: the native PD settle onto the nominal stance, and the stand test.

:func:`settle` holds a loaded robot's nominal joint angles with its PD gains and torque
limits in native MuJoCo (the simulators start their rollouts from it);
:func:`stand_test` judges whether the robot stays up while doing so. Both are physics of
the robot alone: no gait, no JAX.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

__all__ = ["FALL_TILT", "STAND_SECONDS", "STANDING_HEIGHT_FRACTION", "settle",
           "settle_torques", "stand_test", "standing_problem"]

FALL_TILT = 1.0  # rad: a base tilted more than this from upright has fallen
STAND_SECONDS = 2.0  # s of the stand test
STANDING_HEIGHT_FRACTION = 0.8  # of the nominal base height, at the end of the stand test


def settle_torques(q, qd, q_target, kp, kd, limits):
    """The settling PD towards a fixed stance: ``clip(kp (q_target - q) - kd qd, ±limits)``.

    The angle error is not wrapped (the robot starts near ``q_target``) and there is no
    feed-forward.
    """
    return np.clip(kp * (q_target - q) - kd * qd, -limits, limits)


def settle(robot, seconds: float, hold_window: float = 0.0):
    """Stand the robot on its feet under PD to its nominal stance (native MuJoCo).

    From ``robot.make_data()`` it runs ``seconds`` of physics steps, each with the
    torques :func:`settle_torques` towards ``spec.nominal_joint_angles`` with the robot's
    gains and limits, in float64.

    Returns:
      ``(data, hold)``: the settled ``MjData`` (controls zeroed, time reset to 0,
      ``mj_forward`` run) and the mean torque ``(J,)`` over the last ``hold_window``
      seconds of the settle (at least its last step).
    """
    spec, m = robot.spec, robot.mj_model
    d = robot.make_data()
    qadr, vadr = np.array(robot.qpos_joint_adr), np.array(robot.qvel_joint_adr)
    act = np.array(robot.actuator_ids)
    law = [np.array(v, dtype=float)
           for v in (spec.nominal_joint_angles, spec.kp, spec.kd, spec.torque_limits)]
    n = int(round(seconds / m.opt.timestep))
    last = max(1, int(round(hold_window / m.opt.timestep)))
    held = []
    for i in range(n):
        tau = settle_torques(d.qpos[qadr], d.qvel[vadr], *law)
        d.ctrl[act] = tau
        mujoco.mj_step(m, d)
        if i >= n - last:
            held.append(tau)
    hold = np.mean(held, axis=0) if held else np.zeros(len(act))
    d.ctrl[:] = 0.0
    d.time = 0.0
    mujoco.mj_forward(m, d)
    return d, hold


def stand_test(robot, seconds: float = STAND_SECONDS) -> dict:
    """Hold the nominal stance under the PD gains for ``seconds`` (:func:`settle`);
    ``problem`` is :func:`standing_problem`'s verdict (None: it stands)."""
    spec = robot.spec
    data, hold = settle(robot, seconds, hold_window=0.5)
    z = float(data.xpos[robot.base_body_id, 2])
    upright = float(data.xmat[robot.base_body_id][8])
    q = data.qpos[list(robot.qpos_joint_adr)]
    finite = bool(np.all(np.isfinite(data.qpos)))
    return {
        "seconds": seconds,
        "base_height_m": z,
        "sag_m": spec.nominal_base_height - z,
        "upright": upright,
        "max_joint_error_rad": float(np.max(np.abs(q - np.asarray(spec.nominal_joint_angles)))),
        "torque_share_of_limit": float(np.max(np.abs(hold) / np.asarray(spec.torque_limits))),
        "finite": finite,
        "problem": standing_problem(robot, z if finite else float("nan"), upright, seconds),
    }


def standing_problem(robot, z: float, upright: float, seconds: float) -> str | None:
    """Why a robot whose base ends a stand at height ``z`` with ``upright`` (the z
    component of its z axis) did not stand, or None if it did: its base must stay above
    :data:`STANDING_HEIGHT_FRACTION` of the nominal height and tilt less than
    :data:`FALL_TILT` from upright."""
    nominal = robot.spec.nominal_base_height
    min_upright = math.cos(FALL_TILT)
    if np.isfinite(z) and z >= STANDING_HEIGHT_FRACTION * nominal and upright >= min_upright:
        return None
    where = "not finite" if not np.isfinite(z) else (
        f"at z = {z:.3f} m ({z / nominal:.0%} of its nominal {nominal:.3f} m, at least "
        f"{STANDING_HEIGHT_FRACTION:.0%} needed), tilt cos = {upright:.2f} (at least "
        f"{min_upright:.2f} needed)")
    return (f"robot {robot.spec.name!r} does not stand under its PD gains: after {seconds:g} s "
            f"of standing its base is {where}; check the spec's pd_gains, torque_limits and "
            "timestep (quad-jax robot check SPEC prints the suggested gains)")
