"""Splitting batches over devices: when it is safe on CPU host devices."""

from types import SimpleNamespace

import jax

from quad_jax import parallel
from quad_jax.parallel import CPU_MAX_ROWS_PER_DEVICE


def test_sharding_is_safe_up_to_the_cpu_rows_per_device():
    cpus = [SimpleNamespace(platform="cpu")] * 2
    assert parallel.sharding_is_safe(2 * CPU_MAX_ROWS_PER_DEVICE, cpus)
    assert not parallel.sharding_is_safe(2 * CPU_MAX_ROWS_PER_DEVICE + 2, cpus)
    # one device, or GPUs, never hit the LAPACK thread-pool wait
    assert parallel.sharding_is_safe(10**6, cpus[:1])
    assert parallel.sharding_is_safe(10**6, [SimpleNamespace(platform="gpu")] * 2)
    assert parallel.sharding_is_safe(10**6) == (len(jax.devices()) == 1
                                               or jax.devices()[0].platform != "cpu")
