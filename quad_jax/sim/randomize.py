"""Domain randomisation: batched ``mjx.Model`` fields plus an ``in_axes`` tree.

Following MuJoCo Playground, a randomised batch is ONE ``mjx.Model`` whose
randomised fields carry a leading batch axis, plus an ``in_axes`` tree that
says which fields are batched::

    models, axes = randomize_models(sim.model, key, 32, DomainRanges())
    rollouts = jax.vmap(sim.rollout, in_axes=(None, axes))(params, models)

Randomised: ground/foot friction, every link's mass (inertia scaled alike), a
payload on the base, and motor strength (actuator gear). Pushes are sampled by
:func:`random_pushes` and passed to the rollout separately.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from quad_jax.sim.control import Push
from quad_jax.core.mjx_import import mjx
from quad_jax.sim.config import DomainRanges, PushRanges

RANDOMISED_FIELDS = ("geom_friction", "body_mass", "body_inertia", "actuator_gear")


def _uniform(key, shape, bounds):
    return jax.random.uniform(key, shape, minval=bounds[0], maxval=bounds[1])


def randomize_models(model: mjx.Model, key: jax.Array, num: int,
                     ranges: DomainRanges = DomainRanges(), base_body_id: int = 1):
    """Sample ``num`` randomised copies of ``model``.

    Args:
      model: the nominal MJX model.
      key: PRNG key.
      num: number of models.
      ranges: sampling ranges.
      base_body_id: body that receives the payload.

    Returns:
      ``(models, in_axes)``: an ``mjx.Model`` with batched randomised fields
      (leading axis ``num``) and the matching ``in_axes`` tree for ``jax.vmap``.
    """
    k_fric, k_mass, k_load, k_motor = jax.random.split(key, 4)
    friction = _uniform(k_fric, (num,), ranges.friction)
    geom_friction = jnp.broadcast_to(model.geom_friction, (num,) + model.geom_friction.shape)
    geom_friction = geom_friction.at[:, :, 0].set(friction[:, None])
    scale = _uniform(k_mass, (num, model.nbody), ranges.mass_scale)
    payload = _uniform(k_load, (num,), ranges.payload)
    body_mass = model.body_mass[None] * scale
    new_base = body_mass[:, base_body_id] + payload
    base_ratio = new_base / jnp.maximum(body_mass[:, base_body_id], 1e-9)
    body_mass = body_mass.at[:, base_body_id].set(new_base)
    body_inertia = model.body_inertia[None] * scale[..., None]
    body_inertia = body_inertia.at[:, base_body_id].multiply(base_ratio[:, None])
    strength = _uniform(k_motor, (num,), ranges.motor_strength)
    actuator_gear = model.actuator_gear[None] * strength[:, None, None]
    models = model.replace(geom_friction=geom_friction, body_mass=body_mass,
                           body_inertia=body_inertia, actuator_gear=actuator_gear)
    return models, model_in_axes(model)


def model_in_axes(model: mjx.Model):
    """``in_axes`` tree for a model batched by :func:`randomize_models`."""
    axes = jax.tree.map(lambda _: None, model)
    return axes.replace(**{name: 0 for name in RANDOMISED_FIELDS})


def random_pushes(key: jax.Array, num: int, ranges: PushRanges = PushRanges()) -> Push:
    """Sample ``num`` horizontal pushes (a batched :class:`Push`)."""
    k_start, k_dur, k_mag, k_dir = jax.random.split(key, 4)
    start = _uniform(k_start, (num,), ranges.start)
    duration = _uniform(k_dur, (num,), ranges.duration)
    magnitude = _uniform(k_mag, (num,), ranges.force)
    if ranges.lateral:
        angle = jax.random.uniform(k_dir, (num,), minval=0.0, maxval=2 * jnp.pi)
    else:
        angle = jnp.where(jax.random.bernoulli(k_dir, 0.5, (num,)), 0.0, jnp.pi)
    force = jnp.stack([magnitude * jnp.cos(angle), magnitude * jnp.sin(angle),
                       jnp.zeros(num)], axis=-1)
    return Push(start, duration, force)


def push_in_axes() -> Push:
    """``in_axes`` for a batched :class:`Push`."""
    return Push(0, 0, 0)
