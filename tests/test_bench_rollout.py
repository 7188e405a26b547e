"""Smoke tests of the MJX benchmarks: each ``experiments/bench_*.py --quick`` runs and
writes its JSON and markdown report (bench_rollout, bench_compile, bench_gradient,
bench_closed_loop).

No speed assertions (timings on shared CI machines mean nothing); only that every
benchmark runs and reports the expected keys.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"


def run_quick(name: str, out: Path) -> dict:
    """``python experiments/NAME.py --quick --out OUT``; the JSON it wrote."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("XLA_FLAGS", None)
    proc = subprocess.run([sys.executable, str(EXPERIMENTS / f"{name}.py"), "--quick",
                           "--out", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert (out / f"{name}.json").is_file() and (out / f"{name}.md").is_file()
    res = json.loads((out / f"{name}.json").read_text())
    for key in ("config", "machine", "notes", "targets", "wall_s_total"):
        assert key in res, key
    for key in ("cpu_count", "cpu_model", "jax", "mujoco", "mujoco_mjx", "device_kind",
                "jax_platform", "loadavg_start", "loadavg_end"):
        assert key in res["machine"], key
    return res


@pytest.mark.slow
def test_bench_rollout_quick(tmp_path):
    res = run_quick("bench_rollout", tmp_path)
    assert (tmp_path / "bench_rollout.png").is_file()
    assert "physics" in res
    ph = res["physics"]
    batches = [str(b) for b in res["config"]["batches"]]
    assert batches == ["1", "16"]
    mjx_key = ph["mjx_key"]
    for meth in (mjx_key, "native_1t", "native_2t"):
        for b in batches:
            entry = ph["methods"][meth][b]
            assert len(entry["wall_s"]) == res["config"]["repeats"]
            assert entry["median_steps_per_s"] > 0
    # batch 1 cannot be split over 2 devices; 16 can
    assert "16" in ph["methods"]["mjx_sharded_2dev"]
    assert ph["ratios_vs_native_2t"]["native_2t"]["16"] == pytest.approx(1.0)
    # the library's XLA options (YNN fusions off) against XLA's choice, side by side
    for meth in (mjx_key, "mjx_sharded_2dev"):
        assert ph["ynn_off_speedup"][meth]["16"] > 0
    agree = ph["agreement"]
    # from a state with every foot clearly in contact MJX (float32) tracks native MuJoCo
    assert agree["lowered_1mm"]["max_abs_qpos_diff_at_check_step"] < 1e-2
    assert agree["max_abs_final_qpos_diff_sharded_vs_single_device"] < 1e-3
    for key in ("mjx_cpu_vs_native_2t_batch_ge_256", "mjx_sharded_2dev_vs_native_2t_batch_ge_256",
                "mjx_cpu_best_config_vs_native_2t"):
        assert "met" in res["targets"][key]


@pytest.mark.slow
@pytest.mark.heavy
def test_bench_compile_quick(tmp_path):
    res = run_quick("bench_compile", tmp_path)
    comp = res["compile"]
    assert comp["cold_total_s"] > 0 and comp["warm_total_s"] > 0
    for which in ("cold", "warm"):  # the same function with XLA's default emitters
        other = comp[which + "_xla_default_emitters"]["functions"][comp["headline_function"]]
        assert other["total_s"] > 0 and other["emitters"] == "default"
        assert comp[which]["functions"][comp["headline_function"]]["emitters"] == "library"
    for key in ("cold_compile_s", "warm_compile_s"):
        assert isinstance(res["targets"][key]["met"], bool)


@pytest.mark.slow
def test_bench_gradient_quick(tmp_path):
    res = run_quick("bench_gradient", tmp_path)
    g = res["grad"]
    assert g["ratio_per_step"] > 0
    assert g["value_and_grad_compile"]["grad_finite"]
    for name in ("forward", "value_and_grad"):
        assert len(g[name]["wall_s"]) == res["config"]["cl_repeats"]
    assert "met" in res["targets"]["value_and_grad_over_forward_per_step"]


@pytest.mark.slow
def test_bench_closed_loop_quick(tmp_path):
    res = run_quick("bench_closed_loop", tmp_path)
    assert (tmp_path / "bench_closed_loop.png").is_file()
    assert res["closed_loop"]["per_batch"]["1"]["median_steps_per_s"] > 0
