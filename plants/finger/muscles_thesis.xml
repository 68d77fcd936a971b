<mujoco model="finger muscles: thesis">
  <!-- The "thesis" muscle model (thesis 4.1, Fig. 4.2; the face model of ch. 3): one actuator per
       tendon of finger_body.xml, no activation state (dyntype none: the activation u is the
       control), tension T piecewise linear in tendon length L, zero up to the slack length L_s,
       then slope k, and activation shifts the curve left by s*u:
           T(L, u, V) = max(0, k (L - L_s + s u) + b V)        (capped at 5 x its rest strength)
       MuJoCo form: force = gain*u + bias, gain = -k s, bias = k L_s - k L - b V (gaintype and
       biastype "affine"); force < 0 pulls, so forcerange "-cap 0" clamps it to tension only.
       u = 0 gives the passive curve. b (damping while taut) = k x 90 ms. How k, L_s, s, b were
       chosen (L_s = tendon length at keyframe "home"; k s = the MuJoCo muscle's full-activation
       force there; k = k s / (3 x tendon length range)): README.md, "Thesis muscle model". -->
  <default>
    <default class="thesis_muscle">
      <general dyntype="none" gaintype="affine" biastype="affine" ctrllimited="true"
               ctrlrange="0 1" forcelimited="true"/>
    </default>
  </default>

  <actuator>
    <!-- DI: k 3860 N/m, L_s 53.42 mm, s 10.10 mm, b 347.4 N.s/m -->
    <general name="DI" class="thesis_muscle" tendon="DI" gainprm="-38.986"
             biasprm="206.2012 -3860 -347.4" forcerange="-195 0"/>
    <!-- EDC: k 464 N/m, L_s 138.86 mm, s 97.90 mm, b 41.76 N.s/m -->
    <general name="EDC" class="thesis_muscle" tendon="EDC" gainprm="-45.4256"
             biasprm="64.43104 -464 -41.76" forcerange="-227 0"/>
    <!-- FDP: k 490 N/m, L_s 133.75 mm, s 122.49 mm, b 44.1 N.s/m -->
    <general name="FDP" class="thesis_muscle" tendon="FDP" gainprm="-60.0201"
             biasprm="65.5375 -490 -44.1" forcerange="-300 0"/>
    <!-- FDS: k 618 N/m, L_s 111.34 mm, s 80.88 mm, b 55.62 N.s/m -->
    <general name="FDS" class="thesis_muscle" tendon="FDS" gainprm="-49.98384"
             biasprm="68.80812 -618 -55.62" forcerange="-250 0"/>
    <!-- LU: k 347 N/m, L_s 113.86 mm, s 53.31 mm, b 31.23 N.s/m -->
    <general name="LU" class="thesis_muscle" tendon="LU" gainprm="-18.49857"
             biasprm="39.50942 -347 -31.23" forcerange="-92 0"/>
    <!-- PI: k 570 N/m, L_s 122.65 mm, s 56.36 mm, b 51.3 N.s/m -->
    <general name="PI" class="thesis_muscle" tendon="PI" gainprm="-32.1252"
             biasprm="69.9105 -570 -51.3" forcerange="-160 0"/>
  </actuator>
</mujoco>
