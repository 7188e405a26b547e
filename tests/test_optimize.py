"""The gait optimiser end to end on tiny problems: improvement, resume, sharding, configs."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from quad_jax.gait.config import ConfigError, load_gait_file
from quad_jax.opt.optimizer import GaitOptimizer, select_population, update_archive
from quad_jax.opt.config import load_optimize_config

ROOT = Path(__file__).resolve().parents[1]

# A tiny, fast problem: 0.6 s rollouts, 2 candidates, 1 randomised model, ES gradients.
TINY = [
    "sim.duration=0.6", "sim.warmup=0.2", "population.size=2", "randomization.num_models=1",
    "estimator.name=zeroth_order", "estimator.num_pairs=1", "estimator.sigma=0.2",
    "optimizer.learning_rate=0.3", "optimizer.schedule=constant", "optimizer.iterations=4",
    "initial_gait.step_time=0.5", "initial_gait.step_length=0.06", "objective.target_speed=0.6",
    "checkpoint_every=2", "population.select_every=2", "population.select_fraction=0.5",
    "evaluation.selection_archive=3", "randomization.push=null",
]


@pytest.fixture(scope="module")
def tiny_cfg():
    return load_optimize_config(None, TINY)


@pytest.fixture(scope="module")
def tiny_run(tiny_cfg):
    opt = GaitOptimizer(tiny_cfg)
    state, history = opt.run()
    return opt, state, history


def _theta_np(state):
    return {k: np.asarray(v) for k, v in state.theta.items()}


@pytest.mark.slow
def test_tiny_run_improves_the_objective(tiny_run):
    opt, state, history = tiny_run
    assert len(history) == 4
    first, last = history[0], history[-1]
    assert last["best_value"] < first["pop_min"]
    assert all(h["finite_fraction"] == 1.0 for h in history)
    assert history[-1]["rollouts"] == 4 * opt.rollouts_per_iteration
    # every candidate maps to a feasible gait
    params = opt.params_of(state.best_theta)
    b = opt.space.bounds
    assert b.step_length.low <= float(params.step_length) <= b.step_length.high


@pytest.mark.slow
def test_same_seed_same_result_and_resume_equals_uninterrupted(tiny_cfg, tiny_run, tmp_path):
    _, state_full, _ = tiny_run
    ckpt = tmp_path / "checkpoint.npz"
    opt = GaitOptimizer(tiny_cfg)
    state_half, hist_half = opt.run(checkpoint_path=ckpt, max_iterations=2)  # "interrupted"
    assert ckpt.exists() and len(hist_half) == 2
    resumed, hist = GaitOptimizer(tiny_cfg).run(checkpoint_path=ckpt, resume=True)
    assert resumed.iteration == 4 and len(hist) == 4
    for k, v in _theta_np(state_full).items():
        np.testing.assert_allclose(np.asarray(resumed.theta[k]), v, rtol=1e-6, atol=1e-7)
    assert resumed.best_value == pytest.approx(state_full.best_value, rel=1e-6)
    np.testing.assert_allclose(resumed.archive_value, state_full.archive_value, rtol=1e-6)
    for k, v in state_full.archive_theta.items():
        np.testing.assert_allclose(resumed.archive_theta[k], v, rtol=1e-6, atol=1e-7)
    # a checkpoint from another config is refused with the differing key named
    other = load_optimize_config(None, TINY + ["seed=5"])
    with pytest.raises(ValueError, match="differs in seed"):
        GaitOptimizer(other).run(checkpoint_path=ckpt, resume=True)


@pytest.mark.slow
def test_sharding_over_two_cpu_devices_matches_one_device(tiny_run):
    _, state, _ = tiny_run
    script = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(ROOT)!r})
        from quad_jax.core.parallel import force_host_devices
        force_host_devices(2)
        import jax, numpy as np
        from quad_jax.core.cache import enable_compilation_cache
        enable_compilation_cache()
        from quad_jax.opt.optimizer import GaitOptimizer
        from quad_jax.opt.config import load_optimize_config
        opt = GaitOptimizer(load_optimize_config(None, {TINY!r}))
        assert len(jax.devices()) == 2 and opt.mesh is not None
        # 1024 rollouts per step: more than 256 per CPU device, left on one device
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            big = GaitOptimizer(load_optimize_config(None, {TINY!r} + ["population.size=1024"]))
        assert big.mesh is None and "can deadlock" in str(caught[-1].message)
        state, _ = opt.run()
        shards = len(state.theta["step_length"].sharding.device_set)
        print(json.dumps({{"shards": shards,
                           "theta": {{k: np.asarray(v).tolist() for k, v in state.theta.items()}}}}))
    """)
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["shards"] == 2
    for k, v in _theta_np(state).items():
        np.testing.assert_allclose(np.asarray(result["theta"][k]), v, rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_training_pushes_change_the_rollouts_but_not_the_models():
    """``randomization.push`` pushes each training rollout; ``null`` turns pushes off."""
    pushed = GaitOptimizer(load_optimize_config(None, TINY + [
        "randomization.push.start=[0.2, 0.25]", "randomization.push.force=[80, 100]"]))
    plain = GaitOptimizer(load_optimize_config(None, TINY + ["randomization.push=null"]))
    assert plain.push_ranges is None and pushed.push_ranges.force == [80.0, 100.0]
    key = jax.random.PRNGKey(3)
    params = pushed.start_gait
    _, (_, m_pushed) = jax.jit(pushed.make_loss(1))(params, key)
    _, (_, m_plain) = jax.jit(plain.make_loss(1))(params, key)
    # a 80-100 N push for 0.1-0.2 s moves an 18 kg base by centimetres within 0.35 s
    shift = abs(float(m_pushed["distance"]) - float(m_plain["distance"]))
    assert np.isfinite(float(m_pushed["distance"])) and shift > 2e-3, shift


@pytest.mark.slow
def test_cli_optimize_writes_results_that_simulate_accepts(tmp_path):
    from quad_jax import cli

    out = tmp_path / "run"
    args = ["optimize", "--out", str(out), "--set", "optimizer.iterations=2",
            "--set", "evaluation.num_rollouts=2", "--set", "evaluation.seconds=0.8",
            "--set", "evaluation.selection_models=1", "--set", "evaluation.selection_seconds=0.8",
            "--set", "evaluation.push.start=[0.3, 0.5]",
            "--set", "output.video=false"]
    for item in TINY:
        if not item.startswith("optimizer.iterations"):
            args += ["--set", item]
    assert cli.main(args) == 0
    for name in ("config.yaml", "history.csv", "history.json", "best_gait.yaml", "summary.json",
                 "learning_curves.png", "swing_before_after.png", "checkpoint.npz"):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert yaml.safe_load((out / "config.yaml").read_text())["devices"] >= 1
    before = (out / "summary.json").read_bytes()
    assert cli.main(args) == 2  # a second run into the same folder is refused
    assert (out / "summary.json").read_bytes() == before
    for key in ("objectives", "commanded_speed", "evaluation", "mjx_vs_native", "units"):
        assert key in summary, key
    assert set(summary["objectives"]) == {"first_iteration_best", "best_training",
                                          "selected_on_held_out", "verification",
                                          "initial_gait_verification"}
    assert summary["units"]["evaluation.mean_forward_velocity"] == "m/s"
    for key in ("mean_forward_velocity", "falls", "cost_of_transport"):
        assert key in summary["evaluation"], key
    assert summary["commanded_speed"] == 0.6
    assert set(summary["phase_seconds"]) == {"training", "selection", "verification", "native",
                                             "plots"}
    assert sum(summary["phase_seconds"].values()) <= summary["wall_time_s"] + 1e-6
    assert summary["robot_model"]["prepared_for_mjx"] == []  # planar is MJX-ready
    assert summary["robot_model"]["l1"] == [0.25] * 4  # per leg, FR FL RR RL
    assert "mean_abs_yaw_drift" in summary["evaluation"]
    gait = load_gait_file(out / "best_gait.yaml")
    assert gait.gait.swing == "bezier"
    assert cli.main(["simulate", "--robot", "planar", "--gait", str(out / "best_gait.yaml"),
                     "--seconds", "0.5", "--no-video", "--out", str(tmp_path / "sim")]) == 0
    metrics = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    assert np.isfinite(metrics["mean_forward_velocity"])


def test_bad_optimizer_configs_are_clear_errors(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"estimator.name.*'spsa'.*allowed"):
        load_optimize_config(None, ["estimator.name=spsa"])
    with pytest.raises(ConfigError, match=r"optimizer.learning_rate.*greater than 0.*-0.1"):
        load_optimize_config(None, ["optimizer.learning_rate=-0.1"])
    with pytest.raises(ConfigError, match=r"population.sise.*unknown key"):
        load_optimize_config(None, ["population.sise=4"])
    with pytest.raises(ConfigError, match=r"sim.warmup = 5.0 s must be shorter"):
        load_optimize_config(None, ["sim.warmup=5.0"])
    with pytest.raises(ConfigError, match=r"sim.warmup = 1.0 s must be shorter than "
                                          r"evaluation.selection_seconds = 0.5 s"):
        load_optimize_config(None, ["evaluation.selection_seconds=0.5"])
    assert load_optimize_config(None, ["evaluation.selection_seconds=null"]).evaluation \
        .selection_seconds is None
    with pytest.raises(ConfigError, match=r"sim.remat.*'physics' or 'control'.*'always'"):
        load_optimize_config(None, ["sim.remat=always"])
    assert load_optimize_config(None, ["sim.remat=null"]).sim.remat is None
    with pytest.raises(ConfigError, match=r"population.select_fraction"):
        load_optimize_config(None, ["population.select_fraction=1.5"])
    with pytest.raises(ConfigError, match=r"evaluation.selection_metric.*'cot'.*allowed: "
                                          r"objective, cost_of_transport"):
        load_optimize_config(None, ["evaluation.selection_metric=cot"])
    with pytest.raises(ConfigError, match=r"evaluation.selection_archive"):
        load_optimize_config(None, ["evaluation.selection_archive=0"])
    with pytest.raises(ConfigError, match=r"population.islands = 3 must divide "
                                          r"population.size = 16"):
        load_optimize_config(None, ["population.islands=3"])
    with pytest.raises(ConfigError, match=r"search_space.optimise.*'cadence'"):
        load_optimize_config(None, ["search_space.optimise=[cadence]"])
    with pytest.raises(ConfigError, match="key=value"):
        load_optimize_config(None, ["optimizer.iterations"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("optimizer: {iterations: many}\n")
    with pytest.raises(ConfigError, match=r"(?s)bad.yaml.*optimizer.iterations"):
        load_optimize_config(bad)
    from quad_jax import cli

    assert cli.main(["optimize", "--config", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "optimizer.iterations" in capsys.readouterr().err


def test_search_bounds_outside_the_workspace_are_rejected():
    from quad_jax.gait.planner import GaitParams, LegGeometry
    from quad_jax.opt.search_space import Bounds, SearchBounds, SearchSpace

    base = GaitParams.create(z_base=0.45)
    with pytest.raises(ValueError, match="leave the workspace.*step_length"):
        SearchSpace(base, LegGeometry(), SearchBounds(step_length=Bounds(0.0, 0.6)))
    space = SearchSpace(base, LegGeometry(), optimise=("step_time", "duty", "z_base", "offsets"))
    theta = space.initial_population(jax.random.PRNGKey(0), 64, spread=5.0)
    params = jax.vmap(space.to_params)(theta)
    assert np.all(np.asarray(params.step_length) <= 0.3 + 1e-6)
    assert np.all((np.asarray(params.duty) >= 0.35 - 1e-6) & (np.asarray(params.duty) <= 0.65 + 1e-6))
    # from_params inverts to_params inside the bounds
    mild = space.initial_population(jax.random.PRNGKey(1), 2, spread=0.5)
    p0 = space.to_params(jax.tree.map(lambda x: x[1], mild))
    back = space.to_params(space.from_params(p0))
    np.testing.assert_allclose(np.asarray(back.step_length), np.asarray(p0.step_length), rtol=1e-4)


def test_penetration_is_an_optional_bounded_field():
    from quad_jax.gait.planner import GaitParams, LegGeometry
    from quad_jax.opt.search_space import Bounds, SearchBounds, SearchSpace

    base = GaitParams.create(z_base=0.45)
    fixed = SearchSpace(base, LegGeometry())
    assert "penetration" not in fixed.fields
    space = SearchSpace(base, LegGeometry(), optimise=("z_base", "penetration"))
    theta = space.initial_population(jax.random.PRNGKey(0), 64, spread=5.0)
    pen = np.asarray(jax.vmap(space.to_params)(theta).penetration)
    assert pen.min() >= -0.01 - 1e-7 and pen.max() <= 0.03 + 1e-7 and pen.std() > 0.005
    # The deepest mid-stance foot must stay reachable.
    with pytest.raises(ValueError, match=r"z_base 0.46 m plus penetration 0.04 m = 0.5000 m"):
        SearchSpace(base, LegGeometry(), SearchBounds(penetration=Bounds(0.0, 0.04)),
                    optimise=("z_base", "penetration"))
    cfg = load_optimize_config(None, ["search_space.optimise=[penetration]",
                                      "search_space.bounds.penetration=[0.0, 0.02]"])
    assert cfg.search_space.bounds.penetration == [0.0, 0.02]


def test_axial_support_is_an_optional_bounded_field():
    from quad_jax.gait.planner import GaitParams, LegGeometry
    from quad_jax.opt.search_space import SearchSpace

    base = GaitParams.create(z_base=0.45)
    assert "axial_support" not in SearchSpace(base, LegGeometry()).fields
    space = SearchSpace(base, LegGeometry(), optimise=("axial_support",))
    theta = space.initial_population(jax.random.PRNGKey(0), 64, spread=5.0)
    lean = np.asarray(jax.vmap(space.to_params)(theta).axial_support)
    assert lean.min() >= -0.5 - 1e-6 and lean.max() <= 1.5 + 1e-6 and lean.std() > 0.2
    # the start gait's 0 maps to an unsaturated theta, so gradients can move it
    assert abs(float(space.from_params(base)["axial_support"])) < 2.0
    cfg = load_optimize_config(None, ["search_space.optimise=[axial_support]",
                                      "search_space.bounds.axial_support=[0.0, 1.0]"])
    assert GaitOptimizer(cfg).space.bounds.axial_support.high == 1.0


def test_stance_gains_are_optional_bounded_fields():
    from quad_jax.gait.planner import GaitParams, LegGeometry
    from quad_jax.opt.search_space import Bounds, SearchSpace

    base = GaitParams.create(z_base=0.45)
    assert "stance_stiffness" not in SearchSpace(base, LegGeometry()).fields
    space = SearchSpace(base, LegGeometry(), optimise=("stance_stiffness", "stance_damping"))
    theta = space.initial_population(jax.random.PRNGKey(0), 64, spread=5.0)
    params = jax.vmap(space.to_params)(theta)
    stiff, damp = np.asarray(params.stance_stiffness), np.asarray(params.stance_damping)
    assert stiff.min() >= 0.5 - 1e-6 and stiff.max() <= 1.5 + 1e-6 and stiff.std() > 0.2
    assert damp.min() >= 0.5 - 1e-6 and damp.max() <= 2.0 + 1e-6 and damp.std() > 0.2
    # candidate 0 is the start gait: the robot's own gains
    assert float(stiff[0]) == pytest.approx(1.0) and float(damp[0]) == pytest.approx(1.0)
    cfg = load_optimize_config(None, ["search_space.optimise=[stance_stiffness]",
                                      "search_space.bounds.stance_stiffness=[0.7, 1.2]",
                                      "initial_gait.stance_stiffness=0.9"])
    opt = GaitOptimizer(cfg)
    assert opt.space.bounds.stance_stiffness == Bounds(0.7, 1.2)
    assert float(opt.space.base.stance_stiffness) == pytest.approx(0.9)
    with pytest.raises(ConfigError, match=r"search_space\.bounds\.stance_damping"):
        load_optimize_config(None, ["search_space.bounds.stance_damping=[2.0, 1.0]"])


def test_per_leg_swing_search_space_round_trips_and_checks_every_leg():
    from quad_jax.gait.planner import GaitParams, LegGeometry, per_leg_swing
    from quad_jax.opt.search_space import Bounds, SearchBounds, SearchSpace

    base = GaitParams.create(z_base=0.45)
    space = SearchSpace(base, LegGeometry(), optimise=("offsets", "per_leg_swing"))
    assert "per_leg_swing" not in space.fields
    assert space.base.swing_controls.shape == (4,) + base.swing_controls.shape
    theta = space.initial_population(jax.random.PRNGKey(0), 3, spread=0.5)
    assert theta["swing_controls"].shape == (3, 4) + base.swing_controls.shape
    params = jax.vmap(space.to_params)(theta)
    assert params.swing_controls.shape == (3, 4) + base.swing_controls.shape
    legs = np.asarray(params.swing_controls[1])
    assert not np.allclose(legs[0], legs[1])  # each leg its own polygon
    # theta -> params -> theta -> params
    one = jax.tree.map(lambda x: x[1], theta)
    p1 = space.to_params(one)
    back = space.from_params(p1)
    for k in one:
        np.testing.assert_allclose(np.asarray(back[k]), np.asarray(one[k]), atol=2e-4, err_msg=k)
    np.testing.assert_allclose(np.asarray(space.to_params(back).swing_controls),
                               np.asarray(p1.swing_controls), atol=1e-5)
    # a shared polygon enters as four copies; candidate 0 is the start gait
    np.testing.assert_allclose(np.asarray(space.from_params(base)["swing_controls"]),
                               np.asarray(theta["swing_controls"][0]), atol=1e-6)
    # the workspace check holds for every leg's polygon (the swing bounds of all legs)
    with pytest.raises(ValueError, match="leave the workspace.*swing x up to 1.90"):
        SearchSpace(base, LegGeometry(), SearchBounds(swing_x=Bounds(-1.9, 1.9)),
                    optimise=("per_leg_swing",))
    with pytest.raises(ValueError, match="one swing polygon per leg.*'per_leg_swing'"):
        SearchSpace(base, LegGeometry()).from_params(per_leg_swing(base))
    with pytest.raises(ConfigError, match=r"search_space.optimise.*'per_leg'.*'per_leg_swing'"):
        load_optimize_config(None, ["search_space.optimise=[per_leg]"])


def test_the_highdim_config_optimises_at_least_48_scalars():
    from jax.flatten_util import ravel_pytree

    path = ROOT / "configs" / "optimize_trot_highdim.yaml"
    highdim = load_optimize_config(path, []).model_dump()
    default = load_optimize_config(None, []).model_dump()
    assert highdim["search_space"]["optimise"] == default["search_space"]["optimise"] + [
        "offsets", "per_leg_swing"]
    highdim["search_space"]["optimise"] = default["search_space"]["optimise"]
    assert highdim == default  # everything else is the default job
    opt = GaitOptimizer(load_optimize_config(path, []))
    theta = opt.space.initial_population(jax.random.PRNGKey(0), 2)
    count = ravel_pytree(jax.tree.map(lambda x: x[0], theta))[0].size
    assert count == 73 >= 48  # 4 x 8 x 2 swing + 2 + 4 + 3 offsets (the config's header)
    assert f"total {count}" in " ".join(path.read_text().split())


def test_selection_restarts_the_worst_candidates_from_the_best():
    theta = {"a": jnp.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]),
             "b": jnp.array([10.0, 11.0, 12.0, 13.0])}
    opt_state = ({"count": jnp.array([5, 6, 7, 8])}, jnp.array(0.5))  # one unbatched leaf
    values = jnp.array([3.0, 1.0, jnp.nan, 2.0])  # best: 1, 3; worst: 2 (NaN), 0
    key = jax.random.PRNGKey(0)
    new, state = select_population(theta, opt_state, values, key, fraction=0.5, jitter=0.0)
    # ranked 1, 3 | 0, 2: candidate 0 takes 1's place, candidate 2 takes 3's
    np.testing.assert_array_equal(new["b"], [11.0, 11.0, 13.0, 13.0])
    np.testing.assert_array_equal(new["a"][0], theta["a"][1])
    np.testing.assert_array_equal(state[0]["count"], [6, 6, 8, 8])
    assert float(state[1]) == 0.5
    jittered, _ = select_population(theta, opt_state, values, key, fraction=0.5, jitter=0.1)
    moved = np.abs(np.asarray(jittered["b"]) - np.asarray(new["b"])) > 0
    np.testing.assert_array_equal(moved, [True, False, True, False])  # only the copies move
    # a small fraction still replaces the worst candidate; one candidate is left alone
    few, _ = select_population(theta, opt_state, values, key, fraction=0.1, jitter=0.0)
    np.testing.assert_array_equal(few["b"], [10.0, 11.0, 11.0, 13.0])
    one = jax.tree.map(lambda x: x[:1], theta)
    alone, _ = select_population(one, ({"count": jnp.array([5])}, jnp.array(0.5)),
                                 values[:1], key, fraction=0.5, jitter=0.1)
    np.testing.assert_array_equal(alone["b"], one["b"])


def test_island_selection_copies_only_within_each_island():
    theta = {"b": jnp.arange(8.0)}
    opt_state = ({"count": jnp.arange(8)},)
    # island 0 (candidates 0-3): best 1, worst 3; island 1 (4-7): best 6, worst 5
    values = jnp.array([5.0, 1.0, 2.0, 8.0, 3.0, 9.0, 0.0, 4.0])
    key = jax.random.PRNGKey(0)
    new, state = select_population(theta, opt_state, values, key, fraction=0.25, jitter=0.0,
                                   islands=2)
    np.testing.assert_array_equal(new["b"], [0.0, 1.0, 2.0, 1.0, 4.0, 6.0, 6.0, 7.0])
    np.testing.assert_array_equal(state[0]["count"], [0, 1, 2, 1, 4, 6, 6, 7])
    # one island: the global best (6) takes the two worst places
    whole, _ = select_population(theta, opt_state, values, key, fraction=0.25, jitter=0.0)
    np.testing.assert_array_equal(whole["b"], [0.0, 1.0, 2.0, 6.0, 4.0, 1.0, 6.0, 7.0])
    # islands of one candidate: nothing to select
    same, _ = select_population(theta, opt_state, values, key, fraction=0.25, jitter=0.1,
                                islands=8)
    np.testing.assert_array_equal(same["b"], theta["b"])
    with pytest.raises(ValueError, match="islands = 3 must divide population.size = 8"):
        select_population(theta, opt_state, values, key, fraction=0.25, jitter=0.0, islands=3)


def test_the_archive_keeps_the_best_candidates_in_fixed_slots():
    archive = {"a": np.zeros((2, 3))}
    values = np.full(2, np.inf)
    for i, v in enumerate([5.0, 3.0, 4.0, np.nan, 9.0, 1.0]):
        archive, values = update_archive(archive, values, {"a": np.full(3, float(i))}, v)
    assert sorted(values) == [1.0, 3.0]  # nan and worse values never enter
    assert sorted(archive["a"][:, 0]) == [1.0, 5.0]  # the candidates of values 3 and 1
    assert archive["a"].shape == (2, 3)


def test_cost_of_transport_selection_keeps_only_tracking_gaits_without_falls():
    from quad_jax.jobs.optimize import UNQUALIFIED_OFFSET, rank_for_selection

    objective = np.array([1.0, 2.0, 3.0, 4.0, np.nan])
    speed = np.array([1.00, 1.02, 0.90, 1.01, 1.0])  # the third misses a 3 % tolerance
    cot = np.array([0.40, 0.30, 0.10, 0.20, 0.1])
    fell = np.array([0.0, 0.0, 0.0, 0.125, 0.0])  # the fourth fell once
    by_cot = rank_for_selection(objective, speed, cot, fell, "cost_of_transport", 1.0, 0.03)
    np.testing.assert_allclose(by_cot[:4], [0.40, 0.30, UNQUALIFIED_OFFSET + 3.0,
                                            UNQUALIFIED_OFFSET + 4.0])
    assert by_cot[4] == np.inf and int(np.argmin(by_cot)) == 1
    by_objective = rank_for_selection(objective, speed, cot, fell, "objective", 1.0, 0.03)
    assert int(np.argmin(by_objective)) == 0 and by_objective[4] == np.inf
    # nobody qualifies: the objective decides
    none_ok = rank_for_selection(objective[:4], speed[:4] + 0.5, cot[:4], fell[:4],
                                 "cost_of_transport", 1.0, 0.03)
    assert int(np.argmin(none_ok)) == 0
    with pytest.raises(ValueError, match="allowed: objective, cost_of_transport"):
        rank_for_selection(objective, speed, cot, fell, "speed", 1.0, 0.03)


def test_the_default_config_file_holds_the_built_in_defaults():
    assert (load_optimize_config(ROOT / "configs" / "optimize_trot.yaml", []).model_dump()
            == load_optimize_config(None, []).model_dump())


@pytest.mark.slow
def test_final_selection_on_training_or_longer_rollouts(tiny_run):
    from quad_jax.jobs.optimize import select_best, selection_scores

    opt, state, history = tiny_run
    candidates = opt.candidates(state)
    n = jax.tree.leaves(candidates)[0].shape[0]
    assert n == opt.cfg.population.size + 3  # final population + archive of 3
    # the archive holds the 3 lowest per-iteration minima, the best-so-far first
    minima = sorted(h["pop_min"] for h in history)
    np.testing.assert_allclose(np.sort(state.archive_value), minima[:3], rtol=1e-6)
    for k, v in state.best_theta.items():
        np.testing.assert_allclose(np.asarray(candidates[k][opt.cfg.population.size]), v)
    best, scores, i, objectives = select_best(opt, state, num_models=2, seed=7)
    assert scores.shape == (n,) and i == int(np.argmin(scores))
    np.testing.assert_array_equal(scores, objectives)  # the default metric: the objective
    assert float(best.step_length) == pytest.approx(
        float(opt.params_of(jax.tree.map(lambda x: x[i], candidates)).step_length))
    gaits = jax.vmap(opt.space.to_params)(candidates)
    np.testing.assert_allclose(selection_scores(opt, gaits, 2, 7), scores, rtol=1e-6)
    # 1 s rollouts with the evaluation's pushes score the same candidates differently
    _, long_scores, j, _ = select_best(opt, state, num_models=2, seed=7, seconds=1.0)
    assert np.all(np.isfinite(long_scores)) and j == int(np.argmin(long_scores))
    assert not np.allclose(long_scores, scores)


@pytest.mark.slow
def test_grid_search_scores_every_point_on_its_own_number_of_models(tiny_run):
    from quad_jax.opt import baselines

    opt, _, _ = tiny_run  # the config draws 1 model; the grid asks for 2
    result = baselines.grid_search(opt, budget=16, chunk=8, num_models=2, keep=3)
    assert result.curve[-1][0] == 2**3 * 2  # 2 points per axis x 2 models
    assert len(result.final_population) == 3  # the best points, best first
    best = result.final_population[0]
    for field in ("step_time", "step_length", "step_height"):
        assert float(getattr(best, field)) == pytest.approx(float(getattr(result.best_params, field)))
    times = {(float(g.step_time), float(g.step_length), float(g.step_height))
             for g in result.final_population}
    assert len(times) == 3
    assert result.improvements, "the first chunk always sets a best gait"
    last_rollouts, last_best = result.improvements[-1]
    assert last_rollouts <= 16
    assert float(last_best.step_time) == float(result.best_params.step_time)


def test_the_go1_config_differs_from_the_default_only_where_it_says():
    go1 = load_optimize_config(ROOT / "configs" / "optimize_trot_go1.yaml", []).model_dump()
    default = load_optimize_config(None, []).model_dump()
    assert (go1["robot"], go1["objective"]["target_speed"]) == ("go1", 0.8)
    weights, default_weights = go1["objective"]["weights"], default["objective"]["weights"]
    assert (weights["cost_of_transport"], weights["fall"]) == (1.0, 20.0)
    assert ({k: v for k, v in weights.items() if k not in ("cost_of_transport", "fall")}
            == {k: v for k, v in default_weights.items() if k not in ("cost_of_transport", "fall")})
    ev, default_ev = go1["evaluation"], default["evaluation"]
    assert (ev["selection_models"], ev["selection_archive"]) == (16, 8)
    assert ({k: v for k, v in ev.items() if not k.startswith("selection_")}
            == {k: v for k, v in default_ev.items() if not k.startswith("selection_")})
    # gradients through the whole rollout: the one-window default is not measured on go1
    assert (go1["sim"]["window_steps"], default["sim"]["window_steps"]) == (None, 125)
    assert ({k: v for k, v in go1["sim"].items() if k != "window_steps"}
            == {k: v for k, v in default["sim"].items() if k != "window_steps"})
    for section in ("search_space", "estimator", "optimizer"):
        assert go1[section] == default[section], section
    # restarted copies of the best jittered less than on planar (0.2 gave a fall on go1)
    assert (go1["population"]["select_jitter"], default["population"]["select_jitter"]) == (0.1, 0.2)
    assert ({k: v for k, v in go1["population"].items() if k != "select_jitter"}
            == {k: v for k, v in default["population"].items() if k != "select_jitter"})
    # training pushes harder than the verification's
    assert go1["randomization"]["push"]["force"] == [40.0, 80.0]
    assert ev["push"] == default_ev["push"] == default["randomization"]["push"]
    assert ({k: v for k, v in go1["randomization"].items() if k != "push"}
            == {k: v for k, v in default["randomization"].items() if k != "push"})


def test_the_commanded_speed_defaults_to_the_robots_walking_speed():
    from quad_jax.opt.optimizer import with_robot_speed
    from quad_jax.robot.loader import load_robot

    cfg = load_optimize_config(None, [])
    assert cfg.objective.target_speed is None
    assert with_robot_speed(cfg, load_robot("planar")).objective.target_speed == 1.0
    assert with_robot_speed(cfg, load_robot("go1")).objective.target_speed == 0.75
    given = load_optimize_config(None, ["objective.target_speed=0.6"])
    assert with_robot_speed(given, load_robot("go1")).objective.target_speed == 0.6


def test_a_first_iteration_without_a_finite_cost_stops_the_run():
    from quad_jax.jobs import optimize as job
    from quad_jax.core.errors import RunFailed
    from quad_jax.opt.config import load_optimize_config

    cfg = load_optimize_config()
    job._check_first_iteration(cfg, {"best_value": 3.2, "falls": 0.5})
    with pytest.raises(RunFailed, match="diverged in the first iteration.*falls 100%"):
        job._check_first_iteration(cfg, {"best_value": float("inf"), "falls": 1.0})


def test_a_start_gait_beyond_the_bounds_starts_inside_them():
    from quad_jax.opt.optimizer import START_MARGIN, start_inside_bounds
    from quad_jax.gait.planner import GaitParams
    from quad_jax.opt.search_space import Bounds, SearchBounds

    start = GaitParams.create(step_length=0.16, step_height=0.06, z_base=0.2)
    bounds = SearchBounds(step_length=Bounds(0.0, 0.1), z_base=Bounds(0.17, 0.21))
    moved, notes = start_inside_bounds(start, bounds, ("step_length", "step_height", "z_base"))
    assert float(moved.step_length) == pytest.approx(0.1 - START_MARGIN * 0.1)
    assert float(moved.step_height) == pytest.approx(0.06)
    assert float(moved.z_base) == pytest.approx(0.2)
    assert len(notes) == 1 and "initial_gait.step_length 0.16" in notes[0]
    assert "[0, 0.1]" in notes[0]
    # fields that are not optimised stay where they are
    assert start_inside_bounds(start, bounds, ("step_height",))[1] == []


def test_a_step_in_theta_moves_a_phase_offset_as_far_as_the_steepest_bounded_field():
    from quad_jax.gait.planner import GaitParams, LegGeometry
    from quad_jax.opt.search_space import OFFSET_SCALE, SearchSpace

    base = GaitParams.create(z_base=0.45, offsets=(0.0, 0.5, 0.5, 0.0))
    space = SearchSpace(base, LegGeometry(), optimise=("duty", "offsets"))
    theta = space.from_params(base)
    np.testing.assert_allclose(np.asarray(theta["offsets"]), 0.0, atol=1e-6)
    step = {**theta, "offsets": theta["offsets"] + jnp.array([1.0, 0.0, -0.4]),
            "duty": theta["duty"] + 1e-3}
    moved = space.to_params(step)
    np.testing.assert_allclose(np.asarray(moved.offsets), [0.0, 0.5 + OFFSET_SCALE, 0.5, -0.1],
                               atol=1e-6)
    # the duty (a sigmoid over its bounds' width) moves at most width / 4 per unit of theta
    width = space.bounds.duty.high - space.bounds.duty.low
    assert float(moved.duty - base.duty) <= OFFSET_SCALE * width * 1e-3 * (1 + 1e-3)
    back = space.from_params(moved)["offsets"]
    np.testing.assert_allclose(np.asarray(back), [1.0, 0.0, -0.4], atol=1e-5)
