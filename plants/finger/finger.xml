<mujoco model="finger">
  <!-- The finger with MuJoCo muscles (the default "mujoco" muscle model): bones, joints and
       tendons (finger_body.xml) + actuators (muscles_mujoco.xml). README.md. -->
  <include file="finger_body.xml"/>
  <include file="muscles_mujoco.xml"/>
</mujoco>
