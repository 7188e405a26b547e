# quad_jax built-in robot "go1": Go1-class 12-DOF quadruped (written by us from the
# published dimensions; see go1.xml). Free-joint base "root". Pitch joints hinge about +y
# as on the real Go1 (pitch_axis +1): hip +0.9 swings the thigh back, knee -1.8 folds the
# calf forward, so the knees point backward.
#
# Masses: trunk 5.204, per leg hip 0.68 / thigh 1.0 / calf 0.2 kg (12.72 kg in total);
# inertias computed by MuJoCo from the geoms.
name: go1
mjcf: go1.xml
base_body: trunk
base_joints: free
legs:
  FR: {joints: [FR_hip_joint, FR_thigh_joint, FR_calf_joint], foot_geom: FR_foot, foot_site: FR_foot_site, hip_position: [0.1881, -0.04675, 0.0], pitch_axis: 1}
  FL: {joints: [FL_hip_joint, FL_thigh_joint, FL_calf_joint], foot_geom: FL_foot, foot_site: FL_foot_site, hip_position: [0.1881, 0.04675, 0.0], pitch_axis: 1}
  RR: {joints: [RR_hip_joint, RR_thigh_joint, RR_calf_joint], foot_geom: RR_foot, foot_site: RR_foot_site, hip_position: [-0.1881, -0.04675, 0.0], pitch_axis: 1}
  RL: {joints: [RL_hip_joint, RL_thigh_joint, RL_calf_joint], foot_geom: RL_foot, foot_site: RL_foot_site, hip_position: [-0.1881, 0.04675, 0.0], pitch_axis: 1}
leg_geometry: {l1: 0.213, l2: 0.213, abduction_offset: 0.08}
# PD at 250 Hz. Playground uses kp 35 / kd 0.5 under a 50 Hz policy; ours tracks a planned
# trajectory open-loop, so it is stiffer. Measured standing 2 s (native, dt 0.004, ls 5):
# kp 50/kd 1.5 sags 2.9 cm (joint error 0.16 rad), kp 80/kd 2 sags 1.6 cm (0.09 rad) at 24 %
# of the torque limit, kp 100 only 1.3 cm. kd 2: kd * dt / I_knee ~ 0.75 (stable < 2).
pd_gains: {kp: [80.0, 80.0, 80.0], kd: [2.0, 2.0, 2.0]}
torque_limits: [23.7, 23.7, 35.55]   # N m: abduction, hip, knee
nominal:
  joint_angles: [0.0, 0.9, -1.8]     # home pose
  z_base: 0.26481                    # 2 * 0.213 * cos(0.9)
timestep: 0.004
