<!--
  Vertical torsional two-mass system: two_mass.xml turned so that both shafts are horizontal
  (axis y) and the load link swings in the vertical x-z plane, with one of the two disc
  weights removed: the remaining weight is an offset mass, and gravity adds the nonlinear,
  angle-dependent load torque  -m g d sin(theta_load)  (m = 0.123 kg, d = 44.3 mm:
  0.0535 N m at 90 degrees, a static twist of 0.053 rad). At qpos = 0 the weight hangs
  straight down (stable equilibrium).

  Motor, motor side, shaft, sensors, physics step and all sources: as in two_mass.xml
  ([SRV02], [CFG], [TOR], [AMP]; Coulomb friction [ASSUMED]).
  Load link (joint "load")
    support bar      0.021 kg, 0.102 m long          [TOR]
    disc weight      1 x 0.123 kg, diameter 38.1 mm, [TOR] position A; the second weight of
                     centre 44.3 mm below the axis   [TOR] is left off to offset the mass
    J2 = 2.82e-4 kg m^2 as compiled (1.82e-5 + 2.637e-4)
  Linearised about the hanging equilibrium, gravity adds the stiffness m g d = 0.0535 N m/rad
  on the load joint; the resonance of the coupled system is then about 63 rad/s.
-->
<mujoco model="two_mass_vertical">
  <compiler angle="radian"/>
  <option timestep="1e-4" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <worldbody>
    <light pos="0 -0.6 0.3" dir="0 1 -0.4"/>
    <geom name="housing" type="box" size="0.045 0.05 0.045" pos="0 -0.06 0"
          rgba="0.25 0.25 0.28 1"/>
    <body name="motor_hub" pos="0 0 0">
      <joint name="motor" type="hinge" axis="0 1 0" damping="0.015" armature="5.2822e-5"
             frictionloss="0.01" solreffriction="2e-4 1"/>
      <inertial pos="0 0.02 0" mass="0.1" diaginertia="6e-5 1.0e-4 6e-5"/>
      <geom name="hub" type="cylinder" size="0.03 0.02" pos="0 0.02 0" zaxis="0 1 0"
            rgba="0.6 0.6 0.65 1"/>
      <geom name="hub_marker" type="box" size="0.003 0.001 0.012" pos="0 0.041 -0.016"
            rgba="0.1 0.4 0.8 1"/>
    </body>
    <body name="load" pos="0 0.1 0">
      <joint name="load" type="hinge" axis="0 1 0"/>
      <geom name="bar" type="box" size="0.003 0.0025 0.051" mass="0.021"
            rgba="0.8 0.1 0.1 1"/>
      <geom name="weight" type="cylinder" size="0.01905 0.00685" pos="0 0.00935 -0.0443"
            zaxis="0 1 0" mass="0.123" rgba="0.75 0.75 0.78 1"/>
    </body>
  </worldbody>

  <tendon>
    <fixed name="shaft" stiffness="1.0" damping="1.5e-3" springlength="0">
      <joint joint="motor" coef="1"/>
      <joint joint="load" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <dcmotor name="motor" joint="motor" gear="70" resistance="2.6" motorconst="7.68e-3 7.68e-3"
             armature="4.606e-7" ctrlrange="-10 10"/>
  </actuator>

  <sensor>
    <jointpos name="motor_angle" joint="motor"/>
    <jointvel name="motor_speed" joint="motor"/>
    <jointpos name="load_angle" joint="load"/>
    <jointvel name="load_speed" joint="load"/>
  </sensor>
</mujoco>
