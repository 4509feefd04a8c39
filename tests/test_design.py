"""ADRCDesign: the one source of an ADRC's gains, labels and structure."""

import math
import subprocess
import sys

import numpy as np
import pytest

from adrc_mj import ErrorADRC, OutputADRC, simulate
from adrc_mj.kernel.design import ADRCDesign, PIDDesign, parse_label
from adrc_mj.plants import LTIPlant
from adrc_mj.simulation.signals import FilteredStep, Scenario, StepDisturbance
from adrc_mj.linear.tf_controller import TransferFunctionADRC
from adrc_mj.linear.transfer import transfer_functions, transfer_functions_of

#: Table tab:ConsideredControlSchemesEXT (n = 3) and tab:ConsideredControlSchemes
PAPER_CASES = {3: {"oADRC-A": 0, "oADRC-A1": 1, "oADRC-A2": 2, "oADRC-B": 3},
               2: {"oADRC-A": 0, "oADRC-A1": 1, "oADRC-B": 2},
               1: {"oADRC-A": 0, "oADRC-B": 1}}


@pytest.mark.parametrize("order", [1, 2, 3])
def test_labels_follow_the_papers_tables(order):
    for label, m in PAPER_CASES[order].items():
        assert parse_label(label, order) == ("output", m)
        assert ADRCDesign(order, 1.0, 3.0, 8.0, ref_derivatives=m).label == label
    assert parse_label("eADRC", order) == ("error", 0)
    assert ADRCDesign(order, 1.0, 3.0, 8.0, structure="error").label == "eADRC"
    for bad in ("oADRC-C", f"oADRC-A{order}", "oADRC-A0", "eadrc", 3):
        with pytest.raises(ValueError, match="label"):
            parse_label(bad, order)


def test_gains_are_the_papers_binomial_expansions():
    d = ADRCDesign(3, 2.0, 2.5, 5.0, ts=None, ref_derivatives=2)
    w, wo = 2.5, 12.5
    # (s + w)^3 = s^3 + 3w s^2 + 3w^2 s + w^3; k = (w^3, 3 w^2, 3 w)
    np.testing.assert_allclose(d.k, [w**3, 3 * w**2, 3 * w], rtol=1e-15)
    np.testing.assert_allclose(d.l, [4 * wo, 6 * wo**2, 4 * wo**3, wo**4], rtol=1e-15)
    np.testing.assert_allclose(d.kr, [3 * w**2, 3 * w], rtol=1e-15)  # (k_2, k_3)
    np.testing.assert_allclose(d.g_ref, np.array([w**3, 3 * w**2, 3 * w]) / 2.0, rtol=1e-15)


@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-A1", "oADRC-B", "eADRC"])
@pytest.mark.parametrize("observer", ["current", "predictive"])
def test_controllers_built_from_a_design_equal_the_constructors(label, observer):
    d = ADRCDesign.from_label(label, 2, 1.5, 3.0, 8.0, 1e-3, observer=observer,
                              u_min=-2.0, u_max=2.0)
    cls, kw = ((ErrorADRC, {}) if label == "eADRC"
               else (OutputADRC, {"ref_derivatives": d.ref_derivatives}))
    a, b = d.controller(), cls(2, 1.5, 3.0, 8.0, 1e-3, observer=observer, u_min=-2.0,
                               u_max=2.0, **kw)
    rng = np.random.default_rng(1)
    for _ in range(300):
        r, y = rng.normal(size=2)
        rd = tuple(rng.normal(size=d.ref_derivatives))
        assert a.step(r, y, rd) == b.step(r, y, rd)  # bitwise
    assert a.label == b.label == label and a.config() == b.config()
    tf_a, tf_b = transfer_functions_of(d), transfer_functions(
        2, 1.5, 3.0, 8.0, ts=1e-3, observer=observer, structure=d.structure,
        ref_derivatives=d.ref_derivatives)
    assert np.array_equal(tf_a.fb.num[0][0], tf_b.fb.num[0][0])
    tf_ctrl = TransferFunctionADRC.from_design(d)
    assert tf_ctrl.label == label + "-TF"


def test_design_refuses_bad_values_naming_them():
    good = dict(order=2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=1e-3)
    for change, name in [({"structure": "other"}, "structure"), ({"observer": "x"}, "observer"),
                         ({"ref_derivatives": 3}, "ref_derivatives"), ({"b0": 0.0}, "b0"),
                         ({"u_min": 1.0, "u_max": 1.0}, "u_min"),
                         ({"structure": "error", "ref_derivatives": 1}, "ref_derivatives"),
                         ({"ts": 1e-300}, "ts"), ({"omega_cl": math.nan}, "omega_cl"),
                         ({"rate_limit": 0.0}, "rate_limit"), ({"rate_limit": -2}, "rate_limit"),
                         ({"rate_limit": math.nan}, "rate_limit"),
                         ({"rate_limit": False}, "rate_limit"),
                         ({"rate_limit": 1e-321}, "rate_limit"),
                         ({"form": "velocity"}, "form"), ({"form": 1}, "form")]:
        with pytest.raises(ValueError, match=name):
            ADRCDesign(**{**good, **change})
    with pytest.raises(ValueError, match="ts"):
        ADRCDesign(**{**good, "ts": None}).controller()


@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-B", "eADRC"])
def test_total_disturbance_estimate_converges_to_the_physical_one(label):
    """On y'' = b0 (u + d) the total disturbance is f = b0 d (paper eq. 2 with a_i = 0)."""
    b0, ts = 2.0, 1e-3
    ctrl = ADRCDesign.from_label(label, 2, b0, 4.0, 6.0, ts).controller()
    scenario = Scenario(FilteredStep(1.0, tau=0.2, filter_order=2), duration=6.0,
                        disturbance=StepDisturbance(times=(3.0,), amplitudes=(0.5,)))
    traj = simulate(ctrl, LTIPlant([b0], [1.0, 0.0, 0.0], ts=ts), scenario)
    r2 = scenario.reference.evaluate(traj.t, 2)[:, 2]
    f_hat = ctrl.total_disturbance(traj.x_hat, r2)
    late = traj.t > 5.0
    np.testing.assert_allclose(f_hat[late], b0 * 0.5, atol=1e-3)
    before = (traj.t > 2.5) & (traj.t < 3.0)
    np.testing.assert_allclose(f_hat[before], 0.0, atol=2e-3)


def test_rate_limit_and_form_are_fields_of_the_design():
    d = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3, rate_limit=5, form="incremental")
    assert d.rate_limit == 5.0 and isinstance(d.rate_limit, float) and d.form == "incremental"
    assert d.rate_step == 5.0 * 1e-3
    config = d.config()
    assert config["rate_limit"] == 5.0 and config["form"] == "incremental"
    default = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)
    assert default.rate_limit == math.inf and default.form == "positional"
    assert default.rate_step == math.inf
    assert ADRCDesign(2, 1.0, 3.0, 8.0, None, rate_limit=1.0).rate_limit == 1.0
    ctrl = ADRCDesign.from_label("eADRC", 2, 1.0, 3.0, 8.0, 1e-3, rate_limit=5.0,
                                 form="incremental").controller()
    assert ctrl.rate_limit == 5.0 and ctrl.form == "incremental"
    assert ctrl.config()["rate_limit"] == 5.0 and ctrl.config()["form"] == "incremental"
    assert ctrl.with_limits(-1.0, 1.0).design.rate_limit == 5.0


FRESH = """
import sys
{imports}
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.core.protocols import ControllerDesign
a = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)
p = PIDDesign(2.0, 1.0, 0.1, 1e-3, 0.01)
assert isinstance(a, ControllerDesign) and isinstance(p, ControllerDesign)
out = [type(a.controller()).__name__, type(a.replace(structure="error").controller()).__name__,
       type(p.controller()).__name__, type(a.batch(3)).__name__, a.batch(3).n_lanes,
       type(p.batch([p, p.replace(kp=1.0)])).__name__, a.controller().step(1.0, 0.0)]
print(out)
"""


@pytest.mark.parametrize("imports", ["", "import adrc_mj"])
def test_design_controller_and_batch_need_no_earlier_import(imports):
    """#19 item 8: ``ADRCDesign(...).controller()`` in a fresh interpreter (no registry
    filled by importing the controllers first); the u of the first step is the case-A law
    at rest: u = k1 (r - y) / b0 with k1 = omega_cl^2 = 9 plus the ESO's first update."""
    out = subprocess.run([sys.executable, "-c", FRESH.format(imports=imports)],
                         capture_output=True, text=True, check=True).stdout
    names = eval(out)  # noqa: S307  (our own printed list)
    assert names[:6] == ["OutputADRC", "ErrorADRC", "PID", "BatchADRC", 3, "BatchPID"]
    assert names[6] == OutputADRC(2, 1.0, 3.0, 8.0, 1e-3).step(1.0, 0.0)


def test_pid_design_checks_and_describes_itself():
    d = PIDDesign(2.0, 1.0, 0.1, 1e-3, 0.01, u_max=5.0, label="PID-slow")
    assert d.controller().label == "PID-slow" and d.config()["u_max"] == 5.0
    for kwargs, name in [(dict(kp=-1.0), "kp"), (dict(ki=True), "ki"),
                         (dict(derivative_filter_tau=0.0), "derivative_filter_tau"),
                         (dict(ts=0.0), "ts"), (dict(u_min=6.0), "u_min"), (dict(label=""), "label")]:
        with pytest.raises(ValueError, match=name):
            d.replace(**kwargs)
    with pytest.raises(ValueError, match="lanes must be an integer >= 1"):
        d.batch(0)


def test_pid_feedback_terms_are_the_steps_impulse_response():
    """The three z-transfer functions of ``feedback_terms`` summed: their impulse response
    from e equals the PID step's u for an impulse in e (r = impulse, y = 0: the derivative
    acts on -y only, so use y = -impulse, r = 0), computed by scipy's lfilter."""
    from scipy.signal import lfilter

    d = PIDDesign(2.0, 30.0, 0.05, 1e-3, 0.01)
    impulse = np.zeros(200)
    impulse[0] = 1.0
    want = sum(lfilter(np.r_[np.zeros(len(den) - len(num)), num], den, impulse)
               for num, den in d.feedback_terms())
    ctrl = d.controller()
    got = [ctrl.step(0.0, -e) for e in impulse]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("args", "blamed"), [
    ((1000, 1.0, 3.0, 8.0, 1e-3), r"order = 1000 with omega_cl = 3.0"),   # C(1000, 500) ~ 3e299
    ((2, 1.0, 1e200, 8.0, 1e-3), r"order = 2 with omega_cl = 1e\+200"),   # omega_cl^2 = inf
    ((1, 1.0, 1e160, 1e160, 1e-3), r"order = 1 with k_eso \* omega_cl = inf|k_eso \* omega_cl "
                                   r"must be finite"),
])
def test_overflowing_gains_name_the_order_beside_the_bandwidth(args, blamed):
    """Issue 19 item 20: an order whose binomial coefficients overflow (math.comb(1000, 500)
    is about 2.7e299, times 3^500) was reported as "omega_cl = 3.0 is too large"."""
    with pytest.raises(ValueError, match=blamed):
        ADRCDesign(*args)


def test_pid_with_mirrored_gains_drives_the_mirrored_plant_identically():
    """Mirror symmetry of the loop (u -> -u, b -> -b): a plant driven the negative way with
    every PID gain negated has the same output and the opposite input, sample by sample,
    also while u saturates (symmetric limits) and the anti-windup freezes the integrator.
    Mixed signs are refused by name."""
    ts = 1e-3
    runs = []
    for sign in (1.0, -1.0):  # d enters with u: it is mirrored too
        scenario = Scenario(FilteredStep(1.0, tau=0.05, filter_order=1), duration=2.0,
                            disturbance=StepDisturbance((1.0,), (sign * 0.5,)))
        plant = LTIPlant([sign * 4.0], [1.0, 1.0, 0.0], ts=ts, u_min=-2.0, u_max=2.0)
        pid = PIDDesign(sign * 8.0, sign * 3.0, sign * 0.5, ts, 0.01, u_min=-2.0, u_max=2.0)
        runs.append(simulate(pid.controller(), plant, scenario))
    plus, minus = runs
    assert np.any(np.abs(plus.u) == 2.0)  # the limits are reached: the anti-windup acts
    np.testing.assert_array_equal(minus.y, plus.y)
    np.testing.assert_array_equal(minus.u, -plus.u)
    with pytest.raises(ValueError, match="kp, ki and kd must share one sign"):
        PIDDesign(-1.0, 1.0, 0.0, ts, 0.01)
