"""Smoke test of experiments/bench_rollout.py: ``--quick`` runs and writes its JSON.

No speed assertions (timings on shared CI machines mean nothing); only that every
section of the benchmark runs and reports the expected keys.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments" / "bench_rollout.py"


@pytest.mark.slow
def test_bench_rollout_quick(tmp_path):
    out = tmp_path / "bench.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("XLA_FLAGS", None)
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert out.is_file() and out.with_suffix(".png").is_file()
    res = json.loads(out.read_text())

    for key in ("config", "machine", "physics", "compile", "grad", "closed_loop", "targets"):
        assert key in res, key
    for key in ("cpu_count", "jax", "mujoco", "mujoco_mjx", "device_kind", "jax_platform"):
        assert key in res["machine"], key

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

    comp = res["compile"]
    assert comp["cold_total_s"] > 0 and comp["warm_total_s"] > 0
    for which in ("cold", "warm"):  # the same function with XLA's default emitters
        other = comp[which + "_xla_default_emitters"]["functions"][comp["headline_function"]]
        assert other["total_s"] > 0 and other["emitters"] == "default"
        assert comp[which]["functions"][comp["headline_function"]]["emitters"] == "library"
    assert res["closed_loop"]["per_batch"]["1"]["median_steps_per_s"] > 0
    assert "ratio_per_step" in res["grad"]

    for key in ("mjx_cpu_vs_native_2t_batch_ge_256", "mjx_sharded_2dev_vs_native_2t_batch_ge_256",
                "value_and_grad_over_forward_per_step", "cold_compile_s", "warm_compile_s"):
        assert key in res["targets"], key
        assert "met" in res["targets"][key]
