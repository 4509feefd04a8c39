"""Loop analysis against python-control (delay-free margins, closed-loop transfer functions),
against long simulations (discrete dead time), and against its own definitions: a dead time
lowers the phase margin by w_gc tau, the gain and delay margins sit on the stability border."""

import math

import control
import numpy as np
import pytest

from adrc_mj import ErrorADRC, OutputADRC, simulate
from adrc_mj.linear import analysis, transfer
from adrc_mj.plants import MujocoPlant, paper_plant
from adrc_mj.simulation.signals import FilteredStep, Scenario

GP1 = control.tf([1.0], [1.0, 1.0])  # e^(-0.2 s) / (s + 1), eqn:first_order_plant
GP2 = control.tf([1.0], [1.0, 2.0, 1.0])  # eqn:second_order_plant
GP3 = control.tf([1.0], [1.0, 1.0, 1.0, 1.0])  # eqn:Third_order_plant_model (poles at +-j)
W = np.geomspace(0.01, 300.0, 61)

# (plant, form) pairs of delay-free loops with finite and infinite gain margins
DELAY_FREE = [
    (GP1, transfer.operator_form(1, 1.0, 3.0, 8.0)),
    (GP1, transfer.operator_form(1, 2.0, 10.0, 4.0)),
    (GP2, transfer.operator_form(2, 1.0, 3.0, 8.0)),
    (GP2, transfer.operator_form(2, 0.5, 6.0, 5.0)),
    (GP3, transfer.operator_form(3, 1.0, 2.5, 5.0)),
    (GP3, transfer.operator_form(3, 1.0, 1.0, 10.0)),
]


def _scaled(plant, gain):
    return control.tf(gain * plant.num[0][0], plant.den[0][0])


@pytest.mark.parametrize("plant, form", DELAY_FREE)
def test_margins_equal_python_control(plant, form):
    m = analysis.loop_analysis(plant, form)
    fb = transfer.transfer_functions(form.order, form.b0, form.omega_cl, form.k_eso).fb
    gm, pm, _, w_pc, w_gc, _ = control.stability_margins(fb * plant)
    np.testing.assert_allclose([m.gain_margin, m.phase_margin_deg, m.w_pc, m.w_gc],
                               [gm, pm, w_pc, w_gc], rtol=1e-9)
    assert m.stable == bool(np.all(control.feedback(fb * plant, 1).poles().real < 0))


@pytest.mark.parametrize("ts", [None, 1e-2])
@pytest.mark.parametrize("plant, form", DELAY_FREE[1:4])
def test_dead_time_lowers_phase_margin_by_w_gc_tau(plant, form, ts):
    if ts is not None:
        form = transfer.operator_form(form.order, form.b0, form.omega_cl, form.k_eso, ts=ts)
    base = analysis.loop_analysis(plant, form)
    for tau in (0.02, 0.05):
        m = analysis.loop_analysis(plant, form, delay=tau)
        assert m.w_gc == pytest.approx(base.w_gc, rel=1e-10)
        assert m.phase_margin_deg == pytest.approx(
            base.phase_margin_deg - math.degrees(base.w_gc * tau), rel=1e-9, abs=1e-9)


LOOPS_WITH_DELAY = [
    (GP1, 0.2, transfer.operator_form(1, 1.0, 1.0, 8.0)),
    (GP2, 0.05, transfer.operator_form(2, 1.0, 3.0, 8.0)),
    (GP3, 0.0, transfer.operator_form(3, 1.0, 2.5, 5.0)),
    (GP3, 0.02, transfer.operator_form(3, 1.0, 2.5, 5.0)),
    (GP1, 0.2, transfer.operator_form(1, 1.0, 1.0, 8.0, ts=1e-2)),
    (GP2, 0.05, transfer.operator_form(2, 1.0, 3.0, 8.0, ts=1e-2, observer="predictive")),
    (GP3, 0.0, transfer.operator_form(3, 1.0, 2.5, 5.0, ts=1e-3)),
    (GP1, 0.0, transfer.operator_form(1, 1.0, 3.0, 8.0, ts=1e-3)),  # GM at Nyquist frequency
]


@pytest.mark.parametrize("plant, tau, form", LOOPS_WITH_DELAY)
def test_margins_sit_on_the_stability_border(plant, tau, form):
    """Loop gain x GM (1 -+ 1e-4) is stable / unstable, and for continuous loops so is an
    extra dead time DM (1 -+ 1e-4): margins from crossing frequencies, stability from
    eigenvalues or the Nyquist count."""
    m = analysis.loop_analysis(plant, form, delay=tau)
    assert m.stable
    for eps, stable in ((-1e-4, True), (1e-4, False)):
        assert analysis.closed_loop_stable(_scaled(plant, m.gain_margin * (1 + eps)), form,
                                           delay=tau) == stable
        if form.ts is None:
            assert analysis.closed_loop_stable(plant, form,
                                               delay=tau + m.delay_margin * (1 + eps)) == stable


@pytest.mark.parametrize("omega_cl, k_eso, stable", [
    (1.0, 8.0, True), (2.0, 4.0, True), (1.5, 8.0, False), (2.0, 8.0, False)])
def test_delayed_discrete_loop_agrees_with_long_simulation(omega_cl, k_eso, stable):
    """GP1 at ts = 1 ms: a 200-sample dead time, where python-control's polynomial algebra
    puts closed-loop poles at |z| = 3 even for the stable loops."""
    ts = 1e-3
    ctrl = OutputADRC(1, 1.0, omega_cl, k_eso, ts)
    assert analysis.closed_loop_stable(paper_plant("GP1", ts), ctrl) == stable
    traj = simulate(ctrl, paper_plant("GP1", ts), Scenario(FilteredStep(1.0, 0.1, 2), 40.0))
    late = np.abs(traj.e[traj.t > 30.0])
    if stable:
        assert late.max() < 1e-3
    else:
        assert late.max() > 100.0


def test_continuous_delayed_stability_agrees_with_fast_sampling():
    """GP1 with its 0.2 s dead time over a tuning grid: the Nyquist count of the continuous
    loop and the eigenvalues of the discrete loop at ts = 2 ms (100 delay states), away from
    the border (where the two loops may legitimately differ)."""
    checked = 0
    for omega_cl in (0.5, 1.0, 1.5, 2.5, 4.5):
        for k_eso in (2.0, 4.0, 8.0, 16.0):
            form = transfer.operator_form(1, 1.0, omega_cl, k_eso)
            margin = analysis.loop_analysis(GP1, form).delay_margin  # delay-free loop
            if abs(margin - 0.2) < 0.03:
                continue
            discrete = transfer.operator_form(1, 1.0, omega_cl, k_eso, ts=2e-3)
            assert analysis.closed_loop_stable(GP1, form, delay=0.2) == (margin > 0.2)
            assert analysis.closed_loop_stable(GP1, discrete, delay=0.2) == (margin > 0.2)
            checked += 1
    assert checked >= 15


# (plant, delay, controller, stable) of discrete loops; stable as loop_analysis finds it (the
# GP1 flags are those of test_delayed_discrete_loop_agrees_with_long_simulation)
SAMPLED_LOOPS = [
    # GP1 with its 0.2 s dead time from the plant object (200 delay samples)
    (paper_plant("GP1", 1e-3), None, OutputADRC(1, 1.0, 1.0, 8.0, 1e-3), True),
    (paper_plant("GP1", 1e-3), None, OutputADRC(1, 1.0, 0.5, 4.0, 1e-3), True),
    (paper_plant("GP1", 1e-3), None, OutputADRC(1, 1.0, 1.5, 8.0, 1e-3), False),
    (paper_plant("GP1", 1e-3), None, ErrorADRC(1, 1.0, 2.0, 8.0, 1e-3), False),
    (GP2, None, OutputADRC(2, 1.0, 3.0, 8.0, 1e-3), True),
    (GP2, None, OutputADRC(2, 1.0, 9.0, 8.0, 1e-3), True),
    (GP2, None, OutputADRC(2, 0.2, 10.0, 2.0, 1e-3), False),
    (GP2, None, OutputADRC(2, 0.05, 3.0, 8.0, 1e-3), False),
    (GP2, 0.05, OutputADRC(2, 1.0, 3.0, 8.0, 1e-2, observer="predictive"), True),
    (GP2, 0.05, ErrorADRC(2, 1.0, 6.0, 8.0, 1e-2), False),
    # G_FB itself unstable (P = 1): the encirclement count alone would find the loop stable
    (GP2, None, OutputADRC(2, 1.0, 60.0, 8.0, 2e-2), False),
    # GP3's poles at +-j lie on the Nyquist contour: eigenvalues (the count alone finds the
    # unstable b0 = 0.2 loop stable); the last one also with an unstable G_FB
    (GP3, None, OutputADRC(3, 1.0, 2.5, 5.0, 1e-3), True),
    (GP3, None, OutputADRC(3, 0.2, 10.0, 2.0, 1e-3), False),
    (GP3, None, OutputADRC(3, 1.0, 30.0, 26.0, 1e-2), True),
]


def _assert_sampled_margins_agree(plant, delay, ctrl, stable):
    m = analysis.loop_analysis(plant, ctrl, delay=delay)
    assert m.stable == stable  # premise: the cases hold stable and unstable loops
    w = analysis.nyquist_grid(plant, ctrl.ts, delay=delay)
    pm, flag = analysis.sampled_margins(plant, ctrl, w, delay=delay)
    assert flag == stable
    assert pm == pytest.approx(m.phase_margin_deg, abs=0.01)


@pytest.mark.parametrize("plant, delay, ctrl, stable", SAMPLED_LOOPS)
def test_sampled_margins_agree_with_loop_analysis(plant, delay, ctrl, stable):
    """Interpolated PM and Nyquist count (or eigenvalues) against root-refined crossovers and
    closed-loop eigenvalues."""
    _assert_sampled_margins_agree(plant, delay, ctrl, stable)


@pytest.mark.parametrize("b0_factor, omega_cl, k_eso, stable", [(0.18, 3.7, 2.0, True),
                                                                (0.1, 6.0, 3.0, False)])
def test_sampled_margins_on_a_mujoco_linear_model(b0_factor, omega_cl, k_eso, stable):
    """Two-mass system, load angle: a pole at s = 0 and a lightly damped resonance."""
    plant = MujocoPlant("two_mass", output="load_angle")
    ctrl = OutputADRC(2, b0_factor * plant.nominal_b0, omega_cl, k_eso, plant.ts)
    _assert_sampled_margins_agree(plant, None, ctrl, stable)


def test_nyquist_grid_ends_at_nyquist_and_resolves_the_dead_time():
    ts, tau = 1e-2, 0.3
    w = analysis.nyquist_grid(GP1, ts, 200, delay=tau, w_min=1e-2)
    assert w[0] == 1e-2
    assert w[-1] == pytest.approx(math.pi / ts, rel=1e-15)
    assert np.all(np.diff(w) > 0)
    assert np.max(np.diff(w)) * tau <= 0.2 * (1 + 1e-12)  # rad of exp(-j w tau) per step
    assert analysis.nyquist_grid(GP1, ts, 200).size == 200  # no dead time: log part only
    np.testing.assert_array_equal(analysis.nyquist_grid(paper_plant("GP1", ts), ts),
                                  analysis.nyquist_grid(GP1, ts, delay=0.2))


def _python_control_loop(plant, form):
    """fb, pf (summed over the derivative channels as (jw)^j) and plant from python-control."""
    t = transfer.transfer_functions(form.order, form.b0, form.omega_cl, form.k_eso,
                                    ref_derivatives=form.ref_derivatives,
                                    structure=form.structure, ts=form.ts, observer=form.observer)
    if form.ts is None:
        return t.fb, t.pf, plant, 1j * W
    z = np.exp(1j * W * form.ts)
    pf = sum(t.pf[0, j](z) * (1j * W) ** j for j in range(form.ref_derivatives + 1))
    return t.fb, pf, control.c2d(plant, form.ts, "zoh"), z


@pytest.mark.parametrize("ts, observer", [(None, "current"), (1e-2, "current"),
                                          (1e-2, "predictive")])
@pytest.mark.parametrize("structure, m", [("output", 0), ("output", 2), ("error", 0)])
def test_closed_loop_responses_against_python_control(structure, m, ts, observer):
    form = transfer.operator_form(2, 1.0, 3.0, 8.0, ref_derivatives=m, structure=structure,
                                  ts=ts, observer=observer)
    fb, pf, plant, x = _python_control_loop(GP2, form)
    pf = pf(x) if callable(pf) else pf
    tau = 0.03
    delay = np.exp(-1j * W * tau)
    P, C = plant(x) * delay, fb(x)
    np.testing.assert_allclose(analysis.open_loop(GP2, form, W, delay=tau), C * P, rtol=1e-9)
    np.testing.assert_allclose(analysis.g_yd(GP2, form, W, delay=tau), P / (1 + C * P),
                               rtol=1e-9)
    np.testing.assert_allclose(analysis.g_un(GP2, form, W, delay=tau), -C / (1 + C * P),
                               rtol=1e-9)
    np.testing.assert_allclose(analysis.g_er(GP2, form, W, delay=tau),
                               1 - pf * C * P / (1 + C * P), rtol=1e-8, atol=1e-12)
    # delay-free: python-control's own closed-loop algebra
    if ts is None:
        np.testing.assert_allclose(analysis.g_yd(GP2, form, W, delay=0.0),
                                   control.feedback(GP2, fb)(x), rtol=1e-9)
        np.testing.assert_allclose(analysis.g_un(GP2, form, W, delay=0.0),
                                   -control.feedback(fb, GP2)(x), rtol=1e-9)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_nominal_plant_tracking_error(n):
    """On 1/s^n (b = b0): case B has no tracking error, case A has 1 - w^n / (s + w)^n."""
    w = 3.0
    plant = control.tf([1.0], [1.0] + [0.0] * n)
    case_b = transfer.operator_form(n, 1.0, w, 8.0, ref_derivatives=n)
    case_a = transfer.operator_form(n, 1.0, w, 8.0)
    np.testing.assert_allclose(analysis.g_er(plant, case_b, W), 0.0, atol=1e-10)
    np.testing.assert_allclose(analysis.g_er(plant, case_a, W), 1 - w**n / (1j * W + w) ** n,
                               rtol=1e-9, atol=1e-12)


def test_frequency_response_with_dead_time():
    g = control.tf([2.0], [1.0, 3.0])
    np.testing.assert_allclose(analysis.frequency_response(g, W, delay=0.2),
                               2.0 / (1j * W + 3.0) * np.exp(-0.2j * W), rtol=1e-13)
    gd = control.tf([0.5], [1.0, -0.5], 0.1)
    z = np.exp(1j * W * 0.1)
    np.testing.assert_allclose(analysis.frequency_response(control.ss(gd), W, delay=0.3),
                               0.5 / (z - 0.5) * z**-3, rtol=1e-12)


def test_plant_objects_and_controllers_are_accepted():
    ts = 1e-2
    ctrl = OutputADRC(1, 1.0, 1.0, 8.0, ts)
    by_object = analysis.loop_analysis(paper_plant("GP1", ts), ctrl)
    by_model = analysis.loop_analysis(GP1, transfer.operator_form(1, 1.0, 1.0, 8.0, ts=ts),
                                      delay=0.2)
    assert by_object == by_model


@pytest.mark.parametrize("call, match", [
    (lambda: analysis.loop_analysis(GP1, transfer.operator_form(1, 1, 1, 8, ts=0.03),
                                    delay=0.2), "whole number"),
    (lambda: analysis.loop_analysis(control.c2d(GP1, 0.1), transfer.operator_form(1, 1, 1, 8)),
     "plant"),
    (lambda: analysis.closed_loop_stable(GP1, transfer.operator_form(1, 1, 1, 8), delay=-1.0),
     "delay"),
    (lambda: analysis.g_er(GP1, object(), W), "controller"),
    (lambda: analysis.frequency_response(control.tf([[[1]], [[1]]], [[[1, 1]], [[1, 2]]]), W),
     "SISO"),
    (lambda: analysis.sampled_margins(GP2, OutputADRC(2, 1, 3, 8, 1e-2), W), "Nyquist"),
    (lambda: analysis.sampled_margins(GP2, transfer.operator_form(2, 1, 3, 8), W), "discrete"),
    (lambda: analysis.nyquist_grid(GP1, -1.0), "ts"),
    (lambda: analysis.nyquist_grid(GP1, 1e-3, 1), "points"),
    (lambda: analysis.nyquist_grid(GP1, 1e-3, w_min=1e4), "w_min"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_negative_real_crossings_of_an_integrator_behind_a_dead_time():
    """``L = e^(-j w tau) / (j w)``: its phase ``-pi/2 - w tau`` passes ``-pi (2k+1)`` at
    ``w_k = (pi/2 + 2 pi k) / tau``, where ``L = -1 / w_k`` (derived by hand); the routine
    finds every one of them (30 on the grid), refined to 1e-12."""
    from adrc_mj.linear import nyquist

    tau = 0.2
    def response(w):
        return np.exp(-1j * w * tau) / (1j * w)

    w = np.linspace(0.1, 950.0, 20000)
    w_c, re_c = nyquist.negative_real_crossings(response, w, response(w))
    want = (math.pi / 2 + 2 * math.pi * np.arange(31)) / tau
    want = want[want < w[-1]]
    np.testing.assert_allclose(w_c, want, rtol=1e-12)
    np.testing.assert_allclose(re_c, -1.0 / want, rtol=1e-12)


def test_negative_real_crossings_skip_near_unity_and_the_nyquist_sample():
    """``K / (s (s + 1)^2)`` crosses once, at w = 1 with ``L = -K / 2`` (by hand); a skipped
    interval hides it; a discrete loop's Nyquist sample counts when negative; with
    ``near_unity`` only the crossings whose gain can be nearest 1 are refined."""
    from adrc_mj.linear import nyquist

    K = 0.8
    def response(w):
        s = 1j * np.asarray(w)
        return K / (s * (s + 1.0) ** 2)

    w = np.geomspace(0.01, 100.0, 400)
    L = response(w)
    w_c, re_c = nyquist.negative_real_crossings(response, w, L)
    np.testing.assert_allclose([w_c[0], re_c[0]], [1.0, -K / 2], rtol=1e-12)
    i = int(np.searchsorted(w, 1.0)) - 1
    skip = np.zeros(len(w) - 1, bool)
    skip[i] = True
    assert nyquist.negative_real_crossings(response, w, L, skip=skip)[0].size == 0
    ends_negative = np.append(L[:-1], -3.0 + 0j)  # as if w[-1] were pi / ts with L real there
    w_n, re_n = nyquist.negative_real_crossings(response, w, ends_negative, nyquist=True)
    assert (w_n[-1], re_n[-1]) == (w[-1], -3.0) and w_n.size == 2
    tau = 0.2  # crossings at gains 1 / w_k: only those within e^0.5 of the nearest to 1
    def delayed(w):
        return np.exp(-1j * w * tau) / (1j * w) * 8.0

    wd = np.linspace(0.1, 950.0, 20000)
    all_c = nyquist.negative_real_crossings(delayed, wd, delayed(wd))[1]
    near = nyquist.negative_real_crossings(delayed, wd, delayed(wd), near_unity=0.5)[1]
    logs = np.abs(np.log(np.abs(all_c)))
    np.testing.assert_array_equal(near, all_c[logs <= logs.min() + 0.5 + 1e-9])
    assert 0 < near.size < all_c.size


def test_design_loop_of_a_pid_and_an_adrc_against_loops_built_here():
    """DesignLoop takes a design, not its kind: a PID's G_OL equals its backward-Euler law
    ``kp + ki ts / (z - 1) + kd / (tau + ts) (z - 1) / (z - a)`` (by hand) times GP2's ZOH
    model from scipy; an ADRC's equals analysis.open_loop; at the critical gains of the
    negative-real-axis crossings the eigenvalue verdict flips (independent of the crossings)."""
    from scipy import signal

    from adrc_mj.linear import nyquist
    from adrc_mj.kernel.design import ADRCDesign, PIDDesign
    from adrc_mj.linear.design_loop import DesignLoop

    ts, plant = 0.01, paper_plant("GP2", 0.01)
    pid = PIDDesign(kp=4.0, ki=3.0, kd=1.5, ts=ts, derivative_filter_tau=0.02)
    w = np.geomspace(0.05, math.pi / ts, 300)
    z = np.exp(1j * w * ts)
    tau, a = 0.02, 0.02 / (0.02 + ts)
    law = 4.0 + 3.0 * ts / (z - 1) + 1.5 / (tau + ts) * (z - 1) / (z - a)
    num, den, _ = signal.cont2discrete(([1.0], [1.0, 2.0, 1.0]), ts, method="zoh")
    zoh = np.polyval(np.ravel(num), z) / np.polyval(den, z)
    loop = DesignLoop(plant, pid)
    np.testing.assert_allclose(loop.response(w), law * zoh, rtol=1e-9)
    adrc = ADRCDesign(2, 1.0, 3.0, 8.0, ts)
    np.testing.assert_array_equal(DesignLoop(plant, adrc).response(w),
                                  analysis.open_loop(plant, adrc, w))
    for d in (pid, adrc):
        loop = DesignLoop(plant, d)
        grid = analysis.nyquist_grid(plant, ts, 4000, w_min=1e-4)
        _, re_c = nyquist.negative_real_crossings(loop.response, grid, loop.response(grid),
                                                  nyquist=True)
        k_c = np.sort(-1.0 / re_c)
        hi = k_c[k_c > 1].min()
        assert loop.stable(1.0) and loop.stable(hi * 0.999) and not loop.stable(hi * 1.001)
    with pytest.raises(ValueError, match="discrete"):
        DesignLoop(plant, ADRCDesign(2, 1.0, 3.0, 8.0, None))


def test_has_exact_loop_is_true_exactly_where_loop_analysis_applies():
    """An ADRC design, its controller and its operator form have the exact loop of
    eqn:Open_loop_tf; a PID design and its controller have none (loop_analysis refuses them)."""
    from adrc_mj.kernel.design import ADRCDesign, PIDDesign

    adrc = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)
    pid = PIDDesign(2.0, 1.0, 0.1, 1e-3, 0.01)
    plant = paper_plant("GP2", ts=1e-3)
    for item in (adrc, adrc.controller(), transfer.operator_form_of(adrc)):
        assert analysis.has_exact_loop(item)
    for item in (pid, pid.controller(), object()):
        assert not analysis.has_exact_loop(item)
        with pytest.raises(ValueError, match="controller must be an OperatorForm"):
            analysis.loop_analysis(plant, item)
