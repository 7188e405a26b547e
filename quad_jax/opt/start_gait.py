"""The optimiser's starting gait, its trot as a physics check, and the timestep that keeps
it finite.

:func:`initial_gait` is the configured starting gait on a robot. With one solver iteration (all that MJX differentiates) a heavy body on light legs can make
the physics diverge when the feet strike. :func:`trot_test` walks the trot that ``quad-jax
optimize`` starts from in native MuJoCo; :func:`with_stable_timestep` gives a robot whose
MJX preparation changed its model the first of
:data:`~quad_jax.robot.mjx_prepare.STABLE_TIMESTEPS` at which that trot stays finite. The
jobs (optimize, simulate, robot check) apply it after loading a robot.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from quad_jax.opt.config import OptimizeConfig
from quad_jax.gait.planner import GaitParams
from quad_jax.robot.mjx_prepare import STABLE_TIMESTEPS
from quad_jax.robot.spec import Robot
from quad_jax.sim import native
from quad_jax.sim.rollout import SimConfig, Simulator

__all__ = ["TROT_SECONDS", "initial_gait", "trot_test", "with_stable_timestep"]

TROT_SECONDS = 2.0  # s of the trot test


def initial_gait(sim: Simulator, cfg: OptimizeConfig) -> GaitParams:
    """The configured starting gait on this robot."""
    g = cfg.initial_gait
    overrides = {k: v for k, v in g.model_dump().items() if k != "name" and v is not None}
    return sim.default_gait(g.name, **overrides)


def trot_test(robot: Robot, seconds: float = TROT_SECONDS) -> dict:
    """Walk the trot that ``quad-jax optimize`` starts from by default (its config's
    ``initial_gait``) for ``seconds`` in native MuJoCo with the model's solver settings.
    ``diverged``: the physics became unstable (MuJoCo found the accelerations unstable,
    so the native rollout's state is NaN from there); a fall alone is the gait's, not the
    physics', problem."""
    sim = Simulator(robot, SimConfig(duration=seconds))
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _: None)  # the log says it; no stderr, no log file
    try:
        log, metrics = native.native_rollout(sim, initial_gait(sim, OptimizeConfig()))
    finally:
        mujoco.set_mju_user_warning(previous)
    finite = bool(np.all(np.isfinite(log.qpos)))
    return {"seconds": seconds, "timestep_s": float(robot.mj_model.opt.timestep),
            "diverged": not finite, "fell": bool(metrics["fell"]),
            "mean_forward_velocity": metrics["mean_forward_velocity"]}


def with_stable_timestep(robot: Robot) -> Robot:
    """``robot``, or, if its starting trot diverges at the prepared timestep, the same
    robot with the first of :data:`STABLE_TIMESTEPS` at which it does not, the change noted
    in ``prepared`` (in place of the preparation's timestep line). Robots that the
    preparation left alone (the built-ins), whose spec sets the timestep, or that were
    checked already are returned as they are. If every timestep diverges, the robot keeps
    its timestep and a note says so."""
    if not robot.prepared or robot.timestep_fixed:
        return robot
    m = robot.mj_model
    first = float(m.opt.timestep)
    if not trot_test(robot)["diverged"]:
        return dataclasses.replace(robot, timestep_fixed=True)
    for step in (s for s in STABLE_TIMESTEPS if s < first):
        m.opt.timestep = step
        if not trot_test(robot)["diverged"]:
            kept = tuple(c for c in robot.prepared if not c.startswith("timestep "))
            mjcf_step = next((c.split()[1] for c in robot.prepared if c.startswith("timestep ")),
                             f"{first:g}")
            change = (f"timestep {mjcf_step} -> {step:g} s (at {first:g} s the starting trot "
                      "diverges with one solver iteration)")
            spec = dataclasses.replace(robot.spec, timestep=step)
            return dataclasses.replace(robot, spec=spec, prepared=kept + (change,),
                                       timestep_fixed=True)
    m.opt.timestep = first
    note = (f"the starting trot diverges at every timestep tried ({first:g}, "
            f"{', '.join(f'{s:g}' for s in STABLE_TIMESTEPS)} s); set a smaller 'timestep'")
    return dataclasses.replace(robot, notes=robot.notes + (note,), timestep_fixed=True)
