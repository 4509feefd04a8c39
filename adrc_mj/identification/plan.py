"""Excitation plans: an input for an open-loop identification test on a rig.

A plan starts with ``rest`` seconds at u = 0 (the identification takes the rig's initial
angles from them) and then repeats one cycle: a multisine (Schroeder phases, every harmonic of ``1/period``
inside the band, zero mean) or a PRBS (random +-amplitude levels held for a clock period
of ``1 / (2.5 f_hi)``), then the friction steps: the input held at +-2, +-4 and +-8 times
the breakaway voltage ``R tau_c / (N K)``, where Coulomb friction dominates the speed. The
band is stated around the rig's characteristic frequency ``f_c`` (its linear model's
lightest resonance, or for a rig without one its fastest mechanical pole): ``[f_c / 10,
3 f_c]`` by default, clipped to ``[1 / period, 1 / (10 ts)]``. The peak stays within the
amplifier's range (default 30 % of the ctrlrange).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np

from adrc_mj.core.protocols import LinearPlant
from adrc_mj.core.validation import real

__all__ = ["Plan", "excitation", "characteristic_frequency"]

#: Multiples of the breakaway voltage in the friction steps.
FRICTION_LEVELS = (2.0, -2.0, 4.0, -4.0, 8.0, -8.0)


@dataclasses.dataclass(frozen=True)
class Plan:
    """An input signal and how it was made.

    Attributes
    ----------
    t, u : ndarray (N,)
        Sample times (s) and input (V), ``u[k]`` held over ``[t_k, t_k+1)``.
    signal : str
        ``"multisine"`` or ``"prbs"``.
    band : tuple of float
        Excited frequency band (Hz).
    f_c : float
        The rig's characteristic frequency (Hz) the band is centred on.
    amplitude : float
        Peak of the broadband part (V).
    step_levels : tuple of float
        Friction-step voltages (V).
    u_range : tuple of float
        The amplifier's range (ctrlrange, V).
    cycle : float
        Length of one broadband-plus-steps cycle (s).
    rest, period : float
        Leading rest (s) and the length of the broadband part of a cycle (s).
    """

    t: np.ndarray
    u: np.ndarray
    signal: str
    band: tuple[float, float]
    f_c: float
    amplitude: float
    step_levels: tuple[float, ...]
    u_range: tuple[float, float]
    cycle: float
    rest: float = 0.0
    period: float = 0.0

    def describe(self) -> str:
        """One paragraph for a summary."""
        return (f"{self.signal} over {self.band[0]:.3g}-{self.band[1]:.3g} Hz (around the "
                f"rig's characteristic frequency {self.f_c:.3g} Hz), peak {self.amplitude:.3g} V "
                f"within the amplifier's range [{self.u_range[0]:g}, {self.u_range[1]:g}] V;\n"
                f"friction steps at {', '.join(f'{v:+.3g}' for v in self.step_levels)} V; "
                f"cycle {self.cycle:g} s, {self.t.size} samples at {self.t[1] - self.t[0]:g} s")


def characteristic_frequency(plant: LinearPlant) -> float:
    """``f_c`` (Hz) of a plant's linear model: its lightest-damped complex pole pair's
    natural frequency, or without one its fastest nonzero real pole."""
    import control

    poles = np.asarray(control.poles(plant.linear_model()))
    poles = poles[np.abs(poles) > 1e-9]
    if poles.size == 0:
        raise ValueError("the rig's linear model has only poles at 0: no frequency to "
                         "centre the band on; give band=(f_lo, f_hi)")
    complex_ = poles[np.abs(poles.imag) > 1e-9]
    if complex_.size:
        zeta = -complex_.real / np.abs(complex_)
        return float(np.abs(complex_[np.argmin(zeta)]) / (2 * math.pi))
    return float(np.max(np.abs(poles)) / (2 * math.pi))


def _multisine(n: int, ts: float, band: tuple[float, float]) -> np.ndarray:
    """One period (n samples) of a unit-peak Schroeder multisine over ``band`` (Hz)."""
    period = n * ts
    k = np.arange(math.ceil(band[0] * period), math.floor(band[1] * period) + 1)
    k = k[k > 0]
    if k.size == 0:
        raise ValueError(f"band {band} Hz holds no harmonic of 1/period = {1 / period:g} Hz")
    phase = -math.pi * k * (k - 1) / k.size  # Schroeder's low-crest-factor phases
    t = np.arange(n) * ts
    x = np.cos(2 * math.pi * np.outer(t, k) / period + phase).sum(axis=1)
    return x / np.max(np.abs(x))


def _prbs(n: int, ts: float, f_hi: float, rng: np.random.Generator) -> np.ndarray:
    """n samples of random +-1 levels held for the clock period ``1 / (2.5 f_hi)``."""
    hold = max(1, int(round(1.0 / (2.5 * f_hi * ts))))
    levels = rng.choice([-1.0, 1.0], size=n // hold + 1)
    return np.repeat(levels, hold)[:n]


def excitation(model: str | os.PathLike[str], *, duration: float = 20.0, ts: float = 1e-3,
               signal: str = "multisine", band: tuple[float, float] | None = None,
               amplitude: float | None = None, period: float = 2.0,
               step_time: float = 0.25, rest: float = 0.2, seed: int = 0) -> Plan:
    """An excitation plan for the rig ``model``.

    Parameters
    ----------
    model : str or path-like
        Bundled model name or MJCF file (a MujocoPlant layout).
    duration : float
        Length of the plan (s).
    ts : float
        Sample period (s).
    signal : {"multisine", "prbs"}
    band : (float, float), optional
        Frequency band (Hz); default ``[f_c / 10, 3 f_c]`` clipped (module docstring).
    amplitude : float, optional
        Peak of the broadband part (V); default 30 % of the ctrlrange's smaller side.
    period : float
        Length of the broadband part of a cycle (s); the multisine's period.
    step_time : float
        How long each friction step is held (s).
    rest : float
        Leading time at u = 0 (s).
    seed : int
        PRBS seed.
    """
    from adrc_mj.identification.params import nominal_values, rig_names
    from adrc_mj.plants import MujocoPlant

    duration = real("duration", duration, positive=True)
    ts = real("ts", ts, positive=True)
    period = real("period", period, positive=True)
    step_time = real("step_time", step_time, positive=True)
    if signal not in ("multisine", "prbs"):
        raise ValueError(f"signal must be 'multisine' or 'prbs', got {signal!r}")
    plant = MujocoPlant(model, output="angle" if _is_dc(model) else "load_angle", control_dt=ts)
    u_lo, u_hi = plant.u_min, plant.u_max
    if not (math.isfinite(u_lo) and math.isfinite(u_hi)):
        raise ValueError("the model's actuator has no ctrlrange: give amplitude=VOLTS")
    f_c = characteristic_frequency(plant)
    if band is None:
        band = (max(f_c / 10, 1 / period), min(3 * f_c, 1 / (10 * ts)))
    lo, hi = (real(f"band[{i}]", b, positive=True) for i, b in enumerate(band))
    if not lo < hi <= 0.5 / ts:
        raise ValueError(f"band must be (f_lo, f_hi) with f_lo < f_hi <= Nyquist "
                         f"{0.5 / ts:g} Hz, got {band}")
    limit = min(-u_lo, u_hi)
    amplitude = 0.3 * limit if amplitude is None else real("amplitude", amplitude,
                                                           positive=True)
    if amplitude > limit:
        raise ValueError(f"amplitude {amplitude:g} V exceeds the amplifier's range "
                         f"[{u_lo:g}, {u_hi:g}] V")
    m = plant.model
    names = rig_names(m)
    nominal = nominal_values(m, names)
    act = m.actuator(names.actuator)
    breakaway = nominal["resistance"] * nominal["friction"] / (act.gear[0] * act.gainprm[1])
    levels = tuple(float(np.clip(f * breakaway, u_lo, u_hi)) for f in FRICTION_LEVELS)
    n_broad, n_step = int(round(period / ts)), int(round(step_time / ts))
    rng = np.random.default_rng(seed)
    rest = real("rest", rest, nonnegative=True)
    cycles = [np.zeros(int(round(rest / ts)))]
    for _ in range(int(math.ceil(duration / (period + len(levels) * step_time))) + 1):
        broad = _multisine(n_broad, ts, (lo, hi)) if signal == "multisine" else \
            _prbs(n_broad, ts, hi, rng)
        cycles += [amplitude * broad, np.repeat(levels, n_step)]
    n = int(round(duration / ts))
    u = np.concatenate(cycles)[:n]
    return Plan(t=np.arange(n) * ts, u=u, signal=signal, band=(lo, hi), f_c=f_c,
                amplitude=amplitude, step_levels=levels, u_range=(u_lo, u_hi),
                cycle=period + len(levels) * step_time, rest=rest, period=period)


def _is_dc(model: Any) -> bool:
    """True if the model has the DC-motor layout (hinge ``shaft``, no hinge ``load``)."""
    from adrc_mj.identification.params import rig_names
    from adrc_mj.plants.mujoco_plant import _load

    return rig_names(_load(model)[0]).tendon is None
