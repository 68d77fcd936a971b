<mujoco model="finger scene, thesis muscles">
  <!-- The free finger (3-D task) with the thesis muscle model (muscles_thesis.xml): same
       bones, joints, tendons and site as scene.xml; only the actuators differ. README.md. -->
  <include file="finger_body.xml"/>
  <include file="muscles_thesis.xml"/>
  <include file="scene_parts.xml"/>
</mujoco>
