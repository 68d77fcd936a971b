<mujoco model="finger scene parts">
  <!-- Floor, light and the two cameras of the thesis figures: "top" looks straight down (2-D
       task, thesis Fig. 5.2a) and "left" looks from the radial (+y, thumb) side at the x-z plane
       (3-D task, Fig. 5.2c). Included by scene.xml and scene_thesis.xml. -->

  <statistic center="0.04 0 -0.02" extent="0.12"/>
  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="20 20" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.05 -0.1 0.4" dir="0 0.25 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.12" size="0.3 0.3 0.01" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="top" pos="0.035 0 0.30" xyaxes="1 0 0  0 1 0" fovy="35"/>
    <camera name="left" pos="0.035 0.30 -0.015" xyaxes="-1 0 0  0 0 1" fovy="35"/>
  </worldbody>
</mujoco>
