"""The comparison experiment: oADRC and eADRC structures on one plant, one scenario.

Every structure runs on the identical scenario (reference, disturbance, sensor noise drawn
from the same seed), and once more on its noise-free twin, from which the noise-induced
standard deviation of u is measured.
"""

from __future__ import annotations

import dataclasses
import math

from adrc_mj import metrics
from adrc_mj.controllers import adrc_from_label
from adrc_mj.plants import paper_plant
from adrc_mj.signals import FilteredStep, Scenario, SensorModel, StepDisturbance
from adrc_mj.simulate import simulate

__all__ = ["CompareConfig", "Comparison", "run", "format_table", "METRIC_COLUMNS"]

#: Metric keys of the comparison table with their headers and units.
METRIC_COLUMNS = {
    "iae": "IAE", "overshoot_pct": "overshoot %", "settling_time_s": "t_s 2% (s)",
    "u_peak": "peak |u|", "total_variation_u": "TV(u)", "disturbance_peak": "dist. peak",
    "disturbance_recovery_s": "recovery (s)", "u_noise_std": "std u (noise)",
}


@dataclasses.dataclass(frozen=True)
class CompareConfig:
    """Configuration of one comparison (defaults: the paper's Fig. 8 setting on GP2).

    Parameters
    ----------
    plant : str
        Plant name (``GP1``, ``GP2``, ``GP3``).
    structures : tuple of str
        Case labels (``oADRC-A``, ``oADRC-A1``..., ``oADRC-B``, ``eADRC``).
    omega_cl : float
        Closed-loop bandwidth (rad/s).
    k_eso : float
        Observer bandwidth factor.
    b0 : float
        High-frequency gain estimate.
    ts : float
        Sample period (s).
    duration : float
        Run length (s).
    step_tau : float
        Time constant (s) of the reference filter ``1/(step_tau s + 1)^order``.
    disturbance_time, disturbance : float
        Time (s) and size of the plant-input disturbance step.
    noise_std, noise_start : float
        Std of the Gaussian measurement noise (units of y) and its start (s).
    resolution : float
        Quantization step of the sensor (units of y), 0 = off.
    seed : int
        Seed of the noise.
    """

    plant: str = "GP2"
    structures: tuple = ("oADRC-A", "oADRC-B", "eADRC")
    omega_cl: float = 3.0
    k_eso: float = 8.0
    b0: float = 1.0
    ts: float = 1e-3
    duration: float = 20.0
    step_tau: float = 0.2
    disturbance_time: float = 10.0
    disturbance: float = 1.0
    noise_std: float = 0.01
    noise_start: float = 15.0
    resolution: float = 0.0
    seed: int = 0

    def make_plant(self):
        return paper_plant(self.plant, self.ts)

    @property
    def order(self):
        return len(self.make_plant().linear_model().den[0][0]) - 1

    def scenario(self):
        """The scenario every structure runs on."""
        return Scenario(
            reference=FilteredStep(1.0, tau=self.step_tau, filter_order=self.order),
            duration=self.duration,
            disturbance=StepDisturbance((self.disturbance_time,), (self.disturbance,)),
            sensor=SensorModel(noise_std=self.noise_std, noise_start=self.noise_start,
                               resolution=self.resolution),
            seed=self.seed)


@dataclasses.dataclass
class Comparison:
    """Result of :func:`run`: per label the trajectory, its noise-free twin and metrics."""

    config: CompareConfig
    trajectories: dict
    twins: dict
    metrics: dict


def _windows(config):
    t_d = config.disturbance_time if config.disturbance != 0.0 else None
    step_end = min(t_d or config.duration, config.noise_start if config.noise_std else
                   config.duration, config.duration)
    d_end = min(config.noise_start, config.duration) if config.noise_std else None
    noise = (config.noise_start, config.duration) if config.noise_std and \
        config.noise_start < config.duration else None
    return (0.0, step_end), t_d, d_end, noise


def run(config=CompareConfig(), progress=None):
    """Run every structure of ``config`` (and its noise-free twin); returns a Comparison.

    ``progress``, if given, is called with each label when its runs are done.
    """
    scenario = config.scenario()
    twin_scenario = dataclasses.replace(
        scenario, sensor=dataclasses.replace(scenario.sensor, noise_std=0.0))
    step_window, t_d, d_end, noise_window = _windows(config)
    trajectories, twins, table = {}, {}, {}
    for label in config.structures:
        def controller():
            return adrc_from_label(label, config.order, config.b0, config.omega_cl,
                                   config.k_eso, config.ts)
        trajectories[label] = simulate(controller(), config.make_plant(), scenario)
        twins[label] = simulate(controller(), config.make_plant(), twin_scenario)
        table[label] = metrics.summary(
            trajectories[label], t_step_window=step_window, t_disturbance=t_d,
            twin=twins[label] if noise_window else None, noise_window=noise_window,
            disturbance_window_end=d_end)
        if progress:
            progress(label)
    return Comparison(config, trajectories, twins, table)


def format_table(table, columns=METRIC_COLUMNS):
    """Plain-text table of ``{label: {metric: value}}`` (None or inf printed as such)."""
    def cell(value):
        if value is None:
            return "-"
        return "inf" if math.isinf(value) else f"{value:.4g}"

    header = ["structure", *columns.values()]
    rows = [[label, *(cell(row[key]) for key in columns)] for label, row in table.items()]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = "  ".join
    return "\n".join([line(h.rjust(w) for h, w in zip(header, widths)),
                      line("-" * w for w in widths),
                      *(line(c.rjust(w) for c, w in zip(r, widths)) for r in rows)])
