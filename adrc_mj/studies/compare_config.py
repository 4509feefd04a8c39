"""The configuration of ``adrc-mj compare`` as plain data (:class:`CompareConfig`), resolved
by :func:`adrc_mj.studies.compare.resolve`."""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["CompareConfig"]


@dataclasses.dataclass(frozen=True)
class CompareConfig:
    """Configuration of one comparison, plain data. ``None`` means the model's default
    (:data:`adrc_mj.studies.registry.MODELS`), filled in by :func:`resolve`.

    Parameters
    ----------
    plant : str
        ``two_mass`` (default), ``two_mass_vertical``, ``dc_motor`` (MuJoCo) or ``GP1``,
        ``GP2``, ``GP3`` (the paper's LTI plants).
    output : str or None
        Controlled output (MuJoCo: ``load_angle``, ``motor_angle``, ``angle``, ``speed``).
    structures : tuple of str
        Case labels: ``oADRC-A``, ``oADRC-A1``, ..., ``oADRC-B``, ``eADRC``, and ``PID``.
    order : int or None
        ADRC order (MuJoCo: the tuning assistant's choice among 1-4; LTI: the plant's order).
    omega_cl, k_eso, b0 : float or None
        Tuning (rad/s, ratio, (output unit)/s^order per unit of u). Default: the model's
        tuning rule at the order (MuJoCo: the tuning assistant for
        :data:`adrc_mj.studies.registry.DESIGN_TARGETS`; LTI: the paper's, 3, 8, 1 for GP1 and GP2,
        2.5, 5, 1 for GP3).
    ts : float
        Sample period (s).
    duration : float or None
        Run length (s).
    step_times, step_levels : tuple of float or None
        Reference: steps to ``step_levels`` (output unit) at ``step_times`` (s), each
        filtered by ``1/(step_tau s + 1)^order``.
    step_tau : float or None
        Reference filter time constant (s).
    load_times, loads : tuple of float or None
        Load-torque steps (N m, MuJoCo) or plant-input disturbance steps (units of u, LTI):
        increments at the given times (s).
    noise_std, noise_start : float or None
        Gaussian sensor noise std (output unit) and its start (s).
    resolution : float or None
        Sensor quantization step (output unit; MuJoCo default one count of a 4096-count
        encoder), 0 = off.
    disturbances : tuple of adrc_mj.simulation.disturbances.Disturbance or None
        Load models added to the load steps (:mod:`adrc_mj.studies.scenario_text`: OU, sine, ramp,
        random steps, cogging; unit of ``loads``); None: the model's (none).
    outlier_rate, outlier_std, dropout_rate, dropout_length : float or None
        Sensor faults (1/s, output unit, 1/s, s); None: the model's (none).
    changes : tuple of adrc_mj.simulation.disturbances.PlantChange or None
        Plant parameters changed during the runs (MuJoCo plants); None: the model's (none).
    seed : int
        First noise seed.
    seeds : int
        Number N of noise seeds, ``seed`` to ``seed + N - 1``.
    rate_limit : float or None
        Largest rate of change of every ADRC's u (units of u per second, e.g. V/s); None: no
        limit. PID ignores it.
    form : {"positional", "incremental"} or None
        Realisation of every ADRC's state-space law (None: positional). PID ignores it.
    c_controllers : tuple of str
        Folders of C controllers (:func:`adrc_mj.agents.sil.load_c`: the exporter's files or any C
        with its ABI), each run in the loop like a structure, labelled ``C:...``.
    c_delay : bool
        Apply the C controllers' u one sample late (:class:`adrc_mj.agents.sil.OneSampleDelay`).
    controllers : tuple of str
        A user's controllers, ``module:factory[:label]`` (:mod:`adrc_mj.agents.custom`).
    model_file, actuator, load_joint : str or None
        A user's MJCF rig instead of ``plant`` (:func:`adrc_mj.studies.user_model.user_model`):
        ``output`` then names ``JOINT[:angle|:speed]``.
    allow_unstable_plant : bool
        Accept a rig whose passive dynamics are unstable or not at rest.
    """

    plant: str = "two_mass"
    output: str | None = None
    structures: tuple[str, ...] = ("oADRC-A", "oADRC-B", "eADRC")
    order: int | None = None
    omega_cl: float | None = None
    k_eso: float | None = None
    b0: float | None = None
    ts: float = 1e-3
    duration: float | None = None
    step_times: tuple[float, ...] | None = None
    step_levels: tuple[float, ...] | None = None
    step_tau: float | None = None
    load_times: tuple[float, ...] | None = None
    loads: tuple[float, ...] | None = None
    noise_std: float | None = None
    noise_start: float | None = None
    resolution: float | None = None
    disturbances: tuple[Any, ...] | None = None
    outlier_rate: float | None = None
    outlier_std: float | None = None
    dropout_rate: float | None = None
    dropout_length: float | None = None
    changes: tuple[Any, ...] | None = None
    seed: int = 0
    seeds: int = 16
    rate_limit: float | None = None
    form: str | None = None
    c_controllers: tuple[str, ...] = ()
    c_delay: bool = False
    controllers: tuple[str, ...] = ()
    model_file: str | None = None
    actuator: str | None = None
    load_joint: str | None = None
    allow_unstable_plant: bool = False
