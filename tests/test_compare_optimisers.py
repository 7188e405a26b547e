"""experiments/compare_optimisers.py: the rollouts-to-CMA-ES summary and a --quick run."""

import json

import numpy as np
import pytest



@pytest.fixture
def compare_script(load_experiment):
    return load_experiment("compare_optimisers")


def _run(seed, curve, score, held_out_curve=None):
    return {"seed": seed, "curve": curve, "held_out_curve": held_out_curve or [(curve[-1][0], score)],
            "held_out": {"score": score, "mean_forward_velocity": 1.0, "cost_of_transport": 0.5},
            "wall_s": 1.0}


def test_summary_counts_rollouts_until_the_cmaes_final_score(compare_script):
    results = {
        "cmaes": [_run(0, [(32, 1.0), (64, 0.6)], 0.7), _run(1, [(32, 0.9), (64, 0.4)], 0.5)],
        # reaches the CMA-ES median final (0.5) at 16 and 48 rollouts: median 32 = 0.5x 64
        # held out (CMA-ES median final 0.6): at 32 and never -> median inf
        "first_order": [_run(0, [(16, 0.45), (32, 0.4)], 0.6, [(16, 0.9), (32, 0.6)]),
                        _run(1, [(16, 0.8), (48, 0.5)], 0.8, [(16, 0.7), (48, 0.8)])],
        "zeroth_order": [_run(0, [(64, 0.9)], 1.0), _run(1, [(64, 0.7)], 0.9)],
    }
    table = compare_script.summarize(results, budget=64)
    assert table["first_order"]["rollouts_to_cmaes_final"] == 32
    assert table["first_order"]["rollouts_ratio_vs_cmaes"] == pytest.approx(0.5)
    assert table["zeroth_order"]["rollouts_to_cmaes_final"] == float("inf")
    assert table["first_order"]["rollouts_to_cmaes_final_held_out"] == float("inf")
    assert table["zeroth_order"]["rollouts_ratio_vs_cmaes_held_out"] == float("inf")
    # held out after 32 rollouts: first order 0.6 and 0.7; CMA-ES had no gait at 32 yet
    assert table["first_order"]["held_out_at_half_budget_median"] == pytest.approx(0.65)
    assert np.isnan(table["cmaes"]["held_out_at_half_budget_median"])
    assert table["cmaes"]["held_out_median"] == pytest.approx(0.6)
    assert (table["cmaes"]["held_out_min"], table["cmaes"]["held_out_max"]) == (0.5, 0.7)


def test_paired_differences_match_seeds_count_wins_and_bound_the_median(compare_script):
    a = [_run(s, [(8, 1.0)], v) for s, v in zip(range(5), (0.9, 1.1, 0.8, 1.0, 0.7))]
    b = [_run(s, [(8, 1.0)], v) for s, v in zip((4, 3, 2, 1, 0, 9), (1.0, 1.0, 1.0, 1.0, 1.0, 5.0))]
    pair = compare_script.paired_differences({"a": a, "b": b})["a_minus_b"]
    assert pair["seeds"] == [0, 1, 2, 3, 4]  # seed 9 has no partner
    assert pair["differences"] == pytest.approx([-0.1, 0.1, -0.2, 0.0, -0.3])
    assert (pair["a_wins"], pair["b_wins"], pair["ties"]) == (3, 1, 1)
    assert pair["median_difference"] == pytest.approx(-0.1)
    assert -0.3 - 1e-12 <= pair["ci95_low"] <= pair["median_difference"] <= pair["ci95_high"] <= 0.1 + 1e-12
    assert compare_script.paired_differences({"a": a, "b": b}) == {"a_minus_b": pair}  # seeded


def test_resummarize_rewrites_the_summary_of_a_results_file(compare_script, tmp_path):
    results = {"cmaes": [_run(0, [(32, 1.0), (64, 0.6)], 0.7)],
               "first_order": [_run(0, [(16, 0.45), (32, 0.4)], 0.6, [(16, 0.9), (32, 0.6)])]}
    (tmp_path / "results.json").write_text(json.dumps({"budget": 64, "results": results}))
    assert compare_script.main(["--resummarize", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "results.json").read_text())["summary"]
    assert summary["first_order"]["rollouts_to_cmaes_final_held_out"] == 32
    assert summary["paired"]["cmaes_minus_first_order"]["differences"] == pytest.approx([0.1])
    assert (tmp_path / "compare_optimisers.png").stat().st_size > 0


def test_pool_merges_blocks_of_seeds(compare_script, tmp_path):
    for block, seed in (("a", 0), ("b", 1)):
        results = {"cmaes": [_run(seed, [(32, 1.0), (64, 0.6)], 0.7)],
                   "first_order": [_run(seed, [(16, 0.45), (32, 0.4)], 0.6 + seed)]}
        (tmp_path / block).mkdir()
        (tmp_path / block / "results.json").write_text(json.dumps({"budget": 64, "results": results}))
    assert compare_script.main(["--pool", str(tmp_path / "a"), str(tmp_path / "b"),
                                "--out", str(tmp_path / "ab")]) == 0
    summary = json.loads((tmp_path / "ab" / "results.json").read_text())["summary"]
    pair = summary["paired"]["cmaes_minus_first_order"]
    assert pair["seeds"] == [0, 1] and pair["differences"] == pytest.approx([0.1, -0.9])


def test_step_values_read_the_latest_point(compare_script):
    curve = [(16, 0.9), (48, 0.5)]
    got = compare_script._step_values(curve, np.array([8, 16, 40, 48, 64]))
    np.testing.assert_allclose(got, [np.nan, 0.9, 0.9, 0.5, 0.5])


def test_method_budget_gives_gradient_methods_their_fraction(compare_script):
    assert compare_script.method_budget("first_order", 640, 0.5) == 320
    assert compare_script.method_budget("hybrid", 640) == 640
    assert compare_script.method_budget("cmaes", 640, 0.5) == 640
    with pytest.raises(ValueError, match="--gradient-budget = 1.5; allowed"):
        compare_script.method_budget("first_order", 640, 1.5)


def test_final_candidates_are_the_best_and_the_final_population(compare_script):
    run = {"best": "b", "final_population": ("p0", "p1"), "improvements": [(8, "i0"), (16, "b")]}
    assert compare_script.final_candidates(run, 4) == ["b", "p0", "p1"]
    run = {"best": "b", "final_population": (), "improvements": [(8, "i0"), (12, "i1"), (16, "b")]}
    assert compare_script.final_candidates(run, 2) == ["i1", "b"]


def test_selection_reserve_counts_one_rollout_per_candidate_and_model(compare_script):
    from quad_jax.opt.config import load_optimize_config

    cfg = load_optimize_config(None, ["population.size=16"])
    assert compare_script.selection_reserve("first_order", cfg, 16, 2) == 34  # best + 16
    assert compare_script.selection_reserve("cmaes", cfg, 16, 2) == 36  # best, mean + 16
    assert compare_script.selection_reserve("random", cfg, 16, 1) == 17
    assert compare_script.selection_reserve("default", cfg, 16, 2) == 0
    assert compare_script.selection_reserve("first_order", cfg, 16, 0) == 0


@pytest.mark.parametrize("models, message", [("-1", "--final-selection = -1; allowed"),
                                             ("50", "one round of it needs 4")])
def test_bad_final_selection_is_a_clear_error(compare_script, tmp_path, capsys, models, message):
    with pytest.raises(SystemExit) as exit_info:
        compare_script.main(["--quick", "--methods", "cmaes", "--final-selection", models,
                             "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_compare_optimisers_quick(compare_script, tmp_path):
    methods = ["zeroth_order", "cmaes", "random", "grid", "default"]
    assert compare_script.main(["--quick", "--methods", ",".join(methods),
                                "--gradient-budget", "0.5", "--final-selection", "1",
                                "--out", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert set(record["results"]) == set(methods)
    assert record["gradient_budget_fraction"] == 0.5
    for method, runs in record["results"].items():
        (run,) = runs  # --quick: one seed
        budget = record["budget"] * (0.5 if method == "zeroth_order" else 1.0)
        assert 0 < run["curve"][-1][0] <= budget, method
        selection = run["final_selection"]
        if method in ("zeroth_order", "cmaes"):  # population methods choose among 3 and 6 gaits
            assert len(selection["scores"]) == {"zeroth_order": 3, "cmaes": 6}[method]
            assert selection["rollouts"] == run["curve"][-1][0] - run["curve"][-2][0]
            assert run["held_out_curve"][-1][0] == run["curve"][-1][0]  # the chosen gait
        elif method == "default":
            assert selection is None, method
        assert np.isfinite(run["held_out"]["score"]), method
        values = [v for _, v in run["curve"]]
        assert values == sorted(values, reverse=True), method  # best-so-far never worsens
        # one held-out score per new best, in the order the run found them
        rollouts = [n for n, _ in run["held_out_curve"]]
        assert rollouts == sorted(set(rollouts)) and rollouts[-1] <= run["curve"][-1][0], method
        assert np.isfinite([v for _, v in run["held_out_curve"]]).all(), method
    summary = record["summary"]
    assert "rollouts_to_cmaes_final" in summary["zeroth_order"]
    # the tutorial's defaults barely move: every search beats them on held-out models
    assert all(summary[m]["held_out_median"] < summary["default"]["held_out_median"]
               for m in methods if m != "default")
    assert (tmp_path / "compare_optimisers.png").stat().st_size > 0
