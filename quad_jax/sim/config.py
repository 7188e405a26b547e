"""The simulation's settings as data (no JAX): rollout settings, randomisation ranges, pushes.

:class:`SimConfig` is the static set-up of :class:`quad_jax.sim.rollout.Simulator`;
:class:`DomainRanges` and :class:`PushRanges` are the sampling ranges of
:mod:`quad_jax.sim.randomize` and the YAML config's ``randomization`` and ``push`` sections.
"""

from __future__ import annotations

import dataclasses

from pydantic import ConfigDict, field_validator

from quad_jax.core.yaml_io import Range, StrictModel, check_range
from quad_jax.gait.gaits import SWING_TYPES
from quad_jax.robot.standing import FALL_TILT

REMAT_MODES = ("physics", "control", None)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static rollout settings.

    Attributes:
      duration: simulated gait time after start-up, s.
      control_decimation: physics steps per control update (1 = PD at the
        physics rate, 250 Hz for a 0.004 s timestep).
      swing_type: ``"sine"`` or ``"bezier"``.
      ramp_time: the joint targets blend from the settled stance into the gait
        over this time, s (a soft start instead of a jolt).
      settle_time: the robot stands under PD for this long (native MuJoCo, once,
        at construction) before every rollout starts, s.
      fall_height_fraction: fallen when the base is below this fraction of its
        nominal height.
      fall_tilt: fallen when the base tilts more than this from upright, rad.
      contact_threshold: a foot within this distance of the floor is in contact, m.
      truncation_window: if set, gradients are stopped between windows of this
        many control steps (truncated backpropagation through time).
      window_steps: if set, :meth:`Simulator.windowed_rollout` backpropagates only
        through ``window_count`` windows of this many control steps, started from
        states of a forward pass without gradient (see that method).
      window_count: windows backpropagated per :meth:`Simulator.windowed_rollout`.
      backward_contact_timeconst: if set, each physics step's gradient is that of the
        same step with softer contacts (this solref time constant, s, and
        ``backward_contact_margin`` added to every geom's margin, m), while its value
        stays the exact step's (straight-through: ``sg(f) + f_soft - sg(f_soft)``).
        The forward pass runs both steps.
      backward_contact_margin: see ``backward_contact_timeconst``.
      warmup: gait time excluded from the speed, energy and stability metrics
        (the start-up transient), s. Falls during the warm-up still count.
      gravity_feedforward: add ``J(q_des)^T f`` with ``f``'s vertical part
        ``m g / n_stance`` (leaning by the gait's ``axial_support``) to the PD
        torque of every planned-stance leg, so the legs carry the body's weight
        without the PD having to sag into it first.
      remat: ``"physics"`` recomputes each ``mjx.step`` in the backward pass
        instead of storing its intermediates other than matrix products
        (``jax.checkpoint`` with ``dots_saveable``): less memory
        and, on CPU, a faster gradient (the stored residuals cost more memory
        traffic than the recomputation; see ``experiments/bench_gradient.py``);
        ``"control"`` does the same for the whole control step (planner, IK,
        PD and the physics sub-steps); ``None`` stores everything. Forward
        values are identical.
      dot_matmul_jvp: differentiate MJX's unrolled 3x3 matrix products with dot
        products (:mod:`quad_jax.sim.mjx_grad`): the same values and gradients, a
        cheaper backward pass.
    """

    duration: float = 4.0
    control_decimation: int = 1
    swing_type: str = "bezier"
    ramp_time: float = 0.25
    settle_time: float = 0.5
    fall_height_fraction: float = 0.5
    fall_tilt: float = FALL_TILT
    contact_threshold: float = 0.01
    truncation_window: int | None = None
    window_steps: int | None = None
    window_count: int = 2
    backward_contact_timeconst: float | None = None
    backward_contact_margin: float = 0.0
    warmup: float = 0.0
    gravity_feedforward: bool = True
    remat: str | None = "physics"
    dot_matmul_jvp: bool = True

    def __post_init__(self):
        if self.remat not in REMAT_MODES:
            raise ValueError(f"SimConfig.remat = {self.remat!r}; allowed: {REMAT_MODES}")
        if self.swing_type not in SWING_TYPES:
            raise ValueError(f"SimConfig.swing_type = {self.swing_type!r}; allowed: {SWING_TYPES}")
        if self.duration <= 0:
            raise ValueError(f"SimConfig.duration must be > 0 s, got {self.duration}")
        if self.control_decimation < 1:
            raise ValueError(
                f"SimConfig.control_decimation must be >= 1, got {self.control_decimation}")
        if not 0.0 <= self.warmup < self.duration:
            raise ValueError(
                f"SimConfig.warmup = {self.warmup} s must be in [0, duration={self.duration})")
        if self.truncation_window is not None and self.truncation_window < 1:
            raise ValueError(
                f"SimConfig.truncation_window must be >= 1 or None, got {self.truncation_window}")
        if self.window_steps is not None and self.window_steps < 1:
            raise ValueError(f"SimConfig.window_steps must be >= 1 or None, got {self.window_steps}")
        if self.backward_contact_timeconst is not None and not self.backward_contact_timeconst > 0:
            raise ValueError("SimConfig.backward_contact_timeconst must be > 0 s or None, got "
                             f"{self.backward_contact_timeconst}")
        if self.window_count < 1:
            raise ValueError(f"SimConfig.window_count must be >= 1, got {self.window_count}")


class DomainRanges(StrictModel):
    """Uniform sampling ranges ``[low, high]`` (also the config's ``randomization`` ranges).

    Attributes:
      friction: sliding friction coefficient of every geom (MuJoCo takes the max
        of the two contacting geoms, so this is the foot-ground friction).
      mass_scale: per-body mass multiplier (inertia scaled by the same factor).
      payload: extra mass on the base body, kg.
      motor_strength: multiplier on every actuator's gear (torque per control).
    """

    model_config = ConfigDict(frozen=True)

    friction: Range = [0.7, 1.1]
    mass_scale: Range = [0.95, 1.05]
    payload: Range = [0.0, 1.0]
    motor_strength: Range = [0.95, 1.05]

    @field_validator("friction", "mass_scale", "payload", "motor_strength")
    @classmethod
    def _within_domain(cls, v, info):
        low, high, open_low = _DOMAINS[info.field_name]
        return check_range(f"randomization.{info.field_name}", v, low, high, open_low)


_DOMAINS = {"friction": (0.0, 10.0, True), "mass_scale": (0.0, 10.0, True),
            "payload": (0.0, 1e3, False), "motor_strength": (0.0, 10.0, True)}


class PushSection(StrictModel):
    """Random pushes on the base: start time (s after the rollout starts), duration (s),
    horizontal force (N); the config's ``push`` sections."""

    model_config = ConfigDict(frozen=True)

    force: Range = [20.0, 60.0]
    start: Range = [1.0, 2.0]
    duration: Range = [0.1, 0.2]

    @field_validator("force", "start", "duration")
    @classmethod
    def _within_domain(cls, v, info):
        low, high = {"force": (0.0, 1e5), "start": (0.0, 120.0),
                     "duration": (0.0, 120.0)}[info.field_name]
        return check_range(f"push.{info.field_name}", v, low, high)


class PushRanges(PushSection):
    """:class:`PushSection` plus the push directions."""

    lateral: bool = True  # False: forward/backward pushes only (sagittal robots)
