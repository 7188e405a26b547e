# quad_jax built-in robot "planar": the seed tutorial's quadruped.
#
# Base constrained to the sagittal plane (slide x "rootx", slide z "rootz", hinge pitch
# "rooty"): with 2-DOF legs (hip pitch + knee, no abduction) the robot has no joint that
# can produce a roll moment, so a free 3D base slowly falls over sideways during a trot
# (measured: the tutorial's default trot rolls over at ~4.9 s). The planar base is the
# true model of the tutorial's robot.
#
# Masses (MuJoCo computes inertias from the geoms with these geom masses): torso box
# 0.6 x 0.3 x 0.1 m 12 kg, thigh 1.2 kg, shank 0.3 kg + foot sphere 0.1 kg; 18.4 kg total.
# Hip-to-foot-centre 0.45 m at stance; foot sphere r = 0.02, so the hips (= torso centre)
# are 0.47 m above the floor.
name: planar
mjcf: planar.xml
base_body: torso
base_joints: planar
legs:
  FR: {joints: [FR_hip, FR_knee], foot_geom: FR_foot, foot_site: FR_foot_site, hip_position: [0.3, -0.15, 0.0], pitch_axis: -1}
  FL: {joints: [FL_hip, FL_knee], foot_geom: FL_foot, foot_site: FL_foot_site, hip_position: [0.3, 0.15, 0.0], pitch_axis: -1}
  RR: {joints: [RR_hip, RR_knee], foot_geom: RR_foot, foot_site: RR_foot_site, hip_position: [-0.3, -0.15, 0.0], pitch_axis: -1}
  RL: {joints: [RL_hip, RL_knee], foot_geom: RL_foot, foot_site: RL_foot_site, hip_position: [-0.3, 0.15, 0.0], pitch_axis: -1}
leg_geometry: {l1: 0.25, l2: 0.25, abduction_offset: null}   # null = planar 2-DOF leg
# PD at 250 Hz (one torque update per 0.004 s step). Stance torques are small (knee ~5 N m),
# so kp 150 leaves a ~0.03 rad sag; kd 3 is well inside the explicit-integration limit
# (kd * dt / I_joint ~ 0.4 with armature 0.01).
pd_gains: {kp: [150.0, 150.0], kd: [3.0, 3.0]}
torque_limits: [60.0, 60.0]        # N m per leg joint (hip, knee)
nominal:
  z_base: 0.45                     # hip-to-foot-centre, z down (seed tutorial default)
  joint_angles: [0.45102681, -0.90205362]   # IK of (x=0, z=0.45): knee bends negative
timestep: 0.004
