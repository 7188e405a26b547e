"""The seed demo, the `quad-jax` CLI, the plot functions and the benchmark's smoke run."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_jax.jobs import plots
from quad_jax.cli import main as cli_main
from quad_jax.jobs.demo import run_seed_demo

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DEMO_PNGS = ("foot_trajectories.png", "joint_angles.png", "gait_diagram.png")
# The tutorial's formulas at t = 1.25 s (its printed 0.121 / -0.892 are wrong).
LEG0 = (0.4510, -0.9021)
LEG1 = (0.6435, -1.2870)


def _is_png(path) -> bool:
    path = Path(path)
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG_MAGIC


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed_demo")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        result = run_seed_demo(out)
    return out, result, buf.getvalue()


def test_demo_writes_pngs_and_json(demo):
    out, result, _ = demo
    for name in DEMO_PNGS:
        assert _is_png(out / name), name
    record = json.loads((out / "demo.json").read_text())
    assert record["t_query"] == pytest.approx(1.25)
    assert record["angles"]["leg0"]["q1"] == pytest.approx(LEG0[0], abs=1e-4)
    assert record["params"]["step_length"] == pytest.approx(0.06)
    assert record["params"]["num_samples"] == 200
    assert set(result["files"]) == {"foot_trajectories", "joint_angles", "gait_diagram", "json"}


def test_demo_angles_match_the_tutorials_formulas(demo):
    _, result, printed = demo
    angles = np.asarray(result["angles_at_query"])
    assert angles.shape == (4, 2)
    np.testing.assert_allclose(angles[0], LEG0, atol=1e-4)
    np.testing.assert_allclose(angles[1], LEG1, atol=1e-4)
    # Trot: diagonal legs move together.
    np.testing.assert_allclose(angles[3], angles[0], atol=1e-6)
    np.testing.assert_allclose(angles[2], angles[1], atol=1e-6)
    assert "leg0: q1=0.451 rad, q2=-0.902 rad" in printed
    assert "leg1: q1=0.644 rad, q2=-1.287 rad" in printed
    assert result["q"].shape == (200, 4, 2) and result["feet"].shape == (200, 4, 2)
    assert result["contacts"].shape == (200, 4)
    assert np.all(np.isfinite(result["q"]))


def test_demo_reads_the_tutorial_config(tmp_path, capsys):
    result = run_seed_demo(tmp_path, config_path=ROOT / "configs" / "gait_config.yaml")
    np.testing.assert_allclose(result["angles_at_query"][0], LEG0, atol=1e-4)
    assert result["params"]["source"].endswith("gait_config.yaml")
    assert "leg0: q1=0.451 rad" in capsys.readouterr().out


def test_cli_demo(tmp_path, capsys):
    assert cli_main(["demo", "--out", str(tmp_path)]) == 0
    for name in DEMO_PNGS:
        assert _is_png(tmp_path / name), name
    assert "leg1: q1=0.644 rad, q2=-1.287 rad" in capsys.readouterr().out


def test_cli_bad_config_exits_2_naming_the_field(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("leg: {l1: 0.25, l2: 0.25}\ngait: {step_time: -1.0}\n")
    assert cli_main(["demo", "--out", str(tmp_path / "out"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "gait.step_time" in err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "foot_trajectories.png").exists()


def test_cli_help_and_usage_errors(capsys):
    assert cli_main(["--help"]) == 0
    assert "demo" in capsys.readouterr().out
    assert cli_main([]) == 2
    assert cli_main(["no-such-command"]) == 2


def test_cli_import_is_light():
    code = "import sys, quad_jax.cli; print('jax' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(ROOT)})
    assert out.stdout.split() == ["False", "False"]


# --- plot functions ---------------------------------------------------------


def _tiny_series(n=20):
    t = np.linspace(0.0, 1.0, n)
    phase = (t[:, None] + np.array([0.0, 0.5, 0.5, 0.0])) % 1.0
    feet = np.stack([0.03 * np.cos(2 * np.pi * phase), 0.45 - 0.02 * np.sin(np.pi * phase)], -1)
    q = np.stack([np.sin(2 * np.pi * phase), -1.0 + 0.1 * phase], -1)
    return t, feet, q, phase < 0.5


def test_plot_foot_trajectories(tmp_path):
    t, feet, q, _ = _tiny_series()
    path = plots.plot_foot_trajectories(t, feet, tmp_path / "a" / "feet.png", joint_angles=q)
    assert _is_png(path)
    assert _is_png(plots.plot_foot_trajectories(t, feet, tmp_path / "plain.png", title="x"))
    with pytest.raises(ValueError, match="feet must have shape"):
        plots.plot_foot_trajectories(t, feet[..., :1], tmp_path / "bad.png")


def test_plot_joint_angles(tmp_path):
    t, _, q, _ = _tiny_series()
    assert _is_png(plots.plot_joint_angles(t, q, tmp_path / "q.png"))
    q3 = np.concatenate([q, q[..., :1]], axis=-1)
    assert _is_png(plots.plot_joint_angles(t, q3, tmp_path / "q3.png",
                                           joint_names=["abd", "hip", "knee"]))
    with pytest.raises(ValueError, match="joint names"):
        plots.plot_joint_angles(t, q, tmp_path / "bad.png", joint_names=["only one"])


def test_plot_gait_diagram(tmp_path):
    t, _, _, contacts = _tiny_series()
    assert _is_png(plots.plot_gait_diagram(t, contacts, tmp_path / "gait.png"))
    # Simulated contacts as forces, against the planned pattern.
    forces = np.where(np.roll(contacts, 1, axis=0), 30.0, 0.0)
    assert _is_png(plots.plot_gait_diagram(t, forces, tmp_path / "sim.png", reference=contacts,
                                           title="simulated vs planned"))
    starts, stops = plots._runs(np.array([True, True, False, True]))
    assert starts.tolist() == [0, 3] and stops.tolist() == [2, 4]
    with pytest.raises(ValueError, match="samples"):
        plots.plot_gait_diagram(t[:-1], contacts, tmp_path / "bad.png")


def test_plot_swing_curves(tmp_path):
    s = np.linspace(0.0, 1.0, 30)
    before = np.stack([-0.03 + 0.06 * s, 0.45 - 0.05 * np.sin(np.pi * s)], -1)
    after = np.stack([-0.03 + 0.06 * s, 0.45 - 0.04 * np.sin(np.pi * s) ** 2], -1)
    ctrl = np.array([[-0.03, 0.45], [-0.04, 0.42], [0.04, 0.42], [0.03, 0.45]])
    path = plots.plot_swing_curves({"before": before, "after": after}, tmp_path / "swing.png",
                                   control_points={"after": ctrl}, ground_z=0.45)
    assert _is_png(path)
    with pytest.raises(ValueError):
        plots.plot_swing_curves({}, tmp_path / "empty.png")


# --- benchmark smoke run ----------------------------------------------------


def test_bench_kinematics_quick(tmp_path, capsys, load_experiment):
    bench = load_experiment("bench_kinematics")
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--out", str(out)]) == 0
    assert out.with_suffix(".md").is_file()  # the markdown report next to the JSON
    record = json.loads(out.read_text())
    assert {"machine", "settings", "ik", "planner_ik", "targets", "investigation"} <= set(record)
    for key in ("cpu_count", "jax_version", "backend", "dtypes"):
        assert key in record["machine"]
    ik_rows = record["ik"]["rows"]
    assert set(ik_rows) == {"tutorial loop (numpy scalar)", "numpy vectorised",
                            "quad_jax jit+vmap float32", "quad_jax jit+vmap float64"}
    for row in ik_rows.values():
        assert {"run_s", "compile_s", "throughput_per_s", "ratio_vs_numpy"} <= set(row)
    assert ik_rows["quad_jax jit+vmap float32"]["compile_s"] > 0
    assert ik_rows["quad_jax jit+vmap float64"]["max_abs_diff_vs_numpy"] < 1e-9
    pl_rows = record["planner_ik"]["rows"]
    for name in (bench.PLANNER_MAIN, bench.PLANNER_PER_TIME):  # both layouts, same values
        assert name in pl_rows
        assert pl_rows[name]["max_abs_diff_vs_loop"] < 1e-4
    assert pl_rows[bench.PLANNER_PER_TIME]["max_abs_diff_vs_series"] < 1e-6
    assert all("sets_per_s" in r and "ratio_vs_loop" in r for r in pl_rows.values())
    for target in record["targets"].values():
        assert isinstance(target["met"], bool)
    assert "Targets:" in capsys.readouterr().out
