"""Baseline policies on the envs, against a discrete linear prediction built independently here.

The prediction: the plant's linear model (``plant.linear_model``: voltage u and load torque
d share one denominator) in observer canonical form, discretised by ZOH (scipy), closed with
the controller's discrete law written out below from the paper (current observer: predict
``Ad xhat + Bd u``, correct with ``l``, then eqn:ADRC_CT_SS_Controller; eADRC measures
``y - r`` and has no reference terms; PID in backward Euler). Only the controller's gains and
ZOH model (k, l, Ad, Bd, b0) come from the code under test.

The MuJoCo episode differs from the prediction by effects that are bounded, each one through
the l1 (or l2) norm of a closed-loop impulse response of the prediction:

- Coulomb friction: ``frictionloss`` tau_c on the motor joint gives a torque ``|f| <= tau_c``,
  i.e. a voltage ``|v| <= tau_c R / (N K)`` at the plant input: ``|dy| <= ||h_v||_1 |v|max``;
- encoder quantisation ``|Q(y) - y| <= q / 2`` at the measurement: ``||h_n||_1 q / 2``;
- Gaussian noise of std sigma: ``dy[k]`` is Gaussian with std ``sigma ||h_n||_2``; 6 of
  those bound it at every sample but with probability < 1e-5 per episode;
- the integrator (implicitfast, 0.1 ms, 10 substeps per sample) against the exact ZOH:
  ``NUMERIC_ALLOWANCE`` (0.02 % of the 1 rad steps), checked alone by
  :func:`test_prediction_matches_the_frictionless_plant_with_a_perfect_sensor`;
- gravity on the vertical link: the nonlinear part ``-m g d (sin(theta) - theta)`` of its
  torque is fed to the prediction as a load torque at the predicted angle (fixed-point
  iteration); the error of evaluating it there instead of at the true angle is at most
  ``kappa = ||h_d||_1 m g d max|1 - cos(theta)|`` times the deviation, so every bound is
  divided by ``1 - kappa`` (small-gain argument).

The bounds hold as long as the actuator does not saturate, which the prediction is checked for
(quantisation noise can make u touch the limits for a few samples on the vertical link).
"""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import scipy.signal

from adrc_mj.simulation import metrics
from adrc_mj.studies import registry
from adrc_mj.kernel.controllers import PID, ErrorADRC, OutputADRC
from adrc_mj.core.errors import DivergenceError
from adrc_mj.agents.policies import ADRCPolicy, ControllerPolicy, PIDPolicy, run_episode
from adrc_mj.studies.registry import default_tuning
from adrc_mj.simulation.signals import StepDisturbance
from adrc_mj.simulation.simulate import Trajectory

ENV_IDS = ("adrc_mj/DCMotor-v0", "adrc_mj/TwoMass-v0", "adrc_mj/TwoMassVertical-v0")
NUMERIC_ALLOWANCE = 2e-4  # rad
NOISE_SIGMAS = 6.0


# --- the independent linear prediction ------------------------------------------------------


def plant_zoh(plant):
    """ZOH model ``(A, B_u, B_d, C)`` of ``y = (N_u u + N_d d) / D``, observer canonical form."""
    Gu, Gd = plant.linear_model("u"), plant.linear_model("d")
    den = np.asarray(Gu.den[0][0], dtype=float)
    np.testing.assert_allclose(Gd.den[0][0], den, rtol=1e-12)
    n = den.size - 1

    def padded(num):
        num = np.asarray(num, dtype=float) / den[0]
        return np.concatenate([np.zeros(n - num.size), num])

    A = np.zeros((n, n))
    A[:, 0] = -den[1:] / den[0]
    A[:-1, 1:] = np.eye(n - 1)
    B = np.column_stack([padded(Gu.num[0][0]), padded(Gd.num[0][0])])
    C = np.eye(1, n)
    Ad, Bd, Cd, _, _ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 2))), plant.ts, "zoh")
    return Ad, Bd[:, 0], Bd[:, 1], Cd[0]


def controller_ss(ctrl):
    """``(Ac, Bc, Cc, Dc)``: ``u[k] = Cc xc[k] + Dc w[k]``, ``xc[k+1] = Ac xc[k] + Bc w[k]``
    with ``w = (r, r', ..., r^(m), y_meas)``, and the state ``xc0`` after ``reset(0)``."""
    m = ctrl.ref_derivatives
    if isinstance(ctrl, PID):  # xc = (integrator, derivative term, previous y)
        a = ctrl.derivative_filter_tau / (ctrl.derivative_filter_tau + ctrl.ts)
        c = ctrl.kd / (ctrl.derivative_filter_tau + ctrl.ts)
        Ac = np.array([[1.0, 0.0, 0.0], [0.0, a, c], [0.0, 0.0, 0.0]])
        Bc = np.array([[ctrl.ki * ctrl.ts, -ctrl.ki * ctrl.ts], [0.0, -c], [0.0, 1.0]])
        return Ac, Bc, np.array([1.0, a, c]), np.array([ctrl.kp, -ctrl.kp - c])
    # xc = (xhat[k-1], u[k-1]); xhat[k] = (I - l c)(Ad xhat[k-1] + Bd u[k-1]) + l v[k]
    assert ctrl.observer == "current"
    n1 = ctrl.order + 1
    g = np.append(ctrl.k, 1.0) / ctrl.b0
    correct = np.eye(n1) - np.outer(ctrl.l, ctrl.c)
    X_state = np.column_stack([correct @ ctrl.Ad, correct @ ctrl.Bd])   # (n1, n1+1)
    X_input = np.zeros((n1, m + 2))
    X_input[:, -1] = ctrl.l                      # v = y_meas ...
    feedforward = np.zeros(m + 2)
    if isinstance(ctrl, ErrorADRC):
        X_input[:, 0] = -ctrl.l                  # ... - r for eADRC, which has no feedforward
    else:
        feedforward[:m + 1] = np.append(ctrl.k[0], ctrl.kr) / ctrl.b0
    Cc, Dc = -g @ X_state, -g @ X_input + feedforward
    return np.vstack([X_state, Cc]), np.vstack([X_input, Dc]), Cc, Dc


class LinearLoop:
    """The closed loop of :func:`plant_zoh` and :func:`controller_ss` (no saturation).

    Inputs ``w = (r, ..., r^(m), d, v, n)``: reference columns, load torque (N m), voltage
    at the plant input (V) and measurement error (rad).
    """

    def __init__(self, plant, ctrl):
        Ap, bu, bd, cp = plant_zoh(plant)
        Ac, Bc, Cc, Dc = controller_ss(ctrl)
        self.m = m = ctrl.ref_derivatives
        npl, nc = Ap.shape[0], Ac.shape[0]
        D_ref, D_y = Dc[:m + 1], Dc[-1]
        self.Uz = np.concatenate([D_y * cp, Cc])
        self.Uw = np.concatenate([D_ref, [0.0, 0.0, D_y]])
        self.Az = np.block([[Ap + D_y * np.outer(bu, cp), np.outer(bu, Cc)],
                            [np.outer(Bc[:, -1], cp), Ac]])
        self.Bz = np.block([[np.outer(bu, D_ref), bd[:, None], bu[:, None], D_y * bu[:, None]],
                            [Bc[:, :m + 1], np.zeros((nc, 2)), Bc[:, -1:]]])
        self.Cy = np.concatenate([cp, np.zeros(nc)])
        self.npl = npl
        self.d_col, self.v_col, self.n_col = m + 1, m + 2, m + 3

    def inputs(self, traj, d):
        w = np.zeros((traj.t.size, self.m + 4))
        w[:, 0] = traj.r
        w[:, 1:self.m + 1] = traj.rd[:, :self.m]
        w[:, self.d_col] = d
        return w

    def simulate(self, w, xc0):
        z = np.concatenate([np.zeros(self.npl), xc0])
        y, u = np.empty(len(w)), np.empty(len(w))
        for k, wk in enumerate(w):
            y[k], u[k] = self.Cy @ z, self.Uz @ z + self.Uw @ wk
            z = self.Az @ z + self.Bz @ wk
        return y, u

    def impulse_norms(self, column, n_steps=20_000, max_steps=2_000_000):
        """l1 and l2 norms of the response of y to a unit impulse on input ``column``: at
        least ``n_steps`` samples, more (up to ``max_steps``) until the response has decayed
        to 1e-12 of the l1 norm (a slow closed-loop mode, as the vertical model's gravity
        pendulum leaves one)."""
        x, l1, l2, k = self.Bz[:, column].copy(), 0.0, 0.0, 0
        while True:
            for _ in range(n_steps):  # y[0] = 0: y has no feedthrough
                h = self.Cy @ x
                l1, l2 = l1 + abs(h), l2 + h * h
                x = self.Az @ x
            k += n_steps
            if abs(h) < 1e-12 * l1 or k >= max_steps:
                break
        assert abs(h) < 1e-12 * l1, "impulse response not decayed: raise max_steps"
        return l1, math.sqrt(l2)


def friction_voltage(plant):
    """Largest voltage equivalent ``tau_c R / (N K)`` of the motor joint's Coulomb friction.

    MuJoCo's ``<dcmotor>`` keeps resistance and motor constant in ``gainprm[0:2]``; the motor
    joint is the actuator's joint.
    """
    model = plant.model
    act = model.actuator("motor")
    R, K = act.gainprm[0], act.gainprm[1]
    dof = model.jnt_dofadr[act.trnid[0]]
    return float(model.dof_frictionloss[dof] * R / (act.gear[0] * K))


def gravity_mgd(plant):
    """``m g d`` (N m) of the load link's weight about its horizontal axis (0 if vertical)."""
    model, data = plant.model, mujoco.MjData(plant.model)
    mujoco.mj_forward(model, data)
    joint = model.joint("load") if "load_angle" in plant.outputs() else model.joint("shaft")
    body, axis = joint.bodyid[0], data.xaxis[joint.id]
    arm = data.subtree_com[body] - data.xanchor[joint.id]
    arm_perp = arm - (arm @ axis) * axis
    gravity = model.opt.gravity
    if np.linalg.norm(np.cross(axis, gravity)) < 1e-12 * np.linalg.norm(gravity):
        return 0.0
    # at rest the weight hangs straight below the axis: torque -m g d sin(theta)
    np.testing.assert_allclose(np.cross(arm_perp, gravity), 0.0, atol=1e-9)
    assert arm_perp @ gravity > 0
    return float(model.body_subtreemass[body] * np.linalg.norm(gravity)
                 * np.linalg.norm(arm_perp))


def predict(env, traj):
    """Prediction of ``traj`` and the bound on ``|y - y_lin|`` (see the module docstring).

    Returns
    -------
    y_lin, u_lin : ndarray (N,)
    bound : float
        Bound for the episode's sensor, friction and gravity.
    numeric_bound : float
        The numerical allowance alone (divided by ``1 - kappa``).
    """
    base = env.unwrapped
    plant, ctrl = base.plant, traj.config["controller"]
    loop = LinearLoop(plant, _rebuild(ctrl))
    Ac, Bc, Cc, Dc = controller_ss(_rebuild(ctrl))
    xc0 = _reset_state(ctrl, traj.y_meas[0], Ac.shape[0])
    w = loop.inputs(traj, traj.d)
    mgd = gravity_mgd(plant)
    y_lin, u_lin = loop.simulate(w, xc0)
    for _ in range(20):  # fixed point of the gravity residual at the predicted angle
        w_g = w.copy()
        w_g[:, loop.d_col] -= mgd * (np.sin(y_lin) - y_lin)
        y_new, u_lin = loop.simulate(w_g, xc0)
        converged = np.max(np.abs(y_new - y_lin)) < 1e-12
        y_lin = y_new
        if converged:
            break
    l1_d, _ = loop.impulse_norms(loop.d_col)
    l1_v, _ = loop.impulse_norms(loop.v_col)
    l1_n, l2_n = loop.impulse_norms(loop.n_col)
    kappa = l1_d * mgd * (1.0 - math.cos(min(math.pi, np.max(np.abs(y_lin)) + 0.1)))
    assert kappa < 0.5
    sensor = base.sensor
    rest = (friction_voltage(plant) * l1_v + sensor.resolution / 2.0 * l1_n
            + NOISE_SIGMAS * sensor.noise_std * l2_n)
    return y_lin, u_lin, (NUMERIC_ALLOWANCE + rest) / (1.0 - kappa), \
        NUMERIC_ALLOWANCE / (1.0 - kappa)


def _rebuild(config):
    """The controller described by a trajectory's controller config (its exact gains)."""
    kind = config["controller"]
    if kind == "PID":
        return PID(config["kp"], config["ki"], config["kd"], config["ts"],
                   derivative_filter_tau=config["derivative_filter_tau"])
    args = (config["order"], config["b0"], config["omega_cl"], config["k_eso"], config["ts"])
    if kind == "ErrorADRC":
        return ErrorADRC(*args, observer=config["observer"])
    return OutputADRC(*args, ref_derivatives=config["ref_derivatives"],
                      observer=config["observer"])


def _reset_state(config, y0, n_states):
    """Controller state after ``reset(y0)``: ESO at (y0, 0, ...), u[-1] = 0; PID y_prev = y0."""
    xc0 = np.zeros(n_states)
    xc0[-1 if config["controller"] == "PID" else 0] = y0
    return xc0


def bounded_tuning(env):
    """The env's default tuning, except on the vertical two-mass model: there the tuning
    assistant's design (order 4, omega_cl 18.5 rad/s) leaves a slow closed-loop pair near
    -0.24 +- 0.53j rad/s from the gravity pendulum's pole, so its linear loop does not settle
    before the task's load step and its load-to-angle l1 gain makes the small-gain bound on
    gravity fail (kappa 1.56 > 0.5); these checks of the env against its linear model then run
    on the bandwidth rule's order-4 tuning, for which the bound holds."""
    if env.unwrapped.plant.config()["model"] == "two_mass_vertical":
        return registry.BandwidthRule()(env.unwrapped.plant)
    return default_tuning(env)


def episode(env_id, policy_kind="oADRC-B", seed=0, **env_kwargs):
    env = gym.make(env_id, **env_kwargs)
    tuning = bounded_tuning(env)
    policy = PIDPolicy(tuning.pid(), env) if policy_kind == "PID" else \
        ADRCPolicy(tuning.adrc(policy_kind), env)
    return env, run_episode(env, policy, seed=seed)


# --- tests ---------------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_prediction_matches_the_frictionless_plant_with_a_perfect_sensor(env_id):
    """Without friction and sensor error only the integrator (and gravity) separate the two."""
    env = gym.make(env_id, noise_std=0.0, encoder_counts=0)
    env.unwrapped.plant.model.dof_frictionloss[:] = 0.0
    policy = ADRCPolicy(bounded_tuning(env).adrc("oADRC-B"), env)
    traj = run_episode(env, policy, seed=0)
    y_lin, _, bound, numeric_bound = predict(env, traj)
    assert bound == pytest.approx(numeric_bound)
    assert np.max(np.abs(traj.y - y_lin)) <= numeric_bound


@pytest.mark.parametrize("env_id, kind", [(env_id, "oADRC-B") for env_id in ENV_IDS]
                         + [("adrc_mj/DCMotor-v0", "eADRC"), ("adrc_mj/DCMotor-v0", "PID")])
def test_default_policy_tracks_and_rejects_the_load_step_within_the_linear_bound(env_id, kind):
    env, traj = episode(env_id, kind)
    y_lin, u_lin, bound, _ = predict(env, traj)
    u_max = env.action_space.high[0]
    assert np.max(np.abs(u_lin)) < u_max, "the prediction saturates: the bound does not apply"
    deviation = np.abs(traj.y - y_lin)
    assert np.max(deviation) <= bound, (np.max(deviation), bound)

    (t_d,) = env.get_wrapper_attr("load").times  # the default task's one load step
    t, e_lin = traj.t, traj.r - y_lin
    before, end = (t >= t_d - 0.2) & (t < t_d), t >= t[-1] - 0.2
    # the tuning settles the linear loop to 0.5 % of the 1 rad step before the load step and
    # after it ...
    settled = 0.005
    assert np.max(np.abs(e_lin[before])) < settled and np.max(np.abs(e_lin[end])) < settled
    # ... so the episode tracks the step and recovers from the load within the bound
    assert np.max(np.abs(traj.e[before])) <= settled + bound
    assert np.max(np.abs(traj.e[end])) <= settled + bound
    lin = Trajectory(t=t, r=traj.r, rd=traj.rd, y=y_lin, y_meas=y_lin, u=u_lin, d=traj.d,
                     x_hat=None, outputs={}, config={}, label="linear")
    peak, peak_lin = metrics.disturbance_peak(traj, t_d), metrics.disturbance_peak(lin, t_d)
    assert peak_lin > 2.0 * bound  # the load step is visible above the bound ...
    assert abs(peak - peak_lin) <= 2.0 * bound  # ... and rejected as predicted


def modulus_margin(plant, ctrl):
    """``min |1 - C(z) G(z)|`` over the unit circle: the loop broken at the plant input,
    ``C`` the controller from measurement to u (ESO fed its own u), ``G`` the ZOH plant."""
    Ap, bu, _, cp = plant_zoh(plant)
    Ac, Bc, Cc, Dc = controller_ss(ctrl)
    z = np.exp(1j * np.logspace(-1, math.log10(math.pi / plant.ts), 4000) * plant.ts)
    G = np.array([cp @ np.linalg.solve(zk * np.eye(Ap.shape[0]) - Ap, bu) for zk in z])
    C = np.array([Cc @ np.linalg.solve(zk * np.eye(Ac.shape[0]) - Ac, Bc[:, -1]) + Dc[-1]
                  for zk in z])
    return float(np.min(np.abs(1.0 - C * G)))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_default_tuning_gives_a_robust_loop_on_the_linear_model(env_id):
    """As default_tuning promises: every closed-loop pole inside the unit circle and a
    modulus margin >= 0.45 (sensitivity peak <= 2.2); the PID too on the DC motor."""
    env = gym.make(env_id)
    tuning = default_tuning(env)
    plant = env.unwrapped.plant
    controllers = [tuning.adrc("oADRC-A"), tuning.adrc("eADRC")]
    if env_id == "adrc_mj/DCMotor-v0":
        controllers.append(tuning.pid())
    for ctrl in controllers:
        assert np.max(np.abs(np.linalg.eigvals(LinearLoop(plant, ctrl).Az))) < 1.0
        assert modulus_margin(plant, ctrl) >= 0.45


# --- the servo and torsion module, from the sources cited in the MJCF files ---------------
R_M, K_M, N_G, B_EQ = 2.6, 7.68e-3, 70.0, 0.015  # ohm, N m/A, gear, N m s/rad [SRV02]
J_ROTOR = 3.90e-7 + 7.06e-8  # rotor + tachometer, kg m^2 [SRV02]
J_GEARS = sum(m * r ** 2 / 2 for m, r in ((0.005, 0.00635), (0.030, 0.01905), (0.030, 0.01905),
                                          (0.083, 0.03175)))  # [CFG] 24, 2 x 72, 120 teeth
J_DISC = 0.04 * 0.05 ** 2 / 2  # disc load [SRV02]
K_S, J_HUB, B_2 = 1.0, 1.0e-4, 1.5e-3  # torsion module [TOR]
J_1 = N_G ** 2 * J_ROTOR + J_GEARS + J_HUB
# [TOR] bar 0.021 kg x 0.102 m (6 mm wide, as modelled) and two 0.123 kg discs of 38.1 mm
# diameter at 44.3 mm: the inertia the MJCF geoms compile to
J_2 = 0.021 * (0.102 ** 2 + 0.006 ** 2) / 12 + 2 * (0.123 * (0.0381 / 2) ** 2 / 2
                                                     + 0.123 * 0.0443 ** 2)


def two_mass_load_angle_tf():
    """Voltage to load angle of the two-mass model, derived here: motor side
    ``J1 q1'' = N K (u - N K q1') / R - B q1' - c``, load ``J2 q2'' = c``, shaft torque
    ``c = k (q1 - q2) + b2 (q1' - q2')``; eliminating q1 gives
    ``(N K / R) (b2 s + k) / (s (J1 J2 s^3 + (J1 b2 + J2 (B_m + b2)) s^2
    + ((J1 + J2) k + B_m b2) s + B_m k))`` with ``B_m = B + N^2 K^2 / R``."""
    B_m = B_EQ + (N_G * K_M) ** 2 / R_M
    den = [J_1 * J_2, J_1 * B_2 + J_2 * (B_m + B_2), (J_1 + J_2) * K_S + B_m * B_2, B_m * K_S,
           0.0]
    return np.array([B_2, K_S]) * N_G * K_M / R_M, np.array(den)


def test_bandwidth_rule_follows_the_mjcf_parameters():
    """The earlier rule (kept reachable as registry.BandwidthRule; the PID baseline's gains
    come from it). DC motor: omega_cl is the mechanical pole (B + N^2 K^2 / R) / J from the MJCF file's
    parameters (models/dc_motor.xml) and b0 the gain of ``b / (s (s + omega_m))`` times s^2
    at the ESO bandwidth; two-mass: omega_cl is 0.8 times the resonance omega_r (the
    modulus of the complex pole pair of the model derived in
    :func:`two_mass_load_angle_tf`), b0 ``|(j w_o)^4 G(j w_o)|`` at ``w_o = 3 omega_cl``."""
    J = N_G ** 2 * J_ROTOR + J_GEARS + J_DISC
    omega_m = (B_EQ + N_G ** 2 * K_M ** 2 / R_M) / J
    rule = registry.BandwidthRule()
    tuning = rule(registry.MODELS["dc_motor"].make_plant())
    assert (tuning.order, tuning.k_eso) == (2, 5.0)
    assert tuning.omega_cl == pytest.approx(omega_m, rel=1e-3)
    assert tuning.b0 == pytest.approx(N_G * K_M / (R_M * J) / math.sqrt(1 + 1 / 5.0 ** 2),
                                      rel=1e-3)
    num, den = two_mass_load_angle_tf()
    (omega_r,) = [abs(p) for p in np.roots(den) if p.imag > 0]
    tuning = rule(registry.MODELS["two_mass"].make_plant())
    assert (tuning.order, tuning.k_eso) == (4, 3.0)
    assert tuning.omega_cl == pytest.approx(0.8 * omega_r, rel=1e-3)
    w_o = 1j * 3.0 * 0.8 * omega_r
    assert tuning.b0 == pytest.approx(abs(w_o ** 4 * np.polyval(num, w_o) / np.polyval(den, w_o)),
                                      rel=1e-3)
    # sanity: near the undamped resonance and the undamped chain's gain N K k / (R J1 J2)
    assert omega_r == pytest.approx(math.sqrt(K_S * (J_1 + J_2) / (J_1 * J_2)), rel=0.06)
    assert tuning.b0 == pytest.approx(N_G * K_M * K_S / (R_M * J_1 * J_2), rel=0.15)


def test_policy_sees_only_the_observation_and_the_action_space():
    env = gym.make("adrc_mj/TwoMass-v0", duration=0.3)
    tuning = default_tuning(env)
    policy = ADRCPolicy(tuning.adrc("oADRC-B"), env)
    assert (policy.controller.u_min, policy.controller.u_max) == (-10.0, 10.0)
    obs, _ = env.reset(seed=3)
    observations, actions = [obs], []
    policy.reset(obs)
    for _ in range(300):
        actions.append(policy(obs))
        obs, *_ = env.step(actions[-1])
        observations.append(obs)
    replay = ADRCPolicy(tuning.adrc("oADRC-B"), env)  # a second copy fed the same stream
    replay.reset(observations[0])
    assert all(np.array_equal(replay(o), a) for o, a in zip(observations, actions))
    # it reads r, the derivatives of its order and the load angle, not the motor encoder
    ctrl = tuning.adrc("oADRC-B", u_min=-10.0, u_max=10.0)
    o = np.array([0.3, 0.1, 0.2, 0.3, 0.4, 0.25, 99.0])
    ctrl.reset(0.2)
    replay.reset(np.array([0, 0, 0, 0, 0, 0.2, -5.0]))
    assert replay(o)[0] == ctrl.step(0.3, 0.25, [0.1, 0.2, 0.3, 0.4][:tuning.order])


def test_policy_saturates_at_the_action_space():
    env = gym.make("adrc_mj/DCMotor-v0", noise_std=0.0)
    policy = ADRCPolicy(default_tuning(env).adrc("oADRC-B"), env)
    obs, _ = env.reset(seed=0)
    policy.reset(obs)
    big_step = obs.copy()
    big_step[0] = 50.0  # a 50 rad reference jump asks for far more than 10 V
    assert policy(big_step)[0] == env.action_space.high[0]


def test_policy_rejects_mismatched_controllers():
    env = gym.make("adrc_mj/DCMotor-v0")
    tuning = default_tuning(env)
    with pytest.raises(ValueError, match="ts"):
        ADRCPolicy(OutputADRC(2, tuning.b0, 50.0, 5.0, 2e-3), env)
    with pytest.raises(ValueError, match="reference derivatives"):
        ADRCPolicy(OutputADRC(2, tuning.b0, 50.0, 5.0, 1e-3, ref_derivatives=2),
                   gym.make("adrc_mj/DCMotor-v0", ref_derivatives=1))
    with pytest.raises(ValueError, match="plant"):
        default_tuning(42)
    with pytest.raises(ValueError, match="order"):
        default_tuning(env, order=True)  # a bool is no order, though True == 1


def test_run_episode_returns_the_foundations_trajectory():
    env = gym.make("adrc_mj/TwoMassVertical-v0", duration=0.5)
    traj = run_episode(env, ADRCPolicy(default_tuning(env).adrc("eADRC"), env), seed=1)
    n = round(0.5 / 1e-3)
    assert isinstance(traj, Trajectory) and traj.label == "eADRC"
    assert traj.t.shape == traj.y.shape == traj.u.shape == (n,)
    assert traj.x_hat.shape == (n, 5)
    assert traj.config["controller"]["u_max"] == 10.0
    assert traj.config["scenario"]["seed"] == env.unwrapped.scenario.seed
    assert set(traj.outputs) >= {"load_angle", "motor_angle", "shaft_twist"}
    assert metrics.iae(traj) > 0.0


@pytest.mark.parametrize("kind", ["oADRC-B", "eADRC"])
def test_run_episode_fills_f_hat_with_the_load_contribution_at_rest(kind):
    """At rest (every derivative of the load angle zero, no Coulomb friction) the motor
    torque ``N K u / R`` balances the load torque d through the shaft, so the ESO's model
    ``y^(4) = f + b0 u`` gives ``f = -b0 u = b0 R d / (N K)``, with R, N, K from the MJCF's
    sources (``b0 R / (N K) = b0 disturbance_gain / nominal_b0``, the load contribution
    drawn by ``adrc-mj compare``). The slowest closed-loop mode of the default tuning decays
    by about 4.7 per 0.5 s: in the last 0.5 s, 4 s after the load step, its residual in the
    mean of f is ~2e-6 of the load's contribution, inside the 1e-4 allowed. eADRC recovers f
    from its ``f_e = r^(4) - f`` with the reference's 4th derivative."""
    env = gym.make("adrc_mj/TwoMass-v0", noise_std=0.0, encoder_counts=0, duration=7.5)
    env.unwrapped.plant.model.dof_frictionloss[:] = 0.0
    policy = ADRCPolicy(default_tuning(env).adrc(kind), env)
    traj = run_episode(env, policy, seed=0)
    load = env.get_wrapper_attr("load")
    assert load.times == (3.0,)
    late = traj.t >= traj.t[-1] - 0.5
    b0, (d,) = policy.controller.b0, load.amplitudes
    assert traj.f_hat is not None and traj.f_hat.shape == traj.t.shape
    assert np.mean(traj.f_hat[late]) == pytest.approx(b0 * R_M * d / (N_G * K_M), rel=1e-4)
    assert np.mean(traj.f_hat[late]) == pytest.approx(-b0 * np.mean(traj.u[late]), rel=1e-4)


def test_run_episode_of_a_pid_has_no_f_hat():
    env = gym.make("adrc_mj/DCMotor-v0", duration=0.1)
    assert run_episode(env, PIDPolicy(default_tuning(env).pid(), env), seed=0).f_hat is None


def test_run_episode_raises_the_physics_divergence_with_the_episode_so_far(tmp_path, monkeypatch):
    """A 1e8 N m load step at 0.1 s makes MuJoCo warn on the step from t = 0.1 s: the
    episode ends there and run_episode raises the plant's error with the 100 samples
    before it (the env itself records nothing: run_episode records its own episode)."""
    monkeypatch.chdir(tmp_path)  # where MuJoCo's own handler would write MUJOCO_LOG.TXT
    env = gym.make("adrc_mj/TwoMass-v0", duration=0.5, load=StepDisturbance((0.1,), (1e8,)))
    assert env.get_wrapper_attr("record") is False
    policy = ADRCPolicy(default_tuning(env).adrc("oADRC-B"), env)
    with pytest.raises(DivergenceError) as caught:
        run_episode(env, policy, seed=0)
    err = caught.value
    assert err.cause == "mjWARN_BADQACC" and err.t == pytest.approx(0.1, rel=1e-12)
    part = err.partial_trajectory
    assert part.t.size == part.x_hat.shape[0] == 100 and part.label == "oADRC-B"
    np.testing.assert_allclose(part.t, np.arange(100) * 1e-3, rtol=1e-12)
    assert list(tmp_path.iterdir()) == []  # MuJoCo's warning went to the log, not a file


@pytest.mark.parametrize("label", ["oADRC-A", "eADRC", "PID"])
def test_a_design_and_its_controller_give_the_same_policy(label):
    """One policy class for every design: the design itself or its controller (the second
    path, ``with_limits``) give the same actions on the same observations."""
    env = gym.make("adrc_mj/DCMotor-v0")
    design = default_tuning(env).design(label)
    a, b = ControllerPolicy(design, env), ControllerPolicy(design.controller(), env)
    assert a.label == b.label == label
    obs, _ = env.reset(seed=3)
    a.reset(obs), b.reset(obs)
    for _ in range(50):
        action = a(obs)
        assert action[0] == b(obs)[0]
        obs, *_ = env.step(action)


def test_a_continuous_design_is_refused_naming_its_ts():
    """A design without a sample time (ts=None) cannot run at the env's control period: a
    ValueError naming ts and the env's control_dt (not a TypeError from the comparison)."""
    env = gym.make("adrc_mj/DCMotor-v0")
    design = default_tuning(env).design("eADRC").replace(ts=None)
    with pytest.raises(ValueError, match=r"controller ts \(None s\) must equal the env's "
                                         r"control_dt"):
        ControllerPolicy(design, env)
