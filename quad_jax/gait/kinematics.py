"""Leg kinematics: planar 2-DOF and spatial 3-DOF legs, reachability and safe IK.

Conventions (from the tutorial): the hip frame has x forward and z DOWN (positive
below the hip); the zero pose is the leg hanging straight down; the knee bends
NEGATIVE. For 3-DOF legs y points to the robot's left.

``pitch_axis`` selects how joint angles map to the leg plane: ``-1`` is the
tutorial's convention (MuJoCo hinge axis ``0 -1 0``: q > 0 swings the foot
forward, the knee points forward); ``+1`` is the Go1/Menagerie convention (axis
``0 1 0``: q > 0 swings the foot backward, the knee points backward). In both the
knee angle is negative.

Every function is written for one leg and one target; use ``jax.vmap`` for
batches. Eager calls on concrete unreachable targets raise ``ValueError``; under
``jit``/``vmap`` unreachable targets give NaN angles (see :func:`is_reachable`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import fastmath

# Safe IK keeps targets this far inside the workspace boundary (the tutorial's 5 mm).
SAFE_MARGIN = 0.005
# Slack on the reachability test so that float32 round-off at full extension
# (e.g. the tutorial's (0, 0.5) target) is not reported as unreachable.
_REACH_TOL = 1e-6
# Smallest value under the square roots whose derivative we evaluate: bounds the
# knee angle's derivative at full extension (where the exact one is infinite).
_GRAD_EPS = 1e-6


def _is_concrete(*values) -> bool:
    """True when no value is a JAX tracer, i.e. the call is eager."""
    return not any(isinstance(v, jax.core.Tracer) for v in values)


@jax.custom_jvp
def safe_sqrt(x: jax.Array) -> jax.Array:
    """``sqrt(max(x, 0))`` whose derivative stays finite at 0.

    The derivative is evaluated at ``max(x, eps)``, which keeps gradients of the
    knee angle finite at full extension (where the true derivative is infinite).
    """
    return fastmath.sqrt(x)


@safe_sqrt.defjvp
def _safe_sqrt_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    y = safe_sqrt(x)
    return y, dx * 0.5 * fastmath.rsqrt(jnp.maximum(x, _GRAD_EPS))


def safe_norm(v: jax.Array, axis: int = -1) -> jax.Array:
    """Euclidean norm with a finite (zero) gradient at the origin."""
    sq = jnp.sum(v * v, axis=axis)
    is_zero = sq <= 0.0
    safe_sq = jnp.where(is_zero, 1.0, sq)
    return jnp.where(is_zero, 0.0, jnp.sqrt(safe_sq))


def angle_diff(target, current):
    """Wrap ``target - current`` into [-pi, pi] (the tutorial's PD error).

    Args:
      target: desired angle(s), rad.
      current: measured angle(s), rad.

    Returns:
      The shortest signed angular difference, rad.
    """
    d = jnp.asarray(target) - jnp.asarray(current)
    return jnp.arctan2(jnp.sin(d), jnp.cos(d))


def workspace_bounds(l1=0.25, l2=0.25) -> tuple:
    """Inner and outer radius ``(|l1 - l2|, l1 + l2)`` of the planar workspace."""
    return jnp.abs(l1 - l2), l1 + l2


def is_reachable(x, z, l1=0.25, l2=0.25):
    """Whether the planar target ``(x, z)`` lies in the annulus ``[|l1-l2|, l1+l2]``."""
    return _reachable_r2(x * x + z * z, l1, l2)


def _raise_if_unreachable(x, z, l1, l2) -> None:
    """Eager-mode check with the tutorial's ValueError, naming target and range."""
    x_np, z_np = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(z, dtype=float))
    r = np.hypot(x_np, z_np)
    r_min, r_max = abs(float(l1) - float(l2)), float(l1) + float(l2)
    bad = (r > r_max + _REACH_TOL) | (r < r_min - _REACH_TOL)
    if np.any(bad):
        i = np.unravel_index(np.argmax(bad), bad.shape) if bad.ndim else ()
        raise ValueError(
            f"IK target (x={float(x_np[i]):.4f}, z={float(z_np[i]):.4f}) is at distance "
            f"{float(r[i]):.4f} m from the hip, outside the reachable range "
            f"[|l1-l2|, l1+l2] = [{r_min:.4f}, {r_max:.4f}] m; use "
            "safe_inverse_kinematics to project it onto the workspace"
        )


def forward_kinematics(q1, q2, l1=0.25, l2=0.25, pitch_axis: int = -1):
    """Planar 2-link FK: joint angles -> foot position in the hip frame.

    Args:
      q1: hip pitch angle, rad.
      q2: knee angle, rad (negative = bent).
      l1: thigh length, m.
      l2: shank length, m.
      pitch_axis: -1 (tutorial) or +1 (Go1-style), see the module docstring.

    Returns:
      ``[x, z]``: x forward, z down, m.
    """
    x = l1 * jnp.sin(q1) + l2 * jnp.sin(q1 + q2)
    z = l1 * jnp.cos(q1) + l2 * jnp.cos(q1 + q2)
    return jnp.stack([-pitch_axis * x, z])


def _reachable_r2(r2, l1, l2):
    """:func:`is_reachable` from the squared radius ``r2 = x^2 + z^2`` (no sqrt)."""
    r_min, r_max = workspace_bounds(l1, l2)
    lo = jnp.maximum(r_min - _REACH_TOL, 0.0)
    hi = r_max + _REACH_TOL
    return (r2 <= hi * hi) & (r2 >= lo * lo)


def _planar_ik(x, z, l1, l2, pitch_axis, knee_sign=-1, nan_if_unreachable: bool = True):
    """IK without reachability handling: NaN outside the workspace, unless the caller
    has already projected the target into it (``nan_if_unreachable=False``; the
    select would also split XLA:CPU's fused planner + IK loop)."""
    x = -pitch_axis * x
    r2 = x * x + z * z
    cos_q2 = (r2 - l1 * l1 - l2 * l2) * (0.5 / (l1 * l2))
    reachable = _reachable_r2(r2, l1, l2)
    cos_q2 = jnp.clip(cos_q2, -1.0, 1.0)
    # The knee's sine follows from its cosine: no trig call is needed for it.
    sin_q2 = knee_sign * safe_sqrt(1.0 - cos_q2 * cos_q2)
    q2 = fastmath.atan2(sin_q2, cos_q2)
    # q1 = atan2(x, z) - atan2(c, d) folded into one atan2; it equals the tutorial's
    # two-atan2 form modulo 2 pi (they differ only for a foot above the hip).
    c, d = l2 * sin_q2, l1 + l2 * cos_q2
    q1 = fastmath.atan2(x * d - z * c, z * d + x * c)
    q = jnp.stack([q1, q2])
    return jnp.where(reachable, q, jnp.nan) if nan_if_unreachable else q


def inverse_kinematics(x, z, l1=0.25, l2=0.25, pitch_axis: int = -1, knee_sign: int = -1):
    """Planar 2-link IK with the knee bent negative (the tutorial's solution).

    ``q2 = -arccos((r^2 - l1^2 - l2^2) / (2 l1 l2))`` and
    ``q1 = atan2(x, z) - atan2(l2 sin q2, l1 + l2 cos q2)``; the knee angle is
    computed as ``atan2(-sqrt(1 - c^2), c)`` with a derivative that stays finite
    at full extension, and ``q1`` is wrapped into (-pi, pi]. The atan2 is
    :func:`quad_jax.gait.fastmath.atan2` (vectorised on CPU).

    Args:
      x: foot x in the hip frame (forward), m.
      z: foot z in the hip frame (down), m.
      l1: thigh length, m.
      l2: shank length, m.
      pitch_axis: -1 (tutorial) or +1 (Go1-style).
      knee_sign: -1 (knee bends negative, the tutorial's) or +1 (the other
        elbow solution, e.g. ANYmal's hind legs).

    Returns:
      ``[q1, q2]`` in rad. Under jit/vmap an unreachable target gives NaN.

    Raises:
      ValueError: on an eager call whose target is outside ``[|l1-l2|, l1+l2]``.
    """
    if _is_concrete(x, z, l1, l2):
        _raise_if_unreachable(x, z, l1, l2)
    return _planar_ik(x, z, l1, l2, pitch_axis, knee_sign)


def project_to_workspace(x, z, l1=0.25, l2=0.25, margin: float = SAFE_MARGIN):
    """Radially project ``(x, z)`` into ``[|l1-l2| + margin, l1 + l2 - margin]``.

    Targets already inside are returned unchanged. A target at the hip itself
    (r = 0 or below float round-off, no direction) is sent straight down.
    """
    r2 = x * x + z * z
    r_min, r_max = workspace_bounds(l1, l2)
    r_lo = r_min + margin
    r_hi = r_max - margin
    # Below the smallest normal number (|r| < 1e-19 m in float32) there is no usable
    # direction, and the Newton rsqrt needs a normal argument.
    at_origin = r2 < jnp.finfo(jnp.result_type(r2)).tiny
    inside = (r2 >= r_lo * r_lo) & (r2 <= r_hi * r_hi)
    inv_r = fastmath.rsqrt(jnp.where(at_origin, 1.0, r2))
    # Targets inside are kept bit-for-bit (scale exactly 1).
    scale = jnp.where(inside, 1.0, jnp.clip(r2 * inv_r, r_lo, r_hi) * inv_r)
    x_new = jnp.where(at_origin, 0.0, x * scale)
    z_new = jnp.where(at_origin, r_lo, z * scale)
    return x_new, z_new


def safe_inverse_kinematics(x, z, l1=0.25, l2=0.25, margin: float = SAFE_MARGIN,
                            pitch_axis: int = -1, knee_sign: int = -1):
    """IK that never fails: out-of-reach targets are pulled back into the workspace.

    Unlike the tutorial (outer boundary only) this projects onto both the outer
    AND the inner boundary, each with ``margin`` (5 mm) of slack, so the
    controller output stays continuous.

    Args:
      x: foot x in the hip frame, m.
      z: foot z in the hip frame (down), m.
      l1: thigh length, m.
      l2: shank length, m.
      margin: slack inside each workspace boundary, m.
      pitch_axis: -1 (tutorial) or +1 (Go1-style).
      knee_sign: -1 (knee bends negative) or +1.

    Returns:
      ``[q1, q2]`` in rad, always finite.
    """
    x_p, z_p = project_to_workspace(x, z, l1, l2, margin)
    return _planar_ik(x_p, z_p, l1, l2, pitch_axis, knee_sign, nan_if_unreachable=False)


# ----------------------------------------------------------------------------
# Spatial 3-DOF leg: abduction about x, then a planar hip-pitch/knee chain that
# is offset laterally by ``offset`` (+ for left legs, - for right legs).
# ----------------------------------------------------------------------------


def spatial_forward_kinematics(q, l1, l2, offset, pitch_axis: int = 1):
    """3-DOF leg FK: ``[q_abd, q_hip, q_knee]`` -> foot ``[x, y, z]`` in the hip frame.

    Args:
      q: joint angles ``[abduction, hip pitch, knee]``, rad.
      l1: thigh length, m.
      l2: calf length, m.
      offset: signed lateral offset of the thigh from the abduction axis, m
        (positive for left legs).
      pitch_axis: +1 (Go1-style, default) or -1 (tutorial).

    Returns:
      ``[x, y, z]``: x forward, y left, z down, m.
    """
    q = jnp.asarray(q)
    xp, zp = forward_kinematics(q[1], q[2], l1, l2, pitch_axis)
    c, s = jnp.cos(q[0]), jnp.sin(q[0])
    y = offset * c + zp * s
    z = zp * c - offset * s
    return jnp.stack([xp, y, z])


def spatial_is_reachable(p, l1, l2, offset):
    """Whether the 3-DOF foot target ``p`` can be reached (ignoring joint limits)."""
    p = jnp.asarray(p)
    yz2 = p[1] ** 2 + p[2] ** 2
    leg_z = safe_sqrt(yz2 - offset * offset)
    return (yz2 >= offset * offset - _REACH_TOL) & is_reachable(p[0], leg_z, l1, l2)


def _spatial_ik(p, l1, l2, offset, pitch_axis, safe: bool, margin: float, knee_sign=-1):
    x, y, z = p[0], p[1], p[2]
    yz2 = y * y + z * z
    # Length of the leg's projection into its own (rotated) sagittal plane.
    leg_z = safe_sqrt(yz2 - offset * offset)
    # fastmath.atan2: vectorised on XLA:CPU, where jnp.arctan2 is a scalar libm call.
    q_abd = fastmath.atan2(y, z) - fastmath.atan2(offset, leg_z)
    if safe:
        q_pitch = safe_inverse_kinematics(x, leg_z, l1, l2, margin, pitch_axis, knee_sign)
        return jnp.concatenate([q_abd[None], q_pitch])
    q_pitch = _planar_ik(x, leg_z, l1, l2, pitch_axis, knee_sign)
    ok = (yz2 >= offset * offset - _REACH_TOL) & is_reachable(x, leg_z, l1, l2)
    return jnp.where(ok, jnp.concatenate([q_abd[None], q_pitch]), jnp.nan)


def spatial_inverse_kinematics(p, l1, l2, offset, pitch_axis: int = 1, knee_sign: int = -1):
    """Analytic 3-DOF leg IK (knee negative), the inverse of the spatial FK.

    Args:
      p: foot target ``[x, y, z]`` in the hip frame (y left, z down), m.
      l1: thigh length, m.
      l2: calf length, m.
      offset: signed lateral thigh offset, m (positive for left legs).
      pitch_axis: +1 (Go1-style, default) or -1 (tutorial).

    Returns:
      ``[q_abd, q_hip, q_knee]`` in rad; NaN under jit for unreachable targets.

    Raises:
      ValueError: on an eager call with an unreachable target.
    """
    p = jnp.asarray(p)
    if _is_concrete(p, l1, l2, offset):
        p_np = np.asarray(p, dtype=float)
        yz2 = p_np[1] ** 2 + p_np[2] ** 2
        if yz2 < float(offset) ** 2 - _REACH_TOL:
            raise ValueError(
                f"IK target {p_np.round(4).tolist()} lies within the abduction offset "
                f"|offset|={abs(float(offset)):.4f} m of the abduction axis; "
                "the lateral distance sqrt(y^2 + z^2) must be at least |offset|"
            )
        _raise_if_unreachable(p_np[0], np.sqrt(max(yz2 - float(offset) ** 2, 0.0)), l1, l2)
    return _spatial_ik(p, l1, l2, offset, pitch_axis, safe=False, margin=SAFE_MARGIN,
                       knee_sign=knee_sign)


def safe_spatial_inverse_kinematics(p, l1, l2, offset, pitch_axis: int = 1,
                                    margin: float = SAFE_MARGIN, knee_sign: int = -1):
    """3-DOF IK that projects the in-plane target into the workspace (always finite)."""
    return _spatial_ik(jnp.asarray(p), l1, l2, offset, pitch_axis, safe=True, margin=margin,
                       knee_sign=knee_sign)


def leg_jacobian(fk, q, *args, **kwargs):
    """Jacobian d(foot position)/d(q) of any FK function, via forward-mode autodiff.

    Args:
      fk: a FK function taking the joint vector first, e.g.
        :func:`spatial_forward_kinematics` or :func:`planar_forward_kinematics_vec`.
      q: joint angles.
      *args: further positional arguments of ``fk``.
      **kwargs: keyword arguments of ``fk``.

    Returns:
      Array of shape ``(position dims, joints)``.
    """
    return jax.jacfwd(lambda qq: fk(qq, *args, **kwargs))(jnp.asarray(q))


def planar_forward_kinematics_vec(q, l1=0.25, l2=0.25, pitch_axis: int = -1):
    """:func:`forward_kinematics` taking the joint vector ``[q1, q2]``."""
    q = jnp.asarray(q)
    return forward_kinematics(q[0], q[1], l1, l2, pitch_axis)
