"""Transfer functions against the paper's Tables 2-3 (derived independently with sympy), the
impulse responses of the state-space controllers, and the structural facts of sect. 3."""

import math

import control
import numpy as np
import pytest
import scipy.signal
import sympy as sp

from adrc_mj import ErrorADRC, OutputADRC
from adrc_mj.linear import transfer
from adrc_mj.kernel import tuning

# Test points in s, away from the zeros of G_FB, where evaluating a polynomial amplifies the
# rounding of its coefficients.
S_TEST = np.array([0.05j, 0.7j, 3.0j, 25.0j, 400.0j, 2.0 + 1.0j])


# --- continuous: the paper's derivation in sympy --------------------------------------------


def _sympy_adrc(n):
    """G_FB (eqn:Feedback_TF) and G_PF (eqn:PreFilter_TF_with_ref_derivatives, m derivatives)
    from the symbolic adj/det of s I - A_CL (eqn:ADRC_CT_TF_Transfer_ACL)."""
    s, b0 = sp.symbols("s b0")
    k = sp.symbols(f"k1:{n + 1}")
    l = sp.symbols(f"l1:{n + 2}")
    A = sp.zeros(n + 1)
    for i in range(n):
        A[i, i + 1] = 1
    b = sp.zeros(n + 1, 1)
    b[n - 1] = b0
    c = sp.zeros(1, n + 1)
    c[0] = 1
    lv = sp.Matrix(l)
    g = sp.Matrix([*k, 1]).T
    A_cl = A - lv * c - b * g / b0
    M = s * sp.eye(n + 1) - A_cl
    adj, det = M.adjugate(), sp.expand(M.det())
    fb = sp.cancel((g * adj * lv)[0] / (b0 * det))
    bar = sp.cancel((det - (g * adj * b)[0] / b0) / (g * adj * lv)[0])
    kr = [*k[1:], 1]

    def pf(m):
        return sp.cancel((k[0] + sum(kr[j] * s ** (j + 1) for j in range(m))) * bar)

    return (s, b0, k, l), fb, pf


def _numeric(expr, symbols, n, b0, w, k_eso):
    s, b0_, k, l = symbols
    values = dict(zip(k, tuning.controller_gains(n, w)))
    values.update(zip(l, tuning.observer_gains(n, w, k_eso)))
    values[b0_] = b0
    return sp.lambdify(s, expr.subs(values), "numpy")


def test_table_2_first_order():
    """Table 2 (n = 1). The printed G_FB denominator reads s^2 + (k1 + l2) s: a typo. The
    derivation gives s^2 + (k1 + l1) s; we test the corrected form and that the printed one
    differs."""
    (s, b0, (k1,), (l1, l2)), fb, pf = _sympy_adrc(1)
    num_fb = (k1 * l1 + l2) * s + k1 * l2
    assert sp.cancel(fb - num_fb / (b0 * (s**2 + (k1 + l1) * s))) == 0
    assert sp.cancel(fb - num_fb / (b0 * (s**2 + (k1 + l2) * s))) != 0  # as printed
    assert sp.cancel(pf(0) - k1 * (s**2 + l1 * s + l2) / num_fb) == 0  # case A
    assert sp.cancel(pf(1) - (k1 + s) * (s**2 + l1 * s + l2) / num_fb) == 0  # case B


def test_table_3_second_order():
    """Table 3 (n = 2), as printed."""
    (s, b0, (k1, k2), (l1, l2, l3)), fb, pf = _sympy_adrc(2)
    num_fb = (k1 * l1 + k2 * l2 + l3) * s**2 + (k1 * l2 + k2 * l3) * s + k1 * l3
    den_fb = s**3 + (k2 + l1) * s**2 + (l2 + k1 + l1 * k2) * s
    obs = s**3 + l1 * s**2 + l2 * s + l3
    assert sp.cancel(fb - num_fb / (b0 * den_fb)) == 0
    assert sp.cancel(pf(0) - k1 * obs / num_fb) == 0
    assert sp.cancel(pf(2) - (s**2 + k2 * s + k1) * obs / num_fb) == 0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_continuous_tfs_equal_the_sympy_derivation(n):
    symbols, fb, pf = _sympy_adrc(n)
    b0, w, k_eso = 1.7, 3.0, 8.0
    fb_ref = _numeric(fb, symbols, n, b0, w, k_eso)(S_TEST)
    for m in range(n + 1):
        tfs = transfer.transfer_functions(n, b0, w, k_eso, ref_derivatives=m)
        np.testing.assert_allclose(tfs.fb(S_TEST), fb_ref, rtol=1e-11)
        pf_ref = _numeric(pf(m), symbols, n, b0, w, k_eso)(S_TEST)
        np.testing.assert_allclose(tfs.pf(S_TEST), pf_ref, rtol=1e-11)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_continuous_split_and_realizability(n):
    """eqn:ADRC_CT_TF_Representation_feedforward_realizable equals eqn:ADRC_CT_TF_Representation;
    G~PF and G_FF are proper; G_FF is the n-th order high-pass s^n / ... (integrator
    cancelled); G_PF is improper (degree n + 1 + m over n); G_FB strictly proper, one
    integrator."""
    for m in range(n + 1):
        t = transfer.transfer_functions(n, 2.0, 3.0, 8.0, ref_derivatives=m)
        lhs = t.fb(S_TEST) * t.r(S_TEST) * t.pf_tilde(S_TEST) + t.r(S_TEST) * t.ff(S_TEST)
        np.testing.assert_allclose(lhs, t.fb(S_TEST) * t.pf(S_TEST), rtol=1e-11)
        assert _degrees(t.pf) == (n + 1 + m, n)
        assert _degrees(t.r) == (m, 0)
    assert _degrees(t.fb) == (n, n + 1) and t.fb.den[0][0][-1] == 0.0
    assert _degrees(t.pf_tilde) == (n, n)
    num, den = _degrees(t.ff)
    assert num == den == n and np.allclose(t.ff.num[0][0][1:], 0.0, atol=0.0)
    assert t.ff.den[0][0][-1] != 0.0  # no integrator left


def _degrees(tf):
    return (len(np.trim_zeros(tf.num[0][0], "f")) - 1, len(np.trim_zeros(tf.den[0][0], "f")) - 1)


@pytest.mark.parametrize("ts", [None, 1e-2, 1e-3])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_feedback_identical_for_both_structures(n, observer, ts):
    """Sect. 3.1 (and its discrete-time remark): eADRC is oADRC with G_PF = 1."""
    out = transfer.transfer_functions(n, 1.5, 3.0, 8.0, ts=ts, observer=observer)
    err = transfer.transfer_functions(n, 1.5, 3.0, 8.0, structure="error", ts=ts,
                                      observer=observer)
    x = S_TEST if ts is None else np.exp(S_TEST * ts)
    np.testing.assert_allclose(err.fb(x), out.fb(x), rtol=1e-9)
    np.testing.assert_allclose(err.pf(x), 1.0)
    assert err.pf_tilde is err.ff is err.r is err.pf_bar is None


@pytest.mark.parametrize("n", [1, 2, 3])
def test_nominal_plant_tracking(n):
    """On 1/s^n (b = b0): case B tracks with T(s) = 1 exactly, case A with
    w^n / (s + w)^n."""
    w = 3.0
    plant = control.tf([1.0], [1.0] + [0.0] * n)
    for m, expected in ((n, np.ones_like(S_TEST)), (0, w**n / (S_TEST + w) ** n)):
        t = transfer.transfer_functions(n, 1.0, w, 8.0, ref_derivatives=m)
        L = t.fb(S_TEST) * plant(S_TEST)
        np.testing.assert_allclose(t.pf(S_TEST) * L / (1 + L), expected, rtol=1e-11)


# --- discrete: the transfer functions against the state-space controllers --------------------


N_IMPULSE = 400


def _impulse(n_samples, *tfs):
    """Impulse response of proper discrete SISO TransferFunctions in cascade, by scipy's
    lfilter, one filter after the other (polynomial products with nearly cancelling
    pole-zero pairs near z = 1 would lose digits)."""
    x = np.zeros(n_samples)
    x[0] = 1.0
    for tf in tfs:
        num, den = np.trim_zeros(tf.num[0][0], "f"), np.trim_zeros(tf.den[0][0], "f")
        assert len(num) <= len(den), "improper"
        x = scipy.signal.lfilter(np.concatenate([np.zeros(len(den) - len(num)), num]), den, x)
    return x


def _controller_impulse(ctrl, n_samples, channel):
    """u of a controller fed a unit pulse at k = 0 on ``channel`` ('y', 'r', or j >= 1 for the
    reference derivative r^(j)), all other inputs 0."""
    ctrl.reset(0.0)
    m = ctrl.ref_derivatives
    u = []
    for k in range(n_samples):
        pulse = 1.0 if k == 0 else 0.0
        rd = [pulse if channel == j + 1 else 0.0 for j in range(m)]
        u.append(ctrl.step(pulse if channel == "r" else 0.0, pulse if channel == "y" else 0.0,
                           rd))
    return np.array(u)


def _assert_impulse(ctrl, channel, expected):
    got = _controller_impulse(ctrl, len(expected), channel)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_discrete_tfs_are_impulse_responses_of_output_adrc(n, observer):
    ts = 1e-2
    for m in range(n + 1):
        ctrl = OutputADRC(n, 1.5, 3.0, 8.0, ts, ref_derivatives=m, observer=observer)
        t = transfer.transfer_functions_of(ctrl.design)
        _assert_impulse(ctrl, "y", -_impulse(N_IMPULSE, t.fb))
        for j in range(m + 1):  # channel of r^(j)
            if observer == "current":  # G_FB times column j of G_PF
                expected = _impulse(N_IMPULSE, t.pf[0, j], t.fb)
            else:  # G_PF improper: the split k_(j+1) (G_FB G~PF + G_FF)
                expected = t.r[0, j].num[0][0][0] * (_impulse(N_IMPULSE, t.pf_tilde, t.fb)
                                                      + _impulse(N_IMPULSE, t.ff))
            _assert_impulse(ctrl, "r" if j == 0 else j, expected)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_discrete_split_equals_prefilter_form(n):
    """G_FB G_PF = G_FB G_R G~PF + G_R G_FF in z (predictive observer)."""
    t = transfer.transfer_functions(n, 1.5, 3.0, 8.0, ref_derivatives=n, ts=1e-2,
                                    observer="predictive")
    z = np.exp(S_TEST * 1e-2)
    for j in range(n + 1):
        k = t.r[0, j](z)
        # rtol: polynomials in z lose digits near z = 1 (w ts = 5e-4 here); not the split
        np.testing.assert_allclose(t.fb(z) * t.pf[0, j](z),
                                   k * (t.fb(z) * t.pf_tilde(z) + t.ff(z)), rtol=1e-9)


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_discrete_tfs_are_impulse_responses_of_error_adrc(n, observer):
    ctrl = ErrorADRC(n, 1.5, 3.0, 8.0, 1e-2, observer=observer)
    h = _impulse(N_IMPULSE, transfer.transfer_functions_of(ctrl.design).fb)
    _assert_impulse(ctrl, "r", h)
    _assert_impulse(ctrl, "y", -h)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_discrete_properness(n):
    """Current observer: G_FB biproper (y[k] acts on u[k]), G_PF proper, no split. Predictive:
    G_FB strictly proper, G_PF improper, split into proper G~PF and G_FF with G_FF(1) = 0 and
    no pole at z = 1."""
    ts = 1e-2
    cur = transfer.transfer_functions(n, 1.0, 3.0, 8.0, ts=ts, observer="current")
    assert _degrees(cur.fb) == (n + 1, n + 1) and cur.pf_tilde is None and cur.ff is None
    num, den = _degrees(cur.pf)
    assert num == den == n + 1
    pre = transfer.transfer_functions(n, 1.0, 3.0, 8.0, ts=ts, observer="predictive")
    assert _degrees(pre.fb) == (n, n + 1)
    assert _degrees(pre.pf) == (n + 1, n)
    assert _degrees(pre.pf_tilde) == (n, n) and _degrees(pre.ff) == (n, n)
    assert abs(pre.ff(1.0)) < 1e-12
    assert np.all(np.abs(np.roots(pre.ff.den[0][0]) - 1.0) > 1e-3)


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_discrete_prefilter_zeros_are_the_observer_poles(n, observer):
    """The numerator of G_BAR_PF is (z - z_eso)^(n+1) (as (s + k_eso w)^(n+1) in s, Tables 2
    and 3): checked on the coefficients, as a repeated root is ill-conditioned."""
    ts, w, k_eso = 1e-2, 3.0, 8.0
    t = transfer.transfer_functions(n, 1.0, w, k_eso, ts=ts, observer=observer)
    z0 = math.exp(-k_eso * w * ts)
    num = t.pf_bar.num[0][0] / t.pf_bar.num[0][0][0]
    expected = [math.comb(n + 1, i) * (-z0) ** i for i in range(n + 2)]
    np.testing.assert_allclose(num, expected, rtol=0, atol=1e-9)


def test_delta_to_z():
    """1 / (delta + a) with delta = (z - 1)/ts is ts / (z - 1 + a ts)."""
    ts, a = 0.1, 3.0
    num, den = transfer.delta_to_z([1.0], [1.0, a], ts)
    np.testing.assert_allclose(num, [0.0, ts])
    np.testing.assert_allclose(den, [1.0, a * ts - 1.0])


def test_a_controllers_design_gives_the_functions_transfer_functions():
    ctrl = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=1, observer="predictive")
    a, b = transfer.transfer_functions_of(ctrl.design), transfer.transfer_functions(
        2, 1.0, 3.0, 8.0, ref_derivatives=1, ts=1e-3, observer="predictive")
    z = np.exp(S_TEST * 1e-3)
    for field in ("fb", "pf_tilde", "ff", "pf_bar"):
        np.testing.assert_array_equal(getattr(a, field)(z), getattr(b, field)(z))


@pytest.mark.parametrize("kwargs, match", [
    (dict(structure="state"), "structure"), (dict(structure="error", ref_derivatives=1),
                                             "ref_derivatives"),
    (dict(ref_derivatives=3), "ref_derivatives"), (dict(observer="kalman"), "observer"),
    (dict(ts=0.0), "ts"), (dict(b0=0.0), "b0"), (dict(order=0), "order"),
    (dict(k_eso=-1.0), "k_eso"),
])
def test_bad_input(kwargs, match):
    args = dict(order=2, b0=1.0, omega_cl=3.0, k_eso=8.0) | kwargs
    with pytest.raises(ValueError, match=match):
        transfer.transfer_functions(**args)
