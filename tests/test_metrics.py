"""Metrics against analytic values of textbook responses."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize

from adrc_mj.simulation import metrics

DT = 1e-3
T_LAG = 0.5  # first-order time constant (s)


def make_traj(t, r, y, u=None):
    t = np.asarray(t, dtype=float)
    u = np.zeros_like(t) if u is None else np.asarray(u, dtype=float)
    return SimpleNamespace(t=t, r=np.broadcast_to(np.asarray(r, float), t.shape).copy(),
                           y=np.asarray(y, dtype=float), u=u)


def grid(t_end):
    return DT * np.arange(round(t_end / DT) + 1)


def first_order(t, t_step):
    """Unit step at t_step through 1/(T_LAG s + 1): (r, y)."""
    tau = np.maximum(t - t_step, 0.0)
    on = t >= t_step
    return on.astype(float), np.where(on, 1.0 - np.exp(-tau / T_LAG), 0.0)


def second_order(tau, zeta, wn):
    """Unit-step response of wn^2/(s^2 + 2 zeta wn s + wn^2), underdamped, tau >= 0."""
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    return 1.0 - np.exp(-zeta * wn * tau) / math.sqrt(1.0 - zeta ** 2) * np.sin(
        wd * tau + math.acos(zeta))


def bump(tau, amplitude, tau_d):
    """Disturbance-like error deviation amplitude * tau e^(-tau/tau_d) (0 for tau < 0)."""
    return np.where(tau >= 0.0, amplitude * np.maximum(tau, 0.0) * np.exp(-tau / tau_d), 0.0)


def bump_recovery(tau_d, band):
    """Analytic recovery time of :func:`bump`: larger root of tau e^(-tau/tau_d) = band peak."""
    peak = tau_d / math.e
    return optimize.brentq(lambda tau: tau * math.exp(-tau / tau_d) - band * peak, tau_d,
                           60.0 * tau_d, xtol=1e-14)


# --- integral criteria ---------------------------------------------------------------------


def test_first_order_integrals_whole_run():
    t = grid(20.0)
    traj = make_traj(t, 1.0, 1.0 - np.exp(-t / T_LAG))
    assert metrics.iae(traj) == pytest.approx(T_LAG, rel=1e-5)
    assert metrics.ise(traj) == pytest.approx(T_LAG / 2.0, rel=1e-5)
    assert metrics.itae(traj) == pytest.approx(T_LAG ** 2, rel=1e-5)


def test_itae_weights_time_from_window_start():
    t = grid(22.0)
    traj = make_traj(t, *first_order(t, 2.0))
    assert metrics.iae(traj, (2.0, 22.0)) == pytest.approx(T_LAG, rel=1e-5)
    assert metrics.itae(traj, (2.0, 22.0)) == pytest.approx(T_LAG ** 2, rel=1e-5)
    # before the step e = 0; the trapezoid across the jump at t = 2 adds DT/2
    assert metrics.iae(traj) == pytest.approx(T_LAG + DT / 2.0, rel=1e-5)
    assert metrics.itae(traj) == pytest.approx(T_LAG ** 2 + 2.0 * T_LAG + DT, rel=1e-5)


def test_ise_of_negative_error_is_positive():
    t = grid(10.0)
    traj = make_traj(t, 0.0, np.exp(-t / T_LAG))
    assert metrics.ise(traj) == pytest.approx(T_LAG / 2.0, rel=1e-5)
    assert metrics.iae(traj) == pytest.approx(T_LAG, rel=1e-5)


# --- step-response criteria ----------------------------------------------------------------


def test_first_order_settling_time_2_percent():
    t = grid(20.0)
    traj = make_traj(t, *first_order(t, 1.0))
    expected = 1.0 + T_LAG * math.log(50.0)  # measured from the window start t = 0
    assert metrics.settling_time(traj) == pytest.approx(expected, abs=DT)
    assert metrics.settling_time(traj, (0.5, 20.0)) == pytest.approx(expected - 0.5, abs=DT)
    assert metrics.settling_time(traj, band=0.05) == pytest.approx(
        1.0 + T_LAG * math.log(20.0), abs=DT)
    assert metrics.overshoot_pct(traj) == 0.0


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.6])
@pytest.mark.parametrize("r_before, r_after", [(0.0, 1.0), (2.0, -1.0)])
def test_second_order_overshoot(zeta, r_before, r_after):
    t = grid(30.0)
    on = t >= 1.0
    s = np.where(on, second_order(np.maximum(t - 1.0, 0.0), zeta, 2.0), 0.0)
    traj = make_traj(t, np.where(on, r_after, r_before), r_before + (r_after - r_before) * s)
    expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta ** 2))
    assert metrics.overshoot_pct(traj) == pytest.approx(expected, rel=1e-5)


def test_second_order_settling_time_matches_root_finding():
    # independent check: the last time |y - 1| > 0.02, found by root finding on the exact y
    zeta, wn = 0.3, 2.0
    t = grid(20.0)
    traj = make_traj(t, (t >= 1.0).astype(float),
                     np.where(t >= 1.0, second_order(np.maximum(t - 1.0, 0.0), zeta, wn), 0.0))
    fine = np.linspace(0.0, 19.0, 2_000_001)
    dev = np.abs(second_order(fine, zeta, wn) - 1.0) - 0.02
    k = np.flatnonzero(dev > 0)[-1]
    crossing = optimize.brentq(lambda x: abs(second_order(x, zeta, wn) - 1.0) - 0.02,
                               fine[k], fine[k + 1])
    assert metrics.settling_time(traj) == pytest.approx(1.0 + crossing, abs=DT)


def test_settling_time_inf_when_never_settled():
    t = grid(10.0)
    traj = make_traj(t, (t >= 1.0).astype(float), (t >= 1.0) * (1.0 + 0.5 * np.sin(t)))
    assert metrics.settling_time(traj) == math.inf


def test_step_metrics_need_a_reference_step():
    t = grid(5.0)
    traj = make_traj(t, 1.0, 1.0 - np.exp(-t))
    for metric in (metrics.overshoot_pct, metrics.settling_time):
        with pytest.raises(ValueError, match="window"):
            metric(traj, (0.0, 5.0))


@pytest.mark.parametrize("band", [0.0, 1.0, -0.1, math.nan])
def test_band_validated(band):
    t = grid(5.0)
    traj = make_traj(t, *first_order(t, 1.0))
    with pytest.raises(ValueError, match="band"):
        metrics.settling_time(traj, band=band)


# --- control effort ------------------------------------------------------------------------


def test_u_peak_and_total_variation_of_known_sequence():
    t = np.arange(6.0)
    traj = make_traj(t, 0.0, np.zeros(6), u=[0.0, 1.0, -1.0, 2.0, 2.0, -3.0])
    assert metrics.u_peak(traj) == 3.0
    assert metrics.total_variation(traj) == 1.0 + 2.0 + 3.0 + 0.0 + 5.0
    assert metrics.u_peak(traj, (1.0, 4.0)) == 2.0
    assert metrics.total_variation(traj, (1.0, 4.0)) == 5.0


def test_total_variation_of_sine_period_is_four_amplitudes():
    t = np.linspace(0.0, 2.0 * math.pi, 4001)  # extrema at t = pi/2, 3 pi/2 on the grid
    traj = make_traj(t, 0.0, np.zeros_like(t), u=1.5 * np.sin(t))
    assert metrics.total_variation(traj) == pytest.approx(6.0, rel=1e-12)


@settings(deadline=None, max_examples=30)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=40))
def test_total_variation_of_monotone_sequence_is_its_range(values):
    u = np.sort(values)
    traj = make_traj(np.arange(u.size, dtype=float), 0.0, np.zeros(u.size), u=u)
    assert metrics.total_variation(traj) == pytest.approx(u[-1] - u[0], rel=1e-9, abs=1e-9)


# --- disturbance rejection -----------------------------------------------------------------


def disturbed_traj(t_d=5.0, amplitude=2.0, tau_d=0.5, residual=0.3):
    """r = 1, steady error `residual` before t_d, plus a bump deviation after it."""
    t = grid(20.0)
    e = residual + bump(t - t_d, amplitude, tau_d)
    return make_traj(t, 1.0, 1.0 - e)


def test_disturbance_peak_ignores_residual_error():
    traj = disturbed_traj()
    assert metrics.disturbance_peak(traj, 5.0) == pytest.approx(2.0 * 0.5 / math.e, rel=1e-6)
    # the window ends before the bump's peak at t_d + tau_d
    assert metrics.disturbance_peak(traj, 5.0, 5.2) == pytest.approx(
        2.0 * 0.2 * math.exp(-0.4), rel=1e-9)


@pytest.mark.parametrize("band", [0.02, 0.05])
def test_recovery_time_matches_analytic(band):
    traj = disturbed_traj()
    assert metrics.recovery_time(traj, 5.0, band=band) == pytest.approx(
        bump_recovery(0.5, band), abs=DT)


def test_recovery_time_inf_within_short_window_and_zero_without_deviation():
    assert metrics.recovery_time(disturbed_traj(), 5.0, 6.0) == math.inf
    assert metrics.recovery_time(disturbed_traj(amplitude=0.0), 5.0) == 0.0


@pytest.mark.parametrize("t_d", [0.0, -1.0, 20.0, 25.0])
def test_disturbance_time_must_lie_inside_run(t_d):
    with pytest.raises(ValueError, match="t_d"):
        metrics.disturbance_peak(disturbed_traj(), t_d)


def test_rise_time_of_a_first_order_lag():
    """10-90 % of 1 - exp(-t / T): T ln 9, to one sample; a run that never reaches 90 % gives
    inf; a step down is measured the same way."""
    t = grid(10.0)
    r, y = first_order(t, 1.0)
    traj = make_traj(t, r, y)
    assert metrics.rise_time(traj, (0.5, 10.0)) == pytest.approx(T_LAG * math.log(9), abs=DT)
    assert metrics.rise_time(make_traj(t, r, 0.8 * y), (0.5, 10.0)) == math.inf
    assert metrics.rise_time(make_traj(t, -r, -y), (0.5, 10.0)) == pytest.approx(
        T_LAG * math.log(9), abs=DT)
    with pytest.raises(ValueError, match="low, high"):
        metrics.rise_time(traj, (0.5, 10.0), low=0.9, high=0.1)


# --- noise ---------------------------------------------------------------------------------


def noise_std_by_definition(s: np.ndarray, ts: float) -> float:
    """The documented definition by other routines: scipy's linear detrend, the
    second-order Butterworth high-pass at 1 Hz as second-order sections, at rest on the
    first detrended sample."""
    import scipy.signal

    d = scipy.signal.detrend(s)
    sos = scipy.signal.butter(2, 1.0, btype="highpass", fs=1.0 / ts, output="sos")
    return float(np.std(scipy.signal.sosfilt(sos, d - d[0])))


def test_u_noise_std_of_alternating_noise():
    """Noise at the Nyquist frequency passes the 1 Hz high-pass: about its amplitude (the
    step of the first sample's offset decays within 0.3 s of the 10 s window)."""
    t = grid(9.999)  # 10000 samples: the alternating sequence has zero mean
    u_twin = np.sin(t) + 3.0
    noise = 0.07 * (-1.0) ** np.arange(t.size)
    twin = make_traj(t, 1.0, np.ones_like(t), u=u_twin)
    traj = make_traj(t, 1.0, np.ones_like(t), u=u_twin + noise)
    got = metrics.u_noise_std(traj, twin)
    assert got == pytest.approx(noise_std_by_definition(noise, DT), rel=1e-9)
    assert got == pytest.approx(0.07, rel=0.01)
    inside = (t >= 2.0 - 1e-9) & (t <= 2.999 + 1e-9)
    assert metrics.u_noise_std(traj, twin, (2.0, 2.999)) == pytest.approx(
        noise_std_by_definition(noise[inside], DT), rel=1e-9)
    assert metrics.u_noise_std(twin, twin) == 0.0


def test_u_noise_std_does_not_count_a_slow_offset():
    """An offset with a drift between the runs gives 0 (the least-squares line is taken
    out); an offset that steps once by delta = 0.01 mid-window counts only its high-pass
    transient: the step response of s^2 / (s^2 + sqrt(2) w s + w^2) is the impulse response
    of s / (s^2 + sqrt(2) w s + w^2), whose energy is 1 / (2 sqrt(2) w), so its std over
    the T = 10 s window is delta sqrt(1 / (2 sqrt(2) w T)) (w = 2 pi 1 Hz), 15 % of the raw
    offset's std 0.005."""
    t = grid(9.999)
    twin = make_traj(t, 1.0, np.ones_like(t), u=np.sin(t))
    drift = make_traj(t, 1.0, np.ones_like(t), u=np.sin(t) + 0.02 + 0.001 * t)
    assert metrics.u_noise_std(drift, twin) < 1e-12
    step = make_traj(t, 1.0, np.ones_like(t), u=np.sin(t) + 0.01 * (t > 5.0))
    want = 0.01 * math.sqrt(1.0 / (2 * math.sqrt(2) * 2 * math.pi * 10.0))
    assert metrics.u_noise_std(step, twin) == pytest.approx(want, rel=0.02)


def test_u_noise_std_needs_same_grid():
    t = grid(5.0)
    traj = make_traj(t, 1.0, np.ones_like(t))
    for other in (grid(4.0), 2.0 * t):
        with pytest.raises(ValueError, match="twin"):
            metrics.u_noise_std(traj, make_traj(other, 1.0, np.ones_like(other)))


# --- windows -------------------------------------------------------------------------------


@pytest.mark.parametrize("window", [(2.0, 1.0), (1.0, 1.0), (-1.0, 3.0), (0.0, 6.0), (1.0,),
                                    "ab", 3.0, (2.0001, 2.0002)])
def test_bad_window_rejected(window):
    t = grid(5.0)
    traj = make_traj(t, *first_order(t, 1.0))
    with pytest.raises(ValueError, match="window"):
        metrics.iae(traj, window)


def test_window_edges_match_float_sample_times():
    t = 0.1 * np.arange(101)  # 0.1 * 30 = 3.0000000000000004
    traj = make_traj(t, 1.0, np.zeros_like(t), u=np.arange(101.0))
    assert metrics.total_variation(traj, (3.0, 7.0)) == 40.0
    assert metrics.iae(traj, (3.0, 7.0)) == pytest.approx(4.0, rel=1e-12)


@pytest.mark.parametrize("events, want", [
    # (duration, steps, loads, noise std, noise start): the events listed by hand
    ((20.0, (0.0, 10.0), (5.0, 15.0), 1e-3, 0.0),  # the MuJoCo models' scenario
     metrics.Windows((0.0, 5.0), 5.0, 10.0, (15.0, 20.0), (0.0, 20.0))),
    ((20.0, (0.0,), (10.0,), 0.01, 15.0),  # the paper's Figs. 7-8
     metrics.Windows((0.0, 10.0), 10.0, 15.0, (15.0, 20.0), (15.0, 20.0))),
    ((3.0, (0.5,), (), 0.0, 1.0),  # no load, no noise: the tail from the only step
     metrics.Windows((0.5, 3.0), None, None, (0.5, 3.0), None)),
    ((3.0, (0.0,), (1.5,), 0.01, 5.0),  # noise starting after the end is no event
     metrics.Windows((0.0, 1.5), 1.5, 3.0, (1.5, 3.0), None)),
])
def test_windows_from_the_events(events, want):
    assert metrics.windows(*events) == want


def test_overshoot_and_settling_from_extrema_equal_the_sample_definitions():
    """The reductions the streaming metrics share (extrema, last sample outside the band)
    give the whole-array metrics bit for bit, for a step up and a step down."""
    t = grid(5.0)
    for level in (1.0, -2.0):
        r, y = first_order(t, 1.0)
        y = level * (y + 0.3 * np.exp(-t) * np.sin(7 * t) * (t >= 1.0))
        traj = make_traj(t, level * r, y)
        w = (0.5, 5.0)
        inside = (t >= 0.5 - 1e-9)
        step = level * 1.0
        by_hand = max(0.0, float(np.max(np.sign(step) * (y[inside] - level)))) / abs(step) * 100
        assert metrics.overshoot_pct(traj, w) == by_hand
        out = np.flatnonzero(np.abs(y[inside] - level) > 0.02 * abs(step))
        assert metrics.settling_time(traj, w) == t[inside][out[-1] + 1] - 0.5


def test_mismatched_signal_lengths_rejected():
    traj = SimpleNamespace(t=np.arange(5.0), r=np.ones(5), y=np.ones(4), u=np.ones(5))
    with pytest.raises(ValueError, match="same length|one length"):
        metrics.iae(traj)


# --- summary -------------------------------------------------------------------------------


def test_summary_of_composite_run_against_analytic_values():
    t = grid(20.0)
    r, y = first_order(t, 1.0)
    y = y - bump(t - 10.0, 2.0, 0.5)  # disturbance at t = 10 s
    u_twin = np.cos(t)
    noise = np.where(t >= 15.0, 0.05 * (-1.0) ** np.arange(t.size), 0.0)
    traj = make_traj(t, r, y, u=u_twin + noise)
    twin = make_traj(t, r, y, u=u_twin)
    out = metrics.summary(traj, t_step_window=(0.0, 10.0), t_disturbance=10.0, twin=twin,
                          noise_window=(15.001, 20.0), disturbance_window_end=15.0)
    assert set(out) == {"iae", "ise", "itae", "overshoot_pct", "settling_time_s", "u_peak",
                        "total_variation_u", "disturbance_peak", "disturbance_recovery_s",
                        "u_noise_std"}
    assert out["iae"] == pytest.approx(T_LAG, abs=DT)
    assert out["ise"] == pytest.approx(T_LAG / 2.0, abs=DT)
    assert out["itae"] == pytest.approx(T_LAG ** 2 + 1.0 * T_LAG, abs=DT)
    assert out["settling_time_s"] == pytest.approx(1.0 + T_LAG * math.log(50.0), abs=DT)
    assert out["overshoot_pct"] == 0.0
    assert out["u_peak"] == pytest.approx(1.0)
    assert out["disturbance_peak"] == pytest.approx(1.0 / math.e, rel=1e-6)
    assert out["disturbance_recovery_s"] == pytest.approx(bump_recovery(0.5, 0.02), abs=DT)
    assert out["u_noise_std"] == pytest.approx(0.05, rel=0.02)


def test_summary_leaves_missing_parts_none():
    t = grid(10.0)
    out = metrics.summary(make_traj(t, *first_order(t, 1.0)), t_step_window=(0.0, 10.0))
    assert out["disturbance_peak"] is None
    assert out["disturbance_recovery_s"] is None
    assert out["u_noise_std"] is None
