# Menagerie's ANYbotics ANYmal C (MJX variant), a test fixture in
# ../shared/fixtures/menagerie, from a spec that names only the legs and the feet. Its
# foot spheres have no names, so each leg names the shank body (foot_body) and the loader
# picks that body's colliding sphere. Derived from the MJCF: the hips (the HAA axis at the
# HFE joint), l1 0.285 / l2 0.3275 / abduction offset 0.1972 m, the knees' zero-pose
# offset (the foot is 0.088 m ahead of/behind the knee), the nominal stance (keyframe
# 'standing', hind knees bending the other way), torque limits and PD gains.
mjcf: ../../../shared/fixtures/menagerie/anymal_c_scene.xml
legs:
  FR: {joints: [RF_HAA, RF_HFE, RF_KFE], foot_body: RF_SHANK}
  FL: {joints: [LF_HAA, LF_HFE, LF_KFE], foot_body: LF_SHANK}
  RR: {joints: [RH_HAA, RH_HFE, RH_KFE], foot_body: RH_SHANK}
  RL: {joints: [LH_HAA, LH_HFE, LH_KFE], foot_body: LH_SHANK}
