"""The gait phase and contact schedule of each leg.

Phase convention (the tutorial's): ``phase = (t / step_time + offset) mod 1``.
A leg is in stance for ``phase in [0, duty)`` and in swing for
``phase in [duty, 1)``. Touch-down happens at phase 0, i.e. at
``t / step_time = -offset (mod 1)``: a LARGER offset touches down EARLIER.
"""

from __future__ import annotations

import jax.numpy as jnp

from quad_jax.gait import fastmath


def leg_phase(t, step_time, offset):
    """Gait phase in [0, 1) of one leg at time ``t`` (the tutorial's formula)."""
    return fastmath.fractional_part(t / step_time + offset)


def leg_phases(t, step_time, offsets):
    """Phases of all legs, shape ``(4,)``."""
    return leg_phase(t, step_time, jnp.asarray(offsets))


def in_stance(phase, duty):
    """Whether a leg at ``phase`` is scheduled to be on the ground."""
    return phase < duty


def contact_schedule(t, step_time, offsets, duty):
    """Planned stance (True) / swing (False) of every leg at times ``t``.

    Args:
      t: times, shape ``(T,)``.
      step_time: gait period, s.
      offsets: phase offsets, shape ``(4,)``.
      duty: stance fraction in (0, 1).

    Returns:
      Boolean array ``(T, 4)``.
    """
    phases = leg_phase(jnp.asarray(t)[:, None], step_time, jnp.asarray(offsets)[None, :])
    return in_stance(phases, duty)
