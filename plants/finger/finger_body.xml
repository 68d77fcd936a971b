<mujoco model="finger body">
  <!-- Human index finger without actuators: fixed metacarpal, three phalanges, MCP flexion +
       abduction, PIP, DIP; six spatial tendons. The muscles on them are a separate file per
       muscle model (muscles_mujoco.xml, muscles_thesis.xml). Every number and its source:
       README.md. SI units.
       Frame: MCP joint at the origin, finger along +x, dorsum up (+z), +y = radial (thumb side,
       right hand). Flexion turns the tip down (-z). -->
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="finger">
      <joint type="hinge" armature="2e-06" solreflimit="0.002 1"/>
      <geom type="capsule" contype="0" conaffinity="0" rgba="0.93 0.80 0.70 1"/>
      <site size="0.0008" rgba="0.8 0.2 0.2 1" group="3"/>
      <default class="wrap">
        <geom type="cylinder" mass="0" rgba="0.3 0.3 0.9 0.3" group="3"/>
      </default>
      <default class="side">
        <site size="0.0005" rgba="0.3 0.3 0.9 1" group="3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Tendon routing. Volar (flexor-side) crossings: a via-site pair, one site on each bone at
         +-a along the bone and d below the joint axis, a = 1.3 d (1.4 d at the PIP) so the two
         sites never meet within the joint range (they would at 2 atan(a/d)) and the moment arm
         stays positive: it grows from d at 0 deg to ~1.6 d at full flexion. Dorsal (extensor
         side) crossings wrap over a cylinder on the joint axis (constant moment arm = radius).
         Site names: <muscle>_<joint>0 on the proximal bone, <muscle>_<joint>1 on the distal. -->
    <body name="metacarpal" childclass="finger">
      <geom name="metacarpal" fromto="-0.068 0 0  -0.006 0 0" size="0.0095" mass="0.02"/>
      <site name="FDP_origin" pos="-0.060 0 -0.008"/>
      <site name="FDP_mcp0" pos="-0.0100 0 -0.0077"/>
      <site name="FDS_origin" pos="-0.060 0.001 -0.007"/>
      <site name="FDS_mcp0" pos="-0.0090 0.001 -0.0069"/>
      <site name="EDC_origin" pos="-0.060 0 0.009"/>
      <site name="EDC_mcp0" pos="-0.015 0 0.0087"/>
      <site name="LU_origin" pos="-0.035 0.003 -0.008"/>
      <site name="LU_mcp0" pos="-0.0032 0.0066 -0.0025"/>
      <site name="PI_origin" pos="-0.045 -0.007 -0.005"/>
      <site name="PI_mcp0" pos="-0.0037 -0.0067 -0.0029"/>
      <site name="DI_origin" pos="-0.045 0.009 0"/>
      <site name="DI_mcp0" pos="-0.003 0.0059 0.0005"/>

      <body name="proximal">
        <joint name="mcp_abd" axis="0 0 1" range="-15 15" stiffness="1.0"
               springref="-3" damping="0.01"/>
        <joint name="mcp_flex" axis="0 1 0" range="-20 90" stiffness="0.75"
               springref="0" damping="0.01"/>
        <geom name="proximal" fromto="0.004 0 0  0.0386 0 0" size="0.0085" mass="0.008"/>
        <geom name="mcp_ext" class="wrap" size="0.0087 0.006" zaxis="0 1 0"/>
        <site name="mcp_ext_side" class="side" pos="0 0 0.02"/>
        <site name="FDP_mcp1" pos="0.0100 0 -0.0077"/>
        <site name="FDP_pip0" pos="0.0349 0 -0.0055"/>
        <site name="FDS_mcp1" pos="0.0090 0.001 -0.0069"/>
        <site name="FDS_pip0" pos="0.0372 0.001 -0.0038"/>
        <site name="EDC_mcp1" pos="0.015 0 0.0087"/>
        <site name="EDC_pip0" pos="0.0326 0 0.0052"/>
        <site name="LU_mcp1" pos="0.0032 0.0066 -0.0025"/>
        <site name="LU_pip0" pos="0.0306 0.004 0.003"/>
        <site name="PI_mcp1" pos="0.0037 -0.0067 -0.0029"/>
        <site name="PI_pip0" pos="0.0306 -0.004 0.003"/>
        <site name="DI_insertion" pos="0.008 0.0059 0.0005"/>

        <body name="middle" pos="0.0426 0 0">
          <joint name="pip" axis="0 1 0" range="0 100" stiffness="0.42"
                 springref="20" damping="0.005"/>
          <geom name="middle" fromto="0.003 0 0  0.0221 0 0" size="0.0075" mass="0.0045"/>
          <geom name="pip_ext" class="wrap" size="0.0052 0.006" zaxis="0 1 0"/>
          <geom name="pip_band" class="wrap" size="0.003 0.006" zaxis="0 1 0"/>
          <site name="pip_side" class="side" pos="0 0 0.015"/>
          <site name="FDP_pip1" pos="0.0077 0 -0.0055"/>
          <site name="FDP_dip0" pos="0.0206 0 -0.0034"/>
          <site name="FDS_pip1" pos="0.0054 0.001 -0.0038"/>
          <site name="FDS_insertion" pos="0.010 0.001 -0.0036"/>
          <site name="EDC_pip1" pos="0.008 0 0.0052"/>
          <site name="EDC_dip0" pos="0.0181 0 0.0036"/>
          <site name="LU_pip1" pos="0.008 0.003 0.003"/>
          <site name="LU_dip0" pos="0.0181 0.002 0.0025"/>
          <site name="PI_pip1" pos="0.008 -0.003 0.003"/>
          <site name="PI_dip0" pos="0.0181 -0.002 0.0025"/>

          <body name="distal" pos="0.0251 0 0">
            <joint name="dip" axis="0 1 0" range="-15 85" stiffness="0.25"
                   springref="30" damping="0.0025"/>
            <geom name="distal" fromto="0.003 0 0  0.0121 0 0" size="0.006" mass="0.003"/>
            <geom name="dip_ext" class="wrap" size="0.0036 0.006" zaxis="0 1 0"/>
            <geom name="dip_band" class="wrap" size="0.0025 0.006" zaxis="0 1 0"/>
            <site name="dip_side" class="side" pos="0 0 0.015"/>
            <site name="FDP_dip1" pos="0.0045 0 -0.0034"/>
            <site name="FDP_insertion" pos="0.010 0 -0.0032"/>
            <site name="EDC_dip1" pos="0.007 0 0.0036"/>
            <site name="LU_dip1" pos="0.007 0.001 0.0025"/>
            <site name="PI_dip1" pos="0.007 -0.001 0.0025"/>
            <site name="fingertip" pos="0.0181 0 0" size="0.002" rgba="1 0.1 0.1 1" group="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="FDP" width="0.0007" rgba="0.8 0.2 0.2 1">
      <site site="FDP_origin"/><site site="FDP_mcp0"/><site site="FDP_mcp1"/>
      <site site="FDP_pip0"/><site site="FDP_pip1"/><site site="FDP_dip0"/>
      <site site="FDP_dip1"/><site site="FDP_insertion"/>
    </spatial>
    <spatial name="FDS" width="0.0007" rgba="0.9 0.5 0.2 1">
      <site site="FDS_origin"/><site site="FDS_mcp0"/><site site="FDS_mcp1"/>
      <site site="FDS_pip0"/><site site="FDS_pip1"/><site site="FDS_insertion"/>
    </spatial>
    <spatial name="EDC" width="0.0007" rgba="0.2 0.4 0.9 1">
      <site site="EDC_origin"/><site site="EDC_mcp0"/>
      <geom geom="mcp_ext" sidesite="mcp_ext_side"/>
      <site site="EDC_mcp1"/><site site="EDC_pip0"/>
      <geom geom="pip_ext" sidesite="pip_side"/>
      <site site="EDC_pip1"/><site site="EDC_dip0"/>
      <geom geom="dip_ext" sidesite="dip_side"/>
      <site site="EDC_dip1"/>
    </spatial>
    <spatial name="LU" width="0.0005" rgba="0.2 0.8 0.3 1">
      <site site="LU_origin"/><site site="LU_mcp0"/><site site="LU_mcp1"/>
      <site site="LU_pip0"/>
      <geom geom="pip_band" sidesite="pip_side"/>
      <site site="LU_pip1"/><site site="LU_dip0"/>
      <geom geom="dip_band" sidesite="dip_side"/>
      <site site="LU_dip1"/>
    </spatial>
    <spatial name="PI" width="0.0005" rgba="0.6 0.2 0.8 1">
      <site site="PI_origin"/><site site="PI_mcp0"/><site site="PI_mcp1"/>
      <site site="PI_pip0"/>
      <geom geom="pip_band" sidesite="pip_side"/>
      <site site="PI_pip1"/><site site="PI_dip0"/>
      <geom geom="dip_band" sidesite="dip_side"/>
      <site site="PI_dip1"/>
    </spatial>
    <spatial name="DI" width="0.0005" rgba="0.9 0.8 0.2 1">
      <site site="DI_origin"/><site site="DI_mcp0"/><site site="DI_insertion"/>
    </spatial>
  </tendon>


  <keyframe>
    <!-- rest posture = the joints' spring references; finger joints only (other models that
         include this file keep their own joints at qpos0) -->
    <key name="home" qpos="-0.052360 0.000000 0.349066 0.523599"/>
  </keyframe>
</mujoco>
