# The asymmetric test robot (asymmetric.xml) from a spec naming only its legs and feet:
# lengths, hips, knee directions, stance, torque limits and PD gains are the loader's.
mjcf: asymmetric.xml
legs:
  FR: {joints: [fr_abd, fr_hip, fr_knee], foot_geom: fr_foot}
  FL: {joints: [fl_abd, fl_hip, fl_knee], foot_geom: fl_foot}
  RR: {joints: [rr_abd, rr_hip, rr_knee], foot_geom: rr_foot}
  RL: {joints: [rl_abd, rl_hip, rl_knee], foot_geom: rl_foot}
