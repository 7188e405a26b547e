"""experiments/pool_seeds.py: medians over the seeds of several gait_targets.py runs."""

import json

import pytest

from quad_jax.opt.config import OptimizeConfig


def _write_run(folder, seeds, ratios, grid_cot=0.4, overrides=None, drop=None, falls=()):
    config = OptimizeConfig().model_dump()
    for section, values in (overrides or {}).items():
        config[section].update(values)
    if drop:  # a run from before this key existed
        section, key = drop
        del config[section][key]
    rows = [{"seed": s, "cot_ratio_vs_grid": r, "mean_forward_velocity": 1.0,
             "falls": int(s in falls),
             "final_training_objective": 1.0 + r, "gait": {"step_time": 0.4 + r, "duty": 0.5}}
            for s, r in zip(seeds, ratios)]
    folder.mkdir()
    (folder / "targets.json").write_text(json.dumps({
        "config": config, "seeds": rows,
        "comparison": {"grid": {"verification": {"cost_of_transport": grid_cot}}}}))
    return folder


def test_runs_pool_by_config_and_seeds_count_once(tmp_path, load_experiment, capsys):
    module = load_experiment("pool_seeds")
    a = _write_run(tmp_path / "a", [0, 1, 2], [0.60, 0.80, 0.71], drop=("population", "islands"))
    b = _write_run(tmp_path / "b", [3, 4], [0.69, 0.75], falls=(4,))
    c = _write_run(tmp_path / "c", [0, 1], [0.5, 0.9], overrides={"population": {"islands": 4}})
    out = tmp_path / "pooled.json"
    assert module.main([str(a), str(b), str(c), "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    first, islands = result["groups"]
    # a lacks `islands`: it counts with the default 1, so a and b pool
    assert [r["seed"] for r in first["seeds"]] == [0, 1, 2, 3, 4]
    assert first["median_cot_ratio"] == pytest.approx(0.71)
    assert first["seeds_meeting"] == 2
    assert first["seeds_with_falls"] == 1  # seed 4
    assert islands["differs_from_first_at"] == ["population.islands"]
    assert islands["median_cot_ratio"] == pytest.approx(0.7)
    # ratio = training value - 1 = step time - 0.4 in the fixture: perfectly correlated
    corr = result["correlations"]
    assert corr["num_runs"] == 7
    assert corr["r_training_value"] == pytest.approx(1.0)
    assert corr["r_step_time"] == pytest.approx(1.0)
    assert "0.7100" in capsys.readouterr().out


def test_a_repeated_seed_or_another_grid_is_a_clear_error(tmp_path, load_experiment, capsys):
    module = load_experiment("pool_seeds")
    a = _write_run(tmp_path / "a", [0, 1], [0.7, 0.7])
    again = _write_run(tmp_path / "again", [1], [0.6])
    other = _write_run(tmp_path / "other", [5], [0.6], grid_cot=0.5)
    with pytest.raises(SystemExit):
        module.main([str(a), str(again), "--out", str(tmp_path / "x.json")])
    assert "seed 1 appears in both" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        module.main([str(a), str(other), "--out", str(tmp_path / "x.json")])
    assert "grid CoT 0.500000 differs" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        module.main([str(tmp_path / "missing"), "--out", str(tmp_path / "x.json")])
    assert "no targets.json" in capsys.readouterr().err
