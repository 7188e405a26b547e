"""The optimiser's YAML config: schema, defaults, ``--set`` overrides, validation.

Every section and key is checked (unknown keys are errors naming the field);
``load_optimize_config(None)`` is the built-in default: the ``planar`` robot's
trot optimised for a commanded 1.0 m/s. Every number has a finite range (NaN and
infinity are refused everywhere); sizes have upper bounds so that a typo cannot
ask for more rollouts than a machine holds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import yaml
from pydantic import ConfigDict, Field, field_validator, model_validator

from quad_jax.core.files import atomic_write_text
from quad_jax.gait.gaits import GAITS
from quad_jax.sim.config import DomainRanges, PushSection, SimConfig
from quad_jax.core.yaml_io import (ConfigError, Range, StrictModel, check_range, parse_yaml_value,
                              read_yaml, validate)

# Gradient estimators (quad_jax.opt.estimators).
ESTIMATORS = ("first_order", "zeroth_order", "hybrid")
# The search space's fields (quad_jax.opt.search_space).
SCALAR_FIELDS = ("step_time", "step_length", "step_height", "z_base", "duty", "penetration",
                 "axial_support", "stance_stiffness", "stance_damping")
ALWAYS_OPTIMISED = ("step_length", "step_height", "swing_controls")
OPTIONAL_FIELDS = ("step_time", "duty", "z_base", "penetration", "axial_support",
                   "stance_stiffness", "stance_damping", "offsets")
# Not a field: one swing control polygon per leg, (4, N - 4, 2), instead of a shared one.
PER_LEG_SWING = "per_leg_swing"
OFFSET_SCALE = 0.25  # cycles per unit of theta
OPTIMISE_CHOICES = OPTIONAL_FIELDS + (PER_LEG_SWING,)


_MAX_WEIGHT = 1e6


class ObjectiveWeights(StrictModel):
    """Weights of the named cost terms (0 disables a term); also the config's
    ``objective.weights`` section."""

    model_config = ConfigDict(frozen=True)

    speed: float = Field(50.0, ge=0.0, le=_MAX_WEIGHT)  # ((v - v_cmd) / v_cmd)^2
    cost_of_transport: float = Field(3.0, ge=0.0, le=_MAX_WEIGHT)  # E / (m g d)
    stability: float = Field(2.0, ge=0.0, le=_MAX_WEIGHT)  # roll_rms^2 + pitch_rms^2, rad^2
    height: float = Field(20.0, ge=0.0, le=_MAX_WEIGHT)  # (height error / target height)^2
    slip: float = Field(0.5, ge=0.0, le=_MAX_WEIGHT)  # mean contact foot speed, m/s
    torque_saturation: float = Field(2.0, ge=0.0, le=_MAX_WEIGHT)  # joint-steps at the limit
    fall: float = Field(5.0, ge=0.0, le=_MAX_WEIGHT)  # smooth fall surrogate
    drift: float = Field(1.0, ge=0.0, le=_MAX_WEIGHT)  # lateral^2 + yaw drift^2 (free bases)


OPTIMIZERS = ("adam", "adamw", "sgd", "lamb")
SCHEDULES = ("constant", "cosine", "warmup_cosine")
SELECTION_METRICS = ("objective", "cost_of_transport")


MAX_SEED = 2**32 - 1  # PRNGKey seeds are 32-bit




def _one_of(kind: str, value: str, allowed) -> str:
    if value not in allowed:
        raise ValueError(f"unknown {kind} {value!r}; allowed: {', '.join(allowed)}")
    return value


_SIM = SimConfig()


class SimSection(StrictModel):
    """The settable part of the training rollouts' :class:`~quad_jax.sim.rollout.SimConfig` (the
    other fields keep SimConfig's values). A training rollout is shorter than a plain
    simulation's default and leaves its start-up transient out of the metrics."""

    duration: float = Field(3.0, gt=0.0, le=60.0)
    warmup: float = Field(1.0, ge=0.0, le=60.0)
    control_decimation: int = Field(_SIM.control_decimation, ge=1, le=20)
    truncation_window: int | None = Field(_SIM.truncation_window, ge=1, le=100000)
    # Gradients from one window of 125 control steps (0.5 s at 250 Hz) per rollout:
    # see docs/estimators.md (gradient quality and the comparison with CMA-ES).
    window_steps: int | None = Field(125, ge=1, le=100000)
    window_count: int = Field(1, ge=1, le=1000)
    gravity_feedforward: bool = _SIM.gravity_feedforward
    remat: Literal["physics", "control"] | None = _SIM.remat

    @model_validator(mode="after")
    def _one_kind_of_window(self):
        if self.window_steps is not None and self.truncation_window is not None:
            raise ValueError(f"sim.window_steps = {self.window_steps} and sim.truncation_window "
                             f"= {self.truncation_window}: set at most one of them")
        return self


class GaitStart(StrictModel):
    """Initial gait: a named pattern plus overrides (null: the pattern's or the robot's
    value, e.g. the robot's stance depth for z_base)."""

    name: str = "trot"
    step_time: float | None = Field(0.4, ge=0.05, le=10.0)
    step_length: float | None = Field(0.16, ge=0.0, le=10.0)
    step_height: float | None = Field(0.06, ge=0.0, le=10.0)
    z_base: float | None = Field(None, gt=0.0, le=10.0)
    duty: float | None = Field(None, ge=0.05, le=0.95)
    axial_support: float | None = Field(None, ge=-2.0, le=2.0)
    stance_stiffness: float | None = Field(None, gt=0.0, le=10.0)
    stance_damping: float | None = Field(None, gt=0.0, le=10.0)

    @field_validator("name")
    @classmethod
    def _known_gait(cls, v):
        return _one_of("gait name", v, sorted(GAITS))


class BoundsSection(StrictModel):
    step_time: Range | None = None
    step_length: Range | None = None
    step_height: Range | None = None
    z_base: Range | None = None
    duty: Range | None = None
    penetration: Range | None = None
    axial_support: Range | None = None
    stance_stiffness: Range | None = None
    stance_damping: Range | None = None
    swing_x: Range | None = None
    swing_lift: Range | None = None

    @field_validator("*")
    @classmethod
    def _pairs(cls, v, info):
        low, high, open_low = _BOUND_DOMAINS[info.field_name]
        return check_range(f"search_space.bounds.{info.field_name}", v, low, high, open_low)


# Where each field's search bounds may lie: (low, high, low excluded).
_BOUND_DOMAINS = {
    "step_time": (0.05, 10.0, False), "step_length": (0.0, 10.0, False),
    "step_height": (0.0, 10.0, False), "z_base": (0.0, 10.0, True),
    "duty": (0.05, 0.95, False), "penetration": (-10.0, 10.0, False),
    "axial_support": (-2.0, 2.0, False), "stance_stiffness": (0.0, 10.0, True),
    "stance_damping": (0.0, 10.0, True), "swing_x": (-10.0, 10.0, False),
    "swing_lift": (-10.0, 10.0, False),
}


class SearchSection(StrictModel):
    optimise: list[str] = ["step_time", "duty", "z_base", "axial_support"]
    bounds: BoundsSection = BoundsSection()

    @field_validator("optimise")
    @classmethod
    def _known(cls, v):
        bad = [f for f in v if f not in OPTIMISE_CHOICES]
        if bad:
            raise ValueError(f"unknown field(s) {bad}; allowed: {list(OPTIMISE_CHOICES)} "
                             "(step_length, step_height and swing_controls are always optimised)")
        return v


class ObjectiveSection(StrictModel):
    # m/s; None: the robot's walking speed (RobotSpec.walking_speed, planar: 1.0)
    target_speed: Optional[float] = Field(None, gt=0.0, le=10.0)
    weights: ObjectiveWeights = ObjectiveWeights()


class RandomizationSection(DomainRanges):
    """The ranges of :class:`~quad_jax.sim.randomize.DomainRanges`, models per candidate and the
    training pushes."""

    num_models: int = Field(1, ge=1, le=1024)
    # Random base pushes during training too (null: none), so that the gait is scored
    # as it is verified; each training rollout gets one push from these ranges.
    push: PushSection | None = PushSection()


class EstimatorSection(StrictModel):
    name: str = "first_order"
    num_pairs: int = Field(2, ge=1, le=256)
    sigma: float = Field(0.1, gt=0.0, le=10.0)
    bias_tolerance: float = Field(2.0, gt=0.0, le=1e6)

    @field_validator("name")
    @classmethod
    def _known(cls, v):
        return _one_of("estimator", v, ESTIMATORS)


class OptimizerSection(StrictModel):
    name: str = "adam"
    learning_rate: float = Field(0.08, gt=0.0, le=10.0)
    schedule: str = "cosine"
    warmup_iterations: int = Field(0, ge=0, le=100000)
    clip_norm: float | None = Field(2.0, gt=0.0, le=1e6)
    iterations: int = Field(40, ge=1, le=100000)

    @field_validator("name")
    @classmethod
    def _known_opt(cls, v):
        return _one_of("optimizer", v, OPTIMIZERS)

    @field_validator("schedule")
    @classmethod
    def _known_schedule(cls, v):
        return _one_of("schedule", v, SCHEDULES)


class PopulationSection(StrictModel):
    size: int = Field(16, ge=1, le=4096)
    spread: float = Field(0.5, ge=0.0, le=10.0)
    shard: bool = True
    # true: every candidate of a step sees the same randomised models, pushes and ES
    # perturbations (a fair ranking for selection); false: each candidate its own draws
    common_random_numbers: bool = True
    # Truncation selection between gradient steps (null: never): every `select_every`
    # iterations the worst `select_fraction` of the candidates restart from copies of the
    # best ones, jittered by `select_jitter` (std in the unconstrained search space).
    # At least one candidate is replaced when size >= 2; a single candidate is never replaced.
    select_every: int | None = Field(2, ge=1, le=100000)
    select_fraction: float = Field(0.25, gt=0.0, lt=1.0)
    select_jitter: float = Field(0.2, ge=0.0, le=10.0)
    # Selection within `islands` equal blocks of consecutive candidates only (1: the whole
    # population), so that one lineage cannot take every candidate; must divide `size`.
    islands: int = Field(1, ge=1, le=4096)

    @model_validator(mode="after")
    def _islands_divide_size(self):
        if self.size % self.islands:
            raise ValueError(f"population.islands = {self.islands} must divide "
                             f"population.size = {self.size}")
        return self


class EvaluationSection(StrictModel):
    num_rollouts: int = Field(32, ge=1, le=4096)
    seconds: float = Field(5.0, gt=0.0, le=120.0)
    seed: int = Field(2024, ge=0, le=MAX_SEED - 1)  # the selection uses seed + 1
    selection_models: int = Field(8, ge=1, le=1024)
    # The final selection scores the final population plus the best candidate of each of
    # the `selection_archive` iterations with the lowest training values (1: the best-so-far).
    selection_archive: int = Field(1, ge=1, le=1024)
    # What chooses the final gait: "objective" (the training objective), or
    # "cost_of_transport": the lowest CoT among candidates within
    # `selection_speed_tolerance` of the commanded speed that fall on no selection model
    # (the objective decides if none does).
    selection_metric: str = "objective"
    selection_speed_tolerance: float = Field(0.03, gt=0.0, le=1.0)
    # Length of the rollouts that choose the final gait (null: the training rollouts' length,
    # with the training pushes); a number gives rollouts of that length with the evaluation's
    # pushes, on models the verification never sees.
    selection_seconds: float | None = Field(5.0, gt=0.0, le=120.0)
    push: PushSection = PushSection()
    native: bool = True

    @field_validator("selection_metric")
    @classmethod
    def _known_selection_metric(cls, v):
        return _one_of("selection metric", v, SELECTION_METRICS)


class OutputSection(StrictModel):
    video: bool = True
    plots: bool = True


class OptimizeConfig(StrictModel):
    robot: str = "planar"
    seed: int = Field(0, ge=0, le=MAX_SEED)
    # CPU devices the population is split over (null: one per CPU core); results are
    # identical for the same seed and device count, and agree to ~1e-5 across counts
    devices: int | None = Field(None, ge=1, le=1024)
    checkpoint_every: int = Field(10, ge=1, le=100000)
    sim: SimSection = SimSection()
    initial_gait: GaitStart = GaitStart()
    search_space: SearchSection = SearchSection()
    objective: ObjectiveSection = ObjectiveSection()
    randomization: RandomizationSection = RandomizationSection()
    estimator: EstimatorSection = EstimatorSection()
    optimizer: OptimizerSection = OptimizerSection()
    population: PopulationSection = PopulationSection()
    evaluation: EvaluationSection = EvaluationSection()
    output: OutputSection = OutputSection()

    @model_validator(mode="after")
    def _warmup_inside_duration(self):
        if self.sim.warmup >= self.sim.duration:
            raise ValueError(f"sim.warmup = {self.sim.warmup} s must be shorter than "
                             f"sim.duration = {self.sim.duration} s")
        if self.sim.warmup >= self.evaluation.seconds:
            raise ValueError(f"sim.warmup = {self.sim.warmup} s must be shorter than "
                             f"evaluation.seconds = {self.evaluation.seconds} s")
        sel = self.evaluation.selection_seconds
        if sel is not None and self.sim.warmup >= sel:
            raise ValueError(f"sim.warmup = {self.sim.warmup} s must be shorter than "
                             f"evaluation.selection_seconds = {sel} s")
        return self

    @model_validator(mode="after")
    def _pushes_inside_horizons(self):
        horizons = [("randomization.push", self.randomization.push, "sim.duration",
                     self.sim.duration),
                    ("evaluation.push", self.evaluation.push, "evaluation.seconds",
                     self.evaluation.seconds)]
        if self.evaluation.selection_seconds is not None:
            horizons.append(("evaluation.push", self.evaluation.push,
                             "evaluation.selection_seconds", self.evaluation.selection_seconds))
        for name, push, horizon_name, horizon in horizons:
            if push is not None and push.start[1] >= horizon:
                hint = " (or randomization.push: null for none)" \
                    if name == "randomization.push" else ""
                raise ValueError(f"{name}.start = {push.start} s: every push must start before "
                                 f"the rollout ends ({horizon_name} = {horizon} s){hint}")
        return self


def _parse_override(item: str):
    if "=" not in item:
        raise ConfigError(f"--set expects key=value (e.g. optimizer.learning_rate=0.05), got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set has an empty key in {item!r}")
    return key.split("."), parse_yaml_value(raw, f"--set {key}")


def apply_overrides(data: dict, overrides) -> dict:
    """Apply ``key.sub=value`` strings (values parsed as YAML) to a config dict."""
    return set_values(data, (_parse_override(item) for item in overrides or ()))


def set_values(data: dict, items) -> dict:
    """A copy of a config dict with ``(["key", "sub"], value)`` items set (sections created)."""
    data = dict(data)
    for path, value in items:
        node = data
        for part in path[:-1]:
            child = node.get(part)
            if child is None:
                child = {}
            elif not isinstance(child, dict):
                raise ConfigError(f"--set {'.'.join(path)}: {part!r} is not a section")
            node[part] = child = dict(child)
            node = child
        node[path[-1]] = value
    return data


QUICK_OVERRIDES = {
    "optimizer.iterations": 4,
    "checkpoint_every": 2,
    "population.size": 4,
    "population.islands": 1,
    "randomization.num_models": 1,
    "randomization.push": None,
    "sim.duration": 1.5,
    "sim.warmup": 0.5,
    "evaluation.num_rollouts": 4,
    "evaluation.seconds": 1.5,
    "evaluation.push.start": [0.6, 1.0],
    "evaluation.selection_models": 1,
    "evaluation.selection_archive": 1,
    "evaluation.selection_seconds": 1.5,
    "output.video": False,
}
"""The config overrides of ``quad-jax optimize --quick``: a smoke run of the whole pipeline
(training, selection, verification, native cross-check, plots; no video) with 4 iterations
of 4 candidates on 1.5 s rollouts without training pushes, and a selection and verification
of a few 1.5 s rollouts. They apply on top of the config file and below ``--set``, and
keep everything else (robot, estimator, objective), so a config is smoke-tested as it is."""


def apply_quick(data: dict) -> dict:
    """A copy of a config dict with :data:`QUICK_OVERRIDES` set."""
    return set_values(data, ((key.split("."), value) for key, value in QUICK_OVERRIDES.items()))


def load_optimize_config(path=None, overrides=(), robot: str | None = None,
                         quick: bool = False) -> OptimizeConfig:
    """Load (or default), apply overrides and validate an optimiser config.

    Args:
      path: YAML file, or None for the built-in default.
      overrides: ``["optimizer.iterations=10", ...]``.
      robot: shortcut for ``--set robot=...``.
      quick: apply :data:`QUICK_OVERRIDES` first (``overrides`` and ``robot`` still win).

    Raises:
      ConfigError: naming the file, field, value and what is allowed.
    """
    data = read_yaml(path) if path is not None else {}
    source = repr(str(path)) if path is not None else "(built-in default)"
    if quick:
        data = apply_quick(data)
        source += " with --quick"
    if robot is not None:
        overrides = list(overrides) + [f"robot={robot}"]
    data = apply_overrides(data, overrides)
    if overrides:
        source += " with --set overrides"
    return validate(OptimizeConfig, data, source=source)


def dump_config(cfg: OptimizeConfig, path) -> Path:
    """Write the fully resolved config (a snapshot that reproduces the run)."""
    return atomic_write_text(path, yaml.safe_dump(cfg.model_dump(), sort_keys=False))
