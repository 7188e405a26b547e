"""Gradient estimators for one candidate: first-order, zeroth-order (ES) and hybrid.

Each estimator takes ``loss_fn(theta, key) -> (loss, aux)`` for ONE candidate
(``theta`` any pytree, ``key`` selecting the randomised models) and returns an
:class:`Estimate`. Populations use ``jax.vmap`` with the key shared
(``in_axes=(0, None)``): common random numbers, i.e. every candidate sees the
same randomised models and the same perturbation directions in an iteration.

* ``first_order``: ``jax.grad`` through the MJX rollout (truncate it with
  ``SimConfig.truncation_window``).
* ``zeroth_order``: antithetic Gaussian smoothing,
  ``g = 1/(2 sigma N) sum_i (f(theta + sigma e_i) - f(theta - sigma e_i)) e_i``.
* ``hybrid``: the alpha-order estimator of Suh et al. (2022): first-order
  gradients at the same perturbed points and the zeroth-order estimate are
  blended by inverse variance, ``alpha = var_zo / (var_fo + var_zo)``, and
  alpha is shrunk when the two disagree by more than their confidence width
  (first-order gradients through contact can be biased).

A non-finite loss at the candidate itself is reported as ``+inf`` (it ranks last
in every selection); non-finite losses of ES perturbations become ``NAN_PENALTY``
(so finite differences stay finite) and non-finite gradients become zero, so one
bad candidate cannot poison the population or the optimiser state;
``Estimate.finite`` reports it.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from quad_jax.opt.config import ESTIMATORS

NAN_PENALTY = 1e3


class Estimate(NamedTuple):
    """Loss at ``theta``, gradient estimate (same pytree as theta) and diagnostics."""

    value: jax.Array
    grad: object
    aux: object
    finite: jax.Array  # bool: loss and gradient were finite before sanitising
    alpha: jax.Array  # weight of the first-order part (1 FO, 0 ZO)
    grad_variance: jax.Array  # trace of the estimate's covariance (0 if unknown)


def _sanitize_value(v):
    return jnp.where(jnp.isfinite(v), v, NAN_PENALTY)


def _rank_value(v):
    return jnp.where(jnp.isfinite(v), v, jnp.inf)


def _sanitize_grad(g):
    ok = jnp.all(jnp.isfinite(g))
    return jnp.where(ok, g, 0.0), ok


def first_order(loss_fn: Callable, theta, key) -> Estimate:
    """Exact gradient of the (randomised) loss by backpropagation through the rollout."""
    (value, aux), grad = jax.value_and_grad(loss_fn, has_aux=True)(theta, key)
    flat, unravel = ravel_pytree(grad)
    flat, ok = _sanitize_grad(flat)
    finite = ok & jnp.isfinite(value)
    return Estimate(_rank_value(value), unravel(flat), aux, finite,
                    jnp.ones_like(value), jnp.zeros_like(value))


def _perturbations(theta, key, num_pairs: int):
    flat, unravel = ravel_pytree(theta)
    eps = jax.random.normal(key, (num_pairs, flat.shape[0]), flat.dtype)
    return flat, unravel, jnp.concatenate([eps, -eps], axis=0)


def zeroth_order(loss_fn: Callable, theta, key, num_pairs: int = 4, sigma: float = 0.1) -> Estimate:
    """Antithetic Gaussian-smoothing gradient from ``2 num_pairs + 1`` rollouts.

    Args:
      loss_fn: ``(theta, key) -> (loss, aux)``.
      theta: the candidate.
      key: PRNG key: perturbations and randomised models (shared by the population).
      num_pairs: antithetic pairs N.
      sigma: smoothing scale in ``theta`` units.
    """
    k_eps, k_loss = jax.random.split(key)
    flat, unravel, eps = _perturbations(theta, k_eps, num_pairs)
    values, _ = jax.vmap(lambda e: loss_fn(unravel(flat + sigma * e), k_loss))(eps)
    values = _sanitize_value(values)
    center, aux = loss_fn(theta, k_loss)
    diff = (values[:num_pairs] - values[num_pairs:]) / (2.0 * sigma)
    samples = diff[:, None] * eps[:num_pairs]
    grad = jnp.mean(samples, axis=0)
    var = jnp.sum(jnp.var(samples, axis=0)) / num_pairs
    grad, ok = _sanitize_grad(grad)
    finite = ok & jnp.isfinite(center)
    return Estimate(_rank_value(center), unravel(grad), aux, finite, jnp.zeros_like(center), var)


def hybrid(loss_fn: Callable, theta, key, num_pairs: int = 4, sigma: float = 0.1,
           bias_tolerance: float = 2.0) -> Estimate:
    """Alpha-order blend of first-order and zeroth-order estimates (Suh et al. 2022).

    First-order gradients are taken at the same ``2 N`` perturbed points the
    zeroth-order estimate uses, so both estimate the gradient of the same
    smoothed loss and their sample variances are comparable.

    Args:
      loss_fn: ``(theta, key) -> (loss, aux)``.
      theta: the candidate.
      key: PRNG key (shared by the population).
      num_pairs: antithetic pairs N.
      sigma: smoothing scale in ``theta`` units.
      bias_tolerance: allowed disagreement ``|g_fo - g_zo|`` in units of the
        combined standard error before alpha is shrunk.
    """
    k_eps, k_loss = jax.random.split(key)
    flat, unravel, eps = _perturbations(theta, k_eps, num_pairs)

    def value_and_flat_grad(e):
        (v, _), g = jax.value_and_grad(loss_fn, has_aux=True)(unravel(flat + sigma * e), k_loss)
        return v, ravel_pytree(g)[0]

    values, grads = jax.vmap(value_and_flat_grad)(eps)
    fo_ok = jnp.all(jnp.isfinite(grads), axis=-1) & jnp.isfinite(values)
    n_ok = jnp.maximum(jnp.sum(fo_ok), 1.0)
    grads = jnp.where(fo_ok[:, None], grads, 0.0)
    g_fo = jnp.sum(grads, axis=0) / n_ok
    var_fo = jnp.sum(jnp.sum(fo_ok[:, None] * (grads - g_fo[None, :]) ** 2, axis=0)) / (n_ok * n_ok)
    values = _sanitize_value(values)
    diff = (values[:num_pairs] - values[num_pairs:]) / (2.0 * sigma)
    zo_samples = diff[:, None] * eps[:num_pairs]
    g_zo = jnp.mean(zo_samples, axis=0)
    var_zo = jnp.sum(jnp.var(zo_samples, axis=0)) / num_pairs
    alpha = var_zo / (var_fo + var_zo + 1e-12)
    # If too few first-order samples were finite, trust zeroth order only.
    alpha = jnp.where(jnp.sum(fo_ok) >= num_pairs, alpha, 0.0)
    gap = jnp.linalg.norm(g_fo - g_zo)
    width = bias_tolerance * jnp.sqrt(var_fo + var_zo) + 1e-12
    alpha = jnp.where(gap > width, alpha * width / gap, alpha)
    grad = alpha * g_fo + (1.0 - alpha) * g_zo
    variance = alpha**2 * var_fo + (1 - alpha) ** 2 * var_zo
    center, aux = loss_fn(theta, k_loss)
    grad, ok = _sanitize_grad(grad)
    finite = ok & jnp.isfinite(center)
    return Estimate(_rank_value(center), unravel(grad), aux, finite, alpha, variance)


def get_estimator(name: str, **options) -> Callable:
    """``(loss_fn, theta, key) -> Estimate`` for a named estimator.

    Raises:
      ValueError: unknown estimator name or options.
    """
    if name == "first_order":
        if options:
            raise ValueError(f"estimator first_order takes no options, got {sorted(options)}")
        return first_order
    if name == "zeroth_order":
        allowed = {"num_pairs", "sigma"}
    elif name == "hybrid":
        allowed = {"num_pairs", "sigma", "bias_tolerance"}
    else:
        raise ValueError(f"unknown estimator {name!r}; allowed: {', '.join(ESTIMATORS)}")
    extra = sorted(set(options) - allowed)
    if extra:
        raise ValueError(f"estimator {name} got unknown option(s) {extra}; allowed: {sorted(allowed)}")
    fn = zeroth_order if name == "zeroth_order" else hybrid
    return lambda loss_fn, theta, key: fn(loss_fn, theta, key, **options)


def rollouts_per_estimate(name: str, num_pairs: int = 4, gradient_cost: float = 1.0) -> float:
    """Rollouts (per randomised model) one estimate is charged.

    Args:
      name: estimator name.
      num_pairs: antithetic pairs (zeroth_order, hybrid).
      gradient_cost: rollouts one differentiated rollout is charged
        (:attr:`Simulator.gradient_rollout_cost`: 1, or more with gradient windows).
    """
    if name == "first_order":
        return gradient_cost
    if name == "hybrid":
        return 2 * num_pairs * gradient_cost + 1
    return 2 * num_pairs + 1
