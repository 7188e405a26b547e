"""The records of an optimisation run's results folder: ``history.csv``/``history.json``
(:func:`write_history`) and the content of ``summary.json``: the finished run's summary,
the summary of a run stopped during training, the robot model record and the units of the
summary's quantities (:data:`SUMMARY_UNITS`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import jax

from quad_jax.core.files import atomic_write_text, strict_json
from quad_jax.gait import config as gait_config
from quad_jax.jobs.selection import SELECTION_SHARE, SelectionPlan
from quad_jax.opt.config import OptimizeConfig


def write_history(history: list, out_dir: Path) -> dict:
    """``history.csv`` and ``history.json`` (one row per iteration)."""
    out_dir = Path(out_dir)
    csv_path, json_path = out_dir / "history.csv", out_dir / "history.json"
    if history:
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=list(history[0].keys()))
        writer.writeheader()
        writer.writerows(history)
        atomic_write_text(csv_path, text.getvalue())
    atomic_write_text(json_path, strict_json(history, indent=1))
    return {"history_csv": str(csv_path), "history_json": str(json_path)}


def robot_model_record(robot) -> dict:
    """What loading the robot derived, changed and warned about (for summary.json)."""
    spec = robot.spec
    return {"prepared_for_mjx": list(robot.prepared),
            "converted_actuators": len(robot.converted_actuators),
            "warnings": list(robot.notes), "timestep": spec.timestep,
            "kp": list(spec.kp), "kd": list(spec.kd), "torque_limits": list(spec.torque_limits),
            "l1": list(spec.l1), "l2": list(spec.l2),
            "abduction_offset": None if spec.abduction_offset is None else list(spec.abduction_offset),
            "depth_offsets": list(spec.depth_offsets),
            "kinematic_check_error_m": robot.fk_error}


def _training_summary(cfg: OptimizeConfig, state, history, best) -> dict:
    """The summary of a run stopped before its verification: what training did."""
    first = history[0] if history else {}
    return {
        "status": "interrupted",
        "robot": cfg.robot,
        "commanded_speed": cfg.objective.target_speed,
        "estimator": cfg.estimator.name,
        "iterations": int(state.iteration),
        "iterations_planned": cfg.optimizer.iterations,
        "rollouts": int(state.rollouts),
        "objectives": {"first_iteration_best": first.get("pop_min"),
                       "best_training": float(state.best_value)},
        # the best training candidate: no held-out selection or verification ran
        "best_gait": gait_config.gait_config_from_params(best, "bezier").model_dump()
        if best is not None else None,
        "devices": [str(d) for d in jax.devices()],
        "units": SUMMARY_UNITS,
    }


# Units of the summary's quantities (a key path -> unit; "1" is dimensionless).
_EVALUATION_UNITS = {
    "num_rollouts": "count", "falls": "count", "mean_forward_velocity": "m/s",
    "mean_forward_velocity_std": "m/s", "min_forward_velocity": "m/s",
    "max_forward_velocity": "m/s", "speed_error_fraction": "1 (of commanded_speed)",
    "worst_speed_error_fraction": "1 (of commanded_speed)",
    "cost_of_transport": "1 (energy / (m g distance))", "cost_of_transport_median": "1",
    "roll_rms": "rad", "pitch_rms": "rad", "foot_slip": "m/s",
    "mean_abs_yaw_drift": "rad (mean yaw over the measured time)", "max_abs_yaw_drift": "rad",
    "max_torque_fraction": "1 (of the torque limit)", "objective": "1 (weighted cost)",
}
SUMMARY_UNITS = {
    "commanded_speed": "m/s", "rollouts": "count (simulated rollouts charged)",
    "robot_model.timestep": "s", "robot_model.kp": "N m/rad", "robot_model.kd": "N m s/rad",
    "robot_model.torque_limits": "N m", "robot_model.l1": "m", "robot_model.l2": "m",
    "robot_model.abduction_offset": "m", "robot_model.kinematic_check_error_m": "m",
    "wall_time_s": "s", "objectives.*": "1 (weighted cost, lower is better)",
    **{f"evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    **{f"initial_gait_evaluation.{k}": u for k, u in _EVALUATION_UNITS.items()},
    "mjx_vs_native.*_velocity": "m/s", "mjx_vs_native.velocity_diff": "m/s",
    "mjx_vs_native.base_pos_max": "m", "mjx_vs_native.seconds": "s",
    "best_gait": "see best_gait.yaml", "iterations_planned": "count",
    "selection.seconds": "s", "selection.training_rollout_seconds": "s (rollouts x seconds)",
    "phase_seconds.*": "s (wall clock)",
}


def _summary(cfg, state, history, verification, objectives, index, best, native,
             plan: SelectionPlan, quick: bool, finite: bool) -> dict:
    """The finished run's summary (``wall_time_s`` and ``files`` are added when written)."""
    first = history[0] if history else {}
    return {
        "status": "ok" if finite else "failed: the chosen gait's verification is not finite",
        "quick": quick,
        "robot": cfg.robot,
        "commanded_speed": cfg.objective.target_speed,
        "estimator": cfg.estimator.name,
        "iterations": state.iteration,
        "rollouts": state.rollouts,
        "objectives": {  # the objective (lower is better) at each stage of the run
            "first_iteration_best": first.get("pop_min"),  # training models, iteration 1
            "best_training": state.best_value,  # lowest training value of any iteration
            # final selection models (null: one candidate, chosen without a selection)
            "selected_on_held_out": None if objectives is None else float(objectives[index]),
            "verification": verification["best"]["objective"],  # unseen models, pushes
            "initial_gait_verification": verification["initial"]["objective"],
        },
        "selection_metric": cfg.evaluation.selection_metric,
        "selected_candidate": index,
        "selection": {**plan._asdict(), "share_of_training": SELECTION_SHARE,
                      "training_rollout_seconds": state.rollouts * cfg.sim.duration},
        "best_gait": gait_config.gait_config_from_params(best, "bezier").model_dump()
        if finite else None,
        "evaluation": verification["best"],
        "initial_gait_evaluation": verification["initial"],
        "mjx_vs_native": native,
        "devices": [str(d) for d in jax.devices()],
        "units": SUMMARY_UNITS,
    }
