"""A rollout's log and its metrics, shared by the MJX and the native rollouts.

Each control step records a :class:`StepRecord`; :func:`derive_log` turns the records into
the :class:`RolloutLog` (roll/pitch/yaw, velocity, contacts, the fall rule) and
:func:`rollout_metrics` turns the log into the named metrics (:data:`METRIC_NAMES`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import kinematics
from quad_jax.sim.control import GRAVITY


class RolloutLog(NamedTuple):
    """Per-control-step logs, each with a leading time axis of length T."""

    t: jax.Array  # (T,) gait time at the end of the step, s
    base_pos: jax.Array  # (T, 3) world
    base_rpy: jax.Array  # (T, 3) roll, pitch, yaw
    base_vel: jax.Array  # (T, 3) world, from positions
    q: jax.Array  # (T, J) controlled joints, spec order
    qd: jax.Array  # (T, J)
    q_des: jax.Array  # (T, J)
    tau: jax.Array  # (T, J) applied torque (after limits)
    tau_raw: jax.Array  # (T, J) PD output before limits
    feet_pos: jax.Array  # (T, 4, 3) foot centres, world
    contacts: jax.Array  # (T, 4) bool
    qpos: jax.Array  # (T, nq) full state, for replay/video
    valid: jax.Array  # (T,) False from the step after a fall on (and from a diverged step)


class StepRecord(NamedTuple):
    """What both simulators record per control step (leading time axis T once stacked);
    :func:`derive_log` makes the :class:`RolloutLog` from it.

    Joint state, commands and torques are those the step's PD used (the state at its
    start); the base, feet and ``qpos`` are the state after its physics steps.
    """

    t: jax.Array  # (T,) gait time at the end of the step, s
    base_pos: jax.Array  # (T, 3) world
    base_quat: jax.Array  # (T, 4) world orientation (w, x, y, z)
    base_up: jax.Array  # (T,) z component of the base's z axis (xmat[2, 2])
    feet_pos: jax.Array  # (T, 4, 3) foot centres, world
    q: jax.Array  # (T, J) controlled joints, spec order
    qd: jax.Array  # (T, J)
    q_des: jax.Array  # (T, J)
    tau: jax.Array  # (T, J) applied torque (after limits)
    tau_raw: jax.Array  # (T, J) PD output before limits
    qpos: jax.Array  # (T, nq) full state


def quat_to_rpy(quat):
    """Roll, pitch, yaw ``(..., 3)`` of unit quaternions ``(..., 4)`` ``(w, x, y, z)``
    (gradient-safe)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = jnp.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_p = jnp.clip(2.0 * (w * y - z * x), -1.0, 1.0)
    pitch = jnp.arctan2(sin_p, kinematics.safe_sqrt(1.0 - sin_p * sin_p))
    yaw = jnp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return jnp.stack([roll, pitch, yaw], axis=-1)


def derive_log(record: StepRecord, base0, *, dt, foot_radius, contact_threshold, fall_height,
               fall_tilt) -> RolloutLog:
    """The :class:`RolloutLog` of a rollout's :class:`StepRecord` (both simulators).

    Adds the base's roll, pitch, yaw (:func:`quat_to_rpy` of each step's quaternion),
    its velocity ``(p_i - p_{i-1}) / dt`` (``p_{-1} = base0``), the feet in contact
    (centre within ``contact_threshold`` of ``foot_radius`` above the floor) and the
    validity mask: a step is valid until the step after the first one that ends with
    the base below ``fall_height`` or tilted beyond ``fall_tilt`` (``base_up <
    cos(fall_tilt)``) or with a state that is not finite (a diverged simulation).

    Args:
      record: per-step records, each with a leading time axis T.
      base0: the base position before the first step ``(3,)``.
      dt: control time step, s.
      foot_radius: ``(4,)`` m.
      contact_threshold, fall_height: m.
      fall_tilt: rad.
    """
    prev = jnp.concatenate([base0[None], record.base_pos[:-1]], axis=0)
    # A state that is no longer finite (the simulation diverged) counts as a fall.
    diverged = ~(jnp.all(jnp.isfinite(record.qpos), axis=-1)
                 & jnp.all(jnp.isfinite(record.tau), axis=-1))
    fell = (record.base_pos[:, 2] < fall_height) | (record.base_up < jnp.cos(fall_tilt)) \
        | diverged
    # Whether an earlier step fell: a scan, as the rollout's own loop was, not a cumsum,
    # which XLA fuses into the metrics' sums (changing their float rounding).
    fell_before = jax.lax.scan(lambda f, x: (f | x, f), jnp.zeros((), bool), fell)[1]
    return RolloutLog(
        t=record.t, base_pos=record.base_pos, base_rpy=quat_to_rpy(record.base_quat),
        base_vel=(record.base_pos - prev) / dt, q=record.q, qd=record.qd, q_des=record.q_des,
        tau=record.tau, tau_raw=record.tau_raw, feet_pos=record.feet_pos,
        contacts=record.feet_pos[..., 2] - foot_radius < contact_threshold,
        qpos=record.qpos, valid=~(fell_before | diverged))


_LOGGED_VALUES = ("base_pos", "base_rpy", "base_vel", "q", "qd", "q_des", "tau", "tau_raw",
                  "feet_pos")


def _finite_log(log: RolloutLog) -> RolloutLog:
    """``log`` with its non-finite values set to 0. They occur only in the steps of a
    diverged simulation, which are not valid; the metrics mask invalid steps by
    multiplying, which a NaN would survive. Finite values are returned as they are."""
    return log._replace(**{name: jnp.where(jnp.isfinite(v), v, jnp.zeros_like(v))
                           for name in _LOGGED_VALUES for v in (getattr(log, name),)})


def rollout_metrics(log: RolloutLog, base0, *, dt, warmup, total_mass, z_base, height_offset,
                    foot_radius, limits) -> dict:
    """Scalar summary metrics of one rollout (only steps before a fall count).

    Args:
      log: the rollout's log; its length T is the horizon.
      base0: the base position before the first step ``(3,)``.
      dt: control time step, s.
      warmup: gait time excluded from the speed, energy and stability metrics, s.
      total_mass: kg.
      z_base, height_offset: the gait's target base height is ``z_base +
        height_offset``, m (:meth:`Simulator.target_base_height`).
      foot_radius: ``(4,)`` m.
      limits: joint torque limits ``(J,)``, N m.

    Returns:
      Dict with ``mean_forward_velocity`` (m/s), ``distance`` (m),
      ``energy`` (J, sum |tau qdot| dt), ``cost_of_transport`` (E / (m g d)),
      ``base_height_error`` (RMS, m), ``roll_rms``/``pitch_rms`` (rad),
      ``foot_slip`` (mean horizontal speed of feet in contact, m/s),
      ``foot_clearance`` (mean per-leg peak foot height, m),
      ``torque_saturation`` (fraction of joint-steps at the limit),
      ``max_torque_fraction`` (max |tau| / limit), ``fell`` (0/1),
      ``fall_risk`` (smooth fall surrogate, >= 0, +1 if fallen),
      ``fall_time`` (s; the duration if no fall), ``lateral_drift`` (m),
      ``yaw_drift`` (rad), ``valid_time`` (s).
    """
    log = _finite_log(log)
    alive = log.valid.astype(log.base_pos.dtype)
    valid = alive * (log.t > warmup + 0.5 * dt)
    n_valid = jnp.maximum(jnp.sum(valid), 1.0)
    prev = jnp.concatenate([base0[None], log.base_pos[:-1]], axis=0)
    step = log.base_pos - prev
    distance = jnp.sum(valid * step[:, 0])
    lateral = jnp.sum(valid * step[:, 1])
    valid_time = n_valid * dt
    power = jnp.sum(jnp.abs(log.tau * log.qd), axis=-1)
    energy = jnp.sum(valid * power) * dt
    weight = total_mass * GRAVITY
    cot = energy / (weight * jnp.maximum(jnp.abs(distance), 1e-2))
    mean = lambda x: jnp.sum(valid * x) / n_valid  # noqa: E731
    # The target height z_base + height_offset is formed anew at each use: XLA turns a
    # division by a scalar with no other use into a multiply by its reciprocal, and
    # the metrics keep the float rounding they had when every use called
    # Simulator.target_base_height.
    height_err = log.base_pos[:, 2] - (z_base + height_offset)
    feet_prev = jnp.concatenate([log.feet_pos[:1], log.feet_pos[:-1]], axis=0)
    foot_speed = kinematics.safe_norm((log.feet_pos - feet_prev)[..., :2]) / dt
    in_contact = log.contacts.astype(valid.dtype) * valid[:, None]
    slip = jnp.sum(in_contact * foot_speed) / jnp.maximum(jnp.sum(in_contact), 1.0)
    foot_height = log.feet_pos[..., 2] - foot_radius
    clearance = jnp.mean(jnp.max(jnp.where(log.valid[:, None], foot_height, -jnp.inf), axis=0))
    limits = jnp.asarray(limits, log.tau.dtype)
    saturated = (jnp.abs(log.tau_raw) >= limits).astype(valid.dtype)
    fell = 1.0 - log.valid[-1].astype(valid.dtype)
    fallen_steps = jnp.sum(1.0 - alive)
    # Smooth fall surrogate: grows as the base sinks towards the fall height or
    # tilts, so its gradient warns before the (flat, 0/1) fall flag flips.
    height_ratio = log.base_pos[:, 2] / (z_base + height_offset)
    upright = jnp.cos(log.base_rpy[:, 0]) * jnp.cos(log.base_rpy[:, 1])
    risk = jax.nn.softplus((0.8 - height_ratio) / 0.05) + jax.nn.softplus(
        (jnp.cos(0.5) - upright) / 0.02)
    fall_risk = jnp.sum(alive * risk) / jnp.maximum(jnp.sum(alive), 1.0) + fell
    return {
        "mean_forward_velocity": distance / valid_time,
        "distance": distance,
        "energy": energy,
        "cost_of_transport": cot,
        "base_height_error": jnp.sqrt(mean(height_err**2) + 1e-12),
        "roll_rms": jnp.sqrt(mean(log.base_rpy[:, 0] ** 2) + 1e-12),
        "pitch_rms": jnp.sqrt(mean(log.base_rpy[:, 1] ** 2) + 1e-12),
        "foot_slip": slip,
        "foot_clearance": jnp.where(jnp.isfinite(clearance), clearance, 0.0),
        "torque_saturation": mean(jnp.mean(saturated, axis=-1)),
        "max_torque_fraction": jnp.max(jnp.where(log.valid[:, None], jnp.abs(log.tau) / limits, 0.0)),
        "fell": fell,
        "fall_risk": fall_risk,
        "fall_time": (log.t.shape[0] - fallen_steps) * dt,
        "lateral_drift": lateral,
        "yaw_drift": jnp.sum(valid * log.base_rpy[:, 2]) / n_valid,
        "valid_time": valid_time,
    }


METRIC_NAMES = (
    "mean_forward_velocity", "distance", "energy", "cost_of_transport", "base_height_error",
    "roll_rms", "pitch_rms", "foot_slip", "foot_clearance", "torque_saturation",
    "max_torque_fraction", "fell", "fall_risk", "fall_time", "lateral_drift", "yaw_drift", "valid_time",
)


def metrics_to_python(metrics: dict) -> dict:
    """Convert a (possibly batched) metrics dict to plain floats / lists for JSON."""
    out = {}
    for k, v in metrics.items():
        arr = np.asarray(v)
        out[k] = float(arr) if arr.ndim == 0 else arr.tolist()
    return out
