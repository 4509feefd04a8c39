"""The paper reproduction's settings: tunings, cases, scenarios, grids and metric definitions.

Each constant says where the paper gives it (equation, figure or section label of
Madonski, Herbst, Stankovic 2023) or that it is assumed here (the paper is in continuous time
and states no sample time, noise level, disturbance size or run length). The plants' tunings
and the step test's settings are the registry's (:data:`adrc_mj.studies.registry.PAPER_TUNINGS`,
:data:`adrc_mj.studies.registry.PAPER_SCENARIO`, with their sources there), read here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from adrc_mj.simulation.metrics import U_NOISE_DEFINITION
from adrc_mj.plants.lti import PAPER_PLANTS
from adrc_mj.studies.registry import PAPER_SCENARIO, PAPER_TUNINGS
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, Sine, StepDisturbance

__all__ = ["PAPER", "TS", "B0", "OBSERVER", "PM_MIN_DEG", "OMEGA_STEP", "CASES", "GP3_CASES",
           "EXTRA_GP3_CASES", "PAPER_TUNING", "STRUCTURE_TUNINGS", "FILTER_ORDER",
           "SWEEP_DURATION", "SWEEP_TAU", "STEP_DURATION", "STEP_TAU", "T_DISTURBANCE",
           "DISTURBANCE", "T_NOISE", "NOISE_STD", "STEP_WINDOWS", "SEED", "SINE_DURATION", "SINE_OMEGA",
           "SINE_PERIODS", "FIG4_W", "CURVE_STEP_S", "SWEEP_METRICS", "STEP_TEST_METRICS",
           "SUPERPOSITION_KEYS", "METRIC_DEFINITIONS", "SweepGrid", "Grid",
           "GRIDS", "sweep_scenario", "step_test_scenario", "sine_scenario", "FAMILY_PLANTS",
           "ORDER_TEST_TUNING", "ORDER_TEST_TAU", "ORDER_TEST_FILTER", "ORDER_TEST_DURATION",
           "order_test_scenario", "CT_RTOL", "CT_ATOL", "CT_STEP", "DB_SIGNIFICANT",
           "DB_SAME", "OVERSHOOT_TOL", "ASSUMPTIONS", "THRESHOLDS", "INCONSISTENCIES"]

PAPER = ("Madonski, Herbst, Stankovic, ADRC in Output and Error Form: Connection, Equivalence, "
         "Performance, Control Theory and Technology 2023")

# --- controllers ------------------------------------------------------------------------------

#: Sample time (s). Assumed: the paper works in continuous time and only remarks that the
#: equivalence also holds in discrete time (sect. 3.1, sec:Q1relation).
TS = 1e-3
#: Plant gain estimate, the one b0 of the registry's paper tunings. Assumed b0 = b = 1: every
#: test plant (eqn:first_order_plant, eqn:second_order_plant, eqn:Third_order_plant_model) has
#: unit high-frequency gain.
(B0,) = {tuning.b0 for tuning in PAPER_TUNINGS.values()}  # fails unless they share one b0
#: Discrete observer form. Assumed: the "current" observer (see DESIGN.md, discrete time).
OBSERVER = "current"
#: Cases of Figs. 4-8, left to right as in Figs. 5-6 (tab:ConsideredControlSchemes).
CASES = ("oADRC-B", "oADRC-A", "eADRC")
#: Cases of Fig. 11 (tab:ConsideredControlSchemesEXT).
GP3_CASES = ("oADRC-A", "oADRC-A1", "oADRC-A2", "oADRC-B")
#: Beyond the paper: eADRC on Fig. 11's scenario.
EXTRA_GP3_CASES = ("eADRC",)
#: (omega_cl, k_eso) per plant, from the registry. GP1, GP2: omega_CL = 3 rad/s, k_ESO = 8
#: (sect. 3.2, Figs. 4, 7, 8); GP3: omega_CL = 2.5 rad/s, k_ESO = 5 (appendix, Fig. 11).
PAPER_TUNING = {name: (tuning.omega_cl, tuning.k_eso) for name, tuning in PAPER_TUNINGS.items()}
#: Plant order -> (omega_cl, k_eso) of the structure evidence (sect. 3.1, 3.3, Tables 2-3):
#: the paper's tunings of the plant of that order (GP1: 1, GP2: 2, GP3: 3).
STRUCTURE_TUNINGS = {len(PAPER_PLANTS[name][1]) - 1: tuning
                     for name, tuning in PAPER_TUNING.items()}

# --- stable variants (beyond the paper) ---------------------------------------------------------

#: Phase margin of the stable variants (deg). Assumed (a common design minimum).
PM_MIN_DEG = 30.0
#: Grid of the stable variants' omega_cl (rad/s). Assumed.
OMEGA_STEP = 0.01

# --- scenarios (s) ------------------------------------------------------------------------------

#: The reference filter G_F(s) = 1/(tau s + 1)^2 of Figs. 5-8 (sect. 3.2): order 2.
FILTER_ORDER = 2
#: Figs. 5-6: step through 1/(0.1 s + 1)^2 (sect. 3.2, given); 10 s (assumed, the figures' axis).
SWEEP_DURATION, SWEEP_TAU = 10.0, 0.1
#: Figs. 7-8 (the registry's PAPER_SCENARIO): step through 1/(0.2 s + 1)^2 (sect. 3.2,
#: given); 20 s (captions of Figs. 7-8).
STEP_DURATION, STEP_TAU = PAPER_SCENARIO.duration, PAPER_SCENARIO.step_tau
#: Plant-input step disturbance from 10 s (sect. 3.2, given); amplitude 1 (assumed).
(T_DISTURBANCE,), (DISTURBANCE,) = PAPER_SCENARIO.load_times, PAPER_SCENARIO.loads
#: Measurement noise from 15 s (sect. 3.2, given); Gaussian, std 0.01 (assumed).
T_NOISE, NOISE_STD = PAPER_SCENARIO.noise_start, PAPER_SCENARIO.noise_std
#: The metric windows of Figs. 7-8 (:func:`adrc_mj.simulation.metrics.windows`): step 0-10 s, disturbance
#: 10-15 s, noise 15-20 s.
STEP_WINDOWS = PAPER_SCENARIO.windows()
#: Seed of the measurement noise (assumed).
SEED = 0
#: Fig. 11: r = sin t (appendix, given); 30 s (assumed, the figure's axis).
SINE_DURATION, SINE_OMEGA = 30.0, 1.0
#: Steady-state error amplitude: fit over the last 3 periods (assumed).
SINE_PERIODS = 3
#: Fig. 4's frequency grid: 0.01 to 100 rad/s, 301 log-spaced points (assumed).
FIG4_W = (0.01, 100.0, 301)
#: Decimation of the stored curves (s); every metric comes from the full-resolution runs.
CURVE_STEP_S = {"sweep": 0.02, "step_test": 0.01, "sine": 0.02}

# --- the order-n test (beyond the paper) --------------------------------------------------------

#: The plant family 1/(s+1)^n of the order-n test (GF2 = GP2): the claim that case B is
#: limited for n > 2 (sect. 3.2) tested at n = 1, 2, 3 on one family.
FAMILY_PLANTS = {"GF1": ((1.0,), (1.0, 1.0), 0.0), "GF2": ((1.0,), (1.0, 2.0, 1.0), 0.0),
                 "GF3": ((1.0,), (1.0, 3.0, 3.0, 1.0), 0.0)}
#: Tuning of the order-n test: GP2's (omega_CL = 3, k_ESO = 8, sect. 3.2).
ORDER_TEST_TUNING = (3.0, 8.0)
#: Its reference: a unit step through 1/(0.2 s + 1)^3, 10 s (assumed: order 3 so that case B
#: at n = 3 gets a bounded r^(3); tau as in Figs. 7-8).
ORDER_TEST_TAU, ORDER_TEST_FILTER, ORDER_TEST_DURATION = 0.2, 3, 10.0

# --- continuous time (the paper's own domain) ------------------------------------------------

#: solve_ivp tolerances of the dead-time loops (method of steps). Assumed.
CT_RTOL, CT_ATOL = 1e-11, 1e-13
#: The continuous solutions are exact samples every CT_STEP s (the metrics' grid). Assumed.
CT_STEP = 1e-3

# --- verdict thresholds -------------------------------------------------------------------

#: "Significantly lower" tracking error: at least 6 dB, a factor of 2 in amplitude.
DB_SIGNIFICANT = 6.0
#: "Practically the same" tracking: within 3 dB, a factor of sqrt(2) (half power; the usual
#: bandwidth definition).
DB_SAME = 3.0
#: Overshoots closer than this (%-points) count as equal.
OVERSHOOT_TOL = 0.01

# --- metrics ------------------------------------------------------------------------------------

SWEEP_METRICS = ("overshoot_pct", "settling_time_s", "iae", "u_peak")
STEP_TEST_METRICS = ("overshoot_pct", "settling_time_s", "iae", "u_peak", "disturbance_peak",
                     "disturbance_recovery_s", "u_noise_std")
#: Responses compared across cases by the superposition check (eqn:dist_rejection_tf,
#: eqn:noise_sensitivity_tf).
SUPERPOSITION_KEYS = ("disturbance_y", "disturbance_u", "noise_u", "noise_y")

#: (metric, definition, window) of every number in results.json.
METRIC_DEFINITIONS = (
    ("overshoot_pct", "largest excursion of y beyond the final reference value, in % of the "
     "reference step (adrc_mj.simulation.metrics.overshoot_pct)", "Figs. 5-6: 0-10 s; Figs. 7-8: 0-10 s"),
    ("settling_time_s", "time after which |y - r_final| stays within 2 % of the step "
     "(\"inf\": not settled inside the window)", "as overshoot_pct"),
    ("iae", "integral of |r - y| dt (trapezoidal)", "Figs. 5-6: 0-10 s; Figs. 7-8: 0-10 s; "
     "Fig. 11: 0-30 s"),
    ("u_peak", "max |u|", "Figs. 5-8: the step window 0-10 s; Fig. 11: 0-30 s"),
    ("disturbance_peak", "max |e(t) - e(10 s^-)| after the input step d = 1 at 10 s",
     "10-15 s"),
    ("disturbance_recovery_s", "time after 10 s from which |e - e(10 s^-)| stays within 2 % of "
     "the disturbance peak (\"inf\": not recovered by 15 s)", "10-15 s"),
    ("u_noise_std", U_NOISE_DEFINITION + " (adrc_mj.simulation.metrics.u_noise_std; twin: same seed, no "
     "noise)", "15-20 s"),
    ("error_amplitude", "amplitude of a least-squares fit a sin t + b cos t + c to e = r - y",
     "last 3 periods of r = sin t (t >= 30 - 6 pi s)"),
    ("error_amplitude_g_er", "|G_ER(j 1)| of the discrete loop (adrc_mj.linear.analysis.g_er): the "
     "same amplitude by the frequency-domain path", "steady state"),
    ("gain_margin, phase_margin_deg", "adrc_mj.linear.analysis.loop_analysis of the discrete loop "
     "(gain margin as a ratio; PM at the crossover of smallest |PM|; exact dead time)", "-"),
    ("control_energy", "integral of u^2 dt (trapezoidal)", "Figs. 5-6: 0-10 s; Figs. 7-8: "
     "0-10 s of the noise-free twin run; Fig. 11: 0-30 s"),
    ("peak_sensitivity", "Ms = max |1/(1 + G_OL(jw))| (the inverse of the distance of the "
     "Nyquist plot from -1), shared by every case", "0.01 rad/s to the Nyquist frequency"),
    ("noise_gain_peak, noise_gain_nyquist", "max |G_UN(jw)| and |G_UN| at the Nyquist "
     "frequency, G_UN = -G_FB / (1 + G_OL) (eqn:noise_sensitivity_tf): u per unit of "
     "measurement noise", "0.01 rad/s to the Nyquist frequency"),
    ("never_settled", "a run whose settling_time_s is inf (not within 2 % by the end of the "
     "window): its overshoot is no evidence of a better transient and it is counted apart",
     "as settling_time_s"),
)

#: Why the verdicts' thresholds are what they are.
THRESHOLDS = (
    f"{DB_SIGNIFICANT:g} dB (a factor of 2 in error amplitude) for \"significantly lower\" "
    "tracking error: a halved error is a difference no reading of a Bode plot misses, and "
    "well above the spread the discretisation adds",
    f"{DB_SAME:g} dB (a factor of sqrt 2, half the power) for \"practically the same\": the "
    "conventional bandwidth threshold, the largest difference one still calls equal",
    "1 dB for \"negligible\" at low frequency (12 % in amplitude)",
    f"{OVERSHOOT_TOL:g} %-points for equal overshoots: below the digits the paper's figures "
    "can show",
    "1e-9 (relative) for identities that hold exactly in exact arithmetic (equal transfer "
    "functions and responses): rounding stays orders of magnitude below it",
)

#: Every setting the paper does not give: (setting, value, why).
ASSUMPTIONS = (
    ("sample time Ts", f"{TS * 1e3:g} ms", "the paper is in continuous time; the fastest "
     "observer pole of the figures (72 rad/s) has a time constant of 14 samples"),
    ("b0", f"{B0:g}", "every test plant has unit high-frequency gain (b = 1)"),
    ("discrete observer", OBSERVER, "the DESIGN.md default; the continuous runs have none"),
    ("reference derivatives", "exact (analytic) r', r'', ...", "the paper assumes them "
     "available (case B)"),
    ("Figs. 5-6 duration", f"{SWEEP_DURATION:g} s", "the figures' time axis"),
    ("Figs. 5-6 sweep steps", "k_ESO 6, 9, ..., 24; omega_CL in steps of 0.5 (GP1), 1 (GP2) "
     "rad/s", "the captions give the ranges only"),
    ("disturbance amplitude", f"input step d = {DISTURBANCE:g} at {T_DISTURBANCE:g} s",
     "the paper gives the time, not the amplitude"),
    ("measurement noise", f"Gaussian, std {NOISE_STD:g} from {T_NOISE:g} s, seed {SEED}",
     "the paper gives the start only"),
    ("Figs. 7-8 duration", f"{STEP_DURATION:g} s", "the captions' 15-20 s window"),
    ("Fig. 11 duration and fit", f"{SINE_DURATION:g} s, amplitude fit over the last "
     f"{SINE_PERIODS} periods", "the figure's axis"),
    ("Fig. 4 grid", f"{FIG4_W[2]} log-spaced points, {FIG4_W[0]:g}-{FIG4_W[1]:g} rad/s",
     "the figure's axis"),
    ("stable variants", f"largest omega_CL (grid {OMEGA_STEP} rad/s) with phase margin >= "
     f"{PM_MIN_DEG:g} deg", "the paper's GP1 tunings are unstable"),
    ("order-n test", f"1/(s+1)^n, n = 1, 2, 3, omega_CL = {ORDER_TEST_TUNING[0]:g}, k_ESO = "
     f"{ORDER_TEST_TUNING[1]:g}, step through 1/({ORDER_TEST_TAU:g} s + 1)^{ORDER_TEST_FILTER}",
     "the paper extrapolates to n > 2 without a test"),
    ("continuous-time runs", f"exact samples every {CT_STEP * 1e3:g} ms (matrix exponential); "
     f"dead time by the method of steps with solve_ivp (DOP853, rtol {CT_RTOL:g}, atol "
     f"{CT_ATOL:g})", "noise-free (white noise has no continuous-time meaning here)"),
)

#: Inconsistencies of the paper's text: (where, what, how the reproduction reads it).
INCONSISTENCIES = (
    ("Table 2 (tab:First_order_transfer_function)", "G_FB denominator printed "
     "s^2 + (k1 + l2) s", "the derivation gives s^2 + (k1 + l1) s (3.2-T)"),
    ("eqn:noise_sensitivity_tf, eqn:tracking_error_oADRC_tf", "use C_FB(s) and C_PF(s), "
     "never defined", "read as G_FB(s) and G_PF(s)"),
    ("sect. 3.2, text before Figs. 7-8", "\"system responses for plants "
     "(eqn:first_order_plant) and (eqn:first_order_plant)\": GP1 twice",
     "Fig. 8 is GP2 (its caption)"),
    ("Summary vs sect. 3.2's answer", "the summary: G_PF \"has impact on the steady-state "
     "reference tracking performance\"; sect. 3.2: \"a negligible impact on the steady-state "
     "reference tracking\" (said of case B)", "both, for different cases: case A's G_PF "
     "degrades low-frequency tracking, case B's does not (3.2-d, 3.2-f)"),
    ("sect. 3.1, after eqn:eADRC_CT_TF_Transfer_X", "\"substituting ... in the Laplace "
     "transform of (eqn:eADRC_CT_SS_Observer)\"", "the controller eqn:eADRC_CT_SS_Controller "
     "is meant"),
)



# --- grids --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SweepGrid:
    """The two sweeps of one plant (Figs. 5-6): k_eso varied at a fixed omega_cl, and
    omega_cl varied at a fixed k_eso."""

    omega_cl: float  # fixed omega_cl of the k_eso sweep (rad/s)
    k_esos: tuple[float, ...]
    k_eso: float  # fixed k_eso of the omega_cl sweep
    omega_cls: tuple[float, ...]  # rad/s


@dataclasses.dataclass(frozen=True)
class Grid:
    """Sizes of one run of :func:`adrc_mj.studies.paper.main`: sweeps and stability-map axes."""

    sweeps: dict[str, SweepGrid]  # plant -> its sweeps
    map_axes: dict[str, tuple[tuple[float, ...], tuple[float, ...]]]  # plant -> (wcs, k_esos)


def _arange(lo: float, hi: float, step: float) -> tuple[float, ...]:
    return tuple(float(round(v, 10)) for v in np.arange(lo, hi + step / 2, step))


#: ``full``: the paper's sweeps (Figs. 5-6: GP1 k_ESO 6..24 at omega_CL = 1.5 and omega_CL
#: 1.5..4.5 at k_ESO = 8; GP2 k_ESO 6..24 at omega_CL = 3 and omega_CL 3..9 at k_ESO = 8, from
#: the captions; the steps are assumed) and a fine map (assumed); ``reduced``: a smoke-test size.
GRIDS = {
    "full": Grid({"GP1": SweepGrid(1.5, _arange(6, 24, 3), 8.0, _arange(1.5, 4.5, 0.5)),
                  "GP2": SweepGrid(3.0, _arange(6, 24, 3), 8.0, _arange(3, 9, 1))},
                 {"GP1": (_arange(0.25, 5.0, 0.25), _arange(2, 26, 1)),
                  "GP2": (_arange(1.0, 10.0, 0.5), _arange(2, 26, 1))}),
    "reduced": Grid({"GP1": SweepGrid(1.5, (6.0, 24.0), 8.0, (1.5, 4.5)),
                     "GP2": SweepGrid(3.0, (6.0, 24.0), 8.0, (3.0, 9.0))},
                    {"GP1": (_arange(0.5, 4.5, 1.0), _arange(4, 24, 5)),
                     "GP2": (_arange(1.0, 9.0, 2.0), _arange(4, 24, 5))}),
}


# --- scenarios ----------------------------------------------------------------------------------


def order_test_scenario() -> Scenario:
    """The order-n test: unit step through ``1/(0.2 s + 1)^3``, 10 s, no disturbance, no
    noise."""
    return Scenario(FilteredStep(1.0, tau=ORDER_TEST_TAU, filter_order=ORDER_TEST_FILTER),
                    ORDER_TEST_DURATION)


def sweep_scenario() -> Scenario:
    """Figs. 5-6: unit step filtered by ``1/(0.1 s + 1)^2``, 0-10 s, no disturbance, no noise."""
    return Scenario(FilteredStep(1.0, tau=SWEEP_TAU, filter_order=FILTER_ORDER), SWEEP_DURATION)


def step_test_scenario(*, reference: bool = True, disturbance: bool = True,
                       noise: bool = True) -> Scenario:
    """Figs. 7-8: step through ``1/(0.2 s + 1)^2``, d = 1 at the plant input from 10 s,
    Gaussian measurement noise of std 0.01 from 15 s (seed ``SEED``), 20 s. The keywords switch
    parts off (for noise-free twins and superposition runs)."""
    return Scenario(
        FilteredStep(1.0 if reference else 0.0, tau=STEP_TAU, filter_order=FILTER_ORDER),
        STEP_DURATION,
        disturbance=StepDisturbance((T_DISTURBANCE,), (DISTURBANCE if disturbance else 0.0,)),
        sensor=SensorModel(noise_std=NOISE_STD if noise else 0.0, noise_start=T_NOISE),
        seed=SEED)


def sine_scenario() -> Scenario:
    """Fig. 11: ``r = sin t``, 30 s."""
    return Scenario(Sine(1.0, SINE_OMEGA), SINE_DURATION)
