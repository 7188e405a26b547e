"""`simulate` / `replay` (quad_jax.jobs.simulate), their CLI wiring, rollout plots and video."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from quad_jax import cli
from quad_jax.gait import config as gait_config
from quad_jax.jobs import plots
from quad_jax.sim import render
from quad_jax.sim.rollout import METRIC_NAMES, RolloutLog

SECONDS = 1.0
STEPS = 250  # 1 s at 250 Hz
REQUIRED_KEYS = {"robot", "seconds", "gait", "max_torque_fraction", "mean_forward_velocity",
                 "distance", "cost_of_transport", "fell"}
PNGS = ("base_trajectory.png", "joint_tracking.png", "foot_heights.png", "gait_diagram.png")


def _png_ok(path):
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


@pytest.fixture(scope="module")
def gl_ok():
    return render.rendering_available()


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory):
    from quad_jax.jobs.simulate import simulate

    out = tmp_path_factory.mktemp("simulate_planar")
    # few, small frames: software GL (Mesa llvmpipe) takes ~0.1-0.5 s a frame
    result = simulate("planar", None, SECONDS, out, video=True, progress=False, fps=10,
                      video_size=(320, 240))
    return out, result


# ----------------------------------------------------------------------------- simulate


@pytest.mark.slow
def test_simulate_writes_metrics_log_and_plots(planar_run):
    out, result = planar_run
    metrics = json.loads((out / "metrics.json").read_text())
    assert REQUIRED_KEYS <= set(metrics) and set(METRIC_NAMES) <= set(metrics)
    assert metrics == result["metrics"]
    assert metrics["robot"] == "planar" and metrics["seconds"] == SECONDS
    # without --gait a built-in robot runs its shipped gait (tests/test_shipped_gaits.py)
    assert metrics["gait_source"] == "shipped gait of planar (quad_jax/robot/models/planar_gait.yaml)"
    assert metrics["commanded_speed"] == 1.0
    assert metrics["fell"] == 0.0 and metrics["mean_forward_velocity"] > 0.05
    assert set(metrics["gait"]) >= {"step_time", "step_length", "step_height", "z_base", "swing"}
    with np.load(out / "log.npz") as log:
        assert set(log.files) == set(RolloutLog._fields)
        assert log["q"].shape == (STEPS, 8) and log["qpos"].shape[0] == STEPS
        assert log["feet_pos"].shape == (STEPS, 4, 3) and log["contacts"].dtype == bool
    for name in PNGS:
        assert _png_ok(out / name), name


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # imageio's ffmpeg reader
def test_simulate_video(planar_run, gl_ok):
    out, result = planar_run
    if not gl_ok:
        assert result["video_skipped"]
        pytest.skip(f"no OpenGL backend: {result['video_skipped']}")
    import imageio.v2 as imageio

    assert result["files"]["video"] == str(out / "video.mp4")
    with imageio.get_reader(out / "video.mp4") as reader:
        assert reader.get_meta_data()["fps"] == 10
        frames = [f for f in reader]
    assert len(frames) == 10 and frames[0].shape == (240, 320, 3)
    assert frames[0].std() > 10  # a scene, not a blank image


def test_render_settings_lower_quality_on_a_copy():
    model = render.mujoco.MjModel.from_xml_string(
        '<mujoco><visual><quality shadowsize="8192" offsamples="8"/></visual>'
        '<worldbody><geom size="1 1 0.1" type="plane"/></worldbody></mujoco>')
    fast = render.render_settings(model)
    assert fast.vis.quality.offsamples == render.MULTISAMPLES == 0
    assert fast.vis.quality.shadowsize == render.SHADOW_SIZE
    assert (model.vis.quality.offsamples, model.vis.quality.shadowsize) == (8, 8192)
    small = render.render_settings(render.mujoco.MjModel.from_xml_string(
        '<mujoco><visual><quality shadowsize="256"/></visual></mujoco>'))
    assert small.vis.quality.shadowsize == 256  # never raised


def test_no_gl_backend_raises_render_error(monkeypatch):
    monkeypatch.setattr(render, "_working_context_cls", None)
    monkeypatch.setattr(render, "_context_candidates", lambda: [])
    with pytest.raises(render.RenderError, match="offscreen rendering is unavailable"):
        render.make_renderer(render.mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16)


@pytest.mark.slow
def test_cli_simulate_and_best_gait_round_trip(planar_run, tmp_path, capsys, monkeypatch):
    # The CLI on the same robot/horizon, on a machine where no OpenGL works: the video is
    # skipped with a warning, everything else is written.
    with monkeypatch.context() as patch:
        patch.setattr(render, "_working_context_cls", None)
        patch.setattr(render, "_context_candidates", lambda: [])
        out_cli = tmp_path / "cli"
        with pytest.warns(RuntimeWarning, match="video skipped"):
            assert cli.main(["simulate", "--robot", "planar", "--seconds", "1",
                             "--out", str(out_cli)]) == 0
    assert "[simulate] simulating 1 s" in capsys.readouterr().out
    cli_metrics = json.loads((out_cli / "metrics.json").read_text())
    assert not (out_cli / "video.mp4").exists()
    assert all((out_cli / name).is_file() for name in PNGS)
    ref = planar_run[1]["metrics"]
    assert cli_metrics["distance"] == pytest.approx(ref["distance"], abs=1e-6)

    # A best-gait style file (write_gait_file) of the gait run without --gait (planar's
    # shipped gait) reproduces the run.
    from quad_jax.jobs.simulate import prepare

    params = prepare("planar", None, SECONDS).params
    gait_path = gait_config.write_gait_file(tmp_path / "best_gait.yaml", params, swing="bezier")
    out_gait = tmp_path / "gait"
    assert cli.main(["simulate", "--robot", "planar", "--gait", str(gait_path), "--seconds",
                     "1", "--no-video", "--out", str(out_gait)]) == 0
    gait_metrics = json.loads((out_gait / "metrics.json").read_text())
    assert gait_metrics["gait_source"] == str(gait_path)
    assert gait_metrics["swing_type"] == "bezier"
    for key in ("distance", "energy", "max_torque_fraction"):
        assert gait_metrics[key] == pytest.approx(ref[key], rel=1e-3, abs=1e-4), key
    for key in ("step_time", "step_length", "step_height", "z_base", "duty"):
        assert gait_metrics["gait"][key] == pytest.approx(float(getattr(params, key)), rel=1e-6)


# ------------------------------------------------------------------ errors (no compiles)


def _write_yaml(path, data):
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_cli_bad_gait_file_exits_2_naming_the_field(tmp_path, capsys):
    bad = _write_yaml(tmp_path / "bad.yaml", {"gait": {"step_time": -1.0}})
    assert cli.main(["simulate", "--robot", "planar", "--gait", bad, "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "gait.step_time" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cli_unknown_gait_key_and_missing_file(tmp_path, capsys):
    bad = _write_yaml(tmp_path / "typo.yaml", {"gait": {"step_lenght": 0.1}})
    assert cli.main(["replay", "--gait", bad, "--no-realtime"]) == 2
    assert "step_lenght" in capsys.readouterr().err
    assert cli.main(["simulate", "--gait", str(tmp_path / "nope.yaml"), "--out",
                     str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_bad_robot_exits_2(tmp_path, capsys):
    assert cli.main(["simulate", "--robot", "no_such_robot", "--seconds", "1", "--out",
                     str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no_such_robot" in err and "Traceback" not in err
    assert cli.main(["replay", "--robot", "no_such_robot"]) == 2


def test_leg_section_must_match_the_robot(tmp_path, capsys):
    from quad_jax.jobs.simulate import prepare

    gait = _write_yaml(tmp_path / "leg.yaml", {"leg": {"l1": 0.3, "l2": 0.25},
                                               "gait": {"z_base": 0.45}})
    with pytest.raises(ValueError, match=r"l1=0\.3.*planar.*l1=0\.25"):
        prepare("planar", gait, SECONDS)
    assert cli.main(["simulate", "--robot", "planar", "--gait", gait, "--out",
                     str(tmp_path / "o")]) == 2
    assert "does not match robot" in capsys.readouterr().err


def test_gait_out_of_reach_of_the_robot(tmp_path, capsys):
    # The tutorial's z_base 0.45 m is beyond go1's legs (0.213 + 0.213 m).
    gait = _write_yaml(tmp_path / "tutorial.yaml", {"gait": {"z_base": 0.45}})
    assert cli.main(["simulate", "--robot", "go1", "--gait", gait, "--out",
                     str(tmp_path / "o")]) == 2
    assert "z_base" in capsys.readouterr().err


def test_bad_seconds_exits_2(tmp_path, capsys):
    assert cli.main(["simulate", "--seconds", "0", "--out", str(tmp_path)]) == 2
    assert "seconds" in capsys.readouterr().err


# ----------------------------------------------------------------------------- replay


def test_replay_headless(monkeypatch, capsys):
    from quad_jax.jobs.simulate import replay

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    metrics = replay("planar", None, SECONDS, realtime=False)  # reuses the cached Simulator
    out = capsys.readouterr().out
    assert "headless" in out and "mean_forward_velocity" in out
    assert metrics["headless"] is True and metrics["robot"] == "planar"
    assert all(np.isfinite(metrics[k]) for k in METRIC_NAMES)
    assert metrics["fell"] == 0.0


def test_cli_replay_headless(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["replay", "--robot", "planar", "--seconds", "1", "--no-realtime"]) == 0
    assert "no display" in capsys.readouterr().out


# ------------------------------------------------------------------- plots and render


def _synthetic_log(num_steps=120, num_joints=12, fall_at=90):
    t = np.arange(1, num_steps + 1) * 0.01
    phase = 2 * np.pi * t
    q_des = 0.3 * np.sin(phase[:, None] + np.arange(num_joints))
    feet = np.zeros((num_steps, 4, 3))
    feet[..., 2] = 0.02 + np.clip(0.05 * np.sin(phase[:, None] + np.pi * np.arange(4)), 0, None)
    valid = np.arange(num_steps) < fall_at
    return {
        "t": t, "base_pos": np.stack([0.3 * t, 0.01 * t, 0.3 + 0.01 * np.sin(phase)], -1),
        "base_rpy": np.stack([0.02 * np.sin(phase), 0.05 * np.cos(phase), 0.01 * t], -1),
        "q": q_des + 0.02, "q_des": q_des, "tau": 30 * np.sin(phase)[:, None] * np.ones(num_joints),
        "tau_raw": 40 * np.sin(phase)[:, None] * np.ones(num_joints),
        "feet_pos": feet, "contacts": feet[..., 2] < 0.021, "valid": valid,
    }


def test_rollout_plots_from_synthetic_logs(tmp_path):
    log = _synthetic_log()
    assert _png_ok(plots.plot_base_trajectory(log, tmp_path / "base.png"))
    assert _png_ok(plots.plot_joint_tracking(log, tmp_path / "joints.png", limits=35.0))
    assert _png_ok(plots.plot_foot_heights(log, tmp_path / "feet.png", foot_radius=0.02))
    planar = _synthetic_log(num_joints=8)
    assert _png_ok(plots.plot_joint_tracking(planar, tmp_path / "joints8.png",
                                             limits=[60.0] * 8))
    with pytest.raises(KeyError, match="q_des"):
        plots.plot_joint_tracking({k: v for k, v in log.items() if k != "q_des"},
                                  tmp_path / "x.png", limits=1.0)


def test_render_gif_and_frame_sampling(tmp_path, gl_ok):
    np.testing.assert_array_equal(render.frame_indices(250, 250, 30)[:4], [0, 8, 17, 25])
    assert len(render.frame_indices(250, 250, 30)) == 30
    assert len(render.frame_indices(5, 250, 30)) == 1
    if not gl_ok:
        pytest.skip("no OpenGL backend for offscreen rendering")
    import imageio.v2 as imageio
    from quad_jax.robot.loader import load_robot

    robot = load_robot("planar")
    qpos = np.tile(np.asarray(robot.nominal_qpos), (50, 1))
    qpos[:, 0] = np.linspace(0.0, 0.2, 50)
    path = render.render_video(robot.mj_model, qpos, 250.0, tmp_path / "clip.gif", fps=25,
                               width=160, height=120)
    frames = imageio.mimread(path)
    assert len(frames) == 5 and frames[0].shape[:2] == (120, 160)
    # a model without a "track" camera falls back to a tracking camera
    img = render.render_frames(robot.mj_model, qpos[:1], 250.0, camera="missing",
                               width=64, height=48)
    assert img.shape == (1, 48, 64, 3) and img.std() > 1
    with pytest.raises(ValueError, match="nq"):
        render.render_frames(robot.mj_model, qpos[:, :3], 250.0)
