"""Tests of quad_jax.gait.planner and quad_jax.gait.swing: foot curves, batching, jit, gradients."""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from quad_jax.gait import gaits as G
from quad_jax.gait import kinematics as K
from quad_jax.gait import planner as P
from quad_jax.gait import swing as S

DUTIES = [0.3, 0.5, 0.75]
SWINGS = ["sine", "bezier"]
EPS_PHASE = 1e-6

_leg_target = jax.jit(P.leg_foot_target, static_argnums=2)
_leg_targets = jax.jit(jax.vmap(P.leg_foot_target, (None, 0, None)), static_argnums=2)
_feet = jax.jit(jax.vmap(P.foot_targets, (None, 0, None)), static_argnums=2)
_bezier_point = jax.jit(S.bezier_point)
_spatial_fk_batch = jax.jit(jax.vmap(K.spatial_forward_kinematics, (0, None, None, None, None)),
                            static_argnums=4)


def _params(duty=0.5, **kw):
    kw = dict(dict(step_length=0.08, step_height=0.06, z_base=0.4), **kw)
    return P.GaitParams.create(duty=duty, **kw)


# ----------------------------------------------------------------------------
# Continuity at the phase switches
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("swing_type", SWINGS)
@pytest.mark.parametrize("duty", DUTIES)
def test_position_continuous_at_liftoff_and_touchdown(swing_type, duty):
    params = _params(duty)
    phases = jnp.array([duty - EPS_PHASE, duty + EPS_PHASE, 1.0 - EPS_PHASE, 0.0])
    p = np.asarray(_leg_targets(params, phases, swing_type))
    L, z0 = 0.08, 0.4
    # Lift-off: stance end meets swing start, at (-L/2, z_base).
    np.testing.assert_allclose(p[0], p[1], atol=1e-5)
    np.testing.assert_allclose(p[0], [-L / 2, z0], atol=1e-5)
    # Touch-down: swing end meets stance start, at (+L/2, z_base).
    np.testing.assert_allclose(p[2], p[3], atol=1e-5)
    np.testing.assert_allclose(p[3], [L / 2, z0], atol=1e-7)


@jax.jit
def _leg0_velocity(params, t):
    """d/dt of FR's (offset 0) Bezier foot target via forward-mode autodiff."""
    return jax.jvp(lambda tt: P.foot_targets(params, tt, "bezier")[G.FR],
                   (t,), (jnp.ones_like(t),))[1]


@pytest.mark.parametrize("duty", DUTIES)
def test_bezier_velocity_continuous_at_liftoff_and_touchdown(duty):
    with jax.enable_x64(True):
        step_time = 0.6
        params = _params(duty, step_time=step_time)
        stance_velocity = np.array([-0.08 / (duty * step_time), 0.0])
        dt = 1e-7
        for t_switch in (duty * step_time, step_time):  # lift-off, touch-down
            before = np.asarray(_leg0_velocity(params, jnp.float64(t_switch - dt)))
            after = np.asarray(_leg0_velocity(params, jnp.float64(t_switch + dt)))
            np.testing.assert_allclose(before, after, atol=1e-4)
            np.testing.assert_allclose(before, stance_velocity, atol=1e-4)


def test_bezier_velocity_continuous_with_penetration():
    with jax.enable_x64(True):
        params = _params(0.5, penetration=0.01)
        before = np.asarray(_leg0_velocity(params, jnp.float64(0.5 - 1e-7)))
        after = np.asarray(_leg0_velocity(params, jnp.float64(0.5 + 1e-7)))
        np.testing.assert_allclose(before, after, atol=1e-3)


@pytest.mark.parametrize("duty", DUTIES)
def test_sine_swing_is_the_tutorial_formula(duty):
    L, h, z0 = 0.08, 0.06, 0.4
    params = _params(duty)
    phases = np.linspace(0.0, 1.0, 101, endpoint=False) + 0.002
    p = np.asarray(_leg_targets(params, jnp.asarray(phases), "sine"))
    stance = phases < duty
    s_st = phases / duty
    s_sw = (phases - duty) / (1.0 - duty)
    x = np.where(stance, L / 2 - L * s_st, -L / 2 + L * s_sw)
    z = np.where(stance, z0, z0 - h * np.sin(np.pi * s_sw))
    np.testing.assert_allclose(p[:, 0], x, atol=1e-6)
    np.testing.assert_allclose(p[:, 1], z, atol=1e-6)


def test_tutorial_planner_methods():
    planner = P.TrotGaitPlanner()
    assert planner.get_phase(1, 0.25) == pytest.approx(0.75)
    assert planner.stance_foot_position(0.25) == pytest.approx((0.0, 0.45))
    x, z = planner.swing_foot_position(0.75)
    assert x == pytest.approx(0.0, abs=1e-7) and z == pytest.approx(0.45 - 0.05)
    x, z = planner.swing_foot_position(0.625)  # s = 0.25
    assert x == pytest.approx(-0.03 + 0.06 * 0.25) and z == pytest.approx(
        0.45 - 0.05 * math.sin(math.pi * 0.25))


# ----------------------------------------------------------------------------
# Bezier swing shape
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("num_points", [6, 12])
@pytest.mark.parametrize("duty", DUTIES)
def test_bezier_control_points_and_peak_lift(num_points, duty):
    L, h, z0 = 0.08, 0.06, 0.4
    interior = S.default_bezier_controls(num_points)
    assert interior.shape == (num_points - 4, 2)
    pts = np.asarray(S.bezier_swing_control_points(interior, L, h, z0, duty))
    assert pts.shape == (num_points, 2)
    np.testing.assert_allclose(pts[0], [-L / 2, z0], atol=1e-7)
    np.testing.assert_allclose(pts[-1], [L / 2, z0], atol=1e-7)
    # Neighbours of the end points are level with them: zero vertical end velocity.
    np.testing.assert_allclose(pts[[1, -2], 1], z0, atol=1e-7)
    s = jnp.linspace(0.0, 1.0, 2001)
    curve = np.asarray(jax.jit(jax.vmap(lambda si: jnp.stack(
        S.bezier_swing_position(si, interior, L, h, z0, duty))))(s))
    lift = z0 - curve[:, 1]
    assert lift.max() == pytest.approx(h, rel=0.02)
    assert lift.min() >= -1e-7  # never below the ground line


@pytest.mark.parametrize("duty", DUTIES)
def test_bezier_end_velocities(duty):
    L, h, z0 = 0.08, 0.06, 0.4
    interior = S.default_bezier_controls()
    d = jax.jit(jax.jacfwd(lambda s: jnp.stack(
        S.bezier_swing_position(s, interior, L, h, z0, duty))))
    for s in (0.0, 1.0):
        dxds, dzds = np.asarray(d(jnp.float32(s)))
        assert dzds == pytest.approx(0.0, abs=1e-6)
        # Same horizontal speed as the stance sweep (per unit of phase).
        assert dxds / (1 - duty) == pytest.approx(-L / duty, rel=1e-4)


def test_bezier_point_matches_bernstein_form():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(7, 2))
    for s in (0.0, 0.2, 0.5, 0.9, 1.0):
        n = len(pts) - 1
        expected = sum(math.comb(n, i) * s**i * (1 - s) ** (n - i) * pts[i] for i in range(n + 1))
        np.testing.assert_allclose(_bezier_point(jnp.asarray(pts), s), expected, atol=1e-5)
    with pytest.raises(ValueError, match="num_points"):
        S.default_bezier_controls(4)


# ----------------------------------------------------------------------------
# Batching, jit and recompilation
# ----------------------------------------------------------------------------


def _batch(params: P.GaitParams, n: int) -> P.GaitParams:
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), params)


def test_vmap_over_4096_parameter_sets():
    n, n_t = 4096, 200
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.0, 0.12, n).astype(np.float32)
    heights = rng.uniform(0.02, 0.08, n).astype(np.float32)
    batch = _batch(P.GaitParams.create(), n)._replace(step_length=jnp.asarray(lengths),
                                                      step_height=jnp.asarray(heights))
    t = jnp.linspace(0.0, 2.0, n_t)
    f = jax.jit(jax.vmap(jax.vmap(P.joint_targets, (None, 0)), (0, None)))
    q = np.asarray(f(batch, t))
    assert q.shape == (n, n_t, 4, 2)
    assert np.all(np.isfinite(q))
    # Per-element results: every parameter set gives its own trajectory ...
    assert len(np.unique(q.reshape(n, -1), axis=0)) == n
    # ... equal to the un-batched computation.
    single = jax.jit(jax.vmap(P.joint_targets, (None, 0)))
    for i in (0, 1234, n - 1):
        p_i = jax.tree.map(lambda x: x[i], batch)
        np.testing.assert_allclose(q[i], single(p_i, t), atol=1e-5)
    # Batched foot targets: (4096, 200, 4, 2) and x amplitude = each set's step length.
    feet = jax.jit(jax.vmap(jax.vmap(P.foot_targets, (None, 0, None)), (0, None, None)),
                   static_argnums=2)(batch, t, "sine")
    assert feet.shape == (n, n_t, 4, 2)
    amp = np.asarray(feet[:, :, G.FR, 0].max(axis=1) - feet[:, :, G.FR, 0].min(axis=1))
    np.testing.assert_allclose(amp, lengths, atol=2e-3)


def test_no_recompile_for_new_values():
    traces = {"feet": 0, "joints": 0}

    def feet_fn(params, t):
        traces["feet"] += 1
        return P.foot_targets(params, t)

    def joints_fn(params, t, geometry):
        traces["joints"] += 1
        return P.joint_targets(params, t, geometry)

    feet = jax.jit(feet_fn)
    joints = jax.jit(joints_fn, static_argnums=2)
    p1 = P.GaitParams.create()
    # New values, given as Python ints where the first were floats: create() casts.
    p2 = P.GaitParams.create(step_time=2, step_length=0, step_height=0.08, z_base=0.4,
                             duty=0.6, offsets=(0, 0.25, 0.5, 0.75), penetration=0.01)
    a = feet(p1, 0.3)
    b = feet(p2, 0.7)
    assert not np.allclose(a, b)
    geometry = P.LegGeometry()
    joints(p1, 0.3, geometry)
    joints(p2, 1.7, P.LegGeometry())  # an equal geometry object: same cache key
    assert traces == {"feet": 1, "joints": 1}
    assert feet._cache_size() == 1 and joints._cache_size() == 1
    # A different static geometry, in contrast, does retrace.
    joints(p1, 0.3, P.LegGeometry(l1=0.3, l2=0.2))
    assert traces["joints"] == 2


# ----------------------------------------------------------------------------
# Gradients w.r.t. the parameters
# ----------------------------------------------------------------------------


def _feet_of(swing_type, t):
    def f(step_length, step_height, z_base, swing_controls, step_time):
        params = P.GaitParams.create(dtype=jnp.float64)._replace(
            step_length=step_length, step_height=step_height, z_base=z_base,
            swing_controls=swing_controls, step_time=step_time, duty=jnp.float64(0.55))
        return P.foot_targets(params, t, swing_type)
    return f


@pytest.mark.parametrize("swing_type", SWINGS)
def test_check_grads_foot_targets_wrt_params(swing_type):
    with jax.enable_x64(True):
        # Phases at t=0.37, T=0.9: 0.41 and 0.91 -- no leg at a phase switch.
        t = jnp.float64(0.37)
        args = (np.float64(0.07), np.float64(0.05), np.float64(0.42),
                np.asarray(S.default_bezier_controls(), np.float64), np.float64(0.9))
        f = jax.jit(_feet_of(swing_type, t))
        check_grads(f, args, order=1, modes=("fwd", "rev"))
        grads = jax.jacrev(lambda *a: f(*a).sum(), argnums=(0, 1, 2, 3, 4))(*args)
        assert all(np.all(np.isfinite(g)) for g in grads)
        controls_grad = np.asarray(grads[3])
        if swing_type == "bezier":  # the swing legs depend on the control points
            assert np.abs(controls_grad).max() > 1e-3
        else:
            np.testing.assert_array_equal(controls_grad, 0.0)


# ----------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------


def test_create_rejects_wrong_shapes():
    with pytest.raises(ValueError, match="offsets"):
        P.GaitParams.create(offsets=(0.0, 0.5, 0.5))
    with pytest.raises(ValueError, match="swing_controls"):
        P.GaitParams.create(swing_controls=np.zeros((8, 3)))
    with pytest.raises(ValueError, match="swing_controls"):
        P.GaitParams.create(swing_controls=np.zeros(8))
    params = P.GaitParams.create(swing_controls=np.zeros((3, 2)))
    assert params.swing_controls.shape == (3, 2)
    assert P.GaitParams.create().swing_controls.shape == (S.DEFAULT_NUM_CONTROL_POINTS - 4, 2)


def test_unknown_swing_type():
    params = P.GaitParams.create()
    with pytest.raises(ValueError, match="'cubic'"):
        P.leg_foot_target(params, 0.7, "cubic")
    with pytest.raises(ValueError, match="'cubic'"):
        P.foot_targets(params, 0.7, "cubic")
    with pytest.raises(ValueError, match="'cubic'"):
        jax.jit(P.joint_targets, static_argnums=(2, 3))(params, 0.7, P.LegGeometry(), "cubic")


# ----------------------------------------------------------------------------
# 3-DOF legs, stepping in place
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("pitch_axis", [(1, 1, 1, 1), (1, 1, -1, -1)])
def test_spatial_joint_targets_reproduce_foot_targets(pitch_axis):
    geometry = P.LegGeometry(0.213, 0.213, 0.08, pitch_axis)
    assert geometry.joints_per_leg == 3
    params = P.GaitParams.create(z_base=0.3, step_time=0.5)
    t = jnp.linspace(0.0, 1.0, 53)
    q = np.asarray(jax.jit(jax.vmap(P.joint_targets, (None, 0, None)), static_argnums=2)(
        params, t, geometry))
    feet = np.asarray(jax.jit(jax.vmap(P.spatial_foot_targets, (None, 0, None)),
                              static_argnums=2)(params, t, geometry))
    assert q.shape == (53, 4, 3) and feet.shape == (53, 4, 3)
    np.testing.assert_allclose(feet[:, :, 1], np.broadcast_to(np.array(G.LEG_SIDES) * 0.08,
                                                              (53, 4)), atol=1e-7)
    for leg in range(4):
        offset = G.LEG_SIDES[leg] * 0.08
        fk = _spatial_fk_batch(q[:, leg], 0.213, 0.213, offset, pitch_axis[leg])
        np.testing.assert_allclose(fk, feet[:, leg], atol=1e-5)
    # The foot stays below the thigh: no abduction.
    np.testing.assert_allclose(q[..., 0], 0.0, atol=1e-5)


@pytest.mark.parametrize("swing_type", SWINGS)
def test_step_in_place(swing_type):
    params = P.GaitParams.create(step_length=0.0)
    feet = np.asarray(_feet(params, jnp.linspace(0.0, 3.0, 301), swing_type))
    np.testing.assert_array_equal(feet[..., 0], 0.0)
    lift = 0.45 - feet[..., 1]
    assert lift.max() == pytest.approx(0.05, rel=0.02)  # the feet do step
    assert lift.min() >= -1e-7


def test_joint_velocities_match_finite_differences():
    params = P.GaitParams.create()
    f = jax.jit(P.joint_targets_and_velocities)
    t, dt = 0.3, 1e-3
    q, qd = f(params, t)
    q_plus, _ = f(params, t + dt)
    q_minus, _ = f(params, t - dt)
    np.testing.assert_allclose(qd, (q_plus - q_minus) / (2 * dt), atol=2e-3)
    assert np.abs(np.asarray(qd)).max() > 0.01


# Planar tutorial legs; Go1-like 3-DOF legs; mixed per-leg knee directions (ANYmal-like).
_SERIES_GEOMETRIES = {
    "planar": P.LegGeometry(),
    "spatial": P.LegGeometry(0.213, 0.213, 0.08, (1, 1, 1, 1), (-1, -1, -1, -1)),
    "mixed_knees": P.LegGeometry(0.25, 0.25, None, (-1, -1, -1, -1), (-1, -1, 1, 1)),
}


@pytest.mark.parametrize("swing_type", P.SWING_TYPES)
@pytest.mark.parametrize("geometry", sorted(_SERIES_GEOMETRIES))
def test_joint_target_series_equals_joint_targets(geometry, swing_type):
    geom = _SERIES_GEOMETRIES[geometry]
    z_base = 0.3 if geom.abduction_offset is not None else 0.42
    params = P.GaitParams.from_gait("walk", step_length=0.09, step_height=0.05, z_base=z_base,
                                    step_time=0.7)
    times = jnp.linspace(0.0, 1.4, 71)
    per_time = jax.jit(jax.vmap(P.joint_targets, (None, 0, None, None)),
                       static_argnums=(2, 3))(params, times, geom, swing_type)
    series = jax.jit(P.joint_target_series, static_argnums=(2, 3))(params, times, geom,
                                                                   swing_type)
    assert series.shape == (4, geom.joints_per_leg, 71)
    assert np.all(np.isfinite(np.asarray(series)))
    np.testing.assert_allclose(np.moveaxis(np.asarray(series), -1, 0), per_time, atol=2e-6)


def test_joint_target_series_vmaps_and_checks_times():
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), P.GaitParams.create())
    batch = batch._replace(step_length=jnp.asarray([0.04, 0.08]))
    out = jax.jit(jax.vmap(P.joint_target_series, (0, None)))(batch, jnp.linspace(0, 1, 11))
    assert out.shape == (2, 4, 2, 11)
    assert not np.allclose(out[0], out[1])
    with pytest.raises(ValueError, match=r"times must be 1-D.*\(2, 3\)"):
        P.joint_target_series(P.GaitParams.create(), jnp.zeros((2, 3)))


# ----------------------------------------------------------------------------
# Per-leg swing polygons
# ----------------------------------------------------------------------------

_PER_LEG_GEOMETRY = P.LegGeometry(0.21, 0.21, 0.08, (1, 1, 1, 1), (-1, -1, -1, -1))


def _controller(geometry: P.LegGeometry):
    from quad_jax.sim import control

    joints = G.NUM_LEGS * geometry.joints_per_leg
    return control.Controller(geometry, "bezier", ramp_time=0.2, q_start=np.zeros(joints),
                              kp=np.full(joints, 60.0), kd=np.full(joints, 2.0), total_mass=12.0)


def _commands(params, geometry, times):
    from quad_jax.sim import control

    ctrl = _controller(geometry)
    return jax.jit(jax.vmap(lambda p, t: control.joint_commands(ctrl, p, t), (None, 0)))(
        params, times)


def test_shared_swing_polygon_traces_the_legs_as_one_vmap_over_phases():
    # The shared (N - 4, 2) polygon keeps the planner's original computation: one vmap of
    # leg_foot_target over the legs' phases with the parameters unmapped (same jaxpr).
    params = _params(duty=0.55, step_time=0.4)

    def original(p, t):
        phases = P.leg_phases(t, p.step_time, p.offsets)
        return jax.vmap(P.leg_foot_target, in_axes=(None, 0, None))(p, phases, "bezier")

    t = jnp.asarray(0.3)
    assert str(jax.make_jaxpr(P.foot_targets)(params, t)) == \
        str(jax.make_jaxpr(original)(params, t))


@pytest.mark.parametrize("geometry", [P.LegGeometry(), _PER_LEG_GEOMETRY])
def test_per_leg_copies_of_the_shared_polygon_give_identical_commands(geometry):
    z_base = 0.3 if geometry.abduction_offset is not None else 0.42
    params = _params(duty=0.55, step_time=0.4, z_base=z_base)
    per_leg = P.per_leg_swing(params)
    assert per_leg.swing_controls.shape == (4,) + params.swing_controls.shape
    assert P.per_leg_swing(per_leg) is per_leg
    times = jnp.linspace(0.0, 0.9, 46)
    for a, b in zip(_commands(params, geometry, times), _commands(per_leg, geometry, times)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    series = jax.jit(P.joint_target_series, static_argnums=2)
    np.testing.assert_array_equal(series(params, times, geometry),
                                  series(per_leg, times, geometry))


def test_a_legs_own_polygon_changes_only_that_leg():
    params = P.per_leg_swing(_params(duty=0.55, step_time=0.4))
    rr = params.swing_controls[G.RR]
    changed = params._replace(swing_controls=params.swing_controls.at[G.RR].set(
        rr.at[:, 1].multiply(1.3).at[:, 0].add(0.1)))
    times = jnp.linspace(0.0, 0.8, 81)  # two periods: every leg swings
    q0 = np.asarray(_commands(params, P.LegGeometry(), times).q).reshape(81, 4, 2)
    q1 = np.asarray(_commands(changed, P.LegGeometry(), times).q).reshape(81, 4, 2)
    others = [G.FR, G.FL, G.RL]
    np.testing.assert_array_equal(q1[:, others], q0[:, others])
    assert np.abs(q1[:, G.RR] - q0[:, G.RR]).max() > 1e-2
    # the swing's lift reaches leg RR's foot target only
    feet = jax.vmap(P.foot_targets, (None, 0))
    dz = np.asarray(feet(changed, times) - feet(params, times))[..., 1]
    assert np.all(dz[:, others] == 0.0) and dz[:, G.RR].min() < -1e-3
    # one leg's parameters: its own polygon
    np.testing.assert_array_equal(P.leg_params(changed, G.RR).swing_controls,
                                  changed.swing_controls[G.RR])


def test_per_leg_swing_shapes_are_checked():
    per_leg = P.GaitParams.create(swing_controls=np.zeros((4, 3, 2)))
    assert per_leg.swing_controls.shape == (4, 3, 2) and P.swing_is_per_leg(per_leg)
    for shape in [(3, 8, 2), (4, 8, 3), (4, 0, 2), (2, 4, 8, 2)]:
        with pytest.raises(ValueError, match=r"swing_controls.*\(4, N - 4, 2\).*"
                                             + re.escape(str(shape))):
            P.GaitParams.create(swing_controls=np.zeros(shape))
    with pytest.raises(ValueError, match="one leg's swing polygon.*leg_params"):
        P.leg_foot_target(per_leg, 0.7, "bezier")
