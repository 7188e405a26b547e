"""Simulate one gait on a robot and write everything a person needs to judge it.

:func:`simulate` (``quad-jax simulate``) runs the MJX rollout of a gait and writes::

    OUT/metrics.json         all rollout metrics + robot, seconds, gait parameters
    OUT/log.npz              the RolloutLog arrays (t, base_pos, q, tau, qpos, ...)
    OUT/base_trajectory.png  base x, z, pitch (+ y, roll, yaw for free bases) vs time
    OUT/joint_tracking.png   q vs q_des and torque vs +-limits, per joint
    OUT/foot_heights.png     foot heights with the contact phases shaded
    OUT/gait_diagram.png     measured contacts (filled) over the planned schedule
    OUT/video.mp4            offscreen render (skipped with a warning without OpenGL)

:func:`replay` (``quad-jax replay``) runs the same controller on native MuJoCo
(:mod:`quad_jax.sim.native`), in real time, in MuJoCo's passive viewer when a display
is available, headless otherwise, and prints the metrics.

Gait source: a gait YAML (:func:`quad_jax.gait.config.load_gait_file`, the tutorial's
format or a best gait written by :func:`quad_jax.gait.config.write_gait_file`) whose
``swing`` key picks the swing curve; without one, a built-in robot's shipped gait
(:mod:`quad_jax.robot.shipped_gaits`, ``quad_jax/robot/models/<name>_gait.yaml``, with its commanded
speed), else (a user robot spec) the robot's default trot.
A YAML ``leg`` section must match the robot's thigh/shank lengths.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from quad_jax.gait import config as gait_config
from quad_jax.robot import shipped_gaits
from quad_jax.gait.phase import contact_schedule
from quad_jax.core.console import say
from quad_jax.core.files import atomic_path, prepare_output_dir, write_json
from quad_jax.opt.start_gait import with_stable_timestep
from quad_jax.robot.loader import Robot, load_robot
from quad_jax.core.errors import ConfigError, RunFailed

DEFAULT_SECONDS = 4.0
MAX_SECONDS = 120.0  # longest simulate/replay horizon, s
_LEG_TOLERANCE = 1e-6  # m, YAML leg lengths vs the robot's
REQUIRED_METRICS = ("max_torque_fraction", "mean_forward_velocity", "distance",
                    "cost_of_transport", "fell")
PLOT_FILES = {
    "base_trajectory": "base_trajectory.png",
    "joint_tracking": "joint_tracking.png",
    "foot_heights": "foot_heights.png",
    "gait_diagram": "gait_diagram.png",
}


@dataclasses.dataclass
class SimulationSetup:
    """A validated robot + gait + horizon, ready to simulate."""

    robot: Robot
    params: object  # GaitParams
    swing_type: str
    seconds: float
    # the YAML path, "shipped gait of <robot> (<path>)" or "default trot of <robot>"
    gait_source: str
    sim: object  # the quad_jax.sim.rollout.Simulator (robot settled, horizon = seconds)
    commanded_speed: float | None = None  # m/s, from the gait file (written by optimize)


def metrics_warmup(seconds: float) -> float:
    """Start-up time left out of the metrics: the optimiser's ``sim.warmup`` when the
    horizon is at least twice as long, else none (s)."""
    from quad_jax.opt.config import SimSection

    warmup = SimSection.model_fields["warmup"].default
    return warmup if seconds >= 2 * warmup else 0.0


def planned_speed(params) -> float:
    """The body speed a gait's stance implies, ``step_length / (duty * step_time)``, m/s."""
    return float(params.step_length) / (float(params.duty) * float(params.step_time))


# Simulators built by prepare(), keyed by (robot, config): a repeated run of the same robot
# and horizon reuses the settled start state and the compiled rollout (quad_jax.sim.native).
_SIMULATORS: dict = {}
_MAX_SIMULATORS = 4


def simulator_for(robot: Robot, sim_config):
    """A cached :class:`~quad_jax.sim.rollout.Simulator` for ``robot`` and ``sim_config``."""
    from quad_jax.sim.rollout import Simulator

    key = (robot, sim_config)
    sim = _SIMULATORS.pop(key, None)
    if sim is None:
        sim = Simulator(robot, sim_config)
    _SIMULATORS[key] = sim  # most recent last
    while len(_SIMULATORS) > _MAX_SIMULATORS:
        _SIMULATORS.pop(next(iter(_SIMULATORS)))
    return sim



def prepare(robot, gait=None, seconds: float = DEFAULT_SECONDS,
            swing_type: str | None = None) -> SimulationSetup:
    """Load and validate the robot and the gait (no simulation yet).

    Args:
      robot: a built-in robot name (``planar``, ``go1``) or a robot spec YAML path,
        or an already loaded :class:`~quad_jax.robot.loader.Robot`.
      gait: a gait YAML path, or None: a built-in robot's shipped gait
        (:func:`quad_jax.robot.shipped_gaits.shipped_gait_of`), else the robot's default trot.
      seconds: simulated time after start-up, s (> 0).
      swing_type: ``sine`` / ``bezier``; overrides the YAML's ``swing`` key (default:
        the YAML's, or ``bezier`` for the default trot).

    Raises:
      RobotSpecError: bad robot name or spec.
      ConfigError: bad gait YAML (names the file and the field).
      ConfigError: seconds outside (0, MAX_SECONDS], unknown swing type, a ``leg``
        section that does not match the robot, or a gait the robot's legs cannot reach.
    """
    from quad_jax.gait.planner import SWING_TYPES
    from quad_jax.sim.rollout import SimConfig

    seconds = float(seconds)
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_SECONDS):
        raise ConfigError(f"--seconds must be in (0, {MAX_SECONDS:g}] s, got {seconds}")
    if swing_type is not None and swing_type not in SWING_TYPES:
        raise ConfigError(f"unknown swing type {swing_type!r}; allowed: {', '.join(SWING_TYPES)}")
    try:
        SimConfig(duration=seconds)  # validates the horizon
    except ValueError as err:
        raise ConfigError(f"--seconds {seconds}: {err}") from None
    robot = with_stable_timestep(robot if isinstance(robot, Robot) else load_robot(robot))
    spec = robot.spec
    source = None
    if gait is None:
        gait = shipped_gaits.shipped_gait_of(robot)
        if gait is not None:
            source = f"shipped gait of {spec.name} ({shipped_gaits.display_path(gait)})"
    if gait is None:
        swing = swing_type or SimConfig().swing_type
        sim = simulator_for(robot, SimConfig(duration=seconds, swing_type=swing,
                                             warmup=metrics_warmup(seconds)))
        check_standing(sim)
        trot = sim.default_gait()
        planned = float(trot.step_length / (trot.duty * trot.step_time))
        return SimulationSetup(robot, trot, swing, seconds,
                               f"default trot of {spec.name} (the tutorial's {planned:.2g} m/s "
                               "trot, not optimised for this robot: quad-jax optimize --robot "
                               "gives a walking gait)", sim)
    path = Path(gait)
    gait_file = gait_config.load_gait_file(path)
    raw = gait_config.read_yaml(path, "gait file")
    if "leg" in raw:
        robot_legs = list(zip(spec.l1, spec.l2))
        if any(abs(a - b) > _LEG_TOLERANCE for given, leg in zip(gait_file.leg.per_leg(), robot_legs)
               for a, b in zip(given, leg)):
            leg = gait_config.leg_config(spec.l1, spec.l2)
            raise ConfigError(
                f"gait file {str(path)!r}: leg section (l1={gait_file.leg.l1}, "
                f"l2={gait_file.leg.l2}) does not match robot {spec.name!r} (l1={leg.l1}, "
                f"l2={leg.l2}); fix or remove the 'leg' section")
    try:
        gait_config.check_legs_reachable(gait_file.gait, list(zip(spec.l1, spec.l2)),
                                         spec.depth_offsets)
    except ValueError as err:
        raise ConfigError(f"gait file {str(path)!r} on robot {spec.name!r}: {err}") from None
    params = gait_config.gait_params(gait_file.gait)
    swing = swing_type or gait_file.gait.swing
    sim = simulator_for(robot, SimConfig(duration=seconds, swing_type=swing,
                                         warmup=metrics_warmup(seconds)))
    check_standing(sim)
    return SimulationSetup(robot, params, swing, seconds, source or str(path), sim,
                           gait_file.commanded_speed)


def check_standing(sim) -> None:
    """Raise :class:`ConfigError` if the robot does not stand under its PD gains.

    Every rollout starts from the robot standing in its nominal pose; the stand test
    (:func:`quad_jax.robot.standing.stand_test`, longer than the simulator's settle, so that
    an instability that grows while standing shows) failing means no gait can start
    (gains too weak or unstable, torque limits too low, or the robot too heavy).
    """
    from quad_jax.robot.standing import stand_test

    problem = stand_test(sim.robot)["problem"]
    if problem is not None:
        raise ConfigError(problem)


def _gait_dict(params, swing: str) -> dict:
    return gait_config.gait_config_from_params(params, swing).model_dump(exclude_none=True)


def _metrics_record(setup: SimulationSetup, sim, metrics) -> dict:
    from quad_jax.sim.rollout import metrics_to_python

    record = metrics_to_python(metrics)
    missing = [k for k in REQUIRED_METRICS if k not in record]
    if missing:  # pragma: no cover - guards against a change in rollout_metrics
        raise KeyError(f"rollout metrics lack {missing}")
    record.update({
        "robot": setup.robot.spec.name,
        "seconds": setup.seconds,
        "control_dt": sim.control_dt,
        "num_steps": sim.num_steps,
        "swing_type": setup.swing_type,
        "gait_source": setup.gait_source,
        "warmup": sim.config.warmup,
        "commanded_speed": setup.commanded_speed,
        "planned_speed": planned_speed(setup.params),
        "gait": _gait_dict(setup.params, setup.swing_type),
    })
    return record


def rollout_label(sim) -> str:
    """Which rollout a plot or video shows (the nominal model, no push, its horizon)."""
    return f"nominal model, no push, {sim.num_steps * sim.control_dt:g} s"


def write_rollout_plots(log_dict: dict, sim, out_dir: Path, params=None,
                        commanded_speed: float | None = None) -> dict:
    """The four rollout plots of a nominal, unpushed log; returns ``{name: path}``."""
    from quad_jax.jobs import plots

    out_dir = Path(out_dir)
    label = rollout_label(sim)
    files = {}
    files["base_trajectory"] = plots.plot_base_trajectory(
        log_dict, out_dir / PLOT_FILES["base_trajectory"],
        free_base=sim.robot.spec.base_joints == "free",
        title=f"Base trajectory ({sim.robot.spec.name})", commanded_speed=commanded_speed,
        warmup=sim.config.warmup, subtitle=label)
    files["joint_tracking"] = plots.plot_joint_tracking(
        log_dict, out_dir / PLOT_FILES["joint_tracking"],
        limits=np.asarray(sim.robot.spec.torque_limits, dtype=float),
        title=f"Joint tracking and torques ({sim.robot.spec.name})", subtitle=label)
    files["foot_heights"] = plots.plot_foot_heights(
        log_dict, out_dir / PLOT_FILES["foot_heights"],
        foot_radius=np.asarray(sim.robot.foot_radii, dtype=float), subtitle=label)
    reference = None
    if params is not None:
        t_start = np.asarray(log_dict["t"]) - sim.control_dt
        reference = np.asarray(contact_schedule(
            t_start, params.step_time, params.offsets, params.duty))
    files["gait_diagram"] = plots.plot_gait_diagram(
        log_dict["t"], log_dict["contacts"], out_dir / PLOT_FILES["gait_diagram"],
        title="Gait diagram: measured contacts (filled) vs planned stance (outlined)",
        reference=reference, reference_label="planned stance", contacts_label="measured contact",
        subtitle=label)
    return {k: str(v) for k, v in files.items()}


def speed_overlay(log_dict: dict, sim, commanded_speed: float | None = None):
    """The video's time / forward-speed text for a log (see :mod:`quad_jax.sim.render`)."""
    from quad_jax.sim import render

    return render.time_speed_overlay(np.asarray(log_dict["t"]),
                                     np.asarray(log_dict["base_vel"])[:, 0],
                                     commanded_speed=commanded_speed, warmup=sim.config.warmup)


def run(setup: SimulationSetup, out_dir, video: bool = True, progress: bool = True,
        fps: int = 30, video_size: tuple[int, int] = (640, 480)) -> dict:
    """Simulate a prepared setup with MJX and write the outputs (see module doc).

    Returns:
      ``{"metrics": <metrics.json content>, "files": {name: path}, "timings": {...},
      "video_skipped": reason or None}``.
    """
    import jax

    out_dir = prepare_output_dir(out_dir)
    timings = {}
    name = setup.robot.spec.name
    say(progress, f"[simulate] robot {name}, gait: {setup.gait_source}, swing {setup.swing_type}")
    sim = setup.sim
    from quad_jax.sim import native

    rate = f"{sim.num_steps} control steps at {1.0 / sim.control_dt:.0f} Hz"
    t0 = time.perf_counter()
    if native.is_compiled(sim, setup.params):
        say(progress, f"[simulate] MJX rollout already compiled ({rate})")
    else:
        say(progress, f"[simulate] compiling the MJX rollout ({rate})...")
    compiled = native.compiled_rollout(sim, setup.params)
    timings["compile_s"] = time.perf_counter() - t0
    say(progress, f"[simulate]   ready in {timings['compile_s']:.1f} s")
    say(progress, f"[simulate] simulating {setup.seconds:g} s...")
    t0 = time.perf_counter()
    log, metrics = compiled(setup.params, None, None)
    log = jax.tree.map(np.asarray, jax.block_until_ready(log))
    timings["simulate_s"] = time.perf_counter() - t0
    steps = sim.num_steps * sim.config.control_decimation
    say(progress, f"[simulate]   done in {timings['simulate_s']:.1f} s "
                   f"({steps / max(timings['simulate_s'], 1e-9):,.0f} physics steps/s)")

    record = _metrics_record(setup, sim, metrics)
    files = {}
    metrics_path = write_json(out_dir / "metrics.json", record)
    files["metrics"] = str(metrics_path)
    bad = [k for k in REQUIRED_METRICS if not math.isfinite(record[k])]
    if bad:
        raise RunFailed(f"the simulation of {setup.gait_source} on {name!r} produced non-finite "
                        f"{', '.join(bad)} (see {metrics_path}); the gait or the robot's "
                        "timestep / gains make the physics diverge")
    log_dict = log._asdict()
    log_path = out_dir / "log.npz"
    with atomic_path(log_path) as tmp:
        np.savez_compressed(tmp, **log_dict)
    files["log"] = str(log_path)
    say(progress, "[simulate] writing plots...")
    files.update(write_rollout_plots(log_dict, sim, out_dir, setup.params,
                                     setup.commanded_speed))

    video_skipped = None
    if video:
        from quad_jax.sim import render

        video_path = out_dir / "video.mp4"
        say(progress, f"[simulate] rendering the video ({fps} fps)...")
        t0 = time.perf_counter()
        try:
            render.render_video(setup.robot.mj_model, log.qpos, 1.0 / sim.control_dt,
                                video_path, fps=fps, width=video_size[0],
                                height=video_size[1], track_body=setup.robot.base_body_id,
                                progress=progress,
                                overlay=speed_overlay(log_dict, sim, setup.commanded_speed))
        except render.RenderError as err:
            video_skipped = str(err)
            warnings.warn(f"video skipped: {err}", RuntimeWarning, stacklevel=2)
            say(progress, "[simulate]   video skipped: no working OpenGL backend")
        else:
            files["video"] = str(video_path)
        timings["render_s"] = time.perf_counter() - t0
    else:
        video_skipped = "disabled (--no-video)"
    for key in ("metrics", "log", *PLOT_FILES, "video"):
        if key in files:
            say(progress, f"[simulate] wrote {files[key]}")
    say(progress, "[simulate] " + summary_line(record))
    return {"metrics": record, "files": files, "timings": timings, "video_skipped": video_skipped}


def summary_line(metrics: dict) -> str:
    """One line with the headline metrics."""
    fell = metrics.get("fell", 0.0) > 0.5
    status = f"FELL at {metrics.get('fall_time', float('nan')):.2f} s" if fell else "did not fall"
    speeds = []
    if metrics.get("commanded_speed") is not None:
        speeds.append(f"commanded {metrics['commanded_speed']:.3f}")
    if metrics.get("planned_speed") is not None:
        speeds.append(f"planned {metrics['planned_speed']:.3f}")
    after = f" after the first {metrics['warmup']:g} s" if metrics.get("warmup") else ""
    target = f" ({', '.join(speeds)} m/s)" if speeds else ""
    return (f"v = {metrics['mean_forward_velocity']:.3f} m/s{after}{target}, "
            f"distance {metrics['distance']:.3f} m, "
            f"CoT {metrics['cost_of_transport']:.3f}, max torque "
            f"{100 * metrics['max_torque_fraction']:.0f}% of limit, {status}")


def simulate(robot, gait=None, seconds: float = DEFAULT_SECONDS, out_dir="results/simulate",
             swing_type: str | None = None, video: bool = True, progress: bool = True,
             fps: int = 30, video_size: tuple[int, int] = (640, 480)) -> dict:
    """Simulate a gait on a robot with MJX and write metrics, log, plots and video.

    Args:
      robot: ``planar``, ``go1`` or a robot spec YAML path.
      gait: a gait YAML path (``swing`` key picks sine/bezier), or None for a built-in
        robot's shipped gait (a user robot's default trot).
      seconds: simulated time, s.
      out_dir: output folder (created).
      swing_type: override the swing curve (``sine`` / ``bezier``).
      video: render ``video.mp4`` (skipped with a warning if no OpenGL works).
      progress: print the stages and a frame progress bar.
      fps, video_size: video frame rate and ``(width, height)`` in pixels.

    Returns:
      ``{"metrics", "files", "timings", "video_skipped"}`` (see :func:`run`); the
      metrics are those written to ``metrics.json``.

    Raises:
      RobotSpecError, ConfigError, ValueError: see :func:`prepare`.
    """
    return run(prepare(robot, gait, seconds, swing_type), out_dir, video=video,
               progress=progress, fps=fps, video_size=video_size)


def has_display() -> bool:
    """Whether a window can be opened (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def replay(robot, gait=None, seconds: float = DEFAULT_SECONDS, realtime: bool = True,
           swing_type: str | None = None, display: bool | None = None,
           progress: bool = True) -> dict:
    """Run the controller on native MuJoCo (C), in the passive viewer if possible.

    Args:
      robot, gait, seconds, swing_type: as for :func:`simulate`.
      realtime: keep wall-clock time in step with simulated time.
      display: open the viewer; default: when ``DISPLAY``/``WAYLAND_DISPLAY`` is set.
        Without one (or if the viewer fails to open) the rollout runs headless.
      progress: print what happens and the metrics.

    Returns:
      The native rollout's metrics (plain floats) plus ``robot``, ``seconds`` and
      ``headless``.
    """
    return replay_setup(prepare(robot, gait, seconds, swing_type), realtime=realtime,
                        display=display, progress=progress)


def replay_setup(setup: SimulationSetup, realtime: bool = True, display: bool | None = None,
                 progress: bool = True) -> dict:
    """:func:`replay` for a prepared setup."""
    from quad_jax.sim import native

    sim = setup.sim
    display = has_display() if display is None else display
    viewer = None
    if display:
        try:
            viewer = native.launch_viewer(sim)
        except Exception as err:  # noqa: BLE001 - no GL / window system
            say(progress, f"[replay] could not open the viewer ({type(err).__name__}: {err}); "
                           "running headless")
    else:
        say(progress, "[replay] no display (DISPLAY/WAYLAND_DISPLAY unset): running headless")
    mode = "real time" if realtime else "as fast as possible"
    say(progress, f"[replay] native MuJoCo, robot {setup.robot.spec.name}, gait: "
                   f"{setup.gait_source}, {setup.seconds:g} s, {mode}")
    t0 = time.perf_counter()
    try:
        _, metrics = native.native_rollout(sim, setup.params, realtime=realtime, viewer=viewer)
    finally:
        if viewer is not None:
            viewer.close()
    wall = time.perf_counter() - t0
    metrics = dict(metrics)
    metrics.update(robot=setup.robot.spec.name, seconds=setup.seconds,
                   headless=viewer is None, wall_time_s=wall, warmup=sim.config.warmup,
                   commanded_speed=setup.commanded_speed,
                   planned_speed=planned_speed(setup.params))
    if progress:
        print(f"[replay] finished in {wall:.2f} s wall time; metrics:")
        for key, value in metrics.items():
            if isinstance(value, float):
                print(f"  {key:24s} {value: .4f}")
        print("[replay] " + summary_line(metrics))
        sys.stdout.flush()
    return metrics


__all__ = ["simulate", "replay", "prepare", "run", "replay_setup", "write_rollout_plots",
           "SimulationSetup", "REQUIRED_METRICS"]
