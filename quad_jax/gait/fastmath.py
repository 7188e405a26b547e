"""Elementwise math that XLA on CPU vectorises.

XLA:CPU lowers ``jnp.arctan2`` (and ``jnp.sin``/``jnp.cos``) to one scalar libm
call per element (measured 22 ns/element for ``atan2f``, about 14x NumPy's
vectorised atan2), and the IK calls atan2 for every joint. :func:`atan2` here is
built from ``jnp`` arithmetic only (Cephes range reduction + polynomial: about
3 ulp in float32, <= 2 ulp in float64), so XLA vectorises it; its derivative is
the exact ``(x dy - y dx) / (x^2 + y^2)``. :func:`sin_pi` / :func:`cos_pi`
(``sin(pi s)``, ``cos(pi s)``, used by the swing/stance curves) are built the
same way: exact range reduction + Cephes polynomials, <= 2 ulp, exact
derivatives. :func:`reciprocal`, :func:`rsqrt` and :func:`sqrt` are Newton
iterations from a bit-level first guess: multiplies and adds only. XLA counts a
division or square root as "expensive" and materialises every one that has
more than one user in its own loop (a full-size array in memory each); with
these the whole planner + IK stays in ONE fused, vectorised loop. See
``experiments/bench_kinematics.py``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

# Cephes atanf: atan(t) = t + t z P(z), z = t^2, for |t| <= tan(pi/8).
_ATAN_F32 = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)
# Cephes atan (double): atan(t) = t + t z P(z) / Q(z) for |t| <= 0.66.
_ATAN_F64_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
               -7.500855792314704667340e1, -1.228866684490136173410e2,
               -6.485021904942025371773e1)
_ATAN_F64_Q = (2.485846490142306297962e1, 1.650270098316988542046e2,
               4.328810604912902668951e2, 4.853903996359136964868e2,
               1.945506571482613964425e2)
_MOREBITS = 6.123233995736765886130e-17


def _atan_ratio(num, den):
    """atan(num / den) for 0 <= num <= den, with ONE reciprocal (jnp arithmetic only).

    Above the switch point (tan(pi/8) float32, 0.66 float64) the argument is
    reduced with ``atan(a) = pi/4 + atan((a - 1) / (a + 1))``, written directly as
    ``(num - den) / (num + den)`` so that the reduced argument costs the same single
    reciprocal (and one rounding less) as ``num / den``.
    """
    f64 = num.dtype == jnp.float64
    big = num > (0.66 if f64 else 0.4142135623730950) * den
    t = jnp.where(big, num - den, num) * reciprocal(
        jnp.where(big, num + den, jnp.where(den == 0, jnp.ones_like(den), den)))
    z = t * t
    if f64:
        p_num = functools.reduce(lambda acc, c: acc * z + c, _ATAN_F64_P[1:], _ATAN_F64_P[0])
        p_den = functools.reduce(lambda acc, c: acc * z + c, _ATAN_F64_Q[1:], z + _ATAN_F64_Q[0])
        p = t + t * z * p_num / p_den
        return jnp.where(big, (jnp.pi / 4 + 0.5 * _MOREBITS) + p, p)
    poly = functools.reduce(lambda acc, c: acc * z + c, _ATAN_F32[1:], _ATAN_F32[0])
    p = poly * z * t + t
    return jnp.where(big, jnp.pi / 4 + p, p)


@jax.custom_jvp
def atan2(y, x):
    """``atan2(y, x)`` via range reduction + Cephes polynomial (<= 3 ulp f32, 2 ulp f64).

    Same quadrant and signed-zero rules as ``jnp.arctan2`` for finite inputs;
    ``(+-inf, +-inf)`` gives NaN (irrelevant for IK). Derivative is the exact
    ``(x dy - y dx) / (x^2 + y^2)``. One :func:`reciprocal` per element (plus one
    division in float64, whose polynomial is rational).
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    r = _atan_ratio(jnp.minimum(ax, ay), jnp.maximum(ax, ay))
    r = jnp.where(ay > ax, jnp.pi / 2 - r, r)
    r = jnp.where(jnp.signbit(x), jnp.pi - r, r)
    return jnp.copysign(r, y)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    r2 = x * x + y * y
    return atan2(y, x), (x * dy - y * dx) / jnp.where(r2 == 0, 1.0, r2)


# ---------------------------------------------------------------------------
# sin(pi s) and cos(pi s).
# ---------------------------------------------------------------------------

# Cephes sinf / cosf minimax polynomials on |x| <= pi/4:
#   sin x = x + x z S(z),  cos x = 1 - z/2 + z^2 C(z),  z = x^2.
_SIN_F32 = (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1)
_COS_F32 = (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2)
# Cephes sin / cos (double), same form and range.
_SIN_F64 = (1.58962301576546568060e-10, -2.50507477628578072866e-8,
            2.75573136213857245213e-6, -1.98412698295895385996e-4,
            8.33333333332211858878e-3, -1.66666666666666307295e-1)
_COS_F64 = (-1.13585365213876817300e-11, 2.08757008419747316778e-9,
            -2.75573141792967388112e-7, 2.48015872888517045348e-5,
            -1.38888888888730564116e-3, 4.16666666666665929218e-2)


def _horner(z, coeffs):
    return functools.reduce(lambda acc, c: acc * z + c, coeffs[1:], coeffs[0])


def _sincos_pi_parts(s):
    """``(sin(pi r), cos(pi r), q)`` with ``s = r + k/2``, ``|r| <= 1/4``, ``q = k mod 4``.

    The reduction is exact: ``k = round(2 s)`` and ``r = s - k/2`` (Sterbenz), so
    there is no range-reduction error for any finite ``s``; only ``pi r`` is rounded.
    """
    k = jnp.round(2.0 * s)
    r = s - 0.5 * k
    q = k - 4.0 * jnp.floor(0.25 * k)  # k mod 4 in {0, 1, 2, 3}, exact
    x = jnp.pi * r
    z = x * x
    if s.dtype == jnp.float64:
        sin_c, cos_c = _SIN_F64, _COS_F64
    else:
        sin_c, cos_c = _SIN_F32, _COS_F32
    sin_r = x + x * z * _horner(z, sin_c)
    cos_r = 1.0 - 0.5 * z + z * z * _horner(z, cos_c)
    return sin_r, cos_r, q


def _as_float(s):
    s = jnp.asarray(s)
    return s if jnp.issubdtype(s.dtype, jnp.floating) else s.astype(jnp.result_type(float))


def _sin_pi_impl(s):
    sin_r, cos_r, q = _sincos_pi_parts(s)
    v = jnp.where((q == 1.0) | (q == 3.0), cos_r, sin_r)
    return jnp.where(q >= 2.0, -v, v)


def _cos_pi_impl(s):
    sin_r, cos_r, q = _sincos_pi_parts(s)
    v = jnp.where((q == 1.0) | (q == 3.0), sin_r, cos_r)
    return jnp.where((q == 1.0) | (q == 2.0), -v, v)


@jax.custom_jvp
def sin_pi(s):
    """``sin(pi s)`` from jnp arithmetic only (XLA:CPU vectorises it; ``jnp.sin`` is a
    scalar libm call per element there).

    Exact range reduction ``s = r + k/2`` (``|r| <= 1/4``) and Cephes' sin/cos
    polynomials of ``pi r``: about 1-2 ulp (float32 and float64) for any finite
    ``s``; ``sin_pi`` of an integer is exactly 0. Derivative: ``pi cos(pi s)``.
    """
    return _sin_pi_impl(_as_float(s))


@sin_pi.defjvp
def _sin_pi_jvp(primals, tangents):
    (s,), (ds,) = primals, tangents
    s = _as_float(s)
    return _sin_pi_impl(s), jnp.pi * _cos_pi_impl(s) * ds


@jax.custom_jvp
def cos_pi(s):
    """``cos(pi s)``, same method and accuracy as :func:`sin_pi`; derivative ``-pi sin(pi s)``."""
    return _cos_pi_impl(_as_float(s))


@cos_pi.defjvp
def _cos_pi_jvp(primals, tangents):
    (s,), (ds,) = primals, tangents
    s = _as_float(s)
    return _cos_pi_impl(s), -jnp.pi * _sin_pi_impl(s) * ds


# ---------------------------------------------------------------------------
# Reciprocal, reciprocal square root and square root by Newton iteration.
# ---------------------------------------------------------------------------

# Per dtype: the integer type of the same width, the first-guess constants for
# 1/x and 1/sqrt(x) (bit patterns; relative error <= ~6% and ~3.4e-3), and the
# number of Newton steps that reach <= 1 ulp (measured: 1/x within 0.51 ulp,
# 1/sqrt(x) within 1 ulp, on 1e-37..1e37 (float32) and 1e-300..1e300 (float64)).
_NEWTON = {
    "float32": (jnp.int32, 0x7EF311C3, 0x5F375A86, 3),
    "float64": (jnp.int64, 0x7FDE623822FC16E6, 0x5FE6EB50C7B537A9, 4),
}


def _newton_setup(x):
    x = _as_float(x)
    if str(x.dtype) not in _NEWTON:
        raise TypeError(f"fastmath supports float32 and float64, got {x.dtype}")
    return x, _NEWTON[str(x.dtype)]


def _bits_guess(x, magic, int_type, shift: int):
    """``bitcast(magic - (bits(x) >> shift))``: the classic power-law first guess."""
    bits = lax.bitcast_convert_type(x, int_type)
    if shift:
        bits = lax.shift_right_logical(bits, jnp.asarray(shift, int_type))
    return lax.bitcast_convert_type(jnp.asarray(magic, int_type) - bits, x.dtype)


def _reciprocal_impl(x):
    x, (int_type, magic, _, steps) = _newton_setup(x)
    ax = jnp.abs(x)
    r = _bits_guess(ax, magic, int_type, 0)
    for _ in range(steps - 1):
        r = r * (2.0 - ax * r)
    r = r + r * (1.0 - ax * r)  # last step in correction form: one rounding less
    r = jnp.where(ax == 0, jnp.inf, r)  # the iteration would give inf * 0 = NaN
    return jnp.copysign(r, x)


def _rsqrt_impl(x):
    x, (int_type, _, magic, steps) = _newton_setup(x)
    half = 0.5 * x
    y = _bits_guess(x, magic, int_type, 1)
    for _ in range(steps - 1):
        y = y * (1.5 - half * y * y)
    return y + y * (0.5 - half * y * y)


@jax.custom_jvp
def reciprocal(x):
    """``1 / x`` from multiplies and adds (Newton's iteration; <= 0.51 ulp in tests).

    Domain: finite ``x`` with ``|x|`` between the smallest normal number and ~1e37
    (float32) / ~1e307 (float64); ``reciprocal(+-0)`` is ``+-inf``. Derivative:
    ``-dx / x^2``.
    """
    return _reciprocal_impl(x)


@reciprocal.defjvp
def _reciprocal_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    r = _reciprocal_impl(x)
    return r, -(r * r) * dx


@jax.custom_jvp
def rsqrt(x):
    """``1 / sqrt(x)`` for finite ``x > 0`` from multiplies and adds (<= 1 ulp).

    Derivative: ``-dx / (2 x^1.5)``.
    """
    return _rsqrt_impl(x)


@rsqrt.defjvp
def _rsqrt_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    y = _rsqrt_impl(x)
    return y, -0.5 * y * y * y * dx


def _sqrt_impl(x):
    x = jnp.maximum(_as_float(x), 0.0)
    y = _rsqrt_impl(x)
    s = x * y
    return s + (0.5 * y) * (x - s * s)  # one Newton step on sqrt itself: <= 2 ulp


@jax.custom_jvp
def sqrt(x):
    """``sqrt(max(x, 0))`` from multiplies and adds (<= 2 ulp; exact 0 at 0).

    Derivative: ``dx / (2 sqrt(x))`` (infinite at 0, as ``jnp.sqrt``'s).
    """
    return _sqrt_impl(x)


@sqrt.defjvp
def _sqrt_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _sqrt_impl(x), 0.5 * _rsqrt_impl(jnp.maximum(_as_float(x), 0.0)) * dx


def fractional_part(x):
    """``x mod 1`` in [0, 1) as ``x - floor(x)``.

    ``jnp.mod`` lowers to XLA's ``remainder``, a scalar ``fmod`` call per element
    on CPU. A result that rounds up to 1 (tiny negative ``x``) is returned as 0.
    Derivative: 1.
    """
    x = _as_float(x)
    f = x - jnp.floor(x)
    return jnp.where(f >= 1.0, jnp.zeros_like(f), f)
