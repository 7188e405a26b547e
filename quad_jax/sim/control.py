"""The gait controller as pure ``jax.numpy`` functions, shared by both simulators.

The MJX rollout (:meth:`quad_jax.sim.rollout.Simulator.rollout`) calls them inside its traced
scan; the native MuJoCo loop (:mod:`quad_jax.sim.native`) calls them on NumPy arrays:
:func:`joint_commands` once for every control step (jitted, vmapped over time),
:func:`pd_torques` once per step (jitted, in float64) and :func:`push_force` once for
every physics step.

Per step the controller is open-loop in time: :func:`joint_commands` gives the joint
targets (planner + IK, blended in from the settled stance over the start-up ramp),
per-leg PD gains (scaled on planned-stance legs) and the stance legs' weight
feed-forward (:func:`weight_feedforward`); :func:`pd_torques` closes the loop on the
measured joint state and applies the torque limits.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import gaits, kinematics
from quad_jax.gait.phase import in_stance, leg_phases
from quad_jax.gait.planner import GaitParams, LegGeometry, joint_targets

GRAVITY = 9.81


class JointCommands(NamedTuple):
    """One control step's commands, per joint ``(J,)`` (spec order).

    Attributes:
      q, qd: desired joint angles (rad) and velocities (rad/s).
      tau_ff: feed-forward torque, N m.
      kp, kd: PD gains of this step.
    """

    q: jax.Array
    qd: jax.Array
    tau_ff: jax.Array
    kp: jax.Array
    kd: jax.Array


class Push(NamedTuple):
    """A constant external force on the base during ``[start, start + duration)``."""

    start: jax.Array
    duration: jax.Array
    force: jax.Array  # (3,) world frame, N


def no_push() -> Push:
    return Push(jnp.asarray(0.0), jnp.asarray(0.0), jnp.zeros(3))


@dataclasses.dataclass(frozen=True, eq=False)
class Controller:
    """The controller's static settings for one robot (not a pytree: never traced).

    Attributes:
      geometry: the legs' link lengths and axes (planner and feed-forward).
      swing_type: ``"sine"`` or ``"bezier"``.
      ramp_time: start-up blend time, s (see :func:`ramp`).
      q_start: settled joint angles ``(J,)`` the targets blend in from.
      kp, kd: the robot's PD gains ``(J,)``.
      total_mass: the robot's mass, kg (weight feed-forward).
      gravity_feedforward: add :func:`weight_feedforward` to the stance legs' torques.
    """

    geometry: LegGeometry
    swing_type: str
    ramp_time: float
    q_start: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    total_mass: float
    gravity_feedforward: bool = True


def ramp(t, ramp_time: float):
    """The start-up blend ``alpha(t) = clip(t / ramp_time, 0, 1)`` and its time derivative.

    ``ramp_time <= 0`` gives ``alpha = 1`` (no blend) at every ``t``.
    """
    if ramp_time > 0:
        alpha = jnp.clip(t / ramp_time, 0.0, 1.0)
        dalpha = jnp.where(t < ramp_time, 1.0 / ramp_time, 0.0)
        return alpha, dalpha
    return jnp.ones_like(t), jnp.zeros_like(t)


def stance_weights(params: GaitParams, t, ramp_time: float):
    """Per-leg planned-stance weights ``(4,)`` at time ``t`` (1 stance, 0 swing).

    During the start-up ramp they blend towards 1: all four feet carry the body.
    """
    stance = in_stance(leg_phases(t, params.step_time, params.offsets),
                             params.duty).astype(params.step_time.dtype)
    alpha = ramp(t, ramp_time)[0]
    return alpha * stance + (1.0 - alpha)


def scheduled_gain(gain, stance_scale, stance):
    """``gain`` times ``stance_scale`` where ``stance`` is 1, unchanged where it is 0.

    A scale that is a known 1 (not optimised, not traced) returns ``gain`` itself,
    a compile-time constant that XLA folds into the PD law exactly as it did before
    gains could be scheduled (same values, same float rounding of the gradients).
    """
    if not isinstance(stance_scale, jax.core.Tracer) and np.all(np.asarray(stance_scale) == 1.0):
        return gain
    return gain * (1.0 + stance * (stance_scale - 1.0))


def joint_commands(ctrl: Controller, params: GaitParams, t) -> JointCommands:
    """The controller's commands at time ``t``: targets, feed-forward and PD gains.

    The gait's joint targets and their time derivative (``jax.jvp`` in ``t``) blend
    from ``ctrl.q_start`` into the gait over ``ctrl.ramp_time``; planned-stance legs
    get the gait's ``stance_stiffness`` / ``stance_damping`` times the robot's gains,
    swing legs the robot's gains; with ``ctrl.gravity_feedforward`` the feed-forward
    is :func:`weight_feedforward` at the targets, else zero.
    """
    q_gait, qd_gait = jax.jvp(
        lambda tt: joint_targets(params, tt, ctrl.geometry, ctrl.swing_type).reshape(-1),
        (t,), (jnp.ones_like(t),))
    alpha, dalpha = ramp(t, ctrl.ramp_time)
    q_start = jnp.asarray(ctrl.q_start, q_gait.dtype)
    q_des = q_start + alpha * (q_gait - q_start)
    qd_des = alpha * qd_gait + dalpha * (q_gait - q_start)
    stance = stance_weights(params, t, ctrl.ramp_time)
    per_joint = jnp.repeat(stance, q_des.shape[-1] // gaits.NUM_LEGS)
    kp = scheduled_gain(ctrl.kp, params.stance_stiffness, per_joint)
    kd = scheduled_gain(ctrl.kd, params.stance_damping, per_joint)
    if ctrl.gravity_feedforward:
        tau_ff = weight_feedforward(ctrl.geometry, ctrl.total_mass, q_des, stance,
                                    params.axial_support)
    else:
        tau_ff = jnp.zeros_like(q_des)
    return JointCommands(q_des, qd_des, tau_ff, kp, kd)


def weight_feedforward(geometry: LegGeometry, total_mass, q, stance, axial=0.0):
    """Joint torques ``(J,)`` with which the ``stance`` legs carry the body's weight.

    The foot of a stance leg at ``(x, y, z)`` in the hip frame pushes the ground
    with ``f = W [axial x / z, 0, 1]``: its share ``W`` of the weight downwards
    (+z) and, for ``axial`` 1, the horizontal part that puts the force on the
    hip-foot line (no hip pitch torque, the knee alone holds the leg's length);
    0 pushes straight down. ``tau = J^T f = W (dz/dq + axial (x / z) dx/dq)``,
    the gradients written out in closed form (cheap to compile in ``jax.grad``).

    Args:
      geometry: the legs' link lengths, abduction offsets and axes (shared or per leg).
      total_mass: the robot's mass, kg.
      q: the robot's joint angles ``(J,)`` (spec order).
      stance: per-leg weight share ``(4,)`` (1 = on the ground, 0 = swinging).
      axial: the force's lean, ``GaitParams.axial_support``.
    """
    g = geometry
    share = total_mass * GRAVITY * stance / jnp.maximum(jnp.sum(stance), 1.0)
    q_legs = g.to_model_joints(q.reshape(gaits.NUM_LEGS, -1))
    hip, knee = q_legs[:, -2], q_legs[:, -1]
    # Planar depth zp = l1 cos q1 + l2 cos(q1 + q2) and x = l1 sin q1 + l2 sin(q1 + q2)
    # (pitch_axis flips the sign of x and of dx/dq alike: x dx/dq is unchanged).
    sin_12, cos_12 = jnp.sin(hip + knee), jnp.cos(hip + knee)
    l1, l2 = g.leg_constant("l1", q.dtype), g.leg_constant("l2", q.dtype)
    x = l1 * jnp.sin(hip) + l2 * sin_12
    zp = l1 * jnp.cos(hip) + l2 * cos_12
    dz_hip, dz_knee = -x, -l2 * sin_12
    dx_hip, dx_knee = zp, l2 * cos_12
    if g.abduction_offset is None:
        z = zp
        grad_z = jnp.stack([dz_hip, dz_knee], axis=-1)
        grad_x = jnp.stack([dx_hip, dx_knee], axis=-1)
    else:
        # z = zp cos q0 - d sin q0; x does not depend on the abduction angle q0.
        abd = q_legs[:, 0]
        d = jnp.asarray(g.side_offsets(), q.dtype)
        c, s = jnp.cos(abd), jnp.sin(abd)
        z = zp * c - d * s
        grad_z = jnp.stack([-zp * s - d * c, c * dz_hip, c * dz_knee], axis=-1)
        grad_x = jnp.stack([jnp.zeros_like(x), dx_hip, dx_knee], axis=-1)
    # z stays well below the hip for reachable stance targets (workspace check)
    lean = (axial * x / jnp.maximum(z, 1e-3))[:, None]
    tau_model = share[:, None] * (grad_z + lean * grad_x)
    if g.maps_joints:  # dq_robot = sign dq_model, so tau_robot = sign tau_model
        tau_model = tau_model * jnp.asarray(g.joint_sign, q.dtype).reshape(tau_model.shape)
    return tau_model.reshape(-1)


def pd_torques(cmd: JointCommands, q, qd, limits):
    """``Kp angle_diff(q_des, q) + Kd (qd_des - qd) + tau_ff``, raw and clipped to ``±limits``.

    Returns:
      ``(tau_raw, tau)``, each shaped like ``q``.
    """
    tau_raw = (cmd.kp * kinematics.angle_diff(cmd.q, q) + cmd.kd * (cmd.qd - qd)
               + cmd.tau_ff)
    return tau_raw, jnp.clip(tau_raw, -limits, limits)


def push_force(t, push: Push):
    """The push's force on the base at time(s) ``t``: ``push.force`` inside its window, else 0.

    Args:
      t: a time or an array of times, s.
      push: the push (window ``[start, start + duration)``).

    Returns:
      Shape ``t.shape + (3,)``.
    """
    active = (t >= push.start) & (t < push.start + push.duration)
    return jnp.where(active[..., None], push.force, 0.0)
