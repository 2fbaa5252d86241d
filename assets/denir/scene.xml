<!--
  The interaction lab's world: DE NIRO's stationary torso on a pedestal, the table with the lab's three
  circle markers, and a brick. The two arms (part.xml) are attached in code at the torso's mount frames
  (dezniro/interact/scene.py), so this file alone has no arms. Numbers and sources: README.md.
-->
<mujoco model="denir_interact">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <statistic center="0.5 0 1.0" extent="1.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
  </visual>

  <default>
    <default class="scene_visual">
      <geom group="2" contype="0" conaffinity="0" density="0"/>
    </default>
    <default class="scene_collision">
      <geom group="3" density="0" contype="1" conaffinity="2"/>
    </default>
  </default>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.55 0.7" rgb2="0 0 0" width="64" height="384"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3"
      markrgb="0.5 0.5 0.5" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="2 2" reflectance="0"/>
    <material name="table" rgba="0.55 0.4 0.25 1"/>
    <material name="torso" rgba="0.2 0.2 0.22 1"/>
    <material name="blue" rgba="0.1 0.3 0.9 1"/>
    <material name="red" rgba="0.9 0.1 0.1 1"/>
    <material name="green" rgba="0.1 0.75 0.2 1"/>
    <material name="brick" rgba="0.85 0.55 0.2 1"/>
  </asset>

  <worldbody>
    <light pos="0.5 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="floor" contype="1" conaffinity="3"/>

    <!-- pedestal and torso; the torso frame is 0.93 m above the floor -->
    <body name="torso" pos="0 0 0.93">
      <geom class="scene_visual" type="cylinder" size="0.15 0.465" pos="-0.05 0 -0.465" material="torso"/>
      <geom class="scene_visual" type="box" size="0.12 0.17 0.3" pos="-0.02 0 0.25" material="torso"/>
      <geom name="torso" class="scene_collision" type="box" size="0.12 0.17 0.3" pos="-0.02 0 0.25"/>
      <geom class="scene_visual" type="box" size="0.06 0.09 0.07" pos="0.03 0 0.65" material="torso"/>
      <!-- arm mounts: the S0 joint frames (values from Rethink's Baxter kinematics, see README) -->
      <frame name="left_mount" pos="0.064027 0.259027 0.129626" euler="0 0 0.785398"/>
      <frame name="right_mount" pos="0.064027 -0.259027 0.129626" euler="0 0 -0.785398"/>
    </body>

    <!-- the table: top at z = 0.775 m (lab sheet), 0.8 m deep, 1.6 m wide, front edge at x = 0.35 m -->
    <body name="table" pos="0.75 0 0.755">
      <geom name="table_top" class="scene_collision" type="box" size="0.4 0.8 0.02" friction="0.8 0.01 0.001"/>
      <geom class="scene_visual" type="box" size="0.4 0.8 0.02" material="table"/>
      <geom class="scene_visual" type="box" size="0.03 0.03 0.37" pos="0.35 0.75 -0.39" material="table"/>
      <geom class="scene_visual" type="box" size="0.03 0.03 0.37" pos="-0.35 0.75 -0.39" material="table"/>
      <geom class="scene_visual" type="box" size="0.03 0.03 0.37" pos="0.35 -0.75 -0.39" material="table"/>
      <geom class="scene_visual" type="box" size="0.03 0.03 0.37" pos="-0.35 -0.75 -0.39" material="table"/>
      <!-- the lab's circle markers at (0.75, 0.5), (0.75, 0), (0.75, -0.5) m -->
      <geom name="circle_blue" class="scene_visual" type="cylinder" size="0.05 0.0005" pos="0 0.5 0.0205" material="blue"/>
      <geom name="circle_red" class="scene_visual" type="cylinder" size="0.05 0.0005" pos="0 0 0.0205" material="red"/>
      <geom name="circle_green" class="scene_visual" type="cylinder" size="0.05 0.0005" pos="0 -0.5 0.0205" material="green"/>
      <site name="circle_blue" pos="0 0.5 0.02" size="0.005"/>
      <site name="circle_red" pos="0 0 0.02" size="0.005"/>
      <site name="circle_green" pos="0 -0.5 0.02" size="0.005"/>
    </body>

    <!-- the brick: 0.25 m tall (lab sheet), 9 cm along x, 6 cm along y (the side a gripper closes on), 0.5 kg -->
    <body name="brick" pos="0.75 0.5 0.9">
      <freejoint name="brick"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.002754 0.002942 0.000488"/>
      <geom name="brick" type="box" size="0.045 0.03 0.125" material="brick" contype="1" conaffinity="3"
        friction="1.0 0.01 0.001" condim="4"/>
      <site name="brick" size="0.005"/>
    </body>

    <camera name="overview" pos="1.75 -1.15 1.55" xyaxes="0.707 0.707 0 -0.227 0.227 0.947" fovy="55"/>
    <camera name="front" pos="2.2 0 1.3" xyaxes="0 1 0 -0.2 0 0.98"/>
    <camera name="top_down" pos="0.7 0 3.0" xyaxes="0 1 0 -1 0 0"/>
  </worldbody>

  <keyframe>
    <key name="home" qpos="0.75 0.5 0.9 1 0 0 0"/>
  </keyframe>
</mujoco>
