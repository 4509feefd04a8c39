<!--
  DC-motor joint: a Quanser SRV02-class rotary servo in the high-gear configuration
  (Faulhaber 2338S006S brushed motor, 14:1 planetary gearbox, 5:1 external spur gears)
  driving an inertia disc. ctrl is the terminal voltage of the armature.

  Sources
    [SRV02]  Quanser, "SRV02 User Manual", Table 3.1 (main SRV02 specifications).
    [CFG]    Quanser, config_srv02.m (model variables of the SRV02 lab scripts):
             external gear masses and radii, Jg = J24 + 2 J72 + J120, Beq.
    [AMP]    Quanser lab set-up scripts: VoltPAQ amplifier at gain K_AMP = 1, driven by a
             DAC limited to VMAX_DAC = 10 V.
    [ASSUMED] not documented by the sources above; value chosen by us, see its comment.

  Parameters (SI units)
    resistance   R     = 2.6 ohm                     [SRV02] Rm (+-12 %)
    inductance   L     = 0.18e-3 H                   [SRV02] Lm: documented, NOT enabled here
                                                     (see "Physics step" below)
    motorconst   Kt=Ke = 7.68e-3 N m/A = V s/rad     [SRV02] kt, km (+-12 %). MuJoCo compiles
                                                     "Kt Ke" into one constant sqrt(Kt Ke).
    gear         N     = 70                          [SRV02] Kg, high gear = 14 x 120/24
    armature     Jm    = 4.606e-7 kg m^2 (motor)     [SRV02] Jm,rotor 3.90e-7 + Jtach 7.06e-8;
                                                     MuJoCo adds N^2 Jm = 2.257e-3 at the joint
    joint armature Jg  = 5.282e-5 kg m^2             [CFG] J24 + 2 J72 + J120 with J = m r^2/2:
                                                     24 tooth 0.005 kg r 6.35 mm, 72 tooth
                                                     0.030 kg r 19.05 mm, 120 tooth 0.083 kg
                                                     r 31.75 mm
    joint damping Beq  = 0.015 N m s/rad (load side) [SRV02] [CFG] Beq, high gear
    disc load          = 0.04 kg, radius 0.05 m      [SRV02] md, rd: J = md rd^2/2 = 5.0e-5
                                                     (thickness 5 mm: visual only)
    frictionloss tau_c = 0.01 N m (load side)        [ASSUMED] Coulomb friction is not in the
                                                     SRV02 manual; 0.01 N m is the static
                                                     friction estimated at the output hub of
                                                     a Faulhaber 2338S006S lab gearmotor. It
                                                     equals a breakaway voltage
                                                     R tau_c / (N K) = 0.048 V.
    solreffriction     = 2e-4 1                      stiff enough that the shaft sticks below
                                                     breakaway (the default 0.02 s lets it creep
                                                     0.05 rad in 10 s); 2e-4 s is 2 physics
                                                     steps, the floor MuJoCo allows
    ctrlrange          = -10 10 V                    [AMP]; the motor's nominal voltage is 6 V
    encoder            2 pi / 4096 rad per count     [SRV02] 1024 lines in quadrature. MuJoCo
                                                     sensors are ideal: quantize in the
                                                     sensor model
                                                     (adrc_mj.simulation.sensors.SensorModel)
  Not modelled: motor and gearbox efficiencies (eta_m 0.69, eta_g 0.90 [SRV02]): the native
  dcmotor has one motor constant, and the test-bed's analytic model uses Kt = Ke.

  Physics step 0.1 ms (implicitfast); the 1 ms control period is 10 physics steps. The
  armature is quasi-static (v = R i + Ke w, no inductance), as in Quanser's own SRV02 model.
  Its time constant L/R = 69 us is the fastest mode of the real servo, and resolving it needs
  a physics step of about 10 us (measured: MuJoCo integrates the current exactly over a step
  for the speed held in it, but the torque-current coupling then lags one step; at 0.1 ms the
  speed step response misses about 90 % of the inductance's effect, at 10 us 7 %), i.e. 10x
  the cost, for a lag of 0.4 degrees at 100 rad/s. To study it, add inductance="0.18e-3 0"
  to the actuator and run MujocoPlant(..., physics_dt=1e-5): the plant and its linear model
  then carry the current as a state.
  The stiffest remaining mode is the friction constraint (solreffriction 2e-4 s = 2 steps).
-->
<mujoco model="dc_motor">
  <compiler angle="radian"/>
  <option timestep="1e-4" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <worldbody>
    <light pos="0 0 0.6" dir="0 0 -1"/>
    <geom name="housing" type="box" size="0.045 0.045 0.05" pos="0 0 -0.06"
          rgba="0.25 0.25 0.28 1"/>
    <body name="disc" pos="0 0 0">
      <joint name="shaft" type="hinge" axis="0 0 1" damping="0.015" armature="5.2822e-5"
             frictionloss="0.01" solreffriction="2e-4 1"/>
      <geom name="disc" type="cylinder" size="0.05 0.0025" pos="0 0 0.0025" mass="0.04"
            rgba="0.75 0.75 0.78 1"/>
      <geom name="marker" type="box" size="0.02 0.003 0.001" pos="0.028 0 0.006" mass="0"
            rgba="0.8 0.1 0.1 1"/>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="motor" joint="shaft" gear="70" resistance="2.6" motorconst="7.68e-3 7.68e-3"
             armature="4.606e-7" ctrlrange="-10 10"/>
  </actuator>

  <sensor>
    <jointpos name="angle" joint="shaft"/>
    <jointvel name="speed" joint="shaft"/>
  </sensor>
</mujoco>
