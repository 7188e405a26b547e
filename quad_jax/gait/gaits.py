"""Leg order, swing curve names and the named gait tables (data only: no JAX, so configs can use it).

Offsets are listed in the leg order 0 FR, 1 FL, 2 RR, 3 RL; how they become
phases is :mod:`quad_jax.gait.phase`.
"""

from __future__ import annotations

from typing import NamedTuple

LEG_NAMES = ("FR", "FL", "RR", "RL")
NUM_LEGS = 4
FR, FL, RR, RL = range(NUM_LEGS)
# +1 for legs on the robot's left (y > 0), -1 for the right.
LEG_SIDES = (-1.0, 1.0, -1.0, 1.0)
# +1 for front legs, -1 for rear legs.
LEG_ENDS = (1.0, 1.0, -1.0, -1.0)
# The swing curves of quad_jax.gait.swing.
SWING_TYPES = ("sine", "bezier")


class GaitPattern(NamedTuple):
    """A named gait: per-leg phase offsets (FR, FL, RR, RL) and the stance duty."""

    offsets: tuple
    duty: float
    description: str


GAITS = {
    # The tutorial's trot: diagonal pairs FR+RL and FL+RR, half a period apart.
    "trot": GaitPattern((0.0, 0.5, 0.5, 0.0), 0.5, "diagonal pairs FR+RL / FL+RR"),
    # Pace: lateral pairs FR+RR and FL+RL.
    "pace": GaitPattern((0.0, 0.5, 0.0, 0.5), 0.5, "lateral pairs FR+RR / FL+RL"),
    # Bound: front pair, then rear pair.
    "bound": GaitPattern((0.0, 0.0, 0.5, 0.5), 0.4, "front pair / rear pair"),
    # Pronk: all four legs together.
    "pronk": GaitPattern((0.0, 0.0, 0.0, 0.0), 0.4, "all legs together"),
    # Lateral-sequence walk, touch-downs RL -> FL -> RR -> FR a quarter period apart
    # (each hind foot followed by its same-side fore foot); duty 0.75 keeps three
    # feet on the ground at all times (statically stable).
    "walk": GaitPattern((0.0, 0.5, 0.25, 0.75), 0.75, "lateral sequence RL, FL, RR, FR"),
    # Transverse gallop (Cheetah-Software table converted to our convention):
    # touch-downs RR -> RL -> FR -> FL.
    "gallop": GaitPattern((0.0, 0.8, 0.3, 0.1), 0.4, "transverse: RR, RL, FR, FL"),
}


def get_gait(name: str) -> GaitPattern:
    """Look up a named gait.

    Raises:
      ValueError: naming the unknown gait and the known ones.
    """
    try:
        return GAITS[name]
    except KeyError:
        raise ValueError(
            f"unknown gait name {name!r}; known gaits: {', '.join(sorted(GAITS))}"
        ) from None
