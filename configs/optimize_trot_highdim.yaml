# The default job (configs/optimize_trot.yaml) in a richer search space: one Bezier swing
# polygon per leg (per_leg_swing) and the legs' phase offsets, everything else identical:
#   quad-jax optimize --config configs/optimize_trot_highdim.yaml --out runs/trot_highdim
# Optimised scalars (the default 12 control points, 8 of them interior):
#   swing control points 4 legs x 8 points x (x, lift)   64
#   step_length, step_height                                2
#   step_time, duty, z_base, axial_support                  4
#   offsets (FL, RR, RL; FR is the phase reference)         3
#   total                                                  73
# Override any key with --set key=value.
robot: planar
seed: 0
devices: null          # CPU devices to split the population over (null: one per core; --devices overrides)
checkpoint_every: 10

sim:
  duration: 3.0          # s of gait per training rollout
  warmup: 1.0            # s excluded from the speed/energy metrics (start-up transient)
  control_decimation: 1  # PD at the physics rate (250 Hz)
  truncation_window: null
  window_steps: 125      # gradients through one 0.5 s window per rollout, re-run from a
  window_count: 1        # tape-free pass's saved state (null: through the whole rollout)
  gravity_feedforward: true  # PD + J^T (weight share) on stance legs; false = pure PD
  remat: physics         # recompute each physics step in the backward pass (faster on CPU); control | null

initial_gait:            # start from a hand-picked trot (the robot's stance depth)
  name: trot
  step_time: 0.4
  step_length: 0.16
  step_height: 0.06

search_space:
  # step_length, step_height and the Bezier swing are always optimised
  # axial_support: how far the stance legs' weight feed-forward leans along the leg
  # per_leg_swing: one swing polygon per leg (FR, FL, RR, RL), each starting from the
  # shared start polygon; offsets: the FL, RR, RL phase offsets (FR is the reference)
  # also allowed: penetration, stance_stiffness, stance_damping (multipliers of the
  # robot's PD gains on stance legs)
  optimise: [step_time, duty, z_base, axial_support, offsets, per_leg_swing]
  bounds: {}             # robot-scaled defaults; e.g. step_time: [0.25, 0.8]

objective:
  target_speed: null     # m/s; null: the robot's walking speed (planar: 1.0)
  weights: {speed: 50.0, cost_of_transport: 3.0, stability: 2.0, height: 20.0,
            slip: 0.5, torque_saturation: 2.0, fall: 5.0, drift: 1.0}

randomization:           # expected cost over this many randomised models per iteration
  num_models: 1          # 1 model x 16 candidates beat 2 x 8 at the same rollouts
  friction: [0.7, 1.1]
  mass_scale: [0.95, 1.05]
  payload: [0.0, 1.0]
  motor_strength: [0.95, 1.05]
  # one random base push per training rollout, as in the verification (null: none)
  push: {force: [20.0, 60.0], start: [1.0, 2.0], duration: [0.1, 0.2]}

estimator:
  name: first_order      # first_order | zeroth_order | hybrid
  num_pairs: 2           # antithetic pairs (zeroth_order, hybrid)
  sigma: 0.1
  bias_tolerance: 2.0

optimizer:
  name: adam
  learning_rate: 0.08
  schedule: cosine
  clip_norm: 2.0
  iterations: 40

population:
  size: 16
  spread: 0.5
  shard: true
  # true: every candidate of a step sees the same randomised models, pushes and ES
  # perturbations (fair ranking); false: each candidate draws its own
  common_random_numbers: true
  # truncation selection: every N iterations the worst fraction (at least one candidate)
  # restarts from jittered copies of the best (null: never)
  select_every: 2
  select_fraction: 0.25
  select_jitter: 0.2      # 0.1: median CoT 0.72x the grid's over 18 seeds, 0.2: 0.69x
  islands: 1             # selection only within this many equal blocks (must divide size)

evaluation:              # verification of the best gait on unseen seeds
  num_rollouts: 32
  seconds: 5.0
  seed: 2024
  selection_models: 8     # choose the final gait (final population + archive) on 8 models
  selection_archive: 1    # archive: the best candidate of the N best iterations (1: best-so-far)
  # objective | cost_of_transport: the lowest CoT among candidates within the speed
  # tolerance of the commanded speed and without a fall on the selection models
  selection_metric: objective
  selection_speed_tolerance: 0.03
  selection_seconds: 5.0  # on models of this length (null: the training rollouts)
  push: {force: [20.0, 60.0], start: [1.0, 2.0], duration: [0.1, 0.2]}
  native: true

output:
  video: true
  plots: true
