"""Tests of quad_jax.gait.gaits: named gait tables checked against their gait diagrams."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quad_jax.gait import gaits as G
from quad_jax.gait import planner as P
from quad_jax.gait.phase import contact_schedule

FR, FL, RR, RL = G.FR, G.FL, G.RR, G.RL
N_GRID = 400  # samples per period
STEP_TIME = 0.8

_schedule = jax.jit(contact_schedule)
_feet = jax.jit(jax.vmap(P.foot_targets, (None, 0, None)), static_argnums=2)
_joints = jax.jit(jax.vmap(P.joint_targets, (None, 0)))


def _grid(periods: int = 1) -> np.ndarray:
    """Sample mid-points (never exactly on a phase switch) over ``periods`` periods."""
    return (np.arange(N_GRID * periods) + 0.5) / N_GRID * STEP_TIME


def _diagram(name: str) -> np.ndarray:
    """Boolean gait diagram (N_GRID, 4) of a named gait over one period."""
    pattern = G.get_gait(name)
    return np.asarray(_schedule(_grid(), STEP_TIME, jnp.asarray(pattern.offsets), pattern.duty))


def _touchdowns(diagram: np.ndarray) -> dict:
    """Touch-down sample index (swing -> stance transition, cyclic) of each leg."""
    prev = np.roll(diagram, 1, axis=0)
    result = {}
    for leg, name in enumerate(G.LEG_NAMES):
        idx = np.flatnonzero(diagram[:, leg] & ~prev[:, leg])
        assert len(idx) == 1, f"{name}: expected one touch-down per period, got {idx}"
        result[name] = int(idx[0])
    return result


def _cyclic_order(touchdowns: dict) -> list:
    return [name for name, _ in sorted(touchdowns.items(), key=lambda kv: kv[1])]


def _same_cycle(order: list, expected: list) -> bool:
    """``order`` equals ``expected`` up to a cyclic rotation."""
    k = order.index(expected[0])
    return order[k:] + order[:k] == expected


def _circular_gap(a: int, b: int) -> int:
    """Samples from touch-down a forward to touch-down b."""
    return (b - a) % N_GRID


# ----------------------------------------------------------------------------
# Trot symmetry through the planner
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("swing_type", ["sine", "bezier"])
def test_trot_diagonal_pairs_identical_and_half_period_apart(swing_type):
    params = P.GaitParams.from_gait("trot", step_time=STEP_TIME)
    t = _grid(periods=2)
    feet = np.asarray(_feet(params, t, swing_type))
    assert feet.shape == (len(t), 4, 2)
    np.testing.assert_allclose(feet[:, FR], feet[:, RL], atol=1e-7)
    np.testing.assert_allclose(feet[:, FL], feet[:, RR], atol=1e-7)
    # FR and FL are not in step: half a period apart.
    assert np.max(np.abs(feet[:, FR] - feet[:, FL])) > 0.02
    half = N_GRID // 2
    np.testing.assert_allclose(feet[half:, FR], feet[:-half, FL], atol=1e-5)


def test_trot_joint_targets_of_diagonal_pairs_identical():
    params = P.GaitParams.from_gait("trot", step_time=STEP_TIME)
    q = np.asarray(_joints(params, _grid(periods=2)))
    assert q.shape == (2 * N_GRID, 4, 2) and np.all(np.isfinite(q))
    np.testing.assert_allclose(q[:, FR], q[:, RL], atol=1e-6)
    np.testing.assert_allclose(q[:, FL], q[:, RR], atol=1e-6)
    assert np.max(np.abs(q[:, FR] - q[:, FL])) > 0.05


def test_trot_planner_class_matches_jax_planner():
    """The tutorial-compatible class and the JAX sine planner agree."""
    planner = P.TrotGaitPlanner(step_time=STEP_TIME)
    t = _grid(periods=2)[::37]
    feet = np.asarray(_feet(planner.params, t, "sine"))
    for i, ti in enumerate(t):
        for leg in range(4):
            np.testing.assert_allclose(feet[i, leg], planner.get_foot_target(leg, float(ti)),
                                       atol=1e-6)


# ----------------------------------------------------------------------------
# Gait diagrams of every named gait
# ----------------------------------------------------------------------------


def test_every_named_gait_is_checked():
    assert set(G.GAITS) == {"trot", "pace", "bound", "pronk", "walk", "gallop"}


@pytest.mark.parametrize("name", sorted(G.GAITS))
def test_stance_fraction_matches_duty(name):
    d = _diagram(name)
    np.testing.assert_allclose(d.mean(axis=0), G.GAITS[name].duty, atol=1.5 / N_GRID)


def test_trot_diagram():
    d = _diagram("trot")
    np.testing.assert_array_equal(d[:, FR], d[:, RL])
    np.testing.assert_array_equal(d[:, FL], d[:, RR])
    np.testing.assert_array_equal(d[:, FR], ~d[:, FL])  # duty .5: pairs complementary
    assert np.all(d.sum(axis=1) == 2)


def test_pace_diagram():
    d = _diagram("pace")
    np.testing.assert_array_equal(d[:, FR], d[:, RR])
    np.testing.assert_array_equal(d[:, FL], d[:, RL])
    np.testing.assert_array_equal(d[:, FR], ~d[:, FL])
    assert not np.array_equal(d[:, FR], d[:, RL])


def test_bound_diagram():
    d = _diagram("bound")
    np.testing.assert_array_equal(d[:, FR], d[:, FL])
    np.testing.assert_array_equal(d[:, RR], d[:, RL])
    assert not np.array_equal(d[:, FR], d[:, RR])
    # Rear pair = front pair half a period later.
    np.testing.assert_array_equal(np.roll(d[:, FR], N_GRID // 2), d[:, RR])
    td = _touchdowns(d)
    assert _circular_gap(td["FR"], td["RR"]) == N_GRID // 2


def test_pronk_diagram():
    d = _diagram("pronk")
    for leg in (FL, RR, RL):
        np.testing.assert_array_equal(d[:, FR], d[:, leg])
    assert d[:, FR].any() and not d[:, FR].all()


def test_walk_diagram():
    d = _diagram("walk")
    assert G.GAITS["walk"].duty == 0.75
    # Statically stable: exactly three feet down at every instant.
    np.testing.assert_array_equal(d.sum(axis=1), 3)
    td = _touchdowns(d)
    order = ["RL", "FL", "RR", "FR"]
    assert _same_cycle(_cyclic_order(td), order), td
    for a, b in zip(order, order[1:] + order[:1]):
        assert _circular_gap(td[a], td[b]) == N_GRID // 4, (a, b, td)


def test_gallop_diagram():
    d = _diagram("gallop")
    td = _touchdowns(d)
    assert _same_cycle(_cyclic_order(td), ["RR", "RL", "FR", "FL"]), td
    # The longest pause follows the fore pair (FL -> RR: the gathered suspension).
    gaps = {(a, b): _circular_gap(td[a], td[b])
            for a, b in [("RR", "RL"), ("RL", "FR"), ("FR", "FL"), ("FL", "RR")]}
    assert max(gaps, key=gaps.get) == ("FL", "RR"), gaps
    assert sum(gaps.values()) == N_GRID


def test_touchdown_at_phase_zero_larger_offset_earlier():
    """Touch-down happens at t/T = -offset (mod 1), the module's documented convention."""
    offsets = np.array([0.0, 0.1, 0.3, 0.6])
    d = np.asarray(_schedule(_grid(), STEP_TIME, jnp.asarray(offsets), 0.5))
    td = _touchdowns(d)
    for leg, name in enumerate(G.LEG_NAMES):
        expected = ((-offsets[leg]) % 1.0) * N_GRID
        assert abs(td[name] - expected) <= 1, (name, td[name], expected)


# ----------------------------------------------------------------------------
# Lookup and other duties
# ----------------------------------------------------------------------------


def test_unknown_gait_name():
    with pytest.raises(ValueError, match="canter") as info:
        G.get_gait("canter")
    for name in G.GAITS:
        assert name in str(info.value)
    with pytest.raises(ValueError, match="canter"):
        P.GaitParams.from_gait("canter")


@pytest.mark.parametrize("duty", [0.3, 0.8])
def test_other_duties(duty):
    offsets = jnp.asarray(G.GAITS["trot"].offsets)
    d = np.asarray(_schedule(_grid(), STEP_TIME, offsets, duty))
    np.testing.assert_allclose(d.mean(axis=0), duty, atol=1.5 / N_GRID)
    # The planner honours the duty too: sine-swing feet are lifted exactly in swing.
    params = P.GaitParams.create(step_time=STEP_TIME, duty=duty)
    feet = np.asarray(_feet(params, _grid(), "sine"))
    on_ground = np.abs(feet[..., 1] - 0.45) < 1e-6
    np.testing.assert_array_equal(on_ground, d)
