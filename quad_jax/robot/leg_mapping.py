"""Each leg's model, derived from the MJCF, and its check against MuJoCo's kinematics.

The planner and the IK (:mod:`quad_jax.gait.kinematics`) use one leg model: abduction about
the body's +x axis at the hip, then a planar pitch/knee chain of lengths ``l1`` and
``l2`` at a lateral offset ``d`` from the abduction axis; the zero pose is the leg
hanging straight down, the pitch convention is ``pitch_axis`` and the knee angle is
relative to the thigh. A MuJoCo leg maps onto it joint by joint::

    q_mujoco = sign * q_model + offset

:func:`derive_leg` reads the hip position, ``l1``, ``l2``, ``d``, the pitch convention and
each joint's sign and offset from the model in its zero pose (every leg joint at 0): a
knee that hinges about the opposite axis to the pitch joint gets sign -1, a thigh that is
not vertical in the zero pose gets an offset. :func:`check_forward_kinematics` then
compares the leg model's forward kinematics with MuJoCo's at poses across each joint's
range; a difference beyond :data:`FK_TOLERANCE` means the leg has a feature the model
does not describe, and is an error that says where the feet differ.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Callable, Optional

import jax
import mujoco
import numpy as np

from quad_jax.gait import kinematics

__all__ = ["FK_TOLERANCE", "LegModel", "Kinematics", "derive_leg", "check_forward_kinematics"]

FK_TOLERANCE = 0.002  # m: largest foot-position difference, leg model vs MuJoCo FK
AXIS_TOLERANCE = 0.05  # an axis component within this of 1 counts as aligned
NUM_CHECK_POSES = 24  # random poses of the FK check (besides the zero and nominal poses)
UNLIMITED_SPAN = 1.0  # rad either side of the nominal angle sampled for unlimited joints

Error = Callable[[str, str], Exception]  # (field, message) -> the exception to raise


@dataclasses.dataclass(frozen=True)
class LegModel:
    """One leg as the planner and IK see it.

    Attributes:
      hip_position: the hip (base frame, m): the point of the abduction axis at the
        pitch joint (3-joint legs) or a point of the pitch joint's axis (2-joint legs: its
        anchor, or the spec's hip_position).
      pitch_axis: +1 when the pitch joint hinges about +y, -1 about -y.
      l1, l2: thigh (pitch joint -> knee joint) and shank (knee joint -> foot centre)
        lengths in the leg's sagittal plane, m.
      lateral_offset: the foot's signed distance from the abduction axis along the pitch
        axis direction (+ left), m; 0 for 2-joint legs.
      joint_sign, joint_offset: per joint, ``q_mujoco = sign * q_model + offset``.
    """

    hip_position: tuple[float, float, float]
    pitch_axis: int
    l1: float
    l2: float
    lateral_offset: float
    joint_sign: tuple[int, ...]
    joint_offset: tuple[float, ...]

    def to_model(self, q_mujoco: np.ndarray) -> np.ndarray:
        """MuJoCo joint angles ``(..., J)`` as leg-model angles."""
        sign, offset = np.asarray(self.joint_sign), np.asarray(self.joint_offset)
        return sign * (np.asarray(q_mujoco) - offset)

    def to_robot(self, q_model: np.ndarray) -> np.ndarray:
        """Leg-model joint angles ``(..., J)`` as MuJoCo angles."""
        return np.asarray(self.joint_sign) * np.asarray(q_model) + np.asarray(self.joint_offset)

    def foot(self, q_mujoco: np.ndarray) -> np.ndarray:
        """The foot centre in the hip frame (x forward, y left, z down) for MuJoCo joint
        angles ``(P, J)``; ``(P, 3)``, with y = 0 for 2-joint legs."""
        q = self.to_model(np.atleast_2d(q_mujoco))
        if q.shape[-1] == 2:
            xz = jax.vmap(kinematics.forward_kinematics, (0, 0, None, None, None))(
                q[:, 0], q[:, 1], self.l1, self.l2, self.pitch_axis)
            xz = np.asarray(xz)
            return np.stack([xz[:, 0], np.zeros(len(q)), xz[:, 1]], axis=-1)
        fk = jax.vmap(kinematics.spatial_forward_kinematics, (0, None, None, None, None))
        return np.asarray(fk(q, self.l1, self.l2, self.lateral_offset, self.pitch_axis))


class Kinematics:
    """MuJoCo forward kinematics in the base frame, with the base upright at the origin.

    :meth:`at` poses the model: qpos0, a free base at the origin and upright, the leg
    joints (at their qpos addresses ``qadr``) at the given angles. The other methods
    read the result in the base frame.
    """

    def __init__(self, m: mujoco.MjModel, base_body: int, free_base_qpos: Optional[tuple],
                 qadr: list[int]):
        self.m = m
        self.d = mujoco.MjData(m)
        self.base_body = base_body
        self.free_base_qpos = free_base_qpos
        self.qadr = qadr

    def at(self, qj) -> None:
        """Pose the model with the leg joints at ``qj`` (spec order) and run kinematics."""
        d = self.d
        d.qpos[:] = self.m.qpos0
        if self.free_base_qpos is not None:
            d.qpos[list(self.free_base_qpos)] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[self.qadr] = qj
        mujoco.mj_kinematics(self.m, d)

    def _rotation(self) -> np.ndarray:
        return self.d.xmat[self.base_body].reshape(3, 3)

    def to_base(self, p: np.ndarray) -> np.ndarray:
        """A world point in the base frame."""
        return self._rotation().T @ (p - self.d.xpos[self.base_body])

    def axis(self, jid: int) -> np.ndarray:
        """A joint's axis in the base frame."""
        return self._rotation().T @ self.d.xaxis[jid]

    def anchor(self, jid: int) -> np.ndarray:
        """A joint's anchor in the base frame."""
        return self.to_base(self.d.xanchor[jid])

    def geom(self, gid: int) -> np.ndarray:
        """A geom's centre in the base frame."""
        return self.to_base(self.d.geom_xpos[gid])


class LegJoints(typing.NamedTuple):
    """What :func:`derive_leg` needs to know about one leg."""

    name: str  # FR, FL, RR, RL
    joint_ids: tuple[int, ...]  # [abduction,] pitch, knee
    joint_names: tuple[str, ...]
    foot_geom: int
    hip_position: Optional[tuple[float, ...]]  # the spec's, if given
    pitch_axis: Optional[int]  # the spec's, if given


def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2 * math.pi) - math.pi)


def _sign(value: float) -> int:
    return 1 if value >= 0 else -1


def _aligned(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether unit vectors ``a`` and ``b`` are parallel or anti-parallel."""
    return abs(abs(float(a @ b)) - 1.0) <= AXIS_TOLERANCE


def derive_leg(kin: Kinematics, leg: LegJoints, err: Error) -> LegModel:
    """The leg model of one leg, read from the MJCF in its zero pose.

    Raises (via ``err``): joint axes the model cannot describe (a first joint of a
    3-joint leg not about the body x axis, a knee not parallel to the pitch joint, a
    pitch joint not about the body y axis), a pitch joint off the abduction axis in
    height, or a spec ``hip_position`` / ``pitch_axis`` that contradicts the MJCF.
    """
    field = f"legs.{leg.name}.joints"
    jids, names = leg.joint_ids, leg.joint_names
    kin.at(np.zeros(len(kin.qadr)))
    axes = [kin.axis(j) for j in jids]
    anchors = [kin.anchor(j) for j in jids]
    pitch_ax, knee_ax = axes[-2], axes[-1]
    if not _aligned(pitch_ax, knee_ax):
        raise err(field, f"knee joint {names[-1]!r} (axis {np.round(knee_ax, 3).tolist()}) "
                         f"must hinge parallel to pitch joint {names[-2]!r} (axis "
                         f"{np.round(pitch_ax, 3).tolist()}), in either direction")
    if abs(pitch_ax[1]) < math.cos(math.radians(30)):
        raise err(field, f"pitch joint {names[-2]!r} must hinge about the body y axis (within "
                         f"30 deg) in the zero pose; its axis is {np.round(pitch_ax, 3).tolist()}")
    pitch_axis = _sign(pitch_ax[1])
    if leg.pitch_axis is not None and leg.pitch_axis != pitch_axis:
        raise err(f"legs.{leg.name}.pitch_axis",
                  f"value {leg.pitch_axis} contradicts the MJCF: joint {names[-2]!r} hinges "
                  f"about {'+' if pitch_axis > 0 else '-'}y, i.e. pitch_axis {pitch_axis}")
    side_axis = pitch_ax * pitch_axis  # the pitch axis, pointing left
    knee_sign = _sign(float(pitch_ax @ knee_ax))
    if len(jids) == 3:
        abd_ax = axes[0]
        if abs(abs(abd_ax[0]) - 1.0) > AXIS_TOLERANCE:
            raise err(field, f"first joint {names[0]!r} of a 3-joint leg must be the abduction "
                             f"joint about the body x axis; its axis is "
                             f"{np.round(abd_ax, 3).tolist()}")
        hip = _abduction_hip(anchors[0], abd_ax, anchors[-2], leg, err)
        tilt = math.atan2(side_axis[2], side_axis[1])  # the zero pose's abduction angle
        signs, leg_zero = [_sign(abd_ax[0]), 1, knee_sign], [tilt]
    else:
        hip = _planar_hip(anchors[-2], pitch_ax, leg, err)
        tilt, signs, leg_zero = 0.0, [1, knee_sign], []
    to_hip = _hip_frame(tilt)
    pitch_joint = to_hip(anchors[-2] - hip)
    if len(jids) == 3 and abs(pitch_joint[2]) > FK_TOLERANCE:
        raise err(field, f"pitch joint {names[-2]!r} lies {pitch_joint[2]:+.4f} m below the "
                         f"abduction axis of {names[0]!r} (the leg model puts it on that axis)")
    thigh = to_hip(anchors[-1] - anchors[-2])
    shank = to_hip(kin.geom(leg.foot_geom) - anchors[-1])
    lateral = float(to_hip(kin.geom(leg.foot_geom) - hip)[1]) if len(jids) == 3 else 0.0
    thigh_angle = math.atan2(-pitch_axis * thigh[0], thigh[2])
    shank_angle = math.atan2(-pitch_axis * shank[0], shank[2])
    leg_zero += [thigh_angle, _wrap(shank_angle - thigh_angle)]
    return LegModel(
        hip_position=tuple(float(v) for v in hip),
        pitch_axis=pitch_axis,
        l1=float(math.hypot(thigh[0], thigh[2])),
        l2=float(math.hypot(shank[0], shank[2])),
        lateral_offset=lateral,
        joint_sign=tuple(signs),
        joint_offset=tuple(_wrap(-s * q) + 0.0 for s, q in zip(signs, leg_zero)),
    )


def _hip_frame(tilt: float) -> Callable[[np.ndarray], np.ndarray]:
    """Base-frame vectors in the hip frame of a leg whose zero pose is abducted by
    ``tilt``: x forward, y along the pitch axis (left), z down."""
    c, s = math.cos(tilt), math.sin(tilt)

    def to_hip(v: np.ndarray) -> np.ndarray:
        y, z_up = c * v[1] + s * v[2], -s * v[1] + c * v[2]
        return np.array([v[0], y, -z_up])

    return to_hip


def _abduction_hip(abd_anchor, abd_axis, pitch_anchor, leg: LegJoints, err: Error) -> np.ndarray:
    """The point of the abduction axis at the pitch joint, or the spec's hip_position
    (which must lie on that axis)."""
    e = abd_axis / np.linalg.norm(abd_axis)
    derived = abd_anchor + float((pitch_anchor - abd_anchor) @ e) * e
    hip = _spec_hip(derived, e, leg, err, f"the abduction axis of {leg.joint_names[0]!r}")
    if np.linalg.norm(hip - derived) > FK_TOLERANCE:  # slid along the axis
        raise err(f"legs.{leg.name}.hip_position",
                  f"value {list(leg.hip_position)} is {np.linalg.norm(hip - derived):.4f} m "
                  f"along the abduction axis from {np.round(derived, 5).tolist()}, the point "
                  f"of that axis at pitch joint {leg.joint_names[-2]!r}")
    return hip


def _planar_hip(pitch_anchor, pitch_axis, leg: LegJoints, err: Error) -> np.ndarray:
    """The pitch joint's anchor, or the spec's hip_position (on the pitch axis)."""
    e = pitch_axis / np.linalg.norm(pitch_axis)
    return _spec_hip(pitch_anchor, e, leg, err, f"the axis of {leg.joint_names[-2]!r}")


def _spec_hip(derived, axis, leg: LegJoints, err: Error, what: str) -> np.ndarray:
    if leg.hip_position is None:
        return derived
    field = f"legs.{leg.name}.hip_position"
    if len(leg.hip_position) != 3:
        raise err(field, f"expected [x, y, z], got {list(leg.hip_position)}")
    hp = np.asarray(leg.hip_position, dtype=float)
    off = (hp - derived) - float((hp - derived) @ axis) * axis
    if np.linalg.norm(off) > FK_TOLERANCE:
        raise err(field, f"value {list(leg.hip_position)} is not on {what} (through "
                         f"{np.round(derived, 5).tolist()}, direction "
                         f"{np.round(axis, 3).tolist()}); it is {np.linalg.norm(off):.4f} m off")
    return hp


def check_poses(q_nominal: np.ndarray, ranges: list[tuple[float, float]]) -> np.ndarray:
    """The FK check's poses ``(P, J)``: zero, nominal and random angles within each
    joint's range (nominal +- :data:`UNLIMITED_SPAN` for unlimited joints). Fixed seed."""
    rng = np.random.default_rng(0)
    lo = np.array([r[0] if math.isfinite(r[0]) else q - UNLIMITED_SPAN
                   for r, q in zip(ranges, q_nominal)])
    hi = np.array([r[1] if math.isfinite(r[1]) else q + UNLIMITED_SPAN
                   for r, q in zip(ranges, q_nominal)])
    zero = np.clip(np.zeros_like(lo), lo, hi)
    random = rng.uniform(lo, hi, size=(NUM_CHECK_POSES, len(lo)))
    return np.vstack([zero, np.asarray(q_nominal), random])


def check_forward_kinematics(kin: Kinematics, legs: list[LegJoints], models: list[LegModel],
                             poses: np.ndarray, err: Error) -> float:
    """The largest foot-position difference between each leg model and MuJoCo's forward
    kinematics over ``poses`` (all legs posed at once); an error beyond FK_TOLERANCE.

    Returns:
      The largest difference, m.
    """
    jpl = len(legs[0].joint_ids)
    mujoco_feet = np.zeros((len(poses), len(legs), 3))
    for p, q in enumerate(poses):
        kin.at(q)
        for i, leg in enumerate(legs):
            v = kin.geom(leg.foot_geom) - np.asarray(models[i].hip_position)
            mujoco_feet[p, i] = [v[0], v[1], -v[2]]
    worst = 0.0
    for i, (leg, model) in enumerate(zip(legs, models)):
        q_leg = poses[:, i * jpl:(i + 1) * jpl]
        ours = model.foot(q_leg).astype(float)
        theirs = mujoco_feet[:, i].copy()
        if jpl == 2:
            theirs[:, 1] = 0.0  # a planar leg's model says nothing about y
        gap = np.linalg.norm(ours - theirs, axis=-1)
        p = int(np.argmax(gap))
        worst = max(worst, float(gap[p]))
        if gap[p] > FK_TOLERANCE:
            raise err(f"legs.{leg.name}",
                      f"the leg model (l1 {model.l1:.4f}, l2 {model.l2:.4f}, lateral offset "
                      f"{model.lateral_offset:+.4f} m, joint signs {list(model.joint_sign)}, "
                      f"zero offsets {np.round(model.joint_offset, 4).tolist()} rad) disagrees "
                      f"with MuJoCo's forward kinematics by {gap[p]:.4f} m (tolerance "
                      f"{FK_TOLERANCE} m) at joint angles {np.round(q_leg[p], 3).tolist()}: "
                      f"MuJoCo puts the foot at {np.round(theirs[p], 4).tolist()}, the model at "
                      f"{np.round(ours[p], 4).tolist()} (hip frame, x forward, y left, z down)")
    return worst
