"""Stance and swing foot curves in the sagittal hip frame (x forward, z down).

All curves take a normalised progress ``s`` in [0, 1] through their phase and
return ``(x, z)``. Stance sweeps the foot from ``+L/2`` to ``-L/2``; swing
brings it back from ``-L/2`` to ``+L/2`` while lifting it.

The Bezier swing is a Bernstein curve with ``N`` control points (default 12,
as in SpotMiniMini/CHAMP). Its two end points on each side are fixed so that
the swing starts and ends with the stance foot's velocity: position AND
velocity are continuous at lift-off and touch-down, and the foot is at rest
relative to the ground there. The ``N - 4`` interior points are free
parameters, in normalised units: x in step lengths (relative to the hip), lift
in step heights (positive = up).
"""

from __future__ import annotations

import functools
from math import comb

import jax.numpy as jnp
import numpy as np

from quad_jax.gait import fastmath

DEFAULT_NUM_CONTROL_POINTS = 12


def stance_position(s, step_length, z_base, penetration=0.0):
    """The tutorial's linear stance sweep, optionally pressing into the ground.

    Args:
      s: stance progress in [0, 1].
      step_length: L, m.
      z_base: foot depth below the hip during stance, m.
      penetration: extra depth at mid-stance (``sin(pi s)`` profile), m.

    Returns:
      ``(x, z)`` in the hip frame.
    """
    x = step_length / 2.0 - step_length * s
    z = z_base + penetration * fastmath.sin_pi(s)
    return x, z


def sine_swing_position(s, step_length, step_height, z_base):
    """The tutorial's swing: linear in x, ``z_base - h sin(pi s)`` in z."""
    x = -step_length / 2.0 + step_length * s
    z = z_base - step_height * fastmath.sin_pi(s)
    return x, z


def _default_interior_points(n: int) -> np.ndarray:
    """A CHAMP-like swing shape with ``n - 4`` interior points, peak lift 1.

    The foot first lifts while moving slightly back, then swings forward over the
    top and descends ahead of the touch-down point.
    """
    m = n - 4
    u = np.linspace(0.0, 1.0, m + 2)[1:-1]
    x = -0.5 + u  # evenly spread across the step, in step lengths
    x = x * 1.3  # overshoot so the foot leaves/arrives nearly vertically
    lift = np.sin(np.pi * u) ** 0.5
    ctrl = np.stack([x, lift], axis=-1)
    peak = np.max(_bezier_numpy(_full_points_numpy(ctrl, 1.0 / (n - 1)), np.linspace(0, 1, 2001))[:, 1])
    ctrl[:, 1] /= peak
    return ctrl


def _full_points_numpy(interior: np.ndarray, end_dx: float) -> np.ndarray:
    p0, p1 = [-0.5, 0.0], [-0.5 - end_dx, 0.0]
    pn, pn1 = [0.5, 0.0], [0.5 + end_dx, 0.0]
    return np.concatenate([[p0, p1], interior, [pn1, pn]], axis=0)


def _bezier_numpy(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    n = len(points) - 1
    basis = np.stack([comb(n, i) * s**i * (1 - s) ** (n - i) for i in range(n + 1)], -1)
    return basis @ points


def default_bezier_controls(num_points: int = DEFAULT_NUM_CONTROL_POINTS) -> np.ndarray:
    """Default interior control points, shape ``(num_points - 4, 2)``: (x, lift)."""
    if num_points < 5:
        raise ValueError(f"num_points must be >= 5 (4 fixed end points + 1), got {num_points}")
    return _default_interior_points(num_points)


def bezier_point(points, s):
    """Evaluate a Bezier curve by de Casteljau's algorithm (gradient-safe at s=0, 1).

    Args:
      points: control points, shape ``(N, D)``.
      s: curve parameter in [0, 1] (scalar).

    Returns:
      The point on the curve, shape ``(D,)``.
    """
    pts = points
    for _ in range(points.shape[0] - 1):
        pts = (1.0 - s) * pts[:-1] + s * pts[1:]
    return pts[0]


@functools.lru_cache(maxsize=None)
def _centred_power_matrix(degree: int) -> np.ndarray:
    """``M`` with ``B(s) = sum_k (M @ P)_k (s - 1/2)^k`` for a degree-``degree`` Bezier."""
    poly = np.polynomial.polynomial
    m = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        column = comb(degree, i) * poly.polymul(poly.polypow([0.5, 1.0], i),
                                                poly.polypow([0.5, -1.0], degree - i))
        m[: len(column), i] = column
    return m


def bezier_centred_coefficients(points):
    """Power-basis coefficients of a Bezier curve about ``s = 1/2``.

    Args:
      points: control points, shape ``(N, D)``.

    Returns:
      ``c`` of shape ``(N, D)`` with ``B(s) = sum_k c[k] (s - 1/2)^k``. About the
      midpoint the conversion is well conditioned (``sum_k |M_ki| / 2^k <= 15`` for
      N = 12): Horner's rule on ``c`` is as accurate as de Casteljau (measured
      3.4e-7 vs 3.1e-7 m in float32 on the default swing) at 1/6 of the work.
    """
    points = jnp.asarray(points)
    m = jnp.asarray(_centred_power_matrix(points.shape[0] - 1), dtype=points.dtype)
    # Converting relative to the first point keeps a large common offset (the
    # stance depth) out of the products, where its round-off would not cancel.
    origin = points[0]
    return (m @ (points - origin)).at[0].add(origin)


def bezier_point_from_coefficients(coeffs, s):
    """Evaluate ``sum_k coeffs[k] (s - 1/2)^k`` by Horner's rule: shape ``(D,)``."""
    u = s - 0.5
    acc = coeffs[-1]
    for k in range(coeffs.shape[0] - 2, -1, -1):
        acc = acc * u + coeffs[k]
    return acc


def bezier_swing_control_points(interior, step_length, step_height, z_base, duty,
                                penetration=0.0):
    """All ``N`` swing control points in the hip frame (x, z down).

    The end points are ``(-L/2, z_base)`` and ``(+L/2, z_base)``; their neighbours
    are placed so that the curve's end velocity equals the stance velocity
    ``-L / (duty T)``: for a degree-n curve over a swing of ``(1 - duty) T``,
    ``n (P1 - P0) = -L (1 - duty) / duty``. With a stance ``penetration`` the
    neighbours also match the stance's vertical velocity ``-+pi pen / (duty T)``.

    Args:
      interior: free control points ``(N - 4, 2)``, normalised (x in step lengths,
        lift in step heights).
      step_length: L, m.
      step_height: h, m.
      z_base: stance depth, m.
      duty: stance fraction.
      penetration: the stance's mid-stance depth (see :func:`stance_position`), m.

    Returns:
      Control points ``(N, 2)`` in metres.
    """
    interior = jnp.asarray(interior)
    degree = interior.shape[0] + 3
    end_dx = (1.0 - duty) / (duty * degree)  # in step lengths
    zero = jnp.zeros_like(end_dx)
    ends_lo = jnp.stack([jnp.stack([-0.5 + zero, zero]), jnp.stack([-0.5 - end_dx, zero])])
    ends_hi = jnp.stack([jnp.stack([0.5 + end_dx, zero]), jnp.stack([0.5 + zero, zero])])
    normalised = jnp.concatenate([ends_lo, interior, ends_hi], axis=0)
    x = normalised[:, 0] * step_length
    z = z_base - normalised[:, 1] * step_height
    # Vertical velocity of the sinusoidal stance at lift-off / touch-down.
    dz = jnp.pi * penetration * (1.0 - duty) / (duty * degree)
    z = z.at[1].add(-dz).at[-2].add(-dz)
    return jnp.stack([x, z], axis=-1)


def bezier_swing_position(s, interior, step_length, step_height, z_base, duty, penetration=0.0):
    """Foot position ``(x, z)`` at swing progress ``s`` on the Bezier swing.

    The control points are converted to centred power-basis coefficients (they do
    not depend on ``s``: under ``vmap`` over times they are computed once per
    parameter set) and the curve is evaluated by Horner's rule.
    """
    points = bezier_swing_control_points(interior, step_length, step_height, z_base, duty,
                                         penetration)
    p = bezier_point_from_coefficients(bezier_centred_coefficients(points), s)
    return p[0], p[1]
