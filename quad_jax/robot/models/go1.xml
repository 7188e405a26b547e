<!--
  quad_jax "go1" robot: a Go1-class 12-DOF quadruped written by us from published dimensions
  (DESIGN.md section 5), mesh-free, primitives only.

  * Free-joint base "root" on body "trunk" (box 0.376 x 0.094 x 0.114 m, 5.204 kg).
  * Hips at (+-0.1881, +-0.04675, 0); abduction (axis "1 0 0") then the pitch chain offset
    laterally by +-0.08 m; thigh 0.213 m, calf 0.213 m, foot sphere r 0.023 at the calf end.
  * Pitch joints (hip, knee) axis "0 1 0" as on the real Go1 (pitch_axis = +1 in our
    convention); home pose (0, 0.9, -1.8), knees point backward.
  * Masses per leg: hip 0.68, thigh 1.0, calf 0.2 (capsule 0.18 + foot sphere 0.02) kg;
    total 12.72 kg. Inertias are computed by MuJoCo from the geoms (inertiafromgeom) with
    these explicit geom masses (simpler than the published CAD inertials; COMs sit at the
    geometric centres, so the legs are a little heavier to swing than the real robot).
  * Joint damping 0.5, armature 0.005 (as the Playground Go1); no frictionloss (it would add
    constraint rows to every MJX step).
  * Only the 4 foot spheres collide (with the floor); everything else contype=conaffinity=0.
  * Actuators: torque motors, ctrlrange = +-23.7 N m (knee +-35.55 N m). PD runs in JAX.
-->
<mujoco model="quad_jax_go1">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>

  <option timestep="0.004" iterations="1" ls_iterations="5" solver="Newton" cone="pyramidal"
          integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <default class="go1">
      <geom contype="0" conaffinity="0" condim="3" rgba="0.25 0.25 0.28 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.5" armature="0.005"/>
      <motor ctrllimited="true" ctrlrange="-23.7 23.7"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.863 0.863"/>
      </default>
      <default class="hip">
        <joint range="-0.686 4.501"/>
      </default>
      <default class="knee">
        <joint range="-2.818 -0.888"/>
        <motor ctrlrange="-35.55 35.55"/>
      </default>
      <default class="hip_link">
        <geom type="cylinder" size="0.046 0.02" quat="1 1 0 0" mass="0.68" rgba="0.6 0.6 0.6 1"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.213" mass="1.0" rgba="0.75 0.45 0.2 1"/>
      </default>
      <default class="calf">
        <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.213" mass="0.18" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="foot">
        <!-- the only colliding geoms: floor contype=1 conaffinity=0, feet contype=0 conaffinity=1 -->
        <geom type="sphere" size="0.023" pos="0 0 -0.213" mass="0.02" contype="0" conaffinity="1"
              condim="3" friction="1.0 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="512"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="1" conaffinity="0" condim="3"/>

    <!-- qpos0: legs straight, feet just touching (0.426 + 0.023 = 0.449 m); use key "home" to stand -->
    <body name="trunk" pos="0 0 0.449" childclass="go1">
      <camera name="track" pos="0.846 -1.3 0.316" xyaxes="0.866 0.500 0.000 -0.171 0.296 0.940" mode="trackcom"/>
      <freejoint name="root"/>
      <geom name="trunk" type="box" size="0.1881 0.047 0.057" mass="5.204" rgba="0.8 0.8 0.85 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="FR_hip" pos="0.1881 -0.04675 0">
        <joint name="FR_hip_joint" class="abduction"/>
        <geom class="hip_link" pos="0 -0.045 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <joint name="FR_thigh_joint" class="hip"/>
          <geom class="thigh"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <joint name="FR_calf_joint" class="knee"/>
            <geom class="calf"/>
            <geom name="FR_foot" class="foot"/>
            <site name="FR_foot_site" pos="0 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.1881 0.04675 0">
        <joint name="FL_hip_joint" class="abduction"/>
        <geom class="hip_link" pos="0 0.045 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <joint name="FL_thigh_joint" class="hip"/>
          <geom class="thigh"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <joint name="FL_calf_joint" class="knee"/>
            <geom class="calf"/>
            <geom name="FL_foot" class="foot"/>
            <site name="FL_foot_site" pos="0 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1881 -0.04675 0">
        <joint name="RR_hip_joint" class="abduction"/>
        <geom class="hip_link" pos="0 -0.045 0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <joint name="RR_thigh_joint" class="hip"/>
          <geom class="thigh"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <joint name="RR_calf_joint" class="knee"/>
            <geom class="calf"/>
            <geom name="RR_foot" class="foot"/>
            <site name="RR_foot_site" pos="0 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1881 0.04675 0">
        <joint name="RL_hip_joint" class="abduction"/>
        <geom class="hip_link" pos="0 0.045 0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <joint name="RL_thigh_joint" class="hip"/>
          <geom class="thigh"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <joint name="RL_calf_joint" class="knee"/>
            <geom class="calf"/>
            <geom name="RL_foot" class="foot"/>
            <site name="RL_foot_site" pos="0 0 -0.213" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_hip" joint="FR_hip_joint" class="abduction"/>
    <motor name="FR_thigh" joint="FR_thigh_joint" class="hip"/>
    <motor name="FR_calf" joint="FR_calf_joint" class="knee"/>
    <motor name="FL_hip" joint="FL_hip_joint" class="abduction"/>
    <motor name="FL_thigh" joint="FL_thigh_joint" class="hip"/>
    <motor name="FL_calf" joint="FL_calf_joint" class="knee"/>
    <motor name="RR_hip" joint="RR_hip_joint" class="abduction"/>
    <motor name="RR_thigh" joint="RR_thigh_joint" class="hip"/>
    <motor name="RR_calf" joint="RR_calf_joint" class="knee"/>
    <motor name="RL_hip" joint="RL_hip_joint" class="abduction"/>
    <motor name="RL_thigh" joint="RL_thigh_joint" class="hip"/>
    <motor name="RL_calf" joint="RL_calf_joint" class="knee"/>
  </actuator>

  <keyframe>
    <!-- home: joints (0, 0.9, -1.8); hip-to-foot-centre 2*0.213*cos(0.9) = 0.26481 m, + r 0.023 -->
    <key name="home" qpos="0 0 0.28781 1 0 0 0  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"/>
  </keyframe>
</mujoco>
