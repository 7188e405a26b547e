"""The asymmetric test robot with its knees pointing each of four ways: falls and foot slip.

``tests/robots/asymmetric.xml`` has front knees pointing backward and hind knees forward
(``><``). This script writes three variants that differ only in the knee directions (the
knee and hip joint ranges swapped between the front and hind classes): all backward
(``<<``), all forward (``>>``) and front forward, hind backward (``<>``). For each it runs
the starting trot of ``quad-jax optimize`` (``initial_gait``) in native MuJoCo on the
nominal model with every geom's sliding friction set to each of ``--frictions``, and
reports whether it falls, the mean contact-foot speed (slip), and that speed in each fifth
of the stance phase, per leg. Writes ``knee_directions.json``.

    python experiments/knee_directions.py --out results/knee_directions
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROBOT = Path(__file__).resolve().parents[1] / "tests" / "robots" / "asymmetric.xml"
SPEC = ROBOT.with_suffix(".yaml")
FRONT_BACKWARD = ('<default class="front_hip"><joint range="-1.0 3.0"/>',
                  '<joint range="-2.7 -0.5"/><motor ctrlrange="-35 35"/>')
FRONT_FORWARD = ('<default class="front_hip"><joint range="-3.0 1.0"/>',
                 '<joint range="0.5 2.7"/><motor ctrlrange="-35 35"/>')
HIND_FORWARD = ('<default class="hind_hip"><joint range="-3.0 1.0"/>',
                '<joint range="0.5 2.7"/><motor ctrlrange="-40 40"/>')
HIND_BACKWARD = ('<default class="hind_hip"><joint range="-1.0 3.0"/>',
                 '<joint range="-2.7 -0.5"/><motor ctrlrange="-40 40"/>')
VARIANTS = {"><": (FRONT_BACKWARD, HIND_FORWARD), "<<": (FRONT_BACKWARD, HIND_BACKWARD),
            ">>": (FRONT_FORWARD, HIND_FORWARD), "<>": (FRONT_FORWARD, HIND_BACKWARD)}
NAMES = {"><": "inward", "<<": "backward", ">>": "forward", "<>": "outward"}


def write_variant(knees: str, folder: Path) -> Path:
    """The asymmetric robot with knees ``knees`` (front, hind) as a spec in ``folder``."""
    xml = ROBOT.read_text()
    front, hind = VARIANTS[knees]
    for old, new in zip(VARIANTS["><"][0] + VARIANTS["><"][1], front + hind):
        xml = xml.replace(old, new)
    name = f"asymmetric_{NAMES[knees]}"
    (folder / f"{name}.xml").write_text(xml)
    spec = folder / f"{name}.yaml"
    spec.write_text(SPEC.read_text().replace("mjcf: asymmetric.xml", f"mjcf: {name}.xml"))
    return spec


def slip_by_stance_fifth(log, params, valid_from: float) -> list:
    """Per leg, the mean horizontal speed of a foot in contact in each fifth of its planned
    stance, m/s (after ``valid_from`` s, before a fall)."""
    from quad_jax.gait.phase import leg_phases

    t, feet, contact = np.asarray(log.t), np.asarray(log.feet_pos), np.asarray(log.contacts)
    speed = np.linalg.norm(np.diff(feet[..., :2], axis=0), axis=-1) / (t[1] - t[0])
    phase = np.array([np.asarray(leg_phases(s, params.step_time, params.offsets)) for s in t[1:]])
    phase = phase / float(params.duty)  # 0..1 over the stance
    keep = (t[1:] > valid_from) & np.asarray(log.valid)[1:]
    rows = []
    for leg in range(4):
        row = []
        for k in range(5):
            sel = keep & contact[1:, leg] & (phase[:, leg] >= k / 5) & (phase[:, leg] < (k + 1) / 5)
            row.append(round(float(np.mean(speed[sel, leg])), 3) if np.any(sel) else None)
        rows.append(row)
    return rows


def run_variant(spec: Path, friction: float, seconds: float) -> dict:
    from quad_jax.opt.config import OptimizeConfig
    from quad_jax.opt.start_gait import initial_gait
    from quad_jax.robot.loader import load_robot
    from quad_jax.sim.native import native_rollout
    from quad_jax.sim.rollout import SimConfig, Simulator

    robot = load_robot(spec)
    robot.mj_model.geom_friction[:, 0] = friction
    sim = Simulator(robot, SimConfig(duration=seconds, warmup=1.0))
    params = initial_gait(sim, OptimizeConfig())
    log, metrics = native_rollout(sim, params)
    valid = np.asarray(log.valid)
    return {"friction": friction, "fell": bool(metrics["fell"]),
            "fell_at_s": None if valid.all() else float(np.asarray(log.t)[valid.sum()]),
            "mean_forward_velocity": metrics["mean_forward_velocity"],
            "foot_slip": metrics["foot_slip"],
            "slip_by_stance_fifth": slip_by_stance_fifth(log, params, 1.0)}


def main(argv=None) -> int:
    from quad_jax.core.files import prepare_output_dir, write_json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--frictions", type=float, nargs="+", default=[0.7, 0.8, 0.9, 1.0])
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args(argv)
    out = prepare_output_dir(args.out)
    results = {}
    for knees in VARIANTS:
        spec = write_variant(knees, out)
        results[knees] = [run_variant(spec, f, args.seconds) for f in args.frictions]
        for r in results[knees]:
            print(f"{knees} ({NAMES[knees]}) friction {r['friction']:.2f}: "
                  f"{'FALLS at %.2f s' % r['fell_at_s'] if r['fell'] else 'no fall'}, "
                  f"v {r['mean_forward_velocity']:.3f} m/s, slip {r['foot_slip']:.3f} m/s")
    command = "python experiments/knee_directions.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_json(out / "knee_directions.json", {"command": command, "variants": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
