<!-- QuadrotorHover: a 0.8 kg X-frame quadrotor that must hold a target point.

Read by rlcourse/envs/quadrotor_hover.py, which documents the env. What is here:

* the drone ("drone", a free body): a central hub, four arms in an X, 0.141 m from the centre
  to each rotor (rotors at x, y = +-0.1 m), four rotor discs and one site per rotor where
  its thrust acts. Mass 0.8 kg and the inertia of a small real quadrotor (about a 280 mm
  frame) are given directly by <inertial>, so the geoms are visual only and weigh nothing;
* four motor actuators, one per rotor site, in PX4's quad-X order: 0 front right (spins
  counter-clockwise), 1 rear left (counter-clockwise), 2 front left (clockwise), 3 rear right
  (clockwise). Each pushes along its site's z axis with 0 to 3.924 N (thrust-to-weight 2:
  all four at 1.962 N hold 0.8 kg at g = 9.81) and, through the gear's last entry, turns the
  body about z with the rotor's reaction torque, 0.016 N m per N of thrust (a propeller
  spinning counter-clockwise pushes the body clockwise: -0.016);
* a target marker (a site: no mass, no contacts) that the env moves to the target point;
* a floor and two cameras: "chase" follows the drone from behind and above, "side" stands
  still and turns to look at the drone.

Nothing collides: the drone's geoms have contype = conaffinity = 0, so MuJoCo computes no
contacts at all (the env ends an episode on its own when the drone gets near the floor).
-->
<mujoco model="quadrotor_hover">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.005" gravity="0 0 -9.81" density="0" viscosity="0"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.76 0.9" rgb2="0.95 0.97 1" width="32" height="512"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.74 0.76 0.78" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="arm">
      <geom type="capsule" size="0.008" rgba="0.2 0.2 0.22 1"/>
    </default>
    <default class="rotor">
      <geom type="cylinder" size="0.06 0.004" rgba="0.55 0.6 0.65 0.6"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="4 4 0.05" material="grid"/>
    <camera name="side" mode="targetbody" target="drone" pos="0 -2.2 1.2"/>
    <site name="target" pos="0 0 1" type="sphere" size="0.04" rgba="0.1 0.75 0.2 0.7"/>

    <body name="drone" pos="0 0 1">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.8" diaginertia="0.005 0.005 0.009"/>
      <camera name="chase" mode="trackcom" pos="-1.0 0 0.45" xyaxes="0 -1 0 0.4 0 1"/>
      <geom name="hub" type="box" size="0.045 0.035 0.02" rgba="0.15 0.15 0.17 1"/>
      <geom name="battery" type="box" size="0.04 0.02 0.012" pos="0 0 -0.032" rgba="0.85 0.55 0.1 1"/>
      <!-- arms from the hub to the rotors; the front two are red so that the heading shows -->
      <geom name="arm_front_right" class="arm" fromto="0 0 0 0.1 -0.1 0" rgba="0.8 0.15 0.1 1"/>
      <geom name="arm_rear_left" class="arm" fromto="0 0 0 -0.1 0.1 0"/>
      <geom name="arm_front_left" class="arm" fromto="0 0 0 0.1 0.1 0" rgba="0.8 0.15 0.1 1"/>
      <geom name="arm_rear_right" class="arm" fromto="0 0 0 -0.1 -0.1 0"/>
      <geom name="rotor_front_right" class="rotor" pos="0.1 -0.1 0.012"/>
      <geom name="rotor_rear_left" class="rotor" pos="-0.1 0.1 0.012"/>
      <geom name="rotor_front_left" class="rotor" pos="0.1 0.1 0.012"/>
      <geom name="rotor_rear_right" class="rotor" pos="-0.1 -0.1 0.012"/>
      <site name="thrust_front_right" pos="0.1 -0.1 0.012"/>
      <site name="thrust_rear_left" pos="-0.1 0.1 0.012"/>
      <site name="thrust_front_left" pos="0.1 0.1 0.012"/>
      <site name="thrust_rear_right" pos="-0.1 -0.1 0.012"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="front_right" site="thrust_front_right" ctrlrange="0 3.924" gear="0 0 1 0 0 -0.016"/>
    <motor name="rear_left" site="thrust_rear_left" ctrlrange="0 3.924" gear="0 0 1 0 0 -0.016"/>
    <motor name="front_left" site="thrust_front_left" ctrlrange="0 3.924" gear="0 0 1 0 0 0.016"/>
    <motor name="rear_right" site="thrust_rear_right" ctrlrange="0 3.924" gear="0 0 1 0 0 0.016"/>
  </actuator>
</mujoco>
