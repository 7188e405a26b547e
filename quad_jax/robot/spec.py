"""A robot spec's schema (the YAML keys) and the loaded robot's description.

``_SpecModel`` is the strict pydantic schema of a robot spec file (every key is listed in
``docs/robots.md``); :class:`RobotSpec` is the static, hashable description that loading
resolves it into, and :class:`Robot` adds the converted MuJoCo model and its indices.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal, Optional, Union

import mujoco
from pydantic import BaseModel, ConfigDict

from quad_jax.gait.planner import LegGeometry
from quad_jax.robot import gains

WALKING_FROUDE = 0.23  # v^2 / (g h) of the suggested commanded speed (planar: 1.0 m/s)


# --------------------------------------------------------------------------------------
# YAML schema (pydantic 2, strict, unknown keys forbidden)
# --------------------------------------------------------------------------------------

Number = float  # strict float accepts ints but not strings/bools
NumOrList = Union[Number, list[Number]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class _LegModel(_Strict):
    joints: list[str]
    foot_geom: Optional[str] = None
    foot_body: Optional[str] = None
    foot_site: Optional[str] = None
    hip_position: Optional[list[Number]] = None
    pitch_axis: Optional[Literal[1, -1]] = None
    knee: Optional[Literal["forward", "backward"]] = None  # where the bent knee points


class _LegsModel(_Strict):
    FR: _LegModel
    FL: _LegModel
    RR: _LegModel
    RL: _LegModel


class _LegGeometryModel(_Strict):
    l1: Optional[NumOrList] = None
    l2: Optional[NumOrList] = None
    abduction_offset: Optional[NumOrList] = None


class _PDModel(_Strict):
    kp: NumOrList
    kd: NumOrList


class _NominalModel(_Strict):
    joint_angles: Optional[list[Number]] = None
    keyframe: Optional[str] = None
    z_base: Optional[Number] = None


class _SpecModel(_Strict):
    name: Optional[str] = None
    mjcf: str
    base_body: Optional[str] = None
    base_joints: Optional[Literal["planar", "free"]] = None
    legs: _LegsModel
    leg_geometry: Optional[_LegGeometryModel] = None
    pd_gains: Optional[_PDModel] = None
    torque_limits: Optional[NumOrList] = None
    nominal: Optional[_NominalModel] = None
    timestep: Optional[Number] = None
    prepare_for_mjx: bool = True
    keep_collisions: list[str] = []


# --------------------------------------------------------------------------------------
# Resolved spec and robot
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """Static, hashable description of a robot (usable as a static jit argument).

    Per-joint tuples are in spec joint order (FR, FL, RR, RL; within a leg
    [abduction,] pitch, knee). Angles in radians, lengths in metres, body frame x forward,
    y left, z up; hip-frame z (``nominal_z_base``) is positive DOWN.
    """

    name: str
    mjcf_path: Path
    base_body: str
    base_joints: str  # 'planar' | 'free'
    leg_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    joints_per_leg: int
    foot_geoms: tuple[str, ...]  # geom name, or "<body>:sphere" when chosen via foot_body
    foot_sites: Optional[tuple[str, ...]]
    hip_positions: tuple[tuple[float, float, float], ...]
    pitch_axis: tuple[int, ...]
    # Per leg (FR, FL, RR, RL): thigh and shank lengths, the abduction offset (outwards;
    # None for 2-joint legs) and how much deeper than nominal_z_base the leg's foot stands.
    l1: tuple[float, ...]
    l2: tuple[float, ...]
    abduction_offset: Optional[tuple[float, ...]]
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    torque_limits: tuple[float, ...]
    nominal_z_base: float
    nominal_joint_angles: tuple[float, ...]
    nominal_base_height: float
    timestep: float
    joint_ranges: tuple[tuple[float, float], ...]
    # Sign of the knee angle in the nominal pose, per leg (+1/-1): the IK branch that
    # matches the nominal stance (e.g. ANYmal's hind knees bend the other way).
    knee_sign: tuple[int, ...] = (-1, -1, -1, -1)
    # Per joint: q_mujoco = joint_sign * q_leg_model + joint_offset (quad_jax.robot.leg_mapping).
    joint_sign: tuple[int, ...] = ()
    joint_offset: tuple[float, ...] = ()
    depth_offsets: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def lateral_offsets(self) -> tuple[float, ...]:
        """Signed lateral offset d per leg (+ left, - right); 0 for 2-DOF legs."""
        if self.abduction_offset is None:
            return (0.0,) * 4
        return tuple(d if n in ("FL", "RL") else -d
                     for n, d in zip(self.leg_names, self.abduction_offset))

    @property
    def reach(self) -> tuple[float, float]:
        """``(inner, outer)`` radius of the workspace every leg reaches, m:
        ``max |l1 - l2|`` and ``min (l1 + l2)`` over the legs."""
        return (max(abs(a - b) for a, b in zip(self.l1, self.l2)),
                min(a + b for a, b in zip(self.l1, self.l2)))

    def leg_geometry(self) -> LegGeometry:
        """The planner's :class:`~quad_jax.gait.planner.LegGeometry` of these legs (a
        value all legs share is stated once)."""
        def shared(values):
            return None if values is None else (
                values[0] if len(set(values)) == 1 else tuple(values))

        return LegGeometry(shared(self.l1), shared(self.l2), shared(self.abduction_offset),
                           tuple(self.pitch_axis), tuple(self.knee_sign), tuple(self.joint_sign),
                           tuple(self.joint_offset),
                           self.depth_offsets if any(self.depth_offsets) else ())

    @property
    def walking_speed(self) -> float:
        """The suggested commanded speed, m/s: the Froude rule
        ``sqrt(WALKING_FROUDE g z_base)`` with the nominal hip height, rounded to 0.05."""
        return round(round(math.sqrt(WALKING_FROUDE * 9.81 * self.nominal_z_base) / 0.05) * 0.05, 2)

    def per_leg(self, values: tuple) -> tuple[tuple, ...]:
        """Split a per-joint tuple into 4 per-leg tuples."""
        j = self.joints_per_leg
        return tuple(tuple(values[i * j:(i + 1) * j]) for i in range(4))


@dataclasses.dataclass(frozen=True)
class Robot:
    """A loaded robot: the spec, the (converted) MjModel and resolved indices.

    ``mj_model`` is excluded from equality and hashing, so a Robot hashes by its spec and
    indices. All index tuples are in spec joint order (FR, FL, RR, RL).
    """

    spec: RobotSpec
    mj_model: mujoco.MjModel = dataclasses.field(compare=False, hash=False, repr=False)
    spec_path: Optional[Path]
    joint_ids: tuple[int, ...]
    qpos_joint_adr: tuple[int, ...]
    qvel_joint_adr: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    foot_geom_ids: tuple[int, ...]
    foot_site_ids: Optional[tuple[int, ...]]
    foot_radii: tuple[float, ...]
    base_body_id: int
    base_joint_names: tuple[str, ...]  # free: (root,); planar: (x slide, z slide, pitch)
    base_qpos_adr: tuple[int, ...]  # free: 7 (pos xyz, quat wxyz); planar: (x, z, pitch)
    base_qvel_adr: tuple[int, ...]  # free: 6 (lin xyz, ang xyz); planar: (x, z, pitch)
    imu_site_id: Optional[int]
    floor_geom_id: int
    nominal_qpos: tuple[float, ...]  # full qpos: nominal stance, feet just touching
    total_mass: float
    converted_actuators: tuple[str, ...]  # human-readable log of the conversions done
    prepared: tuple[str, ...]  # the changes made for MJX (quad_jax.robot.mjx_prepare), one line each
    notes: tuple[str, ...]  # non-fatal warnings (gains, uneven stance, ...)
    fk_error: float = 0.0  # largest foot difference, leg model vs MuJoCo FK, m
    suggested_kp: tuple[float, ...] = ()  # quad_jax.robot.gains.suggest_gains
    suggested_kd: tuple[float, ...] = ()
    stance_load: Optional[gains.StanceLoad] = dataclasses.field(
        default=None, compare=False, hash=False, repr=False)
    # The timestep is settled: the spec sets it, or the starting trot's check chose it
    # (quad_jax.opt.start_trot.with_stable_timestep).
    timestep_fixed: bool = False

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n_joints(self) -> int:
        return self.spec.n_joints

    def make_data(self) -> mujoco.MjData:
        """A native MjData reset to the nominal stance (feet just touching, zero velocity)."""
        data = mujoco.MjData(self.mj_model)
        data.qpos[:] = self.nominal_qpos
        mujoco.mj_forward(self.mj_model, data)
        return data
