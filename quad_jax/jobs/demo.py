"""The tutorial's ``plot_demo.py``, rebuilt on the JAX planner and IK.

The tutorial samples ``t = 0, 0.01, ..., 1.99`` s, asks its ``TrotGaitPlanner``
for each leg's foot target, solves the IK, plots the four foot paths (z down,
joint angles at the end points) and prints the joint angles at ``t = 1.25`` s.
Here the whole time series is ONE jitted call, vmapped over time.

Note on the tutorial's printed numbers: it shows ``leg0: q1=0.121, q2=-0.892``,
which its own formulas do not produce. At ``t = 1.25`` s leg0 is at
mid-stance (foot ``(0, 0.45)``) and leg1 at the top of its swing (foot
``(0, 0.40)``), which give ``q1 = 0.451, q2 = -0.902`` and
``q1 = 0.644, q2 = -1.287``; this demo prints those.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from quad_jax.gait import config as gait_config, gaits
from quad_jax.jobs import plots
from quad_jax.gait.phase import contact_schedule
from quad_jax.core.files import prepare_output_dir, write_json
from quad_jax.gait.planner import foot_targets, joint_targets

# The tutorial's sampling: np.arange(0.0, 2.0, 0.01) -> 200 samples.
T_END = 2.0
DT = 0.01
T_QUERY = 1.25

TUTORIAL_NOTE = (
    "The tutorial prints leg0 q1=0.121, q2=-0.892 at t=1.25 s, which does not follow from its "
    "own formulas; the formulas give the values below (leg0 at mid-stance, leg1 at the top of "
    "its swing)."
)


@functools.partial(jax.jit, static_argnames=("geometry", "swing_type"))
def sample_trajectories(params, t, geometry, swing_type="sine"):
    """Foot targets ``(T, 4, 2)`` and joint targets ``(T, 4, J)`` at times ``t``.

    One compiled call for the whole time series (``vmap`` over time).
    """
    feet = jax.vmap(functools.partial(foot_targets, swing_type=swing_type), (None, 0))(params, t)
    q = jax.vmap(functools.partial(joint_targets, geometry=geometry, swing_type=swing_type),
                 (None, 0))(params, t)
    return feet, q


def _gait_file(step_time, step_length, step_height, z_base, l1, l2, config_path):
    """A validated :class:`~quad_jax.gait.config.GaitFile` from the file or the arguments."""
    if config_path is not None:
        return gait_config.load_gait_file(config_path)
    data = {
        "leg": {"l1": float(l1), "l2": float(l2)},
        "gait": {"step_time": float(step_time), "step_length": float(step_length),
                 "step_height": float(step_height), "z_base": float(z_base)},
    }
    return gait_config.validate(gait_config.GaitFile, data, source="run_seed_demo arguments")


def format_angles(q_at_t) -> list:
    """The tutorial's lines ``leg0: q1=0.451 rad, q2=-0.902 rad`` for ``(4, 2)`` angles."""
    return [f"leg{i}: q1={q[0]:.3f} rad, q2={q[1]:.3f} rad" for i, q in enumerate(np.asarray(q_at_t))]


def run_seed_demo(out_dir, step_time=1.0, step_length=0.06, step_height=0.05, z_base=0.45,
                  l1=0.25, l2=0.25, config_path=None, *, verbose: bool = True) -> dict:
    """Reproduce the tutorial's ``plot_demo.py`` with the JAX API.

    Args:
      out_dir: folder for ``foot_trajectories.png``, ``joint_angles.png``,
        ``gait_diagram.png`` and ``demo.json`` (created if missing).
      step_time, step_length, step_height, z_base: the tutorial's planner
        arguments (ignored when ``config_path`` is given).
      l1, l2: thigh and shank lengths, m (ignored when ``config_path`` is given).
      config_path: optional gait YAML in the tutorial's format; its values win.
      verbose: print the joint angles at ``t = 1.25`` s like the tutorial.

    Returns:
      A dict with ``t``, ``feet`` ``(T, 4, 2)``, ``q`` ``(T, 4, 2)``,
      ``contacts`` ``(T, 4)`` (NumPy arrays), ``t_query``, ``angles_at_query``
      (``(4, 2)`` list), ``lines`` (the printed text), ``params`` and ``files``.

    Raises:
      quad_jax.gait.config.ConfigError: if the file or the arguments are invalid.
    """
    gait_file = _gait_file(step_time, step_length, step_height, z_base, l1, l2, config_path)
    gait, leg = gait_file.gait, gait_file.leg
    params = gait_config.gait_params(gait)
    geometry = gait_config.leg_geometry(leg)
    swing_type = gait.swing
    offsets, duty = gait.resolved_offsets_and_duty()

    if gait.name is not None:
        gait_label = gait.name
    elif tuple(offsets) == tuple(gaits.GAITS["trot"].offsets):
        gait_label = "trot"
    else:
        gait_label = "custom gait"

    t_np = np.arange(0.0, T_END, DT)
    t = jnp.asarray(t_np, dtype=params.step_time.dtype)
    feet, q = sample_trajectories(params, t, geometry, swing_type)
    contacts = contact_schedule(t, params.step_time, params.offsets, params.duty)
    feet, q, contacts = np.asarray(feet), np.asarray(q), np.asarray(contacts)

    idx = int(np.argmin(np.abs(t_np - T_QUERY)))
    q_query = q[idx]
    header = f"t={t_np[idx]:.2f}s joint angles of the four legs:"
    lines = format_angles(q_query)
    if verbose:
        print(header)
        for line in lines:
            print(f"  {line}")

    out_dir = prepare_output_dir(out_dir)
    files = {
        "foot_trajectories": plots.plot_foot_trajectories(
            t_np, feet, out_dir / "foot_trajectories.png", joint_angles=q,
            title=f"{gait_label.capitalize()} foot trajectories relative to each hip (z down)"),
        "joint_angles": plots.plot_joint_angles(
            t_np, q, out_dir / "joint_angles.png",
            title=f"{gait_label.capitalize()} joint angle targets ({swing_type} swing, "
                  f"step_time {gait.step_time:g} s)"),
        "gait_diagram": plots.plot_gait_diagram(
            t_np, contacts, out_dir / "gait_diagram.png",
            title=f"Planned {gait_label} contact pattern (duty {duty:g}; bars: stance, "
                  "gaps: swing)"),
    }
    files["json"] = out_dir / "demo.json"
    files = {k: str(v) for k, v in files.items()}

    settings = {
        "source": str(config_path) if config_path is not None else "arguments",
        "l1": leg.l1, "l2": leg.l2,
        "step_time": gait.step_time, "step_length": gait.step_length,
        "step_height": gait.step_height, "z_base": gait.z_base,
        "gait": gait_label, "phase_offset": list(offsets), "duty": duty, "swing": swing_type,
        "dt": DT, "t_end": T_END, "num_samples": int(t_np.shape[0]),
        "dtype": str(params.step_time.dtype),
    }
    record = {
        "t_query": float(t_np[idx]),
        "angles": {f"leg{i}": {"q1": float(v[0]), "q2": float(v[1])} for i, v in enumerate(q_query)},
        "lines": lines,
        "params": settings,
        "note": TUTORIAL_NOTE,
        "files": files,
    }
    write_json(files["json"], record)

    return {
        "t": t_np, "feet": feet, "q": q, "contacts": contacts,
        "t_query": float(t_np[idx]), "angles_at_query": q_query.tolist(),
        "header": header, "lines": lines, "params": settings, "files": files,
    }
