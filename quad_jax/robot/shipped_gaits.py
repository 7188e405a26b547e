"""The gaits shipped with the built-in robots: the one place that knows their path rule.

A built-in robot ``<name>`` (:data:`quad_jax.robot.loader.BUILTIN_ROBOTS`) may ship
``quad_jax/robot/models/<name>_gait.yaml`` (package data next to its spec): a best gait written
by ``quad-jax optimize`` and verified on unseen pushed rollouts, with a header comment
naming the command that produced it (docs/results.md, "Shipped gaits").
``quad-jax simulate`` and ``quad-jax replay`` run it when no ``--gait`` is given
(:func:`quad_jax.jobs.simulate.prepare`); a user robot spec keeps the default trot.
"""

from __future__ import annotations

from pathlib import Path

from quad_jax.robot.loader import BUILTIN_ROBOTS, builtin_spec_path

SHIPPED_GAIT_SUFFIX = "_gait.yaml"


def shipped_gait_path(robot_name: str) -> Path | None:
    """The shipped gait YAML of a built-in robot, or None (not a built-in, or none shipped)."""
    if robot_name not in BUILTIN_ROBOTS:
        return None
    path = builtin_spec_path(robot_name).with_name(robot_name + SHIPPED_GAIT_SUFFIX)
    return path if path.is_file() else None


def shipped_gait_of(robot) -> Path | None:
    """The shipped gait of a loaded :class:`~quad_jax.robot.loader.Robot`, or None.

    Only a built-in robot has one: a robot whose spec file is the built-in spec of its
    name. A user spec named like a built-in (e.g. ``name: go1`` in another file) has none.
    """
    name = robot.spec.name
    path = shipped_gait_path(name)
    if path is None or robot.spec_path is None:
        return None
    if Path(robot.spec_path).resolve() != builtin_spec_path(name).resolve():
        return None
    return path


def display_path(path) -> str:
    """A shipped gait's path as the package names it, e.g. ``quad_jax/robot/models/go1_gait.yaml``."""
    root = Path(__file__).resolve().parents[2]
    try:
        return Path(path).resolve().relative_to(root).as_posix()
    except ValueError:
        return str(path)


__all__ = ["shipped_gait_path", "shipped_gait_of", "display_path", "SHIPPED_GAIT_SUFFIX"]
