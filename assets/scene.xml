<!-- mpbft-mj world: ground, light and sky around the rocket of rocket.xml. -->
<mujoco model="mpbft_scene">
  <include file="rocket.xml"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>

  <statistic center="0 0 10" extent="30"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-15"/>
    <map zfar="20000"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.6 0.85" rgb2="0.05 0.1 0.2" width="512" height="3072"/>
    <texture type="2d" name="pad" builtin="checker" mark="edge" rgb1="0.35 0.36 0.37" rgb2="0.30 0.31 0.32"
             markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="pad" texture="pad" texuniform="true" texrepeat="0.2 0.2" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 2000" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="pad" contype="1" conaffinity="1"/>
  </worldbody>
</mujoco>
