"""experiments/energy_by_phase.py: joint work and foot forces over the gait cycle (native)."""

import json

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_energy_by_phase_of_the_default_trot(tmp_path, load_experiment):
    module = load_experiment("energy_by_phase")
    assert module.main(["--seconds", "1.5", "--warmup", "0.5", "--bins", "10",
                        "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "energy_by_phase.json").read_text())
    assert (tmp_path / "energy_by_phase.png").stat().st_size > 0
    assert result["robot"] == "planar" and not result["fell"]
    # the binned work adds up to the rollout's cost of transport
    assert sum(result["work_totals"].values()) == pytest.approx(result["cost_of_transport"],
                                                                rel=1e-4)
    assert all(len(v) == 10 for v in result["work"].values())
    # feet carry the body in planned stance and are (mostly) off the ground mid-swing
    centres = np.asarray(result["phase_bins"])
    force = np.asarray(result["mean_normal_force"])
    stance = centres < result["duty"]
    mid_swing = np.abs(centres - (1.0 + result["duty"]) / 2) < 0.1
    assert force[stance].mean() > 0.5 * result["landing"]["weight_share"]
    assert force[mid_swing].max() < 0.1 * force[stance].mean()
    # the foot forces and the measured contacts agree
    assert np.asarray(result["contact_fraction"])[mid_swing].max() < 0.2


def test_energy_by_phase_rejects_a_warmup_beyond_the_rollout(tmp_path, load_experiment, capsys):
    module = load_experiment("energy_by_phase")
    assert module.main(["--seconds", "1.0", "--warmup", "2.0", "--out", str(tmp_path)]) == 2
    assert "warmup must lie in [0, seconds=1.0), got 2.0" in capsys.readouterr().err
