"""Spreading a batch axis over ``jax.devices()`` with ``jax.sharding``.

XLA on CPU runs one vmapped batch on one core. Splitting the leading (batch /
population) axis over several devices lets each core (or GPU) take a slice::

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python ...   # 2 CPU "devices"

    batch = shard_leading_axis(batch)          # placed across devices
    out = jax.jit(jax.vmap(score))(batch)      # XLA partitions the vmap

The flag must be set before JAX is imported; :func:`force_host_devices` does
that for scripts. Multi-host: start every process with
``jax.distributed.initialize()``; ``jax.devices()`` then lists all hosts'
devices and the same mesh code shards the population across them (each process
must feed the same global batch, e.g. from the same seed).
"""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"


# jaxlib 0.10.2's batched LAPACK Cholesky (two per mjx.step) splits its batch over XLA's
# intra-op thread pool and blocks a pool thread until the pieces are done; with several
# CPU host devices running at once every pool thread can end up waiting. How large a
# batch is split depends on the mass matrix: a free-base 12-joint robot (nv 18) deadlocks
# at batches the planar robot (nv 7) runs, so larger robots get a smaller limit.
CPU_MAX_ROWS_PER_DEVICE = 256  # rows per device for robots with nv <= SMALL_NV
CPU_MAX_ROWS_PER_DEVICE_LARGE = 16  # for larger robots
SMALL_NV = 8


def max_rows_per_device(nv: int | None = None) -> int:
    """Rollouts per CPU device a sharded call may run for a robot with ``nv`` dofs."""
    return CPU_MAX_ROWS_PER_DEVICE if nv is None or nv <= SMALL_NV \
        else CPU_MAX_ROWS_PER_DEVICE_LARGE


def sharding_is_safe(rows: int, devices=None, nv: int | None = None) -> bool:
    """Whether a batch of ``rows`` rollouts per call may be split over ``devices``.

    False on two or more CPU devices when a device would get more than
    :func:`max_rows_per_device` rows (the LAPACK thread-pool deadlock above); one
    device, or a GPU, is always safe.
    """
    devices = jax.devices() if devices is None else devices
    if len(devices) < 2 or devices[0].platform != "cpu":
        return True
    return rows <= max_rows_per_device(nv) * len(devices)


def force_host_devices(count: int) -> None:
    """Ask XLA for ``count`` CPU devices; must run before JAX initialises its backend.

    Raises:
      RuntimeError: if the JAX backend is already initialised with fewer devices.
    """
    flag = f"--xla_force_host_platform_device_count={count}"
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + flag).strip()


def batch_mesh(devices=None) -> Mesh:
    """A 1-D mesh over ``devices`` (default: all), axis name ``"batch"``."""
    devices = jax.devices() if devices is None else devices
    return Mesh(np.asarray(devices), (BATCH_AXIS,))


def leading_axis_sharding(mesh: Mesh | None = None) -> NamedSharding:
    """Sharding that splits an array's leading axis over the mesh."""
    return NamedSharding(mesh or batch_mesh(), PartitionSpec(BATCH_AXIS))


def replicated_sharding(mesh: Mesh | None = None) -> NamedSharding:
    """Sharding that keeps a full copy on every device."""
    return NamedSharding(mesh or batch_mesh(), PartitionSpec())


def shard_leading_axis(tree, mesh: Mesh | None = None):
    """Place every leaf's leading axis across the mesh's devices.

    Raises:
      ValueError: if a leaf's leading size is not divisible by the device count.
    """
    mesh = mesh or batch_mesh()
    n = mesh.devices.size
    for leaf in jax.tree.leaves(tree):
        if np.ndim(leaf) == 0 or np.shape(leaf)[0] % n:
            raise ValueError(
                f"batch size {np.shape(leaf)[:1]} must be a multiple of the {n} devices "
                "to shard it; pick a population/batch size divisible by len(jax.devices())")
    return jax.device_put(tree, leading_axis_sharding(mesh))
