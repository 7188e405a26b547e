<!--
  quad_jax "planar" robot: the seed tutorial's quadruped (four 2-DOF legs: hip pitch, knee;
  thigh l1 = 0.25 m, shank l2 = 0.25 m), written by us, mesh-free.

  * Base constrained to the sagittal plane (slide x "rootx", slide z "rootz", hinge pitch
    "rooty"): 2-DOF legs have no abduction and cannot correct roll.
    The slide joints have ref = body pos, so qpos[rootx], qpos[rootz] ARE the torso's world
    x and z (qpos0 = nominal stance with the feet just touching the floor).
  * Leg joints: hinge axis "0 -1 0" (tutorial convention, pitch_axis = -1): q > 0 swings the
    foot forward; zero pose = leg straight down; the knee bends negative (knee points forward).
  * Masses/inertias: MuJoCo computes them from the geoms (inertiafromgeom) with explicit
    geom masses: torso box 0.6 x 0.3 x 0.1 m 12 kg, thigh capsule 1.2 kg, shank capsule
    0.3 kg + foot sphere 0.1 kg. Total 18.4 kg.
  * Only the 4 foot spheres collide (with the floor); every other geom contype=conaffinity=0.
  * Actuators: plain torque motors, ctrlrange = +-60 N m. The PD controller lives in JAX.
-->
<mujoco model="quad_jax_planar">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>

  <option timestep="0.004" iterations="1" ls_iterations="5" solver="Newton" cone="pyramidal"
          integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <default class="planar">
      <geom contype="0" conaffinity="0" condim="3" rgba="0.3 0.35 0.45 1"/>
      <joint type="hinge" axis="0 -1 0" damping="0.1" armature="0.01"/>
      <motor ctrllimited="true" ctrlrange="-60 60"/>
      <default class="hip">
        <joint range="-1.8 1.8"/>
      </default>
      <default class="knee">
        <joint range="-2.6 0.2"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.025" fromto="0 0 0 0 0 -0.25" mass="1.2" rgba="0.75 0.45 0.2 1"/>
      </default>
      <default class="shank">
        <geom type="capsule" size="0.015" fromto="0 0 0 0 0 -0.25" mass="0.3" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="foot">
        <!-- the only colliding geoms: floor is contype=1 conaffinity=0, feet contype=0 conaffinity=1,
             so feet collide with the floor but not with each other -->
        <geom type="sphere" size="0.02" pos="0 0 -0.25" mass="0.1" contype="0" conaffinity="1"
              condim="3" friction="1.0 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-15" offwidth="1280" offheight="720"/>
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

    <body name="torso" pos="0 0 0.47" childclass="planar">
      <camera name="track" pos="0 -2.0 0.3" xyaxes="1 0 0 0 0.15 1" mode="trackcom"/>
      <joint name="rootx" type="slide" axis="1 0 0" ref="0" damping="0" armature="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" ref="0.47" damping="0" armature="0" limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" damping="0" armature="0" limited="false"/>
      <geom name="torso" type="box" size="0.3 0.15 0.05" mass="12" rgba="0.8 0.8 0.85 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="FR_thigh" pos="0.3 -0.15 0">
        <joint name="FR_hip" class="hip"/>
        <geom class="thigh"/>
        <body name="FR_shank" pos="0 0 -0.25">
          <joint name="FR_knee" class="knee"/>
          <geom class="shank"/>
          <geom name="FR_foot" class="foot"/>
          <site name="FR_foot_site" pos="0 0 -0.25" size="0.005"/>
        </body>
      </body>
      <body name="FL_thigh" pos="0.3 0.15 0">
        <joint name="FL_hip" class="hip"/>
        <geom class="thigh"/>
        <body name="FL_shank" pos="0 0 -0.25">
          <joint name="FL_knee" class="knee"/>
          <geom class="shank"/>
          <geom name="FL_foot" class="foot"/>
          <site name="FL_foot_site" pos="0 0 -0.25" size="0.005"/>
        </body>
      </body>
      <body name="RR_thigh" pos="-0.3 -0.15 0">
        <joint name="RR_hip" class="hip"/>
        <geom class="thigh"/>
        <body name="RR_shank" pos="0 0 -0.25">
          <joint name="RR_knee" class="knee"/>
          <geom class="shank"/>
          <geom name="RR_foot" class="foot"/>
          <site name="RR_foot_site" pos="0 0 -0.25" size="0.005"/>
        </body>
      </body>
      <body name="RL_thigh" pos="-0.3 0.15 0">
        <joint name="RL_hip" class="hip"/>
        <geom class="thigh"/>
        <body name="RL_shank" pos="0 0 -0.25">
          <joint name="RL_knee" class="knee"/>
          <geom class="shank"/>
          <geom name="RL_foot" class="foot"/>
          <site name="RL_foot_site" pos="0 0 -0.25" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_hip" joint="FR_hip" class="planar"/>
    <motor name="FR_knee" joint="FR_knee" class="planar"/>
    <motor name="FL_hip" joint="FL_hip" class="planar"/>
    <motor name="FL_knee" joint="FL_knee" class="planar"/>
    <motor name="RR_hip" joint="RR_hip" class="planar"/>
    <motor name="RR_knee" joint="RR_knee" class="planar"/>
    <motor name="RL_hip" joint="RL_hip" class="planar"/>
    <motor name="RL_knee" joint="RL_knee" class="planar"/>
  </actuator>

  <keyframe>
    <!-- nominal stance: hips 0.45 m above the foot centres, feet (r = 0.02) just touching -->
    <key name="home" qpos="0 0.47 0  0.45102681 -0.90205362  0.45102681 -0.90205362  0.45102681 -0.90205362  0.45102681 -0.90205362"/>
  </keyframe>
</mujoco>
