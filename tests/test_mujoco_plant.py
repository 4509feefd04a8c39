"""The MuJoCo plants against physics: analytic solutions, conservation laws, statics.

The servo and torsion-module constants below are written from the sources cited in the MJCF
files (Quanser SRV02 manual and config_srv02.m, Quanser 1-DOF torsion module), not read
from the files, so the tests also check the files against their sources.
"""

import ast
import logging
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from importlib import resources

import control
import mujoco
import numpy as np
import pytest
from scipy import linalg

from adrc_mj.core.errors import DivergenceError
from adrc_mj.plants.mujoco_plant import MujocoPlant

# --- sources ---------------------------------------------------------------------------
R_M, L_M, K_M, N_G = 2.6, 0.18e-3, 7.68e-3, 70.0  # ohm, H, N m/A, gear ratio [SRV02]
B_EQ = 0.015  # N m s/rad at the load shaft [SRV02]
J_ROTOR = 3.90e-7 + 7.06e-8  # rotor + tachometer, kg m^2 [SRV02]
J_GEARS = sum(m * r ** 2 / 2 for m, r in ((0.005, 0.00635), (0.030, 0.01905), (0.030, 0.01905),
                                          (0.083, 0.03175)))  # [CFG] 24, 2 x 72, 120 teeth
J_DISC = 0.04 * 0.05 ** 2 / 2  # disc load [SRV02]
TAU_C = 0.01  # N m, the Coulomb friction assumed in the models
V_MAX = 10.0  # amplifier range [AMP]
J_DC = N_G ** 2 * J_ROTOR + J_GEARS + J_DISC
K_S, J_HUB, B_2 = 1.0, 1.0e-4, 1.5e-3  # torsion module [TOR]
J_1 = N_G ** 2 * J_ROTOR + J_GEARS + J_HUB
J_2 = 5.4538e-4  # [TOR] bar + two disc weights
J_2_VERTICAL = 0.021 * 0.102 ** 2 / 12 + 0.123 * (0.0381 / 2) ** 2 / 2 + 0.123 * 0.0443 ** 2
MGD_VERTICAL = 0.123 * 9.81 * 0.0443  # gravity torque amplitude of the offset weight, N m

MODELS = ("dc_motor", "two_mass", "two_mass_vertical")
OUTPUT = {"dc_motor": "speed", "two_mass": "load_angle", "two_mass_vertical": "load_angle"}


def run(plant, u, d=0.0, seconds=1.0):
    """Hold u, d for ``seconds``; return the outputs at every control instant."""
    return np.array([plant.step(u, d) for _ in range(round(seconds / plant.ts))])


def inertia(plant):
    M = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, M)
    return M


# --- the files against their sources ----------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_compiled_motor_matches_the_srv02_manual(name):
    plant = MujocoPlant(name, output=OUTPUT[name])
    act = plant.model.actuator("motor")
    R, K = act.gainprm[:2]
    assert (R, act.gear[0]) == (R_M, N_G)
    assert K == pytest.approx(K_M, rel=1e-12)  # MuJoCo compiles sqrt(Kt Ke); Kt = Ke
    assert act.actnum[0] == 0  # quasi-static armature: L_M is documented, not enabled
    assert tuple(act.ctrlrange) == (-V_MAX, V_MAX)
    motor_dof = plant.model.joint(0).dofadr[0]
    assert plant.model.dof_damping[motor_dof] == B_EQ
    assert plant.model.dof_frictionloss[motor_dof] == TAU_C
    M = inertia(plant)
    J_motor = J_DC if name == "dc_motor" else J_1
    assert M[motor_dof, motor_dof] == pytest.approx(J_motor, rel=1e-4)
    if name != "dc_motor":
        assert plant.model.tendon_stiffness[0] == K_S
        assert plant.model.tendon_damping[0] == B_2
        J_load = J_2 if name == "two_mass" else J_2_VERTICAL
        assert M[1, 1] == pytest.approx(J_load, rel=2e-3)  # bar width: +0.3 % on the bar


@pytest.mark.parametrize("name, output, J", [("dc_motor", "speed", J_DC),
                                             ("dc_motor", "angle", J_DC),
                                             ("two_mass", "motor_angle", J_1),
                                             ("two_mass", "load_angle", J_1 + J_2)])
def test_nominal_b0_is_the_torque_gain_over_the_inertia(name, output, J):
    plant = MujocoPlant(name, output=output)
    assert plant.nominal_b0 == pytest.approx(N_G * K_M / (R_M * J), rel=1e-3)


# --- DC motor ----------------------------------------------------------------------------
@pytest.mark.parametrize("volts", [3.0, -6.0])
def test_dc_motor_steady_speed(volts):
    plant = MujocoPlant("dc_motor", output="speed")
    omega = run(plant, volts, seconds=0.3)[-1]  # 16 mechanical time constants
    # torque balance N K i = B w + tau_c sign(w), i = (V - N K w) / R
    expected = (N_G * K_M * volts / R_M - math.copysign(TAU_C, volts)) / (
        B_EQ + (N_G * K_M) ** 2 / R_M)
    assert omega == pytest.approx(expected, rel=5e-3)


def speed_step(volts, t, inductance):
    """Exact speed from rest under ``volts``, sliding friction tau_c: J w' = N K i - B w - tau_c
    with ``L i' = V - R i - N K w`` (second order) or ``i = (V - N K w) / R`` (first order)."""
    if not inductance:
        tau_m = J_DC / (B_EQ + (N_G * K_M) ** 2 / R_M)
        final = (N_G * K_M * volts / R_M - TAU_C) / (B_EQ + (N_G * K_M) ** 2 / R_M)
        return final * (1 - np.exp(-t / tau_m))
    A = np.array([[-B_EQ / J_DC, N_G * K_M / J_DC], [-N_G * K_M / L_M, -R_M / L_M]])
    b = np.array([-TAU_C / J_DC, volts / L_M])  # constant inputs
    return np.array([np.linalg.solve(A, (linalg.expm(A * tk) - np.eye(2)) @ b)[0] for tk in t])


@pytest.fixture(scope="module")
def inductance_model(tmp_path_factory):
    """dc_motor.xml with the SRV02's armature inductance enabled."""
    text = resources.files("adrc_mj.models").joinpath("dc_motor.xml").read_text()
    path = tmp_path_factory.mktemp("models") / "dc_motor_inductance.xml"
    path.write_text(text.replace('<dcmotor name="motor"',
                                 f'<dcmotor inductance="{L_M} 0" name="motor"'))
    return path


def test_dc_motor_speed_step_matches_first_order_model():
    plant = MujocoPlant("dc_motor", output="speed")
    t = plant.ts * np.arange(1, 151)
    simulated = run(plant, 5.0, seconds=0.15)
    exact = speed_step(5.0, t, inductance=False)
    assert np.max(np.abs(simulated - exact)) < 5e-3 * exact[-1]


def test_dc_motor_with_inductance_matches_second_order_model(inductance_model):
    plant = MujocoPlant(inductance_model, output="speed", physics_dt=1e-5)
    t = plant.ts * np.arange(1, 41)
    simulated = np.empty(t.size)
    for i in range(t.size):
        simulated[i] = plant.step(5.0)
        if i == 0:
            assert plant.outputs()["current"] == plant.data.act[0]  # current is a state
    exact = speed_step(5.0, t, inductance=True)
    assert np.max(np.abs(simulated - exact)) < 5e-3 * exact[-1]
    # the inductance's own effect, the lag against the first-order model, is resolved
    lag = np.max(np.abs(speed_step(5.0, t, inductance=False) - exact))
    assert np.max(np.abs(simulated - exact)) < 0.15 * lag


@pytest.mark.parametrize("fraction, moves", [(0.9, False), (1.2, True)])
def test_dc_motor_sticks_below_breakaway(fraction, moves):
    plant = MujocoPlant("dc_motor", output="angle")
    volts = fraction * TAU_C * R_M / (N_G * K_M)  # static motor torque = fraction * tau_c
    angle = run(plant, volts, seconds=10.0)[-1]
    if moves:  # sliding at (N K V / R - tau_c) / (B + N^2 K^2 / R) = 0.016 rad/s
        assert angle > 0.1
    else:
        assert abs(angle) < 1e-3


# --- two-mass ------------------------------------------------------------------------
def free_two_mass():
    """two_mass with the actuator disabled (no back-EMF brake), no damping, no friction."""
    plant = MujocoPlant("two_mass", output="load_angle")
    m = plant.model
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_ACTUATION
                           | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    m.dof_damping[:] = 0.0
    m.tendon_damping[:] = 0.0
    return plant


def test_two_mass_free_oscillation_frequency_and_energy():
    plant = free_two_mass()
    plant.reset()
    plant.data.qpos[:] = [0.02 * J_2 / (J_1 + J_2), -0.02 * J_1 / (J_1 + J_2)]
    n = 10000  # 10 s
    twist, energy = np.empty(n), np.empty(n)
    M, k = inertia(plant), plant.model.tendon_stiffness[0]
    for i in range(n):
        plant.step(0.0)
        q, v = plant.data.qpos, plant.data.qvel
        twist[i] = q[0] - q[1]
        energy[i] = 0.5 * v @ M @ v + 0.5 * k * twist[i] ** 2
    t = plant.ts * np.arange(1, n + 1)
    up = np.flatnonzero((twist[:-1] < 0) & (twist[1:] >= 0))  # upward zero crossings
    crossings = t[up] - twist[up] * plant.ts / (twist[up + 1] - twist[up])
    omega = 2 * np.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    assert omega == pytest.approx(math.sqrt(K_S * (J_1 + J_2) / (J_1 * J_2)), rel=1e-2)
    period = round(2 * np.pi / omega / plant.ts)  # energy oscillates at 2 omega
    averaged = np.convolve(energy, np.ones(period) / period, mode="valid")
    assert np.max(np.abs(averaged - averaged[0])) < 1e-3 * energy[0]


def test_two_mass_locked_motor_twists_by_torque_over_stiffness():
    plant = free_two_mass()
    plant.model.dof_armature[0] = 1e9  # motor side locked
    plant.model.tendon_damping[0] = 0.02  # settles in ~0.5 s; statics do not depend on it
    tau = 0.05
    run(plant, 0.0, tau, seconds=3.0)
    out = plant.outputs()
    assert abs(out["load_speed"]) < 1e-6
    assert out["shaft_twist"] == pytest.approx(-tau / K_S, rel=1e-3)  # load ahead of motor
    assert abs(out["motor_angle"]) < 1e-7


def test_disturbance_gain_is_the_rigid_body_acceleration_per_load_torque():
    """A load torque on the free two-mass system accelerates the pair as one rigid body:
    the load angle grows as 0.5 (tau / (J1 + J2)) t^2 plus a bounded shaft oscillation
    (amplitude about tau/k, 0.2 % of the parabola at 2 s)."""
    plant = free_two_mass()
    tau, seconds = 0.01, 2.0
    run(plant, 0.0, tau, seconds=seconds)
    accel = 2.0 * plant.outputs()["load_angle"] / seconds**2
    assert accel / tau == pytest.approx(1 / (J_1 + J_2), rel=1e-2)
    assert plant.disturbance_gain == pytest.approx(1 / (J_1 + J_2), rel=1e-3)  # J2 as compiled


# --- frequency response --------------------------------------------------------------
def measured_gain(plant, omega, amplitude, channel, settle, periods=4):
    """Complex gain of the sampled response to a ZOH sine on u or d, after ``settle`` s.

    Fit on ``[1, t, t^2, sin, cos]``: the baseline absorbs the offset of an integrator and
    slow transients.
    """
    plant.reset()
    n = round((settle + periods * 2 * np.pi / omega) / plant.ts)
    t = plant.ts * np.arange(n)
    drive = amplitude * np.sin(omega * t)
    y = np.array([plant.step(v, 0.0) if channel == "u" else plant.step(0.0, v) for v in drive])
    t_out = t + plant.ts  # y[i] is the output at t[i+1]
    keep = t_out >= settle
    tk = t_out[keep] - settle
    basis = np.column_stack([np.ones_like(tk), tk, tk ** 2,
                             np.sin(omega * t_out[keep]), np.cos(omega * t_out[keep])])
    coef = np.linalg.lstsq(basis, y[keep], rcond=None)[0]
    return (coef[3] + 1j * coef[4]) / amplitude


FREQUENCY_CASES = [  # model, output, input channel, frequencies (rad/s), amplitude, settle (s)
    ("dc_motor", "speed", "u", (5, 20, 50, 100, 200), 2.0, 0.2),
    ("dc_motor", "angle", "u", (5, 20, 50, 100, 200), 2.0, 0.2),
    ("dc_motor", "speed", "d", (5, 20, 50, 100, 200), 0.2, 0.2),
    ("two_mass", "load_angle", "u", (5, 20, 40, 47.4, 80), 1.0, 2.0),
    ("two_mass", "motor_angle", "u", (5, 20, 40, 47.4, 80), 1.0, 2.0),
    ("two_mass", "load_angle", "d", (5, 20, 40, 47.4, 80), 0.05, 2.0),
    ("two_mass_vertical", "load_angle", "u", (5, 20, 50, 62.8, 100), 0.05, 2.0),
]


@pytest.mark.parametrize("name, output, channel, omegas, amplitude, settle", FREQUENCY_CASES)
def test_frequency_response_matches_linear_model(name, output, channel, omegas, amplitude,
                                                 settle):
    plant = MujocoPlant(name, output=output)
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    G = plant.linear_model(channel)
    Gd = control.sample_system(G, plant.ts, method="zoh")  # the sampled test is ZOH-exact
    for omega in omegas:
        simulated = measured_gain(plant, omega, amplitude, channel, settle)
        predicted = complex(Gd(np.exp(1j * omega * plant.ts)))
        assert abs(simulated) == pytest.approx(abs(predicted), rel=2e-2), omega
        assert abs(np.angle(simulated / predicted)) < np.radians(2.0), omega
        if name == "two_mass_vertical":
            assert abs(simulated) * amplitude < 0.06  # small swing: sin(q) ~ q


def test_linear_model_dc_gains_follow_physics():
    dc = MujocoPlant("dc_motor", output="speed")
    assert control.dcgain(dc.linear_model()) == pytest.approx(
        N_G * K_M / R_M / (B_EQ + (N_G * K_M) ** 2 / R_M), rel=1e-3)
    vertical = MujocoPlant("two_mass_vertical", output="load_angle")
    # at DC the motor side is free (back-EMF only damps): gravity alone holds the load
    assert control.dcgain(vertical.linear_model("d")) == pytest.approx(1 / MGD_VERTICAL,
                                                                     rel=1e-3)
    two_mass = MujocoPlant("two_mass", output="load_angle")
    poles = control.poles(two_mass.linear_model())
    assert np.count_nonzero(poles == 0) == 1 and np.all(poles.real <= 0)


# --- a variant of the files: linear_model reads the compiled model -----------------------
# Every constant changed, to values far from the SRV02's: a linear_model that used the
# source constants instead of the compiled ones would miss every check below.
VAR_N, VAR_R, VAR_K, VAR_JM = 30.0, 4.0, 0.02, 1.0e-6  # gear, ohm, N m/A, rotor kg m^2
VAR_B, VAR_JA = 0.004, 1.0e-4  # joint damping N m s/rad, joint armature kg m^2
VAR_J_HUB, VAR_J_LOAD, VAR_K_S, VAR_B_2 = 3.0e-4, 9.0e-4, 2.5, 4.0e-3  # two-mass
VAR_B_EMF = VAR_B + (VAR_N * VAR_K) ** 2 / VAR_R  # joint plus back-EMF damping
VAR_J_DC = VAR_N ** 2 * VAR_JM + VAR_JA + J_DISC  # the disc is left as it is
VAR_J_1 = VAR_N ** 2 * VAR_JM + VAR_JA + VAR_J_HUB
VAR_EDITS = {  # element path -> changed attributes
    "dc_motor": {
        "actuator/dcmotor": {"gear": VAR_N, "resistance": VAR_R,
                             "motorconst": f"{VAR_K} {VAR_K}", "armature": VAR_JM},
        ".//joint[@name='shaft']": {"damping": VAR_B, "armature": VAR_JA}},
    "two_mass": {
        "actuator/dcmotor": {"gear": VAR_N, "resistance": VAR_R,
                             "motorconst": f"{VAR_K} {VAR_K}", "armature": VAR_JM},
        ".//joint[@name='motor']": {"damping": VAR_B, "armature": VAR_JA},
        ".//body[@name='motor_hub']/inertial": {"diaginertia": f"2e-4 2e-4 {VAR_J_HUB}"},
        ".//body[@name='load']/inertial": {"pos": "0 0 0", "mass": 0.3,
                                           "diaginertia": f"5e-4 5e-4 {VAR_J_LOAD}"},
        "tendon/fixed": {"stiffness": VAR_K_S, "damping": VAR_B_2}},
}


@pytest.fixture(scope="module")
def variant(tmp_path_factory):
    """``write(name)``: path of a copy of bundled model ``name`` with VAR_EDITS applied."""
    folder = tmp_path_factory.mktemp("variants")

    def write(name):
        with resources.as_file(resources.files("adrc_mj.models").joinpath(f"{name}.xml")) as f:
            tree = ET.parse(f)
        for where, attributes in VAR_EDITS[name].items():
            element = tree.find(where)
            if element is None:  # the bundled load body has no <inertial> (geoms give it)
                body, tag = where.rsplit("/", 1)
                element = ET.SubElement(tree.find(body), tag)
            element.attrib.update({key: str(value) for key, value in attributes.items()})
        path = folder / f"{name}_variant.xml"
        tree.write(path)
        return path

    return write


def test_linear_model_of_a_dc_motor_variant_follows_its_constants(variant):
    plant = MujocoPlant(variant("dc_motor"), output="speed")
    G = plant.linear_model()
    # J w' = N K i - B w, i = (u - N K w) / R: one pole at -(B + N^2 K^2 / R) / J
    assert control.dcgain(G) == pytest.approx(
        VAR_N * VAR_K / (VAR_R * VAR_B + (VAR_N * VAR_K) ** 2), rel=1e-9)
    np.testing.assert_allclose(control.poles(G), [-VAR_B_EMF / VAR_J_DC], rtol=1e-9)
    assert plant.nominal_b0 == pytest.approx(VAR_N * VAR_K / (VAR_R * VAR_J_DC), rel=1e-9)
    assert plant.disturbance_gain == pytest.approx(1 / VAR_J_DC, rel=1e-9)
    G_d = plant.linear_model("d")  # the load torque acts on the same joint: 1 / (J s + B_emf)
    assert control.dcgain(G_d) == pytest.approx(1 / VAR_B_EMF, rel=1e-9)


def test_linear_model_of_a_two_mass_variant_follows_its_constants(variant):
    path = variant("two_mass")
    load, motor = (MujocoPlant(path, output=out) for out in ("load_angle", "motor_angle"))
    J1, J2, k, b2, B = VAR_J_1, VAR_J_LOAD, VAR_K_S, VAR_B_2, VAR_B_EMF
    # det [[J1 s^2 + (B + b2) s + k, -(b2 s + k)], [-(b2 s + k), J2 s^2 + b2 s + k]] / s
    den = [J1 * J2, J1 * b2 + J2 * (B + b2), (J1 + J2) * k + B * b2, B * k]
    G = load.linear_model()  # (N K / R) (b2 s + k) / (s den)
    np.testing.assert_allclose(np.sort_complex(control.poles(G)),
                               np.sort_complex(np.append(np.roots(den), 0.0)), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(control.zeros(G), [-k / b2], rtol=1e-9)
    integrator_gain = VAR_N * VAR_K / (VAR_R * VAR_B + (VAR_N * VAR_K) ** 2)  # steady speed
    num, den_s = G.num[0][0], G.den[0][0]  # lim s G(s) as s -> 0: the steady load speed
    assert den_s[-1] == 0.0 and num[-1] / den_s[-2] == pytest.approx(integrator_gain, rel=1e-9)
    # the resonance: as the motor damping B goes from 0 to infinity (root locus of
    # den = s (J1 J2 s^2 + (J1 + J2) (b2 s + k)) + B (J2 s^2 + b2 s + k)) the pair moves from
    # the free two-mass mode sqrt(k (J1 + J2) / (J1 J2)) to the locked-motor mode sqrt(k / J2)
    pair = [p for p in control.poles(G) if p.imag > 0]
    assert len(pair) == 1
    assert math.sqrt(k / J2) < abs(pair[0]) < math.sqrt(k * (J1 + J2) / (J1 * J2))
    # the motor angle: anti-resonance J2 s^2 + b2 s + k, |z|^2 = k / J2
    zeros = control.zeros(motor.linear_model())
    assert len(zeros) == 2
    np.testing.assert_allclose(np.abs(zeros), math.sqrt(k / J2), rtol=1e-9)
    assert load.nominal_b0 == pytest.approx(VAR_N * VAR_K / (VAR_R * (J1 + J2)), rel=1e-9)
    assert motor.nominal_b0 == pytest.approx(VAR_N * VAR_K / (VAR_R * J1), rel=1e-9)
    assert load.disturbance_gain == pytest.approx(1 / (J1 + J2), rel=1e-9)


@pytest.mark.parametrize("name, output, omegas, settle", [
    ("dc_motor", "speed", (20.0, VAR_B_EMF / VAR_J_DC, 300.0), 0.2),
    ("two_mass", "load_angle",
     (10.0, math.sqrt(VAR_K_S * (VAR_J_1 + VAR_J_LOAD) / (VAR_J_1 * VAR_J_LOAD)), 120.0), 2.0),
])
def test_variant_frequency_response_matches_its_linear_model(variant, name, output, omegas,
                                                             settle):
    plant = MujocoPlant(variant(name), output=output)
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    Gd = control.sample_system(plant.linear_model(), plant.ts, method="zoh")
    for omega in omegas:
        simulated = measured_gain(plant, omega, 1.0, "u", settle)
        predicted = complex(Gd(np.exp(1j * omega * plant.ts)))
        assert abs(simulated) == pytest.approx(abs(predicted), rel=2e-2), omega
        assert abs(np.angle(simulated / predicted)) < np.radians(2.0), omega


# --- outputs, poses -------------------------------------------------------------------
def test_outputs_report_the_physical_state():
    plant = MujocoPlant("two_mass", output="load_angle")
    run(plant, 25.0, 0.01, seconds=0.5)  # clipped to 10 V
    out = plant.outputs()
    assert out["voltage"] == V_MAX and out["load_torque"] == 0.01
    assert out["shaft_twist"] == pytest.approx(out["motor_angle"] - out["load_angle"])
    assert plant.step(-3.0) == plant.outputs()["load_angle"]
    dc = MujocoPlant("dc_motor", output="speed")
    run(dc, 4.0, seconds=0.3)
    out = dc.outputs()  # steady state: L di/dt = 0, so V = R i + K N w
    assert out["current"] == pytest.approx((4.0 - K_M * N_G * out["speed"]) / R_M, rel=1e-4)
    assert set(out) == {"angle", "speed", "current", "voltage", "load_torque"}


def test_body_poses_are_world_poses_with_xyzw_quaternions():
    plant = MujocoPlant("dc_motor", output="angle")
    angle = run(plant, 2.0, seconds=0.2)[-1]
    poses = plant.body_poses()
    assert set(poses) == {"disc"}
    pos, quat = poses["disc"]
    np.testing.assert_allclose(pos, 0.0, atol=1e-12)
    np.testing.assert_allclose(quat, [0, 0, math.sin(angle / 2), math.cos(angle / 2)],
                               atol=1e-9)  # rotation about +z
    poses = MujocoPlant("two_mass_vertical", output="load_angle").body_poses()
    assert set(poses) == {"motor_hub", "load"}
    np.testing.assert_allclose(poses["load"][0], [0, 0.1, 0])


def test_physics_dt_and_control_dt():
    plant = MujocoPlant("dc_motor", output="speed", control_dt=2e-3, physics_dt=5e-5)
    assert (plant.ts, plant.n_substeps, plant.model.opt.timestep) == (2e-3, 40, 5e-5)
    plant.step(1.0)
    assert plant.data.time == pytest.approx(2e-3)
    assert MujocoPlant("two_mass", output="load_angle").n_substeps == 10


# --- bad input ---------------------------------------------------------------------------
def test_missing_or_malformed_file_names_the_file_and_carries_mujocos_message(tmp_path):
    missing = tmp_path / "nope.xml"
    with pytest.raises(ValueError, match=r"nope\.xml.*Error opening file"):
        MujocoPlant(missing, output="speed")
    with pytest.raises(ValueError, match=r"dc_motr.*bundled model"):
        MujocoPlant("dc_motr", output="speed")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><bodyx/></worldbody></mujoco>")
    with pytest.raises(ValueError, match=r"bad\.xml.*unrecognized element"):
        MujocoPlant(bad, output="speed")
    with pytest.raises(ValueError, match="model must be"):
        MujocoPlant(3.0, output="speed")


def test_model_lacking_elements_lists_what_is_missing(tmp_path):
    path = tmp_path / "bare.xml"
    path.write_text('<mujoco><worldbody><body><joint name="shaft"/><geom size="0.1"/></body>'
                    '</worldbody><sensor><jointpos name="angle" joint="shaft"/></sensor>'
                    '</mujoco>')
    with pytest.raises(ValueError) as err:
        MujocoPlant(path, output="speed")
    message = str(err.value)
    assert "bare.xml" in message and "actuator 'motor'" in message and "sensor 'speed'" in message
    assert "joint 'shaft'" not in message and "sensor 'angle'" not in message
    with pytest.raises(ValueError, match=r"joint 'motor', joint 'load', tendon 'shaft', "
                                         r"sensor 'motor_angle'"):
        MujocoPlant(path, output="load_angle")


def test_wrong_element_types_are_named(tmp_path):
    text = ('<mujoco><worldbody><body><joint name="shaft" type="slide"/><geom size="0.1"/>'
            '</body></worldbody><actuator><motor name="motor" joint="shaft"/></actuator>'
            '<sensor><jointvel name="angle" joint="shaft"/><jointvel name="speed" '
            'joint="shaft"/></sensor></mujoco>')
    path = tmp_path / "wrong.xml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        MujocoPlant(path, output="angle")
    message = str(err.value)
    for part in ("<dcmotor>", "joint 'shaft' must be a hinge", "sensor 'angle' must be"):
        assert part in message


@pytest.mark.parametrize("kwargs, match", [
    ({"output": "load_angle"}, r"output must be one of \['angle', 'speed'\].*'load_angle'"),
    ({"output": "speed", "control_dt": 1.5e-4}, r"whole number of periods physics_dt.*0\.00015"),
    ({"output": "speed", "control_dt": 5e-5}, r"whole number of periods physics_dt.*5e-05"),
    ({"output": "speed", "control_dt": 1e-14}, r"control_dt must be at least physics_dt.*1e-14"),
    ({"output": "speed", "control_dt": 0.0}, r"control_dt must be a finite number > 0, got 0\.0"),
    ({"output": "speed", "physics_dt": math.nan}, r"physics_dt must be a finite number > 0, got nan"),
])
def test_bad_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MujocoPlant("dc_motor", **kwargs)


def test_unknown_output_of_a_user_file_lists_all_outputs(inductance_model):
    with pytest.raises(ValueError, match=r"\['angle', 'speed', 'load_angle', 'motor_angle'\]"):
        MujocoPlant(inductance_model, output="torque")


@pytest.mark.parametrize("u, d, name", [
    (math.nan, 0.0, "u"), (1.0, math.inf, "d"), (-math.inf, 0.0, "u"), ("1", 0.0, "u"),
    (True, 0.0, "u"), (1.0 + 0.0j, 0.0, "u"), (None, 0.0, "u"), (np.array([1.0]), 0.0, "u"),
    (1.0, "0", "d"), (1.0, False, "d"), (1.0, 2j, "d")])
def test_input_or_load_torque_that_is_not_a_finite_real_number_raises(u, d, name):
    plant = MujocoPlant("dc_motor", output="speed")
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number, got "):
        plant.step(u, d)
    assert plant.data.time == 0.0  # nothing was applied
    with pytest.raises(ValueError, match="input must be 'u' or 'd', got 'y'"):
        plant.linear_model("y")


def test_numpy_and_integer_inputs_are_real_numbers():
    """An int or a numpy real scalar is the float of the same value."""
    plants = [MujocoPlant("dc_motor", output="speed") for _ in range(4)]
    for plant, (u, d) in zip(plants, [(3.0, 0.1), (3, np.float32(0.1)),
                                      (np.int64(3), np.float64(0.1)), (np.float32(3), 0.1)]):
        plant.step(u, d)
    ys = [plant.step(0.0) for plant in plants]
    assert ys[1] != ys[0] and ys[2] == ys[0] and ys[3] == ys[0]  # float32(0.1) != 0.1


# --- MuJoCo's warnings -----------------------------------------------------------------------
#: Load torque whose acceleration of the resting load, d / J_2, is MuJoCo's bad-value bound
#: mjMAXVAL = 1e10 (documented: qacc beyond it counts mjWARN_BADQACC and resets the data).
D_CRITICAL = 1e10 * J_2


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run in an empty working folder, which MuJoCo's default warning handler would have
    left a MUJOCO_LOG.TXT in: the plant's handler leaves nothing."""
    monkeypatch.chdir(tmp_path)
    yield
    assert list(tmp_path.iterdir()) == []


def test_mujocos_warning_text_goes_to_the_log_not_to_a_file(in_tmp, caplog):
    """The first plant routes MuJoCo's text warnings to the module's logger: the bad load
    acceleration on DOF 1 (the load hinge, after the motor hinge) is one WARNING record, and
    the working folder stays empty (checked by ``in_tmp``)."""
    plant = MujocoPlant("two_mass", output="load_angle")
    with caplog.at_level(logging.WARNING, logger="adrc_mj.plants.mujoco_plant"), \
            pytest.raises(DivergenceError):
        plant.step(0.0, 2.0 * D_CRITICAL)
    [record] = caplog.records
    assert record.levelno == logging.WARNING
    assert "Nan, Inf or huge value in QACC at DOF 1" in record.getMessage()


def test_a_warning_handler_installed_before_the_first_plant_is_kept(tmp_path):
    """In a fresh process whose application installed its own MuJoCo warning handler first,
    the plant leaves it in place: the handler gets the text, stderr and the folder nothing."""
    script = (
        "import mujoco\n"
        "seen = []\n"
        "mujoco.set_mju_user_warning(seen.append)\n"
        "from adrc_mj.core.errors import DivergenceError\n"
        "from adrc_mj.plants.mujoco_plant import MujocoPlant\n"
        "try:\n"
        f"    MujocoPlant('two_mass', output='load_angle').step(0.0, {2.0 * D_CRITICAL!r})\n"
        "except DivergenceError:\n"
        "    print(seen)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert done.returncode == 0 and done.stderr == ""
    [text] = ast.literal_eval(done.stdout)
    assert text.startswith("Nan, Inf or huge value in QACC at DOF 1")
    assert list(tmp_path.iterdir()) == []


def test_bad_acceleration_raises_and_the_plant_keeps_the_state_before_the_step(in_tmp):
    ts = 1e-3
    plant, twin = (MujocoPlant("two_mass", output="load_angle", control_dt=ts) for _ in "ab")
    for k in range(50):
        plant.step(2.0, 0.01)
        twin.step(2.0, 0.01)
        assert plant.data.time == pytest.approx((k + 1) * ts, rel=1e-12)  # the clock advances
    before = (plant.data.qpos.copy(), plant.data.qvel.copy(), plant.outputs())
    with pytest.raises(DivergenceError) as caught:
        plant.step(0.0, 2.0 * D_CRITICAL)
    err = caught.value
    assert err.cause == "mjWARN_BADQACC" and "mjWARN_BADQACC" in str(err)
    assert err.t == pytest.approx(50 * ts, rel=1e-12)
    assert plant.data.time == pytest.approx(50 * ts, rel=1e-12)  # not back at 0 (MuJoCo's reset)
    np.testing.assert_array_equal(plant.data.qpos, before[0])
    np.testing.assert_array_equal(plant.data.qvel, before[1])
    assert plant.outputs() == before[2]  # voltage 2 V and load torque 0.01 N m still held
    # it goes on from there as the twin that never saw the failing step
    for k in range(51, 60):
        assert plant.step(2.0, 0.01) == twin.step(2.0, 0.01)
        assert plant.data.time == pytest.approx(k * ts, rel=1e-12)


def test_warning_bound_is_mujocos_on_the_load_acceleration(in_tmp):
    """Half the critical torque accelerates the load at 5e9 rad/s^2 without a warning (the
    speed after 1 ms, 5e6 rad/s, stays below the bound too); twice it raises."""
    plant = MujocoPlant("two_mass", output="load_angle")
    plant.step(0.0, 0.5 * D_CRITICAL)
    assert plant.data.time == pytest.approx(1e-3, rel=1e-12)
    assert plant.outputs()["load_speed"] == pytest.approx(0.5e10 * 1e-3, rel=0.01)
    with pytest.raises(DivergenceError, match="mjWARN_BADQACC"):
        MujocoPlant("two_mass", output="load_angle").step(0.0, 2.0 * D_CRITICAL)


def test_the_issues_example_raises_instead_of_returning_from_a_reset(in_tmp):
    plant = MujocoPlant("two_mass", output="load_angle")
    with pytest.raises(DivergenceError) as caught:
        plant.step(0, 1e7)
    assert caught.value.t == 0.0 and plant.data.time == 0.0
    assert plant.step(0.0, 0.0) == 0.0 and plant.data.time == pytest.approx(1e-3, rel=1e-12)


def test_reset_clears_mujocos_warning_counters(in_tmp):
    plant = MujocoPlant("two_mass", output="load_angle")
    plant.data.qfrc_applied[:] = 1e9  # a warning counted behind the plant's back
    mujoco.mj_step(plant.model, plant.data)
    assert plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 1
    plant.reset()
    plant.step(1.0, 0.0)
    assert plant.data.time == pytest.approx(1e-3, rel=1e-12)


# --- closed loop ---------------------------------------------------------------------------
def sampled_plant(plant):
    """ZOH-sampled ``(A, B, C)`` of the linear model with inputs (u, d), from the two
    transfer functions of ``linear_model`` (they share one denominator): observable
    canonical form."""
    Gu, Gd = plant.linear_model("u"), plant.linear_model("d")
    den = Gu.den[0][0]
    np.testing.assert_allclose(Gd.den[0][0], den, rtol=1e-12)
    n = len(den) - 1
    A = np.zeros((n, n))
    A[:, 0] = -den[1:] / den[0]
    A[:-1, 1:] = np.eye(n - 1)
    B = np.zeros((n, 2))
    for j, G in enumerate((Gu, Gd)):
        num = G.num[0][0] / den[0]
        B[n - len(num):, j] = num
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n:] = A, B
    E = linalg.expm(M * plant.ts)
    return E[:n, :n], E[:n, n:], np.eye(1, n)


def adrc_loop(plant, ctrl):
    """The discrete loop of the sampled linear plant and a case-A output ADRC, written from
    the controller's matrices: current observer ``xh = xm + l (y - c xm)``,
    ``u = (k_1 r - (k^T 1) xh) / b0`` (eqn:ADRC_CT_SS_Controller), ``xm+ = Ad xh + Bd u``.
    Inputs (r, d, v) with v a voltage added at the plant input; output y; no saturation."""
    Ap, Bp, Cp = sampled_plant(plant)
    n_p, n_c = Ap.shape[0], ctrl.order + 1
    g = np.append(ctrl.k, 1.0) / ctrl.b0
    l, c = ctrl.l.reshape(-1, 1), np.asarray(ctrl.c, dtype=float).reshape(1, -1)
    Ad, Bd = np.asarray(ctrl.Ad), np.asarray(ctrl.Bd, dtype=float).reshape(-1, 1)
    H = np.eye(n_c) - l @ c  # xh = H xm + l y
    u_x, u_m = -(g @ l) * Cp, -(g @ H).reshape(1, -1)  # u = u_x xp + u_m xm + g_r r
    bu, g_r = Bp[:, [0]], ctrl.k[0] / ctrl.b0
    A = np.block([[Ap + bu @ u_x, bu @ u_m], [Ad @ l @ Cp + Bd @ u_x, Ad @ H + Bd @ u_m]])
    B = np.zeros((n_p + n_c, 3))
    B[:n_p, 0], B[n_p:, 0] = bu[:, 0] * g_r, Bd[:, 0] * g_r
    B[:n_p, 1], B[:n_p, 2] = Bp[:, 1], bu[:, 0]
    return control.ss(A, B, np.hstack([Cp, np.zeros((1, n_c))]), np.zeros((1, 3)), plant.ts)


CLOSED_LOOP_CASES = [  # model, output, order, omega_cl, k_eso, step, step tau, load, t_d, T
    ("dc_motor", "speed", 1, 50.0, 5.0, 5.0, 0.05, 0.2, 0.5, 1.0),
    ("dc_motor", "angle", 2, 30.0, 10.0, 1.0, 0.1, 0.2, 1.0, 2.0),
    ("two_mass", "load_angle", 2, 6.0, 3.0, 1.0, 0.3, 0.05, 8.0, 16.0),
]


@pytest.mark.parametrize("name, output, order, omega_cl, k_eso, step, tau, load, t_d, T",
                         CLOSED_LOOP_CASES)
def test_adrc_closed_loop_follows_its_linear_prediction(name, output, order, omega_cl, k_eso,
                                                        step, tau, load, t_d, T):
    """ADRC through ``simulate`` on the MuJoCo plant (friction on) against the linear loop.

    Bound on |y - y_lin|: the plant is linear except for the Coulomb friction |f| <= tau_c
    at the motor joint, which acts exactly like a voltage v = R f / (N K) at the plant input
    (quasi-static armature), so |y - y_lin| <= l1(G_yv) R tau_c / (N K), with l1 the sum of
    |impulse response| of the loop from v to y; x1.2 for friction varying inside a sample,
    plus 1 % of the response peak for the physics integration (the frequency-response
    tests put it below 0.25 %).
    """
    from adrc_mj import OutputADRC, simulate
    from adrc_mj.simulation import metrics
    from adrc_mj.simulation.signals import FilteredStep, Scenario, StepDisturbance

    plant = MujocoPlant(name, output=output)
    ctrl = OutputADRC(order, plant.nominal_b0, omega_cl, k_eso, plant.ts, u_min=-V_MAX,
                      u_max=V_MAX)
    loop = adrc_loop(plant, ctrl)
    assert np.max(np.abs(control.poles(loop))) < 1.0  # the design is stable
    scenario = Scenario(FilteredStep(step, tau=tau, filter_order=order), T,
                        disturbance=StepDisturbance((t_d,), (load,)))
    traj = simulate(ctrl, plant, scenario)
    y_lin = np.asarray(control.forced_response(
        loop, traj.t, np.vstack([traj.r, traj.d, np.zeros_like(traj.t)])).outputs).ravel()
    A, B, C = loop.A, loop.B[:, [2]], loop.C
    h, x = [], B
    for _ in range(traj.t.size):
        h.append((C @ x).item())
        x = A @ x
    friction_volts = TAU_C * R_M / (N_G * K_M)
    bound = 1.2 * np.sum(np.abs(h)) * friction_volts + 0.01 * np.max(np.abs(y_lin))
    assert np.max(np.abs(traj.u)) < V_MAX  # no saturation: the linear prediction applies
    assert np.max(np.abs(traj.y - y_lin)) < bound
    # the linear loop tracks the step and rejects the load torque within the run ...
    before, end = traj.t < t_d, traj.t.size - 1
    assert abs(step - y_lin[before][-1]) < 0.02 * step and abs(step - y_lin[end]) < 0.02 * step
    # ... and so does the MuJoCo loop, up to the friction bound
    assert abs(traj.e[before][-1]) < 0.02 * step + bound
    assert abs(traj.e[end]) < 0.02 * step + bound
    lin_peak = np.max(np.abs((traj.r - y_lin)[~before] - (traj.r - y_lin)[before][-1]))
    assert metrics.disturbance_peak(traj, t_d) == pytest.approx(lin_peak, abs=bound)


def test_from_model_and_the_public_layout_and_indices():
    """``MujocoPlant.from_model`` binds a compiled model of the same layout (an MjSpec
    compile of the bundled file steps bit for bit like the plant loaded from it; a damping
    edit changes the response); ``indices`` are MuJoCo's own addresses by element name."""
    from adrc_mj.plants.layout import TWO_MASS

    base = MujocoPlant("two_mass", output="load_angle")
    assert base.layout == TWO_MASS and base.rig is None
    m = base.model
    at = base.indices
    assert at.actuator == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor")
    assert at.reads["load_angle"] == ("qpos", int(m.joint("load").qposadr[0]))
    assert at.reads["motor_speed"] == ("qvel", int(m.joint("motor").dofadr[0]))
    assert (at.motor_dof, at.load_dof) == (int(m.joint("motor").dofadr[0]),
                                           int(m.joint("load").dofadr[0]))
    with resources.as_file(resources.files("adrc_mj.models") / "two_mass.xml") as path:
        spec = mujoco.MjSpec.from_file(str(path))
    same = MujocoPlant.from_model(spec.compile(), base)
    assert MujocoPlant.from_model(base.model, base) is base
    ys = [(base.step(2.0, 0.01), same.step(2.0, 0.01)) for _ in range(50)]
    assert all(a == b for a, b in ys) and same.nominal_b0 == base.nominal_b0
    spec.tendon("shaft").damping[0] *= 4.0
    damped = MujocoPlant.from_model(spec.compile(), base)
    assert [damped.step(2.0, 0.01) for _ in range(50)] != [y for y, _ in ys]
    joint_rig = MujocoPlant("two_mass", output="load", actuator="motor")
    assert joint_rig.layout is None and joint_rig.rig is not None
    with pytest.raises(ValueError, match="bundled layout"):
        MujocoPlant.from_model(spec.compile(), joint_rig)
