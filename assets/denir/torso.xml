<!--
  DE NIRO's torso: the pedestal column from the chassis top (0.38 m above the floor) to the torso frame
  (0.93 m), the torso and the head, and the two arm mounts. dezniro/robots/denir.py attaches it as torso/
  at the base's torso_mount, and the arms at left_mount and right_mount. Numbers and sources: README.md.
-->
<mujoco model="denir_torso">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="denir_torso">
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="torso"/>
      </default>
      <default class="collision">
        <!-- the robot class of assets/README.md's collision scheme: contype 2, conaffinity 7 -->
        <geom group="3" density="0" contype="2" conaffinity="7"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="torso" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <!-- the torso frame; the pedestal runs down to the chassis top, 0.55 m below -->
    <body name="body" childclass="denir_torso">
      <inertial pos="-0.03 0 0.05" mass="15" diaginertia="0.9 0.85 0.2"/>
      <geom class="visual" type="cylinder" size="0.15 0.275" pos="-0.05 0 -0.275"/>
      <geom name="pedestal" class="collision" type="cylinder" size="0.15 0.275" pos="-0.05 0 -0.275"/>
      <geom class="visual" type="box" size="0.12 0.17 0.3" pos="-0.02 0 0.25"/>
      <geom name="shell" class="collision" type="box" size="0.12 0.17 0.3" pos="-0.02 0 0.25"/>
      <geom class="visual" type="box" size="0.06 0.09 0.07" pos="0.03 0 0.65"/>
      <!-- arm mounts: the S0 joint frames (values from Rethink's Baxter kinematics, see README) -->
      <frame name="left_mount" pos="0.064027 0.259027 0.129626" euler="0 0 0.785398"/>
      <frame name="right_mount" pos="0.064027 -0.259027 0.129626" euler="0 0 -0.785398"/>
    </body>
  </worldbody>
</mujoco>
