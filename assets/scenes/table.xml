<!--
  The interaction lab's world: the floor, the table with the lab's three circle markers, lights and cameras.
  DE NIRO is attached in code at the frame "denir" (dezniro/robots/denir.py), and the objects (bricks, a
  wall, a sponge, obstacles) come from the scenario file (dezniro/scenes/objects.py). Numbers: README.md.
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
      <!-- the world class of assets/README.md's collision scheme: contype 1, conaffinity 6 -->
      <geom group="3" density="0" contype="1" conaffinity="6"/>
    </default>
  </default>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.55 0.7" rgb2="0 0 0" width="64" height="384"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.3 0.32 0.35" rgb2="0.25 0.27 0.3"
      markrgb="0.5 0.5 0.5" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="2 2" reflectance="0"/>
    <material name="table" rgba="0.55 0.4 0.25 1"/>
    <material name="blue" rgba="0.1 0.3 0.9 1"/>
    <material name="red" rgba="0.9 0.1 0.1 1"/>
    <material name="green" rgba="0.1 0.75 0.2 1"/>
  </asset>

  <worldbody>
    <light pos="0.5 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="floor" contype="1" conaffinity="6"/>

    <!-- DE NIRO stands here: its base on the floor at the origin, facing the table along +x -->
    <frame name="denir"/>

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

    <camera name="overview" pos="1.75 -1.15 1.55" xyaxes="0.707 0.707 0 -0.227 0.227 0.947" fovy="55"/>
    <camera name="front" pos="2.2 0 1.3" xyaxes="0 1 0 -0.2 0 0.98"/>
    <camera name="top_down" pos="0.7 0 3.0" xyaxes="0 1 0 -1 0 0"/>
  </worldbody>

</mujoco>
