# Menagerie's Unitree Go2 (MJX variant), a test fixture in ../shared/fixtures/menagerie
# (never copied into the project), from a spec that names only the legs and the feet:
# the loader derives the rest from the MJCF (leg geometry, hips, joint signs and offsets,
# base, nominal stance = keyframe 'home', torque limits = the servos' forcerange, PD gains
# suggested from the legs' inertia and the weight) and prepares the model for MJX.
# The MJCF's joint/actuator order is FL, FR, RL, RR; the spec lists legs in our order.
mjcf: ../../../shared/fixtures/menagerie/go2_scene.xml
legs:
  FR: {joints: [FR_hip_joint, FR_thigh_joint, FR_calf_joint], foot_geom: FR}
  FL: {joints: [FL_hip_joint, FL_thigh_joint, FL_calf_joint], foot_geom: FL}
  RR: {joints: [RR_hip_joint, RR_thigh_joint, RR_calf_joint], foot_geom: RR}
  RL: {joints: [RL_hip_joint, RL_thigh_joint, RL_calf_joint], foot_geom: RL}
