<!--
  An asymmetric 12-DOF quadruped for quad_jax's tests (made up, not a real robot):
  * hind legs a quarter longer than the front ones (thigh and calf 0.18 m front, 0.225 m hind);
    abduction offsets 0.065 m front, 0.075 m hind;
  * front knees point backward, hind knees point forward (the knee joint ranges allow only
    that bend); no keyframe, so the loader chooses the stance;
  * the trunk's mass sits 3 cm ahead of the base frame's origin;
  * torque motors; the legs are declared in the order RL, FR, RR, FL.
  Only the four foot spheres collide (with the floor). Timestep and solver as quad_jax
  prepares models for MJX.
-->
<mujoco model="asymmetric">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.004" iterations="1" ls_iterations="5" solver="Newton" cone="pyramidal"
          integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>
  <default>
    <default class="leg">
      <geom contype="0" conaffinity="0" condim="3" rgba="0.3 0.3 0.35 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.5" armature="0.005"/>
      <motor ctrllimited="true" ctrlrange="-25 25"/>
      <default class="abduction"><joint axis="1 0 0" range="-0.8 0.8"/></default>
      <default class="front_hip"><joint range="-1.0 3.0"/></default>
      <default class="front_knee"><joint range="-2.7 -0.5"/><motor ctrlrange="-35 35"/></default>
      <default class="hind_hip"><joint range="-3.0 1.0"/></default>
      <default class="hind_knee"><joint range="0.5 2.7"/><motor ctrlrange="-40 40"/></default>
      <default class="foot">
        <geom type="sphere" size="0.02" contype="0" conaffinity="1" condim="3"
              friction="1.0 0.02 0.01" mass="0.03" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0" condim="3"
          rgba="0.5 0.6 0.7 1"/>
    <body name="trunk" pos="0 0 0.5" childclass="leg">
      <freejoint name="root"/>
      <geom name="trunk" type="box" size="0.2 0.06 0.05" pos="0.03 0 0" mass="6.0"
            rgba="0.8 0.8 0.85 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="rl_hip" pos="-0.2 0.05 0">
        <joint name="rl_abd" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" quat="1 1 0 0" pos="0 0.04 0" mass="0.6"/>
        <body name="rl_thigh" pos="0 0.075 0">
          <joint name="rl_hip" class="hind_hip"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.225" mass="1.0"/>
          <body name="rl_calf" pos="0 0 -0.225">
            <joint name="rl_knee" class="hind_knee"/>
            <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.225" mass="0.2"/>
            <geom name="rl_foot" class="foot" pos="0 0 -0.225"/>
          </body>
        </body>
      </body>
      <body name="fr_hip" pos="0.2 -0.05 0">
        <joint name="fr_abd" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" quat="1 1 0 0" pos="0 -0.04 0" mass="0.6"/>
        <body name="fr_thigh" pos="0 -0.065 0">
          <joint name="fr_hip" class="front_hip"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.18" mass="0.8"/>
          <body name="fr_calf" pos="0 0 -0.18">
            <joint name="fr_knee" class="front_knee"/>
            <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.18" mass="0.15"/>
            <geom name="fr_foot" class="foot" pos="0 0 -0.18"/>
          </body>
        </body>
      </body>
      <body name="rr_hip" pos="-0.2 -0.05 0">
        <joint name="rr_abd" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" quat="1 1 0 0" pos="0 -0.04 0" mass="0.6"/>
        <body name="rr_thigh" pos="0 -0.075 0">
          <joint name="rr_hip" class="hind_hip"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.225" mass="1.0"/>
          <body name="rr_calf" pos="0 0 -0.225">
            <joint name="rr_knee" class="hind_knee"/>
            <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.225" mass="0.2"/>
            <geom name="rr_foot" class="foot" pos="0 0 -0.225"/>
          </body>
        </body>
      </body>
      <body name="fl_hip" pos="0.2 0.05 0">
        <joint name="fl_abd" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" quat="1 1 0 0" pos="0 0.04 0" mass="0.6"/>
        <body name="fl_thigh" pos="0 0.065 0">
          <joint name="fl_hip" class="front_hip"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.18" mass="0.8"/>
          <body name="fl_calf" pos="0 0 -0.18">
            <joint name="fl_knee" class="front_knee"/>
            <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.18" mass="0.15"/>
            <geom name="fl_foot" class="foot" pos="0 0 -0.18"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="rl_abd" joint="rl_abd" class="abduction"/>
    <motor name="rl_hip" joint="rl_hip" class="hind_hip"/>
    <motor name="rl_knee" joint="rl_knee" class="hind_knee"/>
    <motor name="fr_abd" joint="fr_abd" class="abduction"/>
    <motor name="fr_hip" joint="fr_hip" class="front_hip"/>
    <motor name="fr_knee" joint="fr_knee" class="front_knee"/>
    <motor name="rr_abd" joint="rr_abd" class="abduction"/>
    <motor name="rr_hip" joint="rr_hip" class="hind_hip"/>
    <motor name="rr_knee" joint="rr_knee" class="hind_knee"/>
    <motor name="fl_abd" joint="fl_abd" class="abduction"/>
    <motor name="fl_hip" joint="fl_hip" class="front_hip"/>
    <motor name="fl_knee" joint="fl_knee" class="front_knee"/>
  </actuator>
</mujoco>
