"""YAML gait configs <-> typed objects, with validation that names file, field and value.

The tutorial's format is accepted as is::

    leg:  {l1: 0.25, l2: 0.25}
    gait: {step_time: 1.0, step_length: 0.06, step_height: 0.05, z_base: 0.45,
           phase_offset: [0.0, 0.5, 0.5, 0.0]}

Optional gait keys: ``name`` (a named gait supplying offsets and duty),
``duty``, ``swing`` (``sine`` | ``bezier``), ``swing_controls`` (a list of
``[x, lift]`` interior Bezier points shared by the legs, or four such lists, one
per leg FR, FL, RR, RL), ``penetration``, ``axial_support``,
``stance_stiffness``, ``stance_damping``.
"""

from __future__ import annotations

import math
import typing
from pathlib import Path
from typing import Literal

import numpy as np
import pydantic
import yaml
from pydantic import ConfigDict, Field

from quad_jax.gait import gaits
from quad_jax.core.files import atomic_write_text
from quad_jax.core.yaml_io import ConfigError, StrictModel, read_yaml, validate  # noqa: F401

if typing.TYPE_CHECKING:  # the planner (JAX) is imported only to build parameters
    from quad_jax.gait.planner import GaitParams, LegGeometry

MAX_SWING_CONTROLS = 16  # interior Bezier points of a swing curve
MAX_CONTROL_COORDINATE = 10.0  # |x|, |lift| of a control point, step lengths / heights

# [x, lift] pairs shared by the legs, or one list of pairs per leg (FR, FL, RR, RL)
SwingControls = list[list[float]] | list[list[list[float]]]


class _Strict(StrictModel):
    model_config = ConfigDict(frozen=True)


Length = typing.Annotated[float, Field(gt=0.0, le=10.0)]


class LegConfig(_Strict):
    """Leg segment lengths, m: one for the four legs, or four (FR, FL, RR, RL)."""

    l1: Length | tuple[Length, Length, Length, Length] = Field(0.25, description="thigh, m")
    l2: Length | tuple[Length, Length, Length, Length] = Field(0.25, description="shank, m")

    def per_leg(self) -> list[tuple[float, float]]:
        """``(l1, l2)`` of each leg, FR, FL, RR, RL."""
        def four(v):
            return list(v) if isinstance(v, tuple) else [v] * gaits.NUM_LEGS

        return list(zip(four(self.l1), four(self.l2)))


class GaitConfig(_Strict):
    """Gait parameters as written in YAML (the tutorial's keys plus extensions)."""

    name: str | None = None
    step_time: float = Field(1.0, ge=0.05, le=10.0)
    step_length: float = Field(0.06, ge=0.0, le=10.0)
    step_height: float = Field(0.05, ge=0.0, le=10.0)
    z_base: float = Field(0.45, gt=0.0, le=10.0)
    duty: float | None = Field(None, ge=0.05, le=0.95)
    phase_offset: list[float] | None = Field(None, min_length=4, max_length=4)
    swing: Literal["sine", "bezier"] = "sine"
    # [x, lift] pairs in step lengths / step heights, shared or per leg
    swing_controls: SwingControls | None = None
    # may be negative (a shallower mid-stance); reach is checked
    penetration: float = Field(0.0, ge=-10.0, le=10.0)
    axial_support: float = Field(0.0, ge=-2.0, le=2.0)
    # multipliers of the robot's PD gains on stance legs (1 = the robot's own)
    stance_stiffness: float = Field(1.0, gt=0.0, le=10.0)
    stance_damping: float = Field(1.0, gt=0.0, le=10.0)

    @pydantic.field_validator("name")
    @classmethod
    def _known_gait(cls, v):
        if v is not None and v not in gaits.GAITS:
            raise ValueError(f"unknown gait name {v!r}; allowed: {', '.join(sorted(gaits.GAITS))}")
        return v

    @pydantic.field_validator("phase_offset")
    @classmethod
    def _offsets_in_unit_interval(cls, v):
        if v is not None and not all(0.0 <= o < 1.0 for o in v):
            raise ValueError(f"each phase offset must be in [0, 1), got {list(v)}")
        return v

    @pydantic.field_validator("swing_controls", mode="before")
    @classmethod
    def _control_polygons(cls, v):
        if v is None:
            return v
        allowed = (f"allowed: a list of M [x, lift] pairs shared by the legs, or "
                   f"{gaits.NUM_LEGS} such lists (legs FR, FL, RR, RL), 1 <= M <= "
                   f"{MAX_SWING_CONTROLS}")
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"swing_controls must be numbers of one array shape; {allowed}") \
                from None
        shared = a.ndim == 2
        per_leg = a.ndim == 3 and a.shape[0] == gaits.NUM_LEGS
        if not (shared or per_leg) or a.shape[-1] != 2 \
                or not 1 <= a.shape[-2] <= MAX_SWING_CONTROLS:
            raise ValueError(f"swing_controls has shape {a.shape}; {allowed} (shape (M, 2) "
                             f"or ({gaits.NUM_LEGS}, M, 2))")
        if not np.all(np.abs(a) <= MAX_CONTROL_COORDINATE):  # NaN fails too
            raise ValueError(f"swing control coordinates must be finite and lie in "
                             f"[-{MAX_CONTROL_COORDINATE:g}, {MAX_CONTROL_COORDINATE:g}] "
                             "(step lengths / step heights)")
        return v

    def resolved_offsets_and_duty(self) -> tuple[tuple, float]:
        """Offsets and duty: explicit values win over the named gait, default trot."""
        pattern = gaits.get_gait(self.name or "trot")
        offsets = self.phase_offset if self.phase_offset is not None else pattern.offsets
        duty = self.duty if self.duty is not None else (0.5 if self.name is None else pattern.duty)
        return tuple(offsets), duty


class GaitFile(_Strict):
    """A whole gait YAML file."""

    robot: str | None = Field(None, max_length=200)  # the robot it was made for (informative)
    commanded_speed: float | None = Field(None, gt=0.0, le=10.0)  # m/s it was optimised for
    leg: LegConfig = LegConfig()
    gait: GaitConfig = GaitConfig()

    @pydantic.model_validator(mode="after")
    def _reachable(self):
        check_legs_reachable(self.gait, self.leg.per_leg())
        return self


def check_legs_reachable(gait: GaitConfig, legs, depth_offsets=()) -> None:
    """:func:`check_gait_reachable` for every leg ``(l1, l2)`` of ``legs``, at its stance depth
    (``z_base`` plus the leg's depth offset, if given)."""
    offsets = tuple(depth_offsets) or (0.0,) * len(legs)
    for (l1, l2), offset in sorted(set(zip(legs, offsets))):
        leg_gait = gait if offset == 0 else gait.model_copy(update={"z_base": gait.z_base + offset})
        check_gait_reachable(leg_gait, l1, l2)


def check_gait_reachable(gait: GaitConfig, l1: float, l2: float) -> None:
    """Raise ``ValueError`` if the stance or swing path leaves the leg's workspace."""
    r_min, r_max = abs(l1 - l2), l1 + l2
    if not r_min < gait.z_base < r_max:
        raise ValueError(
            f"gait.z_base = {gait.z_base} m cannot be reached by a leg with l1={l1}, l2={l2}: "
            f"allowed ({r_min:.4f}, {r_max:.4f}) m"
        )
    corner = math.hypot(gait.step_length / 2.0, gait.z_base)
    if corner > r_max:
        raise ValueError(
            f"gait.step_length = {gait.step_length} m is too long at z_base {gait.z_base} m: the "
            f"stance end point is {corner:.4f} m from the hip, beyond l1+l2 = {r_max:.4f} m "
            f"(allowed step_length <= {2 * math.sqrt(max(r_max**2 - gait.z_base**2, 0)):.4f} m)"
        )
    deepest = gait.z_base + gait.penetration
    if not r_min < deepest < r_max:
        raise ValueError(
            f"gait.penetration = {gait.penetration} m puts the mid-stance foot {deepest:.4f} m "
            f"below the hip at z_base {gait.z_base} m: allowed z_base + penetration in "
            f"({r_min:.4f}, {r_max:.4f}) m"
        )
    lifted = gait.z_base - gait.step_height
    if lifted <= r_min:
        raise ValueError(
            f"gait.step_height = {gait.step_height} m lifts the foot to {lifted:.4f} m below the "
            f"hip, inside the inner workspace radius |l1-l2| = {r_min:.4f} m "
            f"(allowed step_height < {gait.z_base - r_min:.4f} m)"
        )


def load_gait_file(path) -> GaitFile:
    """Load and validate a gait YAML file (the tutorial's ``gait_config.yaml`` format)."""
    return validate(GaitFile, read_yaml(path, "gait file"), source=repr(str(path)))


def gait_params(gait: GaitConfig, dtype=None) -> GaitParams:
    """Turn a validated :class:`GaitConfig` into a :class:`GaitParams` pytree."""
    from quad_jax.gait.planner import GaitParams

    offsets, duty = gait.resolved_offsets_and_duty()
    controls = None if gait.swing_controls is None else np.asarray(gait.swing_controls)
    return GaitParams.create(gait.step_time, gait.step_length, gait.step_height, gait.z_base,
                             duty, offsets, controls, gait.penetration, gait.axial_support,
                             gait.stance_stiffness, gait.stance_damping, dtype=dtype)


def leg_geometry(leg: LegConfig) -> LegGeometry:
    """Planar :class:`LegGeometry` from the config's leg section."""
    from quad_jax.gait.planner import LegGeometry

    return LegGeometry(l1=leg.l1, l2=leg.l2)


def leg_config(l1, l2) -> LegConfig:
    """The leg section for per-leg lengths: one number where the four legs share it."""
    def shared(values):
        values = tuple(float(v) for v in values)
        return values[0] if len(set(values)) == 1 else values

    return LegConfig(l1=shared(l1), l2=shared(l2))


def _shortest(v) -> float:
    """``v`` as a Python float; float32 values by their shortest repr (0.06, not 0.0599999986)."""
    v = np.asarray(v)
    return float(str(np.float32(v))) if v.dtype == np.float32 else float(v)


def _shortest_lists(a) -> list:
    """An array as nested lists of :func:`_shortest` floats."""
    a = np.asarray(a)
    return [_shortest_lists(row) if row.ndim else _shortest(row) for row in a]


def gait_config_from_params(params: GaitParams, swing: str = "bezier") -> GaitConfig:
    """The :class:`GaitConfig` describing one (un-batched) parameter set.

    float32 parameters are written with the fewest digits that read back as the same
    float32 value, so the gait reloads exactly.
    """
    to_float = _shortest
    return GaitConfig(
        step_time=to_float(params.step_time), step_length=to_float(params.step_length),
        step_height=to_float(params.step_height), z_base=to_float(params.z_base),
        duty=to_float(params.duty),
        phase_offset=[_shortest(np.asarray(o) % 1.0) for o in np.asarray(params.offsets)],
        swing=swing,
        swing_controls=_shortest_lists(params.swing_controls),
        penetration=to_float(params.penetration),
        axial_support=to_float(params.axial_support),
        stance_stiffness=to_float(params.stance_stiffness),
        stance_damping=to_float(params.stance_damping),
    )


GAIT_FILE_HEADER = """\
# A quad_jax gait{for_robot}: quad-jax simulate --gait FILE (or replay) runs it.
# Units: step_time s (one gait period); step_length, step_height, z_base (hip to foot
# centre, z down) and penetration m; duty and phase_offset fractions of the period
# (legs FR, FL, RR, RL); axial_support, stance_stiffness, stance_damping are factors.
# swing_controls: the interior control points of the Bezier swing curve, each [x, lift]
# with x in step lengths (relative to the hip, forward positive) and lift in step heights;
# one list shared by the legs, or four lists (legs FR, FL, RR, RL), one polygon per leg.
"""


def write_gait_file(path, params: GaitParams, swing: str = "bezier",
                    leg: LegConfig | None = None, robot: str | None = None,
                    commanded_speed: float | None = None) -> Path:
    """Write a gait YAML that :func:`load_gait_file` (and ``simulate --gait``) accepts.

    The file starts with a comment on units and on what ``swing_controls`` are.
    """
    path = Path(path)
    gait = gait_config_from_params(params, swing)
    data = {"leg": (leg or LegConfig()).model_dump(), "gait": gait.model_dump(exclude_none=True)}
    if commanded_speed is not None:
        data = {"commanded_speed": commanded_speed, **data}
    if robot is not None:
        data = {"robot": robot, **data}
    header = GAIT_FILE_HEADER.format(for_robot=f" for robot {robot!r}" if robot else "")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, header + yaml.safe_dump(data, sort_keys=False))
    return path
