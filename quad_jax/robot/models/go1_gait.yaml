# Shipped gait of the built-in robot 'go1': `quad-jax simulate` and `quad-jax replay`
# run it when --gait is not given (quad_jax/shipped_gaits.py).
# Produced by `quad-jax optimize --config configs/optimize_trot_go1.yaml --devices 1
# --out runs/ship_go1` (seed 0; on 2 host devices the run hung in its final selection);
# below this header, that run's best_gait.yaml unchanged. Its verification on 32 unseen
# pushed rollouts: 0.794 m/s for a commanded 0.8 m/s (0.8 %), 0 falls.
# Recheck: python experiments/shipped_gaits.py --out results/shipped_gaits (docs/results.md).
#
# A quad_jax gait for robot 'go1': quad-jax simulate --gait FILE (or replay) runs it.
# Units: step_time s (one gait period); step_length, step_height, z_base (hip to foot
# centre, z down) and penetration m; duty and phase_offset fractions of the period
# (legs FR, FL, RR, RL); axial_support, stance_stiffness, stance_damping are factors.
# swing_controls: the interior control points of the Bezier swing curve, each [x, lift]
# with x in step lengths (relative to the hip, forward positive) and lift in step heights;
# one list shared by the legs, or four lists (legs FR, FL, RR, RL), one polygon per leg.
robot: go1
commanded_speed: 0.8
leg:
  l1: 0.213
  l2: 0.213
gait:
  step_time: 0.43466562
  step_length: 0.18363178
  step_height: 0.045641806
  z_base: 0.26269466
  duty: 0.47049648
  phase_offset:
  - 0.0
  - 0.5
  - 0.5
  - 0.0
  swing: bezier
  swing_controls:
  - - -0.4969647
    - 0.3318019
  - - -0.5039944
    - 0.33670962
  - - -0.22353837
    - 1.0876878
  - - 0.0037016273
    - 0.95528287
  - - 0.22733432
    - 1.1095176
  - - 0.4513325
    - 1.0038521
  - - 0.11239028
    - 1.0803472
  - - 0.54445416
    - 0.42440867
  penetration: 0.0
  axial_support: 0.32256168
  stance_stiffness: 1.0
  stance_damping: 1.0
