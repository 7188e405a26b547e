"""Gradient estimators and the population update on smooth toy losses (no MJX)."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from quad_jax.opt import estimators
from quad_jax.opt.optimizer import population_step

A = jnp.array([1.0, 3.0, 0.5])
B = jnp.array([0.2, -1.0, 0.7])


def quadratic(theta, key):
    """Smooth test loss with a known gradient (Gaussian smoothing leaves it unchanged)."""
    x = theta["x"]
    return jnp.sum(A * x**2) + jnp.dot(B, x), {"norm": jnp.sum(x**2)}


def analytic_grad(x):
    return 2 * A * x + B


THETA = {"x": jnp.array([0.3, -0.2, 1.1])}


def test_first_order_is_exact():
    est = estimators.first_order(quadratic, THETA, jax.random.PRNGKey(0))
    np.testing.assert_allclose(est.grad["x"], analytic_grad(THETA["x"]), rtol=1e-6)
    assert bool(est.finite) and float(est.alpha) == 1.0


def test_zeroth_order_matches_analytic_gradient():
    est = estimators.zeroth_order(quadratic, THETA, jax.random.PRNGKey(1), num_pairs=20000,
                                  sigma=0.05)
    # standard error per component ~ |grad| / sqrt(N) = 0.02
    np.testing.assert_allclose(est.grad["x"], analytic_grad(THETA["x"]), atol=0.08)
    np.testing.assert_allclose(est.value, quadratic(THETA, None)[0], rtol=1e-6)
    assert float(est.grad_variance) > 0


def test_zeroth_order_is_antithetic():
    # For a linear loss, antithetic pairs give the exact gradient with any sample count.
    linear = lambda th, key: (jnp.dot(B, th["x"]), None)  # noqa: E731
    est = estimators.zeroth_order(linear, THETA, jax.random.PRNGKey(2), num_pairs=3, sigma=0.3)
    # one pair's estimate is (B . e) e: unbiased, and exact along the sampled directions
    assert np.all(np.isfinite(est.grad["x"]))
    est_many = estimators.zeroth_order(linear, THETA, jax.random.PRNGKey(2), num_pairs=20000)
    np.testing.assert_allclose(est_many.grad["x"], B, atol=0.05)


def test_hybrid_trusts_consistent_first_order_gradients():
    est = estimators.hybrid(quadratic, THETA, jax.random.PRNGKey(3), num_pairs=64, sigma=0.05)
    np.testing.assert_allclose(est.grad["x"], analytic_grad(THETA["x"]), atol=0.05)
    # first-order samples vary far less than zeroth-order ones here: alpha close to 1
    assert float(est.alpha) > 0.9


def test_hybrid_falls_back_to_zeroth_order_when_first_order_is_biased():
    # A loss whose reported gradient is wrong (as through stiff contact): FO is biased.
    @jax.custom_jvp
    def f(x):
        return jnp.sum(A * x**2)

    @f.defjvp
    def _f_jvp(primals, tangents):
        (x,), (dx,) = primals, tangents
        return f(x), jnp.dot(-10.0 * jnp.ones_like(x), dx)  # biased "gradient"

    loss = lambda th, key: (f(th["x"]), None)  # noqa: E731
    est = estimators.hybrid(loss, THETA, jax.random.PRNGKey(4), num_pairs=256, sigma=0.05)
    assert float(est.alpha) < 0.2
    np.testing.assert_allclose(est.grad["x"], 2 * A * THETA["x"], atol=0.5)


def test_non_finite_values_are_sanitised():
    bad = lambda th, key: (jnp.sum(th["x"]) * jnp.nan, None)  # noqa: E731
    for name in estimators.ESTIMATORS:
        fn = estimators.get_estimator(name) if name == "first_order" else \
            estimators.get_estimator(name, num_pairs=2, sigma=0.1)
        est = fn(bad, THETA, jax.random.PRNGKey(0))
        assert not bool(est.finite)
        assert np.all(np.isfinite(est.grad["x"])) and float(est.value) == np.inf


def test_nan_candidate_is_contained_in_population_step():
    def loss(theta, key):
        x = theta["x"]
        value = jnp.sum((x - 1.0) ** 2)
        return jnp.where(x[0] > 5.0, jnp.nan, value), None

    theta = {"x": jnp.array([[0.0, 0.0], [9.0, 9.0], [0.5, -0.5]])}
    opt = optax.adam(0.1)
    opt_state = jax.vmap(opt.init)(theta)
    for name in estimators.ESTIMATORS:
        est_fn = estimators.get_estimator(name) if name == "first_order" else \
            estimators.get_estimator(name, num_pairs=4, sigma=0.1)
        new_theta, new_state, est = population_step(loss, est_fn, opt, theta, opt_state,
                                                    jax.random.PRNGKey(0))
        finite = np.asarray(est.finite)
        assert finite.tolist() == [True, False, True], name
        np.testing.assert_array_equal(new_theta["x"][1], theta["x"][1])  # bad one untouched
        assert not np.allclose(new_theta["x"][0], theta["x"][0])  # good ones moved
        for leaf in jax.tree.leaves(new_state):
            assert np.all(np.isfinite(np.asarray(leaf)))


def test_common_random_numbers_share_the_draws_across_candidates():
    def loss(theta, key):  # a noisy loss: the key's draw shifts the minimum
        return jnp.sum((theta["x"] - jax.random.normal(key, (2,))) ** 2), None

    theta = {"x": jnp.zeros((3, 2))}  # three identical candidates
    opt = optax.sgd(0.1)
    opt_state = jax.vmap(opt.init)(theta)
    est_fn = estimators.get_estimator("first_order")
    key = jax.random.PRNGKey(3)
    _, _, shared = population_step(loss, est_fn, opt, theta, opt_state, key)
    _, _, own = population_step(loss, est_fn, opt, theta, opt_state, key,
                                common_random_numbers=False)
    assert np.allclose(shared.value, shared.value[0])
    assert len(set(np.round(np.asarray(own.value), 6))) == 3
    assert not np.allclose(own.grad["x"][0], own.grad["x"][1])


def test_estimator_registry_errors():
    with pytest.raises(ValueError, match="unknown estimator 'spsa'"):
        estimators.get_estimator("spsa")
    with pytest.raises(ValueError, match="unknown option"):
        estimators.get_estimator("zeroth_order", num_pairs=2, step=0.1)
    assert estimators.rollouts_per_estimate("first_order") == 1
    assert estimators.rollouts_per_estimate("hybrid", 3) == 7
    # differentiated rollouts are charged their windows' steps too; ES rollouts are not
    assert estimators.rollouts_per_estimate("first_order", 2, 1.25) == 1.25
    assert estimators.rollouts_per_estimate("hybrid", 3, 1.5) == 10
    assert estimators.rollouts_per_estimate("zeroth_order", 3, 1.5) == 7
