"""Gains against sympy's binomial expansions; the discrete ESO against scipy's ZOH."""

import math

import numpy as np
import pytest
import scipy.signal
import mpmath as mp
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from adrc_mj.kernel import tuning


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_controller_gains_are_binomial_expansion(n):
    s, w = sp.symbols("s omega_cl", positive=True)
    coeffs = sp.Poly(sp.expand((s + w) ** n), s).all_coeffs()  # s^n, k_n, ..., k_1
    expected = [float(c.subs(w, 2.7)) for c in reversed(coeffs[1:])]  # k_1..k_n
    np.testing.assert_allclose(tuning.controller_gains(n, 2.7), expected, rtol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_observer_gains_are_binomial_expansion(n):
    s, w = sp.symbols("s w", positive=True)
    coeffs = sp.Poly(sp.expand((s + w) ** (n + 1)), s).all_coeffs()  # s^(n+1), l_1..l_(n+1)
    expected = [float(c.subs(w, 8 * 2.7)) for c in coeffs[1:]]
    np.testing.assert_allclose(tuning.observer_gains(n, 2.7, 8), expected, rtol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_eso_model_is_scipy_zoh_of_integrator_chain(n):
    b0, ts = 1.7, 2e-3
    A = np.diag(np.ones(n), 1)
    b = np.zeros((n + 1, 1))
    b[n - 1] = b0
    c = np.eye(1, n + 1)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, b, c, np.zeros((1, 1))), ts, method="zoh")
    Ad_, Bd_, c_ = tuning.eso_model(n, b0, ts)
    np.testing.assert_allclose(Ad_, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Bd_, Bd[:, 0], rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(c_, c[0])


def _observer_matrix(n, w, k_eso, ts, observer):
    Ad, _, c = tuning.eso_model(n, 1.0, ts)
    L = tuning.discrete_observer_gains(n, w, k_eso, ts, observer)
    return Ad - np.outer(L, c @ Ad) if observer == "current" else Ad - np.outer(L, c)


@settings(deadline=None, max_examples=40)
@given(n=st.integers(1, 4), w=st.floats(0.5, 50.0), k_eso=st.floats(2.0, 20.0),
       ts=st.floats(1e-4, 1e-2), observer=st.sampled_from(tuning.OBSERVERS))
def test_discrete_observer_characteristic_polynomial(n, w, k_eso, ts, observer):
    # Coefficients, not eigenvalues: a pole of multiplicity n+1 is ill-conditioned.
    z0 = math.exp(-k_eso * w * ts)
    expected = [math.comb(n + 1, i) * (-z0) ** i for i in range(n + 2)]  # (z - z0)^(n+1)
    got = np.poly(_observer_matrix(n, w, k_eso, ts, observer))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_characteristic_polynomial_exact_with_sympy():
    """One case with sympy's exact characteristic polynomial of the float matrix."""
    n, w, k_eso, ts = 4, 3.0, 8.0, 1e-4
    M = sp.Matrix(_observer_matrix(n, w, k_eso, ts, "current")).applyfunc(sp.Rational)
    z = sp.symbols("z")
    got = [float(c) for c in M.charpoly(z).all_coeffs()]
    z0 = math.exp(-k_eso * w * ts)
    expected = [math.comb(n + 1, i) * (-z0) ** i for i in range(n + 2)]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)


def test_closed_forms_of_the_design_notes():
    w, k_eso, ts = 3.0, 8.0, 1e-3
    z = math.exp(-k_eso * w * ts)
    np.testing.assert_allclose(tuning.discrete_observer_gains(1, w, k_eso, ts),
                               [1 - z**2, (1 - z) ** 2 / ts], rtol=1e-12)
    np.testing.assert_allclose(tuning.discrete_observer_gains(2, w, k_eso, ts),
                               [1 - z**3, 1.5 * (1 - z) ** 2 * (1 + z) / ts, (1 - z) ** 3 / ts**2],
                               rtol=1e-10)


@pytest.mark.parametrize("call, match", [
    (lambda: tuning.controller_gains(0, 1.0), "order"),
    (lambda: tuning.controller_gains(2.5, 1.0), "order"),
    (lambda: tuning.controller_gains(2, -1.0), "omega_cl"),
    (lambda: tuning.observer_gains(2, 1.0, math.nan), "k_eso"),
    (lambda: tuning.discrete_observer_gains(2, 1.0, 5.0, 0.0), "ts"),
    (lambda: tuning.discrete_observer_gains(2, 1.0, 5.0, 1e-3, "delayed"), "observer"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def _mp_reference_gains(n, w_eso, ts, observer, dps=100):
    """Ackermann's formula on the raw ZOH matrices with ``(z - z_eso)^(n+1)`` expanded into
    coefficients, in mpmath at ``dps`` digits: the textbook formula, independent of the scaled
    product form of the code. Its cancellation costs about ``(n+1) log10(1/(w_eso ts))`` <= 42
    digits here, so more than 50 remain."""
    with mp.workdps(dps):
        ts, z0 = mp.mpf(ts), mp.exp(-mp.mpf(w_eso) * mp.mpf(ts))
        Ad = mp.matrix(n + 1, n + 1)
        for i in range(n + 1):
            for j in range(i, n + 1):
                Ad[i, j] = ts ** (j - i) / mp.factorial(j - i)
        row = mp.matrix([[1] + [0] * n])
        row = row * Ad if observer == "current" else row
        O = mp.matrix(n + 1, n + 1)
        for i in range(n + 1):
            O[i, :] = row
            row = row * Ad
        p_of_A, power = mp.zeros(n + 1, n + 1), mp.eye(n + 1)
        for k in range(n + 2):
            p_of_A += mp.binomial(n + 1, k) * (-z0) ** (n + 1 - k) * power
            power = power * Ad
        e_last = mp.matrix([0] * n + [1])
        return p_of_A * mp.lu_solve(O, e_last)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("w_ts, ts", [(1e-6, 1e-3), (1e-5, 1e-6), (1e-3, 1e-4), (0.05, 1e-2),
                                      (1.0, 0.1), (2.0, 1e-3)])
def test_discrete_observer_gains_match_mpmath(n, observer, w_ts, ts):
    got = tuning.discrete_observer_gains(n, w_ts / ts / 4.0, 4.0, ts, observer)
    expected = _mp_reference_gains(n, w_ts / ts, ts, observer)
    rel = [abs((mp.mpf(float(g)) - e) / e) for g, e in zip(got, expected)]
    assert max(rel) < 1e-9


def test_order_4_gain_regression():
    # issue: l[-1] came out as -3.33 (coefficient expansion of (z - z_eso)^5, z_eso ~ 1)
    L = tuning.discrete_observer_gains(4, 2.0, 5.0, 1e-4)
    assert abs(L[-1] - float(_mp_reference_gains(4, 10.0, 1e-4, "current")[4])) < 1e-10
    assert np.all(tuning.discrete_observer_gains(4, 2.0, 5.0, 1e-5) > 0)


@pytest.mark.parametrize("args", [(2, 1.0, 1.0, 1e-300), (2, 1e-200, 1.0, 1e-200)])
def test_observer_poles_rounding_to_one_are_refused(args):
    with pytest.raises(ValueError, match="round to 1"):
        tuning.discrete_observer_gains(*args)
