<mujoco model="tablet parts">
  <!-- The 2-D task (thesis §5.1): the fingertip is held on the horizontal plane through its
       rest position (keyframe "home": z = -0.02245 m) by a connect equality to a near-massless
       "puck" that slides freely in x and y on that plane. Plain contact with a plane would be
       one-sided (the finger could lift off). The puck sits at the fingertip's home position,
       so the constraint is satisfied at reset (puck slides at 0). Included by tablet.xml and
       tablet_thesis.xml. -->

  <worldbody>
    <geom name="tablet" type="box" pos="0.06 0 -0.02745" size="0.07 0.06 0.002"
          rgba="0.15 0.15 0.18 0.6" contype="0" conaffinity="0"/>
    <body name="puck" pos="0.07771408 -0.00407283 -0.02245012">
      <joint name="puck_x" type="slide" axis="1 0 0"/>
      <joint name="puck_y" type="slide" axis="0 1 0"/>
      <geom name="puck" type="cylinder" size="0.003 0.0005" mass="0.0001" rgba="0.9 0.9 0.2 1"
            contype="0" conaffinity="0"/>
      <site name="puck" size="0.001"/>
    </body>
  </worldbody>

  <equality>
    <!-- solref = 2 x timestep; solimp close to 1 makes the constraint nearly hard, so muscle
         forces of tens of newtons move the tip < 0.3 mm off the plane (0.9 0.95 let it sag 19 mm) -->
    <connect name="fingertip_on_tablet" site1="fingertip" site2="puck" solref="0.002 1"
             solimp="0.9999 0.9999 0.001"/>
  </equality>
</mujoco>
