"""experiments/gradient_agreement.py: its estimators agree on a smooth loss; --quick runs."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest



@pytest.fixture
def agreement_script(load_experiment):
    return load_experiment("gradient_agreement")


def test_first_and_zeroth_order_agree_on_a_smooth_loss(agreement_script):
    scales = jnp.array([1.0, 3.0, 0.5, 2.0])

    def loss(theta, key):
        x = theta["x"]
        return jnp.sum(scales * x**2) + jnp.sin(x[0]), None

    theta = {"x": jnp.array([0.3, -0.2, 1.0, 0.4])}
    grads = jax.jit(agreement_script.make_agreement(loss, num_pairs=512, sigma=0.01))(
        theta, jax.random.PRNGKey(0))
    exact = 2.0 * scales * theta["x"] + jnp.array([jnp.cos(0.3), 0.0, 0.0, 0.0])
    np.testing.assert_allclose(grads["fo"], exact, rtol=1e-5)
    np.testing.assert_allclose(grads["fo_smooth"], exact, rtol=1e-2, atol=1e-3)
    summary = agreement_script.summarize([{k: np.asarray(v) for k, v in grads.items()}])
    assert summary["cos_fo_vs_zo_a"]["median"] > 0.95
    assert summary["cos_zo_a_vs_zo_b"]["median"] > 0.95
    assert agreement_script.cosine([1.0, 0.0], [-2.0, 0.0]) == pytest.approx(-1.0)


@pytest.mark.slow
def test_gradient_agreement_quick(agreement_script, tmp_path):
    out = tmp_path / "ga"
    assert agreement_script.main(["--quick", "--out", str(out)]) == 0
    record = json.loads((out / "results.json").read_text())
    start = record["gaits"]["start"]
    for a, b in agreement_script.PAIRS:
        value = start[f"cos_{a}_vs_{b}"]["median"]
        assert -1.0 - 1e-6 <= value <= 1.0 + 1e-6
    assert start["norm_fo"] > 0.0 and np.isfinite(start["norm_zo_a"])
