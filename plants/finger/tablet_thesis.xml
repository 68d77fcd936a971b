<mujoco model="finger on a tablet, thesis muscles">
  <!-- The tablet finger (2-D task) with the thesis muscle model: scene_thesis.xml + the puck. README.md. -->
  <include file="scene_thesis.xml"/>
  <include file="tablet_parts.xml"/>
</mujoco>
