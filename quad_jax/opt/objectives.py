"""The gait objective: a weighted sum of named terms computed from rollout metrics.

Every term is logged. Terms that would have zero or undefined gradients use
smooth surrogates: falls enter through ``fall_risk`` (see
:func:`quad_jax.sim.metrics.rollout_metrics`), not the 0/1 flag.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
from quad_jax.opt.config import ObjectiveWeights




@dataclasses.dataclass(frozen=True)
class Objective:
    """Speed tracking plus efficiency and stability, weighted.

    Attributes:
      target_speed: commanded forward speed, m/s (> 0).
      weights: term weights.
    """

    target_speed: float = 1.0
    weights: ObjectiveWeights = ObjectiveWeights()

    def __post_init__(self):
        if not self.target_speed > 0:
            raise ValueError(f"objective.target_speed must be > 0 m/s, got {self.target_speed}")

    def terms(self, metrics: dict, target_height=None) -> dict:
        """Weighted cost terms of one rollout's metrics (a dict of scalars)."""
        w = self.weights
        v = metrics["mean_forward_velocity"]
        speed = ((v - self.target_speed) / self.target_speed) ** 2
        height_scale = 1.0 if target_height is None else target_height
        return {
            "speed": w.speed * speed,
            "cost_of_transport": w.cost_of_transport * jnp.minimum(metrics["cost_of_transport"], 10.0),
            "stability": w.stability * (metrics["roll_rms"] ** 2 + metrics["pitch_rms"] ** 2),
            "height": w.height * (metrics["base_height_error"] / height_scale) ** 2,
            "slip": w.slip * metrics["foot_slip"],
            "torque_saturation": w.torque_saturation * metrics["torque_saturation"],
            "fall": w.fall * metrics["fall_risk"],
            "drift": w.drift * (metrics["lateral_drift"] ** 2 + metrics["yaw_drift"] ** 2),
        }

    def __call__(self, metrics: dict, target_height=None):
        """Total cost and the dict of weighted terms."""
        terms = self.terms(metrics, target_height)
        return sum(terms.values()), terms


TERM_NAMES = tuple(ObjectiveWeights.model_fields)
