<!-- ArmReach: a 7-joint arm with the Franka Emika Panda's kinematics that must reach a target.

Read by rlcourse/envs/arm_reach.py, which documents the env. What is here:

* the arm: a fixed base ("link0") and seven links on hinge joints, placed with the Panda's
  published body offsets (0.333 m to the shoulder, 0.316 m upper arm, 0.0825 m elbow offsets,
  0.384 m forearm, 0.088 m wrist offset, 0.107 m flange) and the Panda's joint limits. The
  links are capsules and cylinders (no meshes); their mass and inertia come from the geoms at
  a density of 700 kg/m^3, about 17 kg for the moving arm (the Panda's is about 18 kg);
* a hand ("hand", turned -45 degrees about the flange axis as the Panda's is) with two
  fixed fingers and the site "end_effector" between the finger tips, 0.1034 m past the
  flange, where the Panda's tool centre point is;
* gravity compensation on every link (gravcomp="1"), as the Panda's own controller does, so
  a joint target is held without a steady sag;
* seven position actuators (joint servos): kp 400 N m/rad with kv 40 N m s/rad on joints
  1-4 and kp 200 with kv 10 on joints 5-7, torques limited to the Panda's 87 N m (1-4) and
  12 N m (5-7); their ctrlrange is each joint's range;
* a target marker (a mocap body with no contacts): a sphere with a small frame whose axes
  show the target orientation in the pose task;
* a floor and two cameras ("front", "side").

Nothing collides: every geom has contype = conaffinity = 0, so the arm passes through itself
and the floor, and contacts are switched off altogether (the targets lie well above the floor).
The physics timestep is 10 ms; the env applies each action for 2 steps (50 Hz control). Against
5 ms steps the joint trajectories differ by at most 0.02 rad (random targets, 4 s), at half the cost.
-->
<mujoco model="arm_reach">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <size memory="32K"/>  <!-- the arena MuJoCo allocates per MjData: plenty here, and N copies stay small -->
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.76 0.9" rgb2="0.95 0.97 1" width="32" height="512"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.74 0.76 0.78" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="6 6" reflectance="0"/>
    <material name="white" rgba="0.93 0.93 0.93 1"/>
    <material name="dark" rgba="0.22 0.22 0.24 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0" density="700" material="white"/>
    <joint axis="0 0 1" armature="0.1" damping="1"/>
    <default class="big">
      <position kp="400" kv="40" forcerange="-87 87"/>
    </default>
    <default class="small">
      <position kp="200" kv="10" forcerange="-12 12"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.5 -1 2.5" dir="-0.2 0.4 -1" castshadow="false"/>
    <light pos="-1 1 2" dir="0.4 -0.4 -1" diffuse="0.4 0.4 0.4" castshadow="false"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.01" material="grid"/>
    <camera name="front" pos="1.5 -1.0 1.0" xyaxes="0.656 0.755 0 -0.296 0.257 0.92"/>
    <camera name="side" pos="0.4 -1.7 0.5" xyaxes="1 0 0 0 0.088 0.996"/>

    <body name="link0">
      <geom type="cylinder" size="0.09 0.06" pos="0 0 0.06" material="dark"/>
      <geom type="capsule" fromto="0 0 0.06 0 0 0.22" size="0.065"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom type="capsule" fromto="0 0 -0.11 0 0 -0.01" size="0.06"/>
        <geom type="cylinder" size="0.062 0.06" quat="1 1 0 0" material="dark"/>
        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom type="capsule" fromto="0 0 0 0 -0.2 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0" gravcomp="1">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom type="capsule" fromto="0 0 -0.12 0 0 0" size="0.055"/>
            <geom type="capsule" fromto="0 0 0 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0" gravcomp="1">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom type="cylinder" size="0.058 0.06" material="dark"/>
              <geom type="capsule" fromto="0 0 0 -0.0825 0.08 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0" gravcomp="1">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom type="capsule" fromto="0 0 -0.3 0 0 -0.05" size="0.05"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom type="cylinder" size="0.05 0.05" material="dark"/>
                  <geom type="capsule" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0" gravcomp="1">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.09" size="0.045" material="dark"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834" gravcomp="1">
                      <geom type="box" size="0.025 0.09 0.025" pos="0 0 0.025"/>
                      <geom type="box" size="0.01 0.01 0.026" pos="0 0.035 0.076" material="dark"/>
                      <geom type="box" size="0.01 0.01 0.026" pos="0 -0.035 0.076" material="dark"/>
                      <site name="end_effector" pos="0 0 0.1034" size="0.008" rgba="1 0.4 0.1 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="target" mocap="true" pos="0.5 0 0.4">
      <geom type="sphere" size="0.02" rgba="0.1 0.8 0.2 0.6" density="0"/>
      <geom type="capsule" fromto="0 0 0 0.06 0 0" size="0.004" rgba="0.9 0.1 0.1 0.8" density="0"/>
      <geom type="capsule" fromto="0 0 0 0 0.06 0" size="0.004" rgba="0.1 0.8 0.1 0.8" density="0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.004" rgba="0.1 0.2 0.9 0.8" density="0"/>
    </body>
  </worldbody>

  <actuator>
    <position name="joint1" joint="joint1" class="big" ctrlrange="-2.8973 2.8973"/>
    <position name="joint2" joint="joint2" class="big" ctrlrange="-1.7628 1.7628"/>
    <position name="joint3" joint="joint3" class="big" ctrlrange="-2.8973 2.8973"/>
    <position name="joint4" joint="joint4" class="big" ctrlrange="-3.0718 -0.0698"/>
    <position name="joint5" joint="joint5" class="small" ctrlrange="-2.8973 2.8973"/>
    <position name="joint6" joint="joint6" class="small" ctrlrange="-0.0175 3.7525"/>
    <position name="joint7" joint="joint7" class="small" ctrlrange="-2.8973 2.8973"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.785 0 -2.356 0 1.571 0.785" ctrl="0 -0.785 0 -2.356 0 1.571 0.785"
         mpos="0.5 0 0.4" mquat="1 0 0 0"/>
  </keyframe>
</mujoco>
