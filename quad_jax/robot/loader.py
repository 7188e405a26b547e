"""Robot specs: load, validate and resolve a quadruped model for quad_jax.

A robot is an MJCF file plus a small YAML *robot spec*. The MJCF is the source of truth:
the spec names only what cannot be derived, which joints form each leg (in the fixed
order FR, FL, RR, RL) and which geom (or body) is its foot, plus optional settings and
checks. :func:`load_robot` reads the spec, validates it against the MJCF (errors name
the file, the field, the value and what is allowed), resolves every index once and
converts the leg actuators into plain torque motors (:mod:`quad_jax.robot.mjcf`; quad_jax
computes the PD torques itself, in JAX), prepares the model for MJX
(:mod:`quad_jax.robot.mjx_prepare`), derives each leg's model and checks it against MuJoCo's
kinematics (:mod:`quad_jax.robot.leg_mapping`), and suggests PD gains (:mod:`quad_jax.robot.gains`).
The schema, with every key, is in ``docs/robots.md``.

Built-ins: ``load_robot("planar")`` (the seed tutorial's 8-joint robot, base constrained
to the sagittal plane) and ``load_robot("go1")`` (a Go1-class 12-joint robot). Any other
argument is a path to a user YAML spec.

Per-joint lists in the spec and in :class:`RobotSpec` are in *spec joint order*: FR's
joints, then FL, RR, RL. ``Robot.qpos_joint_adr`` / ``qvel_joint_adr`` / ``actuator_ids``
map that order to the model (for third-party models the MJCF order may differ).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import typing
from pathlib import Path
from typing import Optional, Union

import mujoco
import numpy as np

from quad_jax.core.yaml_io import ConfigError, read_yaml, validate
from quad_jax.gait import kinematics
from quad_jax.robot import gains, leg_mapping
from quad_jax.robot.mjx_prepare import STANDING_LS_ITERATIONS, prepare_for_mjx, unprepared_settings
from quad_jax.robot.mjcf import (LEG_NAMES, Base, Ctx, Feet, RobotSpecError, broadcast,
                                 convert_actuators, find, floor_geom, imu_site, load_mjcf,
                                 resolve_actuators, resolve_base, resolve_feet,
                                 resolve_leg_joints, torque_limits)
from quad_jax.robot.spec import (Robot, RobotSpec, _LegGeometryModel, _LegModel, _NominalModel,
                                 _SpecModel)
from quad_jax.robot.standing import stand_test

__all__ = [
    "LEG_NAMES",
    "BUILTIN_ROBOTS",
    "RobotSpecError",
    "RobotSpec",
    "Robot",
    "load_robot",
    "builtin_spec_path",
    "mjx_model",
]

log = logging.getLogger(__name__)

ROBOTS_DIR = Path(__file__).resolve().parent / "models"
BUILTIN_ROBOTS: tuple[str, ...] = ("planar", "go1")
MAX_TIMESTEP = 0.01  # s; explicit PD at coarser steps diverges on these robots
DEFAULT_KEYFRAMES = ("home", "standing")  # the nominal stance's keyframe, if not given
DEFAULT_STANCE_DEPTH = 0.75  # without one: the feet this share of l1 + l2 below the hips

# Tolerances for checking the spec against the MJCF.
_POS_TOL = 1e-3  # m: z_base vs MuJoCo FK, hip heights across legs


def mjx_model(robot: Robot):
    """The robot's MJX model (JAX implementation, needed for gradients)."""
    from quad_jax.core.mjx_import import mjx  # without MJX's Warp notice

    return mjx.put_model(robot.mj_model, impl="jax")


def builtin_spec_path(name: str) -> Path:
    """Path of a built-in robot's YAML spec."""
    if name not in BUILTIN_ROBOTS:
        raise RobotSpecError(
            f"unknown built-in robot {name!r}; built-ins are {', '.join(BUILTIN_ROBOTS)} "
            "(or give a path to a YAML robot spec)"
        )
    return ROBOTS_DIR / f"{name}.yaml"


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------


def load_robot(name_or_path: Union[str, Path]) -> Robot:
    """Load a built-in robot ('planar', 'go1') or a user robot spec (path to YAML).

    Raises:
        RobotSpecError: the spec is malformed or does not match its MJCF. The message names
            the YAML file, the field, the offending value and what is allowed.
    """
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_ROBOTS:
        path = builtin_spec_path(name_or_path)
    else:
        path = Path(name_or_path).expanduser()
        if not path.is_file():
            raise RobotSpecError(
                f"robot {str(name_or_path)!r} is neither a built-in robot "
                f"({', '.join(BUILTIN_ROBOTS)}) nor an existing YAML spec file"
            )
    path = path.resolve()
    try:
        raw = read_yaml(path, "robot spec")
    except ConfigError as exc:
        raise RobotSpecError(str(exc)) from None
    model = validate(_SpecModel, raw, source=str(path), what="robot spec", error=RobotSpecError)
    return _build(path, model)


def _joints_per_leg(ctx: Ctx, legs: list[_LegModel], lg: Optional[_LegGeometryModel]) -> int:
    """2 (pitch, knee) or 3 (abduction, pitch, knee) joints, the same for every leg; a
    given ``leg_geometry`` must be valid and agree."""
    counts = [len(leg.joints) for leg in legs]
    jpl = max(set(counts), key=counts.count)
    for name, leg in zip(LEG_NAMES, legs):
        if len(leg.joints) != jpl or jpl not in (2, 3):
            raise ctx.err(f"legs.{name}.joints",
                          f"expected 2 joints (hip pitch, knee) or 3 (abduction, hip pitch, "
                          f"knee), the same for every leg ({jpl} for most); got "
                          f"{len(leg.joints)}: {leg.joints}")
    if lg is None:
        return jpl
    for field in ("l1", "l2"):
        v = getattr(lg, field)
        if v is not None and not all(math.isfinite(x) and x > 0 for x in _numbers(v)):
            raise ctx.err(f"leg_geometry.{field}", f"must be a length > 0 (metres), or four, "
                                                  f"got {v!r}")
    d = lg.abduction_offset
    if d is not None and (jpl == 2 or not all(math.isfinite(x) and x >= 0 for x in _numbers(d))):
        raise ctx.err(
            "leg_geometry.abduction_offset",
            f"must be >= 0 (metres; the sign per side is implied), or four, for 3-joint legs "
            f"and null for 2-joint legs; got {d!r} with {jpl}-joint legs",
        )
    return jpl


def _numbers(value) -> list:
    return value if isinstance(value, list) else [value]


def _prepare(ctx: Ctx, m: mujoco.MjModel, sm: _SpecModel, feet: Feet, floor: int) -> tuple[str, ...]:
    """Prepare the model for MJX (unless ``prepare_for_mjx`` is false: then only the spec's
    timestep is applied); the changes made, one line each."""
    if sm.timestep is not None and not (0 < sm.timestep <= MAX_TIMESTEP):
        raise ctx.err("timestep", f"must be in (0, {MAX_TIMESTEP}] seconds, got {sm.timestep!r}")
    if not sm.prepare_for_mjx:
        if sm.keep_collisions:
            raise ctx.err("keep_collisions", "only applies with prepare_for_mjx: true")
        if sm.timestep is not None:
            m.opt.timestep = float(sm.timestep)
        costly = unprepared_settings(m, feet.geom_ids, floor)
        if costly:
            ctx.notes.append("prepare_for_mjx is false and the model has " + ", ".join(costly)
                             + ": MJX rollouts will be slow (quad-jax robot check times them)")
        return ()
    keep = tuple(find(ctx, m, "geom", g, "keep_collisions") for g in sm.keep_collisions)
    return prepare_for_mjx(m, feet.geom_ids, floor, keep, sm.timestep)


def _leg_joints(legs: list[_LegModel], joint_ids: list[int], joint_names: list[str],
                feet: Feet, jpl: int) -> list[leg_mapping.LegJoints]:
    return [
        leg_mapping.LegJoints(
            name=name,
            joint_ids=tuple(joint_ids[i * jpl:(i + 1) * jpl]),
            joint_names=tuple(joint_names[i * jpl:(i + 1) * jpl]),
            foot_geom=feet.geom_ids[i],
            hip_position=None if leg.hip_position is None else tuple(leg.hip_position),
            pitch_axis=leg.pitch_axis,
        )
        for i, (name, leg) in enumerate(zip(LEG_NAMES, legs))
    ]


class _Geometry(typing.NamedTuple):
    """Per leg (FR, FL, RR, RL): lengths and the outward abduction offset (None: 2 joints)."""

    l1: tuple[float, ...]
    l2: tuple[float, ...]
    abduction_offset: Optional[tuple[float, ...]]


_GEOMETRY_MEANING = {"l1": "pitch joint -> knee joint", "l2": "knee joint -> foot centre",
                     "abduction_offset": "abduction axis -> foot, sideways (+ outwards)"}


def _leg_geometry(ctx: Ctx, models: list[leg_mapping.LegModel],
                  given: Optional[_LegGeometryModel], jpl: int) -> _Geometry:
    """Each leg's lengths and abduction offset as derived from the MJCF (legs may differ;
    values that agree within the FK tolerance are the legs' mean), checked against the
    spec's ``leg_geometry`` where given (one value for all legs, or four)."""
    tol = leg_mapping.FK_TOLERANCE
    derived = {"l1": [m.l1 for m in models], "l2": [m.l2 for m in models],
               "abduction_offset": [m.lateral_offset * (1 if name in ("FL", "RL") else -1)
                                    for name, m in zip(LEG_NAMES, models)] if jpl == 3 else None}
    values = {}
    for key, per_leg in derived.items():
        if per_leg is None:
            values[key] = None
            continue
        if min(per_leg) < (tol if key != "abduction_offset" else -tol):
            raise ctx.err("legs", f"the legs' {key} ({_GEOMETRY_MEANING[key]}) must be "
                                  f"{'positive' if key != 'abduction_offset' else 'outwards'}: "
                                  f"{dict(zip(LEG_NAMES, np.round(per_leg, 4).tolist()))} m")
        if max(per_leg) - min(per_leg) <= tol:  # one geometry: the legs' mean, stated once
            per_leg = [float(np.mean(per_leg))] * 4
        values[key] = tuple(max(float(v), 0.0) for v in per_leg)
        spec_value = None if given is None else getattr(given, key)
        if spec_value is not None:
            _check_given_geometry(ctx, key, spec_value, values[key])
    return _Geometry(**values)


def _check_given_geometry(ctx: Ctx, key: str, given, derived: tuple[float, ...]) -> None:
    """The spec's ``leg_geometry.<key>`` (one number or four) must match the MJCF's."""
    field = f"leg_geometry.{key}"
    stated = [given] * 4 if not isinstance(given, list) else given
    if len(stated) != 4:
        raise ctx.err(field, f"expected one number (all legs) or 4 (FR, FL, RR, RL), got {given}")
    for name, s, d in zip(LEG_NAMES, stated, derived):
        if abs(s - d) > leg_mapping.FK_TOLERANCE:
            raise ctx.err(field, f"value {s:g} for {name} but the MJCF gives {d:.4f} m "
                                 f"({_GEOMETRY_MEANING[key]}, in the zero pose); remove it to "
                                 "use the MJCF's values")


def _default_stance(ctx: Ctx, m: mujoco.MjModel, joint_ids: list[int],
                    models: list[leg_mapping.LegModel], geometry: _Geometry,
                    knees: list[Optional[int]]) -> list[float]:
    """Joint angles with every foot :data:`DEFAULT_STANCE_DEPTH` of the shortest leg's reach
    below the mean hip height (a level body). Each knee bends as ``knees`` says (the leg
    model's knee sign, from the spec's ``knee``) or else as the joint ranges allow: of the
    two bends that fit the ranges, the one with more room to the knee's limits (the
    tutorial's negative bend on a tie)."""
    jpl = len(models[0].joint_sign)
    depth = DEFAULT_STANCE_DEPTH * min(a + b for a, b in zip(geometry.l1, geometry.l2))
    mean_hip = float(np.mean([mdl.hip_position[2] for mdl in models]))
    q: list[float] = []
    for i, model in enumerate(models):
        jids = joint_ids[i * jpl:(i + 1) * jpl]
        leg_depth = depth + model.hip_position[2] - mean_hip
        l1, l2 = geometry.l1[i], geometry.l2[i]
        if not kinematics.is_reachable(0.0, leg_depth, l1, l2):
            raise ctx.err("nominal", f"not given, and no 'home'/'standing' keyframe; the "
                                     f"default stance (feet {leg_depth:.3f} m below "
                                     f"{LEG_NAMES[i]}'s hip) is out of its reach: give "
                                     "nominal.joint_angles")
        fits = []
        for knee in ((-1, 1) if knees[i] is None else (knees[i],)):
            if jpl == 3:
                q_leg = kinematics.spatial_inverse_kinematics(
                    np.array([0.0, model.lateral_offset, leg_depth]), l1, l2,
                    model.lateral_offset, model.pitch_axis, knee)
            else:
                q_leg = kinematics.inverse_kinematics(0.0, leg_depth, l1, l2, model.pitch_axis,
                                                      knee)
            angles = model.to_robot(np.asarray(q_leg, dtype=float))
            room = [min(a - m.jnt_range[j, 0], m.jnt_range[j, 1] - a) if m.jnt_limited[j]
                    else math.inf for j, a in zip(jids, angles)]
            if min(room) >= 0:
                fits.append((room[-1], -knee, angles))
        if not fits:
            raise ctx.err("nominal", f"not given, and no 'home'/'standing' keyframe; the "
                                     f"default stance (feet {leg_depth:.3f} m below the hip) is "
                                     f"outside {LEG_NAMES[i]}'s joint ranges with "
                                     f"{'either knee bend' if knees[i] is None else 'its knee'}"
                                     ": give nominal.joint_angles or nominal.keyframe")
        q += max(fits, key=lambda f: f[:2])[2].tolist()
    ctx.info.append(f"nominal stance not given and no 'home'/'standing' keyframe: feet "
                    f"{depth:.3f} m below the mean hip height")
    return q


def _spec_knees(legs: list[_LegModel], models: list[leg_mapping.LegModel]) -> list[Optional[int]]:
    """Per leg, the leg-model knee sign the spec's ``knee`` asks for (None: not given). A
    knee points forward when the pitch axis and the knee sign agree (the tutorial's leg)."""
    return [None if leg.knee is None else (1 if leg.knee == "forward" else -1) * mdl.pitch_axis
            for leg, mdl in zip(legs, models)]


def _nominal_joint_angles(ctx: Ctx, m: mujoco.MjModel, nom: _NominalModel, jpl: int,
                          qadr: list[int], stance) -> list[float]:
    """The nominal joint angles (spec order): given per leg joint (broadcast) or per
    joint, or read from an MJCF keyframe at the joints' qpos addresses ``qadr``; by
    default the 'home' or 'standing' keyframe, or else ``stance()``."""
    n = 4 * jpl
    if nom.joint_angles is not None and nom.keyframe is not None:
        raise ctx.err("nominal", "give at most one of nominal.joint_angles or nominal.keyframe")
    if nom.joint_angles is not None:
        q_nom = list(nom.joint_angles)
        if len(q_nom) == jpl:
            q_nom = q_nom * 4
        elif len(q_nom) != n:
            raise ctx.err(
                "nominal.joint_angles",
                f"expected {jpl} angles (per leg joint) or {n} (all joints), got "
                f"{len(q_nom)}: {nom.joint_angles}",
            )
        return [float(v) for v in q_nom]
    key = nom.keyframe
    if key is None:
        key = next((k for k in DEFAULT_KEYFRAMES
                    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, k) >= 0), None)
        if key is None:
            return stance()
    kid = find(ctx, m, "keyframe", key, "nominal.keyframe")
    return [float(m.key_qpos[kid, a]) for a in qadr]


def _joint_ranges(
    ctx: Ctx,
    m: mujoco.MjModel,
    joint_ids: list[int],
    joint_names: list[str],
    q_nom: list[float],
) -> tuple[tuple[float, float], ...]:
    """Each joint's MJCF range ((-inf, inf) if unlimited); the nominal angle must lie in it."""
    ranges = []
    for jn, jid, q in zip(joint_names, joint_ids, q_nom):
        lo, hi = (float(v) for v in m.jnt_range[jid]) if m.jnt_limited[jid] else (-math.inf, math.inf)
        if not (lo - 1e-9 <= q <= hi + 1e-9):
            raise ctx.err(
                "nominal.joint_angles",
                f"angle {q!r} of joint {jn!r} is outside its MJCF range ({lo:g}, {hi:g}) rad",
            )
        ranges.append((lo, hi))
    return tuple(ranges)


def _nominal_heights(
    ctx: Ctx,
    kin: leg_mapping.Kinematics,
    nom: _NominalModel,
    q_nom: list[float],
    jpl: int,
    hip_positions: tuple[tuple[float, float, float], ...],
    feet: Feet,
) -> tuple[float, float, tuple[float, ...]]:
    """(z_base, base height, depth offsets) in the nominal pose.

    z_base: the mean hip-to-foot-centre height (z down), checked against the spec's
    ``nominal.z_base`` if given. Base height: of the base body above the floor, upright,
    with the lowest foot just touching. Depth offsets: each leg's hip-to-foot height minus
    the mean, zero where all agree within :data:`_POS_TOL`.
    """
    kin.at(q_nom)
    zs, bottoms = [], []
    for i in range(4):
        pf = kin.geom(feet.geom_ids[i])
        zs.append(hip_positions[i][2] - pf[2])
        bottoms.append(pf[2] - feet.radii[i])
    z_mj = float(np.mean(zs))
    if nom.z_base is not None:
        if abs(nom.z_base - z_mj) > _POS_TOL:
            raise ctx.err(
                "nominal.z_base",
                f"value {nom.z_base!r} does not match MuJoCo's FK of nominal joint angles "
                f"{q_nom[:jpl]}: hip-to-foot-centre height {z_mj:.5f} m",
            )
        z_base = float(nom.z_base)
    else:
        z_base = z_mj
    offsets = (0.0,) * 4
    if max(zs) - min(zs) > _POS_TOL:
        offsets = tuple(round(z - z_mj, 6) for z in zs)
        ctx.info.append(f"nominal hip-to-foot heights differ across legs: "
                        f"{np.round(zs, 4).tolist()} m; each leg keeps its own")
    base_height = float(-min(bottoms))
    if base_height <= 0:
        raise ctx.err("nominal", "feet are not below the base in the nominal pose")
    return z_base, base_height, offsets


def _nominal_qpos(kin: leg_mapping.Kinematics, base: Base, q_nom: list[float],
                  base_height: float) -> tuple[float, ...]:
    """The full nominal qpos: base at x=y=0, upright, ``base_height`` above the floor."""
    kin.at(q_nom)
    m, d, adr = kin.m, kin.d, base.qpos_adr
    if base.kind == "free":
        d.qpos[list(adr)] = [0, 0, base_height, 1, 0, 0, 0]
    else:
        ax_, az_, ap_ = adr
        d.qpos[ap_] = 0.0
        mujoco.mj_kinematics(m, d)
        base_pos = d.xpos[base.body_id]
        d.qpos[ax_] += -base_pos[0]
        d.qpos[az_] += base_height - base_pos[2]
    return tuple(float(v) for v in d.qpos)


def _knee_signs(ctx: Ctx, models: list[leg_mapping.LegModel], q_nom: list[float], jpl: int,
                knees: list[Optional[int]]) -> tuple[int, ...]:
    """Per leg, the sign of the leg-model knee angle at the nominal stance: the IK branch
    that matches it (ANYmal's hind knees bend the other way), which must be the spec's
    ``knee`` where given."""
    signs = []
    for i, model in enumerate(models):
        sign = 1 if model.to_model(q_nom[i * jpl:(i + 1) * jpl])[-1] > 0 else -1
        if knees[i] is not None and knees[i] != sign:
            raise ctx.err(f"legs.{LEG_NAMES[i]}.knee",
                          f"the nominal stance bends {LEG_NAMES[i]}'s knee the other way; "
                          "remove 'knee' or change the nominal stance")
        signs.append(sign)
    return tuple(signs)


class _Gains(typing.NamedTuple):
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    suggested_kp: tuple[float, ...]
    suggested_kd: tuple[float, ...]


def _pd_gains(ctx: Ctx, m: mujoco.MjModel, sm: _SpecModel, load: gains.StanceLoad,
              torque: tuple[float, ...], joint_names: list[str], jpl: int) -> _Gains:
    """The spec's PD gains (broadcast), or the suggested ones; warnings for gains the
    explicit PD cannot integrate or torque limits the stance load uses up."""
    dt = float(m.opt.timestep)
    kp_s, kd_s = gains.suggest_gains(load, dt, jpl)
    if sm.pd_gains is None:
        kp, kd = kp_s, kd_s
        ctx.info.append(f"pd_gains not given: suggested kp {gains.per_leg_text(kp, jpl)}, kd "
                        f"{gains.per_leg_text(kd, jpl)} (quad_jax.robot.gains)")
    else:
        kp = broadcast(ctx, "pd_gains.kp", sm.pd_gains.kp, jpl, positive=False)
        kd = broadcast(ctx, "pd_gains.kd", sm.pd_gains.kd, jpl, positive=False)
    warnings = gains.gain_warnings(kp, kd, torque, load, dt, joint_names)
    if warnings and sm.pd_gains is not None:
        warnings[-1] += (f" (suggested: kp {gains.per_leg_text(kp_s, jpl)}, kd "
                         f"{gains.per_leg_text(kd_s, jpl)})")
    ctx.notes.extend(warnings)
    return _Gains(kp, kd, kp_s, kd_s)


def _build(path: Path, sm: _SpecModel) -> Robot:
    """Check a validated spec against its MJCF and resolve it into a :class:`Robot`.

    A sequence of steps, each of which raises :class:`RobotSpecError` at the first
    problem it finds (so with several problems, the earliest step's is reported): the
    MJCF, the base, the leg joints and their actuators, torque limits, the conversion of
    the actuators into torque motors (in place), feet, imu and floor, the preparation for
    MJX, each leg's model derived from the MJCF, the nominal stance, the leg models'
    check against MuJoCo's FK, and the PD gains. The notes (warnings) and the changes
    made are logged at the end.
    """
    ctx = Ctx(path)
    legs = [getattr(sm.legs, n) for n in LEG_NAMES]
    jpl = _joints_per_leg(ctx, legs, sm.leg_geometry)
    m = load_mjcf(ctx, sm)
    base = resolve_base(ctx, m, sm)
    joint_ids, joint_names = resolve_leg_joints(ctx, m, legs, jpl)
    act_ids = resolve_actuators(ctx, m, joint_ids, joint_names)
    torque = torque_limits(ctx, m, sm.torque_limits, jpl, joint_names, act_ids)
    converted = convert_actuators(ctx, m, joint_names, act_ids, torque)
    feet = resolve_feet(ctx, m, legs)
    floor_id = floor_geom(ctx, m)
    prepared = _prepare(ctx, m, sm, feet, floor_id)
    qadr = [int(m.jnt_qposadr[j]) for j in joint_ids]
    kin = leg_mapping.Kinematics(m, base.body_id,
                                 base.qpos_adr if base.kind == "free" else None, qadr)
    leg_joints = _leg_joints(legs, joint_ids, joint_names, feet, jpl)
    models = [leg_mapping.derive_leg(kin, leg, ctx.err) for leg in leg_joints]
    geometry = _leg_geometry(ctx, models, sm.leg_geometry, jpl)
    knees = _spec_knees(legs, models)
    nominal = sm.nominal or _NominalModel()
    q_nom = _nominal_joint_angles(
        ctx, m, nominal, jpl, qadr, lambda: _default_stance(ctx, m, joint_ids, models, geometry,
                                                            knees))
    ranges = _joint_ranges(ctx, m, joint_ids, joint_names, q_nom)
    fk_error = leg_mapping.check_forward_kinematics(
        kin, leg_joints, models, leg_mapping.check_poses(np.array(q_nom), list(ranges)), ctx.err)
    hip_positions = tuple(mdl.hip_position for mdl in models)
    z_base, base_height, depth_offsets = _nominal_heights(ctx, kin, nominal, q_nom, jpl,
                                                          hip_positions, feet)
    nominal_qpos = _nominal_qpos(kin, base, q_nom, base_height)
    load = gains.stance_load(m, nominal_qpos, [int(m.jnt_dofadr[j]) for j in joint_ids],
                             feet.geom_ids, jpl)
    pd = _pd_gains(ctx, m, sm, load, torque, joint_names, jpl)
    spec = RobotSpec(
        name=sm.name or path.stem,
        mjcf_path=ctx.mjcf_path,
        base_body=base.name,
        base_joints=base.kind,
        leg_names=LEG_NAMES,
        joint_names=tuple(joint_names),
        joints_per_leg=jpl,
        foot_geoms=feet.geom_names,
        foot_sites=feet.site_names,
        hip_positions=hip_positions,
        **_leg_model_fields(ctx, models, geometry, q_nom, jpl, knees),
        kp=pd.kp,
        kd=pd.kd,
        torque_limits=torque,
        nominal_z_base=z_base,
        nominal_joint_angles=tuple(q_nom),
        nominal_base_height=base_height,
        timestep=float(m.opt.timestep),
        joint_ranges=ranges,
        depth_offsets=depth_offsets,
    )
    robot = Robot(
        spec=spec,
        mj_model=m,
        spec_path=path,
        joint_ids=tuple(joint_ids),
        qpos_joint_adr=tuple(qadr),
        qvel_joint_adr=tuple(int(m.jnt_dofadr[j]) for j in joint_ids),
        actuator_ids=tuple(act_ids),
        foot_geom_ids=feet.geom_ids,
        foot_site_ids=feet.site_ids,
        foot_radii=feet.radii,
        base_body_id=int(base.body_id),
        base_joint_names=base.joint_names,
        base_qpos_adr=base.qpos_adr,
        base_qvel_adr=base.qvel_adr,
        imu_site_id=imu_site(m),
        floor_geom_id=int(floor_id),
        nominal_qpos=nominal_qpos,
        total_mass=float(np.sum(m.body_mass)),
        converted_actuators=converted,
        prepared=prepared,
        notes=tuple(ctx.notes),
        fk_error=fk_error,
        suggested_kp=pd.suggested_kp,
        suggested_kd=pd.suggested_kd,
        stance_load=load,
        timestep_fixed=sm.timestep is not None,
    )
    if robot.prepared:  # the built-ins are MJX-ready as written: no stand test on their load
        robot = _standing_line_search(robot)
    _log_loading(ctx, path, robot)
    return robot


def _leg_model_fields(ctx: Ctx, models: list[leg_mapping.LegModel], geometry: _Geometry,
                      q_nom: list[float], jpl: int, knees: list[Optional[int]]) -> dict:
    """The :class:`RobotSpec` fields that describe the leg models: axes, lengths, knee
    bends and the joint mapping."""
    return dict(pitch_axis=tuple(mdl.pitch_axis for mdl in models), l1=geometry.l1,
                l2=geometry.l2, abduction_offset=geometry.abduction_offset,
                knee_sign=_knee_signs(ctx, models, q_nom, jpl, knees),
                joint_sign=tuple(s for mdl in models for s in mdl.joint_sign),
                joint_offset=tuple(o for mdl in models for o in mdl.joint_offset))


def _log_loading(ctx: Ctx, path: Path, robot: Robot) -> None:
    """Log what loading derived and changed (info) and its warnings."""
    for line in tuple(ctx.info) + tuple(f"prepared for MJX: {c}" for c in robot.prepared):
        log.info("%s: %s", path.name, line)
    for note in ctx.notes:
        log.warning("%s: %s", path.name, note)


def _standing_line_search(robot: Robot) -> Robot:
    """``robot``, or, if it does not stand (the stand test of ``quad-jax robot check``) with
    its prepared solver settings, the same robot with the fewest line-search iterations of
    :data:`~quad_jax.robot.mjx_prepare.STANDING_LS_ITERATIONS` with which it does, the change
    noted in ``prepared``. The single solver iteration that gradients need (MJX
    differentiates only that) does not always solve the contacts of a robot standing
    still (stiff friction, joint friction loss) with a short line search; if none of them
    stands the robot is left as it was, for the stand test's error to report."""
    m = robot.mj_model
    first = int(m.opt.ls_iterations)
    if stand_test(robot)["problem"] is None:
        return robot
    for iterations in STANDING_LS_ITERATIONS:
        if iterations <= first:
            continue
        m.opt.ls_iterations = iterations
        if stand_test(robot)["problem"] is None:
            change = (f"solver ls_iterations {first} -> {iterations} (with {first} the robot "
                      "does not stand still)")
            return dataclasses.replace(robot, prepared=robot.prepared + (change,))
    m.opt.ls_iterations = first
    return robot
