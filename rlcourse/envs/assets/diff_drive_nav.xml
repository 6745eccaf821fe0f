<!-- DiffDriveNav: a differential-drive robot with a ring of 36 rangefinders in a walled arena.

Read by rlcourse/envs/diff_drive_nav.py, which documents the env. What is here:

* the robot ("robot", a free body): a chassis, a bumper (the one geom that touches obstacles),
  two driven wheels on hinge joints with velocity actuators (their axle under the robot's
  centre, so turning in place turns about the lidar), a battery behind the axle that keeps
  the robot on its rear caster, a skid at the front (a few mm above the floor: it only
  touches when the robot pitches forward),
  and 36 lidar sites at 10 degree steps, each read by a rangefinder sensor;
* a 6 m x 6 m arena inside four walls;
* a pool of obstacles as mocap bodies (16 posts, 6 boxes, 9 wall segments for U-shaped dead
  ends): the env moves the ones an episode uses into the arena and parks the rest below the
  floor, so one model serves every layout;
* the goal, a mocap body with a site (sites are not seen by rangefinders or collisions).

Collision bitmasks (contype / conaffinity) keep the solver's work small:
  floor 1/2, wheels and caster 2/1, obstacles and arena walls 4/8, bumper 8/4.
So wheels and caster touch only the floor, the bumper touches only obstacles and walls, and
obstacles never touch the floor or each other.
-->
<mujoco model="diff_drive_nav">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.025" integrator="implicitfast"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="0" offsamples="0"/>
    <rgba rangefinder="1 0.85 0.1 0.35"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.74 0.76 0.78" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="6 6" reflectance="0"/>
  </asset>
  <default>
    <default class="obstacle">
      <geom contype="4" conaffinity="8" rgba="0.35 0.45 0.6 1"/>
    </default>
    <default class="obstacle_wall">
      <geom contype="4" conaffinity="8" rgba="0.55 0.4 0.3 1"/>
    </default>
    <default class="arena_wall">
      <geom type="box" contype="4" conaffinity="8" rgba="0.3 0.3 0.3 1"/>
    </default>
    <default class="wheel">
      <joint type="hinge" axis="0 1 0" damping="0.001" armature="0.0005"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.8 0.8 0.8"/>
    <camera name="top" pos="0 0 8.0" quat="1 0 0 0" fovy="45"/>
    <geom name="floor" type="plane" size="3.2 3.2 0.1" material="grid" contype="1" conaffinity="2" friction="1 0.005 0.0001"/>
    <geom name="arena_north" class="arena_wall" pos="0 3.05 0.2" size="3.1 0.05 0.2"/>
    <geom name="arena_south" class="arena_wall" pos="0 -3.05 0.2" size="3.1 0.05 0.2"/>
    <geom name="arena_east" class="arena_wall" pos="3.05 0 0.2" size="0.05 3.1 0.2"/>
    <geom name="arena_west" class="arena_wall" pos="-3.05 0 0.2" size="0.05 3.1 0.2"/>

    <body name="robot" pos="0 0 0">
      <freejoint name="root"/>
      <camera name="chase" pos="-1.4 0 1.1" xyaxes="0 -1 0 0.6 0 0.8" fovy="60"/>
      <geom name="chassis" type="cylinder" pos="0 0 0.1" size="0.14 0.04" mass="1.2" contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1"/>
      <geom name="battery" type="box" pos="-0.075 0 0.09" size="0.04 0.08 0.025" mass="0.8" contype="0" conaffinity="0" rgba="0.25 0.25 0.3 1"/>
      <geom name="bumper" type="cylinder" pos="0 0 0.1" size="0.17 0.05" mass="0.05" contype="8" conaffinity="4" group="3" rgba="1 0.3 0.3 0.3"/>
      <geom name="lidar_housing" type="cylinder" pos="0 0 0.165" size="0.04 0.025" mass="0.1" contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1"/>
      <geom name="heading_mark" type="box" pos="0.09 0 0.142" size="0.04 0.01 0.003" mass="0" contype="0" conaffinity="0" rgba="0.9 0.2 0.2 1"/>
      <geom name="caster" type="sphere" pos="-0.1 0 0.025" size="0.025" mass="0.05" condim="1" priority="1" contype="2" conaffinity="1" rgba="0.3 0.3 0.3 1"/>
      <geom name="skid" type="sphere" pos="0.1 0 0.03" size="0.025" mass="0.05" condim="1" priority="1" contype="2" conaffinity="1" rgba="0.3 0.3 0.3 1"/>
      <body name="left_wheel" pos="0 0.15 0.05">
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel" type="sphere" size="0.05" mass="0.1" contype="2" conaffinity="1" friction="1 0.005 0.0001" group="3"/>
        <geom name="left_wheel_visual" type="cylinder" size="0.05 0.015" euler="90 0 0" mass="0" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.15 0.05">
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel" type="sphere" size="0.05" mass="0.1" contype="2" conaffinity="1" friction="1 0.005 0.0001" group="3"/>
        <geom name="right_wheel_visual" type="cylinder" size="0.05 0.015" euler="90 0 0" mass="0" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <site name="lidar00" pos="0 0 0.19" zaxis="1.000000 0.000000 0" size="0.005" group="4"/>
      <site name="lidar01" pos="0 0 0.19" zaxis="0.984808 0.173648 0" size="0.005" group="4"/>
      <site name="lidar02" pos="0 0 0.19" zaxis="0.939693 0.342020 0" size="0.005" group="4"/>
      <site name="lidar03" pos="0 0 0.19" zaxis="0.866025 0.500000 0" size="0.005" group="4"/>
      <site name="lidar04" pos="0 0 0.19" zaxis="0.766044 0.642788 0" size="0.005" group="4"/>
      <site name="lidar05" pos="0 0 0.19" zaxis="0.642788 0.766044 0" size="0.005" group="4"/>
      <site name="lidar06" pos="0 0 0.19" zaxis="0.500000 0.866025 0" size="0.005" group="4"/>
      <site name="lidar07" pos="0 0 0.19" zaxis="0.342020 0.939693 0" size="0.005" group="4"/>
      <site name="lidar08" pos="0 0 0.19" zaxis="0.173648 0.984808 0" size="0.005" group="4"/>
      <site name="lidar09" pos="0 0 0.19" zaxis="0.000000 1.000000 0" size="0.005" group="4"/>
      <site name="lidar10" pos="0 0 0.19" zaxis="-0.173648 0.984808 0" size="0.005" group="4"/>
      <site name="lidar11" pos="0 0 0.19" zaxis="-0.342020 0.939693 0" size="0.005" group="4"/>
      <site name="lidar12" pos="0 0 0.19" zaxis="-0.500000 0.866025 0" size="0.005" group="4"/>
      <site name="lidar13" pos="0 0 0.19" zaxis="-0.642788 0.766044 0" size="0.005" group="4"/>
      <site name="lidar14" pos="0 0 0.19" zaxis="-0.766044 0.642788 0" size="0.005" group="4"/>
      <site name="lidar15" pos="0 0 0.19" zaxis="-0.866025 0.500000 0" size="0.005" group="4"/>
      <site name="lidar16" pos="0 0 0.19" zaxis="-0.939693 0.342020 0" size="0.005" group="4"/>
      <site name="lidar17" pos="0 0 0.19" zaxis="-0.984808 0.173648 0" size="0.005" group="4"/>
      <site name="lidar18" pos="0 0 0.19" zaxis="-1.000000 0.000000 0" size="0.005" group="4"/>
      <site name="lidar19" pos="0 0 0.19" zaxis="-0.984808 -0.173648 0" size="0.005" group="4"/>
      <site name="lidar20" pos="0 0 0.19" zaxis="-0.939693 -0.342020 0" size="0.005" group="4"/>
      <site name="lidar21" pos="0 0 0.19" zaxis="-0.866025 -0.500000 0" size="0.005" group="4"/>
      <site name="lidar22" pos="0 0 0.19" zaxis="-0.766044 -0.642788 0" size="0.005" group="4"/>
      <site name="lidar23" pos="0 0 0.19" zaxis="-0.642788 -0.766044 0" size="0.005" group="4"/>
      <site name="lidar24" pos="0 0 0.19" zaxis="-0.500000 -0.866025 0" size="0.005" group="4"/>
      <site name="lidar25" pos="0 0 0.19" zaxis="-0.342020 -0.939693 0" size="0.005" group="4"/>
      <site name="lidar26" pos="0 0 0.19" zaxis="-0.173648 -0.984808 0" size="0.005" group="4"/>
      <site name="lidar27" pos="0 0 0.19" zaxis="-0.000000 -1.000000 0" size="0.005" group="4"/>
      <site name="lidar28" pos="0 0 0.19" zaxis="0.173648 -0.984808 0" size="0.005" group="4"/>
      <site name="lidar29" pos="0 0 0.19" zaxis="0.342020 -0.939693 0" size="0.005" group="4"/>
      <site name="lidar30" pos="0 0 0.19" zaxis="0.500000 -0.866025 0" size="0.005" group="4"/>
      <site name="lidar31" pos="0 0 0.19" zaxis="0.642788 -0.766044 0" size="0.005" group="4"/>
      <site name="lidar32" pos="0 0 0.19" zaxis="0.766044 -0.642788 0" size="0.005" group="4"/>
      <site name="lidar33" pos="0 0 0.19" zaxis="0.866025 -0.500000 0" size="0.005" group="4"/>
      <site name="lidar34" pos="0 0 0.19" zaxis="0.939693 -0.342020 0" size="0.005" group="4"/>
      <site name="lidar35" pos="0 0 0.19" zaxis="0.984808 -0.173648 0" size="0.005" group="4"/>
    </body>

    <body name="goal" mocap="true" pos="1 1 0">
      <site name="goal" type="cylinder" size="0.3 0.005" pos="0 0 0.005" rgba="0.2 0.8 0.3 0.6"/>
      <site name="goal_flag" type="cylinder" size="0.02 0.15" pos="0 0 0.15" rgba="0.2 0.7 0.3 1"/>
    </body>

    <body name="post00" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.15 0.2"/></body>
    <body name="post01" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.2 0.2"/></body>
    <body name="post02" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.25 0.2"/></body>
    <body name="post03" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.3 0.2"/></body>
    <body name="post04" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.15 0.2"/></body>
    <body name="post05" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.2 0.2"/></body>
    <body name="post06" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.25 0.2"/></body>
    <body name="post07" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.3 0.2"/></body>
    <body name="post08" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.15 0.2"/></body>
    <body name="post09" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.2 0.2"/></body>
    <body name="post10" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.25 0.2"/></body>
    <body name="post11" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.3 0.2"/></body>
    <body name="post12" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.15 0.2"/></body>
    <body name="post13" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.2 0.2"/></body>
    <body name="post14" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.25 0.2"/></body>
    <body name="post15" mocap="true" pos="0 0 -10"><geom class="obstacle" type="cylinder" size="0.3 0.2"/></body>
    <body name="box00" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.2 0.2 0.2"/></body>
    <body name="box01" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.3 0.2 0.2"/></body>
    <body name="box02" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.25 0.25 0.2"/></body>
    <body name="box03" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.2 0.2 0.2"/></body>
    <body name="box04" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.3 0.2 0.2"/></body>
    <body name="box05" mocap="true" pos="0 0 -10"><geom class="obstacle" type="box" size="0.25 0.25 0.2"/></body>
    <body name="wall00" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall01" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall02" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall03" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall04" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall05" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall06" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall07" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
    <body name="wall08" mocap="true" pos="0 0 -10"><geom class="obstacle_wall" type="box" size="0.5 0.05 0.2"/></body>
  </worldbody>

  <actuator>
    <velocity name="left_wheel" joint="left_wheel" kv="0.05" ctrlrange="-20 20" forcerange="-0.3 0.3"/>
    <velocity name="right_wheel" joint="right_wheel" kv="0.05" ctrlrange="-20 20" forcerange="-0.3 0.3"/>
  </actuator>

  <sensor>
    <rangefinder name="lidar00" site="lidar00"/>
    <rangefinder name="lidar01" site="lidar01"/>
    <rangefinder name="lidar02" site="lidar02"/>
    <rangefinder name="lidar03" site="lidar03"/>
    <rangefinder name="lidar04" site="lidar04"/>
    <rangefinder name="lidar05" site="lidar05"/>
    <rangefinder name="lidar06" site="lidar06"/>
    <rangefinder name="lidar07" site="lidar07"/>
    <rangefinder name="lidar08" site="lidar08"/>
    <rangefinder name="lidar09" site="lidar09"/>
    <rangefinder name="lidar10" site="lidar10"/>
    <rangefinder name="lidar11" site="lidar11"/>
    <rangefinder name="lidar12" site="lidar12"/>
    <rangefinder name="lidar13" site="lidar13"/>
    <rangefinder name="lidar14" site="lidar14"/>
    <rangefinder name="lidar15" site="lidar15"/>
    <rangefinder name="lidar16" site="lidar16"/>
    <rangefinder name="lidar17" site="lidar17"/>
    <rangefinder name="lidar18" site="lidar18"/>
    <rangefinder name="lidar19" site="lidar19"/>
    <rangefinder name="lidar20" site="lidar20"/>
    <rangefinder name="lidar21" site="lidar21"/>
    <rangefinder name="lidar22" site="lidar22"/>
    <rangefinder name="lidar23" site="lidar23"/>
    <rangefinder name="lidar24" site="lidar24"/>
    <rangefinder name="lidar25" site="lidar25"/>
    <rangefinder name="lidar26" site="lidar26"/>
    <rangefinder name="lidar27" site="lidar27"/>
    <rangefinder name="lidar28" site="lidar28"/>
    <rangefinder name="lidar29" site="lidar29"/>
    <rangefinder name="lidar30" site="lidar30"/>
    <rangefinder name="lidar31" site="lidar31"/>
    <rangefinder name="lidar32" site="lidar32"/>
    <rangefinder name="lidar33" site="lidar33"/>
    <rangefinder name="lidar34" site="lidar34"/>
    <rangefinder name="lidar35" site="lidar35"/>
    <!-- how many contacts the bumper has (it can touch only obstacles and walls): the collision flag -->
    <contact name="bumper_contacts" geom1="bumper" num="1" data="found"/>
  </sensor>
</mujoco>
