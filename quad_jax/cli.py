"""The ``quad-jax`` command line.

Each subcommand is one ``_add_<name>_parser(subparsers)`` function listed in
:data:`SUBCOMMANDS`; it builds its parser and sets ``func`` to a handler
``_cmd_<name>(args) -> int``. To add a subcommand, write both functions and
append the builder to :data:`SUBCOMMANDS`. Handlers import heavy modules (JAX,
matplotlib, MuJoCo) inside themselves so that ``quad-jax --help`` stays fast.

Exit codes: 0 success; 1 a run that finished without a usable result, or an
internal error; 2 bad input (a usage, config, robot, checkpoint or output-folder
error); 128 + signal for a run stopped by a signal (130 Ctrl-C / SIGINT, 143 SIGTERM;
``optimize`` then writes its checkpoint, best gait and an "interrupted" summary first).
Every failure is one line on stderr, never a traceback
(``QUAD_JAX_DEBUG=1`` shows the traceback of an internal error).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from quad_jax.core.errors import ConfigError, RunFailed, RunInterrupted

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def _add_demo_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "demo",
        help="reproduce the tutorial's trot demo (foot paths, joint angles, gait diagram)",
        description="Sample the tutorial's trot for 2 s with the JAX planner and IK, write "
                    "foot_trajectories.png, joint_angles.png, gait_diagram.png and demo.json, "
                    "and print the joint angles at t = 1.25 s.",
    )
    parser.add_argument("--out", default="results/seed_demo", metavar="DIR",
                        help="output folder (default: %(default)s)")
    parser.add_argument("--config", default=None, metavar="YAML",
                        help="gait config in the tutorial's format, e.g. configs/gait_config.yaml "
                             "(default: the tutorial's values)")
    parser.set_defaults(func=_cmd_demo)
    return parser


def _cmd_demo(args) -> int:
    from quad_jax.jobs.demo import run_seed_demo

    result = run_seed_demo(args.out, config_path=args.config)
    print(f"wrote {', '.join(result['files'].values())}")
    return EXIT_OK


def _add_robot_gait_arguments(parser) -> None:
    parser.add_argument("--robot", default="planar", metavar="{planar,go1,PATH/robot.yaml}",
                        help="built-in robot name or a robot spec YAML (default: %(default)s)")
    parser.add_argument("--gait", default=None, metavar="GAIT.yaml",
                        help="gait YAML (tutorial format or a best gait written by optimise; its "
                             "'swing' key picks sine/bezier; default: a built-in robot's shipped, "
                             "verified gait, quad_jax/robot/models/<robot>_gait.yaml, with its commanded "
                             "speed; a user robot spec's default trot)")
    parser.add_argument("--seconds", type=float, default=4.0, metavar="S",
                        help="simulated time, s (default: %(default)s)")
    parser.add_argument("--swing", choices=("sine", "bezier"), default=None,
                        help="override the gait's swing curve")


def _usage_error(message: str):
    return ConfigError(message)


def _prepare_simulation(args):
    """Load robot + gait for simulate/replay (raises on bad input)."""
    from quad_jax.jobs import simulate

    return simulate.prepare(args.robot, args.gait, args.seconds, args.swing)


def _add_simulate_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "simulate",
        help="simulate a gait with MJX; write metrics, log, plots and a video",
        description="Run one gait on a robot with MJX and write metrics.json, log.npz, "
                    "base_trajectory.png, joint_tracking.png, foot_heights.png, "
                    "gait_diagram.png and video.mp4 (skipped with a warning without OpenGL).",
    )
    _add_robot_gait_arguments(parser)
    parser.add_argument("--no-video", action="store_true", help="do not render video.mp4")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.set_defaults(func=_cmd_simulate)
    return parser


def _cmd_simulate(args) -> int:
    from quad_jax.jobs import simulate
    from quad_jax.core.files import prepare_output_dir

    setup = _prepare_simulation(args)
    prepare_output_dir(args.out)
    simulate.run(setup, args.out, video=not args.no_video, progress=True)
    return EXIT_OK


def _add_replay_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "replay",
        help="run a gait on native MuJoCo, in the viewer when a display exists",
        description="Run the same controller on native MuJoCo (C), in real time, in MuJoCo's "
                    "passive viewer when DISPLAY/WAYLAND_DISPLAY is set (headless otherwise), "
                    "and print the metrics.",
    )
    _add_robot_gait_arguments(parser)
    parser.add_argument("--no-realtime", action="store_true",
                        help="run as fast as possible instead of in real time")
    parser.set_defaults(func=_cmd_replay)
    return parser


def _cmd_replay(args) -> int:
    from quad_jax.jobs import simulate

    setup = _prepare_simulation(args)
    simulate.replay_setup(setup, realtime=not args.no_realtime, progress=True)
    return EXIT_OK


def _add_optimize_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "optimize",
        help="optimise a gait with batched MJX rollouts (the main job)",
        description="Optimise gait parameters (step length/height, Bezier swing, period, duty, "
                    "body height) for a commanded speed, verify the best gait on unseen "
                    "randomised models and in native MuJoCo, and write config.yaml, "
                    "history.csv, best_gait.yaml, summary.json, plots and video.mp4 under --out. "
                    "Without --config: the planar robot's trot for 1.0 m/s.",
    )
    parser.add_argument("--config", default=None, metavar="CFG.yaml",
                        help="optimiser config (default: built-in, = configs/optimize_trot.yaml)")
    parser.add_argument("--robot", default=None, metavar="{planar,go1,PATH/robot.yaml}",
                        help="override the config's robot")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set optimizer.iterations=80 "
                             "(repeatable; values are YAML)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its checkpoint.npz (same config "
                             "options required), e.g. one stopped by Ctrl-C or SIGTERM")
    parser.add_argument("--force", action="store_true",
                        help="overwrite a run already in --out (without it, a folder that "
                             "holds a run is refused)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run of the whole pipeline in about a minute on a CPU "
                             "(4 iterations of 4 candidates, short rollouts, a small selection "
                             "and verification, no video; QUICK_OVERRIDES in "
                             "quad_jax/opt/config.py); --set still overrides it")
    parser.add_argument("--devices", default=None, metavar="N",
                        help="CPU devices to split the population over (XLA host devices): "
                             "'auto' = one per CPU core (default: the config's 'devices', "
                             "else auto); recorded in config.yaml")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.set_defaults(func=_cmd_optimize)
    return parser


def _requested_devices(option: str | None, configured: int | None) -> int | None:
    """``--devices`` (a count, or 'auto' = one per core), else the config's ``devices``;
    None when neither asks for a count."""
    if option is None:
        return configured
    if option == "auto":
        return os.cpu_count() or 1
    if option.isdigit() and 1 <= int(option) <= 1024:
        return int(option)
    raise _usage_error(f"--devices must be 'auto' or an integer in [1, 1024], got {option!r}")


def _request_host_devices(count: int) -> None:
    """Ask XLA for ``count`` CPU devices (only possible before JAX's backend starts)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if count > 1 and "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = flags + f" --xla_force_host_platform_device_count={count}"


def _cmd_optimize(args) -> int:
    from quad_jax.opt.config import load_optimize_config

    # The config is read before JAX's backend starts: its 'devices' sets the device count
    # (one per core by default). Once the backend runs (a second call in one process),
    # the count is what it is, and run_optimization refuses a config that asks otherwise.
    cfg = load_optimize_config(args.config, args.set, robot=args.robot, quick=args.quick)
    requested = _requested_devices(args.devices, cfg.devices)
    if not _jax_backend_started():
        _request_host_devices(requested or os.cpu_count() or 1)
    cfg = cfg.model_copy(update={"devices": requested})
    from quad_jax.core.cache import enable_compilation_cache
    from quad_jax.jobs.optimize import run_optimization

    enable_compilation_cache()
    run_optimization(cfg, args.out, resume=args.resume, force=args.force, progress=True,
                     quick=args.quick)
    return EXIT_OK


def _jax_backend_started() -> bool:
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge._backends)
    except (ImportError, AttributeError):  # private API moved: assume started, change nothing
        return True


# Builders of the subcommands, in the order `--help` lists them.
def _add_robot_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "robot", help="inspect a robot: derived mapping, kinematic check, stand test, speed",
        description="Robot tools.")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True,
                                    parser_class=_OneLineParser)
    check = actions.add_parser(
        "check", help="print what the loader derives for a robot and whether it can stand",
        description="Load a robot spec and print the joint mapping and leg geometry derived "
                    "from its MJCF, the leg model's check against MuJoCo's kinematics, the "
                    "changes made for MJX, a 2 s stand test, MJX physics steps/s on this "
                    "machine, the PD gains with the suggested ones and the suggested commanded "
                    "speed. With --out, also robot_check.json and robot_check.png (the robot "
                    "in its nominal stance with the leg frames).")
    check.add_argument("robot", metavar="{planar,go1,SPEC.yaml}",
                       help="built-in robot name or a robot spec YAML")
    check.add_argument("--out", default=None, metavar="DIR", help="output folder")
    check.add_argument("--no-timing", action="store_true", help="skip the MJX timing")
    check.set_defaults(func=_cmd_robot_check)
    return parser


def _cmd_robot_check(args) -> int:
    from quad_jax.jobs import robot_check
    from quad_jax.core.files import prepare_output_dir, write_json
    from quad_jax.opt.start_gait import with_stable_timestep
    from quad_jax.robot.loader import load_robot

    robot = with_stable_timestep(load_robot(args.robot))
    out = None if args.out is None else prepare_output_dir(args.out)
    report = robot_check.check_robot(robot, timing=not args.no_timing)
    print(robot_check.format_report(report))
    if out is not None:
        write_json(out / "robot_check.json", report)
        robot_check.write_picture(robot, out / "robot_check.png")
        print(f"wrote {out / 'robot_check.json'} and {out / 'robot_check.png'}")
    # a robot that cannot stand is a spec that does not work: the same exit as other bad input
    return EXIT_OK if report["stand_test"]["problem"] is None else EXIT_USAGE


SUBCOMMANDS = [
    _add_optimize_parser,
    _add_demo_parser,
    _add_simulate_parser,
    _add_replay_parser,
    _add_robot_parser,
]


class _OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (and exit 2)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = _OneLineParser(
        prog="quad-jax",
        description="Differentiable, vectorised gait planning and optimisation for quadrupeds.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_OneLineParser)
    for add_parser in SUBCOMMANDS:
        add_parser(subparsers)
    return parser


def _bad_input_types() -> tuple:
    """Exception types that mean bad input (exit 2), from the modules already imported."""
    types = [ConfigError]
    robot = sys.modules.get("quad_jax.robot.loader")
    if robot is not None:
        types.append(robot.RobotSpecError)
    return tuple(types)


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 2000 else text[:2000] + " ..."


def _run_handler(args) -> int:
    """Call the subcommand's handler; every failure becomes one line and an exit code."""
    prefix = f"quad-jax {args.command}: error:"
    try:
        return int(args.func(args) or EXIT_OK)
    except RunInterrupted as err:  # a clean stop: the message says what was written
        print(f"quad-jax {args.command}: {_one_line(err)}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"quad-jax {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:  # noqa: BLE001 - the one error boundary of the CLI
        if isinstance(err, _bad_input_types()):
            print(f"{prefix} {_one_line(err)}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(err, OSError):
            where = f" ({err.filename})" if getattr(err, "filename", None) else ""
            print(f"{prefix} cannot write or read a file{where}: {err.strerror or err}",
                  file=sys.stderr)
            return EXIT_USAGE
        if isinstance(err, RunFailed):
            print(f"{prefix} {_one_line(err)}", file=sys.stderr)
            return EXIT_FAILED
        if os.environ.get("QUAD_JAX_DEBUG"):
            raise
        print(f"{prefix} internal error: {type(err).__name__}: {_one_line(err)} "
              "(QUAD_JAX_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_FAILED


class _StderrLines(logging.Handler):
    """Each record's message as one line on the current ``sys.stderr``."""

    def emit(self, record: logging.LogRecord) -> None:
        print(record.getMessage(), file=sys.stderr)


def _show_robot_messages() -> None:
    """Print what loading a robot derived, chose or changed (INFO) and its warnings."""
    logger = logging.getLogger("quad_jax.robot.loader")
    if not any(isinstance(h, _StderrLines) for h in logger.handlers):
        logger.addHandler(_StderrLines())
        logger.setLevel(logging.INFO)


def main(argv=None) -> int:
    """Run ``quad-jax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    _show_robot_messages()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or a usage error: argparse has printed the message
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    return _run_handler(args)


if __name__ == "__main__":
    sys.exit(main())
