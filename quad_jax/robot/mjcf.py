"""Finding a robot spec's names in its MJCF: base, leg joints, actuators, feet and floor.

Each ``resolve_*`` step checks one part of a spec against the compiled model and raises
:class:`RobotSpecError` naming the spec file, the field, the value and what is allowed
(listing the names that do exist). :func:`convert_actuators` turns the leg actuators into
plain torque motors, because quad_jax computes the PD torques itself.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Optional
from xml.etree import ElementTree

import mujoco
import numpy as np

if typing.TYPE_CHECKING:
    from quad_jax.robot.spec import NumOrList, _LegModel, _SpecModel

__all__ = ["LEG_NAMES", "RobotSpecError", "Ctx", "find", "broadcast", "Base", "load_mjcf",
           "resolve_base", "resolve_leg_joints", "resolve_actuators", "torque_limits",
           "convert_actuators", "Feet", "resolve_feet", "imu_site", "floor_geom"]

LEG_NAMES: tuple[str, ...] = ("FR", "FL", "RR", "RL")
MAX_MJCF_BYTES = 16 << 20
MAX_REPLICATED = 10_000  # bodies a <replicate> tree may create


class RobotSpecError(ValueError):
    """A robot spec (YAML) is invalid or does not match its MJCF."""


@dataclasses.dataclass
class Ctx:
    """What the loading steps share besides the model.

    ``path`` (the spec file) starts every error message; ``mjcf_path`` is set once the
    MJCF is found (:func:`load_mjcf`); ``notes`` collects the non-fatal warnings and
    ``info`` the defaults chosen, logged when the robot has loaded.
    """

    path: Path
    mjcf_path: Optional[Path] = None
    notes: list[str] = dataclasses.field(default_factory=list)
    info: list[str] = dataclasses.field(default_factory=list)

    @property
    def mjcf_name(self) -> str:
        """The MJCF's file name, as error messages cite it."""
        return self.mjcf_path.name

    def err(self, field: str, msg: str) -> RobotSpecError:
        """A RobotSpecError "<spec file>: <field>: <msg>" (for the caller to raise)."""
        return RobotSpecError(f"{self.path}: {field}: {msg}")


def _names(m: mujoco.MjModel, objtype, count: int) -> list[str]:
    """The names of the model's objects of one type (unnamed ones left out)."""
    out = []
    for i in range(count):
        n = mujoco.mj_id2name(m, objtype, i)
        if n:
            out.append(n)
    return out


# Largest accepted per-joint values: stiffer gains or stronger motors than any
# quadruped has are typos (and make the explicit PD integration diverge).
_MAXIMA = {"pd_gains.kp": 1e4, "pd_gains.kd": 1e3, "torque_limits": 1e4}


_KINDS = {  # name kind -> (MuJoCo object type, count attribute, how the list is introduced)
    "body": (mujoco.mjtObj.mjOBJ_BODY, "nbody", "bodies"),
    "joint": (mujoco.mjtObj.mjOBJ_JOINT, "njnt", "available joints"),
    "geom": (mujoco.mjtObj.mjOBJ_GEOM, "ngeom", "named geoms"),
    "site": (mujoco.mjtObj.mjOBJ_SITE, "nsite", "sites"),
    "keyframe": (mujoco.mjtObj.mjOBJ_KEY, "nkey", "keyframes"),
}


def find(ctx: Ctx, m: mujoco.MjModel, kind: str, name: str, field: str,
          first_id: int = 0) -> int:
    """The id of the ``kind`` called ``name``; an error naming ``field`` and the names that
    exist if there is none (or its id is below ``first_id``)."""
    objtype, count, listed = _KINDS[kind]
    i = mujoco.mj_name2id(m, objtype, name)
    if i < first_id:
        raise ctx.err(field, f"{kind} {name!r} not in {ctx.mjcf_name}; {listed}: "
                             f"{_names(m, objtype, getattr(m, count))}")
    return i


def broadcast(ctx: Ctx, field: str, value, jpl: int, positive: bool) -> tuple[float, ...]:
    """A number, a list per leg joint or a list per joint, as one finite value per joint
    (spec order), each > 0 (``positive``) or >= 0, and at most ``_MAXIMA[field]``."""
    n = 4 * jpl
    if isinstance(value, (int, float)):
        vals = [float(value)] * n
    else:
        vals = [float(v) for v in value]
        if len(vals) == jpl:
            vals = vals * 4
        elif len(vals) != n:
            raise ctx.err(
                field,
                f"expected a number, a list of {jpl} (one per leg joint, broadcast to all "
                f"legs) or a list of {n} (one per joint, FR FL RR RL), got a list of "
                f"{len(vals)}: {list(value)}",
            )
    top = _MAXIMA.get(field, math.inf)
    for i, v in enumerate(vals):
        if not math.isfinite(v) or (positive and v <= 0) or (not positive and v < 0) or v > top:
            raise ctx.err(
                field, f"value {v!r} (entry {i}) must be {'> 0' if positive else '>= 0'} "
                       f"and <= {top:g}"
            )
    return tuple(vals)


def _is_plain_motor(m: mujoco.MjModel, a: int) -> bool:
    """Actuator ``a`` applies ctrl as joint torque: no dynamics, gain 1, no bias, gear 1."""
    return (
        m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        and m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        and m.actuator_gainprm[a, 0] == 1.0
        and np.all(m.actuator_gainprm[a, 1:] == 0)
        and m.actuator_gear[a, 0] == 1.0
        and np.all(m.actuator_gear[a, 1:] == 0)
    )


def _describe_actuator(m: mujoco.MjModel, a: int) -> str:
    """A short description of actuator ``a`` (servo, motor or other) for the conversion log."""
    g, b = m.actuator_gainprm[a], m.actuator_biastype[a]
    if m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED and b == mujoco.mjtBias.mjBIAS_AFFINE:
        return f"servo (kp={g[0]:g}, bias={m.actuator_biasprm[a, :3].tolist()})"
    if b == mujoco.mjtBias.mjBIAS_NONE:
        return f"motor (gain={g[0]:g}, gear={m.actuator_gear[a, 0]:g})"
    return f"actuator (gaintype={int(m.actuator_gaintype[a])}, biastype={int(b)})"


class Base(typing.NamedTuple):
    """The base body and its joints' qpos/qvel addresses."""

    body_id: int
    name: str
    kind: str  # 'free' | 'planar'
    joint_names: tuple[str, ...]  # free: (root,); planar: (x slide, z slide, pitch)
    qpos_adr: tuple[int, ...]  # free: 7 (pos xyz, quat wxyz); planar: (x, z, pitch)
    qvel_adr: tuple[int, ...]  # free: 6 (lin xyz, ang xyz); planar: (x, z, pitch)


def load_mjcf(ctx: Ctx, sm: _SpecModel) -> mujoco.MjModel:
    """Compile the spec's MJCF (path relative to the spec).

    Sets ``ctx.mjcf_path``; notes an MJCF that leaves angles in degrees.
    """
    mjcf_path = (ctx.path.parent / sm.mjcf).resolve()
    if not mjcf_path.is_file():
        raise ctx.err("mjcf", f"file {sm.mjcf!r} not found (resolved to {mjcf_path})")
    _check_mjcf_size(ctx, mjcf_path)
    try:
        m = mujoco.MjModel.from_xml_path(str(mjcf_path))
    except Exception as exc:  # mujoco raises ValueError with the compiler message
        raise ctx.err("mjcf", f"MuJoCo could not load {mjcf_path}: {exc}") from None
    ctx.mjcf_path = mjcf_path
    text = mjcf_path.read_text(errors="replace")
    if 'angle="radian"' not in text and "angle='radian'" not in text:
        ctx.notes.append(
            f"{mjcf_path.name} has no <compiler angle=\"radian\"/>: MJCF angles are in degrees"
        )
    return m


def _check_mjcf_size(ctx: Ctx, mjcf_path: Path) -> None:
    """Refuse an MJCF too large to be a robot, before MuJoCo compiles it.

    Counts the file's bytes and the bodies its ``<replicate count=...>`` elements
    would create (nested counts multiply), so a replicate bomb cannot block the loader.
    """
    size = mjcf_path.stat().st_size
    if size > MAX_MJCF_BYTES:
        raise ctx.err("mjcf", f"{mjcf_path.name} is {size} bytes; at most {MAX_MJCF_BYTES}")
    try:
        root = ElementTree.parse(mjcf_path).getroot()
    except ElementTree.ParseError as exc:
        raise ctx.err("mjcf", f"{mjcf_path.name} is not valid XML: {exc}") from None

    def copies(element, factor: int) -> int:
        count = element.get("count") if element.tag == "replicate" else None
        factor *= int(count) if count is not None and count.strip().isdigit() else 1
        return max([factor] + [copies(child, factor) for child in element])

    largest = copies(root, 1)
    if largest > MAX_REPLICATED:
        raise ctx.err("mjcf", f"{mjcf_path.name}'s <replicate> elements make {largest} copies; "
                              f"at most {MAX_REPLICATED} are allowed")


def _joint_name(m: mujoco.MjModel, j: int) -> Optional[str]:
    """Joint ``j``'s name, None if unnamed."""
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)


def _base_body(ctx: Ctx, m: mujoco.MjModel, sm: _SpecModel) -> int:
    """The spec's ``base_body``, or else the body of the model's one free joint, or else
    the one body below the world that has joints."""
    if sm.base_body is not None:
        return find(ctx, m, "body", sm.base_body, "base_body", first_id=1)  # not the world
    free = [int(m.jnt_bodyid[j]) for j in range(m.njnt)
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    roots = sorted({int(m.jnt_bodyid[j]) for j in range(m.njnt)
                    if m.body_parentid[m.jnt_bodyid[j]] == 0})
    found = free if free else roots
    if len(found) != 1:
        raise ctx.err("base_body", f"not given, and {ctx.mjcf_name} has {len(found)} "
                                   f"{'free-joint' if free else 'jointed top-level'} bodies; "
                                   "name the base body")
    return found[0]


def resolve_base(ctx: Ctx, m: mujoco.MjModel, sm: _SpecModel) -> Base:
    """Find the base body and check that its joints are what ``base_joints`` says (by
    default: free if the base has a free joint, else planar)."""
    base_id = _base_body(ctx, m, sm)
    base_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, base_id)
    base_jnts = [j for j in range(m.njnt) if m.jnt_bodyid[j] == base_id]
    has_free = any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in base_jnts)
    kind = sm.base_joints or ("free" if has_free else "planar")
    if kind == "free":
        if len(base_jnts) != 1 or not has_free:
            raise ctx.err(
                "base_joints",
                f"'free' needs exactly one free joint on body {base_name!r}; it has "
                f"{[_joint_name(m, j) for j in base_jnts]}",
            )
        j = base_jnts[0]
        return Base(
            body_id=base_id,
            name=base_name,
            kind=kind,
            joint_names=(_joint_name(m, j) or "",),
            qpos_adr=tuple(int(m.jnt_qposadr[j]) + i for i in range(7)),
            qvel_adr=tuple(int(m.jnt_dofadr[j]) + i for i in range(6)),
        )
    order = _planar_base_joints(ctx, m, base_name, base_jnts)
    return Base(
        body_id=base_id,
        name=base_name,
        kind=kind,
        joint_names=tuple(_joint_name(m, j) or "" for j in order),
        qpos_adr=tuple(int(m.jnt_qposadr[j]) for j in order),
        qvel_adr=tuple(int(m.jnt_dofadr[j]) for j in order),
    )


def _planar_base_joints(
    ctx: Ctx, m: mujoco.MjModel, base_body: str, base_jnts: list[int]
) -> list[int]:
    """The planar base's joints in the order slide x, slide z, hinge y."""
    jt = mujoco.mjtJoint
    found: dict[str, int] = {}
    for j in base_jnts:
        ax = m.jnt_axis[j]
        if m.jnt_type[j] == jt.mjJNT_SLIDE and abs(abs(ax[0]) - 1) < 1e-6:
            found["x"] = j
        elif m.jnt_type[j] == jt.mjJNT_SLIDE and abs(abs(ax[2]) - 1) < 1e-6:
            found["z"] = j
        elif m.jnt_type[j] == jt.mjJNT_HINGE and abs(abs(ax[1]) - 1) < 1e-6:
            found["pitch"] = j
    if len(base_jnts) != 3 or len(found) != 3:
        raise ctx.err(
            "base_joints",
            f"'planar' needs exactly 3 joints on body {base_body!r}: slide along x, "
            f"slide along z, hinge about y; it has "
            f"{[_joint_name(m, j) for j in base_jnts]}",
        )
    return [found["x"], found["z"], found["pitch"]]


def resolve_leg_joints(
    ctx: Ctx, m: mujoco.MjModel, legs: list[_LegModel], jpl: int
) -> tuple[list[int], list[str]]:
    """Joint ids and names in spec order; each leg has ``jpl`` distinct hinge joints."""
    joint_ids: list[int] = []
    joint_names: list[str] = []
    for leg_name, leg in zip(LEG_NAMES, legs):
        field = f"legs.{leg_name}.joints"
        for jn in leg.joints:
            jid = find(ctx, m, "joint", jn, field)
            if m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ctx.err(field, f"joint {jn!r} must be a hinge joint")
            if jn in joint_names:
                raise ctx.err(field, f"joint {jn!r} is used twice")
            joint_ids.append(jid)
            joint_names.append(jn)
    return joint_ids, joint_names


def resolve_actuators(
    ctx: Ctx, m: mujoco.MjModel, joint_ids: list[int], joint_names: list[str]
) -> list[int]:
    """The actuator of each joint (spec order), found by its transmission joint."""
    act_ids: list[int] = []
    for jn, jid in zip(joint_names, joint_ids):
        cands = [
            a
            for a in range(m.nu)
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == jid
        ]
        if len(cands) != 1:
            raise ctx.err(
                "legs",
                f"joint {jn!r} must be driven by exactly one joint actuator in "
                f"{ctx.mjcf_name}, found {len(cands)}",
            )
        act_ids.append(cands[0])
    return act_ids


def torque_limits(
    ctx: Ctx,
    m: mujoco.MjModel,
    value: Optional[NumOrList],
    jpl: int,
    joint_names: list[str],
    act_ids: list[int],
) -> tuple[float, ...]:
    """Per-joint torque limits: the spec's ``torque_limits`` (broadcast), or else each
    actuator's ctrlrange (plain motors) or forcerange, or the joint's actuatorfrcrange."""
    if value is not None:
        return broadcast(ctx, "torque_limits", value, jpl, positive=True)
    tl = []
    for jn, a in zip(joint_names, act_ids):
        jid = int(m.actuator_trnid[a, 0])
        if _is_plain_motor(m, a) and m.actuator_ctrllimited[a]:
            tl.append(float(np.max(np.abs(m.actuator_ctrlrange[a]))))
        elif m.actuator_forcelimited[a]:
            tl.append(float(np.max(np.abs(m.actuator_forcerange[a]))))
        elif m.jnt_actfrclimited[jid]:
            tl.append(float(np.max(np.abs(m.jnt_actfrcrange[jid]))))
        else:
            raise ctx.err(
                "torque_limits",
                f"not given, and neither the actuator of joint {jn!r} nor the joint has a "
                "ctrlrange/forcerange/actuatorfrcrange to read it from (a position servo's "
                "ctrlrange is a joint range, not a torque); give torque_limits in the spec, "
                "N m per leg joint, e.g. from the motors' datasheet or the model's MJX "
                "variant (quad-jax robot check then prints the stance load's share of it)",
            )
    return tuple(tl)


def _make_torque_motor(m: mujoco.MjModel, a: int) -> None:
    """Turn actuator ``a`` into a plain motor: no dynamics, gain 1, no bias, gear 1."""
    m.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_NONE
    m.actuator_dynprm[a, :] = 0
    m.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
    m.actuator_gainprm[a, :] = 0
    m.actuator_gainprm[a, 0] = 1.0
    m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_NONE
    m.actuator_biasprm[a, :] = 0
    m.actuator_gear[a, :] = 0
    m.actuator_gear[a, 0] = 1.0


def convert_actuators(
    ctx: Ctx,
    m: mujoco.MjModel,
    joint_names: list[str],
    act_ids: list[int],
    torque: tuple[float, ...],
) -> tuple[str, ...]:
    """Make every leg actuator a torque motor with ctrlrange (and any forcerange) +-limit.

    Modifies ``m`` in place. Returns one line per actuator that changed (summarised in
    ``ctx.info``).
    """
    converted: list[str] = []
    kinds: set[str] = set()
    for jn, a, lim in zip(joint_names, act_ids, torque):
        aname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
        if not _is_plain_motor(m, a):
            kinds.add(_describe_actuator(m, a))
            converted.append(
                f"{aname} (joint {jn}): {_describe_actuator(m, a)} -> torque motor, "
                f"ctrlrange +-{lim:g}"
            )
            _make_torque_motor(m, a)
        elif not (
            m.actuator_ctrllimited[a] and np.allclose(m.actuator_ctrlrange[a], [-lim, lim])
        ):
            converted.append(f"{aname} (joint {jn}): motor ctrlrange set to +-{lim:g}")
        m.actuator_ctrllimited[a] = 1
        m.actuator_ctrlrange[a] = (-lim, lim)
        if m.actuator_forcelimited[a]:
            m.actuator_forcerange[a] = (-lim, lim)
    if converted:
        ctx.info.append(f"{len(converted)} leg actuators ({'; '.join(sorted(kinds))}) -> torque "
                        "motors limited to torque_limits (quad_jax computes the PD torques)")
    return tuple(converted)


class Feet(typing.NamedTuple):
    """The foot geoms (spheres) and the optional foot sites, in leg order."""

    geom_ids: tuple[int, ...]
    geom_names: tuple[str, ...]  # geom name, or "<body>:sphere" when chosen via foot_body
    radii: tuple[float, ...]
    site_ids: Optional[tuple[int, ...]]
    site_names: Optional[tuple[str, ...]]


def resolve_feet(ctx: Ctx, m: mujoco.MjModel, legs: list[_LegModel]) -> Feet:
    """Find each leg's foot sphere (four distinct ones) and, if given, its foot site."""
    foot_geom_ids: list[int] = []
    foot_geom_names: list[str] = []
    for leg_name, leg in zip(LEG_NAMES, legs):
        gid, gname = _foot_geom(ctx, m, leg_name, leg)
        if gid in foot_geom_ids:
            raise ctx.err(f"legs.{leg_name}.foot_geom", f"foot geom {gname!r} used by two legs")
        foot_geom_ids.append(gid)
        foot_geom_names.append(gname)
    site_ids, site_names = _foot_sites(ctx, m, legs)
    return Feet(
        geom_ids=tuple(foot_geom_ids),
        geom_names=tuple(foot_geom_names),
        radii=tuple(float(m.geom_size[g, 0]) for g in foot_geom_ids),
        site_ids=site_ids,
        site_names=site_names,
    )


def _foot_geom(ctx: Ctx, m: mujoco.MjModel, leg_name: str, leg: _LegModel) -> tuple[int, str]:
    """The foot geom of one leg, named by foot_geom or foot_body, or else found from
    foot_site alone: a colliding sphere."""
    if leg.foot_geom is not None and leg.foot_body is not None or (
            leg.foot_geom is None and leg.foot_body is None and leg.foot_site is None):
        raise ctx.err(
            f"legs.{leg_name}",
            "give one of foot_geom (a geom name), foot_body (a body whose colliding sphere "
            "is the foot) or foot_site alone (a site on the foot); got "
            f"foot_geom={leg.foot_geom!r}, foot_body={leg.foot_body!r}")
    if leg.foot_geom is not None:
        gid = find(ctx, m, "geom", leg.foot_geom, f"legs.{leg_name}.foot_geom")
        gname = leg.foot_geom
    elif leg.foot_body is not None:
        gid = _foot_body_sphere(ctx, m, leg_name, leg.foot_body)
        gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"{leg.foot_body}:sphere"
    else:
        gid = _foot_site_sphere(ctx, m, leg_name, leg.foot_site)
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[gid]))
        gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"{body}:sphere"
    if m.geom_type[gid] != mujoco.mjtGeom.mjGEOM_SPHERE:
        raise ctx.err(f"legs.{leg_name}.foot_geom", f"foot geom {gname!r} must be a sphere")
    if not (m.geom_contype[gid] or m.geom_conaffinity[gid]):
        raise ctx.err(
            f"legs.{leg_name}.foot_geom",
            f"foot geom {gname!r} has contype=conaffinity=0, so it never touches the floor",
        )
    return gid, gname


def _foot_body_sphere(ctx: Ctx, m: mujoco.MjModel, leg_name: str, body: str) -> int:
    """The one colliding sphere geom of body ``body``."""
    bid = find(ctx, m, "body", body, f"legs.{leg_name}.foot_body")
    spheres = _colliding_spheres(m, bid)
    if len(spheres) != 1:
        raise ctx.err(
            f"legs.{leg_name}.foot_body",
            f"body {body!r} must hold exactly one colliding sphere geom, "
            f"found {len(spheres)}; use foot_geom to name the foot geom",
        )
    return spheres[0]


def _colliding_spheres(m: mujoco.MjModel, body: int) -> list[int]:
    return [g for g in range(m.ngeom)
            if m.geom_bodyid[g] == body and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
            and (m.geom_contype[g] or m.geom_conaffinity[g])]


def _foot_site_sphere(ctx: Ctx, m: mujoco.MjModel, leg_name: str, site: str) -> int:
    """The colliding sphere of a foot named by its site alone: the one on the site's body
    (of several, the nearest to the site), which must contain the site."""
    field = f"legs.{leg_name}.foot_site"
    sid = find(ctx, m, "site", site, field)
    body = int(m.site_bodyid[sid])
    spheres = _colliding_spheres(m, body)
    if not spheres:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
        raise ctx.err(field, f"site {site!r} is on body {name!r}, which holds no colliding "
                             "sphere geom; name the foot with foot_geom or foot_body")
    distance = {g: float(np.linalg.norm(m.geom_pos[g] - m.site_pos[sid])) for g in spheres}
    gid = min(spheres, key=distance.get)
    if distance[gid] > m.geom_size[gid, 0]:
        raise ctx.err(field, f"site {site!r} lies {distance[gid]:.4f} m from the centre of the "
                             f"nearest foot sphere on its body (radius {m.geom_size[gid, 0]:.4f} "
                             "m), outside it; name the foot with foot_geom")
    return gid


def _foot_sites(
    ctx: Ctx, m: mujoco.MjModel, legs: list[_LegModel]
) -> tuple[Optional[tuple[int, ...]], Optional[tuple[str, ...]]]:
    """Ids and names of the foot sites, given for all legs or none (then None, None)."""
    sites_given = [leg.foot_site is not None for leg in legs]
    if not any(sites_given):
        return None, None
    if not all(sites_given):
        missing = [n for n, g in zip(LEG_NAMES, sites_given) if not g]
        raise ctx.err(
            "legs", f"foot_site must be given for all legs or none; missing for {missing}"
        )
    ids = []
    for leg_name, leg in zip(LEG_NAMES, legs):
        sid = find(ctx, m, "site", leg.foot_site, f"legs.{leg_name}.foot_site")
        ids.append(sid)
    return tuple(ids), tuple(leg.foot_site for leg in legs)


def imu_site(m: mujoco.MjModel) -> Optional[int]:
    """The site named "imu", if the model has one."""
    imu = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu")
    return imu if imu >= 0 else None


def floor_geom(ctx: Ctx, m: mujoco.MjModel) -> int:
    """The geom named "floor", else the first plane in the worldbody."""
    floor_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor_id >= 0:
        return floor_id
    planes = [
        g
        for g in range(m.ngeom)
        if m.geom_bodyid[g] == 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE
    ]
    if not planes:
        raise ctx.err("mjcf", f"{ctx.mjcf_name} has no floor (a plane geom in worldbody); "
                              "give the scene file that adds one (e.g. Menagerie's scene.xml)")
    return planes[0]
