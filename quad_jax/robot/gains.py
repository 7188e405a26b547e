"""PD gains from the robot's physics: suggestions and warnings.

The controller's PD law is explicit: the torque is computed from the state at the start
of each physics step. For a joint of inertia ``I`` and timestep ``dt``, velocity feedback alone stays
stable while ``kd dt / I < 2`` (it overshoots each step above 1); stiffness alone
while ``kp dt^2 / I < 4``. The gains must also hold the body up: in a trot each stance leg
carries about half the weight, and its joints sag by ``tau / kp``.

``I`` is the inertia a joint sees when the rest of the robot moves freely,
``1 / (M^-1)_ii`` at the nominal stance (armature included): a swinging leg pushes
against a floating base, not a fixed one. It is up to 2-3 times smaller than the
mass-matrix diagonal ``M_ii`` (every other joint held still), most for the abduction
joints, and it is the one that decides when the explicit PD of a lifted leg diverges.

:func:`suggest_gains` picks ``kp`` so that this sag is :data:`SAG_RAD` at the most loaded
joint and ``kd`` critically damped for each joint's inertia, capped at
:data:`KD_MARGIN` ``I / dt``. :func:`gain_warnings` flags gains outside the stable range
and torque limits the stance load nearly uses up.
"""

from __future__ import annotations

import math
import typing

import mujoco
import numpy as np

__all__ = ["SAG_RAD", "KD_MARGIN", "StanceLoad", "stance_load", "suggest_gains",
           "GainRatios", "gain_ratios", "gain_warnings", "per_leg_text"]

SAG_RAD = 0.1  # suggested kp: joint sag under a trot's stance load, rad
KD_MARGIN = 0.5  # suggested kd at most this times I / dt
KD_WARN = 1.5  # kd dt / I above this is close to divergence (at 2)
KP_WARN = 2.0  # kp dt^2 / I above this is close to divergence (at 4)
LOAD_WARN = 0.8  # stance load above this share of the torque limit
STANCE_SHARE = 0.5  # share of the weight one stance leg carries in a trot


class StanceLoad(typing.NamedTuple):
    """Per joint (spec order), at the nominal stance."""

    inertia: np.ndarray  # 1 / (M^-1)_ii: the joint's inertia with the rest free, kg m^2
    torque: np.ndarray  # |torque| that holds STANCE_SHARE of the weight at the foot, N m


def stance_load(m: mujoco.MjModel, qpos, dof_adr, foot_geoms, joints_per_leg: int) -> StanceLoad:
    """Joint inertias and stance-load torques at the pose ``qpos``.

    The load is ``J^T f`` with ``f`` the upward ground force :data:`STANCE_SHARE` times the
    robot's weight at each foot centre.
    """
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dof_adr = np.asarray(dof_adr)
    weight = float(np.sum(m.body_mass)) * float(np.linalg.norm(m.opt.gravity))
    torque = np.zeros(len(dof_adr))
    jacp = np.zeros((3, m.nv))
    for leg, g in enumerate(foot_geoms):
        mujoco.mj_jac(m, d, jacp, None, d.geom_xpos[g], int(m.geom_bodyid[g]))
        leg_dofs = dof_adr[leg * joints_per_leg:(leg + 1) * joints_per_leg]
        force = np.array([0.0, 0.0, STANCE_SHARE * weight])
        torque[leg * joints_per_leg:(leg + 1) * joints_per_leg] = np.abs(jacp[:, leg_dofs].T @ force)
    return StanceLoad(1.0 / np.diag(np.linalg.inv(full))[dof_adr], torque)


def _per_leg_joint(values: np.ndarray, joints_per_leg: int, reduce) -> np.ndarray:
    """Reduce a per-joint array over the four legs, then broadcast it back to all joints."""
    per = reduce(np.asarray(values).reshape(4, joints_per_leg), axis=0)
    return np.tile(per, 4)


def suggest_gains(load: StanceLoad, dt: float, joints_per_leg: int):
    """Suggested ``(kp, kd)`` per joint (spec order), rounded to 2 significant digits.

    ``kp`` is one value for every joint: the largest stance-load torque over
    :data:`SAG_RAD`. ``kd`` per leg joint is ``2 sqrt(kp I)`` (critical damping of the
    smallest inertia over the legs) and at most ``KD_MARGIN I / dt``.
    """
    kp = _round2(max(float(np.max(load.torque)) / SAG_RAD, 1.0))
    inertia = _per_leg_joint(load.inertia, joints_per_leg, np.min)
    kd = np.minimum(2.0 * np.sqrt(kp * inertia), KD_MARGIN * inertia / dt)
    return (kp,) * len(inertia), tuple(_round2(v) for v in kd)


def _round2(x: float) -> float:
    if x <= 0:
        return 0.0
    return float(round(x, 1 - int(math.floor(math.log10(x)))))


class GainRatios(typing.NamedTuple):
    """Per joint: ``kd dt / I``, ``kp dt^2 / I`` and the stance load over the torque limit."""

    damping: np.ndarray
    stiffness: np.ndarray
    load_share: np.ndarray


def gain_ratios(kp, kd, limits, load: StanceLoad, dt: float) -> GainRatios:
    """The ratios that decide whether the explicit PD is stable and the limits suffice."""
    kp, kd, limits = (np.asarray(v, dtype=float) for v in (kp, kd, limits))
    return GainRatios(kd * dt / load.inertia, kp * dt * dt / load.inertia,
                      load.torque / limits)


def gain_warnings(kp, kd, limits, load: StanceLoad, dt: float, joint_names) -> list[str]:
    """One line per joint whose gains are outside the stable range or whose torque limit
    the stance load nearly uses up (empty when all is well)."""
    kp, kd, limits = (np.asarray(v, dtype=float) for v in (kp, kd, limits))
    inertia = load.inertia
    out = []
    damping, stiffness, share = gain_ratios(kp, kd, limits, load, dt)
    for j in np.flatnonzero(damping > KD_WARN)[:1]:
        out.append(f"pd_gains.kd: kd dt / I = {damping[j]:.2f} at joint {joint_names[j]!r} "
                   f"(kd {kd[j]:g}, dt {dt:g} s, I {inertia[j]:.2g} kg m^2): the explicit PD "
                   f"diverges above 2; lower kd to {KD_MARGIN * inertia[j] / dt:.2g} or the "
                   "timestep")
    for j in np.flatnonzero(stiffness > KP_WARN)[:1]:
        out.append(f"pd_gains.kp: kp dt^2 / I = {stiffness[j]:.2f} at joint {joint_names[j]!r} "
                   f"(kp {kp[j]:g}, I {inertia[j]:.2g} kg m^2): the explicit PD diverges above "
                   f"4; lower kp or the timestep")
    for j in np.flatnonzero(share > LOAD_WARN)[:1]:
        out.append(f"torque_limits: holding {STANCE_SHARE:.0%} of the weight on one leg takes "
                   f"{share[j]:.0%} of joint {joint_names[j]!r}'s limit {limits[j]:g} N m: the "
                   "robot can barely trot")
    return out


def per_leg_text(values, joints_per_leg: int) -> str:
    """Per-joint values as a YAML list: one leg's when all four legs share them."""
    values = list(values)
    legs = {tuple(values[i * joints_per_leg:(i + 1) * joints_per_leg]) for i in range(4)}
    shown = values[:joints_per_leg] if len(legs) == 1 else values
    return "[" + ", ".join(f"{v:g}" for v in shown) + "]"
