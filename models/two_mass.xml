<!--
  Torsional two-mass system: the Quanser SRV02 servo of dc_motor.xml (high gear) drives a
  motor-side inertia (its output gear train plus the input hub of a Quanser 1-DOF torsion
  module), coupled through the module's flexible shaft to a load link (support bar with two
  disc weights). Both shafts are vertical, so gravity does no work. ctrl is the motor's
  terminal voltage.

  Modelling: two hinges to the world about the same axis, coupled by a fixed tendon
  (coef +1 motor, -1 load; its length is the shaft twist) with the shaft's stiffness and
  damping and springlength 0. Both joint angles are absolute, so a load torque goes on the
  load joint (qfrc_applied) about its axis.

  Sources
    [SRV02]  Quanser, "SRV02 User Manual", Table 3.1.
    [CFG]    Quanser, config_srv02.m: gear masses and radii, Jg = J24 + 2 J72 + J120, Beq.
    [TOR]    Quanser 1-DOF Torsion module parameters, as in Quanser's set-up script of the
             Multi-DOF Torsion experiment: Ks, support bar and disc weights, B2, and the
             module's inertia on the SRV02 output, Jl_ext.
    [AMP]    Quanser lab scripts: VoltPAQ at gain 1, DAC limit VMAX_DAC = 10 V.
    [ASSUMED] chosen by us, see its comment.

  Motor and motor side (joint "motor")
    resistance 2.6 ohm, motorconst 7.68e-3 (Kt = Ke), gear 70, quasi-static armature (no
    inductance: see dc_motor.xml),
    armature 4.606e-7 kg m^2 (rotor + tachometer), damping 0.015 N m s/rad, joint armature
    Jg = 5.2822e-5 kg m^2, frictionloss 0.01 N m, ctrlrange +-10 V: as in dc_motor.xml,
    same sources ([SRV02], [CFG], [AMP], friction [ASSUMED]).
    hub inertia      Jl_ext = 1.0e-4 kg m^2          [TOR] ("LOAD_TYPE TORSION_2DOF")
    J1 = 70^2 4.606e-7 + Jg + Jl_ext = 2.4098e-3 kg m^2
  Shaft (tendon "shaft")
    stiffness        Ks = 1.0 N m/rad                [TOR] flexible coupling stiffness
    damping          B2 = 1.5e-3 N m s/rad           [TOR] coupling's equivalent viscous
                                                     damping; [TOR] puts it on the load
                                                     speed, here it acts on the twist rate
  Load link (joint "load")
    support bar      0.021 kg, 0.102 m long          [TOR]: J = m l^2/12 = 1.82e-5
                     (6 mm wide, 5 mm thick: [ASSUMED], +0.3 % on the bar's inertia)
    disc weights     2 x 0.123 kg, diameter 38.1 mm, [TOR]: J = m r^2/2 + m d^2 each
                     centres at +-44.3 mm            (13.7 mm thick: steel, visual only)
    J2 = 5.457e-4 kg m^2 as compiled ([TOR]: 5.4538e-4)
  Encoders: 2 pi / 4096 rad per count on both shafts [SRV02] (quantize in the sensor model).

  Resonance sqrt(Ks (J1 + J2) / (J1 J2)) = 47.4 rad/s (7.5 Hz). Physics step 0.1 ms
  (implicitfast): 1300 steps per period of that mode, the stiffest of the mechanics; the
  stiffest element is the friction constraint (solreffriction 2e-4 s = 2 steps). Control
  period 1 ms = 10 physics steps.
-->
<mujoco model="two_mass">
  <compiler angle="radian"/>
  <option timestep="1e-4" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <worldbody>
    <light pos="0 0 0.6" dir="0 0 -1"/>
    <geom name="housing" type="box" size="0.045 0.045 0.05" pos="0 0 -0.06"
          rgba="0.25 0.25 0.28 1"/>
    <body name="motor_hub" pos="0 0 0">
      <joint name="motor" type="hinge" axis="0 0 1" damping="0.015" armature="5.2822e-5"
             frictionloss="0.01" solreffriction="2e-4 1"/>
      <inertial pos="0 0 0.02" mass="0.1" diaginertia="6e-5 6e-5 1.0e-4"/>
      <geom name="hub" type="cylinder" size="0.03 0.02" pos="0 0 0.02" rgba="0.6 0.6 0.65 1"/>
      <geom name="hub_marker" type="box" size="0.012 0.003 0.001" pos="0.016 0 0.041"
            rgba="0.1 0.4 0.8 1"/>
    </body>
    <body name="load" pos="0 0 0.1">
      <joint name="load" type="hinge" axis="0 0 1"/>
      <geom name="bar" type="box" size="0.051 0.003 0.0025" mass="0.021"
            rgba="0.8 0.1 0.1 1"/>
      <geom name="weight_a" type="cylinder" size="0.01905 0.00685" pos="0.0443 0 0.00935"
            mass="0.123" rgba="0.75 0.75 0.78 1"/>
      <geom name="weight_b" type="cylinder" size="0.01905 0.00685" pos="-0.0443 0 0.00935"
            mass="0.123" rgba="0.75 0.75 0.78 1"/>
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
