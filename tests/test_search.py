"""The tuning assistant's global search (adrc_mj.linear.search via adrc_mj.linear.assistant.tune) against an
independent brute force written here: the discrete loop built from the paper's equations in z
(closed-form observer gains of orders 1 and 2, the ZOH plant from ``control.c2d``), margins by
a dense Nyquist scan, stability from the closed-loop eigenvalues, the noise by the trapezoidal
rule, on a lattice finer than the assistant's (k_eso steps of 0.1, omega_cl ratios of 1.01)
with every feasible run's upper edge bisected."""

import math

import control
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from adrc_mj.linear.assistant import DEFAULT_TARGETS, ENCODER, tune
from adrc_mj.studies.registry import MODELS

TS = 1e-3
SIGMA = math.hypot(ENCODER.noise_std, ENCODER.resolution / math.sqrt(12))


def observer_gains(order, w_o):
    """Current-observer gains placing the ESO poles at z = exp(-w_o ts) (closed forms)."""
    z = np.exp(-w_o * TS)
    if order == 1:
        return np.stack([1 - z**2, (1 - z) ** 2 / TS], axis=-1)
    return np.stack([1 - z**3, 1.5 * (1 - z) ** 2 * (1 + z) / TS, (1 - z) ** 3 / TS**2], axis=-1)


class BruteLoop:
    """The ADRC loop of one plant for arrays of tunings, from the state equations in z."""

    def __init__(self, G, order):
        self.order, self.G = order, G
        d = control.c2d(control.ss(G), TS, "zoh")
        self.Ap, self.Bp, self.Cp = (np.asarray(m, float) for m in (d.A, d.B, d.C))
        w_log = np.geomspace(1e-3, math.pi / TS, 700)
        poles = control.poles(G)
        res = [np.abs(p) * np.linspace(0.7, 1.3, 150) for p in poles if p.imag > 0]
        self.w = np.unique(np.concatenate([w_log, *res, np.linspace(1, math.pi / TS, 400)]))
        self.w = self.w[self.w <= math.pi / TS]
        self.z = np.exp(1j * self.w * TS)
        self.P = np.asarray(d(self.z, warn_infinite=False)).ravel()

    def matrices(self, omega, k):
        n, m = self.order, self.order + 1
        w_o = k * omega
        num, den = np.polyval(self.G.num[0][0], 1j * w_o), np.polyval(self.G.den[0][0], 1j * w_o)
        b0 = np.abs(num / den) * w_o**n
        Ad = np.array([[TS ** (j - i) / math.factorial(j - i) if j >= i else 0.0
                        for j in range(m)] for i in range(m)])
        Bd1 = np.array([TS ** (n - i) / math.factorial(n - i) if i < n else 0.0
                        for i in range(m)])
        g = np.stack([math.comb(n, j) * omega ** (n - j) for j in range(n)]
                     + [np.ones_like(omega)], axis=-1)
        l = observer_gains(n, w_o)
        c = np.eye(m)[0]
        M = Ad[None] - Bd1[None, :, None] * g[:, None, :]  # Ad - Bd g^T / b0 with Bd = b0 Bd1
        I_lc = np.eye(m)[None] - l[:, :, None] * c[None, None, :]
        A_c = M @ I_lc
        B_c = (M @ l[:, :, None])[:, :, 0]
        C_c = -(g[:, None, :] @ I_lc)[:, 0, :] / b0[:, None]
        D_c = -np.sum(g * l, axis=1) / b0
        return A_c, B_c, C_c, D_c

    def evaluate(self, omega, k):
        """(stable, phase margin deg, gain margin dB, u noise std V) of each tuning."""
        A_c, B_c, C_c, D_c = self.matrices(omega, k)
        m = A_c.shape[1]
        # G_FB = -(C_c adj(zI - A_c) B_c / det(zI - A_c) + D_c), both polynomials in z by the
        # Faddeev-LeVerrier recursion on the unscaled matrices in z
        den = np.ones((omega.size, m + 1))
        num = np.zeros((omega.size, m))
        B = np.broadcast_to(np.eye(m), A_c.shape)
        for i in range(1, m + 1):
            num[:, i - 1] = np.einsum("ci,cij,cj->c", C_c, B, B_c)
            AB = A_c @ B
            den[:, i] = -np.trace(AB, axis1=1, axis2=2) / i
            B = AB + den[:, i, None, None] * np.eye(m)
        zp = self.z[None, :] ** np.arange(m, -1, -1)[:, None]
        fb = -((num @ zp[1:]) / (den @ zp) + D_c[:, None])
        L = fb * self.P
        stable = self.stable(A_c, B_c, C_c, D_c)
        g_un = np.abs(fb / (1 + L)) ** 2
        noise = SIGMA * np.sqrt(TS / math.pi * np.trapezoid(g_un, self.w, axis=1))
        return stable, self.phase_margin(L), self.gain_margin_db(L), noise

    def stable(self, A_c, B_c, C_c, D_c):
        Ap, Bp, Cp = self.Ap, self.Bp, self.Cp  # u = D_c y + C_c x_c, y = Cp x_p
        top = Ap[None] + Bp[None] * D_c[:, None, None] * Cp[None]
        A = np.concatenate([np.concatenate([top, Bp[None] * C_c[:, None, :]], axis=2),
                            np.concatenate([B_c[:, :, None] * Cp[None], A_c], axis=2)], axis=1)
        return np.max(np.abs(np.linalg.eigvals(A)), axis=1) < 1.0

    def phase_margin(self, L):
        """Smallest |phase margin| over the crossings of |L| = 1 (linear interpolation)."""
        mag = np.abs(L)
        c, i = np.nonzero((mag[:, :-1] - 1) * (mag[:, 1:] - 1) < 0)
        f = (1 - mag[c, i]) / (mag[c, i + 1] - mag[c, i])
        ph = np.angle(L[c, i]) + f * np.angle(L[c, i + 1] / L[c, i])
        value = np.degrees(ph) % 360.0 - 180.0
        pm = np.full(L.shape[0], np.inf)
        for row, v in zip(c, value):
            pm[row] = v if abs(v) < abs(pm[row]) else pm[row]
        return pm

    def gain_margin_db(self, L):
        """|gain margin| (dB) at the negative-real-axis crossing nearest gain 1."""
        re, im = L.real, L.imag
        c, i = np.nonzero(im[:, :-1] * im[:, 1:] < 0)
        x = re[c, i] - im[c, i] * (re[c, i + 1] - re[c, i]) / (im[c, i + 1] - im[c, i])
        keep = x < 0
        db = np.abs(20 * np.log10(np.abs(np.concatenate([x[keep], re[:, -1]]))))
        rows = np.concatenate([c[keep], np.arange(L.shape[0])])
        db[np.concatenate([np.zeros(keep.sum(), bool), re[:, -1] >= 0])] = np.inf
        out = np.full(L.shape[0], np.inf)
        np.minimum.at(out, rows, db)
        return out

    def feasible(self, omega, k):
        t = DEFAULT_TARGETS
        ok = np.zeros(omega.size, bool)
        for s in range(0, omega.size, 200):
            st, pm, gm, noise = self.evaluate(omega[s:s + 200], k[s:s + 200])
            ok[s:s + 200] = (st & (pm >= t.phase_margin_deg) & (gm >= t.gain_margin_db)
                             & (noise <= t.u_noise_std))
        return ok


def brute_force(loop, omega_from):
    """Highest feasible omega_cl over k_eso in [2, 10] (steps of 0.1) and omega_cl from
    ``omega_from`` up to k_eso omega_cl ts = 2 (ratios of 1.01), edges bisected to 0.02 %.
    (Tunings below ``omega_from`` cannot hold the maximum once one above it is feasible, which
    the test asserts independently.)"""
    ks = np.round(np.arange(2.0, 10.0 + 1e-9, 0.1), 10)
    best = (0.0, None)
    for k in ks:
        omega = np.exp(np.arange(math.log(omega_from), math.log(2 / (TS * k)), math.log(1.01)))
        ok = loop.feasible(omega, np.full(omega.size, k))
        if not ok.any():
            continue
        i = int(np.nonzero(ok)[0].max())
        lo, hi = omega[i], omega[min(i + 1, omega.size - 1)]
        while hi / lo > 1.0002 and i + 1 < omega.size:
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if loop.feasible(np.array([mid]), np.array([k]))[0] else (lo, mid)
        best = max(best, (lo, k), key=lambda b: b[0])
    return best


@pytest.mark.parametrize("name, order", [("two_mass", 1), ("dc_motor", 2), ("GP2", 2)])
def test_tune_reaches_the_brute_force_optimum(name, order):
    plant = MODELS[name].make_plant()
    report = tune(plant, order, sensor=ENCODER)
    loop = BruteLoop(control.tf(plant.linear_model()), order)
    # the assistant's tuning is feasible by the independent routine
    assert loop.feasible(np.array([report.omega_cl]), np.array([report.k_eso]))[0]
    with threadpool_limits(1):  # small matrices: one BLAS thread
        omega, k = brute_force(loop, 0.5 * report.omega_cl)
    assert report.omega_cl == pytest.approx(omega, rel=5e-3), (name, report.k_eso, k)


def test_b0_takes_the_sign_of_the_high_frequency_gain():
    """-GP2 with b0 < 0 is the GP2 loop (both signs flip): the same tuning, b0 negated."""
    from adrc_mj.plants.lti import LTIPlant

    minus = tune(LTIPlant([-1.0], [1.0, 2.0, 1.0], ts=TS), order=2)
    plus = tune(LTIPlant([1.0], [1.0, 2.0, 1.0], ts=TS), order=2)
    assert minus.b0 == pytest.approx(-plus.b0, rel=1e-12)
    assert (minus.omega_cl, minus.k_eso) == pytest.approx((plus.omega_cl, plus.k_eso))


def test_lattice_stability_with_dead_time_matches_the_eigenvalues():
    """GP1 (200 samples of dead time): the lattice's Nyquist verdict (exact exp(-j w tau),
    no delay states) against the eigenvalues of the loop with 200 delay states built here."""
    from adrc_mj.linear.loopscreen import Lattice
    from adrc_mj.simulation.signals import SensorModel

    plant = MODELS["GP1"].make_plant()
    G = control.tf(plant.linear_model())
    lattice = Lattice(plant, SensorModel(), TS, "current", 1e-5)
    rng = np.random.default_rng(1)
    k = rng.uniform(2, 10, 12)
    omega = np.exp(rng.uniform(math.log(0.3), math.log(30.0), 12)) / k * 4
    ev = lattice.evaluate(1, omega, k)
    loop = BruteLoop(G, 1)
    A_c, B_c, C_c, D_c = loop.matrices(omega, k)
    N = 200
    chain = control.ss(np.eye(N, k=-1), np.eye(N, 1), np.eye(1, N, N - 1), 0.0, TS)
    P = chain * control.c2d(control.ss(G), TS, "zoh")
    for i in range(omega.size):
        ctrl = control.ss(A_c[i], B_c[i][:, None], C_c[i][None, :], D_c[i], TS)
        closed = control.feedback(-ctrl * P, 1)
        stable = np.max(np.abs(np.linalg.eigvals(closed.A))) < 1.0
        assert ev.resolved[i] and ev.stable[i] == stable, (omega[i], k[i])
    assert 0 < ev.stable.sum() < omega.size  # both verdicts occur


def test_huge_inputs_are_named_errors_or_exact_results_without_warnings():
    import warnings

    from adrc_mj.linear.assistant import TransferFunctionPlant
    from adrc_mj.plants.lti import LTIPlant
    from adrc_mj.simulation.signals import SensorModel

    two_mass = MODELS["two_mass"].make_plant()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for sensor in (SensorModel(noise_std=1e200), SensorModel(resolution=1e300)):
            with pytest.raises(ValueError, match="binding constraint u_noise"):
                tune(two_mass, 1, sensor=sensor)
        with pytest.raises(ValueError, match="dead time must be at most 100000 periods"):
            tune(TransferFunctionPlant(control.tf([1.0], [1.0, 2.0, 1.0]), TS, delay=1e6 * TS), 2)
        # without sensor noise the loop does not depend on the plant's gain: b0 scales with it
        big = tune(LTIPlant([1e300], [1.0, 1.0], ts=TS), 1, sensor=SensorModel())
    unit = tune(LTIPlant([1.0], [1.0, 1.0], ts=TS), 1, sensor=SensorModel())
    assert (big.omega_cl, big.k_eso) == pytest.approx((unit.omega_cl, unit.k_eso), rel=1e-9)
    assert big.b0 == pytest.approx(1e300 * unit.b0, rel=1e-9)


def test_u_noise_is_capped_by_the_actuator_range():
    """With no target (or one above the cap) the std of u from the encoder stays within 10 %
    of the two-mass amplifier's half-range (1 V of 10 V), by the independent noise integral."""
    from adrc_mj.linear.assistant import Targets

    plant = MODELS["dc_motor"].make_plant()
    loop = BruteLoop(control.tf(plant.linear_model()), 2)
    for target in (None, 5.0):
        report = tune(plant, 2, Targets(u_noise_std=target))
        assert report.targets["u_noise_budget"] == pytest.approx(1.0)
        assert "10 % of the actuator's half-range 10 V" in report.targets[
            "u_noise_budget_reason"]
        noise = loop.evaluate(np.array([report.omega_cl]), np.array([report.k_eso]))[3][0]
        assert report.binding_constraint in ("u_noise", "search_range")
        assert noise <= 1.0 * 1.001 and noise == pytest.approx(report.u_noise_std, rel=1e-2)


@pytest.mark.parametrize("order", [1, 2])
def test_lattice_verdicts_on_the_two_mass_match_the_independent_loop(order):
    """Type-2 loop (the plant's integrator) with the shaft resonance: the lattice's Nyquist
    stability and margins against the eigenvalues and the dense scan of the loop built here."""
    from adrc_mj.linear.loopscreen import Lattice

    plant = MODELS["two_mass"].make_plant()
    lattice = Lattice(plant, ENCODER, TS, "current", 1e-5)
    rng = np.random.default_rng(order)
    k = rng.uniform(2, 10, 40)
    omega = np.exp(rng.uniform(math.log(0.5), math.log(60.0), 40)) / k * 5
    ev = lattice.evaluate(order, omega, k)
    stable, pm, gm_db, noise = BruteLoop(control.tf(plant.linear_model()), order).evaluate(
        omega, k)
    assert np.all(ev.resolved)
    np.testing.assert_array_equal(ev.stable, stable)
    assert 5 < stable.sum() < 35  # both verdicts occur
    np.testing.assert_allclose(ev.phase_margin_deg, pm, atol=0.3)
    np.testing.assert_allclose(np.abs(20 * np.log10(ev.gain_margin)), gm_db, atol=0.05)
    # the noise integral where it decides (a loop within the margin targets: |1 + L| stays
    # away from 0, no sharp peak between the lattice's frequencies)
    robust = stable & (pm >= 45.0) & (gm_db >= 6.0)
    assert robust.sum() >= 3
    np.testing.assert_allclose(ev.u_noise_std[robust], noise[robust], rtol=0.02)
