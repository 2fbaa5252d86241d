<!--
  The planning lab's arena: the floor, a light and the cameras. The walls come from the occupancy map
  (dezniro/scenes/arena.py) and DE NIRO is attached in code at the frame "denir", its base driving.
-->
<mujoco model="denir_arena">
  <compiler angle="radian" autolimits="true"/>

  <!-- 4 ms physics step, the base controller runs at 50 Hz (every 5 steps); against 1 and 2 ms: README.md -->
  <option timestep="0.005" integrator="discrete" cone="elliptic"/>

  <statistic center="0 0 0.5" extent="11"/>

  <visual>
    <headlight diffuse="0.7 0.7 0.7" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global azimuth="90" elevation="-89" offwidth="1280" offheight="1280"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.85 0.85 0.85" rgb2="0.78 0.78 0.78"
      markrgb="0.6 0.6 0.6" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="1 1" reflectance="0"/>
  </asset>

  <worldbody>
    <light pos="0 0 20" dir="0 0 -1" directional="true"/>
    <!-- the world class of assets/README.md's collision scheme: contype 1, conaffinity 6 -->
    <geom name="floor" size="0 0 0.05" type="plane" material="floor" contype="1" conaffinity="6"/>
    <frame name="denir"/>
    <!-- the lab's map is 20.2 m square centred on the origin: fovy = 2 atan(10.6 / 27) = 42.9 deg -->
    <camera name="top_down" pos="0 0 27" xyaxes="1 0 0 0 1 0" fovy="42.9"/>
    <camera name="follow" mode="trackcom" pos="-4 -4 5" xyaxes="0.707 -0.707 0 0.4 0.4 0.82"/>
  </worldbody>
</mujoco>
