<mujoco model="planar two-joint arm, four muscles">
  <!-- A horizontal planar arm (shoulder, elbow about z) with antagonistic muscle pairs on
       spatial tendons; end-effector site "hand". Joint springs give every activation one
       equilibrium. Read by plants.mjcf.MjcfPlant (conf/plant/{{package}}_arm.yaml). -->
  <compiler angle="degree" autolimits="true">
    <lengthrange inttotal="40" interval="4"/>
  </compiler>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="1.2" stiffness="8" armature="0.001" solreflimit="0.004 1"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
    <site size="0.005"/>
    <muscle ctrlrange="0 1" vmax="10"/>
  </default>
  <worldbody>
    <site name="sh_flex_o" pos="-0.05 0.08 0"/>
    <site name="sh_ext_o" pos="-0.05 -0.08 0"/>
    <body name="upper">
      <joint name="shoulder" range="-60 100" springref="20"/>
      <geom fromto="0 0 0 0.3 0 0" size="0.02" mass="0.3"/>
      <site name="sh_flex_i" pos="0.12 0.02 0"/>
      <site name="sh_ext_i" pos="0.12 -0.02 0"/>
      <site name="el_flex_o" pos="0.10 0.03 0"/>
      <site name="el_ext_o" pos="0.22 -0.03 0"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" range="0 140" springref="70"/>
        <geom fromto="0 0 0 0.3 0 0" size="0.018" mass="0.2"/>
        <site name="el_flex_i" pos="0.06 0.02 0"/>
        <site name="olecranon" pos="-0.01 -0.03 0"/>
        <site name="el_ext_i" pos="0.06 -0.02 0"/>
        <site name="hand" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="sh_flex"><site site="sh_flex_o"/><site site="sh_flex_i"/></spatial>
    <spatial name="sh_ext"><site site="sh_ext_o"/><site site="sh_ext_i"/></spatial>
    <spatial name="el_flex"><site site="el_flex_o"/><site site="el_flex_i"/></spatial>
    <spatial name="el_ext"><site site="el_ext_o"/><site site="olecranon"/><site site="el_ext_i"/></spatial>
  </tendon>
  <actuator>
    <muscle name="sh_flex" tendon="sh_flex" force="60"/>
    <muscle name="sh_ext" tendon="sh_ext" force="60"/>
    <muscle name="el_flex" tendon="el_flex" force="50"/>
    <muscle name="el_ext" tendon="el_ext" force="50"/>
  </actuator>
</mujoco>
