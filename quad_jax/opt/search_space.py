"""The optimiser's search space: unconstrained ``theta`` <-> feasible ``GaitParams``.

Each optimised field is reparametrised through a sigmoid into its bounds,
``value = low + (high - low) * sigmoid(theta)``, so every ``theta`` maps to a
feasible gait and gradients never hit a clipping cliff. At construction the
worst corner of the bounds box is checked against the leg's workspace, so
every candidate's stance and swing (the whole Bezier control polygon) is
IK-reachable by construction. The swing bounds hold for every control point of
every leg's polygon, so the check covers per-leg polygons (``per_leg_swing``) too.

Phase offsets are periodic and need no bounds: ``offset = base + OFFSET_SCALE *
theta`` (mod 1 inside the phase formula); the FR offset stays fixed as the reference.
``OFFSET_SCALE`` is the steepest slope of a bounded field over a unit-wide range (the
sigmoid's 1/4), so a step in ``theta`` (an optimiser step, a selection jitter, the initial
spread) moves a phase offset as far, relative to its range of one cycle, as it moves any
other field at most.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import kinematics
from quad_jax.gait.planner import GaitParams, LegGeometry, per_leg_swing, swing_is_per_leg
from quad_jax.opt.config import (ALWAYS_OPTIMISED, OFFSET_SCALE, OPTIMISE_CHOICES,  # noqa: F401
                                 OPTIONAL_FIELDS, PER_LEG_SWING, SCALAR_FIELDS)



@dataclasses.dataclass(frozen=True)
class Bounds:
    """Closed interval ``[low, high]``; ``low == high`` fixes the value."""

    low: float
    high: float


@dataclasses.dataclass(frozen=True)
class SearchBounds:
    """Bounds of every optimisable field (SI units; swing points normalised)."""

    step_time: Bounds = Bounds(0.25, 0.8)
    step_length: Bounds = Bounds(0.0, 0.25)
    step_height: Bounds = Bounds(0.02, 0.12)
    z_base: Bounds = Bounds(0.38, 0.46)
    duty: Bounds = Bounds(0.35, 0.65)
    # Extra stance depth at mid-stance; about L^2 / (pi^2 z_base) keeps the stance leg's
    # length nearly constant (the hip vaults over the foot). It did not lower the planar
    # trot's cost of transport in experiments/gait_targets.py, so it is off by default.
    penetration: Bounds = Bounds(-0.01, 0.03)
    # Lean of the weight feed-forward (0 straight down, 1 along the leg); the start
    # gait's 0 lies inside, so its sigmoid is not saturated.
    axial_support: Bounds = Bounds(-0.5, 1.5)
    # Multipliers of the robot's PD gains on stance legs (a softer or stiffer leg).
    stance_stiffness: Bounds = Bounds(0.5, 1.5)
    stance_damping: Bounds = Bounds(0.5, 2.0)
    swing_x: Bounds = Bounds(-0.7, 0.7)  # interior control points, step lengths
    swing_lift: Bounds = Bounds(0.0, 1.5)  # interior control points, step heights


def _logit(u):
    u = np.clip(u, 1e-3, 1 - 1e-3)
    return np.log(u) - np.log1p(-u)


class SearchSpace:
    """Maps ``theta`` (a dict of unconstrained arrays) to :class:`GaitParams`.

    Args:
      base: gait whose non-optimised fields are kept.
      geometry: leg geometry, for the reachability check.
      bounds: field bounds.
      optimise: optional fields to optimise in addition to step length, step
        height and the swing control points (any of ``step_time``, ``duty``,
        ``z_base``, ``penetration``, ``axial_support``, ``stance_stiffness``,
        ``stance_damping``, ``offsets``), and ``per_leg_swing``: optimise one swing
        polygon per leg, ``(4, N - 4, 2)``, starting from ``base``'s (a shared
        polygon copied to each leg). A ``base`` with per-leg polygons keeps them
        per leg either way.

    Raises:
      ValueError: unknown field names, empty/inverted bounds, or bounds whose
        worst case leaves the leg's workspace.
    """

    def __init__(self, base: GaitParams, geometry: LegGeometry,
                 bounds: SearchBounds = SearchBounds(), optimise=("step_time",)):
        unknown = sorted(set(optimise) - set(OPTIMISE_CHOICES))
        if unknown:
            raise ValueError(f"search_space.optimise: unknown field(s) {unknown}; "
                             f"allowed: {list(OPTIMISE_CHOICES)}")
        for f in dataclasses.fields(bounds):
            b = getattr(bounds, f.name)
            if not b.low <= b.high:
                raise ValueError(f"search_space.bounds.{f.name} = [{b.low}, {b.high}]: "
                                 "low must be <= high")
        self.base = per_leg_swing(base) if PER_LEG_SWING in optimise else base
        self.geometry = geometry
        self.bounds = bounds
        self.fields = self.optimised_fields(optimise)
        self._check_reachable()

    @staticmethod
    def optimised_fields(optimise) -> tuple[str, ...]:
        """The fields a space with these ``optimise`` choices optimises, in theta order."""
        return tuple(ALWAYS_OPTIMISED) + tuple(f for f in OPTIONAL_FIELDS if f in optimise)

    # ------------------------------------------------------------- checks
    def _range(self, name):
        if name in self.fields:
            b = getattr(self.bounds, name)
            return b.low, b.high
        v = float(np.asarray(getattr(self.base, name)))
        return v, v

    def _check_reachable(self) -> None:
        """Every leg's workspace holds the bounds box (each leg at its stance depth)."""
        g = self.geometry
        legs = zip(g.per_leg("l1"), g.per_leg("l2"), g.per_leg("depth_offset"))
        for l1, l2, depth in sorted(set(legs)):
            self._check_leg_reachable(l1, l2, depth)

    def _check_leg_reachable(self, l1: float, l2: float, depth: float) -> None:
        r_min, r_max = abs(l1 - l2) + kinematics.SAFE_MARGIN, l1 + l2 - kinematics.SAFE_MARGIN
        z_lo, z_hi = (z + depth for z in self._range("z_base"))
        _, l_hi = self._range("step_length")
        _, h_hi = self._range("step_height")
        duty_lo, _ = self._range("duty")
        degree = np.asarray(self.base.swing_controls).shape[-2] + 3
        x_hull = max(0.5 + (1 - duty_lo) / (duty_lo * degree),
                     abs(self.bounds.swing_x.low), abs(self.bounds.swing_x.high))
        lift_hi = max(self.bounds.swing_lift.high, 1.0)
        far = math.hypot(x_hull * l_hi, z_hi)
        if far > r_max:
            raise ValueError(
                f"search bounds leave the workspace: step_length up to {l_hi} m with swing x up "
                f"to {x_hull:.2f} step lengths at z_base {z_hi} m reaches {far:.4f} m from the "
                f"hip, beyond l1+l2-margin = {r_max:.4f} m; lower search_space.bounds.step_length"
                ".high or z_base.high")
        near = z_lo - lift_hi * h_hi
        if near < r_min:
            raise ValueError(
                f"search bounds leave the workspace: z_base {z_lo} m minus lift {lift_hi} x "
                f"step_height {h_hi} m = {near:.4f} m is inside |l1-l2|+margin = {r_min:.4f} m; "
                "lower search_space.bounds.step_height.high or raise z_base.low")
        pen_lo, pen_hi = self._range("penetration")
        if z_hi + pen_hi > r_max:
            raise ValueError(
                f"search bounds leave the workspace: z_base {z_hi} m plus penetration {pen_hi} m "
                f"= {z_hi + pen_hi:.4f} m at mid-stance is beyond l1+l2-margin = {r_max:.4f} m; "
                "lower search_space.bounds.penetration.high or z_base.high")
        if z_lo + min(pen_lo, 0.0) < r_min:
            raise ValueError(
                f"search bounds leave the workspace: z_base {z_lo} m plus penetration {pen_lo} m "
                f"is inside |l1-l2|+margin = {r_min:.4f} m; raise "
                "search_space.bounds.penetration.low or z_base.low")
        if z_lo <= 0:
            raise ValueError(f"search_space.bounds.z_base.low must be > 0, got {z_lo}")

    # ------------------------------------------------------------ mapping
    def _squash(self, theta, b: Bounds):
        return b.low + (b.high - b.low) * jax.nn.sigmoid(theta)

    def _unsquash(self, value, b: Bounds):
        width = b.high - b.low
        if width <= 0:
            return np.zeros_like(np.asarray(value, dtype=float))
        return _logit((np.asarray(value, dtype=float) - b.low) / width)

    def to_params(self, theta: dict) -> GaitParams:
        """Feasible gait parameters for one ``theta`` (vmap for populations)."""
        updates = {}
        for name in self.fields:
            if name in SCALAR_FIELDS:
                updates[name] = self._squash(theta[name], getattr(self.bounds, name))
            elif name == "swing_controls":
                x = self._squash(theta[name][..., 0], self.bounds.swing_x)
                lift = self._squash(theta[name][..., 1], self.bounds.swing_lift)
                updates[name] = jnp.stack([x, lift], axis=-1)
            elif name == "offsets":
                shift = OFFSET_SCALE * theta[name]
                updates[name] = self.base.offsets + jnp.concatenate([jnp.zeros(1), shift])
        return self.base._replace(**updates)

    def from_params(self, params: GaitParams) -> dict:
        """The ``theta`` of (the nearest in-bounds point to) ``params``.

        A shared swing polygon is copied to each leg when the space has per-leg ones.

        Raises:
          ValueError: per-leg swing polygons in ``params`` for a space with a shared one.
        """
        if swing_is_per_leg(self.base):
            params = per_leg_swing(params)
        elif swing_is_per_leg(params):
            raise ValueError("params have one swing polygon per leg but this search space "
                             f"shares one: optimise {PER_LEG_SWING!r} to search per-leg swings")
        theta = {}
        for name in self.fields:
            if name in SCALAR_FIELDS:
                theta[name] = self._unsquash(getattr(params, name), getattr(self.bounds, name))
            elif name == "swing_controls":
                c = np.asarray(params.swing_controls, dtype=float)
                theta[name] = np.stack([self._unsquash(c[..., 0], self.bounds.swing_x),
                                        self._unsquash(c[..., 1], self.bounds.swing_lift)], -1)
            elif name == "offsets":
                d = np.asarray(params.offsets, dtype=float) - np.asarray(self.base.offsets)
                theta[name] = ((d[1:] + 0.5) % 1.0 - 0.5) / OFFSET_SCALE
        dtype = self.base.step_time.dtype
        return {k: jnp.asarray(v, dtype) for k, v in theta.items()}

    def initial_population(self, key, size: int, spread: float = 0.5,
                           start: GaitParams | None = None) -> dict:
        """``size`` candidates around ``start`` (default: the base gait).

        Candidate 0 is ``start`` itself; the others add Gaussian noise of
        standard deviation ``spread`` in ``theta`` space.
        """
        theta0 = self.from_params(self.base if start is None else start)
        keys = jax.random.split(key, len(theta0))
        pop = {}
        for k, (name, value) in zip(keys, sorted(theta0.items())):
            noise = spread * jax.random.normal(k, (size,) + value.shape, value.dtype)
            noise = noise.at[0].set(0.0)
            pop[name] = value[None] + noise
        return pop
