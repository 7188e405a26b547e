"""Tests of quad_jax.gait.kinematics: planar and spatial FK/IK, reachability, safe IK, gradients."""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from jax.test_util import check_grads

from quad_jax.gait import kinematics as K
from quad_jax.gait import planner as P

PI = math.pi
GO1_L = 0.213
GO1_OFFSET = 0.08

# Jitted once at import: hypothesis examples then only pay the dispatch cost.
_fk = jax.jit(K.forward_kinematics, static_argnames=("pitch_axis",))
_ik = jax.jit(K.inverse_kinematics, static_argnames=("pitch_axis",))
_safe_ik = jax.jit(K.safe_inverse_kinematics, static_argnames=("pitch_axis",))
_reach = jax.jit(K.is_reachable)
_sfk = jax.jit(K.spatial_forward_kinematics, static_argnames=("pitch_axis",))
_sik = jax.jit(K.spatial_inverse_kinematics, static_argnames=("pitch_axis",))
_angle_diff = jax.jit(K.angle_diff)
_safe_sik = jax.jit(K.safe_spatial_inverse_kinematics, static_argnames=("pitch_axis",))
_sreach = jax.jit(K.spatial_is_reachable)
_jacobian = jax.jit(K.leg_jacobian, static_argnums=0, static_argnames=("pitch_axis",))


@jax.jit
def _safe_ik_origin_jacobian(l1, l2):
    return jax.jacfwd(lambda p: K.safe_inverse_kinematics(p[0], p[1], l1, l2))(jnp.zeros(2))


def _vmapped(f, pitch_axis):
    """jit(vmap) of a planar IK-like function over (x, z), with (l1, l2) = UNEQUAL."""
    return jax.jit(jax.vmap(lambda x, z: f(x, z, *UNEQUAL, pitch_axis=pitch_axis)))

LEG_LENGTHS = [(0.25, 0.25), (0.3, 0.2)]


def _wrapped_close(a, b, atol):
    """Angles equal modulo 2 pi."""
    d = np.angle(np.exp(1j * (np.asarray(a, float) - np.asarray(b, float))))
    return np.all(np.abs(d) <= atol)


# ----------------------------------------------------------------------------
# Planar round trips
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("pitch_axis", [-1, 1])
@pytest.mark.parametrize("l1,l2", LEG_LENGTHS)
@settings(max_examples=200, deadline=None)
@given(u=st.floats(0.0, 1.0), angle=st.floats(-PI, PI))
def test_fk_of_ik_is_identity_on_the_annulus(pitch_axis, l1, l2, u, angle):
    r_min, r_max = abs(l1 - l2), l1 + l2
    r = (r_min + 1e-3) + u * (r_max - r_min - 2e-3)
    x, z = r * math.sin(angle), r * math.cos(angle)
    q = _ik(x, z, l1, l2, pitch_axis=pitch_axis)
    assert np.all(np.isfinite(q))
    assert q[1] <= 0.0  # knee bends negative
    p = _fk(q[0], q[1], l1, l2, pitch_axis=pitch_axis)
    np.testing.assert_allclose(np.asarray(p), [x, z], atol=2e-5)


@pytest.mark.parametrize("pitch_axis", [-1, 1])
@pytest.mark.parametrize("l1,l2", LEG_LENGTHS)
@settings(max_examples=200, deadline=None)
@given(q1=st.floats(-PI / 2 + 1e-3, PI / 2 - 1e-3), q2=st.floats(-PI + 0.05, -0.05))
def test_ik_of_fk_is_identity_knee_negative(pitch_axis, l1, l2, q1, q2):
    p = _fk(q1, q2, l1, l2, pitch_axis=pitch_axis)
    q = _ik(p[0], p[1], l1, l2, pitch_axis=pitch_axis)
    assert _wrapped_close(q, [q1, q2], atol=2e-4), (q, (q1, q2))


def test_pitch_axis_conventions():
    # Tutorial (-1): q1 > 0 swings the foot forward (+x); Go1-style (+1): backward.
    assert float(K.forward_kinematics(0.3, 0.0, pitch_axis=-1)[0]) > 0.1
    assert float(K.forward_kinematics(0.3, 0.0, pitch_axis=1)[0]) < -0.1
    # Tutorial formulas, checked literally.
    q1, q2, l1, l2 = 0.4, -0.9, 0.25, 0.25
    x = l1 * math.sin(q1) + l2 * math.sin(q1 + q2)
    z = l1 * math.cos(q1) + l2 * math.cos(q1 + q2)
    np.testing.assert_allclose(K.forward_kinematics(q1, q2, l1, l2), [x, z], atol=1e-6)


# ----------------------------------------------------------------------------
# Spatial 3-DOF round trips and left/right mirroring
# ----------------------------------------------------------------------------

_spatial_q = dict(
    q_abd=st.floats(-0.8, 0.8), q_hip=st.floats(-0.6, 1.5), q_knee=st.floats(-2.7, -0.2)
)


@pytest.mark.parametrize("pitch_axis", [1, -1])
@pytest.mark.parametrize("offset", [GO1_OFFSET, -GO1_OFFSET])
@settings(max_examples=200, deadline=None)
@given(**_spatial_q)
def test_spatial_round_trips(pitch_axis, offset, q_abd, q_hip, q_knee):
    q = np.array([q_abd, q_hip, q_knee])
    p = _sfk(q, GO1_L, GO1_L, offset, pitch_axis=pitch_axis)
    # FK(IK(p)) == p holds on the whole range.
    q_ik = _sik(p, GO1_L, GO1_L, offset, pitch_axis=pitch_axis)
    np.testing.assert_allclose(_sfk(q_ik, GO1_L, GO1_L, offset, pitch_axis=pitch_axis), p,
                               atol=2e-5)
    # IK(FK(q)) == q on the branch the IK picks: foot below the hip in the leg's own
    # plane (planar z > 0). In a corner of the sampled box (q_hip ~ -0.6 with a deeply
    # bent knee) the foot is above the hip and the other abduction solution is returned.
    zp = float(K.forward_kinematics(q_hip, q_knee, GO1_L, GO1_L)[1])
    assume(zp > 0.02)
    np.testing.assert_allclose(q_ik, q, atol=5e-4)


@pytest.mark.parametrize("pitch_axis", [1, -1])
@settings(max_examples=100, deadline=None)
@given(**_spatial_q)
def test_spatial_ik_mirrors_left_and_right(pitch_axis, q_abd, q_hip, q_knee):
    zp = float(K.forward_kinematics(q_hip, q_knee, GO1_L, GO1_L)[1])
    assume(zp > 0.02)
    q = np.array([q_abd, q_hip, q_knee])
    p_left = np.asarray(_sfk(q, GO1_L, GO1_L, GO1_OFFSET, pitch_axis=pitch_axis))
    p_right = p_left * np.array([1.0, -1.0, 1.0])
    q_right = _sik(p_right, GO1_L, GO1_L, -GO1_OFFSET, pitch_axis=pitch_axis)
    np.testing.assert_allclose(q_right, [-q_abd, q_hip, q_knee], atol=5e-4)
    np.testing.assert_allclose(_sfk(q_right, GO1_L, GO1_L, -GO1_OFFSET, pitch_axis=pitch_axis),
                               p_right, atol=2e-5)


def test_spatial_ik_rejects_target_inside_offset_cylinder():
    with pytest.raises(ValueError, match="abduction offset"):
        K.spatial_inverse_kinematics(jnp.array([0.0, 0.01, 0.02]), GO1_L, GO1_L, GO1_OFFSET)
    q = _sik(jnp.array([0.0, 0.01, 0.02]), GO1_L, GO1_L, GO1_OFFSET)
    assert np.isnan(q[0])  # the abduction angle has no solution
    assert not bool(_sreach(jnp.array([0.0, 0.01, 0.02]), GO1_L, GO1_L, GO1_OFFSET))
    assert bool(_sreach(jnp.array([0.0, GO1_OFFSET, 0.3]), GO1_L, GO1_L, GO1_OFFSET))


def test_spatial_ik_under_jit_all_nan_inside_offset_cylinder():
    q = _sik(jnp.array([0.0, 0.01, 0.02]), GO1_L, GO1_L, GO1_OFFSET)
    assert np.all(np.isnan(q)), q


def test_safe_spatial_ik_is_finite_and_projects():
    far = jnp.array([0.3, GO1_OFFSET, 0.5])  # in-plane distance ~0.58 > 0.426
    q = _safe_sik(far, GO1_L, GO1_L, GO1_OFFSET)
    assert np.all(np.isfinite(q))
    p = _sfk(q, GO1_L, GO1_L, GO1_OFFSET)
    leg_plane_r = math.hypot(float(p[0]), math.sqrt(float(p[1]) ** 2 + float(p[2]) ** 2
                                                    - GO1_OFFSET**2))
    assert leg_plane_r == pytest.approx(2 * GO1_L - K.SAFE_MARGIN, abs=1e-5)


# ----------------------------------------------------------------------------
# The tutorial's numbers
# ----------------------------------------------------------------------------


def test_tutorial_full_extension():
    q = K.inverse_kinematics(0.0, 0.5)
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(q, [0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(_ik(0.0, 0.5, 0.25, 0.25), [0.0, 0.0], atol=1e-3)


def test_tutorial_t_1_25_joint_angles():
    """Trust the formulas: leg0 (0.4510, -0.9021), leg1 (0.6435, -1.2870)."""
    planner = P.TrotGaitPlanner()
    q = np.array([np.asarray(K.inverse_kinematics(*planner.get_foot_target(leg, 1.25)))
                  for leg in range(4)])
    expected_0 = np.array([0.4510, -0.9021])
    expected_1 = np.array([0.6435, -1.2870])
    np.testing.assert_allclose(q[0], expected_0, atol=5e-5)
    np.testing.assert_allclose(q[1], expected_1, atol=5e-5)
    np.testing.assert_allclose(q[2], q[1], atol=1e-7)
    np.testing.assert_allclose(q[3], q[0], atol=1e-7)
    # The JAX planner path (sine swing, safe IK) gives the same numbers.
    qj = jax.jit(P.joint_targets, static_argnums=(2, 3))(planner.params, 1.25, P.LegGeometry(),
                                                          "sine")
    np.testing.assert_allclose(qj, q, atol=1e-5)


# ----------------------------------------------------------------------------
# Unreachable targets
# ----------------------------------------------------------------------------

UNEQUAL = (0.3, 0.2)  # annulus [0.1, 0.5]
BAD_TARGETS = [
    ((0.36, 0.48), 0.6),  # beyond the outer radius
    ((0.03, 0.04), 0.05),  # inside the inner radius
]


@pytest.mark.parametrize("target,dist", BAD_TARGETS)
def test_unreachable_eager_raises_with_details(target, dist):
    x, z = target
    with pytest.raises(ValueError) as info:
        K.inverse_kinematics(x, z, *UNEQUAL)
    msg = str(info.value)
    assert f"x={x:.4f}" in msg and f"z={z:.4f}" in msg, msg
    assert f"{dist:.4f}" in msg, msg
    assert re.search(r"\[0\.1000, 0\.5000\]", msg), msg


@pytest.mark.parametrize("target,dist", BAD_TARGETS)
def test_unreachable_under_jit_is_nan(target, dist):
    x, z = target
    q = _ik(x, z, *UNEQUAL)
    assert q.shape == (2,) and np.all(np.isnan(q))
    assert not bool(_reach(x, z, *UNEQUAL))
    assert bool(_reach(0.0, 0.3, *UNEQUAL))


def test_unreachable_inside_vmap_is_nan():
    xs = jnp.array([0.0, 0.36, 0.03, 0.1])
    zs = jnp.array([0.3, 0.48, 0.04, 0.35])
    expected_ok = np.array([True, False, False, True])
    for f in (jax.vmap(K.inverse_kinematics, (0, 0, None, None)),
              jax.jit(jax.vmap(K.inverse_kinematics, (0, 0, None, None)))):
        q = np.asarray(f(xs, zs, *UNEQUAL))
        assert q.shape == (4, 2)
        np.testing.assert_array_equal(np.all(np.isfinite(q), axis=1), expected_ok)
        np.testing.assert_array_equal(np.all(np.isnan(q[~expected_ok]), axis=1), True)
    reach = jax.vmap(K.is_reachable, (0, 0, None, None))(xs, zs, *UNEQUAL)
    np.testing.assert_array_equal(reach, expected_ok)


def test_unreachable_eager_batch_names_bad_target():
    with pytest.raises(ValueError, match=r"x=0\.3600, z=0\.4800"):
        K.inverse_kinematics(jnp.array([0.0, 0.36]), jnp.array([0.3, 0.48]), *UNEQUAL)


def test_unreachable_eager_broadcast_inputs_raise_value_error():
    with pytest.raises(ValueError, match="outside the reachable range"):
        K.inverse_kinematics(0.0, jnp.array([0.3, 0.6]))


# ----------------------------------------------------------------------------
# Safe IK
# ----------------------------------------------------------------------------

_ANGLES = np.linspace(-PI, PI, 24, endpoint=False)


@pytest.mark.parametrize("pitch_axis", [-1, 1])
@pytest.mark.parametrize("radius,expected_radius", [
    (0.8, 0.5 - K.SAFE_MARGIN), (0.5, 0.5 - K.SAFE_MARGIN), (0.50001, 0.5 - K.SAFE_MARGIN),
    (0.05, 0.1 + K.SAFE_MARGIN), (0.1, 0.1 + K.SAFE_MARGIN), (1e-4, 0.1 + K.SAFE_MARGIN),
])
def test_safe_ik_projects_onto_boundaries(pitch_axis, radius, expected_radius):
    xs, zs = radius * np.sin(_ANGLES), radius * np.cos(_ANGLES)
    q = np.asarray(_vmapped(K.safe_inverse_kinematics, pitch_axis)(xs, zs))
    assert np.all(np.isfinite(q))
    p = np.asarray(_vmapped(K.forward_kinematics, pitch_axis)(q[:, 0], q[:, 1]))
    r = np.hypot(p[:, 0], p[:, 1])
    np.testing.assert_allclose(r, expected_radius, atol=1e-5)
    # Same direction as the target.
    cos_angle = (p[:, 0] * xs + p[:, 1] * zs) / (r * radius)
    np.testing.assert_allclose(cos_angle, 1.0, atol=1e-5)


@pytest.mark.parametrize("pitch_axis", [-1, 1])
def test_safe_ik_leaves_inside_targets_unchanged(pitch_axis):
    radii = np.linspace(0.1 + 0.006, 0.5 - 0.006, 7)
    rr, aa = np.meshgrid(radii, _ANGLES)
    xs, zs = (rr * np.sin(aa)).ravel(), (rr * np.cos(aa)).ravel()
    safe = _vmapped(K.safe_inverse_kinematics, pitch_axis)
    plain = _vmapped(K.inverse_kinematics, pitch_axis)
    np.testing.assert_allclose(safe(xs, zs), plain(xs, zs), atol=1e-6)


@pytest.mark.parametrize("l1,l2", LEG_LENGTHS)
def test_safe_ik_at_origin_is_finite(l1, l2):
    assert np.all(np.isfinite(_safe_ik(0.0, 0.0, l1, l2)))
    assert np.all(np.isfinite(_safe_ik_origin_jacobian(l1, l2)))


# ----------------------------------------------------------------------------
# angle_diff
# ----------------------------------------------------------------------------


def test_angle_diff_across_the_seam():
    assert float(K.angle_diff(PI - 0.1, -PI + 0.1)) == pytest.approx(-0.2, abs=1e-5)
    assert float(K.angle_diff(-PI + 0.1, PI - 0.1)) == pytest.approx(0.2, abs=1e-5)
    assert float(K.angle_diff(0.3, 0.1)) == pytest.approx(0.2, abs=1e-6)
    assert float(K.angle_diff(0.1 + 4 * PI, 0.3)) == pytest.approx(-0.2, abs=1e-5)


@settings(max_examples=200, deadline=None)
@given(target=st.floats(-50.0, 50.0), current=st.floats(-50.0, 50.0))
def test_angle_diff_is_wrapped_and_equivalent(target, current):
    d = float(_angle_diff(target, current))
    assert -PI - 1e-6 <= d <= PI + 1e-6
    # Equal to target - current modulo 2 pi (float32 inputs up to 50 rad).
    k = (target - current - d) / (2 * PI)
    assert abs(k - round(k)) < 1e-5


# ----------------------------------------------------------------------------
# Gradients (float64)
# ----------------------------------------------------------------------------

# check_grads evaluates eagerly: every new primitive/shape costs an XLA compile
# (~20-60 ms on this CPU), so order 2 is used where second derivatives matter most
# (the planar FK/IK an optimiser differentiates through) and order 1 elsewhere.
PLANAR_Q = [(0.3, -0.9), (-0.7, -1.5), (1.1, -0.4)]
INTERIOR_TARGETS = [(0.0, 0.4), (0.12, 0.33), (-0.2, 0.25), (0.3, -0.1)]
_f64 = np.float64


@pytest.mark.parametrize("pitch_axis", [-1, 1])
def test_grads_forward_kinematics(pitch_axis):
    with jax.enable_x64(True):
        for q1, q2 in PLANAR_Q:
            check_grads(lambda a, b: K.forward_kinematics(a, b, 0.3, 0.2, pitch_axis),
                        (_f64(q1), _f64(q2)), order=2, modes=("fwd", "rev"))
        # Also w.r.t. the link lengths.
        check_grads(lambda a, b: K.forward_kinematics(0.3, -0.9, a, b, pitch_axis),
                    (_f64(0.3), _f64(0.2)), order=1, modes=("fwd", "rev"))


@pytest.mark.parametrize("pitch_axis", [-1, 1])
def test_grads_inverse_kinematics(pitch_axis):
    with jax.enable_x64(True):
        for x, z in INTERIOR_TARGETS:
            check_grads(lambda a, b: K.inverse_kinematics(a, b, 0.25, 0.25, pitch_axis),
                        (_f64(x), _f64(z)), order=2, modes=("fwd", "rev"))


@pytest.mark.parametrize("pitch_axis", [-1, 1])
def test_grads_safe_inverse_kinematics(pitch_axis):
    # Inside, beyond the outer boundary, inside the inner boundary, behind the hip.
    targets = [(0.1, 0.3), (0.36, 0.48), (-0.5, 0.6), (0.03, 0.04), (-0.02, -0.05)]
    with jax.enable_x64(True):
        for x, z in targets:
            check_grads(lambda a, b: K.safe_inverse_kinematics(a, b, *UNEQUAL,
                                                               pitch_axis=pitch_axis),
                        (_f64(x), _f64(z)), order=1, modes=("fwd", "rev"))
        # Second order once, beyond the outer boundary and inside the inner one (the
        # inner projection is strongly curved, ~1/r: small finite-difference step).
        for x, z in [(0.36, 0.48), (0.03, 0.04)]:
            check_grads(lambda a, b: K.safe_inverse_kinematics(a, b, *UNEQUAL,
                                                               pitch_axis=pitch_axis),
                        (_f64(x), _f64(z)), order=2, modes=("fwd", "rev"), eps=1e-6)


@pytest.mark.parametrize("offset", [GO1_OFFSET, -GO1_OFFSET])
def test_grads_spatial_kinematics(offset):
    qs = [np.array([0.1, 0.8, -1.6]), np.array([-0.4, 0.2, -0.9])]
    with jax.enable_x64(True):
        for q in qs:
            check_grads(lambda qq: K.spatial_forward_kinematics(qq, GO1_L, GO1_L, offset),
                        (q,), order=1, modes=("fwd", "rev"))
            p = np.asarray(K.spatial_forward_kinematics(q, GO1_L, GO1_L, offset))
            check_grads(lambda pp: K.spatial_inverse_kinematics(pp, GO1_L, GO1_L, offset),
                        (p,), order=1, modes=("fwd", "rev"))


@pytest.mark.parametrize("x64", [False, True])
def test_ik_gradient_finite_at_full_extension(x64):
    with jax.enable_x64(x64):
        f = lambda p: K.inverse_kinematics(p[0], p[1])  # noqa: E731
        p = jnp.array([0.0, 0.5])
        for jac in (jax.jit(jax.jacfwd(f))(p), jax.jit(jax.jacrev(f))(p)):
            assert jac.shape == (2, 2)
            assert np.all(np.isfinite(jac)), jac
        gs = jax.jit(jax.jacfwd(lambda p: K.safe_inverse_kinematics(p[0], p[1])))(p)
        assert np.all(np.isfinite(gs))


@pytest.mark.parametrize("pitch_axis", [1, -1])
def test_leg_jacobian_matches_finite_differences(pitch_axis):
    with jax.enable_x64(True):
        for offset in (GO1_OFFSET, -GO1_OFFSET):
            q = np.array([0.3, 0.7, -1.4])
            jac = np.asarray(_jacobian(K.spatial_forward_kinematics, q, GO1_L, GO1_L,
                                       offset, pitch_axis=pitch_axis))
            assert jac.shape == (3, 3)
            eps = 1e-6
            fd = np.zeros((3, 3))
            for j in range(3):
                dq = np.zeros(3)
                dq[j] = eps
                plus = _sfk(q + dq, GO1_L, GO1_L, offset, pitch_axis=pitch_axis)
                minus = _sfk(q - dq, GO1_L, GO1_L, offset, pitch_axis=pitch_axis)
                fd[:, j] = (np.asarray(plus) - np.asarray(minus)) / (2 * eps)
            np.testing.assert_allclose(jac, fd, atol=1e-8)


@pytest.mark.parametrize("pitch_axis", [-1, 1])
def test_planar_leg_jacobian_matches_analytic(pitch_axis):
    with jax.enable_x64(True):
        q1, q2, l1, l2 = 0.4, -1.1, 0.3, 0.2
        jac = _jacobian(K.planar_forward_kinematics_vec, np.array([q1, q2]), l1, l2,
                        pitch_axis=pitch_axis)
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        s1, s12 = math.sin(q1), math.sin(q1 + q2)
        expected = np.array([[-pitch_axis * (l1 * c1 + l2 * c12), -pitch_axis * l2 * c12],
                             [-l1 * s1 - l2 * s12, -l2 * s12]])
        np.testing.assert_allclose(jac, expected, atol=1e-12)
