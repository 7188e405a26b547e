"""Where in the gait cycle a gait spends its energy: joint work and foot forces by phase.

Runs one gait on native MuJoCo (the nominal model, no push) and bins, by each leg's own
phase (stance on ``[0, duty)``, swing after), the joints' positive and negative work as
shares of the cost of transport (:func:`quad_jax.sim.energy.energy_by_phase`) and the feet's
normal contact force. It answers "why does this gait cost what it costs": e.g. negative
knee work piled up just after touch-down with a force peak several times the weight
share a stance foot carries on average (``m g / (4 duty)``) is a landing impact, not
steady support.

Writes ``DIR/energy_by_phase.json`` and ``DIR/energy_by_phase.png`` and prints a table.

Usage:
    python experiments/energy_by_phase.py --gait runs/trot_planar/best_gait.yaml \
        --out results/energy_by_phase
    python experiments/energy_by_phase.py --robot go1 --out results/energy_go1  # shipped gait
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

# Early stance that counts as the landing: the first 10 % of the phase.
LANDING_PHASE = 0.1


def analyse(robot: str, gait: str | None, seconds: float, warmup: float, bins: int) -> dict:
    """Run the gait natively and resolve its work and foot forces over the phase.

    Args:
      robot: built-in robot name or robot spec YAML.
      gait: gait YAML (None: a built-in robot's shipped gait, a user robot's default trot;
        see :func:`quad_jax.jobs.simulate.prepare`).
      seconds: simulated time, s.
      warmup: start of the measured window, s (as the optimiser's ``sim.warmup``).
      bins: equal phase bins over ``[0, 1)``.

    Returns:
      A JSON-ready dict: metrics, per-role work arrays, normal force per bin, landing summary.
    """
    import jax
    import jax.numpy as jnp

    from quad_jax.gait import gaits
    from quad_jax.sim import native
    from quad_jax.jobs import simulate
    from quad_jax.gait.phase import leg_phases
    from quad_jax.sim.energy import energy_by_phase
    from quad_jax.sim.rollout import GRAVITY, SimConfig

    if not 0.0 <= warmup < seconds:
        raise ValueError(f"warmup must lie in [0, seconds={seconds}), got {warmup}")
    if bins < 2:
        raise ValueError(f"bins must be at least 2, got {bins}")
    setup = simulate.prepare(robot, gait, seconds=seconds)
    sim = simulate.simulator_for(setup.robot, SimConfig(duration=seconds, warmup=warmup,
                                                         swing_type=setup.swing_type))
    params = setup.params
    forces = np.zeros((sim.num_steps, gaits.NUM_LEGS))

    def record(i, data):
        forces[i] = native.foot_normal_forces(sim, data)

    log, metrics = native.native_rollout(sim, params, observer=record)
    jlog = jax.tree.map(jnp.asarray, log)
    work = {k: np.asarray(v, float) for k, v in energy_by_phase(
        jlog, {k: jnp.asarray(v) for k, v in metrics.items()}, sim, params, bins).items()}

    t_start = log.t - sim.control_dt
    phases = np.asarray(jax.vmap(lambda t: leg_phases(t, params.step_time, params.offsets))(
        jnp.asarray(t_start)))
    measured = (log.t > warmup + 0.5 * sim.control_dt) & log.valid
    index = np.clip(np.floor(phases * bins).astype(int), 0, bins - 1)[measured]
    counts = np.zeros(bins)
    force_sum = np.zeros(bins)
    contact_sum = np.zeros(bins)
    np.add.at(counts, index.ravel(), 1.0)
    np.add.at(force_sum, index.ravel(), forces[measured].ravel())
    np.add.at(contact_sum, index.ravel(), log.contacts[measured].ravel().astype(float))
    mean_force = force_sum / np.maximum(counts, 1.0)

    duty = float(params.duty)
    centres = (np.arange(bins) + 0.5) / bins
    landing = centres < LANDING_PHASE
    # the mean force a foot must push with while in stance to carry the weight over a cycle
    weight_share = float(sim.total_mass) * GRAVITY / (gaits.NUM_LEGS * duty)
    knee_negative = work["knee_negative"]
    return {
        "robot": setup.robot.spec.name,
        "gait": setup.gait_source,
        "seconds": seconds,
        "warmup": warmup,
        "step_time": float(params.step_time),
        "duty": duty,
        "mean_forward_velocity": metrics["mean_forward_velocity"],
        "cost_of_transport": metrics["cost_of_transport"],
        "fell": metrics["fell"],
        "phase_bins": centres.tolist(),
        "work": {k: v.tolist() for k, v in work.items()},
        "work_totals": {k: float(v.sum()) for k, v in work.items()},
        "mean_normal_force": mean_force.tolist(),
        "contact_fraction": (contact_sum / np.maximum(counts, 1.0)).tolist(),
        "landing": {
            "phase": LANDING_PHASE,
            "knee_negative_share": float(knee_negative[landing].sum()
                                         / max(knee_negative.sum(), 1e-12)),
            "knee_negative": float(knee_negative[landing].sum()),
            "peak_normal_force": float(mean_force.max()),
            "peak_phase": float(centres[int(np.argmax(mean_force))]),
            "weight_share": weight_share,
            "peak_over_weight_share": float(mean_force.max() / weight_share),
        },
    }


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres = np.asarray(result["phase_bins"])
    width = 1.0 / len(centres)
    roles = sorted({k.rsplit("_", 1)[0] for k in result["work"]})
    fig, (ax_w, ax_f) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    bottom_pos = np.zeros_like(centres)
    bottom_neg = np.zeros_like(centres)
    for role, colour in zip(roles, ("tab:blue", "tab:orange", "tab:green")):
        pos = np.asarray(result["work"][f"{role}_positive"])
        neg = np.asarray(result["work"][f"{role}_negative"])
        ax_w.bar(centres, pos, width, bottom=bottom_pos, color=colour, label=f"{role} +")
        ax_w.bar(centres, -neg, width, bottom=-bottom_neg, color=colour, alpha=0.5,
                 label=f"{role} -")
        bottom_pos, bottom_neg = bottom_pos + pos, bottom_neg + neg
    ax_w.axhline(0.0, color="k", lw=0.5)
    ax_w.set_ylabel("share of CoT (+ drives, - brakes)")
    ax_w.set_title(f"{result['robot']}: v {result['mean_forward_velocity']:.3f} m/s, "
                   f"CoT {result['cost_of_transport']:.3f}")
    ax_w.legend(fontsize=8, ncol=len(roles))
    ax_f.plot(centres, result["mean_normal_force"], "k.-", label="mean normal force")
    ax_f.axhline(result["landing"]["weight_share"], color="gray", ls="--",
                 label="weight share m g / (4 duty)")
    for ax in (ax_w, ax_f):
        ax.axvspan(result["duty"], 1.0, color="0.9", zorder=-1)
    ax_f.set_xlabel("leg phase (stance from 0, swing shaded)")
    ax_f.set_ylabel("N")
    ax_f.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="planar")
    ap.add_argument("--gait", default=None,
                    help="gait YAML (default: a built-in robot's shipped gait, else its trot)")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--warmup", type=float, default=1.0)
    ap.add_argument("--bins", type=int, default=20)
    ap.add_argument("--out", default="results/energy_by_phase")
    args = ap.parse_args(argv)
    try:
        result = analyse(args.robot, args.gait, args.seconds, args.warmup, args.bins)
    except ValueError as err:  # bad gait file, robot or option: a clear message
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "energy_by_phase.json").write_text(json.dumps(result, indent=2))
    plot(result, out / "energy_by_phase.png")
    print(f"{result['robot']}: v {result['mean_forward_velocity']:.3f} m/s, "
          f"CoT {result['cost_of_transport']:.3f}, duty {result['duty']:.3f}")
    print("work (share of CoT): " + ", ".join(
        f"{k} {v:.3f}" for k, v in result["work_totals"].items()))
    land = result["landing"]
    print(f"first {land['phase']:.0%} of stance: {land['knee_negative_share']:.0%} of the knee's "
          f"negative work; normal force peak {land['peak_normal_force']:.0f} N at phase "
          f"{land['peak_phase']:.3f} ({land['peak_over_weight_share']:.1f}x the weight share "
          f"m g / (4 duty) = {land['weight_share']:.0f} N)")
    print(f"wrote {out / 'energy_by_phase.json'} and {out / 'energy_by_phase.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
