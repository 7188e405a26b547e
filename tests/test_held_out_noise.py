"""experiments/held_out_noise.py: the spread of held-out scores over draws of the models."""

from __future__ import annotations

import json

import pytest


def test_spread_is_the_sample_spread(load_experiment):
    module = load_experiment("held_out_noise")
    s = module.spread([1.0, 2.0, 3.0])
    assert (s["mean"], s["min"], s["max"]) == (2.0, 1.0, 3.0)
    assert s["std"] == pytest.approx(1.0)


@pytest.mark.slow
def test_held_out_noise_quick(load_experiment, tmp_path):
    module = load_experiment("held_out_noise")
    quick = ["sim.duration=0.4", "sim.warmup=0.1", "sim.window_steps=25",
             "randomization.push=null"]
    argv = ["--out", str(tmp_path), "--models", "1", "--draws", "2"]
    assert module.main(argv + [a for s in quick for a in ("--set", s)]) == 0
    (row,) = json.loads((tmp_path / "held_out_noise.json").read_text())["rows"]
    assert set(row["scores"]) == {"starting", "shipped"} and row["draws"] == 2
    assert "starting_minus_shipped" in row["paired_difference"]
