"""``quad-jax robot check``: what the loader derived for a robot, and whether it can walk.

:func:`check_robot` loads a robot and reports: the joint mapping and leg geometry derived
from the MJCF, the leg model's agreement with MuJoCo's forward kinematics, the changes
made for MJX, a stand test under the PD gains (native MuJoCo, the simulators' settle),
a trot test (``optimize``'s starting trot in native MuJoCo: does the physics stay
finite), the MJX physics steps per second on this machine, the PD gains with the
suggested ones and their warnings, and the suggested commanded speed.
:func:`write_picture` draws the robot in its nominal stance with the leg frames.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from quad_jax.robot import leg_mapping
from quad_jax.robot.gains import gain_ratios, per_leg_text
from quad_jax.opt.start_gait import trot_test
from quad_jax.robot.mjcf import LEG_NAMES
from quad_jax.robot.spec import Robot
from quad_jax.robot.standing import stand_test

__all__ = ["TIMING_STEPS", "check_robot", "format_report",
           "write_picture"]

TIMING_STEPS = 100  # MJX physics steps per timed call


def check_robot(robot: Robot, timing: bool = True) -> dict:
    """The check's report (JSON-ready); ``timing`` False skips the MJX timing."""
    spec = robot.spec
    m = robot.mj_model
    jpl = spec.joints_per_leg
    legs = {}
    for i, leg in enumerate(LEG_NAMES):
        joints = slice(i * jpl, (i + 1) * jpl)
        legs[leg] = {
            "joints": list(spec.joint_names[joints]),
            "joint_sign": list(spec.joint_sign[joints]),
            "joint_offset_rad": [round(v, 5) + 0.0 for v in spec.joint_offset[joints]],
            "hip_position_m": [round(v, 5) for v in spec.hip_positions[i]],
            "pitch_axis": spec.pitch_axis[i],
            "knee_sign": spec.knee_sign[i],
            "knee": "forward" if spec.knee_sign[i] * spec.pitch_axis[i] > 0 else "backward",
            "l1_m": spec.l1[i],
            "l2_m": spec.l2[i],
            "abduction_offset_m": None if spec.abduction_offset is None else spec.abduction_offset[i],
            "depth_offset_m": spec.depth_offsets[i],
            "foot_geom": spec.foot_geoms[i],
            "foot_site": None if spec.foot_sites is None else spec.foot_sites[i],
        }
    dt = float(m.opt.timestep)
    ratios = gain_ratios(spec.kp, spec.kd, spec.torque_limits, robot.stance_load, dt)
    return {
        "robot": spec.name,
        "mjcf": str(spec.mjcf_path),
        "mass_kg": round(robot.total_mass, 4),
        "base": {"body": spec.base_body, "joints": spec.base_joints},
        "legs": legs,
        "geometry": {"l1_m": list(spec.l1), "l2_m": list(spec.l2),
                     "abduction_offset_m": None if spec.abduction_offset is None
                     else list(spec.abduction_offset),
                     "depth_offsets_m": list(spec.depth_offsets),
                     "nominal_z_base_m": spec.nominal_z_base,
                     "nominal_base_height_m": spec.nominal_base_height},
        "kinematic_check": {"max_error_m": robot.fk_error,
                            "tolerance_m": leg_mapping.FK_TOLERANCE,
                            "poses": 2 + leg_mapping.NUM_CHECK_POSES},
        "prepared_for_mjx": list(robot.prepared),
        "converted_actuators": len(robot.converted_actuators),
        "timestep_s": dt,
        "gains": {
            "kp": list(spec.kp), "kd": list(spec.kd),
            "suggested_kp": list(robot.suggested_kp), "suggested_kd": list(robot.suggested_kd),
            "max_kd_dt_over_inertia": float(np.max(ratios.damping)),
            "max_kp_dt2_over_inertia": float(np.max(ratios.stiffness)),
            "stance_load_share_of_torque_limit": float(np.max(ratios.load_share)),
        },
        "torque_limits": list(spec.torque_limits),
        "warnings": list(robot.notes),
        "stand_test": stand_test(robot),
        "trot_test": trot_test(robot),
        "mjx_steps_per_s": mjx_steps_per_second(robot) if timing else None,
        "suggested_speed_m_s": spec.walking_speed,
    }


def mjx_steps_per_second(robot: Robot, steps: int = TIMING_STEPS, repeats: int = 3) -> float:
    """MJX physics steps per second of one robot (jitted scan of ``steps``; median of
    ``repeats`` timed calls after compiling)."""
    import jax

    from quad_jax.core.mjx_import import mjx
    from quad_jax.robot.loader import mjx_model

    model = mjx_model(robot)
    data = mjx.put_data(robot.mj_model, robot.make_data(), impl="jax")

    @jax.jit
    def run(d):
        return jax.lax.scan(lambda c, _: (mjx.step(model, c), None), d, None, length=steps)[0]

    jax.block_until_ready(run(data))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(run(data))
        times.append(time.perf_counter() - start)
    return steps / float(np.median(times))


def format_report(report: dict) -> str:
    """The report as the lines ``quad-jax robot check`` prints."""
    g, k, s = report["geometry"], report["kinematic_check"], report["stand_test"]
    gn = report["gains"]
    jpl = len(next(iter(report["legs"].values()))["joints"])
    lines = [f"robot {report['robot']}: {report['mass_kg']:.2f} kg, base {report['base']['body']!r} "
             f"({report['base']['joints']}), MJCF {report['mjcf']}"]
    for leg, info in report["legs"].items():
        lines.append(f"  {leg}: joints {', '.join(info['joints'])}; signs {info['joint_sign']}, "
                     f"zero offsets {info['joint_offset_rad']} rad; hip {info['hip_position_m']} m; "
                     f"pitch axis {info['pitch_axis']:+d}, knee bends {info['knee_sign']:+d} "
                     f"(points {info['knee']})")
        offset = info["abduction_offset_m"]
        lines.append(f"      l1 {info['l1_m']:.4f} m, l2 {info['l2_m']:.4f} m, abduction offset "
                     f"{'-' if offset is None else f'{offset:.4f} m'}, stance depth offset "
                     f"{info['depth_offset_m'] * 1e3:+.1f} mm")
    lines += [
        f"nominal hip height {g['nominal_z_base_m']:.4f} m (mean over the legs)",
        f"kinematic check: leg model vs MuJoCo FK at {k['poses']} poses, largest foot error "
        f"{k['max_error_m'] * 1e3:.3f} mm (tolerance {k['tolerance_m'] * 1e3:g} mm)",
        "prepared for MJX: " + ("; ".join(report["prepared_for_mjx"]) or "nothing to change"),
        f"stand test ({s['seconds']:g} s): sag {s['sag_m'] * 100:.1f} cm, joint error "
        f"{s['max_joint_error_rad']:.3f} rad, torque {s['torque_share_of_limit']:.0%} of the "
        f"limit, upright {s['upright']:.3f}" + ("" if s["finite"] else ", NOT FINITE")
        + ("" if s["problem"] is None else " -- FAILED"),
        _trot_line(report["trot_test"]),
        f"PD gains: kp {per_leg_text(gn['kp'], jpl)}, kd {per_leg_text(gn['kd'], jpl)} "
        f"(kd dt/I up to {gn['max_kd_dt_over_inertia']:.2f}, kp dt^2/I up to "
        f"{gn['max_kp_dt2_over_inertia']:.2f}); suggested kp "
        f"{per_leg_text(gn['suggested_kp'], jpl)}, kd {per_leg_text(gn['suggested_kd'], jpl)}",
        f"stance load: {gn['stance_load_share_of_torque_limit']:.0%} of the torque limit "
        f"(half the weight on one leg)",
    ]
    if report["mjx_steps_per_s"] is not None:
        lines.append(f"MJX: {report['mjx_steps_per_s']:.0f} physics steps/s on this machine "
                     f"(timestep {report['timestep_s']:g} s)")
    lines.append(f"suggested commanded speed: {report['suggested_speed_m_s']:g} m/s")
    lines += [f"warning: {w}" for w in report["warnings"]]
    if s["problem"] is not None:
        lines.append(f"error: {s['problem']}")
    return "\n".join(lines)


def _trot_line(t: dict) -> str:
    if t["diverged"]:
        return (f"trot test ({t['seconds']:g} s, the starting trot): the physics DIVERGES at "
                f"timestep {t['timestep_s']:g} s")
    return (f"trot test ({t['seconds']:g} s, the starting trot): stable, "
            f"{t['mean_forward_velocity']:.2f} m/s, " + ("fell" if t["fell"] else "no fall"))


def write_picture(robot: Robot, path: Path) -> None:
    """Side and front views of the robot in its nominal stance: each leg's joints and foot
    from MuJoCo's kinematics, the leg model's chain dashed over it, and the hip frames
    (x forward, z down)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec, m = robot.spec, robot.mj_model
    jpl = spec.joints_per_leg
    kin = leg_mapping.Kinematics(m, robot.base_body_id,
                                 robot.base_qpos_adr if spec.base_joints == "free" else None,
                                 list(robot.qpos_joint_adr))
    q_nom = np.asarray(spec.nominal_joint_angles)
    kin.at(q_nom)
    fig, (side, front) = plt.subplots(1, 2, figsize=(11, 5))
    colors = dict(zip(LEG_NAMES, ("tab:red", "tab:orange", "tab:blue", "tab:cyan")))
    arrow = 0.3 * min(spec.l1)
    for i, leg in enumerate(LEG_NAMES):
        jids = robot.joint_ids[i * jpl:(i + 1) * jpl]
        chain = np.array([kin.anchor(j) for j in jids] + [kin.geom(robot.foot_geom_ids[i])])
        hip = np.asarray(spec.hip_positions[i])
        model = _model_chain(spec, i, q_nom[i * jpl:(i + 1) * jpl], hip)
        for ax, (a, b) in ((side, (0, 2)), (front, (1, 2))):
            ax.plot(chain[:, a], chain[:, b], "o-", color=colors[leg], lw=3, alpha=0.7,
                    label=leg)
            ax.plot(model[:, a], model[:, b], "k--", lw=1)
            ax.annotate("", hip[[a, b]] + (arrow if a == 0 else 0, 0), hip[[a, b]],
                        arrowprops={"arrowstyle": "->", "color": "green"})
            ax.annotate("", hip[[a, b]] + (0, -arrow), hip[[a, b]],
                        arrowprops={"arrowstyle": "->", "color": "purple"})
    side.set(title=f"{spec.name}: side view (x forward)", xlabel="x (m)", ylabel="z (m, up)")
    front.set(title="front view (y left)", xlabel="y (m)", ylabel="z (m, up)")
    for ax in (side, front):
        ax.axhline(-spec.nominal_base_height, color="0.6", lw=1)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    handles, labels = side.get_legend_handles_labels()
    fig.legend(handles[:4], labels[:4], loc="lower center", ncol=4, fontsize=8,
               title="joints and foot (MuJoCo); dashed: leg model; arrows: hip frame x "
                     "(green), z down (purple)", title_fontsize=8)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _model_chain(spec, leg: int, q_robot: np.ndarray, hip: np.ndarray) -> np.ndarray:
    """The leg model's pitch joint, knee and foot in the base frame (z up) at robot
    angles: its FK with the links cut to (0, 0), (l1, 0) and (l1, l2)."""
    from quad_jax.gait import kinematics

    jpl = spec.joints_per_leg
    sign = np.asarray(spec.joint_sign[leg * jpl:(leg + 1) * jpl])
    offset = np.asarray(spec.joint_offset[leg * jpl:(leg + 1) * jpl])
    q = sign * (q_robot - offset)
    pa, d = spec.pitch_axis[leg], spec.lateral_offsets[leg]
    points = []
    for l1, l2 in ((0.0, 0.0), (spec.l1[leg], 0.0), (spec.l1[leg], spec.l2[leg])):
        if jpl == 3:
            x, y, z = np.asarray(kinematics.spatial_forward_kinematics(q, l1, l2, d, pa))
        else:
            (x, z), y = np.asarray(kinematics.forward_kinematics(q[0], q[1], l1, l2, pa)), 0.0
        points.append(hip + np.array([x, y, -z]))
    return np.array(points)
