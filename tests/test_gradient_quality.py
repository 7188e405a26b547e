"""experiments/gradient_quality.py: its reference is right on a smooth loss; --quick runs."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest


@pytest.fixture
def quality_script(load_experiment):
    return load_experiment("gradient_quality")


def test_reference_gradient_recovers_a_smooth_gradient(quality_script):
    scales = jnp.array([1.0, 3.0, 0.5, 2.0])

    def loss(theta, key):
        x = theta["x"]
        terms = {"bowl": jnp.sum(scales * x**2), "wave": jnp.sin(x[0])}
        return terms["bowl"] + terms["wave"], (terms, {})

    theta = {"x": jnp.array([0.3, -0.2, 1.0, 0.4])}
    grad, (half_a, half_b), stderr, terms, _ = quality_script.reference_gradient(
        loss, theta, sigma=0.01, pairs=2048, key=jax.random.PRNGKey(0), chunk=512)
    exact = 2.0 * scales * theta["x"] + jnp.array([jnp.cos(0.3), 0.0, 0.0, 0.0])
    assert quality_script.cosine(grad, exact) > 0.999
    assert quality_script.cosine(half_a, half_b) > 0.99
    np.testing.assert_allclose(terms["bowl"] + terms["wave"], grad, rtol=1e-4, atol=1e-6)
    assert np.all(stderr > 0)
    assert quality_script.coordinate_names({"a": jnp.zeros(2), "b": jnp.zeros(())}) == [
        "a[0]", "a[1]", "b"]


@pytest.mark.slow
@pytest.mark.heavy
def test_gradient_quality_quick(quality_script, tmp_path):
    out = tmp_path / "gq"
    assert quality_script.main(["--quick", "--out", str(out)]) == 0
    record = json.loads((out / "results.json").read_text())
    assert set(record["variants"]) == set(quality_script.QUICK_VARIANTS)
    for row in record["variants"].values():
        assert -1.0 - 1e-6 <= row["cosine"] <= 1.0 + 1e-6
        assert row["cost_forward_units"] > 0 and row["samples"] > 0
    assert record["variants"]["windows_25x4"]["charged_rollouts"] == pytest.approx(2.0)
    assert (out / "gradient_quality.png").stat().st_size > 0
