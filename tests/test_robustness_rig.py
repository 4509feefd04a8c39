"""``adrc-mj robustness --model``: the b0 map on an MJCF the project did not write
(gymnasium's reacher, the actuator and output of the compare / sweep rig tests), its linear
verdicts checked against the gain margins of the FD linear model's loop, found by bisection
on its closed-loop eigenvalues (python-control), not from the Nyquist crossings the study
uses."""

from pathlib import Path

import control
import gymnasium
import numpy as np
import pandas as pd
import scipy.optimize

from adrc_mj import cli
from adrc_mj.linear import transfer
from adrc_mj.studies.sweep.linear import GROWTH_LIMIT
from adrc_mj.linear.transfer import pid_law
from adrc_mj.studies.user_model import user_model

REACHER = str(Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets" / "reacher.xml")
TS = 0.01  # reacher's physics timestep, longer than the study's 1 ms


def _log_radius(loop: control.StateSpace, kappa: float) -> float:
    """ln of the largest closed-loop eigenvalue modulus at loop gain factor ``kappa``."""
    return float(np.log(np.abs(control.feedback(kappa * loop, 1).poles()).max()))


def _gain_margins(loop: control.StateSpace, ratios: np.ndarray) -> list[float]:
    """The critical gain factors between neighbouring ``ratios``: where the closed-loop
    eigenvalues cross the unit circle, bisected on the eigenvalues (not on a Nyquist plot)."""
    r = [_log_radius(loop, k) for k in ratios]
    return [scipy.optimize.brentq(lambda k: _log_radius(loop, k), a, b, xtol=1e-12)
            for a, b, ra, rb in zip(ratios[:-1], ratios[1:], r[:-1], r[1:])
            if (ra < 0) != (rb < 0)]


def test_robustness_maps_a_user_rig_with_the_linear_verdicts_of_its_gain_margins(tmp_path):
    out = tmp_path / "r"
    argv = ["robustness", "--quick", "--quiet", "--model", REACHER, "--actuator", "joint0",
            "--out", str(out)]
    assert cli.main([*argv, "--output", "joint0"]) == 0
    table = pd.read_parquet(out / "results.parquet")
    assert set(table["study"]) == {"b0"} and set(table["plant"]) == {"reacher-joint0"}
    assert len(table) == 4 * 11  # 4 structures x 11 ratios at the assistant's omega_cl
    assert [p.name for p in (out / "figures").iterdir()] == ["maps_reacher-joint0.png"]
    assert "No Monte Carlo" in (out / "summary.md").read_text()

    spec = user_model(REACHER, output="joint0", actuator="joint0", ts=TS)
    plant = spec.make_plant(None, TS)
    t = spec.tuning(plant, None)
    G = control.c2d(control.ss(plant.linear_model()), TS, "zoh")  # the FD linear model
    for structure, g in table.groupby("controller.structure"):
        assert np.allclose(g["controller.omega_cl"], t.omega_cl)
        law = (control.ss(pid_law(t.pid_design())) if structure == "PID" else
               transfer.operator_form_of(t.adrc_design(structure)).feedback_state_space())
        nominal = control.feedback(G * law, 1)
        assert np.all(np.abs(nominal.poles()) < 1.0), structure  # kappa = 1 is stable
        ratio = g["plant.gain_ratio"].to_numpy()
        low, high = g["margin_low"].iloc[0], g["margin_high"].iloc[0]
        inside = (ratio > low) & (ratio < high)
        margins = _gain_margins(G * law, ratio)
        in_grid = [m for m in (low, high) if ratio[0] < m < ratio[-1]]
        assert np.allclose(margins, in_grid, rtol=1e-6), (structure, margins, low, high)
        stable = np.array([_log_radius(G * law, k) < 0 for k in ratio])
        assert np.array_equal(stable, inside), structure
        assert np.array_equal(g["linear_stable"].to_numpy(), stable), structure
        assert np.array_equal(g["linear_growth"].to_numpy() <= GROWTH_LIMIT, stable), structure
        assert (g["status"][~stable] == "unstable").all(), structure
        assert structure == "PID" or len(margins) == 2  # the ADRC maps cross both margins
    assert cli.main([*argv[:-1], str(tmp_path / "r2")]) != 0  # --model without --output
