"""Plots (quad_jax.jobs.plots) and the video text overlay (quad_jax.sim.render), on synthetic data.

Every changed plot function writes a PNG from small arrays shaped like the real
inputs (``RolloutLog._asdict()``, ``history.json`` rows, planner foot targets); the
helpers that decide what is drawn (leg grouping, torque axis range, log ticks) are
checked directly on a Figure. The overlay is a pure function on an RGB frame, tested
without OpenGL; one test renders real frames when a GL backend works.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_jax.jobs import plots
from quad_jax.sim import render

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
LEG_OFFSETS_TROT = (0.0, 0.5, 0.5, 0.0)  # FR, FL, RR, RL


def _png_ok(path) -> bool:
    data = path.read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > 5000


def _trot_feet(t, period=0.5, offsets=LEG_OFFSETS_TROT):
    """Hip-frame (x, z down) foot targets ``(T, 4, 2)`` of a trot and its stance flags."""
    phase = (np.asarray(t)[:, None] / period + np.asarray(offsets)) % 1.0
    stance = phase < 0.5
    u = np.where(stance, phase / 0.5, (phase - 0.5) / 0.5)
    x = np.where(stance, 0.05 - 0.1 * u, -0.05 + 0.1 * (3 * u**2 - 2 * u**3))
    z = np.where(stance, 0.44, 0.44 - 0.05 * np.sin(np.pi * u))
    return np.stack([x, z], -1), stance


def _rollout_log(num_steps=300, num_joints=12, fall_at=None, dt=0.01):
    """A dict with the keys and shapes of ``RolloutLog._asdict()``."""
    t = np.arange(1, num_steps + 1) * dt
    phase = 2 * np.pi * t / 0.5
    q_des = 0.3 * np.sin(phase[:, None] + np.arange(num_joints))
    tau_raw = 8.0 * np.sin(phase[:, None] + np.arange(num_joints))
    feet_xz, stance = _trot_feet(t)
    feet = np.zeros((num_steps, 4, 3))
    feet[..., 2] = 0.02 + (0.44 - feet_xz[..., 1])
    pos = np.stack([0.5 * t + 0.01 * np.sin(2 * phase), 0.01 * np.sin(phase),
                    0.3 + 0.005 * np.sin(2 * phase)], -1)
    vel = np.diff(np.concatenate([[[0.0, 0.0, pos[0, 2]]], pos]), axis=0) / dt
    valid = np.ones(num_steps, bool) if fall_at is None else np.arange(num_steps) < fall_at
    return {
        "t": t, "base_pos": pos, "base_vel": vel,
        "base_rpy": np.stack([0.02 * np.sin(phase), 0.05 * np.cos(phase), 0.001 * t], -1),
        "q": q_des + 0.02, "qd": np.gradient(q_des, dt, axis=0), "q_des": q_des,
        "tau": np.clip(tau_raw, -6.0, 6.0), "tau_raw": tau_raw, "feet_pos": feet,
        "contacts": stance, "qpos": np.zeros((num_steps, 19)), "valid": valid,
    }


def _history(n=25, low=1.1, high=2.0):
    rows, best = [], np.inf
    for i in range(1, n + 1):
        value = low + (high - low) * np.exp(-i / 6.0)
        best = min(best, value)
        rows.append({"iteration": i, "rollouts": 16 * i, "best_value": best, "pop_min": value,
                     "pop_median": 1.2 * value, "speed": 0.6 * (1 - np.exp(-i / 5.0)),
                     "cot": 0.9 - 0.2 * (1 - np.exp(-i / 8.0))})
    return rows


# --------------------------------------------------------------------------- learning curves


def test_plot_learning_curves_smoke(tmp_path):
    history = _history()
    assert _png_ok(plots.plot_learning_curves(history, tmp_path / "lc.png", target_speed=0.6,
                                              subtitle="go1, 16 candidates"))
    # older histories without "rollouts", a single iteration, no commanded speed
    bare = [{k: v for k, v in h.items() if k != "rollouts"} for h in history[:1]]
    assert _png_ok(plots.plot_learning_curves(bare, tmp_path / "lc1.png"))
    with pytest.raises(ValueError, match="empty"):
        plots.plot_learning_curves([], tmp_path / "none.png")


def test_log_ticks_cover_narrow_ranges():
    fig = plots._new_figure((4, 3))
    ax = fig.add_subplot()
    values = np.linspace(1.1, 2.0, 20)
    ax.plot(values)
    plots._log_axis_ticks(ax, values)
    fig.canvas.draw()
    assert ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    inside = [t for t in ax.get_yticks() if lo <= t <= hi]
    assert len(inside) >= 3 and any(1.1 <= t <= 2.0 for t in inside)
    labels = [lab.get_text() for lab in ax.get_yticklabels() if lab.get_text()]
    assert "1.4" in labels or "1.5" in labels, labels
    # non-positive values: a log axis cannot show them, the axis stays linear
    ax2 = fig.add_subplot(2, 1, 2)
    plots._log_axis_ticks(ax2, np.array([-1.0, 2.0]))
    assert ax2.get_yscale() == "linear"


# --------------------------------------------------------------------------- foot trajectories


def test_plot_foot_trajectories_groups_legs(tmp_path):
    t = np.linspace(0.0, 1.0, 200, endpoint=False)
    feet, _ = _trot_feet(t)
    tol = 1e-3
    # in a trot all four feet share the x-z path; FR moves with RL, FL with RR
    assert plots._group_legs(feet, tol, same_path=True) == [[0, 1, 2, 3]]
    assert plots._group_legs(feet, tol, same_path=False) == [[0, 3], [1, 2]]
    deeper = feet.copy()
    deeper[:, 2:, 1] += 0.01  # rear feet 1 cm deeper: a second path
    assert plots._group_legs(deeper, tol, same_path=True) == [[0, 1], [2, 3]]
    q = np.stack([feet[..., 0] * 5, -1.0 + feet[..., 1]], -1)
    assert _png_ok(plots.plot_foot_trajectories(t, feet, tmp_path / "feet.png", joint_angles=q,
                                                subtitle="demo"))
    assert _png_ok(plots.plot_foot_trajectories(t, deeper, tmp_path / "walk.png"))


# --------------------------------------------------------------------------- rollout plots


def test_plot_base_trajectory_velocity_and_warmup(tmp_path):
    log = _rollout_log(fall_at=260)
    path = plots.plot_base_trajectory(log, tmp_path / "base.png", commanded_speed=0.5, warmup=0.5,
                                      subtitle="nominal model, no push, 3.0 s")
    assert _png_ok(path)
    assert _png_ok(plots.plot_base_trajectory(log, tmp_path / "base_plain.png"))
    no_vel = {k: v for k, v in log.items() if k != "base_vel"}
    assert _png_ok(plots.plot_base_trajectory(no_vel, tmp_path / "base_novel.png", warmup=0.2))
    # the scored mean is the metric's distance / scored time
    t, valid = log["t"], log["valid"]
    scored = plots._scored_mask(t, valid, 0.5)
    assert not scored[t <= 0.5 + 1e-9].any() and not scored[~valid].any() and scored.any()
    v = plots._forward_velocity(log, log["base_pos"], t)
    x = log["base_pos"][:, 0]
    first, last = np.flatnonzero(scored)[[0, -1]]
    distance = x[last] - x[first - 1]
    np.testing.assert_allclose(v[scored].mean(), distance / (scored.sum() * 0.01), rtol=1e-9)


def test_plot_joint_tracking_scales_torques(tmp_path):
    log = _rollout_log(fall_at=250)
    assert _png_ok(plots.plot_joint_tracking(log, tmp_path / "joints.png", limits=35.0,
                                             subtitle="nominal model, no push, 3.0 s"))
    planar = _rollout_log(num_steps=100, num_joints=8)  # 2 joints a leg, no tau_raw
    no_raw = {k: v for k, v in planar.items() if k != "tau_raw"}
    assert _png_ok(plots.plot_joint_tracking(no_raw, tmp_path / "joints_noraw.png",
                                             limits=[60.0] * 8))

    fig = plots._new_figure((4, 3))
    t = log["t"]
    tau, raw = log["tau"][:, 0], log["tau_raw"][:, 0]
    sel = np.ones(t.shape[0], bool)
    far, near = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    plots._torque_panel(far, t, tau, raw, 60.0, "tab:red", sel)
    peak = max(np.abs(tau).max(), np.abs(raw).max())
    np.testing.assert_allclose(far.get_ylim(), (-1.15 * peak, 1.15 * peak))
    assert len(far.get_lines()) == 2 and "off scale" in far.get_title(loc="right")
    plots._torque_panel(near, t, tau, raw, 6.0, "tab:red", sel)  # saturates at 6 N m
    assert len(near.get_lines()) == 4  # tau, tau_raw, +-limit
    assert "at limit" in near.get_title(loc="right")
    # tau_raw is drawn over tau, dashed and in another colour
    tau_line, raw_line = near.get_lines()[:2]
    assert raw_line.get_zorder() > tau_line.get_zorder()
    assert raw_line.get_linestyle() != "-" and raw_line.get_color() != tau_line.get_color()


def test_plot_foot_heights_and_gait_diagram_subtitles(tmp_path):
    log = _rollout_log()
    assert _png_ok(plots.plot_foot_heights(log, tmp_path / "fh.png", foot_radius=0.02,
                                           subtitle="nominal model, no push, 3.0 s"))
    assert _png_ok(plots.plot_gait_diagram(log["t"], log["contacts"], tmp_path / "gait.png",
                                           reference=np.roll(log["contacts"], 2, axis=0),
                                           subtitle="nominal model, no push, 3.0 s"))
    assert _png_ok(plots.plot_gait_diagram(log["t"], log["contacts"], tmp_path / "gait2.png",
                                           subtitle="planned"))


# --------------------------------------------------------------------------- video overlay


def test_draw_text_overlay_changes_only_its_corner():
    frame = np.full((120, 200, 3), 200, np.uint8)
    out = render.draw_text_overlay(frame, "t = 1.23 s  v = 0.98 m/s")
    assert out.shape == frame.shape and out.dtype == np.uint8
    assert (frame == 200).all()  # the input is not modified
    changed = np.any(out != frame, axis=-1)
    assert changed[:30, :100].mean() > 0.2  # box and text, top left
    assert not changed[60:, 100:].any()  # far corner untouched
    box = out[:30, :100].min(axis=-1)
    assert (box < 100).sum() > 200 and (box > 230).sum() > 10  # dark box, white text
    bottom = render.draw_text_overlay(frame, "x", corner="bottom-right", font_size=12)
    changed = np.any(bottom != frame, axis=-1)
    assert changed[-30:, -40:].any() and not changed[:60, :100].any()
    np.testing.assert_array_equal(render.draw_text_overlay(frame, ""), frame)
    rgba = np.dstack([frame, np.full(frame.shape[:2], 255, np.uint8)])
    assert render.draw_text_overlay(rgba, "x").shape == frame.shape
    with pytest.raises(ValueError, match="uint8"):
        render.draw_text_overlay(frame.astype(float), "x")
    with pytest.raises(ValueError, match="corner"):
        render.draw_text_overlay(frame, "x", corner="middle")


def test_time_speed_overlay_text():
    t = np.arange(1, 101) * 0.01
    v = np.where(np.arange(100) % 2 == 0, 0.5, 1.5)  # swings within a "step"
    raw = render.time_speed_overlay(t, v, window_s=0.0)
    assert raw(0) == "t = 0.01 s  v = 0.50 m/s"
    smooth = render.time_speed_overlay(t, v, window_s=0.2, commanded_speed=1.0, warmup=0.5)
    assert smooth(99) == "t = 1.00 s  v = 1.00 m/s  (commanded 1.00 m/s)"
    assert smooth(10).endswith("warm-up")
    with pytest.raises(ValueError, match="samples"):
        render.time_speed_overlay(t, v[:-1])


def test_rendered_frames_carry_the_overlay():
    if not render.rendering_available():
        pytest.skip("no OpenGL backend for offscreen rendering")
    from quad_jax.robot.loader import load_robot

    robot = load_robot("planar")
    qpos = np.tile(np.asarray(robot.nominal_qpos), (2, 1))
    kwargs = dict(fps=250, width=96, height=72)
    plain = render.render_frames(robot.mj_model, qpos[:1], 250.0, **kwargs)
    text = render.render_frames(robot.mj_model, qpos[:1], 250.0,
                                overlay=lambda i: f"sample {i}", **kwargs)
    assert text.shape == plain.shape
    assert np.any(text[0, :20, :60] != plain[0, :20, :60])
