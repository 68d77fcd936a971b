<mujoco model="finger muscles: MuJoCo">
  <!-- The "mujoco" muscle model: MuJoCo <muscle> actuators (activation dynamics 10 / 40 ms,
       Hill-type force-length-velocity curves) on the six tendons of finger_body.xml. -->
  <default>
    <default class="muscle">
      <muscle ctrlrange="0 1" timeconst="0.01 0.04" range="0.75 1.05" lmin="0.5" lmax="1.6"
              vmax="10" fpmax="1.3" fvmax="1.2"/>
    </default>
  </default>

  <actuator>
    <!-- peak isometric forces tuned for a spread-out workspace (README.md, "Strengths") -->
    <muscle name="DI" class="muscle" tendon="DI" force="40"/>
    <muscle name="EDC" class="muscle" tendon="EDC" force="60"/>
    <muscle name="FDP" class="muscle" tendon="FDP" force="60"/>
    <muscle name="FDS" class="muscle" tendon="FDS" force="50"/>
    <muscle name="LU" class="muscle" tendon="LU" force="20"/>
    <muscle name="PI" class="muscle" tendon="PI" force="35"/>
  </actuator>
</mujoco>
