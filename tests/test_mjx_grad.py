"""quad_jax.sim.mjx_grad: MJX's unrolled 3x3 products with dot-product derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
from jax.test_util import check_grads

from quad_jax.sim import mjx_grad
from mujoco.mjx._src import math as mjx_math


def _matrices(seed=0, batch=()):
    ka, kb = jax.random.split(jax.random.PRNGKey(seed))
    return (jax.random.normal(ka, batch + (3, 3)), jax.random.normal(kb, batch + (3, 3)))


def test_values_are_those_of_the_unrolled_product():
    a, b = _matrices(batch=(5,))
    got = jax.jit(jax.vmap(mjx_grad.dot_product_jvp))(a, b)
    want = jax.jit(jax.vmap(mjx_math.matmul_unroll))(a, b)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_derivatives_match_finite_differences_and_the_unrolled_product():
    with jax.enable_x64(True):
        a, b = (x.astype(jnp.float64) for x in _matrices(1))
        check_grads(mjx_grad.dot_product_jvp, (a, b), order=2, modes=["fwd", "rev"])

        def loss(f):
            return lambda a, b: jnp.sum(jnp.sin(f(a, b)))

        ours = jax.grad(loss(mjx_grad.dot_product_jvp), argnums=(0, 1))(a, b)
        theirs = jax.grad(loss(mjx_math.matmul_unroll), argnums=(0, 1))(a, b)
        for x, y in zip(ours, theirs):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-12)


def test_the_swap_is_scoped_to_the_context():
    original = mjx_math.matmul_unroll
    with mjx_grad.matmul_jvp_with_dots():
        assert mjx_math.matmul_unroll is mjx_grad.dot_product_jvp
    assert mjx_math.matmul_unroll is original
    with mjx_grad.matmul_jvp_with_dots(enabled=False):
        assert mjx_math.matmul_unroll is original
    try:
        with mjx_grad.matmul_jvp_with_dots():
            raise RuntimeError("tracing failed")
    except RuntimeError:
        pass
    assert mjx_math.matmul_unroll is original  # restored after an error too
