<mujoco model="three-hinge chain, general actuators">
  <!-- Test model for plants.mjcf.MjcfPlant: 3 DoF under gravity, five <general> actuators
       (first-order filter dynamics → activation states) on joints, one on a fixed tendon;
       the body comes from an <include>, a mesh from meshdir. Site "tip". -->
  <compiler angle="degree" autolimits="true" meshdir="meshes"/>
  <option timestep="0.002"/>
  <asset><mesh name="tetra" file="tetra.obj"/></asset>
  <default><geom contype="0" conaffinity="0"/></default>
  <include file="chain3_body.xml"/>
  <tendon>
    <fixed name="j12"><joint joint="j1" coef="1"/><joint joint="j2" coef="1"/></fixed>
  </tendon>
  <actuator>
    <general name="a1_pos" joint="j1" ctrlrange="0 1" gainprm="4" dyntype="filter" dynprm="0.02"/>
    <general name="a1_neg" joint="j1" ctrlrange="0 1" gainprm="-4" dyntype="filter" dynprm="0.02"/>
    <general name="a2" joint="j2" ctrlrange="-1 1" gainprm="2" dyntype="filter" dynprm="0.02"/>
    <general name="a3" joint="j3" ctrlrange="-1 1" gainprm="1"/>
    <general name="a12" tendon="j12" ctrlrange="0 1" gainprm="2" dyntype="filter" dynprm="0.05"/>
  </actuator>
</mujoco>
