"""The plots and the video of an optimisation run's results folder: learning curves,
swing curves before and after, foot trajectories, gait diagram, the rollout plots of the
best gait and its video (per ``cfg.output``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.core.console import say
from quad_jax.gait.planner import leg_params, swing_is_per_leg
from quad_jax.opt.optimizer import GaitOptimizer


def _swing_curves(gaits: dict) -> tuple[dict, dict]:
    """Bezier swing curves ``(101, 2)`` and control polygons of named gaits, in metres;
    a gait with per-leg polygons gives one curve per leg (``"optimised FR"``, ...)."""
    from quad_jax.gait import swing
    from quad_jax.gait.gaits import LEG_NAMES

    s = jnp.linspace(0.0, 1.0, 101)
    curves, polygons = {}, {}
    for label, gait in gaits.items():
        legs = ([(f"{label} {name}", leg_params(gait, i)) for i, name in enumerate(LEG_NAMES)]
                if swing_is_per_leg(gait) else [(label, gait)])
        for name, p in legs:
            xz = jax.vmap(lambda u: jnp.stack(swing.bezier_swing_position(
                u, p.swing_controls, p.step_length, p.step_height, p.z_base, p.duty)))(s)
            curves[name] = np.asarray(xz)
            polygons[name] = np.asarray(swing.bezier_swing_control_points(
                p.swing_controls, p.step_length, p.step_height, p.z_base, p.duty))
    return curves, polygons


def write_run_plots(opt: GaitOptimizer, history: list, best, out_dir: Path, sim_eval) -> dict:
    """Learning curves, swing before/after, foot trajectories, gait diagram, rollout plots."""
    from quad_jax.sim import native
    from quad_jax.jobs import plots, simulate
    from quad_jax.jobs.demo import sample_trajectories

    files = {"learning_curves": str(plots.plot_learning_curves(history, out_dir / "learning_curves.png",
                                                               opt.cfg.objective.target_speed))}
    curves, polygons = _swing_curves({"initial": opt.start_gait, "optimised": best})
    files["swing"] = str(plots.plot_swing_curves(curves, out_dir / "swing_before_after.png",
                                                 polygons, ground_z=float(best.z_base)))
    period = float(best.step_time)
    t = jnp.linspace(0.0, 2 * period, 200, endpoint=False)
    feet, q = sample_trajectories(best, t, opt.sim.geometry, "bezier")
    files["foot_trajectories"] = str(plots.plot_foot_trajectories(
        np.asarray(t), np.asarray(feet)[..., [0, -1]], out_dir / "foot_trajectories.png",
        title="Optimised foot trajectories relative to the hips"))
    # the nominal rollout that native_agreement compiled (cached per simulator)
    log, _ = native.mjx_rollout(sim_eval, best)
    log_dict = jax.tree.map(np.asarray, log)._asdict()
    files.update(simulate.write_rollout_plots(log_dict, sim_eval, out_dir, best,
                                              opt.cfg.objective.target_speed))
    return files, log_dict


def _write_outputs(cfg, opt, history, best, out_dir: Path, sim_eval, progress: bool) -> dict:
    """Plots and the video of the best gait (per ``cfg.output``)."""
    if not cfg.output.plots:
        return {}
    say(progress, "[optimize] writing plots...")
    files, log_dict = write_run_plots(opt, history, best, out_dir, sim_eval)
    if cfg.output.video:
        from quad_jax.sim import render
        from quad_jax.jobs import simulate

        try:
            files["video"] = str(render.render_video(
                opt.sim.robot.mj_model, log_dict["qpos"], 1.0 / sim_eval.control_dt,
                out_dir / "video.mp4", track_body=opt.sim.robot.base_body_id,
                overlay=simulate.speed_overlay(log_dict, sim_eval, cfg.objective.target_speed)))
        except render.RenderError as err:
            warnings.warn(f"video skipped: {err}", RuntimeWarning, stacklevel=2)
    return files
