"""Preparing a MuJoCo model for batched, differentiable MJX rollouts.

Models written for native MuJoCo (full collision geometry, elliptic friction cones, many
solver iterations, a 2 ms timestep) run orders of magnitude slower in MJX than they need
to for gait optimisation, and their gradients are poor. :func:`prepare_for_mjx` changes
them the way MJX variants of models are made: only the feet (and geoms the user keeps)
collide, and only with the floor; pyramidal cones (with an impratio of 1 when the model's
was chosen for elliptic ones); one solver iteration (first-order
gradients need it) with a few line-search iterations; feet with at most sliding friction;
the control timestep :data:`CONTROL_TIMESTEP`. Each change it makes is described in one
line; a model that already has these settings is left as it is. A loaded robot that does
not stand still with these settings gets a longer line search
(:data:`STANDING_LS_ITERATIONS`, tried by :func:`quad_jax.robot.loader.load_robot`; MJX
differentiates only a single solver iteration, so that stays); one whose starting trot
makes the physics diverge at :data:`CONTROL_TIMESTEP` gets the first of
:data:`STABLE_TIMESTEPS` at which it does not (a heavy body on light legs needs it).
"""

from __future__ import annotations

import mujoco

__all__ = ["CONTROL_TIMESTEP", "SOLVER_ITERATIONS", "LS_ITERATIONS", "STANDING_LS_ITERATIONS",
           "STABLE_TIMESTEPS", "prepare_for_mjx",
           "unprepared_settings"]

CONTROL_TIMESTEP = 0.004  # s: the physics and PD rate of prepared models (250 Hz)
SOLVER_ITERATIONS = 1
LS_ITERATIONS = 5
STANDING_LS_ITERATIONS = (10, 20)  # tried in order for a robot that does not stand with 5
STABLE_TIMESTEPS = (0.003, 0.002)  # s, tried in order for a robot whose trot diverges
FOOT_CONDIM = 3  # normal force and sliding friction (no torsional or rolling friction)


def prepare_for_mjx(m: mujoco.MjModel, feet: tuple[int, ...], floor: int,
                    keep: tuple[int, ...] = (), timestep: float | None = None) -> tuple[str, ...]:
    """Change ``m`` in place for MJX; return one line per change made.

    Args:
      m: the model.
      feet: the foot geoms (they keep colliding, with the floor only).
      floor: the floor geom.
      keep: further geoms that keep colliding with the floor.
      timestep: the physics timestep, s (default :data:`CONTROL_TIMESTEP`).
    """
    changes = [_collisions(m, tuple(feet) + tuple(keep), floor)]
    if m.opt.cone != mujoco.mjtCone.mjCONE_PYRAMIDAL:
        m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        changes.append("friction cones: elliptic -> pyramidal")
        if m.opt.impratio > 1.0:
            # Chosen for elliptic cones; MuJoCo's documentation advises against high values
            # with pyramidal ones (they mix normal and friction directions).
            changes.append(f"impratio {m.opt.impratio:g} -> 1 (with the pyramidal cones)")
            m.opt.impratio = 1.0
    for name, value in (("iterations", SOLVER_ITERATIONS), ("ls_iterations", LS_ITERATIONS),
                        ("noslip_iterations", 0)):  # MJX has no noslip solver
        if getattr(m.opt, name) != value:
            changes.append(f"solver {name} {getattr(m.opt, name)} -> {value}")
            setattr(m.opt, name, value)
    condims = sorted({int(m.geom_condim[g]) for g in feet if m.geom_condim[g] > FOOT_CONDIM})
    if condims:
        m.geom_condim[list(feet)] = [min(int(m.geom_condim[g]), FOOT_CONDIM) for g in feet]
        changes.append(f"foot contact dimension {'/'.join(map(str, condims))} -> {FOOT_CONDIM} "
                       "(sliding friction only)")
    step = CONTROL_TIMESTEP if timestep is None else float(timestep)
    if m.opt.timestep != step:
        changes.append(f"timestep {m.opt.timestep:g} -> {step:g} s")
        m.opt.timestep = step
    return tuple(c for c in changes if c)


def _collisions(m: mujoco.MjModel, colliding: tuple[int, ...], floor: int) -> str:
    """Make ``colliding`` collide with the floor only (contype 0, conaffinity 1; the floor
    contype 1, conaffinity 0, as in the built-in robots) and every other geom with
    nothing; describe the change."""
    want_type = [0] * m.ngeom
    want_affinity = [0] * m.ngeom
    for g in colliding:
        want_affinity[g] = 1
    want_type[floor] = 1
    dropped = [g for g in range(m.ngeom) if g != floor and g not in colliding
               and (m.geom_contype[g] or m.geom_conaffinity[g])]
    changed = any(int(m.geom_contype[g]) != want_type[g]
                  or int(m.geom_conaffinity[g]) != want_affinity[g] for g in range(m.ngeom))
    m.geom_contype[:] = want_type
    m.geom_conaffinity[:] = want_affinity
    pairs = f"; {m.npair} explicit contact pairs kept" if m.npair else ""
    if dropped:
        return (f"collisions: {len(dropped)} geoms no longer collide; only the "
                f"{len(colliding)} feet/kept geoms touch the floor{pairs}")
    return f"collision bits: the feet/kept geoms touch the floor only{pairs}" if changed else ""


def unprepared_settings(m: mujoco.MjModel, feet: tuple[int, ...], floor: int) -> list[str]:
    """What :func:`prepare_for_mjx` would change that costs MJX speed or gradients (for a
    warning when a model is kept as it is)."""
    out = []
    others = [g for g in range(m.ngeom) if g != floor and g not in feet
              and (m.geom_contype[g] or m.geom_conaffinity[g])]
    if others:
        out.append(f"{len(others)} colliding geoms besides the feet")
    if m.opt.cone != mujoco.mjtCone.mjCONE_PYRAMIDAL:
        out.append("elliptic friction cones")
    if m.opt.iterations != SOLVER_ITERATIONS:
        out.append(f"{m.opt.iterations} solver iterations (first-order gradients need "
                   f"{SOLVER_ITERATIONS})")
    if m.opt.timestep < CONTROL_TIMESTEP:
        out.append(f"timestep {m.opt.timestep:g} s ({CONTROL_TIMESTEP / m.opt.timestep:.1f}x "
                   "the steps per simulated second)")
    return out
