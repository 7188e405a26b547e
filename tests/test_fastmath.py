"""quad_jax.gait.fastmath: atan2 (vs jnp.arctan2), sin_pi/cos_pi (vs sin/cos of pi s): values, signed
zeros, derivatives, jit/vmap."""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from quad_jax.gait import fastmath

# Max error against jnp.arctan2, in ulp of the result. Measured: 3.0 ulp (float32; 3.16
# vs the exact value, at |y/x| just above tan(pi/8)) and 1 ulp (float64).
ULP_TOL = {"float32": 4.0, "float64": 3.0}
DTYPES = ("float32", "float64")
LIMITS = {  # tiny and huge magnitudes, and the smallest normal of each dtype
    "float32": (1e-30, 1e30, np.finfo(np.float32).tiny),
    "float64": (1e-300, 1e300, np.finfo(np.float64).tiny),
}


def _mode(dtype):
    """float64 needs ``jax.enable_x64``; float32 runs in the default mode."""
    return jax.enable_x64(True) if dtype == "float64" else contextlib.nullcontext()


def _sample(dtype):
    """(y, x) pairs: all quadrants and axes, signed zeros, tiny/huge and mixed magnitudes."""
    tiny, huge, _ = LIMITS[dtype]
    rng = np.random.default_rng(0)
    mags = np.array([0.0, tiny, 1e-7, 0.3, 1.0, 2.5, 1e7, huge])
    base = np.concatenate([mags, -mags, [-0.0]])
    y, x = (a.ravel() for a in np.meshgrid(base, base))
    # Random points in every quadrant, magnitudes over many decades.
    n = 4000
    ry = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-6, 6, n)
    rx = rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-6, 6, n)
    # Directions near the octant boundaries |y| = |x| and the polynomial's switch points.
    ang = np.concatenate([np.arange(-16, 17) * np.pi / 8,
                          np.arange(-16, 17) * np.pi / 8 + 1e-4,
                          np.arctan([0.41421356, 0.4142136, 0.66, 0.6600001]),
                          rng.uniform(-np.pi, np.pi, 1000),
                          # |y/x| around the range-reduction switch points (worst errors).
                          np.arctan(rng.uniform(0.40, 0.70, 3000))])
    ay, ax = np.sin(ang), np.cos(ang)
    y = np.concatenate([y, ry, ay]).astype(dtype)
    x = np.concatenate([x, rx, ax]).astype(dtype)
    return y, x


@pytest.mark.parametrize("dtype", DTYPES)
def test_matches_jnp_arctan2(dtype):
    with _mode(dtype):
        y, x = (jnp.asarray(v) for v in _sample(dtype))
        got = np.asarray(jax.jit(fastmath.atan2)(y, x))
        ref = np.asarray(jax.jit(jnp.arctan2)(y, x))
    assert got.dtype == np.dtype(dtype)
    assert np.all(np.isfinite(got))
    ulp = np.spacing(np.abs(ref).astype(dtype))
    # Results below the smallest normal may be flushed to zero by either: allow that.
    err = np.abs(got.astype(np.float64) - ref.astype(np.float64))
    err = np.where(np.abs(ref) < LIMITS[dtype][2], 0.0, err)
    worst = float(np.max(err / ulp))
    assert worst <= ULP_TOL[dtype], f"max error {worst:.2f} ulp"
    assert np.all(np.abs(got) <= np.pi)


@pytest.mark.parametrize("dtype", DTYPES)
def test_signed_zeros_and_axes(dtype):
    pi = np.array(np.pi, dtype)
    # (y, x) -> expected, with signed zeros where the sign matters.
    cases = [
        ((0.0, 1.0), 0.0), ((-0.0, 1.0), -0.0),
        ((0.0, -1.0), pi), ((-0.0, -1.0), -pi),
        ((0.0, 0.0), 0.0), ((-0.0, 0.0), -0.0),
        ((0.0, -0.0), pi), ((-0.0, -0.0), -pi),
        ((1.0, 0.0), pi / 2), ((1.0, -0.0), pi / 2),
        ((-1.0, 0.0), -pi / 2), ((-1.0, -0.0), -pi / 2),
        ((1.0, 1.0), pi / 4), ((-1.0, -1.0), -3 * pi / 4),
        ((1.0, -1.0), 3 * pi / 4), ((-1.0, 1.0), -pi / 4),
    ]
    with _mode(dtype):
        y = jnp.asarray([c[0][0] for c in cases], dtype=dtype)
        x = jnp.asarray([c[0][1] for c in cases], dtype=dtype)
        got = np.asarray(jax.jit(fastmath.atan2)(y, x))
        ref = np.asarray(jnp.arctan2(y, x))
    want = np.asarray([c[1] for c in cases], dtype=dtype)
    np.testing.assert_allclose(got, want, rtol=4 * np.finfo(dtype).eps, atol=0)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


@pytest.mark.parametrize("dtype", DTYPES)
def test_derivative_matches_analytic(dtype):
    rng = np.random.default_rng(1)
    yx = rng.uniform(-2.0, 2.0, (64, 2))
    yx = yx[np.hypot(yx[:, 0], yx[:, 1]) > 0.05]
    tol = dict(rtol=1e-5, atol=1e-6) if dtype == "float32" else dict(rtol=1e-12, atol=1e-13)
    with _mode(dtype):
        y, x = jnp.asarray(yx[:, 0], dtype=dtype), jnp.asarray(yx[:, 1], dtype=dtype)
        dy, dx = jax.jit(jax.vmap(jax.grad(fastmath.atan2, argnums=(0, 1))))(y, x)
        jac = jax.jit(jax.vmap(jax.jacfwd(lambda p: fastmath.atan2(p[0], p[1]))))(
            jnp.stack([y, x], -1))
        assert dy.dtype == jnp.dtype(dtype) and jac.dtype == jnp.dtype(dtype)
    y64, x64 = yx[:, 0], yx[:, 1]
    r2 = x64 * x64 + y64 * y64
    # d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)
    np.testing.assert_allclose(np.asarray(dy), x64 / r2, **tol)
    np.testing.assert_allclose(np.asarray(dx), -y64 / r2, **tol)
    np.testing.assert_allclose(np.asarray(jac), np.stack([x64 / r2, -y64 / r2], -1), **tol)


def test_check_grads_away_from_origin():
    # All quadrants, both axes and near (not on) the branch cut y = 0, x < 0, where
    # finite differences would jump by 2 pi. One batch, first and second order.
    y = [0.3, -0.4, 0.5, -1.3, 2.0, 0.0, 1e-2, -1e-2]
    x = [0.7, 0.2, -0.9, -0.1, 0.0, 1.5, -2.0, -2.0]
    with jax.enable_x64(True):
        args = jnp.asarray(y, jnp.float64), jnp.asarray(x, jnp.float64)
        check_grads(jax.jit(fastmath.atan2), args, order=2, modes=("fwd", "rev"), eps=1e-4)


@pytest.mark.parametrize("dtype", DTYPES)
def test_derivative_at_origin_is_finite(dtype):
    grad = jax.jit(jax.grad(fastmath.atan2, argnums=(0, 1)))
    jac = jax.jit(jax.jacfwd(lambda p: fastmath.atan2(p[0], p[1])))
    with _mode(dtype):
        for z_y, z_x in ((0.0, 0.0), (0.0, -0.0), (-0.0, 0.0), (-0.0, -0.0)):
            g = grad(jnp.asarray(z_y, dtype), jnp.asarray(z_x, dtype))
            assert np.all(np.isfinite(np.asarray(g))), (z_y, z_x, g)
            j = jac(jnp.asarray([z_y, z_x], dtype))
            assert np.all(np.isfinite(np.asarray(j))), (z_y, z_x, j)


def test_jit_and_vmap():
    y, x = (jnp.asarray(v) for v in _sample("float32"))
    eager = np.asarray(fastmath.atan2(y, x))
    # Fusion under jit may round differently (FMA): allow 2 ulp.
    same = dict(rtol=2.5e-7, atol=1e-37)
    np.testing.assert_allclose(np.asarray(jax.jit(fastmath.atan2)(y, x)), eager, **same)
    np.testing.assert_allclose(np.asarray(jax.vmap(fastmath.atan2)(y, x)), eager, **same)
    # Broadcasting a scalar, 2-D batches, and vmap with an unbatched argument.
    grid = jnp.reshape(y[:200], (10, 20)), jnp.reshape(x[:200], (10, 20))
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(fastmath.atan2))(*grid)),
                               eager[:200].reshape(10, 20), **same)
    one = jnp.float32(1.0)
    np.testing.assert_allclose(np.asarray(jax.vmap(fastmath.atan2, (0, None))(y[:50], one)),
                               np.asarray(jnp.arctan2(y[:50], one)), rtol=4e-7, atol=0)
    # vmap of the derivative under jit.
    dy = jax.jit(jax.vmap(jax.grad(fastmath.atan2)))(grid[0][0], grid[1][0])
    assert dy.shape == (20,)
    assert np.all(np.isfinite(np.asarray(dy)))


# ---------------------------------------------------------------------------
# sin_pi / cos_pi
# ---------------------------------------------------------------------------

# Max error in ulp of the result against a long-double reference. Measured: 1.95 ulp
# (float32) and 1.76 ulp (float64).
TRIG_ULP_TOL = 2.5
TRIG_FNS = {"sin_pi": (fastmath.sin_pi, np.sin), "cos_pi": (fastmath.cos_pi, np.cos)}


def _trig_sample(dtype):
    """The planner's range [0, 1] (densely), a few periods around it, and large |s|."""
    rng = np.random.default_rng(2)
    s = np.concatenate([np.linspace(0.0, 1.0, 20001), rng.uniform(-2.0, 3.0, 20000),
                        rng.uniform(-1e4, 1e4, 2000), np.arange(-8, 9) * 0.25,
                        np.arange(-8, 9) * 0.25 + 1e-3, [1e-30, -1e-30, 0.5 - 2**-20]])
    return s.astype(dtype)


def _trig_reference(name, s):
    """``sin``/``cos`` of ``pi s`` in long double, after the exact reduction s = r + k/2."""
    sl = s.astype(np.longdouble)
    k = np.round(2 * sl)
    x = np.longdouble("3.14159265358979323846264338327950288") * (sl - k / 2)
    sin_r, cos_r = np.sin(x), np.cos(x)
    q = (k % 4).astype(int)
    if name == "sin_pi":
        parts = [sin_r, cos_r, -sin_r, -cos_r]
    else:
        parts = [cos_r, -sin_r, -cos_r, sin_r]
    return np.select([q == i for i in range(4)], parts)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("name", sorted(TRIG_FNS))
def test_sin_cos_pi_accuracy(name, dtype):
    fn, np_fn = TRIG_FNS[name]
    s = _trig_sample(dtype)
    with _mode(dtype):
        got = np.asarray(jax.jit(fn)(jnp.asarray(s)))
        # Against jnp's own sin/cos of pi s on the planner's range (where pi s is accurate).
        near = np.abs(s) <= 3
        jnp_ref = np.asarray(jax.jit(lambda v: getattr(jnp, np_fn.__name__)(jnp.pi * v))(
            jnp.asarray(s[near])))
    assert got.dtype == np.dtype(dtype)
    ref = _trig_reference(name, s)
    err = np.abs(got.astype(np.longdouble) - ref)
    ulp = np.spacing(np.abs(ref).astype(dtype)).astype(np.longdouble)
    worst = float(np.max(np.where(np.abs(ref) > LIMITS[dtype][2], err / ulp, 0.0)))
    assert worst <= TRIG_ULP_TOL, f"max error {worst:.2f} ulp"
    assert np.all(np.abs(got) <= 1.0)
    # jnp evaluates sin(fl(pi s)), whose rounding of pi s (|s| <= 3) alone is up to ~1e-15.
    tol = 1e-6 if dtype == "float32" else 4e-15
    np.testing.assert_allclose(got[near], jnp_ref, rtol=0, atol=tol)


@pytest.mark.parametrize("dtype", DTYPES)
def test_sin_cos_pi_exact_points(dtype):
    ints = np.arange(-6, 7).astype(dtype)
    halves = ints + np.asarray(0.5, dtype)
    with _mode(dtype):
        s_int = np.asarray(fastmath.sin_pi(jnp.asarray(ints)))
        c_half = np.asarray(fastmath.cos_pi(jnp.asarray(halves)))
        s_half = np.asarray(fastmath.sin_pi(jnp.asarray(halves)))
        c_int = np.asarray(fastmath.cos_pi(jnp.asarray(ints)))
        big = np.asarray(fastmath.sin_pi(jnp.asarray([2.0**30, -(2.0**30) + 1.0], dtype)))
    np.testing.assert_array_equal(s_int, 0.0)
    np.testing.assert_array_equal(c_half, 0.0)
    np.testing.assert_array_equal(s_half, np.where(np.floor(halves) % 2 == 0, 1.0, -1.0))
    np.testing.assert_array_equal(c_int, np.where(ints % 2 == 0, 1.0, -1.0))
    np.testing.assert_array_equal(big, 0.0)  # integers: exactly zero however large
    # Integer inputs are promoted to the default float type.
    assert float(fastmath.sin_pi(1)) == 0.0 and float(fastmath.cos_pi(2)) == 1.0


@pytest.mark.parametrize("dtype", DTYPES)
def test_sin_cos_pi_derivatives(dtype):
    s = np.linspace(-1.5, 2.5, 257).astype(dtype)
    tol = dict(rtol=0, atol=1e-6) if dtype == "float32" else dict(rtol=0, atol=1e-14)
    with _mode(dtype):
        ds = jax.jit(jax.vmap(jax.grad(fastmath.sin_pi)))(jnp.asarray(s))
        dc = jax.jit(jax.vmap(jax.grad(fastmath.cos_pi)))(jnp.asarray(s))
        d2 = jax.jit(jax.vmap(jax.grad(jax.grad(fastmath.sin_pi))))(jnp.asarray(s))
        assert ds.dtype == jnp.dtype(dtype)
    s64 = s.astype(np.float64)
    np.testing.assert_allclose(np.asarray(ds), np.pi * np.cos(np.pi * s64), **tol)
    np.testing.assert_allclose(np.asarray(dc), -np.pi * np.sin(np.pi * s64), **tol)
    np.testing.assert_allclose(np.asarray(d2), -np.pi**2 * np.sin(np.pi * s64),
                               **{k: 10 * v for k, v in tol.items()})


def test_sin_cos_pi_check_grads():
    with jax.enable_x64(True):
        s = jnp.asarray([-1.3, -0.25, 0.0, 0.1, 0.37, 0.5, 0.8, 1.0, 1.6], jnp.float64)
        for fn in (fastmath.sin_pi, fastmath.cos_pi):
            check_grads(jax.jit(fn), (s,), order=2, modes=("fwd", "rev"), eps=1e-4)


def test_sin_cos_pi_jit_and_vmap():
    s = jnp.asarray(_trig_sample("float32"))
    for fn in (fastmath.sin_pi, fastmath.cos_pi):
        eager = np.asarray(fn(s))
        same = dict(rtol=2.5e-7, atol=1e-7)  # fusion under jit may round differently (FMA)
        np.testing.assert_allclose(np.asarray(jax.jit(fn)(s)), eager, **same)
        np.testing.assert_allclose(np.asarray(jax.vmap(fn)(s)), eager, **same)
        grid = jnp.reshape(s[:200], (10, 20))
        np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(fn))(grid)),
                                   eager[:200].reshape(10, 20), **same)
        assert fn(jnp.float32(0.3)).shape == ()
        assert np.isnan(float(fn(jnp.float32(np.nan))))


# ---------------------------------------------------------------------------
# reciprocal / rsqrt / sqrt (Newton) and fractional_part
# ---------------------------------------------------------------------------

# Max error in ulp against a long-double reference. Measured: reciprocal 0.5004 (nearly
# correctly rounded), rsqrt 1.00, sqrt 1.68 (float32) / 1.60 (float64).
NEWTON_ULP_TOL = {"reciprocal": 0.51, "rsqrt": 1.0, "sqrt": 2.0}
NEWTON_RANGE = {"float32": (-37, 37), "float64": (-300, 300)}


def _newton_reference(name, x):
    xl = x.astype(np.longdouble)
    return {"reciprocal": 1 / xl, "rsqrt": 1 / np.sqrt(xl), "sqrt": np.sqrt(xl)}[name]


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("name", sorted(NEWTON_ULP_TOL))
def test_newton_functions_accuracy(name, dtype):
    rng = np.random.default_rng(4)
    lo, hi = NEWTON_RANGE[dtype]
    x = np.concatenate([10.0 ** rng.uniform(lo, hi, 200_000), 2.0 ** np.arange(-100, 101),
                        np.linspace(0.25, 4.0, 20001), [1.0, 4.0, 0.3, 0.7]]).astype(dtype)
    with _mode(dtype):
        got = np.asarray(jax.jit(getattr(fastmath, name))(jnp.asarray(x)))
    assert got.dtype == np.dtype(dtype)
    ref = _newton_reference(name, x)
    ulp = np.spacing(np.abs(ref).astype(dtype)).astype(np.longdouble)
    worst = float(np.max(np.abs(got.astype(np.longdouble) - ref) / ulp))
    assert worst <= NEWTON_ULP_TOL[name], f"{name} {dtype}: {worst:.2f} ulp"


@pytest.mark.parametrize("dtype", DTYPES)
def test_newton_functions_special_values(dtype):
    with _mode(dtype):
        x = jnp.asarray([1.0, 4.0, 0.25, -2.0, 0.0, -0.0], dtype)
        rec = np.asarray(fastmath.reciprocal(x))
        sq = np.asarray(fastmath.sqrt(jnp.asarray([0.0, 1.0, 4.0, 9.0, -1.0], dtype)))
        rs = np.asarray(fastmath.rsqrt(jnp.asarray([1.0, 4.0, 0.25], dtype)))
    np.testing.assert_array_equal(rec[:4], [1.0, 0.25, 4.0, -0.5])  # exact for powers of 2
    assert rec[4] == np.inf and rec[5] == -np.inf
    np.testing.assert_array_equal(sq, [0.0, 1.0, 2.0, 3.0, 0.0])  # sqrt(max(x, 0))
    np.testing.assert_array_equal(rs, [1.0, 0.5, 2.0])


def test_newton_functions_derivatives():
    with jax.enable_x64(True):
        x = jnp.asarray([0.3, 1.7, 25.0], jnp.float64)
        for fn in (fastmath.reciprocal, fastmath.rsqrt, fastmath.sqrt):
            check_grads(jax.jit(fn), (x,), order=2, modes=("fwd", "rev"), eps=1e-6)
        x = jnp.asarray([0.5, 2.0], jnp.float64)
        np.testing.assert_allclose(jax.vmap(jax.grad(fastmath.reciprocal))(x), -1 / x**2)
        np.testing.assert_allclose(jax.vmap(jax.grad(fastmath.rsqrt))(x), -0.5 * x**-1.5)
        np.testing.assert_allclose(jax.vmap(jax.grad(fastmath.sqrt))(x), 0.5 / np.sqrt(x))
    with pytest.raises(TypeError, match="float32 and float64"):
        fastmath.reciprocal(jnp.asarray([1.0], jnp.bfloat16))


@pytest.mark.parametrize("dtype", DTYPES)
def test_fractional_part(dtype):
    x = np.array([0.0, 0.25, 1.0, 1.75, -0.25, -1.0, 3.5, -1e-30, 2.0**-30, -7.125], dtype)
    with _mode(dtype):
        got = np.asarray(jax.jit(fastmath.fractional_part)(jnp.asarray(x)))
        ref = np.asarray(jnp.mod(jnp.asarray(x), 1.0))
        grad = jax.grad(fastmath.fractional_part)(jnp.asarray(1.3, dtype))
    assert np.all((got >= 0.0) & (got < 1.0))
    ref = np.where(ref >= 1.0, 0.0, ref)  # jnp.mod rounds -1e-30 up to exactly 1.0
    np.testing.assert_array_equal(got, ref)
    assert float(grad) == 1.0
