"""Gait planner: ``GaitParams`` pytree + time -> foot targets -> joint targets.

Everything here is written for ONE parameter set and ONE time and is pure, so
``jax.vmap`` over parameter sets and/or times and ``jax.jit`` compose freely::

    params = GaitParams.from_gait("trot")
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (4096,) + x.shape), params)
    f = jax.jit(jax.vmap(jax.vmap(foot_targets, (None, 0)), (0, None)))
    f(batch, jnp.linspace(0, 2, 200))   # (4096, 200, 4, 2)

Static structure (swing curve type, leg geometry) is kept out of the pytree and
passed as hashable arguments; numeric parameters are traced.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import fastmath, gaits, kinematics, swing
from quad_jax.gait.phase import in_stance, leg_phase, leg_phases

SWING_TYPES = gaits.SWING_TYPES


class GaitParams(NamedTuple):
    """Numeric gait parameters (a pytree; every leaf may be traced/optimised).

    Attributes:
      step_time: gait period T, s.
      step_length: stride length L of the foot relative to the hip, m.
      step_height: swing lift h, m (Bezier lift is in units of h).
      z_base: stance foot depth below the hip, m.
      duty: stance fraction of the period, in (0, 1).
      offsets: per-leg phase offsets (FR, FL, RR, RL), shape ``(4,)``.
      swing_controls: interior Bezier control points (x in step lengths, lift in
        step heights), ``(N - 4, 2)`` shared by the four legs or ``(4, N - 4, 2)``
        one polygon per leg (FR, FL, RR, RL); unused by the sine swing.
      penetration: extra stance depth at mid-stance, m.
      axial_support: lean of the stance legs' weight feed-forward force: 0 pushes
        straight down, 1 along the hip-foot line (no hip torque); its vertical part
        is the leg's weight share either way (see ``Simulator.weight_feedforward``).
      stance_stiffness: multiplier of the robot's PD ``Kp`` on planned-stance legs
        (1 = the robot's gains; swing legs always keep them).
      stance_damping: multiplier of the robot's PD ``Kd`` on planned-stance legs.
    """

    step_time: jax.Array
    step_length: jax.Array
    step_height: jax.Array
    z_base: jax.Array
    duty: jax.Array
    offsets: jax.Array
    swing_controls: jax.Array
    penetration: jax.Array
    axial_support: jax.Array
    stance_stiffness: jax.Array
    stance_damping: jax.Array

    @classmethod
    def create(cls, step_time=1.0, step_length=0.06, step_height=0.05, z_base=0.45,
               duty=0.5, offsets=(0.0, 0.5, 0.5, 0.0), swing_controls=None,
               penetration=0.0, axial_support=0.0, stance_stiffness=1.0, stance_damping=1.0,
               num_control_points=swing.DEFAULT_NUM_CONTROL_POINTS, dtype=None) -> "GaitParams":
        """Build parameters from Python numbers (defaults: the tutorial's trot).

        Raises:
          ValueError: if ``offsets`` or ``swing_controls`` have the wrong shape.
        """
        dtype = dtype or jnp.result_type(float)
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (gaits.NUM_LEGS,):
            raise ValueError(f"offsets must have shape (4,) (FR, FL, RR, RL), got {offsets.shape}")
        if swing_controls is None:
            swing_controls = swing.default_bezier_controls(num_control_points)
        swing_controls = np.asarray(swing_controls, dtype=float)
        check_swing_controls_shape(swing_controls.shape)
        as_array = lambda v: jnp.asarray(v, dtype=dtype)  # noqa: E731
        return cls(as_array(step_time), as_array(step_length), as_array(step_height),
                   as_array(z_base), as_array(duty), as_array(offsets),
                   as_array(swing_controls), as_array(penetration), as_array(axial_support),
                   as_array(stance_stiffness), as_array(stance_damping))

    @classmethod
    def from_gait(cls, name: str, **overrides) -> "GaitParams":
        """Parameters for a named gait (offsets and duty from :data:`gaits.GAITS`)."""
        pattern = gaits.get_gait(name)
        kwargs = dict(offsets=pattern.offsets, duty=pattern.duty)
        kwargs.update(overrides)
        return cls.create(**kwargs)


def check_swing_controls_shape(shape) -> None:
    """Raise ``ValueError`` unless ``shape`` is ``(N - 4, 2)`` or ``(4, N - 4, 2)``, N >= 5."""
    shape = tuple(shape)
    shared = len(shape) == 2
    per_leg = len(shape) == 3 and shape[0] == gaits.NUM_LEGS
    if not (shared or per_leg) or shape[-1] != 2 or shape[-2] < 1:
        raise ValueError(
            "swing_controls must have shape (N - 4, 2) (shared by the legs) or "
            f"(4, N - 4, 2) (one polygon per leg FR, FL, RR, RL) with N >= 5 control points, "
            f"got {shape}")


def swing_is_per_leg(params: GaitParams) -> bool:
    """Whether ``params`` hold one swing control polygon per leg (``(4, N - 4, 2)``)."""
    return jnp.ndim(params.swing_controls) == 3


def per_leg_swing(params: GaitParams) -> GaitParams:
    """``params`` with one swing polygon per leg: a shared polygon copied to all four."""
    if swing_is_per_leg(params):
        return params
    controls = jnp.asarray(params.swing_controls)
    return params._replace(swing_controls=jnp.broadcast_to(
        controls, (gaits.NUM_LEGS,) + controls.shape))


def leg_params(params: GaitParams, leg: int) -> GaitParams:
    """The parameters leg ``leg`` (0 FR, 1 FL, 2 RR, 3 RL) runs: its own swing polygon."""
    if swing_is_per_leg(params):
        return params._replace(swing_controls=params.swing_controls[leg])
    return params


def _leg_axes(params: GaitParams) -> GaitParams:
    """``vmap`` axes of ``params`` over the four legs: the per-leg swing polygons' leading
    axis, every other field (and a shared polygon) unmapped."""
    axes = GaitParams(*(None,) * len(GaitParams._fields))
    return axes._replace(swing_controls=0) if swing_is_per_leg(params) else axes


PerLeg = float | tuple  # one value for the four legs, or one per leg (FR, FL, RR, RL)


@dataclasses.dataclass(frozen=True)
class LegGeometry:
    """Static leg geometry: one value shared by the four legs, or one per leg.

    Attributes:
      l1: thigh length, m (or four, FR, FL, RR, RL).
      l2: shank/calf length, m (or four).
      abduction_offset: lateral thigh offset of a 3-DOF leg, m, positive outwards (or
        four); ``None`` for the planar 2-DOF leg.
      pitch_axis: per-leg pitch convention (-1 tutorial, +1 Go1-style).
      knee_sign: per-leg knee bend direction (-1: knee angle negative).
      joint_sign, joint_offset: per joint (FR, FL, RR, RL), how the robot's joint angles
        follow from the leg model's, ``q = joint_sign * q_model + joint_offset``
        (:mod:`quad_jax.robot.leg_mapping`); empty: ``q = q_model``.
      depth_offset: per leg, how much deeper than ``GaitParams.z_base`` the leg's stance
        foot sits below its hip, m (hips at different heights, or a nominal stance that
        differs by leg); empty: every leg at ``z_base``.

    Where the legs share a value it is folded into the compiled function as a constant;
    per-leg values are vmapped over the legs with the same structure.
    """

    l1: PerLeg = 0.25
    l2: PerLeg = 0.25
    abduction_offset: PerLeg | None = None
    pitch_axis: tuple = (-1, -1, -1, -1)
    knee_sign: tuple = (-1, -1, -1, -1)
    joint_sign: tuple = ()
    joint_offset: tuple = ()
    depth_offset: tuple = ()

    def __post_init__(self):
        for name in ("l1", "l2", "abduction_offset", "depth_offset"):
            value = getattr(self, name)
            if isinstance(value, (tuple, list)) and len(value) not in (
                    (0, gaits.NUM_LEGS) if name == "depth_offset" else (gaits.NUM_LEGS,)):
                raise ValueError(f"LegGeometry.{name} must be one number or "
                                 f"{gaits.NUM_LEGS} (FR, FL, RR, RL), got {value!r}")

    @property
    def joints_per_leg(self) -> int:
        return 2 if self.abduction_offset is None else 3

    @property
    def maps_joints(self) -> bool:
        """Whether the robot's joint angles differ from the leg model's."""
        return any(s != 1 for s in self.joint_sign) or any(o != 0 for o in self.joint_offset)

    def per_leg(self, name: str) -> tuple[float, ...]:
        """Field ``name`` as four floats (FR, FL, RR, RL); ``abduction_offset`` None is 0."""
        value = getattr(self, name)
        if value is None or (name == "depth_offset" and not value):
            value = 0.0
        if isinstance(value, (tuple, list)):
            return tuple(float(v) for v in value)
        return (float(value),) * gaits.NUM_LEGS

    def side_offsets(self) -> tuple[float, ...]:
        """Signed lateral thigh offsets per leg (+ left, - right); 0 for planar legs."""
        return tuple(side * d for side, d in zip(gaits.LEG_SIDES, self.per_leg("abduction_offset")))

    def leg_constant(self, name: str, dtype):
        """Field ``name`` as a Python number where the legs share it, else a ``(4,)`` array."""
        return _per_leg(self.per_leg(name), dtype)[0]

    def _mapping(self, dtype):
        shape = (gaits.NUM_LEGS, self.joints_per_leg)
        return (jnp.asarray(self.joint_sign, dtype).reshape(shape),
                jnp.asarray(self.joint_offset, dtype).reshape(shape))

    def to_robot_joints(self, q_model):
        """Leg-model joint angles ``(4, J, ...)`` as the robot's joint angles."""
        if not self.maps_joints:
            return q_model
        sign, offset = self._mapping(q_model.dtype)
        extra = (None,) * (q_model.ndim - 2)
        return sign[(...,) + extra] * q_model + offset[(...,) + extra]

    def to_model_joints(self, q_robot):
        """The robot's joint angles ``(4, J)`` as leg-model angles (inverse of
        :meth:`to_robot_joints`; the signs are +-1)."""
        if not self.maps_joints:
            return q_robot
        sign, offset = self._mapping(q_robot.dtype)
        return sign * (q_robot - offset)


def _check_swing(swing_type: str) -> None:
    if swing_type not in SWING_TYPES:
        raise ValueError(f"unknown swing type {swing_type!r}; allowed: {', '.join(SWING_TYPES)}")


def leg_foot_target(params: GaitParams, phase, swing_type: str = "bezier"):
    """Sagittal foot target ``[x, z]`` of one leg at gait ``phase``.

    Args:
      params: gait parameters with ONE swing polygon ``(N - 4, 2)`` (the leg's own:
        :func:`leg_params`).
      phase: the leg's phase in [0, 1).
      swing_type: ``"sine"`` (the tutorial's) or ``"bezier"``.

    Returns:
      ``[x, z]`` in the hip frame (x forward, z down), m.

    Raises:
      ValueError: per-leg swing polygons ``(4, N - 4, 2)`` with the Bezier swing.
    """
    _check_swing(swing_type)
    if swing_type == "bezier" and swing_is_per_leg(params):
        raise ValueError("leg_foot_target takes one leg's swing polygon (N - 4, 2), got "
                         f"{jnp.shape(params.swing_controls)}: select it with leg_params")
    duty = params.duty
    stance = in_stance(phase, duty)
    # Progress through the current sub-phase with ONE reciprocal: the stance progress
    # ``phase / duty`` or the swing progress ``(phase - duty) / (1 - duty)``, selected
    # before dividing (the same values as two divisions and a select). Both curves
    # are evaluated at it and the active one is kept; with the sine swing both use
    # the same ``sin(pi s)``, which is computed once.
    s = jnp.where(stance, phase, phase - duty) * fastmath.reciprocal(
        jnp.where(stance, duty, jnp.maximum(1.0 - duty, 1e-6)))
    xs, zs = swing.stance_position(s, params.step_length, params.z_base, params.penetration)
    if swing_type == "sine":
        xw, zw = swing.sine_swing_position(s, params.step_length, params.step_height,
                                           params.z_base)
    else:
        xw, zw = swing.bezier_swing_position(s, params.swing_controls, params.step_length,
                                             params.step_height, params.z_base, duty,
                                             params.penetration)
    return jnp.stack([jnp.where(stance, xs, xw), jnp.where(stance, zs, zw)])


def foot_targets(params: GaitParams, t, swing_type: str = "bezier"):
    """Sagittal foot targets of all four legs at time ``t``.

    Args:
      params: gait parameters (one set).
      t: time, s (scalar).
      swing_type: ``"sine"`` or ``"bezier"``.

    Returns:
      Array ``(4, 2)`` of ``[x, z]`` per leg (FR, FL, RR, RL), hip frames; with
      per-leg swing polygons leg ``i`` follows polygon ``i``.
    """
    phases = leg_phases(t, params.step_time, params.offsets)
    return jax.vmap(leg_foot_target, in_axes=(_leg_axes(params), 0, None))(
        params, phases, swing_type)


def spatial_foot_targets(params: GaitParams, t, geometry: LegGeometry,
                         swing_type: str = "bezier"):
    """Foot targets ``(4, 3)`` as ``[x, y, z]`` in hip frames (y left, z down).

    The foot stays in the leg's sagittal plane, directly below the thigh
    (``y = +-abduction_offset``; 0 for planar legs), at the leg's stance depth.
    """
    xz = with_depth_offsets(foot_targets(params, t, swing_type), geometry)
    y = jnp.asarray(geometry.side_offsets(), dtype=xz.dtype)
    return jnp.stack([xz[:, 0], y, xz[:, 1]], axis=-1)


def with_depth_offsets(feet, geometry: LegGeometry):
    """Hip-frame foot targets ``(4, D)`` (z last) with each leg's stance depth offset added
    to z; unchanged where the geometry has none."""
    offsets = geometry.per_leg("depth_offset")
    if not any(offsets):
        return feet
    return feet.at[:, -1].add(jnp.asarray(offsets, feet.dtype))


def _per_leg(values, dtype):
    """A per-leg constant as a Python number if all legs share it, else a ``(4,)`` array."""
    values = tuple(float(v) for v in values)
    if all(v == values[0] for v in values):
        return values[0], None
    return jnp.asarray(values, dtype=dtype), 0


def _leg_ik(geometry: LegGeometry, dtype):
    """The safe IK of one leg as ``ik(foot, *leg_values)``, with the per-leg values (side
    offset for 3-DOF legs, lengths, pitch axis, knee direction) and their vmap axes: a
    value the legs share is a constant (axis None), others are ``(4,)`` arrays (axis 0)."""
    names = ("l1", "l2", "pitch_axis", "knee_sign")
    if geometry.abduction_offset is not None:
        values = [_per_leg(geometry.side_offsets(), dtype)]
    else:
        values = []
    values += [_per_leg(geometry.per_leg(n) if n in ("l1", "l2") else getattr(geometry, n),
                        dtype) for n in names]
    leg_values, axes = zip(*values)

    if geometry.abduction_offset is None:
        def planar_ik(foot, l1, l2, a, k):
            return kinematics.safe_inverse_kinematics(foot[0], foot[-1], l1, l2,
                                                      pitch_axis=a, knee_sign=k)

        return planar_ik, leg_values, axes

    def spatial_ik(foot, o, l1, l2, a, k):
        return kinematics.safe_spatial_inverse_kinematics(foot, l1, l2, o,
                                                          pitch_axis=a, knee_sign=k)

    return spatial_ik, leg_values, axes


def joints_from_feet(feet, geometry: LegGeometry):
    """Joint targets ``(4, J)`` for hip-frame foot targets ``(4, 2 | 3)``.

    The four legs share the static structure, so the IK runs ONCE, vectorised over the
    legs; the per-leg values (lengths, pitch axis, knee direction, side offset) are
    ``(4,)`` arrays, or constants folded in where all legs agree.
    """
    feet = jnp.asarray(feet)
    ik, signs, sign_axes = _leg_ik(geometry, feet.dtype)
    return jax.vmap(ik, (0,) + sign_axes)(feet, *signs)


def joint_targets(params: GaitParams, t, geometry: LegGeometry = LegGeometry(),
                  swing_type: str = "bezier"):
    """Joint targets of all legs at time ``t`` via the planner and safe IK.

    Args:
      params: gait parameters (one set).
      t: time, s (scalar).
      geometry: static leg geometry (default: the tutorial's planar leg).
      swing_type: ``"sine"`` or ``"bezier"``.

    Returns:
      Array ``(4, J)`` of the robot's joint angles, J = 2 (planar) or 3 (spatial legs).
    """
    if geometry.abduction_offset is None:
        feet = with_depth_offsets(foot_targets(params, t, swing_type), geometry)
    else:
        feet = spatial_foot_targets(params, t, geometry, swing_type)
    return geometry.to_robot_joints(joints_from_feet(feet, geometry))


def joint_target_series(params: GaitParams, times, geometry: LegGeometry = LegGeometry(),
                        swing_type: str = "bezier"):
    """Joint targets of every leg over a time grid, as per-leg time series.

    The same values as ``jax.vmap(joint_targets, (None, 0))(params, times)``,
    laid out as the tutorial's per-leg joint-angle series (time last). Each leg's
    foot target and IK are evaluated together, so that under ``jit`` XLA:CPU
    fuses the whole planner + IK into one loop that vectorises along time
    (``experiments/bench_kinematics.py`` measures both layouts). With per-leg swing
    polygons the legs' vmap maps over them (leg ``i`` follows polygon ``i``).

    Args:
      params: gait parameters (one set).
      times: times, s, shape ``(T,)``.
      geometry: static leg geometry.
      swing_type: ``"sine"`` or ``"bezier"``.

    Returns:
      Array ``(4, J, T)``: leg (FR, FL, RR, RL), joint, time.

    Raises:
      ValueError: if ``times`` is not 1-D.
    """
    _check_swing(swing_type)
    times = jnp.asarray(times)
    if times.ndim != 1:
        raise ValueError(f"times must be 1-D, shape (T,); got shape {times.shape}")
    dtype = params.step_time.dtype
    ik, signs, sign_axes = _leg_ik(geometry, dtype)

    depth, depth_axis = _per_leg(geometry.per_leg("depth_offset"), dtype)

    def leg_joints(leg, phase, leg_depth, *leg_values):
        x, z = leg_foot_target(leg, phase, swing_type)
        if any(geometry.per_leg("depth_offset")):
            z = z + leg_depth
        if geometry.abduction_offset is None:
            foot = jnp.stack([x, z])
        else:  # the foot stays below the thigh: y = the leg's side offset
            foot = jnp.stack([x, leg_values[0] + jnp.zeros_like(x), z])
        q = ik(foot, *leg_values)
        return tuple(q[j] for j in range(geometry.joints_per_leg))

    def at_time(t):
        phases = leg_phases(t, params.step_time, params.offsets)
        return jax.vmap(leg_joints, (_leg_axes(params), 0, depth_axis) + sign_axes)(
            params, phases, depth, *signs)

    columns = jax.vmap(at_time, out_axes=-1)(times.astype(dtype))  # J arrays (4, T)
    return geometry.to_robot_joints(jnp.stack(columns, axis=1))


def joint_targets_and_velocities(params: GaitParams, t, geometry: LegGeometry = LegGeometry(),
                                 swing_type: str = "bezier"):
    """Joint targets and their time derivatives (for the PD's velocity term)."""
    t = jnp.asarray(t, dtype=params.step_time.dtype)
    return jax.jvp(lambda tt: joint_targets(params, tt, geometry, swing_type),
                   (t,), (jnp.ones_like(t),))


class TrotGaitPlanner:
    """The tutorial's planner, with the same constructor, methods and numbers.

    Backed by the JAX functions above with the sine swing and duty 0.5.
    """

    def __init__(self, step_time: float = 1.0, step_length: float = 0.06,
                 step_height: float = 0.05, z_base: float = 0.45):
        self.step_time = step_time
        self.step_length = step_length
        self.step_height = step_height
        self.z_base = z_base
        self.phase_offset = np.array(gaits.GAITS["trot"].offsets)

    @property
    def params(self) -> GaitParams:
        """The equivalent :class:`GaitParams` (use with ``swing_type="sine"``)."""
        return GaitParams.create(self.step_time, self.step_length, self.step_height,
                                 self.z_base, 0.5, tuple(self.phase_offset))

    def get_phase(self, leg_id: int, t: float) -> float:
        """Phase of leg ``leg_id`` at time ``t``, in [0, 1)."""
        return float(leg_phase(t, self.step_time, self.phase_offset[leg_id]))

    def stance_foot_position(self, phase: float):
        """Stance foot ``(x, z)``: x from +L/2 to -L/2 at z = z_base."""
        x, z = swing.stance_position(phase * 2.0, self.step_length, self.z_base)
        return float(x), float(z)

    def swing_foot_position(self, phase: float):
        """Swing foot ``(x, z)``: x from -L/2 to +L/2, lifted by ``h sin(pi s)``."""
        x, z = swing.sine_swing_position((phase - 0.5) * 2.0, self.step_length,
                                         self.step_height, self.z_base)
        return float(x), float(z)

    def get_foot_target(self, leg_id: int, t: float):
        """Desired foot ``(x, z)`` of leg ``leg_id`` at time ``t`` (x forward, z down)."""
        phase = self.get_phase(leg_id, t)
        if phase < 0.5:
            return self.stance_foot_position(phase)
        return self.swing_foot_position(phase)
