"""The tuning assistant's search (:func:`adrc_mj.linear.assistant.tune`): targets, a dense lattice of
tunings evaluated at once, and the feasible islands with their upper edges refined.

Search space: orders :data:`ORDERS`, ``k_eso`` in :data:`K_ESO_RANGE`, ``omega_cl`` over
:data:`OMEGA_DECADES` decades up to ``k_eso omega_cl ts = ESO_TOP`` (the ESO bandwidth
at most ``2 / ts``), ``b0`` by :func:`adrc_mj.linear.loopscreen.rule_b0`. Per order:

1. the lattice: ``k_eso`` in steps of :data:`K_STEP` times ``omega_cl`` log-spaced with
   :data:`OMEGA_PER_DECADE` points per decade (a ratio of 1.024 between neighbours), evaluated
   as one array (:class:`adrc_mj.linear.loopscreen.Lattice`; gain margin and stability only where the
   phase margin and noise pass), first on every :data:`COARSE`-th ``omega_cl`` of every order,
   then on all of them above the best edge found (less one coarse step): a narrower island
   can only matter above it;
2. islands: the runs of feasible ``omega_cl`` at each ``k_eso``; the upper edge of every one
   refined by :data:`BISECTIONS` bisections (log scale) towards the infeasible neighbour, all
   islands at once;
3. around each order's best island, ``k_eso`` in steps of ``K_STEP / 4`` (``omega_cl`` from
   2/3 of the best up), then step 2 again.

A candidate the lattice's grid does not resolve (:mod:`adrc_mj.linear.nyquist`) but that meets every
target there is decided by :func:`adrc_mj.linear.analysis.loop_analysis`.

Imports: loopscreen, validation; design and analysis where used.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj.linear.loopscreen import Evaluated, Lattice, TransferFunctionPlant, Prune, dead_time, u_noise_std
from adrc_mj.simulation.signals import SensorModel
from adrc_mj.core.validation import real, whole_periods

if TYPE_CHECKING:
    from adrc_mj.linear.analysis import LoopMargins
    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.core.protocols import LinearPlant

__all__ = ["Targets", "Island", "Found", "search", "CONSTRAINTS", "ORDERS", "K_ESO_RANGE",
           "U_NOISE_ACTUATOR_FRACTION", "MAX_DELAY_SAMPLES"]

#: Names of what can limit a tuning: the targets, stability, and the edge of the search space.
CONSTRAINTS = ("phase_margin", "gain_margin", "delay_margin", "u_noise", "stability",
               "search_range")
#: Orders tried when none is given.
ORDERS = (1, 2, 3, 4)
#: The observer-to-controller bandwidth ratios searched.
K_ESO_RANGE = (2.0, 10.0)
K_STEP = 0.25
OMEGA_DECADES = 4.0
OMEGA_PER_DECADE = 96
ESO_TOP = 2.0  # k_eso omega_cl ts at the top of the omega_cl range
BISECTIONS = 8
COARSE = 4  # the first pass takes every COARSE-th omega_cl
#: Largest std of u caused by the sensor, as a fraction of the actuator's half-range
#: ``(u_max - u_min) / 2``: a tuning above it is infeasible whatever the target (1 V on
#: +-10 V); a plant without finite limits has no such cap.
U_NOISE_ACTUATOR_FRACTION = 0.1
#: Largest dead time (plant and sensor, in samples) the assistant accepts.
MAX_DELAY_SAMPLES = 100_000
_CHUNK = 600_000  # candidates x frequencies per evaluation (cache-sized)


@dataclasses.dataclass(frozen=True)
class Targets:
    """The targets of a tuning: the one definition used by ``adrc-mj tune``,
    :func:`adrc_mj.linear.assistant.tune`, ``adrc-mj compare``, the registry and the envs
    (:data:`adrc_mj.linear.assistant.DEFAULT_TARGETS`).

    Attributes
    ----------
    phase_margin_deg : float
        Smallest phase margin (deg), > 0.
    gain_margin_db : float
        Smallest gain margin (dB), > 0, either way (``|20 log10 GM|``).
    delay_margin : float or None
        Smallest delay margin (s); None: no target.
    u_noise_std : float or None
        Largest std of u caused by the sensor's noise and quantisation (units of u, V on the
        rigs); None: only the actuator cap (:data:`U_NOISE_ACTUATOR_FRACTION`).
    """

    phase_margin_deg: float = 45.0
    gain_margin_db: float = 6.0
    delay_margin: float | None = None
    u_noise_std: float | None = 0.1

    def __post_init__(self) -> None:
        real("phase_margin_deg", self.phase_margin_deg, positive=True)
        if not self.phase_margin_deg < 180.0:
            raise ValueError(f"phase_margin_deg must be < 180 deg, got "
                             f"{self.phase_margin_deg!r}")
        real("gain_margin_db", self.gain_margin_db, positive=True)
        for name in ("delay_margin", "u_noise_std"):
            if getattr(self, name) is not None:
                real(name, getattr(self, name), positive=True)

    def u_noise_budget(self, u_min: float, u_max: float,
                       unit: str) -> tuple[float | None, str]:
        """The budget in effect on the std of u (units of u, None: none) and why: the target,
        capped at :data:`U_NOISE_ACTUATOR_FRACTION` of the actuator's half-range."""
        half = 0.5 * (u_max - u_min)
        cap = U_NOISE_ACTUATOR_FRACTION * half if math.isfinite(half) else None
        cap_text = (f"{100 * U_NOISE_ACTUATOR_FRACTION:g} % of the actuator's half-range "
                    f"{half:g} {unit}")
        if self.u_noise_std is None:
            return cap, (cap_text if cap is not None else
                         "none: no target and the plant states no actuator range")
        if cap is not None and cap < self.u_noise_std:
            return cap, f"the target {self.u_noise_std:g} {unit} capped at {cap_text}"
        return self.u_noise_std, "the target" + (
            f", {100 * self.u_noise_std / half:.3g} % of the actuator's half-range "
            f"{half:g} {unit}" if cap is not None else "")

    def shortfalls(self, pm: np.ndarray, gm: np.ndarray, dm: np.ndarray, noise: np.ndarray,
                   budget: float | None) -> dict[str, np.ndarray]:
        """Per target, target over achieved (<= 1: met; inf where not achieved at all; a gain
        margin of nan, not evaluated, counts 0)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            gm_db = np.abs(20.0 * np.log10(np.where(gm > 0, gm, 1.0)))
            gm_ratio = np.where(np.isnan(gm), 0.0,
                                np.where(gm > 0, _ratio(self.gain_margin_db, gm_db), np.inf))
            out = {"phase_margin": _ratio(self.phase_margin_deg, pm), "gain_margin": gm_ratio}
            if self.delay_margin is not None:
                out["delay_margin"] = _ratio(self.delay_margin, dm)
            if budget is not None:
                out["u_noise"] = np.where(np.isfinite(noise), noise / budget, np.inf)
        return out

    def met(self, m: LoopMargins, noise: float, budget: float | None) -> bool:
        """Whether one loop's exact margins and noise meet every target."""
        s = self.shortfalls(np.array(m.phase_margin_deg), np.array(m.gain_margin),
                            np.array(m.delay_margin), np.array(noise), budget)
        return bool(m.stable and all(v <= 1.0 for v in s.values()))

    def describe(self, budget: float | None = None, unit: str = "units of u") -> str:
        parts = [f"phase margin >= {self.phase_margin_deg:g} deg",
                 f"gain margin >= {self.gain_margin_db:g} dB"]
        if self.delay_margin is not None:
            parts.append(f"delay margin >= {self.delay_margin:g} s")
        if budget is not None:
            parts.append(f"u noise std <= {budget:g} {unit}")
        return ", ".join(parts)


def _ratio(need: float, have: np.ndarray) -> np.ndarray:
    """``need / have`` for positive quantities (have <= 0 or nan: inf; have inf: 0)."""
    have = np.asarray(have, dtype=float)
    ok = have > 0
    return np.where(ok, need / np.where(ok, have, 1.0), np.inf)


@dataclasses.dataclass(frozen=True)
class Island:
    """A run of feasible ``omega_cl`` at one order and ``k_eso``.

    Attributes
    ----------
    order : int
    k_eso : float
    omega_lo : float
        Lowest feasible lattice point of the run (rad/s).
    omega_hi : float
        Its upper edge (rad/s), refined by bisection: feasible on the lattice.
    binding : str
        What fails just above ``omega_hi`` (:data:`CONSTRAINTS`), ``search_range`` at the top
        of the omega_cl range or at an end of the k_eso range.
    above : str
        What fails just above ``omega_hi`` at this k_eso (``search_range`` at the top of the
        omega_cl range).
    """

    order: int
    k_eso: float
    omega_lo: float
    omega_hi: float
    binding: str
    above: str = ""

    def __post_init__(self) -> None:
        if not self.above:
            object.__setattr__(self, "above", self.binding)


@dataclasses.dataclass
class Found:
    """What :func:`search` found: the islands and the closest miss (for the refusal)."""

    lattice: Lattice
    linear: Any
    sensor: SensorModel
    observer: str
    orders: Sequence[int]
    islands: tuple[Island, ...] = ()
    closest: tuple[float, str, str] | None = None  # (worst shortfall, binding, description)

    def design(self, order: int, omega_cl: float, k_eso: float) -> ADRCDesign:
        """The design of a tuning, b0 by the rule (with the plant's gain)."""
        from adrc_mj.kernel.design import ADRCDesign

        b0 = float(self.lattice.evaluate(order, np.array([omega_cl]), np.array([k_eso])).b0[0])
        if not math.isfinite(b0):
            raise ValueError(f"b0 = |(j w_o)^n G(j w_o)| overflows at order {order}, omega_cl "
                             f"= {omega_cl:g} rad/s, k_eso = {k_eso:g}: the plant's "
                             f"high-frequency gain {self.lattice.gain:g} is too large")
        return ADRCDesign(order, b0, omega_cl, k_eso, self.lattice.ts, self.observer)

    def check(self, order: int, omega_cl: float,
              k_eso: float) -> tuple[ADRCDesign, LoopMargins, float]:
        """``(design, exact LoopMargins, u noise std)`` of a tuning: margins by
        :func:`adrc_mj.linear.analysis.loop_analysis` and the noise by
        :func:`adrc_mj.linear.assistant.u_noise_std` on the plant normalised to a unit
        high-frequency gain (with b0 scaled alike: the same loop), the noise scaled back."""
        from adrc_mj.linear import analysis

        design = self.design(order, omega_cl, k_eso)
        gain = abs(self.lattice.gain)
        scaled = design.replace(b0=design.b0 / gain)
        m = analysis.loop_analysis(self.linear, scaled)
        noise = u_noise_std(self.linear, scaled, dataclasses.replace(self.sensor, delay=0))
        return design, m, noise / gain

    def reached(self) -> dict[int, float | None]:
        """Per order, the highest island edge (None: no island)."""
        return {n: max((i.omega_hi for i in self.islands if i.order == n), default=None)
                for n in self.orders}

    def refusal(self, targets: Targets, budget: float | None, reason: str,
                unit: str = "units of u") -> str:
        """The message of a search in which no tuning met the targets."""
        which = (f"order {self.orders[0]}" if len(self.orders) == 1
                 else f"orders {self.orders[0]}-{self.orders[-1]}")
        if self.closest is None:
            return (f"no tuning of {which} with k_eso in {list(K_ESO_RANGE)} gives a stable "
                    f"loop on this plant's linear model: binding constraint stability (no "
                    f"stable tuning was found)")
        _, binding, text = self.closest
        return (f"no tuning of {which} meets the targets ({targets.describe(budget, unit)}; u "
                f"noise budget: {reason}): binding constraint {binding}; best tuning found: "
                f"{text} {unit}")


def search(plant: LinearPlant, sensor: SensorModel, ts: float, observer: str,
           targets: Targets, budget: float | None, orders: Sequence[int], k_eso: float | None,
           progress: Callable[[int, int], None] | None = None) -> Found:
    """Every feasible island of the search space (see the module docstring), with one BLAS
    thread (small matrices: more threads only contend on a loaded machine)."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    with threadpool_limits(1):
        return _search(plant, sensor, ts, observer, targets, budget, orders, k_eso, progress)


def _search(plant: LinearPlant, sensor: SensorModel, ts: float, observer: str,
            targets: Targets, budget: float | None, orders: Sequence[int], k_eso: float | None,
            progress: Callable[[int, int], None] | None) -> Found:
    tau = dead_time(plant, sensor, ts)
    whole_periods("dead time", tau, ts, maximum=MAX_DELAY_SAMPLES)  # plant + sensor delay
    ks = np.arange(K_ESO_RANGE[0], K_ESO_RANGE[1] + 1e-9, K_STEP) if k_eso is None \
        else np.array([k_eso])
    w_min = _omega_top(ts, float(ks.max())) * 10**-OMEGA_DECADES * 1e-3  # below crossovers
    lattice = Lattice(plant, sensor, ts, observer, w_min)
    linear = TransferFunctionPlant(lattice.G, ts, tau)  # the exact check's plant: the normalised model
    found = Found(lattice, linear, sensor, observer, orders)
    stage = _Stage(found, targets, budget, progress,  # total: an estimate (half the lattice)
                   len(orders) * ks.size * _omega_axis(ts, 2.0).size // 2)
    # 1: every COARSE-th omega_cl of the lattice; 2: the whole lattice above the best of 1
    islands = [i for n in orders for i in stage.run(n, ks, None, COARSE)]
    cut = max((i.omega_hi for i in islands), default=0.0) / 10 ** (COARSE / OMEGA_PER_DECADE)
    dense = [i for n in orders for i in stage.run(n, ks, cut or None, 1)]
    islands = _merged([i for i in islands if i.omega_hi < cut], dense, cut)
    for order in orders:  # 3: finer k_eso around each order's best
        best = max((i for i in islands if i.order == order), key=lambda i: i.omega_hi,
                   default=None)
        if best is not None and k_eso is None:
            fine = best.k_eso + K_STEP * np.arange(-3, 4) / 4.0
            fine = fine[(fine >= K_ESO_RANGE[0]) & (fine <= K_ESO_RANGE[1])
                        & (np.abs(np.remainder(fine - K_ESO_RANGE[0], K_STEP)) > 1e-9)]
            islands += stage.run(order, fine, best.omega_hi / 1.5, 1)
    if not islands:  # the refusal names the closest miss: evaluate every candidate fully
        stage.prune = None
        for order in orders:
            stage.run(order, ks, None, COARSE)
    found.islands = tuple(_at_k_ends(islands, k_eso is None))
    found.closest = stage.closest
    return found


def _merged(below: list[Island], above: list[Island], cut: float) -> list[Island]:
    """The islands of both passes, an island of the dense pass that starts at the cut taking
    the lower end of the coarse island it continues."""
    lower = {(i.order, i.k_eso): i.omega_lo for i in below}
    out = list(below)
    for i in above:
        start = lower.get((i.order, i.k_eso))
        out.append(i if start is None or i.omega_lo > cut * 1.1 else
                   dataclasses.replace(i, omega_lo=start))
    return out


def _at_k_ends(islands: list[Island], ranged: bool) -> list[Island]:
    """Islands at an end of the k_eso range are limited by the search range."""
    if not ranged:
        return islands
    return [dataclasses.replace(i, binding="search_range")
            if min(abs(i.k_eso - k) for k in K_ESO_RANGE) < 1e-9 else i for i in islands]


def _omega_top(ts: float, k: float) -> float:
    return ESO_TOP / (ts * k)


def _omega_axis(ts: float, k: float) -> np.ndarray:
    """The lattice's omega_cl at ``k_eso = k`` (rad/s), increasing."""
    points = int(OMEGA_DECADES * OMEGA_PER_DECADE) + 1
    return _omega_top(ts, k) * np.logspace(-OMEGA_DECADES, 0.0, points)


class _Stage:
    """Lattice evaluation and edge refinement for one order and a set of k_eso."""

    def __init__(self, found: Found, targets: Targets, budget: float | None,
                 progress: Callable[[int, int], None] | None, total: int) -> None:
        self.found, self.targets, self.budget = found, targets, budget
        self.progress, self.total, self.done = progress, total, 0
        self.closest: tuple[float, str, str] | None = None
        self.prune: Prune | None = Prune(
            targets.phase_margin_deg, -math.inf if targets.delay_margin is None
            else targets.delay_margin, math.inf if budget is None else budget)

    def judge(self, order: int, omega: np.ndarray, k: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
        """``(feasible, binding constraint index)`` of the candidates, in chunks."""
        lattice = self.found.lattice
        step = max(1, _CHUNK // lattice.w.size)
        ok, why = np.zeros(omega.size, bool), np.zeros(omega.size, int)
        for s in range(0, omega.size, step):
            ev = lattice.evaluate(order, omega[s:s + step], k[s:s + step], self.prune)
            ok[s:s + step], why[s:s + step] = self._decide(order, omega[s:s + step],
                                                           k[s:s + step], ev)
            self.done += min(step, omega.size - s)
            self.total = max(self.total, self.done)  # the estimate may run short
            if self.progress is not None:
                self.progress(self.done, self.total)
        return ok, why

    def _decide(self, order: int, omega: np.ndarray, k: np.ndarray,
                ev: Evaluated) -> tuple[np.ndarray, np.ndarray]:
        short = self.targets.shortfalls(ev.phase_margin_deg, ev.gain_margin, ev.delay_margin,
                                        ev.u_noise_std, self.budget)
        names = list(short)
        table = np.stack([short[n] for n in names], axis=1)
        worst = table.max(axis=1)
        numbers_met = (worst <= 1.0) & np.isfinite(ev.b0)  # b0 overflows: no design
        ok = numbers_met & ev.stable & ev.resolved
        for i in np.nonzero(numbers_met & ~ev.resolved)[0]:  # the grid cannot tell: exact
            ok[i] = self._exact(order, float(omega[i]), float(k[i]))
        why = np.where(numbers_met & ~ok, len(CONSTRAINTS) - 2,
                       np.array([CONSTRAINTS.index(n) for n in names])[table.argmax(axis=1)])
        self._note_closest(order, omega, k, ev, worst, table, names)
        return ok, why

    def _exact(self, order: int, omega: float, k: float) -> bool:
        design, m, noise = self.found.check(order, omega, k)
        return self.targets.met(m, noise, self.budget)

    def _note_closest(self, order: int, omega: np.ndarray, k: np.ndarray, ev: Evaluated,
                      worst: np.ndarray, table: np.ndarray, names: list[str]) -> None:
        usable = ev.stable & ev.resolved
        if not usable.any():
            return
        key = np.where(usable, worst, np.inf)
        i = int(np.argmin(key))
        if self.closest is not None and key[i] >= self.closest[0]:
            return
        gm = float(ev.gain_margin[i])
        gm_db = 20 * math.log10(gm) if gm > 0 else -math.inf
        text = (f"order {order}, omega_cl = {omega[i]:.4g} rad/s, k_eso = {k[i]:.3g}, "
                f"b0 = {ev.b0[i]:.4g}: phase margin {ev.phase_margin_deg[i]:.3g} deg, gain "
                f"margin {gm_db:.3g} dB, delay margin {ev.delay_margin[i]:.3g} s, u noise "
                f"std {ev.u_noise_std[i]:.3g}")
        self.closest = (float(key[i]), names[int(np.argmax(table[i]))], text)

    def run(self, order: int, ks: np.ndarray, omega_from: float | None,
            stride: int) -> list[Island]:
        """The islands at each of ``ks``, on every ``stride``-th omega_cl of the lattice (the
        top included), from ``omega_from`` up (None: all)."""
        axes = [_omega_axis(self.found.lattice.ts, float(k))[::-1][::stride][::-1] for k in ks]
        if omega_from is not None:
            axes = [a[a >= omega_from] for a in axes]
        omega = np.concatenate(axes)
        kk = np.concatenate([np.full(a.size, k) for a, k in zip(axes, ks)])
        ok, why = self.judge(order, omega, kk)
        starts = np.cumsum([0] + [a.size for a in axes])
        runs: list[tuple[float, float, float, float | None, int]] = []
        for r, (k, a) in enumerate(zip(ks, axes)):
            row_ok, row_why = ok[starts[r]:starts[r + 1]], why[starts[r]:starts[r + 1]]
            edges = np.diff(np.concatenate([[0], row_ok.astype(int), [0]]))
            for lo, hi in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1):
                above = None if hi + 1 == a.size else float(a[hi + 1])
                runs.append((float(k), float(a[lo]), float(a[hi]), above,
                             int(row_why[hi + 1]) if above is not None else -1))
        return self._refine(order, runs)

    def _refine(self, order: int,
                runs: list[tuple[float, float, float, float | None, int]]) -> list[Island]:
        """Bisect the upper edge of every run towards its infeasible neighbour, all at once."""
        inner = [i for i, r in enumerate(runs) if r[3] is not None]
        lo = np.array([runs[i][2] for i in inner])
        hi = np.array([runs[i][3] for i in inner], dtype=float)
        why = np.array([runs[i][4] for i in inner], dtype=int)
        k = np.array([runs[i][0] for i in inner])
        for _ in range(BISECTIONS if inner else 0):
            mid = np.sqrt(lo * hi)
            ok, w = self.judge(order, mid, k)
            lo, hi, why = np.where(ok, mid, lo), np.where(ok, hi, mid), np.where(ok, why, w)
        edge = {i: (float(lo[j]), CONSTRAINTS[int(why[j])]) for j, i in enumerate(inner)}
        return [Island(order, r[0], r[1], *edge.get(i, (r[2], "search_range")))
                for i, r in enumerate(runs)]
