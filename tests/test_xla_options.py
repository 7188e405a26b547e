"""XLA compiler options: the emitter choice, its checks and its effect on values."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quad_jax.core import xla_options
from quad_jax.core.xla_options import ENV_VAR, LEGACY_CPU_EMITTERS, NO_YNN_FUSIONS, YNN_ENV_VAR


def test_choice_per_function_kind(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.delenv(YNN_ENV_VAR, raising=False)
    assert jax.default_backend() == "cpu"
    legacy_no_ynn = {**LEGACY_CPU_EMITTERS, **NO_YNN_FUSIONS}
    assert xla_options.compiler_options() == legacy_no_ynn  # forward-only rollouts
    assert xla_options.compiler_options(differentiates=True) == NO_YNN_FUSIONS
    monkeypatch.setenv(ENV_VAR, "legacy")
    assert xla_options.compiler_options(differentiates=True) == legacy_no_ynn
    monkeypatch.setenv(ENV_VAR, "default")
    assert xla_options.compiler_options() == NO_YNN_FUSIONS
    assert xla_options.compiler_options(choice="auto") == legacy_no_ynn
    monkeypatch.setenv(YNN_ENV_VAR, "on")  # XLA's own choice of YNN fusions
    assert xla_options.compiler_options() is None
    assert xla_options.compiler_options(choice="auto") == LEGACY_CPU_EMITTERS


def test_bad_choice_is_a_clear_error(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "fastest")
    with pytest.raises(ValueError, match=r"QUAD_JAX_XLA_EMITTERS = 'fastest'.*auto, legacy, "
                                         r"default"):
        xla_options.compiler_options()
    monkeypatch.delenv(ENV_VAR)
    with pytest.raises(ValueError, match="'quick' is not one of auto, legacy, default"):
        xla_options.compiler_options(choice="quick")
    monkeypatch.setenv(YNN_ENV_VAR, "maybe")
    with pytest.raises(ValueError, match=r"QUAD_JAX_XLA_YNN = 'maybe'.*off, on"):
        xla_options.compiler_options()


def test_jit_with_legacy_emitters_gives_the_same_values(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.delenv(YNN_ENV_VAR, raising=False)

    def f(x):
        return jnp.sum(jnp.sin(x) * jnp.exp(-x) / (1.0 + x * x))

    x = jnp.linspace(0.0, 3.0, 257)
    legacy = xla_options.jit(f)
    np.testing.assert_allclose(float(legacy(x)), float(jax.jit(f)(x)), rtol=1e-6)
    assert legacy.lower(x).compile() is not None
