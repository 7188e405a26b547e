"""Splitting batches over devices: when it is safe on CPU host devices."""

from types import SimpleNamespace

import jax

from quad_jax.core import parallel
from quad_jax.core.parallel import CPU_MAX_ROWS_PER_DEVICE


def test_sharding_is_safe_up_to_the_cpu_rows_per_device():
    cpus = [SimpleNamespace(platform="cpu")] * 2
    assert parallel.sharding_is_safe(2 * CPU_MAX_ROWS_PER_DEVICE, cpus)
    assert not parallel.sharding_is_safe(2 * CPU_MAX_ROWS_PER_DEVICE + 2, cpus)
    # one device, or GPUs, never hit the LAPACK thread-pool wait
    assert parallel.sharding_is_safe(10**6, cpus[:1])
    assert parallel.sharding_is_safe(10**6, [SimpleNamespace(platform="gpu")] * 2)
    assert parallel.sharding_is_safe(10**6) == (len(jax.devices()) == 1
                                               or jax.devices()[0].platform != "cpu")


def test_larger_robots_get_the_smaller_limit():
    cpus = [SimpleNamespace(platform="cpu")] * 2
    large = parallel.CPU_MAX_ROWS_PER_DEVICE_LARGE
    assert parallel.sharding_is_safe(2 * CPU_MAX_ROWS_PER_DEVICE, cpus, nv=7)  # planar
    assert parallel.sharding_is_safe(2 * large, cpus, nv=18)
    assert not parallel.sharding_is_safe(2 * large + 1, cpus, nv=18)  # go1, Go2
    # the default go1 / Go2 training (16 candidates, one window) still shards
    from quad_jax.opt.config import load_optimize_config
    from quad_jax.opt.optimizer import GaitOptimizer

    opt = GaitOptimizer(load_optimize_config(None, ["robot=go1"]))
    assert parallel.sharding_is_safe(opt.rollouts_per_iteration, cpus, nv=18)
