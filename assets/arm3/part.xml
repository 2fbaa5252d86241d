<!--
  3-link arm of the DE NIRO "model" lab (lab 1). Every number is explained in README.md.
  Kinematics follow the lab's modified (Craig) DH table: q0 yaw at the base, q1 and q2 pitch.
  Positive q1/q2 raise the links: the pitch axes are -y of the link frame (DH z2 = -y1).
-->
<mujoco model="arm3">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="arm3">
      <!-- armature: reflected rotor inertia of a geared joint motor (see README) -->
      <joint type="hinge" armature="2.0" damping="0" limited="false"/>
      <motor gear="1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="link"/>
      </default>
      <default class="collision">
        <!-- the robot class of assets/README.md's collision scheme: contype 2, conaffinity 7 -->
        <geom group="3" density="0" contype="2" conaffinity="7"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="link" rgba="0.85 0.45 0.1 1"/>
    <material name="column" rgba="0.3 0.3 0.35 1"/>
    <material name="tool" rgba="0.1 0.6 0.9 1"/>
  </asset>

  <worldbody>
    <!-- DH row 1: theta = q0 about world z at the floor, d = l0 = 1 m column -->
    <body name="column" childclass="arm3">
      <joint name="q0" axis="0 0 1"/>
      <inertial pos="0 0 0.5" mass="5.0" diaginertia="0.42 0.42 0.025"/>
      <geom class="visual" type="cylinder" size="0.1 0.5" pos="0 0 0.5" material="column"/>
      <!-- collision column stops 5 cm above the floor: a yawing column must not rub on it -->
      <geom class="collision" type="cylinder" size="0.1 0.45" pos="0 0 0.5"/>
      <!-- DH row 2: alpha = pi/2, theta = q1 -->
      <body name="link1" pos="0 0 1.0">
        <joint name="q1" axis="0 -1 0"/>
        <inertial pos="0.5 0 0" mass="0.5" diaginertia="0.000225 0.0417 0.0417"/>
        <geom class="visual" type="capsule" size="0.045" fromto="0 0 0 1.0 0 0"/>
        <geom class="collision" type="capsule" size="0.03" fromto="0.06 0 0 0.94 0 0"/>
        <!-- DH row 3: a = l1 = 1 m, theta = q2 -->
        <body name="link2" pos="1.0 0 0">
          <joint name="q2" axis="0 -1 0"/>
          <inertial pos="0.5 0 0" mass="0.5" diaginertia="0.000225 0.0417 0.0417"/>
          <geom class="visual" type="capsule" size="0.045" fromto="0 0 0 1.0 0 0"/>
          <geom class="collision" type="capsule" size="0.03" fromto="0.06 0 0 0.94 0 0"/>
          <!-- DH row 4: a = l2 = 1 m to the end effector -->
          <body name="ee" pos="1.0 0 0">
            <inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>
            <geom class="visual" type="sphere" size="0.05" material="tool"/>
            <site name="ee" size="0.01" rgba="1 0 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- torque limits: see README (sized to hold the lab's 30 kg payload at full reach) -->
    <motor name="q0" joint="q0" class="arm3" ctrlrange="-300 300" forcerange="-300 300"/>
    <motor name="q1" joint="q1" class="arm3" ctrlrange="-1000 1000" forcerange="-1000 1000"/>
    <motor name="q2" joint="q2" class="arm3" ctrlrange="-500 500" forcerange="-500 500"/>
  </actuator>

  <sensor>
    <framepos name="ee_pos" objtype="site" objname="ee"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0"/>
  </keyframe>
</mujoco>
