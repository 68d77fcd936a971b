<mujoco model="finger scene">
  <!-- The free finger (3-D task) with MuJoCo muscles: finger.xml + floor, light, cameras. README.md. -->
  <include file="finger.xml"/>
  <include file="scene_parts.xml"/>
</mujoco>
