<mujoco model="finger on a tablet">
  <!-- The tablet finger (2-D task, thesis 5.1) with MuJoCo muscles: scene.xml + the puck that
       holds the fingertip on a horizontal plane. README.md. -->
  <include file="scene.xml"/>
  <include file="tablet_parts.xml"/>
</mujoco>
