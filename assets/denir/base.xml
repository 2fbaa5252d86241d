<!--
  DE NIRO's wheeled base: a round differential-drive chassis, 1.0 m across, two driven wheels and two ball
  casters, with the torso mount on top. dezniro/robots/denir.py attaches it as base/ and the torso at
  torso_mount; in the table scenes it is fixed to the floor (free joint and wheel joints removed, as if on its
  brakes), in the planning arena it drives. Numbers and their origin: README.md.
-->
<mujoco model="denir_base">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="denir_base">
      <joint damping="0.05"/>
      <velocity kv="40" ctrlrange="-12 12" forcerange="-60 60"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <!-- the robot class of assets/README.md's collision scheme: contype 2, conaffinity 7 -->
        <geom group="3" density="0" contype="2" conaffinity="7"/>
        <default class="wheel">
          <geom type="cylinder" size="0.1 0.025" friction="1.2 0.01 0.001"/>
        </default>
        <default class="caster">
          <!-- frictionless ball casters: condim 1 -->
          <geom type="sphere" size="0.04" condim="1" priority="1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="chassis" rgba="0.15 0.15 0.18 1"/>
    <material name="wheel" rgba="0.05 0.05 0.05 1"/>
    <material name="marker" rgba="1 0.9 0.1 1"/>
  </asset>

  <worldbody>
    <!-- base frame: on the floor, between the wheel contact points, x forward -->
    <body name="chassis" childclass="denir_base">
      <freejoint name="root"/>
      <inertial pos="0 0 0.24" mass="45" diaginertia="3.1 3.1 5.6"/>
      <geom name="chassis" class="collision" type="cylinder" size="0.5 0.14" pos="0 0 0.24"/>
      <geom class="visual" type="cylinder" size="0.5 0.14" pos="0 0 0.24" material="chassis"/>
      <!-- a heading marker on the front of the chassis, so the top-down video shows which way it faces -->
      <geom class="visual" type="box" size="0.1 0.03 0.005" pos="0.35 0 0.385" material="marker"/>
      <geom name="caster_front" class="caster" pos="0.38 0 0.04"/>
      <geom name="caster_rear" class="caster" pos="-0.38 0 0.04"/>
      <site name="center" pos="0 0 0" size="0.02"/>
      <!-- the torso's frame: 0.93 m above the floor, where Baxter's torso frame stands on its pedestal -->
      <frame name="torso_mount" pos="0 0 0.93"/>
      <body name="wheel_left" pos="0 0.3 0.1">
        <joint name="wheel_left" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.0053 0.01 0.0053"/>
        <geom name="wheel_left" class="wheel" euler="1.5707963 0 0"/>
        <geom class="visual" type="cylinder" size="0.1 0.025" euler="1.5707963 0 0" material="wheel"/>
      </body>
      <body name="wheel_right" pos="0 -0.3 0.1">
        <joint name="wheel_right" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.0053 0.01 0.0053"/>
        <geom name="wheel_right" class="wheel" euler="1.5707963 0 0"/>
        <geom class="visual" type="cylinder" size="0.1 0.025" euler="1.5707963 0 0" material="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="wheel_left" joint="wheel_left" class="denir_base"/>
    <velocity name="wheel_right" joint="wheel_right" class="denir_base"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
