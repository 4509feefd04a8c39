"""The continuous-time loops of the paper reproduction (adrc_mj.studies.paper.continuous) against
independent references: closed-form responses by sympy from the paper's transfer functions
(Table 2, corrected), the frequency response of a dead-time loop, and a hand-written
solve_ivp loop."""

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from adrc_mj.studies.paper import continuous as ct
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, Sine, StepDisturbance

WC, K_ESO, TAU = 2, 3, sp.Rational(1, 2)  # omega_cl, k_eso, reference filter time constant


def _table2(s):
    """n = 1, b0 = 1 (Table 2 of the paper, G_FB denominator corrected to s^2 + (k1 + l1) s):
    G_FB and G_PF of cases A and B, with k1 = wc, l1 = 2 wo, l2 = wo^2, wo = k_eso wc."""
    wo = K_ESO * WC
    k1, l1, l2 = WC, 2 * wo, wo ** 2
    fb = ((k1 * l1 + l2) * s + k1 * l2) / (s ** 2 + (k1 + l1) * s)
    pf = (s ** 2 + l1 * s + l2) / ((k1 * l1 + l2) * s + k1 * l2)
    return fb, {"oADRC-A": k1 * pf, "oADRC-B": (k1 + s) * pf, "eADRC": sp.Integer(1)}


def _inverse(expr, s, t):
    """Inverse Laplace transform of a rational function of s, as a numpy function of t."""
    expr = sp.apart(sp.cancel(expr), s)
    y = sp.inverse_laplace_transform(expr, s, t)
    return sp.lambdify(t, y.subs(sp.Heaviside(t), 1), "numpy")


@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-B", "eADRC"])
def test_integrator_loop_matches_closed_form(label):
    """Order-1 ADRC on the integrator 1/s (b = b0 = 1), a step through 1/(tau s + 1) and an
    input step disturbance at 2 s: y = G_P G_FB G_PF / (1 + G_OL) r + G_P / (1 + G_OL) d,
    inverted by sympy, against the matrix-exponential path."""
    s, t = sp.symbols("s t", positive=True)
    fb, pf = _table2(s)
    plant = 1 / s
    closed = 1 / (1 + plant * fb)
    y_r = _inverse(plant * fb * pf[label] * closed / (s * (TAU * s + 1)), s, t)
    y_d = _inverse(plant * closed / s, s, t)
    scenario = Scenario(FilteredStep(1.0, tau=float(TAU), filter_order=1), 4.0,
                        disturbance=StepDisturbance((2.0,), (0.5,)))
    run = ct.simulate_continuous((1.0,), (1.0, 0.0), 0.0, label, 1.0, WC, K_ESO, scenario,
                                 step=1e-3)
    tt = run.t
    expected = y_r(tt) + 0.5 * np.where(tt >= 2.0, y_d(np.maximum(tt - 2.0, 0.0)), 0.0)
    assert np.max(np.abs(run.y - expected)) < 1e-10
    assert np.max(np.abs(run.y)) > 0.5  # a real response was compared


def test_dead_time_loop_matches_frequency_response():
    """eADRC on e^(-0.2 s)/(s + 1) (omega_cl = 0.93, k_eso = 8) under r = sin(0.7 t): the
    steady-state error amplitude from the method of steps equals |1/(1 + G_FB G_P)| at
    w = 0.7, G_FB of Table 2 (corrected) evaluated by hand."""
    wc, k, w, tau = 0.93, 8.0, 0.7, 0.2
    wo = k * wc
    k1, l1, l2 = wc, 2 * wo, wo ** 2
    jw = 1j * w
    g_fb = ((k1 * l1 + l2) * jw + k1 * l2) / (jw ** 2 + (k1 + l1) * jw)
    g_p = np.exp(-tau * jw) / (jw + 1.0)
    expected = abs(1.0 / (1.0 + g_fb * g_p))
    run = ct.simulate_continuous((1.0,), (1.0, 1.0), tau, "eADRC", 1.0, wc, k,
                                 Scenario(Sine(1.0, w), 60.0), step=1e-2)
    last = run.t >= 60.0 - 2 * 2 * math.pi / w
    basis = np.column_stack([np.sin(w * run.t[last]), np.cos(w * run.t[last])])
    (a, b), *_ = np.linalg.lstsq(basis, run.e[last], rcond=None)
    assert math.hypot(a, b) == pytest.approx(expected, rel=1e-6)


def test_third_order_loop_matches_a_hand_written_solve_ivp():
    """GP3 = 1/(s^3 + s^2 + s + 1) with oADRC-A1 (omega_cl = 2.5, k_eso = 5), r = sin t: the
    loop written out by hand (the paper's ESO and law, controllable canonical plant)."""
    wc, k = 2.5, 5.0
    kk = np.array([wc ** 3, 3 * wc ** 2, 3 * wc])  # (s + wc)^3
    wo = k * wc
    ll = np.array([4 * wo, 6 * wo ** 2, 4 * wo ** 3, wo ** 4])  # (s + wo)^4

    def rhs(time, x):
        xp, xh = x[:3], x[3:]
        u = kk[0] * math.sin(time) + kk[1] * math.cos(time) - kk @ xh[:3] - xh[3]
        dp = [xp[1], xp[2], -xp[0] - xp[1] - xp[2] + u]
        innov = xp[0] - xh[0]
        dh = [xh[1] + ll[0] * innov, xh[2] + ll[1] * innov, xh[3] + u + ll[2] * innov,
              ll[3] * innov]
        return np.array(dp + dh)

    times = np.arange(0, 5001) * 1e-3
    ref = solve_ivp(rhs, (0.0, 5.0), np.zeros(7), t_eval=times, rtol=1e-12, atol=1e-13,
                    method="DOP853")
    run = ct.simulate_continuous((1.0,), (1.0, 1.0, 1.0, 1.0), 0.0, "oADRC-A1", 1.0, wc, k,
                                 Scenario(Sine(1.0, 1.0), 5.0))
    assert np.max(np.abs(run.y - ref.y[0])) < 1e-8


def test_gains_are_the_binomial_ones():
    """eqn:ADRC_CT_SS_Controller_K_OutputBased and eqn:ADRC_CT_SS_Observer_L_OutputBased by
    hand for n = 2: (s + 3)^2 and (s + 24)^3."""
    assert ct.controller_gains(2, 3.0).tolist() == [9.0, 6.0]
    assert ct.observer_gains(2, 3.0, 8.0).tolist() == [72.0, 1728.0, 13824.0]


def test_filtered_step_generator_gives_the_reference_and_its_derivatives():
    """r = 1 - (1 + t/tau) e^(-t/tau) for 1/(tau s + 1)^2 and r'' jumping to 1/tau^2."""
    ar, cr, x0 = ct.generator(FilteredStep(1.0, tau=0.2, filter_order=2))
    x = expm(ar * 0.3) @ x0
    assert cr @ x == pytest.approx(1 - (1 + 1.5) * math.exp(-1.5), rel=1e-12)
    assert cr @ ar @ ar @ x0 == pytest.approx(1 / 0.04, rel=1e-12)


def test_bad_input_names_the_parameter():
    noisy = Scenario(FilteredStep(1.0), 1.0, sensor=SensorModel(noise_std=0.1))
    with pytest.raises(ValueError, match="sensor"):
        ct.simulate_continuous((1.0,), (1.0, 1.0), 0.0, "eADRC", 1.0, 2.0, 4.0, noisy)
    with pytest.raises(ValueError, match="reference"):
        ct.generator(FilteredStep(1.0, t_step=1.0))
    with pytest.raises(ValueError, match="num"):
        ct.companion((1.0, 1.0), (1.0, 1.0))
    with pytest.raises(ValueError, match="label"):
        ct.ContinuousLoop((1.0,), (1.0, 1.0), 0.0, "oADRC-C", 1.0, 2.0, 4.0, FilteredStep())
    with pytest.raises(ValueError, match="jump"):
        ct.ContinuousLoop((1.0,), (1.0, 1.0), 0.0, "eADRC", 1.0, 2.0, 4.0,
                          FilteredStep()).run(np.arange(11) * 0.1, [(0.55, 1.0)])
