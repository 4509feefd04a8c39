"""Typed results of the paper reproduction: the contract between the experiments
(:mod:`adrc_mj.studies.paper.experiments`), the claims and summary and the figures.

Every result is a frozen dataclass whose field names are the keys of ``results.json``;
:func:`document` assembles the file's top level and :func:`adrc_mj.core.serialize.to_plain` does
the rest. A metric of a configuration that was not simulated (unstable) is None (null in the
JSON); so is its curve.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any

from adrc_mj.linear.analysis import LoopMargins

__all__ = ["Config", "ScenarioConfig", "ContinuousConfig", "Margins", "TableMargins",
           "ContinuousMargins", "Curve", "TrackingCurve", "SineCurve", "ReferenceCurve",
           "Entry", "SweepPoint", "StepTestEntry", "SineEntry", "Sweep", "Selection", "Sweeps",
           "StableSweeps", "Fig4Case", "Fig4Panel", "Spread", "Superposition",
           "FrequencyEqualities", "PolyDegrees", "Degrees", "TableTuning", "TableCheck",
           "Table2Check", "Structure", "StabilityMap", "Crosscheck", "StabilityMaps",
           "Experiments", "Claim", "Branch", "MetricDefinition", "Meta", "PerCallCost",
           "Runtime", "Reproduction", "measured", "sweep_entries", "document"]

def measured(value: float | None) -> float:
    """``value`` of a simulated configuration; ValueError if it was not simulated (None)."""
    if value is None:
        raise ValueError("value must be a measured number, got None (the configuration is "
                         "unstable and was not simulated)")
    return value


# --- configurations and margins -------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Config:
    """One discrete loop of the reproduction (``case`` may join several labels by ``/``)."""

    plant: str
    case: str
    omega_cl: float
    k_eso: float
    b0: float
    ts: float
    observer: str
    order: int

    @property
    def tuning(self) -> tuple[str, float, float]:
        """``(plant, omega_cl, k_eso)``: what every case at this tuning shares."""
        return self.plant, self.omega_cl, self.k_eso


@dataclasses.dataclass(frozen=True)
class ScenarioConfig(Config):
    """A simulated configuration: the loop and its scenario (``signals.to_dict`` form)."""

    scenario: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class ContinuousConfig:
    """The paper's continuous (s-domain) ADRC on one plant."""

    plant: str
    omega_cl: float
    k_eso: float
    b0: float
    ts: None
    controller: str


@dataclasses.dataclass(frozen=True)
class Margins(LoopMargins):
    """Stability margins of one loop: the fields of :class:`adrc_mj.linear.analysis.LoopMargins`."""

    @classmethod
    def of(cls, loop: Any) -> Margins:
        """The margins of an :func:`adrc_mj.linear.analysis.loop_analysis` result."""
        return cls(**{f.name: getattr(loop, f.name) for f in dataclasses.fields(Margins)})


@dataclasses.dataclass(frozen=True)
class TableMargins(Margins):
    """Margins of one case at the paper's tuning, with its configuration."""

    config: Config


@dataclasses.dataclass(frozen=True)
class ContinuousMargins(Margins):
    """Margins of the continuous ADRC, with its configuration."""

    config: ContinuousConfig


# --- time-domain entries ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Curve:
    """A decimated run (6 significant digits)."""

    t: tuple[float, ...]
    y: tuple[float, ...]
    u: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class TrackingCurve(Curve):
    """A decimated run with its reference."""

    r: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class SineCurve(TrackingCurve):
    """A decimated run with its reference and tracking error."""

    e: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class ReferenceCurve:
    """The reference of a sweep."""

    t: tuple[float, ...]
    r: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class Entry:
    """One configuration: loop, margins and whether it is stable (simulated only if so)."""

    config: ScenarioConfig
    margins: Margins
    stable: bool


@dataclasses.dataclass(frozen=True)
class SweepPoint(Entry):
    """One point of a Fig. 5/6 sweep (metrics over 0-10 s)."""

    overshoot_pct: float | None = None
    settling_time_s: float | None = None
    iae: float | None = None
    u_peak: float | None = None
    control_energy: float | None = None
    curve: Curve | None = None
    rise_time_s: float | None = None  # 10-90 % (adrc_mj.simulation.metrics.rise_time)


@dataclasses.dataclass(frozen=True)
class StepTestEntry(Entry):
    """One case of Fig. 7/8 (step 0-10 s, disturbance 10-15 s, noise 15-20 s)."""

    overshoot_pct: float | None = None
    settling_time_s: float | None = None
    iae: float | None = None
    u_peak: float | None = None
    disturbance_peak: float | None = None
    disturbance_recovery_s: float | None = None
    u_noise_std: float | None = None
    control_energy: float | None = None
    curve: TrackingCurve | None = None
    rise_time_s: float | None = None  # 10-90 % over the step window


@dataclasses.dataclass(frozen=True)
class SineEntry(Entry):
    """One case of Fig. 11 (r = sin t, 30 s)."""

    iae: float | None = None
    error_amplitude: float | None = None
    error_amplitude_g_er: float | None = None
    u_peak: float | None = None
    control_energy: float | None = None
    curve: SineCurve | None = None


# --- sweeps (Figs. 5-6) -------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Sweep:
    """One parameter sweep: the varied parameter (``varied``, "k_eso" or "omega_cl") holds
    the tuple of values, the other one the fixed value; ``cases`` one point per value."""

    omega_cl: float | tuple[float, ...]
    k_eso: float | tuple[float, ...]
    varied: str
    cases: dict[str, tuple[SweepPoint, ...]]
    reference: ReferenceCurve
    stable: bool

    def __post_init__(self) -> None:
        if self.varied not in ("k_eso", "omega_cl"):
            raise ValueError(f"varied must be 'k_eso' or 'omega_cl', got {self.varied!r}")
        if not isinstance(getattr(self, self.varied), tuple) or isinstance(
                getattr(self, self.fixed_name), tuple):
            raise ValueError(f"{self.varied} (varied) must be a tuple and {self.fixed_name} a "
                             f"number, got {self.omega_cl!r}, {self.k_eso!r}")

    @property
    def fixed_name(self) -> str:
        """The parameter held fixed."""
        return "omega_cl" if self.varied == "k_eso" else "k_eso"

    @property
    def values(self) -> tuple[float, ...]:
        """The varied parameter's values."""
        values = getattr(self, self.varied)
        assert isinstance(values, tuple)  # checked in __post_init__
        return values

    @property
    def fixed(self) -> float:
        """The fixed parameter's value."""
        fixed = getattr(self, self.fixed_name)
        assert not isinstance(fixed, tuple)  # checked in __post_init__
        return float(fixed)


@dataclasses.dataclass(frozen=True)
class Selection:
    """How a stable variant of the sweeps was chosen."""

    rule: str
    omega_cl_keso_sweep: float
    omega_cl_max_at_k_eso: dict[str, float]


@dataclasses.dataclass(frozen=True)
class Sweeps:
    """Fig. 5 or 6: the k_eso and the omega_cl sweep of one plant."""

    plant: str
    metric_window_s: tuple[float, float]
    keso_sweep: Sweep
    omega_sweep: Sweep

    @property
    def stable(self) -> bool:
        """Whether every tuning of both sweeps is stable."""
        return self.keso_sweep.stable and self.omega_sweep.stable

    def sweeps(self) -> dict[str, Sweep]:
        """``{"keso_sweep": ..., "omega_sweep": ...}``."""
        return {"keso_sweep": self.keso_sweep, "omega_sweep": self.omega_sweep}


@dataclasses.dataclass(frozen=True)
class StableSweeps(Sweeps):
    """A stable variant of Fig. 5 or 6."""

    selection: Selection


def sweep_entries(figures: Mapping[str, Sweeps]) -> Iterator[tuple[str, str, str, SweepPoint]]:
    """Every sweep point of ``figures`` as ``(figure, sweep, case, point)``."""
    for fig, sweeps in figures.items():
        for name, sweep in sweeps.sweeps().items():
            for label, points in sweep.cases.items():
                for point in points:
                    yield fig, name, label, point


# --- frequency domain -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Fig4Case:
    """|G_ER| of one case in dB (None when the loop is unstable)."""

    margins: Margins
    stable: bool
    w_rad_s: tuple[float, ...] | None
    g_er_db: tuple[float, ...] | None
    formal_g_er_db: tuple[float, ...] | None = None  # the formula on an unstable loop


@dataclasses.dataclass(frozen=True)
class Fig4Panel:
    """One panel of Fig. 4."""

    config: Config
    cases: dict[str, Fig4Case]
    stable: bool


@dataclasses.dataclass(frozen=True)
class Spread:
    """Largest deviation of any case from the first relative to the first one's peak."""

    peak: float
    max_rel_deviation: float


@dataclasses.dataclass(frozen=True)
class Superposition:
    """Responses to the disturbance alone and the noise alone, compared across cases."""

    config: ScenarioConfig
    disturbance_y: Spread
    disturbance_u: Spread
    noise_u: Spread
    noise_y: Spread


@dataclasses.dataclass(frozen=True)
class FrequencyEqualities:
    """Largest relative difference across cases of G_OL, G_YD and G_UN."""

    config: Config
    g_ol: float
    g_yd: float
    g_un: float


@dataclasses.dataclass(frozen=True)
class PolyDegrees:
    """Degrees of a transfer function and its poles at s = 0."""

    num: int
    den: int
    poles_at_0: int


@dataclasses.dataclass(frozen=True)
class Degrees:
    """Degrees of G_FB, G_BAR_PF, G~PF, G_FF of one order, and |G_FF(0)|."""

    fb: PolyDegrees
    pf_bar: PolyDegrees
    pf_tilde: PolyDegrees
    ff: PolyDegrees
    ff_at_0: float


@dataclasses.dataclass(frozen=True)
class TableTuning:
    """The tuning of a table check."""

    omega_cl: float
    k_eso: float
    b0: float


@dataclasses.dataclass(frozen=True)
class TableCheck:
    """A G_FB denominator as printed in a table against the derived one (s^n ... s^1)."""

    derived: tuple[float, ...]
    printed: tuple[float, ...]
    config: TableTuning


@dataclasses.dataclass(frozen=True)
class Table2Check(TableCheck):
    """Table 2's check, with the coefficient the derivation gives (k1 + l1)."""

    k1_plus_l1: float


@dataclasses.dataclass(frozen=True)
class Structure:
    """Sect. 3.1 and 3.3 in numbers."""

    g_fb_max_rel_difference: dict[str, float]
    degrees: dict[str, Degrees]
    table2_fb_den: Table2Check
    table3_fb_den: TableCheck


@dataclasses.dataclass(frozen=True)
class StabilityMap:
    """Phase margin (deg) and stability over ``k_eso x omega_cl`` (rows: k_eso)."""

    plant: str
    omega_cl: tuple[float, ...]
    k_eso: tuple[float, ...]
    phase_margin_deg: tuple[tuple[float, ...], ...]
    stable: tuple[tuple[bool, ...], ...]
    frequency_points: int
    seconds_per_point: float


@dataclasses.dataclass(frozen=True)
class Crosscheck:
    """The map against loop_analysis at the sweep tunings on its grid."""

    points: int
    stability_flag_mismatches: int
    max_phase_margin_difference_deg: float


@dataclasses.dataclass(frozen=True)
class StabilityMaps:
    """The maps per plant, their cross-check and the GP1 stability limit."""

    maps: dict[str, StabilityMap]
    crosscheck: Crosscheck
    omega_cl_stability_limit: dict[str, float]


# --- everything -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Experiments:
    """Every experiment of the paper; a ``*_stable_variant`` is None where not needed."""

    margins: dict[str, dict[str, TableMargins]]
    margins_continuous: dict[str, ContinuousMargins]
    fig4: dict[str, Fig4Panel]
    fig4a_stable_variant: dict[str, Fig4Panel] | None
    superposition: dict[str, Superposition]
    fig5: Sweeps
    fig5_stable_variant: StableSweeps | None
    fig6: Sweeps
    fig6_stable_variant: StableSweeps | None
    fig7: dict[str, StepTestEntry]
    fig7_stable_variant: dict[str, StepTestEntry] | None
    fig8: dict[str, StepTestEntry]
    fig8_stable_variant: dict[str, StepTestEntry] | None
    fig11: dict[str, SineEntry]
    frequency_equalities: dict[str, FrequencyEqualities]
    structure: Structure
    stability_map: StabilityMaps
    stages_s: dict[str, float]
    loop_analysis_configurations: int
    continuous: dict[str, Any]  # figure -> evidence_results.ContinuousRuns
    literal_eadrc: Any  # evidence_results.LiteralEvidence
    order_test: Any  # evidence_results.OrderTest
    loop_metrics: dict[str, Any]  # plant -> evidence_results.LoopMetrics

    def sweep_figures(self) -> dict[str, Sweeps]:
        """The sweep figures present, in the order fig5, its variant, fig6, its variant."""
        figs = {"fig5": self.fig5, "fig5_stable_variant": self.fig5_stable_variant,
                "fig6": self.fig6, "fig6_stable_variant": self.fig6_stable_variant}
        return {k: v for k, v in figs.items() if v is not None}

    def step_test_figures(self) -> dict[str, dict[str, StepTestEntry]]:
        """The step-test figures present: fig7, its variant, fig8, its variant."""
        figs = {"fig7": self.fig7, "fig7_stable_variant": self.fig7_stable_variant,
                "fig8": self.fig8, "fig8_stable_variant": self.fig8_stable_variant}
        return {k: v for k, v in figs.items() if v is not None}

    def step_tests(self) -> dict[str, dict[str, StepTestEntry]]:
        """The stable step tests: each figure, or its variant where it is unstable."""
        out = {}
        for fig, variant in (("fig7", self.fig7_stable_variant),
                             ("fig8", self.fig8_stable_variant)):
            cases = getattr(self, fig)
            if all(e.stable for e in cases.values()):
                out[fig] = cases
            elif variant is not None:
                out[f"{fig}_stable_variant"] = variant
        return out

    def fig4_panels(self) -> list[tuple[str, Fig4Panel]]:
        """(name, panel) of the stable Fig. 4 panels: GP1 (its variant where needed), GP2."""
        gp1 = (("fig4a_stable_variant", self.fig4a_stable_variant["GP1"])
               if self.fig4a_stable_variant is not None else ("fig4.GP1", self.fig4["GP1"]))
        return [p for p in (gp1, ("fig4.GP2", self.fig4["GP2"])) if p[1].stable]

    def stable_points(self, figs: tuple[str, ...]) -> list[tuple[str, str, dict[str, SweepPoint]]]:
        """Sweep points of ``figs`` with every case stable: (figure, sweep, {case: point})."""
        out = []
        present = self.sweep_figures()
        for fig in figs:
            if fig not in present:
                continue
            for name, sweep in present[fig].sweeps().items():
                labels = list(sweep.cases)
                for i in range(len(sweep.cases[labels[0]])):
                    point = {label: sweep.cases[label][i] for label in labels}
                    if all(e.stable for e in point.values()):
                        out.append((fig, name, point))
        return out


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of the paper with its measured evidence and verdict."""

    id: str
    section: str
    claim: str
    verdict: str
    evidence: str
    key_numbers: str = ""  # the numbers that decide it, where it does not hold


@dataclasses.dataclass(frozen=True)
class Branch:
    """One branch of Fig. 10's decision tree."""

    question: str
    order: int
    available_derivatives: int
    transient_shaping_first: bool
    label: str
    structure: str
    modules: tuple[int, ...]
    reasons: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class MetricDefinition:
    """How a metric is defined and over which window."""

    definition: str
    window: str


@dataclasses.dataclass(frozen=True)
class Meta:
    """What produced the results."""

    paper: str
    grid: str
    ts: float
    b0: float
    observer: str
    pm_min_deg_of_stable_variants: float
    json: str
    metric_definitions: dict[str, MetricDefinition]


@dataclasses.dataclass(frozen=True)
class PerCallCost:
    """Median cost (ms) of one call per plant."""

    loop_analysis: dict[str, float]
    map_point: dict[str, float]


@dataclasses.dataclass(frozen=True)
class Runtime:
    """Wall-clock times (s) of the stages and the whole run, and per-call costs."""

    stages: dict[str, float]
    per_call_ms: PerCallCost
    total: float


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """One reproduction: experiments, claims, decision tree, figures written, timing."""

    meta: Meta
    experiments: Experiments
    claims: tuple[Claim, ...]
    decision_tree: tuple[Branch, ...]
    figures: dict[str, str]
    runtime: Runtime
    assumptions: tuple[dict[str, str], ...] = ()
    inconsistencies: tuple[dict[str, str], ...] = ()


def document(rep: Reproduction) -> dict[str, Any]:
    """The top level of ``results.json`` (before :func:`adrc_mj.core.serialize.to_plain`): stable
    variants only where computed, the stability maps by plant next to their cross-check."""
    x = rep.experiments
    sm = x.stability_map
    variants = {name: getattr(x, name) for name in (
        "fig5_stable_variant", "fig6_stable_variant", "fig7_stable_variant",
        "fig8_stable_variant", "fig4a_stable_variant")}
    out: dict[str, Any] = {
        "meta": rep.meta, "margins": x.margins, "margins_continuous": x.margins_continuous,
        "fig4": x.fig4, "superposition": x.superposition,
        "fig5": x.fig5, "fig5_stable_variant": variants["fig5_stable_variant"],
        "fig6": x.fig6, "fig6_stable_variant": variants["fig6_stable_variant"],
        "fig7": x.fig7, "fig7_stable_variant": variants["fig7_stable_variant"],
        "fig8": x.fig8, "fig8_stable_variant": variants["fig8_stable_variant"],
        "fig4a_stable_variant": variants["fig4a_stable_variant"], "fig11": x.fig11,
        "frequency_equalities": x.frequency_equalities, "structure": x.structure,
        "stability_map": {**sm.maps, "crosscheck": sm.crosscheck,
                          "omega_cl_stability_limit": sm.omega_cl_stability_limit},
        "continuous": x.continuous, "literal_eadrc": x.literal_eadrc,
        "order_test": x.order_test, "loop_metrics": x.loop_metrics,
        "assumptions": rep.assumptions, "inconsistencies": rep.inconsistencies,
        "runtime_s": rep.runtime, "loop_analysis_configurations": x.loop_analysis_configurations,
        "claims": rep.claims, "decision_tree": rep.decision_tree, "figures": rep.figures,
    }
    return {k: v for k, v in out.items() if not (k in variants and v is None)}
