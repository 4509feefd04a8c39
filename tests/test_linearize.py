"""The FD linear model of an MJCF against first principles: the bundled rigs' analytic models
(whose difference is the physics step's own first-order error, shrinking with h), b0 against
the implicit integrator's formula, the chirp check's sensitivity, and a third-party cart-pole's
unstable pole against its mechanics."""

import math
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

from adrc_mj.plants import MujocoPlant
from adrc_mj.plants.linearize import chirp_check, linearize

CASES = [("dc_motor", "angle"), ("dc_motor", "speed"), ("two_mass", "load_angle"),
         ("two_mass", "motor_angle"), ("two_mass_vertical", "load_angle")]
W = np.logspace(-1, math.log10(300.0), 200)  # the control band at 1 ms (rad/s)
ASSETS = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets"


def fd_of(plant):
    return linearize(plant.model, actuator=0, output_dof=plant._sensor_dof[plant.output],
                     speed=plant.output.endswith("speed"), load_dof=plant._load_dof,
                     ts=plant.ts)


def band_error(plant, fd, input):
    return np.abs(fd.transfer_function(input)(1j * W) / plant.linear_model(input)(1j * W)
                  - 1).max()


@pytest.mark.parametrize("name,output", CASES)
def test_fd_model_converges_to_the_first_principles_model_with_the_physics_step(name, output):
    """The FD model is the physics step's; it differs from the continuous analytic model by
    the integrator's first-order error: under 2 % at h = 0.1 ms in the control band, ten
    times less at h = 0.01 ms (for u and for the load torque)."""
    coarse, fine = (MujocoPlant(name, output=output, physics_dt=h) for h in (1e-4, 1e-5))
    for input in ("u", "d"):
        e_coarse, e_fine = (band_error(p, fd_of(p), input) for p in (coarse, fine))
        assert e_coarse < 0.02 and e_fine < 0.002
        assert 0.08 < e_fine / e_coarse < 0.12  # first order in h


@pytest.mark.parametrize("name,output", CASES)
def test_fd_b0_is_nominal_b0_through_the_implicit_step(name, output):
    """implicitfast advances v with (M + h D)^-1, D the motor side's damping plus the
    back-EMF's N^2 K^2 / R: b0 = nominal_b0 / (1 + h D / J_motor)."""
    plant = MujocoPlant(name, output=output)
    M, D, _ = plant._matrices()
    mot, j = plant._motor, plant._motor_dof
    factor = 1 + plant.physics_dt * (D[j, j] + (mot.N * mot.K) ** 2 / mot.R) / M[j, j]
    fd = fd_of(plant)
    assert fd.b0 == pytest.approx(plant.nominal_b0 / factor, rel=1e-9)
    assert fd.order == (1 if output == "speed" else 2)
    assert fd.equilibrium_residual == 0.0 and fd.unstable_poles == ()


def test_chirp_check_sees_friction_and_the_gravity_nonlinearity():
    """Without friction the plant is the FD model's linear system (errors at round-off); with
    the rig's dry friction, or the vertical rig's gravity at a large swing, it is not."""
    plant = MujocoPlant("two_mass", output="load_angle")
    fd, flags = fd_of(plant), plant.model.opt.disableflags
    clean = chirp_check(plant, fd, amplitude=0.5, band=(1.0, 300.0), duration=3.0)
    assert clean.gain_error_db < 1e-6 and clean.phase_error_deg < 1e-6
    assert clean.time_error < 1e-8 and len(clean.w) > 50
    rough = chirp_check(plant, fd, amplitude=0.5, band=(1.0, 300.0), duration=3.0,
                        friction=True)
    assert rough.gain_error_db > 0.1
    assert plant.model.opt.disableflags == flags  # the plant is left as it was
    vertical = MujocoPlant("two_mass_vertical", output="load_angle")
    fd_v = fd_of(vertical)
    small, large = (chirp_check(vertical, fd_v, amplitude=a, band=(1.0, 300.0), duration=3.0)
                    for a in (0.05, 2.0))
    assert small.gain_error_db < 0.02 < 1.0 < large.gain_error_db
    assert "gain error" in small.describe()


def test_cart_pole_unstable_pole_matches_its_mechanics():
    """gymnasium's inverted_pendulum.xml (a file this project did not write): the FD model's
    unstable pole against the cart-pole's linearised equations M q'' + D q' + K q = 0 with
    K = -m g l on the hinge (pole mass m, centre of mass l above it) and the joint dampings."""
    model = mujoco.MjModel.from_xml_path(str(ASSETS / "inverted_pendulum.xml"))
    model.opt.timestep = 1e-3
    hinge = model.joint("hinge")
    fd = linearize(model, actuator=0, output_dof=int(hinge.dofadr[0]), speed=False,
                   load_dof=int(hinge.dofadr[0]), ts=1e-3)
    pole = model.body("pole")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((2, 2))
    mujoco.mj_fullM(model, data, M)
    m, l = float(pole.mass[0]), float(data.xipos[pole.id][2] - data.xanchor[hinge.id][2])
    K = np.diag([0.0, -m * 9.81 * l])
    D = np.diag(model.dof_damping)
    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    expected = max(np.linalg.eigvals(A).real)
    assert expected > 1.0  # unstable at rest
    assert len(fd.unstable_poles) == 1
    pole_c = math.log(abs(fd.unstable_poles[0])) / fd.ts
    assert pole_c == pytest.approx(expected, rel=1e-4)
    assert fd.b0 != 0.0  # the cart's force moves the pole through the coupled inertia


def test_the_rk4_fallback_differences_agree_with_mjd_transition_fd():
    """The central differences used for RK4 models (which mjd_transitionFD refuses) give
    mjd_transitionFD's matrices on a model it accepts."""
    from adrc_mj.plants.linearize import _central, _physics_step

    plant = MujocoPlant("two_mass", output="load_angle")
    m = plant.model
    A1, B1, _, _ = _physics_step(m, 1e-6, plant._load_dof)
    nx = 2 * m.nv + m.na
    A2 = np.column_stack([_central(m, 1e-6, plant._load_dof, "x", i) for i in range(nx)])
    B2 = _central(m, 1e-6, plant._load_dof, "u", 0)
    assert np.allclose(A1, A2, rtol=1e-6, atol=1e-9) and np.allclose(B1[:, 0], B2, atol=1e-12)



@pytest.mark.parametrize("name,output", CASES)
def test_fd_transfer_function_has_the_first_principles_high_frequency_sign(name, output):
    """The FD model's high-frequency gain up to the Nyquist frequency has the analytic
    model's sign: the finite-difference / matrix-logarithm remainder in the leading Markov
    parameters (c b = -4e-7 on the two-mass load angle, whose relative degree is 3) is no
    zero of the plant; kept, it made that gain negative."""
    from adrc_mj.linear.loopscreen import high_frequency_gain

    plant = MujocoPlant(name, output=output)
    w_band = math.pi / plant.ts
    exact, fd = plant.linear_model(), fd_of(plant).transfer_function()
    assert np.sign(high_frequency_gain(fd, w_band)) == np.sign(high_frequency_gain(exact, w_band))


def test_tune_on_the_bundled_mjcf_as_a_user_model_finds_the_closed_form_tuning():
    """The two-mass rig's MJCF given as a user's model (FD linear model) gets the tuning of
    the bundled rig's closed-form model (it found no stable tuning on the load angle)."""
    from adrc_mj.linear import assistant
    from adrc_mj.studies.user_model import user_model

    models = Path(__file__).resolve().parents[1] / "models"
    user = user_model(str(models / "two_mass.xml"), output="load", actuator=None,
                      load_joint=None, allow_unstable=False, ts=1e-3).make_plant("load", 1e-3)
    a, b = (assistant.tune(p, order=1) for p in (MujocoPlant("two_mass", output="load_angle"), user))
    assert b.omega_cl == pytest.approx(a.omega_cl, rel=0.01)
    assert b.k_eso == a.k_eso and b.b0 == pytest.approx(a.b0, rel=0.01)
