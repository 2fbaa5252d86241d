<mujoco model="arm3 scene">
  <compiler angle="radian" autolimits="true"/>
  <include file="part.xml"/>

  <!-- 2 ms physics step: the PID runs at 500 Hz, one physics step per control tick -->
  <option timestep="0.002" integrator="implicitfast"/>

  <statistic center="0 0 1.3" extent="2.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="64" height="384"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="512" height="512"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="1 1" reflectance="0"/>
  </asset>

  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1" conaffinity="6"/>
    <camera name="overview" pos="4.0 -4.6 2.6" xyaxes="0.755 0.656 0 -0.137 0.157 0.978"/>
    <camera name="side" pos="0 -6.5 1.5" xyaxes="1 0 0 0 0 1"/>
  </worldbody>
</mujoco>
