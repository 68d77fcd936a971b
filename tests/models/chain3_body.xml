<mujoco>
  <!-- included by chain3_general.xml: a vertical three-hinge chain with joint springs -->
  <worldbody>
    <body name="link1" pos="0 0 0.5">
      <joint name="j1" axis="0 1 0" range="-90 90" stiffness="20" damping="2"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.015" mass="0.3"/>
      <body name="link2" pos="0 0 -0.15">
        <joint name="j2" axis="0 1 0" range="-90 90" stiffness="10" damping="1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.15" size="0.012" mass="0.2"/>
        <body name="link3" pos="0 0 -0.15">
          <joint name="j3" axis="1 0 0" range="-60 60" stiffness="6" damping="0.6"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.01" mass="0.1"/>
          <geom type="mesh" mesh="tetra" contype="0" conaffinity="0" mass="0"/>
          <site name="tip" pos="0 0 -0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
