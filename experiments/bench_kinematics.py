"""Benchmark: IK and planner+IK throughput of quad_jax against the tutorial's NumPy code.

    PYTHONPATH=. python experiments/bench_kinematics.py [--out results] [--quick]
        # writes results/bench_kinematics.json and .md

Everything is measured in ONE run on the SAME inputs; each timing is the median
of several repeats, JAX calls end with ``block_until_ready``, the first
(compiling) call of every jitted function is reported separately, and each
group of implementations is timed interleaved (round-robin).

quad_jax's IK (``kinematics._planar_ik``) uses :func:`quad_jax.gait.fastmath.atan2`
(a polynomial atan2 built from jnp arithmetic, which XLA:CPU vectorises, where
``jnp.arctan2`` is one scalar libm call per element) and ONE fused atan2 for
the hip angle, ``q1 = atan2(x d - z c, z d + x c)`` with ``c = l2 sin q2``,
``d = l1 + l2 cos q2``. The "quad_jax" rows below measure the library as it is.
The "previous IK" baseline rows reproduce the formulation the library used
before that change (three ``jnp.arctan2`` calls: one for q2 and two for
``q1 = atan2(x, z) - atan2(c, d)``), timed in the same interleaved group, so
the speed-up of the change is measured in the same run.

1. IK throughput (targets/s) on N random reachable targets:
   (a) the tutorial's scalar ``inverse_kinematics`` in a Python loop (timed on a
       subset and scaled), (b) the same formulas vectorised in NumPy float64,
   (c) ``jax.jit(jax.vmap(quad_jax.gait.kinematics.inverse_kinematics))`` float32,
   (d) the same in float64; plus the previous-IK baseline in float32/float64.
   Accuracy: max |q - q_numpy| of (c)/(d) on the same targets (float32 also
   against NumPy on the float32-rounded targets, which isolates the IK's own
   round-off from that of rounding the inputs).
2. Planner+IK throughput (parameter sets/s): 4096 parameter sets x 200 times x
   4 legs against the tutorial's ``TrotGaitPlanner`` + IK loop over time and
   legs, in both of the library's layouts: ``jit(vmap(joint_target_series))``
   (per-leg time series, time last, as the tutorial's loop collects them: the
   target row) and ``jit(vmap(vmap(joint_targets)))`` (time before legs); plus
   ``joint_targets`` with the previous IK patched in (baseline). The layouts fuse
   differently on XLA:CPU: time-last lets the whole planner + IK run as one loop
   vectorised along time.
3. Per-op cost of ``jnp.arctan2`` (XLA:CPU) vs ``fastmath.atan2`` vs NumPy's
   ``arctan2``, with max ulp error, and a gradient check: Jacobians of the
   library's IK vs the previous formulation.

Targets (from the issue): jit+vmap IK >= 2x NumPy vectorised; planner+IK >=
1000x the tutorial loop per parameter set.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import sys
import time
from pathlib import Path
from typing import Callable
from unittest import mock

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run without installing
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_harness as bh  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from quad_jax.gait import fastmath, kinematics  # noqa: E402
from quad_jax.gait.planner import (  # noqa: E402
    GaitParams, LegGeometry, joint_target_series, joint_targets)

L1 = L2 = 0.25
IK_TARGET_RATIO = 2.0
PLANNER_TARGET_RATIO = 1000.0


# ---------------------------------------------------------------------------
# The tutorial's code, reimplemented verbatim (NumPy on Python floats).
# ---------------------------------------------------------------------------


def tutorial_inverse_kinematics(x: float, z: float, l1: float = 0.25, l2: float = 0.25):
    """The tutorial's ``leg_kinematics.inverse_kinematics``."""
    r = np.hypot(x, z)
    if r > l1 + l2 or r < abs(l1 - l2):
        raise ValueError("target outside the workspace")
    cos_q2 = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    cos_q2 = np.clip(cos_q2, -1.0, 1.0)
    q2 = -np.arccos(cos_q2)
    sin_q2 = np.sin(q2)
    q1 = np.arctan2(x, z) - np.arctan2(l2 * sin_q2, l1 + l2 * cos_q2)
    return np.array([q1, q2])


class TutorialTrotGaitPlanner:
    """The tutorial's ``gait_planner.TrotGaitPlanner``."""

    def __init__(self, step_time=1.0, step_length=0.06, step_height=0.05, z_base=0.45):
        self.step_time = step_time
        self.step_length = step_length
        self.step_height = step_height
        self.z_base = z_base
        self.phase_offset = np.array([0.0, 0.5, 0.5, 0.0])

    def get_phase(self, leg_id, t):
        phase = (t / self.step_time + self.phase_offset[leg_id]) % 1.0
        return float(phase)

    def stance_foot_position(self, phase):
        s = phase * 2.0
        x = self.step_length / 2.0 - self.step_length * s
        z = self.z_base
        return x, z

    def swing_foot_position(self, phase):
        s = (phase - 0.5) * 2.0
        x = -self.step_length / 2.0 + self.step_length * s
        z = self.z_base - self.step_height * np.sin(np.pi * s)
        return x, z

    def get_foot_target(self, leg_id, t):
        phase = self.get_phase(leg_id, t)
        if phase < 0.5:
            return self.stance_foot_position(phase)
        return self.swing_foot_position(phase)


def tutorial_loop(planner: TutorialTrotGaitPlanner, t_list) -> np.ndarray:
    """The tutorial's ``plot_demo.py`` loop over time and legs: joint angles ``(T, 4, 2)``."""
    joint_angles = {leg_id: [] for leg_id in range(4)}
    for t in t_list:
        for leg_id in range(4):
            x, z = planner.get_foot_target(leg_id, t)
            joint_angles[leg_id].append(tutorial_inverse_kinematics(x, z))
    return np.stack([np.asarray(joint_angles[i]) for i in range(4)], axis=1)


def numpy_inverse_kinematics(x, z, l1=L1, l2=L2):
    """The tutorial's IK formulas on arrays (NumPy vectorised): ``(N, 2)``."""
    r = np.hypot(x, z)
    if np.any((r > l1 + l2) | (r < abs(l1 - l2))):
        raise ValueError("target outside the workspace")
    cos_q2 = np.clip((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    q2 = -np.arccos(cos_q2)
    sin_q2 = np.sin(q2)
    q1 = np.arctan2(x, z) - np.arctan2(l2 * sin_q2, l1 + l2 * cos_q2)
    return np.stack([q1, q2], axis=-1)


# ---------------------------------------------------------------------------
# The previous library IK (baseline), rebuilt with a choice of atan2 and q1 form.
# ---------------------------------------------------------------------------


def make_planar_ik(atan2=jnp.arctan2, fused_q1: bool = False):
    """A drop-in for ``kinematics._planar_ik`` with a given atan2 and q1 form.

    ``make_planar_ik(fastmath.atan2, True)`` is the library's current IK (checked
    in :func:`bench_ik`); ``make_planar_ik(jnp.arctan2, False)`` is the previous
    one: three XLA atan2 calls and ``q1 = atan2(x, z) - atan2(c, d)``. The fused
    form uses ``atan2(a, b) - atan2(c, d) = atan2(a d - b c, b d + a c)``, equal
    to the two-atan2 form modulo 2 pi (they differ only where ``|q1| > pi``,
    i.e. feet above the hip; the benchmark's targets are below it).
    """

    def planar_ik(x, z, l1, l2, pitch_axis, knee_sign=-1, nan_if_unreachable=True):
        x = -pitch_axis * x
        r2 = x * x + z * z
        cos_q2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        reachable = kinematics.is_reachable(x, z, l1, l2)
        cos_q2 = jnp.clip(cos_q2, -1.0, 1.0)
        sin_q2 = knee_sign * kinematics.safe_sqrt(1.0 - cos_q2 * cos_q2)
        q2 = atan2(sin_q2, cos_q2)
        c, d = l2 * sin_q2, l1 + l2 * cos_q2
        if fused_q1:
            q1 = atan2(x * d - z * c, z * d + x * c)
        else:
            q1 = atan2(x, z) - atan2(c, d)
        q = jnp.stack([q1, q2])
        return jnp.where(reachable, q, jnp.nan) if nan_if_unreachable else q

    return planar_ik


previous_planar_ik = make_planar_ik(jnp.arctan2, fused_q1=False)
current_planar_ik_replica = make_planar_ik(fastmath.atan2, fused_q1=True)
# Row label of the baseline (the previous library IK).
PREVIOUS_IK = "previous IK (3x jnp.arctan2)"

# Accuracy required of the library's IK against the tutorial's NumPy IK.
IK_TOL = {"float32": 2e-6, "float64": 1e-12}


# ---------------------------------------------------------------------------
# Timing: every group of implementations is timed INTERLEAVED (round-robin),
# so that load from other processes affects all of them alike.
# ---------------------------------------------------------------------------


@dataclasses.dataclass
class Case:
    """One implementation to time: ``fn(*args)`` processes ``n`` items."""

    name: str
    fn: Callable
    args: tuple
    n: int
    dtype: str
    jitted: bool = True
    enable_x64: bool = False
    repeats: int | None = None  # default: the group's
    trace_context: Callable | None = None  # active during the first (tracing) call


def x64(enabled: bool):
    """64-bit mode as a context manager (``jax.experimental.enable_x64`` where it exists)."""
    if not enabled:
        return contextlib.nullcontext()
    legacy = getattr(jax.experimental, "enable_x64", None)
    return legacy() if legacy is not None else jax.enable_x64(True)


def run_cases(cases, repeats: int):
    """First call of each case (compile), then ``repeats`` interleaved rounds.

    Returns:
      ``(outputs, rows)``: NumPy outputs and per-case timing rows with
      ``compile_s`` (first call: trace + compile + one run; None for NumPy),
      ``run_s`` (median of the later calls) and ``run_s_all``.
    """
    outputs, rows = {}, {}
    for c in cases:
        ctx = c.trace_context() if c.trace_context is not None else contextlib.nullcontext()
        with x64(c.enable_x64), ctx:
            t0 = time.perf_counter()
            out = jax.block_until_ready(c.fn(*c.args))
            first = time.perf_counter() - t0
        outputs[c.name] = np.asarray(out)
        rows[c.name] = {"dtype": c.dtype, "n": c.n, "first_call_s": first,
                        "compile_s": first if c.jitted else None, "run_s_all": []}
    for r in range(max([repeats] + [c.repeats or 0 for c in cases])):
        for c in cases:
            if r >= (c.repeats or repeats):
                continue
            with x64(c.enable_x64):
                wall, _ = bh.time_call(lambda: jax.block_until_ready(c.fn(*c.args)), 0.0)
                rows[c.name]["run_s_all"].append(wall)
    for row in rows.values():
        row["run_s"] = bh.median(row["run_s_all"])
        row["repeats"] = len(row["run_s_all"])
    return outputs, rows


def _max_abs_diff(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))))


# The harness's machine keys under this benchmark's own (older) names.
MACHINE_NAMES = {"jax": "jax_version", "jaxlib": "jaxlib_version", "numpy": "numpy_version",
                 "jax_platform": "backend", "loadavg_start": "load_average_at_start",
                 "loadavg_end": "load_average_at_end"}


def machine_info() -> dict:
    info = bh.machine_info(MACHINE_NAMES)
    info["dtypes"] = {"tutorial_loop": "float64", "numpy_vectorised": "float64",
                      "quad_jax_ik": ["float32", "float64"],
                      "previous_ik": ["float32", "float64"], "planner": "float32"}
    return info


# ---------------------------------------------------------------------------
# 1. IK throughput (library as is + the previous IK, in one interleaved group).
# ---------------------------------------------------------------------------


def random_targets(n: int, seed: int = 0):
    """Reachable targets in the lower half plane: r in [0.02, 0.495] m, |angle| <= 90 deg."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.02, 0.495, n)
    theta = rng.uniform(-np.pi / 2, np.pi / 2, n)
    return r * np.sin(theta), r * np.cos(theta)


IK_MAIN = ("tutorial loop (numpy scalar)", "numpy vectorised",
           "quad_jax jit+vmap float32", "quad_jax jit+vmap float64")
DTYPES = (("float32", False), ("float64", True))


def _vmapped(planar_ik):
    """``jit(vmap(.))`` of a ``_planar_ik``-like function with the tutorial's geometry."""
    return jax.jit(jax.vmap(lambda a, b: planar_ik(a, b, L1, L2, -1)))


def bench_ik(n: int, loop_n: int, repeats: int, loop_repeats: int) -> dict:
    x, z = random_targets(n)
    xs, zs = x[:loop_n].tolist(), z[:loop_n].tolist()

    def loop():
        return np.asarray([tutorial_inverse_kinematics(a, b) for a, b in zip(xs, zs)])

    cases = [
        Case(IK_MAIN[0], loop, (), loop_n, "float64", jitted=False, repeats=loop_repeats),
        Case(IK_MAIN[1], numpy_inverse_kinematics, (x, z), n, "float64", jitted=False),
    ]
    inputs = {}
    for dtype, enabled in DTYPES:
        with x64(enabled):
            inputs[dtype] = (jnp.asarray(x, dtype=dtype), jnp.asarray(z, dtype=dtype))
        cases.append(Case(f"quad_jax jit+vmap {dtype}",
                          jax.jit(jax.vmap(kinematics.inverse_kinematics)), inputs[dtype], n,
                          dtype, enable_x64=enabled))
        cases.append(Case(f"{PREVIOUS_IK} {dtype}", _vmapped(previous_planar_ik), inputs[dtype],
                          n, dtype, enable_x64=enabled))

    outputs, rows = run_cases(cases, repeats)
    base = rows[IK_MAIN[1]]["n"] / rows[IK_MAIN[1]]["run_s"]
    q_np = outputs[IK_MAIN[1]]
    for name, row in rows.items():
        row["throughput_per_s"] = row["n"] / row["run_s"]
        row["ratio_vs_numpy"] = row["throughput_per_s"] / base
        row["max_abs_diff_vs_numpy"] = _max_abs_diff(outputs[name], q_np[: row["n"]])

    speedup, accuracy, baseline = {}, {}, {}
    for dtype, enabled in DTYPES:
        lib, prev = rows[f"quad_jax jit+vmap {dtype}"], rows[f"{PREVIOUS_IK} {dtype}"]
        prev["max_abs_diff_vs_quad_jax"] = _max_abs_diff(outputs[f"{PREVIOUS_IK} {dtype}"],
                                                         outputs[f"quad_jax jit+vmap {dtype}"])
        baseline[f"{PREVIOUS_IK} {dtype}"] = prev
        speedup[dtype] = prev["run_s"] / lib["run_s"]
        # NumPy on the targets rounded to this dtype: the IK's own round-off only.
        x_r, z_r = (np.asarray(v, dtype=np.float64) for v in inputs[dtype])
        with x64(enabled):  # the replica checks that the baseline differs only in atan2/q1
            replica = np.asarray(_vmapped(current_planar_ik_replica)(*inputs[dtype]))
        accuracy[dtype] = {
            "tolerance": IK_TOL[dtype],
            "max_abs_diff_vs_numpy": lib["max_abs_diff_vs_numpy"],
            "max_abs_diff_vs_numpy_on_rounded_targets": _max_abs_diff(
                outputs[f"quad_jax jit+vmap {dtype}"], numpy_inverse_kinematics(x_r, z_r)),
            "previous_ik_max_abs_diff_vs_numpy": prev["max_abs_diff_vs_numpy"],
            "max_abs_diff_vs_replica_of_library_ik": _max_abs_diff(
                outputs[f"quad_jax jit+vmap {dtype}"], replica),
            "all_finite": bool(np.all(np.isfinite(outputs[f"quad_jax jit+vmap {dtype}"]))),
        }
        accuracy[dtype]["ok"] = bool(accuracy[dtype]["all_finite"]
                                     and lib["max_abs_diff_vs_numpy"] <= IK_TOL[dtype])
    main_rows = {k: rows[k] for k in IK_MAIN}
    return {"rows": main_rows, "previous_ik": baseline, "speedup_vs_previous_ik": speedup,
            "accuracy": accuracy, "targets": (x, z)}


# ---------------------------------------------------------------------------
# 2. Planner + IK throughput (+ the planner with the previous IK patched in).
# ---------------------------------------------------------------------------


def random_gait_batch(num_sets: int, seed: int = 1):
    """Random tutorial-style trot parameter sets (duty 0.5, offsets [0, .5, .5, 0])."""
    rng = np.random.default_rng(seed)
    values = {
        "step_time": rng.uniform(0.6, 1.4, num_sets),
        "step_length": rng.uniform(0.02, 0.10, num_sets),
        "step_height": rng.uniform(0.02, 0.08, num_sets),
        "z_base": rng.uniform(0.38, 0.46, num_sets),
    }
    base = GaitParams.create()
    batch = jax.tree.map(lambda leaf: jnp.broadcast_to(leaf, (num_sets,) + leaf.shape), base)
    batch = batch._replace(**{k: jnp.asarray(v, dtype=base.step_time.dtype)
                              for k, v in values.items()})
    return batch, values


def planner_fn(swing_type: str):
    """``jit(vmap(vmap(joint_targets, (None, 0)), (0, None)))``: (sets, times, 4, 2)."""
    single = functools.partial(joint_targets, geometry=LegGeometry(), swing_type=swing_type)
    return jax.jit(jax.vmap(jax.vmap(single, (None, 0)), (0, None)))


def series_fn(swing_type: str):
    """``jit(vmap(joint_target_series, (0, None)))``: (sets, 4, 2, times)."""
    single = functools.partial(joint_target_series, geometry=LegGeometry(),
                               swing_type=swing_type)
    return jax.jit(jax.vmap(single, (0, None)))


PLANNER_LOOP = "tutorial loop (python, numpy scalar)"
PLANNER_MAIN = "quad_jax vmap(joint_target_series) (sine swing)"
PLANNER_PER_TIME = "quad_jax jit+vmap+vmap joint_targets (sine swing)"
PLANNER_PREVIOUS = f"joint_targets, sine swing, {PREVIOUS_IK}"
# Rows whose output is laid out (sets, 4 legs, 2 joints, times) instead of (sets, times, 4, 2).
SERIES_ROWS = (PLANNER_MAIN, "quad_jax vmap(joint_target_series) (bezier swing)")


def bench_planner(num_sets: int, loop_sets: int, repeats: int, loop_repeats: int) -> dict:
    t_np = np.arange(0.0, 2.0, 0.01)  # the tutorial's 200 samples
    t = jnp.asarray(t_np, dtype=jnp.float32)
    batch, values = random_gait_batch(num_sets)
    keys = ("step_time", "step_length", "step_height", "z_base")

    def loop():
        out = []
        for k in range(loop_sets):
            planner = TutorialTrotGaitPlanner(*(float(values[key][k]) for key in keys))
            out.append(tutorial_loop(planner, t_np))
        return np.stack(out)

    # The previous IK is patched in while the baseline planner is traced.
    patch = functools.partial(mock.patch.object, kinematics, "_planar_ik", previous_planar_ik)
    cases = [
        Case(PLANNER_LOOP, loop, (), loop_sets, "float64", jitted=False, repeats=loop_repeats),
        Case(PLANNER_MAIN, series_fn("sine"), (batch, t), num_sets, "float32"),
        Case(SERIES_ROWS[1], series_fn("bezier"), (batch, t), num_sets, "float32"),
        Case(PLANNER_PER_TIME, planner_fn("sine"), (batch, t), num_sets, "float32"),
        Case("quad_jax jit+vmap+vmap joint_targets (bezier swing)", planner_fn("bezier"),
             (batch, t), num_sets, "float32"),
        Case(PLANNER_PREVIOUS, planner_fn("sine"), (batch, t), num_sets, "float32",
             trace_context=patch),
    ]

    outputs, rows = run_cases(cases, repeats)
    for name in SERIES_ROWS:  # compare in the per-time layout
        outputs[name] = np.moveaxis(outputs[name], -1, 1)
    base = rows[PLANNER_LOOP]["n"] / rows[PLANNER_LOOP]["run_s"]
    for name, row in rows.items():
        row["n_sets"] = row["n"]
        row["samples"] = row["n"] * len(t_np) * 4
        row["sets_per_s"] = row["n"] / row["run_s"]
        row["ratio_vs_loop"] = row["sets_per_s"] / base
    for name in (PLANNER_MAIN, PLANNER_PER_TIME, PLANNER_PREVIOUS):
        rows[name]["max_abs_diff_vs_loop"] = _max_abs_diff(outputs[name][:loop_sets],
                                                           outputs[PLANNER_LOOP])
    for name in rows:
        rows[name]["layout"] = ("(sets, 4, 2, times)" if name in SERIES_ROWS
                                else "(sets, times, 4, 2)")
    rows[PLANNER_PER_TIME]["max_abs_diff_vs_series"] = _max_abs_diff(
        outputs[PLANNER_PER_TIME], outputs[PLANNER_MAIN])
    rows[PLANNER_PREVIOUS]["max_abs_diff_vs_quad_jax"] = _max_abs_diff(
        outputs[PLANNER_PREVIOUS], outputs[PLANNER_PER_TIME])
    main_rows = {k: v for k, v in rows.items() if k != PLANNER_PREVIOUS}
    return {"rows": main_rows, "previous_ik": {PLANNER_PREVIOUS: rows[PLANNER_PREVIOUS]},
            "speedup_vs_previous_ik": (rows[PLANNER_PREVIOUS]["run_s"]
                                       / rows[PLANNER_PER_TIME]["run_s"]),
            "num_times": len(t_np), "num_legs": 4}


# ---------------------------------------------------------------------------
# 3. Per-op cost of atan2 on XLA:CPU vs NumPy, and gradients.
# ---------------------------------------------------------------------------


OPS = {
    "jnp.arctan2 (XLA)": jnp.arctan2,
    "fastmath.atan2": fastmath.atan2,
}


def bench_ops(x, z, repeats: int) -> dict:
    cases, refs = [], {}
    for dtype, enabled in DTYPES:
        xn, zn = x.astype(dtype), z.astype(dtype)
        refs[dtype] = np.arctan2(xn.astype(np.float64), zn.astype(np.float64))
        cases.append(Case(f"numpy arctan2 {dtype}", np.arctan2, (xn, zn), len(x), dtype,
                          jitted=False))
        with x64(enabled):
            xj, zj = jnp.asarray(xn), jnp.asarray(zn)
        for name, fn in OPS.items():
            cases.append(Case(f"{name} {dtype}", jax.jit(fn), (xj, zj), len(x), dtype,
                              enable_x64=enabled))
    outputs, rows = run_cases(cases, repeats)
    for name, row in rows.items():
        row["ns_per_element"] = row["run_s"] / row["n"] * 1e9
        # Error against atan2 in float64 of the same (rounded) inputs, in ulp of the dtype;
        # 0.5 ulp of that is the rounding of the result itself. For float64 the reference
        # is NumPy's own float64 atan2.
        ref = refs[row["dtype"]]
        err = np.abs(outputs[name].astype(np.float64) - ref)
        ulp = np.spacing(np.abs(ref).astype(row["dtype"])).astype(np.float64)
        row["max_abs_err"] = float(err.max())
        row["max_ulp_err"] = float(np.max(err / ulp))
    return rows


GRAD_POINTS = ((0.0, 0.45), (0.03, 0.40), (-0.1, 0.3), (0.2, 0.1), (0.0, 0.4999))


def grad_check() -> dict:
    """Jacobians d(q1, q2)/d(x, z) of the library's IK vs the previous formulation."""
    out = {"points": [list(p) for p in GRAD_POINTS]}
    for dtype, enabled in DTYPES:
        with x64(enabled):
            lib = jax.jacfwd(lambda p: kinematics.inverse_kinematics(p[0], p[1]))
            prev = jax.jacfwd(lambda p: previous_planar_ik(p[0], p[1], L1, L2, -1))
            diffs, finite = [], True
            for p in GRAD_POINTS:
                pj = jnp.asarray(p, dtype=dtype)
                j_lib, j_prev = np.asarray(lib(pj)), np.asarray(prev(pj))
                finite &= bool(np.all(np.isfinite(j_lib)))
                diffs.append(_max_abs_diff(j_lib, j_prev))
        out[dtype] = {"max_abs_jacobian_diff_vs_previous_ik": max(diffs), "all_finite": finite}
    return out


# ---------------------------------------------------------------------------
# Report.
# ---------------------------------------------------------------------------


def _fmt_s(v):
    return "-" if v is None else f"{v:.3f}"


def _table(title, rows, rate_key, rate_unit, ratio_key, ratio_name, extra_key=None,
           extra_name="", baseline=None) -> str:
    """One markdown table; ``baseline`` rows (if any) come last, marked "baseline"."""
    head = ["implementation", "dtype", "n", "compile s", "run ms", rate_unit, ratio_name]
    head += [extra_name] if extra_key else []
    lines = []
    for name, r in {**rows, **{f"baseline: {k}": v for k, v in (baseline or {}).items()}}.items():
        line = [name, r["dtype"], r["n"], _fmt_s(r["compile_s"]), f"{1e3 * r['run_s']:.2f}",
                f"{r[rate_key]:.4g}", f"{r[ratio_key]:.2f}x"]
        if extra_key:
            v = r.get(extra_key)
            line.append(f"{v:.1e}" if v is not None else "-")
        lines.append(line)
    return f"{title}\n\n{bh.markdown_table(head, lines)}"


def _jsonable(obj):
    """JSON-able copy (drops arrays and tuples of arrays)."""
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if not isinstance(v, (np.ndarray, tuple))}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def evaluate_targets(ik: dict, pl: dict) -> dict:
    ik_ratio = ik["rows"]["quad_jax jit+vmap float32"]["ratio_vs_numpy"]
    ik_ratio64 = ik["rows"]["quad_jax jit+vmap float64"]["ratio_vs_numpy"]
    pl_ratio = pl["rows"][PLANNER_MAIN]["ratio_vs_loop"]
    pl_ratio_per_time = pl["rows"][PLANNER_PER_TIME]["ratio_vs_loop"]
    return {
        "ik_jit_vmap_vs_numpy": {"required": IK_TARGET_RATIO, "measured_float32": ik_ratio,
                                 "measured_float64": ik_ratio64,
                                 "met": bool(ik_ratio >= IK_TARGET_RATIO),
                                 "met_float64": bool(ik_ratio64 >= IK_TARGET_RATIO)},
        "planner_ik_vs_tutorial_loop": {
            "required": PLANNER_TARGET_RATIO, "measured": pl_ratio, "row": PLANNER_MAIN,
            "met": bool(pl_ratio >= PLANNER_TARGET_RATIO),
            "measured_joint_targets_layout": pl_ratio_per_time,
            "met_joint_targets_layout": bool(pl_ratio_per_time >= PLANNER_TARGET_RATIO)},
    }


QUICK = dict(ik_n=10_000, ik_loop_n=1_000, planner_sets=32, planner_loop_sets=1, repeats=3,
             loop_repeats=1)
FULL = dict(ik_n=1_000_000, ik_loop_n=20_000, planner_sets=4096, planner_loop_sets=5,
            repeats=7, loop_repeats=3)


def run(args) -> dict:
    settings = dict(QUICK if args.quick else FULL)
    settings["quick"] = args.quick
    settings["library_ik"] = "fastmath.atan2 x2, fused one-atan2 q1"
    settings["previous_ik"] = "jnp.arctan2 x3, q1 = atan2(x, z) - atan2(c, d)"
    settings["timing"] = ("first call reported as compile_s; run_s = median of `repeats` later "
                          "calls, interleaved round-robin across the implementations of a group")
    machine = machine_info()
    print(f"machine: {machine['cpu_model']} ({machine['cpu_count']} CPUs, load "
          f"{machine['load_average_at_start']}), jax {machine['jax_version']} on "
          f"{machine['backend']}, numpy {machine['numpy_version']}")
    print(f"settings: { {k: v for k, v in settings.items() if k != 'timing'} }", flush=True)
    ik = bench_ik(settings["ik_n"], settings["ik_loop_n"], settings["repeats"],
                  settings["loop_repeats"])
    pl = bench_planner(settings["planner_sets"], settings["planner_loop_sets"],
                       settings["repeats"], settings["loop_repeats"])
    x, z = ik["targets"]
    ops = bench_ops(x, z, settings["repeats"])
    return {
        "machine": machine,
        "settings": settings,
        "ik": _jsonable({k: v for k, v in ik.items() if k != "targets"}),
        "planner_ik": _jsonable(pl),
        "targets": evaluate_targets(ik, pl),
        "investigation": _jsonable({"ops": ops, "gradients": grad_check()}),
    }


def report(record) -> list[str]:
    s, ik, pl = record["settings"], record["ik"], record["planner_ik"]
    sp = ik["speedup_vs_previous_ik"]
    acc = [f"- {dtype}: {a['max_abs_diff_vs_numpy']:.2e} (tolerance {a['tolerance']:.0e}; "
           f"{a['max_abs_diff_vs_numpy_on_rounded_targets']:.2e} vs NumPy on the "
           f"{dtype}-rounded targets; previous IK {a['previous_ik_max_abs_diff_vs_numpy']:.2e}"
           f"; vs this file's replica {a['max_abs_diff_vs_replica_of_library_ik']:.1e}) "
           f"-> {'OK' if a['ok'] else 'FAIL'}" for dtype, a in ik["accuracy"].items()]
    inv = record["investigation"]
    ops, grads = inv["ops"], inv["gradients"]
    ops_rows = [(name, r["dtype"], f"{1e3 * r['run_s']:.2f}", f"{r['ns_per_element']:.2f}",
                 f"{r['max_ulp_err']:.2f}") for name, r in ops.items()]
    return [
        _table(f"1. IK throughput: {s['ik_n']} random reachable targets (tutorial loop timed "
               f"on {s['ik_loop_n']} and scaled); baseline rows: the previous library IK "
               "(same group)", ik["rows"], "throughput_per_s", "targets/s", "ratio_vs_numpy",
               "vs numpy", "max_abs_diff_vs_numpy", "|dq| vs np", baseline=ik["previous_ik"]),
        f"Speed-up of the library IK over the previous IK: float32 {sp['float32']:.2f}x, "
        f"float64 {sp['float64']:.2f}x. Accuracy of the library IK vs the tutorial's NumPy "
        "IK (max |dq|, rad):\n\n" + "\n".join(acc),
        _table(f"2. Planner+IK throughput: parameter sets x {pl['num_times']} times x 4 legs "
               "(n = parameter sets per call); baseline row: the planner with the previous "
               "library IK (same group)", pl["rows"], "sets_per_s", "sets/s",
               "ratio_vs_loop", "vs loop", "max_abs_diff_vs_loop", "|dq| vs loop",
               baseline=pl["previous_ik"]),
        f"Speed-up of the planner+IK over the previous IK: {pl['speedup_vs_previous_ik']:.2f}x",
        "3. atan2 per op (XLA:CPU lowers jnp.arctan2 to a scalar libm call per element)\n\n"
        + bh.markdown_table((f"op, {next(iter(ops.values()))['n']} elements", "dtype", "run ms",
                             "ns/elem", "max ulp err"), ops_rows),
        "Jacobian d(q)/d(x, z) of the library IK vs the previous IK, max |diff| at "
        f"{len(GRAD_POINTS)} points: float32 "
        f"{grads['float32']['max_abs_jacobian_diff_vs_previous_ik']:.2e}, float64 "
        f"{grads['float64']['max_abs_jacobian_diff_vs_previous_ik']:.2e} (all finite: "
        f"{grads['float32']['all_finite'] and grads['float64']['all_finite']})",
        targets_text(record["targets"], s["quick"]),
    ]


def targets_text(targets: dict, quick: bool) -> str:
    met = lambda ok: "MET" if ok else "NOT MET"  # noqa: E731
    t_ik, t_pl = targets["ik_jit_vmap_vs_numpy"], targets["planner_ik_vs_tutorial_loop"]
    return "\n".join([
        "Targets:\n",
        f"- jit+vmap IK >= {IK_TARGET_RATIO:g}x numpy vectorised: float32 "
        f"{t_ik['measured_float32']:.2f}x -> {met(t_ik['met'])}; float64 "
        f"{t_ik['measured_float64']:.2f}x -> {met(t_ik['met_float64'])}",
        f"- planner+IK >= {PLANNER_TARGET_RATIO:g}x tutorial loop per parameter set: "
        f"joint_target_series (per-leg time series, the tutorial's layout) "
        f"{t_pl['measured']:.0f}x -> {met(t_pl['met'])}; vmap(vmap(joint_targets)) "
        f"{t_pl['measured_joint_targets_layout']:.0f}x -> "
        f"{met(t_pl['met_joint_targets_layout'])}"]
        + (["- (quick run: sizes too small for meaningful ratios)"] if quick else []))


def main(argv=None) -> int:
    return bh.bench_main(argv, name="bench_kinematics", doc=__doc__, run=run, report=report,
                         machine_names=MACHINE_NAMES, fast_quick=False)


if __name__ == "__main__":
    sys.exit(main())
