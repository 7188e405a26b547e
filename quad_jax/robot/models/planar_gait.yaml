# Shipped gait of the built-in robot 'planar': `quad-jax simulate` and `quad-jax replay`
# run it when --gait is not given (quad_jax/shipped_gaits.py).
# Produced by `quad-jax optimize --out runs/ship_planar` (configs/optimize_trot.yaml, seed 0,
# 2 host devices); below this header, that run's best_gait.yaml unchanged. Its verification
# on 32 unseen pushed rollouts: 0.972 m/s for a commanded 1.0 m/s (2.8 %), 0 falls.
# Recheck: python experiments/shipped_gaits.py --out results/shipped_gaits (docs/results.md).
#
# A quad_jax gait for robot 'planar': quad-jax simulate --gait FILE (or replay) runs it.
# Units: step_time s (one gait period); step_length, step_height, z_base (hip to foot
# centre, z down) and penetration m; duty and phase_offset fractions of the period
# (legs FR, FL, RR, RL); axial_support, stance_stiffness, stance_damping are factors.
# swing_controls: the interior control points of the Bezier swing curve, each [x, lift]
# with x in step lengths (relative to the hip, forward positive) and lift in step heights;
# one list shared by the legs, or four lists (legs FR, FL, RR, RL), one polygon per leg.
robot: planar
commanded_speed: 1.0
leg:
  l1: 0.25
  l2: 0.25
gait:
  step_time: 0.5578172
  step_length: 0.22833805
  step_height: 0.04172845
  z_base: 0.44628686
  duty: 0.4660223
  phase_offset:
  - 0.0
  - 0.5
  - 0.5
  - 0.0
  swing: bezier
  swing_controls:
  - - -0.57397115
    - 0.5389075
  - - -0.65239894
    - 0.52596337
  - - -0.45811382
    - 0.47767574
  - - -0.25182217
    - 1.0800277
  - - -0.259287
    - 0.63964236
  - - -0.15091377
    - 0.484891
  - - 0.4270267
    - 0.30163437
  - - 0.24958742
    - 0.45974967
  penetration: 0.0
  axial_support: 0.91254866
  stance_stiffness: 1.0
  stance_damping: 1.0
