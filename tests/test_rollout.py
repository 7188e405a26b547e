"""MJX rollouts: standing, trotting, batching over gaits and randomised models, gradients.

Compiled functions are shared through module-scoped fixtures; horizons are short.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quad_jax.sim.randomize import DomainRanges, randomize_models
from quad_jax.robot.loader import load_robot
from quad_jax.opt.search_space import SearchSpace
from quad_jax.sim.energy import energy_breakdown, energy_by_phase
from quad_jax.sim.rollout import METRIC_NAMES, SimConfig, Simulator, stand_still_gait, step_in_place_gait

pytestmark = pytest.mark.slow
BATCH = 4


@pytest.fixture(scope="module")
def planar_sim():
    return Simulator(load_robot("planar"), SimConfig(duration=2.0))


@pytest.fixture(scope="module")
def planar_batch(planar_sim):
    """jit(vmap(rollout)) over gaits AND randomised models (one compile for the module)."""
    _, axes = randomize_models(planar_sim.model, jax.random.PRNGKey(0), BATCH)
    return jax.jit(jax.vmap(planar_sim.rollout, in_axes=(0, axes)))


def _stack(params_list):
    return jax.tree.map(lambda *x: jnp.stack(x), *params_list)


def _fixed_models(sim, n=BATCH):
    fixed = DomainRanges(friction=(1.0, 1.0), mass_scale=(1.0, 1.0), payload=(0.0, 0.0),
                         motor_strength=(1.0, 1.0))
    return randomize_models(sim.model, jax.random.PRNGKey(1), n, fixed, sim.robot.base_body_id)[0]


def test_planar_stands_trots_and_steps_in_place(planar_sim, planar_batch):
    sim = planar_sim
    gaits = [stand_still_gait(sim), sim.default_gait(step_time=1.0, step_length=0.06,
                                                     step_height=0.05),
             step_in_place_gait(sim), sim.default_gait(step_time=0.4, step_length=0.16,
                                                       step_height=0.06)]
    log, m = planar_batch(_stack(gaits), _fixed_models(sim))
    target = float(sim.target_base_height(gaits[0]))
    # standing for 2 s: no fall, at nominal height, no drift
    assert float(m["fell"][0]) == 0.0
    assert abs(float(log.base_pos[0, -1, 2]) - target) < 0.03
    assert abs(float(m["distance"][0])) < 0.02
    # the tutorial's default trot: no NaN anywhere, moves forward slowly
    for leaf in jax.tree.leaves(jax.tree.map(lambda x: x[1], log)):
        assert np.all(np.isfinite(np.asarray(leaf, dtype=float)))
    assert 0.05 < float(m["mean_forward_velocity"][1]) < 0.3
    # stepping in place: feet lift but the body stays put
    assert float(m["foot_clearance"][2]) > 0.02
    assert abs(float(m["distance"][2])) < 0.3 * float(m["distance"][3])
    # a brisk hand-picked trot moves at roughly 2 L / T (here up to 0.8 m/s)
    assert 0.5 < float(m["mean_forward_velocity"][3]) < 1.3
    # torques never exceed the limits; raw PD output is what gets clipped
    limits = np.asarray(sim.robot.spec.torque_limits)
    assert np.all(np.abs(np.asarray(log.tau)) <= limits + 1e-5)
    assert float(jnp.max(m["max_torque_fraction"])) <= 1.0 + 1e-6
    assert set(METRIC_NAMES) == set(m)
    # the energy breakdown of the trot adds up to its cost of transport
    one = lambda tree: jax.tree.map(lambda x: x[3], tree)  # noqa: E731
    parts = energy_breakdown(one(log), one(m), sim, gaits[3])
    assert len(parts) == 8 and all(float(v) >= 0.0 for v in parts.values())
    assert sum(float(v) for v in parts.values()) == pytest.approx(
        float(m["cost_of_transport"][3]), rel=1e-4)
    assert float(parts["knee_stance_positive"]) > 0.0 and float(parts["hip_swing_positive"]) > 0.0
    # resolved over the phase, every joint role's work adds up to the same totals
    by_phase = energy_by_phase(one(log), one(m), sim, gaits[3], bins=10)
    assert len(by_phase) == 4 and all(v.shape == (10,) for v in by_phase.values())
    for role in ("hip", "knee"):
        for sign in ("positive", "negative"):
            assert float(jnp.sum(by_phase[f"{role}_{sign}"])) == pytest.approx(
                float(parts[f"{role}_stance_{sign}"] + parts[f"{role}_swing_{sign}"]), rel=1e-4)


def test_metrics_finite_for_random_valid_gaits(planar_sim, planar_batch):
    sim = planar_sim
    space = SearchSpace(sim.default_gait(step_time=0.4, step_length=0.12), sim.geometry,
                        optimise=("step_time", "duty", "z_base", "offsets"))
    theta = space.initial_population(jax.random.PRNGKey(3), BATCH, spread=1.5)
    params = jax.vmap(space.to_params)(theta)
    _, m = planar_batch(params, _fixed_models(sim))
    for name, value in m.items():
        assert np.all(np.isfinite(np.asarray(value))), name
    # different gaits give different results
    assert len(set(np.round(np.asarray(m["distance"]), 6))) == BATCH


def test_vmap_over_randomised_models_differs_per_element(planar_sim, planar_batch):
    sim = planar_sim
    models, _ = randomize_models(sim.model, jax.random.PRNGKey(7), BATCH,
                                 DomainRanges(friction=(0.3, 1.2), mass_scale=(0.7, 1.3),
                                              payload=(0.0, 5.0)), sim.robot.base_body_id)
    gait = sim.default_gait(step_time=0.4, step_length=0.16, step_height=0.06)
    _, m = planar_batch(_stack([gait] * BATCH), models)
    distances = np.asarray(m["distance"])
    assert len(set(np.round(distances, 5))) == BATCH
    assert np.all(np.isfinite(distances))


def test_go1_stands_for_two_seconds():
    sim = Simulator(load_robot("go1"), SimConfig(duration=2.0))
    log, m = jax.jit(sim.rollout)(stand_still_gait(sim))
    target = float(sim.target_base_height(stand_still_gait(sim)))
    assert float(m["fell"]) == 0.0
    assert abs(float(log.base_pos[-1, 2]) - target) < 0.03
    assert float(m["roll_rms"]) < 0.05 and float(m["pitch_rms"]) < 0.05


def test_distance_gradient_matches_finite_differences():
    """d distance / d step_length through 0.2 s of contact-rich MJX dynamics (float32)."""
    sim = Simulator(load_robot("planar"), SimConfig(duration=0.2))
    base = sim.default_gait(step_time=0.5, step_length=0.12)

    def distance(step_length):
        return sim.rollout(base._replace(step_length=step_length))[1]["distance"]

    value_and_grad = jax.jit(jax.value_and_grad(distance))
    f = jax.jit(distance)
    x0 = jnp.float32(0.12)
    _, g = value_and_grad(x0)
    assert np.isfinite(float(g))
    # Central differences with two small steps (contact makes large steps unreliable).
    for eps in (1e-3, 5e-4):
        fd = (f(x0 + eps) - f(x0 - eps)) / (2 * eps)
        np.testing.assert_allclose(float(g), float(fd), rtol=0.05, atol=1e-5)


def test_stance_gain_gradient_matches_finite_differences():
    """d distance / d (stance stiffness, damping): the gains are optimisable fields."""
    sim = Simulator(load_robot("planar"), SimConfig(duration=0.2))
    base = sim.default_gait(step_time=0.5, step_length=0.12)

    def distance(scales):
        p = base._replace(stance_stiffness=scales[0], stance_damping=scales[1])
        return sim.rollout(p)[1]["distance"]

    x0 = jnp.array([0.8, 1.3], jnp.float32)
    g = np.asarray(jax.jit(jax.grad(distance))(x0))
    assert np.all(np.isfinite(g)) and np.all(g != 0.0)
    f = jax.jit(distance)
    for i in range(2):
        e = jnp.zeros(2).at[i].set(1e-3)
        fd = (f(x0 + e) - f(x0 - e)) / 2e-3
        np.testing.assert_allclose(g[i], float(fd), rtol=0.05, atol=1e-5)


def test_gradient_in_float64():
    with jax.enable_x64(True):
        sim = Simulator(load_robot("planar"), SimConfig(duration=0.1, ramp_time=0.05))
        base = sim.default_gait(step_time=0.5, step_length=0.12)
        assert base.step_time.dtype == jnp.float64

        def distance(step_height):
            return sim.rollout(base._replace(step_height=step_height))[1]["distance"]

        assert sim.config.remat == "physics"  # the default: mjx.step recomputed backwards
        g = jax.jit(jax.grad(distance))(jnp.float64(0.05))
        eps = 1e-4
        f = jax.jit(distance)
        fd = (f(0.05 + eps) - f(0.05 - eps)) / (2 * eps)
        assert np.isfinite(float(g))
        np.testing.assert_allclose(float(g), float(fd), rtol=0.05, atol=1e-6)
        # Storing every intermediate instead gives the same gradient.
        stored = Simulator(load_robot("planar"), SimConfig(duration=0.1, ramp_time=0.05,
                                                           remat=None))
        g_stored = jax.jit(jax.grad(lambda h: stored.rollout(
            base._replace(step_height=h))[1]["distance"]))(jnp.float64(0.05))
        np.testing.assert_allclose(float(g), float(g_stored), rtol=1e-9)


@pytest.mark.heavy
def test_dot_product_jvp_keeps_values_and_gradients():
    """SimConfig.dot_matmul_jvp (the default) changes how MJX's 3x3 products are
    differentiated, not what a rollout or its gradient is."""
    with jax.enable_x64(True):
        sims = {flag: Simulator(load_robot("planar"), SimConfig(
            duration=0.1, ramp_time=0.05, dot_matmul_jvp=flag)) for flag in (True, False)}
        assert SimConfig().dot_matmul_jvp
        base = sims[True].default_gait(step_time=0.5, step_length=0.12)
        out, jaxprs = {}, {}
        for flag, sim in sims.items():
            def distance(params, sim=sim):
                return sim.rollout(params)[1]["distance"]

            out[flag] = jax.jit(jax.value_and_grad(distance))(base)
            jaxprs[flag] = str(jax.make_jaxpr(jax.grad(distance))(base))
        # each setting is traced on its own (jax.checkpoint caches traces per function)
        assert jaxprs[True] != jaxprs[False]
        assert float(out[True][0]) == float(out[False][0])
        for x, y in zip(jax.tree.leaves(out[True][1]), jax.tree.leaves(out[False][1])):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-9, atol=1e-12)
        assert np.any(np.asarray(out[True][1].step_length) != 0.0)


@pytest.mark.parametrize("name", ["planar", "go1"])
def test_initial_data_has_the_dtypes_mjx_step_gives(name):
    """Without x64 a rollout starts its scan from the settled data as is (tracing
    ``mjx.step`` once more only to read its dtypes costs a second of every compile)."""
    from quad_jax.sim.rollout import mjx

    sim = Simulator(load_robot(name), SimConfig(duration=0.1))
    stepped = jax.eval_shape(lambda d: mjx.step(sim.model, d), sim.init_data)
    types = jax.tree.map(lambda x: (x.shape, jnp.result_type(x)), sim.init_data)
    assert types == jax.tree.map(lambda s: (s.shape, s.dtype), stepped)
    assert sim._stepped_data_types(sim.model) is sim.init_data
    with jax.enable_x64(True):  # int64 indices there: the dtypes are read once and kept
        first = sim._stepped_data_types(sim.model)
        assert first is sim._stepped_data_types(sim.model)


def test_zero_tied_to_inputs_is_exactly_zero_and_follows_batching():
    from quad_jax.sim.rollout import _zero_tied_to

    tree = {"a": jnp.array([jnp.nan, 1.0]), "b": jnp.array(jnp.inf), "i": jnp.arange(3),
            "empty": jnp.zeros((0,))}
    zero = _zero_tied_to(jnp.float32, tree)
    assert zero.dtype == jnp.float32 and float(zero) == 0.0
    # Batched where an input is batched, with a (zero) tangent where an input has one.
    batched = jax.vmap(lambda x: _zero_tied_to(jnp.float32, x))(jnp.array([1.0, jnp.nan]))
    assert batched.shape == (2,) and np.all(np.asarray(batched) == 0.0)
    _, tangent = jax.jvp(lambda x: _zero_tied_to(jnp.float32, x), (3.0,), (1.0,))
    assert float(tangent) == 0.0


def test_bad_sim_config_is_a_clear_error():
    with pytest.raises(ValueError, match="swing_type = 'spline'"):
        SimConfig(swing_type="spline")
    with pytest.raises(ValueError, match="control_decimation must be >= 1"):
        SimConfig(control_decimation=0)
    with pytest.raises(ValueError, match=r"remat = 'always'.*'physics', 'control', None"):
        SimConfig(remat="always")
    with pytest.raises(ValueError, match="warmup"):
        SimConfig(duration=1.0, warmup=2.0)


@pytest.mark.parametrize("name", ["planar", "go1"])
def test_stance_gains_scale_the_pd_of_stance_legs_only(name):
    from quad_jax.gait.phase import in_stance, leg_phases

    sim = Simulator(load_robot(name), SimConfig(duration=0.1))
    params = sim.default_gait(step_time=0.5)
    t = jnp.float32(0.6)  # past the start-up ramp: FR/RL in stance, FL/RR swinging
    stance = np.asarray(in_stance(leg_phases(t, params.step_time, params.offsets),
                                        params.duty))
    assert stance.tolist() == [True, False, False, True]
    per_joint = np.repeat(stance, sim.num_joints // 4)
    kp, kd = np.asarray(sim._kp), np.asarray(sim._kd)
    cmd = sim.joint_commands(params, t)
    np.testing.assert_array_equal(cmd.kp, kp)
    np.testing.assert_array_equal(cmd.kd, kd)
    soft = params._replace(stance_stiffness=jnp.float32(0.5), stance_damping=jnp.float32(2.0))
    for c in (sim.joint_commands(soft, t), jax.jit(sim.joint_commands)(soft, t)):
        np.testing.assert_allclose(c.kp, np.where(per_joint, 0.5 * kp, kp), rtol=1e-6)
        np.testing.assert_allclose(c.kd, np.where(per_joint, 2.0 * kd, kd), rtol=1e-6)
    # the known-1 shortcut (constant gains) and the traced path give the same gains
    traced = jax.jit(sim.joint_commands)(params, t)
    np.testing.assert_array_equal(traced.kp, kp)
    np.testing.assert_array_equal(traced.kd, kd)
    # during the start-up ramp every leg carries the body: all get the stance gains
    early = sim.joint_commands(soft, jnp.float32(0.0))
    np.testing.assert_allclose(early.kp, 0.5 * kp, rtol=1e-6)


@pytest.mark.parametrize("axial", [0.0, 1.0, 0.4])
@pytest.mark.parametrize("name", ["planar", "go1"])
def test_weight_feedforward_is_jacobian_transpose_of_the_weight(name, axial):
    from quad_jax.gait import kinematics

    sim = Simulator(load_robot(name), SimConfig(duration=0.1))
    g = sim.geometry
    q = jnp.asarray(sim._q_settled) + 0.1 * jax.random.normal(jax.random.PRNGKey(0),
                                                                sim._q_settled.shape)
    stance = jnp.array([1.0, 0.0, 0.0, 1.0])
    tau = np.asarray(sim.weight_feedforward(q, stance, axial))
    share = sim.total_mass * 9.81 / 2.0
    q_legs = q.reshape(4, -1)
    for leg in range(4):
        if g.abduction_offset is None:
            fk = lambda qq: kinematics.planar_forward_kinematics_vec(  # noqa: E731
                qq, g.per_leg("l1")[leg], g.per_leg("l2")[leg], g.pitch_axis[leg])
        else:
            fk = lambda qq: kinematics.spatial_forward_kinematics(  # noqa: E731
                qq, g.per_leg("l1")[leg], g.per_leg("l2")[leg], g.side_offsets()[leg],
                g.pitch_axis[leg])
        jac = np.asarray(kinematics.leg_jacobian(fk, q_legs[leg]))
        foot = np.asarray(fk(q_legs[leg]))
        force = np.zeros(jac.shape[0])
        force[-1] = share * float(stance[leg])
        force[0] = axial * force[-1] * foot[0] / foot[-1]  # leaning along the hip-foot line
        n = q_legs.shape[1]
        leg_tau = tau[leg * n:(leg + 1) * n]
        np.testing.assert_allclose(leg_tau, jac.T @ force, rtol=1e-5, atol=1e-5)
        if axial == 1.0 and g.abduction_offset is None and stance[leg]:
            assert abs(leg_tau[0]) < 1e-4 * abs(leg_tau[1])  # through the hip: no hip torque
    # differentiated inside every first-order gradient (the lean is an optimised field)
    from jax.test_util import check_grads

    check_grads(jax.jit(lambda qq, a: sim.weight_feedforward(qq, stance, a)),
                (q, jnp.float32(axial)), order=1, modes=("fwd", "rev"), eps=1e-3,
                atol=2e-2, rtol=2e-2)
