# The `go1` robot's trot optimised for a commanded 0.8 m/s:
#   quad-jax optimize --config configs/optimize_trot_go1.yaml --out runs/trot_go1
# As the default job (configs/optimize_trot.yaml) except: the CoT weighted 1 and falls 20
# (go1 falls under pushes where the planar robot does not), training pushes of 40-80 N
# (harder than the verification's 20-60 N: no fall on six seeds), and the final gait chosen
# on 16 held-out models from the final population plus an archive of the 8 best iterations'
# best candidates (docs/results.md), and gradients through the whole rollout (the one-window
# default of sim.window_steps is not measured on go1). Override any key with --set key=value.
robot: go1
seed: 0
devices: null          # CPU devices to split the population over (null: one per core; --devices overrides)
checkpoint_every: 10

sim:
  duration: 3.0          # s of gait per training rollout
  warmup: 1.0            # s excluded from the speed/energy metrics (start-up transient)
  control_decimation: 1  # PD at the physics rate (250 Hz)
  truncation_window: null
  window_steps: null     # go1: gradients through the whole rollout (as measured)
  window_count: 1
  gravity_feedforward: true  # PD + J^T (weight share) on stance legs; false = pure PD
  remat: physics         # recompute each physics step in the backward pass (faster on CPU); control | null

initial_gait:            # start from a hand-picked trot (the robot's stance depth)
  name: trot
  step_time: 0.4
  step_length: 0.16
  step_height: 0.06

search_space:
  # step_length, step_height and the Bezier swing are always optimised
  # also allowed: penetration, stance_stiffness, stance_damping (multipliers of the
  # robot's PD gains on stance legs), offsets
  optimise: [step_time, duty, z_base, axial_support]
  bounds: {}             # robot-scaled defaults; e.g. step_time: [0.25, 0.8]

objective:
  target_speed: 0.8      # m/s
  weights: {speed: 50.0, cost_of_transport: 1.0, stability: 2.0, height: 20.0,
            slip: 0.5, torque_saturation: 2.0, fall: 20.0, drift: 1.0}

randomization:           # expected cost over this many randomised models per iteration
  num_models: 1
  friction: [0.7, 1.1]
  mass_scale: [0.95, 1.05]
  payload: [0.0, 1.0]
  motor_strength: [0.95, 1.05]
  # one random base push per training rollout, harder than the verification's 20-60 N
  # (null: none)
  push: {force: [40.0, 80.0], start: [1.0, 2.0], duration: [0.1, 0.2]}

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
  select_jitter: 0.1      # 0.2 (the planar default) gave a fall on one of 12 seeds
  islands: 1             # selection only within this many equal blocks (must divide size)

evaluation:              # verification of the best gait on unseen seeds
  num_rollouts: 32
  seconds: 5.0
  seed: 2024
  selection_models: 16    # choose the final gait (final population + archive) on 16 models
  selection_archive: 8    # archive: the best candidate of the N best iterations (1: best-so-far)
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
