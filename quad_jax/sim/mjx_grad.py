"""Cheaper reverse-mode derivatives for MJX's unrolled small matrix products.

MJX computes 3x3 products (body inertias in the world frame, every step) with
``mujoco.mjx._src.math.matmul_unroll``: one scalar slice per matrix entry and
explicit multiply-adds, fast in the forward pass. Reverse mode transposes each
scalar slice into a zero-padded full-size matrix and sums them, so its backward
pass does ~9x the forward's work there (measured with a primitive count of the
rollout's jaxpr). :func:`dot_product_jvp` keeps the unrolled forward pass (values
bit for bit the same) and gives it the JVP ``da b + a db`` written with dot
products, whose transposes are dot products too.

:func:`matmul_jvp_with_dots` swaps it in while MJX code is traced (scoped: other
MJX users in the process are not affected) and does nothing where MJX no longer
has the function.
"""

from __future__ import annotations

import contextlib
import io

import jax
import jax.numpy as jnp

try:
    # MJX prints a notice when its optional Warp backend is not installed.
    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco.mjx._src import math as _mjx_math
except ImportError:  # pragma: no cover - MJX moved its internals
    _mjx_math = None

_UNROLLED = getattr(_mjx_math, "matmul_unroll", None)


def _unrolled_matmul(a, b):
    return _UNROLLED(a, b) if _UNROLLED is not None else jnp.matmul(a, b)


@jax.custom_jvp
def dot_product_jvp(a: jax.Array, b: jax.Array) -> jax.Array:
    """``a @ b`` computed like MJX's unrolled product, differentiated with dot products.

    Args:
      a: ``(n, k)`` matrix.
      b: ``(k, m)`` matrix.

    Returns:
      ``(n, m)`` product, identical to ``matmul_unroll(a, b)``.
    """
    return _unrolled_matmul(a, b)


@dot_product_jvp.defjvp
def _dot_product_jvp_rule(primals, tangents):
    a, b = primals
    da, db = tangents
    return _unrolled_matmul(a, b), jnp.matmul(da, b) + jnp.matmul(a, db)


@contextlib.contextmanager
def matmul_jvp_with_dots(enabled: bool = True):
    """Trace MJX with :func:`dot_product_jvp` in place of its ``matmul_unroll``.

    Args:
      enabled: False makes this a no-op (the baseline for benchmarks).
    """
    if not enabled or _UNROLLED is None:
        yield
        return
    _mjx_math.matmul_unroll = dot_product_jvp
    try:
        yield
    finally:
        _mjx_math.matmul_unroll = _UNROLLED
