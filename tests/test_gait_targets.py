"""experiments/gait_targets.py --quick: optimiser vs grid, verification and energy breakdown."""

import json
from pathlib import Path

import pytest

from quad_jax.jobs import simulate


def test_robot_and_speed_come_from_the_config_unless_given(load_experiment):
    module = load_experiment("gait_targets")
    config = str(Path(__file__).resolve().parents[1] / "configs" / "optimize_trot_go1.yaml")
    parse = module.build_parser().parse_args
    cfg, base = module.experiment_config(parse(["--config", config]))
    assert (cfg.robot, cfg.objective.target_speed, base) == ("go1", 0.8, [])
    cfg, base = module.experiment_config(parse(["--config", config, "--robot", "planar",
                                                "--speed", "1.2", "--set", "seed=3"]))
    assert (cfg.robot, cfg.objective.target_speed, cfg.seed) == ("planar", 1.2, 3)
    assert base == ["seed=3", "robot=planar"]
    cfg, _ = module.experiment_config(parse([]))  # the built-in default
    assert (cfg.robot, cfg.objective.target_speed) == ("planar", 1.0)


@pytest.mark.slow
def test_gait_targets_quick(tmp_path, load_experiment):
    module = load_experiment("gait_targets")
    assert module.main(["--quick", "--seeds", "1,0", "--out", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "targets.json").read_text())
    comparison = record["comparison"]
    assert comparison["grid"]["rollouts"] <= comparison["optimiser"]["rollouts"]
    for name in ("optimiser", "grid"):
        v = comparison[name]["verification"]
        assert v["num_rollouts"] == 2 and v["falls"] in (0, 1, 2)
        energy = comparison[name]["energy_breakdown_nominal"]
        parts = sum(x for k, x in energy.items() if k != "cost_of_transport")
        assert parts == pytest.approx(energy["cost_of_transport"], rel=1e-4)
    ratio = comparison["optimiser"]["verification"]["cost_of_transport"] / comparison["grid"][
        "verification"]["cost_of_transport"]
    seeds = record["seeds"]
    assert [r["seed"] for r in seeds] == [1, 0]
    assert comparison["grid"]["seed"] == 0  # the config's seed, not the first of --seeds
    # every verified gait is written as a gait YAML that simulate accepts
    files = sorted(p.name for p in (tmp_path / "gaits").iterdir())
    assert files == ["grid_1mps.yaml", "optimiser_1mps_seed0.yaml", "optimiser_1mps_seed1.yaml"]
    setup = simulate.prepare("planar", comparison["grid"]["gait_file"], seconds=0.5)
    assert float(setup.params.step_time) == pytest.approx(comparison["grid"]["gait"]["step_time"])
    assert seeds[0]["cot_ratio_vs_grid"] == pytest.approx(ratio)
    # the seeds differ in initial population and training draws, not in the unseen models
    assert seeds[0]["gait"] != seeds[1]["gait"]
    median = (seeds[0]["cot_ratio_vs_grid"] + seeds[1]["cot_ratio_vs_grid"]) / 2
    assert record["cot_ratio_optimiser_vs_grid"] == pytest.approx(median)
    assert record["targets"]["cot_at_most_0.7x_grid"] == (median <= 0.7)
    assert record["targets"]["zero_falls"] == all(r["falls"] == 0 for r in seeds)
