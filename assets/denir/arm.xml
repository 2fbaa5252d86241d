<!--
  One DE NIRO arm: Baxter's 7-DOF geometry (joints s0 s1 e0 e1 w0 w1 w2) and a parallel-jaw gripper. The base
  frame is the S0 joint frame (z = the S0 axis). Each body's frame is the DH frame whose z axis is that body's
  joint, so body poses are the fixed part of the standard-DH rows Rz(theta offset) Tz(d) Tx(a) Rx(alpha).
  The arm's actuators are not in this file: dezniro/robots/actuators.py adds one set (joint position servos,
  joint velocity servos or torque motors) and the gripper's position servos, and dezniro/robots/denir.py
  attaches the arm twice, as left/ and right/, at the torso's mounts. Every number and its source: README.md.
-->
<mujoco model="denir_arm">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="denir_arm">
      <joint type="hinge" axis="0 0 1" armature="0.05" damping="0.5" actuatorgravcomp="true"/>
      <default class="wrist">
        <joint armature="0.02" damping="0.2"/>
      </default>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="arm"/>
      </default>
      <default class="collision">
        <!-- the robot class of assets/README.md's collision scheme: contype 2, conaffinity 7 -->
        <geom group="3" density="0" contype="2" conaffinity="7"/>
      </default>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.045" armature="0.01" damping="5" actuatorgravcomp="true"/>
        <default class="pad">
          <geom type="box" size="0.012 0.006 0.03" density="0" group="3" contype="2" conaffinity="7"
            friction="1.5 0.02 0.001" condim="4" solref="0.004 1" solimp="0.95 0.99 0.001" priority="1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="arm" rgba="0.75 0.1 0.1 1"/>
    <material name="joint" rgba="0.2 0.2 0.2 1"/>
    <material name="gripper" rgba="0.3 0.3 0.35 1"/>
  </asset>

  <worldbody>
    <body name="s0" childclass="denir_arm" gravcomp="1">
      <joint name="s0" range="-1.7016 1.7016"/>
      <inertial pos="0.01 0 0.15" mass="5.70044" diaginertia="0.047 0.037 0.036"/>
      <geom class="visual" type="cylinder" size="0.07 0.135" pos="0 0 0.135" material="joint"/>
      <geom class="collision" type="cylinder" size="0.07 0.135" pos="0 0 0.135"/>
      <body name="s1" pos="0.069 0 0.27035" quat="0.707107 -0.707107 0 0" gravcomp="1">
        <joint name="s1" range="-2.147 1.047"/>
        <inertial pos="0 0 0" mass="3.22698" diaginertia="0.028 0.021 0.012"/>
        <geom class="visual" type="sphere" size="0.07"/>
        <body name="e0" quat="0.5 0.5 0.5 0.5" gravcomp="1">
          <joint name="e0" range="-3.0542 3.0542"/>
          <inertial pos="0 0 0.18" mass="4.31272" diaginertia="0.027 0.026 0.012"/>
          <geom class="visual" type="capsule" size="0.055" fromto="0 0 0.06 0 0 0.33"/>
          <geom class="collision" type="capsule" size="0.055" fromto="0 0 0.1 0 0 0.33"/>
          <body name="e1" pos="0.069 0 0.36442" quat="0.707107 -0.707107 0 0" gravcomp="1">
            <joint name="e1" range="-0.05 2.618"/>
            <inertial pos="0 0 0" mass="2.07206" diaginertia="0.013 0.009 0.007"/>
            <geom class="visual" type="sphere" size="0.06" material="joint"/>
            <geom class="collision" type="sphere" size="0.06"/>
            <body name="w0" quat="0.707107 0.707107 0 0" gravcomp="1">
              <joint name="w0" class="wrist" range="-3.059 3.059"/>
              <inertial pos="0 0 0.2" mass="2.24665" diaginertia="0.017 0.017 0.004"/>
              <geom class="visual" type="capsule" size="0.045" fromto="0 0 0.08 0 0 0.34"/>
              <geom class="collision" type="capsule" size="0.045" fromto="0 0 0.1 0 0 0.34"/>
              <body name="w1" pos="0.01 0 0.37429" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint name="w1" class="wrist" range="-1.5707 2.094"/>
                <inertial pos="0 0 0" mass="1.60979" diaginertia="0.009 0.007 0.005"/>
                <geom class="visual" type="sphere" size="0.05" material="joint"/>
                <geom class="collision" type="sphere" size="0.05"/>
                <body name="w2" quat="0.707107 0.707107 0 0" gravcomp="1">
                  <joint name="w2" class="wrist" range="-3.059 3.059"/>
                  <inertial pos="0 0 0.1" mass="0.35093" diaginertia="0.0003 0.0003 0.0003"/>
                  <geom class="visual" type="capsule" size="0.04" fromto="0 0 0.05 0 0 0.2"/>
                  <geom class="collision" type="capsule" size="0.04" fromto="0 0 0.08 0 0 0.19"/>
                  <!-- the hand flange: the end of the DH chain, d = 0.229525 m -->
                  <body name="hand" pos="0 0 0.229525" gravcomp="1">
                    <site name="flange" size="0.01"/>
                    <inertial pos="0 0 0.02" mass="0.5" diaginertia="0.0008 0.0008 0.0006"/>
                    <geom class="visual" type="box" size="0.03 0.07 0.02" pos="0 0 0.02" material="gripper"/>
                    <geom class="collision" type="box" size="0.03 0.07 0.02" pos="0 0 0.02"/>
                    <!-- the tool centre point, between the finger pads -->
                    <site name="tcp" pos="0 0 0.1" size="0.008" rgba="0 1 0 1"/>
                    <body name="finger_left" pos="0 0.005 0.04" gravcomp="1">
                      <joint name="finger_left" class="finger"/>
                      <inertial pos="0 0 0.03" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
                      <geom class="visual" type="box" size="0.012 0.006 0.045" pos="0 0.006 0.045" material="gripper"/>
                      <geom name="pad_left" class="pad" pos="0 0.006 0.06"/>
                    </body>
                    <body name="finger_right" pos="0 -0.005 0.04" gravcomp="1">
                      <joint name="finger_right" class="finger" axis="0 -1 0"/>
                      <inertial pos="0 0 0.03" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
                      <geom class="visual" type="box" size="0.012 0.006 0.045" pos="0 -0.006 0.045" material="gripper"/>
                      <geom name="pad_right" class="pad" pos="0 -0.006 0.06"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <keyframe>
    <!-- Baxter's "neutral" pose, gripper open -->
    <key name="home" qpos="0 -0.55 0 0.75 0 1.26 0 0.045 0.045"/>
  </keyframe>
</mujoco>
