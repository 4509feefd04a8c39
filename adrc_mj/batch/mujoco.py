"""N MuJoCo plants (lanes) stepped together on a thread pool: :class:`BatchMujocoPlant`.

Each lane is one :class:`adrc_mj.plants.MujocoPlant`: the same compiled model, the same
voltage (ctrl, clipped to the ctrlrange) and load torque (``qfrc_applied`` on the load joint)
held over one control period of ``n_substeps`` physics steps, the same outputs read from
``qpos``/``qvel`` at the end of the period. The lanes run on mujoco 4's C-level batch
(:class:`mujoco.batch.Batch`): each lane is a row of ``mjSTATE_INTEGRATION`` state (time,
qpos, qvel, act, warm start, ctrl, applied forces), loaded into one MjData per thread for a
call of ``n_substeps`` ``mj_step``, so a lane is bitwise the scalar plant at any thread count.
Unlike a per-period ``mujoco.rollout`` (whose states, ``mjSTATE_FULLPHYSICS``, leave out the
solver's warm start, and which stops a warned lane silently), the batch keeps every lane's
whole state between calls and counts MuJoCo's warnings per lane.

Lanes may run different models: parameter overrides (:data:`PARAMETERS`) are applied to the
MJCF through :class:`mujoco.MjSpec` and compiled, one model per distinct set of overrides.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from adrc_mj.plants.layout import Layout
from adrc_mj.plants.mujoco_plant import BUNDLED_MODELS, MujocoPlant
from adrc_mj.plants.parameters import axis_inertia as _axis_inertia
from adrc_mj.core.validation import integer, real

__all__ = ["BatchMujocoPlant", "PARAMETERS", "Parameter"]

_NUMBER = 1  # column of mjWarningStat.number in Batch.warning (lastinfo, number)
_Key = tuple[tuple[str, float], ...]  # a lane's overrides, sorted


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A named model parameter a lane can override.

    Attributes
    ----------
    unit : str
    element : str
        The MJCF element and attribute it sets.
    positive : bool
        True: the value must be > 0, False: >= 0.
    two_mass : bool
        Only for two-mass models (the tendon ``shaft``).
    apply : callable
        ``apply(spec, value, base)`` writes the value into the MjSpec; ``base`` is the
        unmodified scalar plant.
    """

    unit: str
    element: str
    positive: bool
    two_mass: bool
    apply: Callable[[Any, float, MujocoPlant], None]


def _layout(base: MujocoPlant) -> Layout:
    """The base's bundled layout (lanes with parameter overrides have one: checked by
    :func:`_check_lane_params`)."""
    layout = base.layout
    assert layout is not None
    return layout


def _set_load_inertia(spec: Any, value: float, base: MujocoPlant) -> None:
    """Scale the load body's mass distribution by ``value / J``: its explicit ``<inertial>``
    (mass and inertia) or else its geoms' masses (densities for geoms without a mass)."""
    factor = value / _axis_inertia(base)
    body = spec.joint(_layout(base).load_joint).parent
    if body.explicitinertial:
        body.mass *= factor
        body.inertia = np.asarray(body.inertia) * factor
        body.fullinertia = np.asarray(body.fullinertia) * factor
        return
    for geom in body.geoms:
        if math.isnan(geom.mass):
            geom.density *= factor
        else:
            geom.mass *= factor


def _setter(element: Callable[[Any, MujocoPlant], Any],
            field: str) -> Callable[[Any, float, MujocoPlant], None]:
    """``apply`` writing ``field`` of the spec element ``element(spec, base)``; of an array
    field (MjSpec keeps damping, stiffness and gainprm as coefficient arrays) entry 0."""
    def apply(spec: Any, value: float, base: MujocoPlant) -> None:
        target = element(spec, base)
        if isinstance(getattr(target, field), np.ndarray):
            getattr(target, field)[0] = value
        else:
            setattr(target, field, value)
    return apply


def _shaft(spec: Any, base: MujocoPlant) -> Any:
    return spec.tendon("shaft")


def _motor_joint(spec: Any, base: MujocoPlant) -> Any:
    return spec.joint(_layout(base).motor_joint)


def _motor(spec: Any, base: MujocoPlant) -> Any:
    return spec.actuator("motor")


#: Parameters a lane can override, by name.
PARAMETERS: dict[str, Parameter] = {
    "load_inertia": Parameter(
        "kg m^2", "the load joint's body (two-mass: body 'load' J2; DC motor: the disc) "
        "about the joint axis, armature excluded: its geom masses (or <inertial>) scaled",
        True, False, _set_load_inertia),
    "shaft_stiffness": Parameter("N m/rad", "<fixed name='shaft' stiffness>", False, True,
                                 _setter(_shaft, "stiffness")),
    "shaft_damping": Parameter("N m s/rad", "<fixed name='shaft' damping>", False, True,
                               _setter(_shaft, "damping")),
    "friction": Parameter("N m", "frictionloss of the motor joint (Coulomb friction)",
                          False, False, _setter(_motor_joint, "frictionloss")),
    "motor_damping": Parameter("N m s/rad", "damping of the motor joint (viscous, Beq)",
                               False, False, _setter(_motor_joint, "damping")),
    "resistance": Parameter("ohm", "<dcmotor name='motor' resistance> (armature; "
                            "compiled gainprm = (R, sqrt(Kt Ke)))", True, False,
                            _setter(_motor, "gainprm")),
}


def _mjcf_path(model: str | os.PathLike[str]) -> str:
    """The MJCF file of a bundled model name or a path."""
    if isinstance(model, str) and model in BUNDLED_MODELS:
        with resources.as_file(resources.files("adrc_mj.models").joinpath(f"{model}.xml")) as f:
            return os.fspath(f)
    return os.fspath(model)


def _check_lane_params(i: int, params: Any, base: MujocoPlant) -> dict[str, float]:
    """Lane ``i``'s overrides as ``{name: float}`` (ValueError naming the bad one)."""
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise ValueError(f"params[{i}] must be a dict of parameter overrides or None, got "
                         f"{params!r}")
    if base.layout is None and params:
        raise ValueError(f"params[{i}]: parameter overrides need a model of the bundled "
                         f"layout, {base.config()['model']!r} is a rig by joint names")
    if base.layout is None:
        return {}
    two_mass = bool(base.layout.tendons)
    checked = {}
    for name, value in params.items():
        par = PARAMETERS.get(name)
        if par is None:
            raise ValueError(f"params[{i}] has an unknown parameter {name!r}; allowed: "
                             f"{sorted(PARAMETERS)}")
        if par.two_mass and not two_mass:
            raise ValueError(f"params[{i}][{name!r}] needs a two-mass model (tendon "
                             f"'shaft'), model is {base.config()['model']!r}")
        checked[name] = real(f"params[{i}][{name!r}] ({par.unit})", value,
                             positive=par.positive, nonnegative=not par.positive)
    return checked


def _compile(path: str, params: dict[str, float], base: MujocoPlant, i: int) -> Any:
    """The model of ``path`` with ``params`` applied through MjSpec, at the base's physics
    step (ValueError naming lane ``i``'s parameters if MuJoCo rejects them)."""
    spec = mujoco.MjSpec.from_file(path)
    for name, value in params.items():
        PARAMETERS[name].apply(spec, value, base)
    try:
        model = spec.compile()
    except ValueError as err:
        raise ValueError(f"params[{i}] = {params!r}: MuJoCo rejects the model: "
                         f"{' '.join(str(err).split())}") from None
    model.opt.timestep = base.physics_dt
    return model


def _lane_inputs(name: str, value: Any, diverged: np.ndarray) -> np.ndarray:
    """``value`` as a float array of the lanes' shape, finite on the lanes not diverged."""
    arr = np.asarray(value)
    if arr.shape != diverged.shape or arr.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be an array of {diverged.size} real numbers (one per "
                         f"lane), got {arr.dtype} of shape {arr.shape}")
    arr = arr.astype(float, copy=False)
    finite = np.isfinite(arr)
    if np.count_nonzero(finite) < arr.size:  # count_nonzero: the cheapest test of all lanes
        bad = np.flatnonzero(~diverged & ~finite)
        if bad.size:
            raise ValueError(f"{name} must be finite on every live lane, got "
                             f"{float(arr[bad[0]])!r} at lane {bad[0]}")
    return arr


class BatchMujocoPlant:
    """N MuJoCo plants (lanes), each a :class:`adrc_mj.plants.MujocoPlant`, stepped together.

    Parameters
    ----------
    model : str or path-like
        As for MujocoPlant: ``"dc_motor"``, ``"two_mass"``, ``"two_mass_vertical"`` or an
        MJCF path.
    output : str
        Controlled output (as for MujocoPlant).
    n_lanes : int, optional
        Number N of lanes; default ``len(params)``, else 1.
    params : sequence of (dict or None), optional
        Per-lane overrides of :data:`PARAMETERS` (``{name: value}``, None: the file's model),
        one entry per lane: ``load_inertia`` (kg m^2), ``shaft_stiffness`` (N m/rad),
        ``shaft_damping`` (N m s/rad), ``friction`` (N m), ``motor_damping`` (N m s/rad),
        ``resistance`` (ohm).
    control_dt, physics_dt : float, optional
        As for MujocoPlant (every lane has the same periods).
    nthread : int, optional
        Threads of the batch, including the caller's (default 1).

    Attributes
    ----------
    ts, physics_dt : float
    n_substeps : int
    n_lanes : int
    output : str
    u_min, u_max : float
        The actuator's ctrlrange (V), the same for every lane.
    nominal_b0, disturbance_gain : ndarray (N,)
        Each lane's scalar plant's values (see :meth:`lane_plant`).
    diverged : ndarray (N,) of bool
        Lanes frozen after MuJoCo warned (see Notes).
    diverged_at : ndarray (N,)
        Start (s) of the control period in which the lane diverged, NaN if it did not.
    divergence_cause : list of str
        MuJoCo's warning names per lane ("" if it did not diverge).

    Notes
    -----
    As MujocoPlant raises on any MuJoCo warning during a period, a lane whose warning
    counters rise in a period is put back to its state from before that period, marked in
    ``diverged`` and frozen: later steps ignore its u and d and leave it unchanged, until
    ``reset``. The other lanes go on.
    """

    def __init__(self, model: str | os.PathLike[str], *, output: str,
                 n_lanes: int | None = None, params: Sequence[Mapping[str, Any] | None]
                 | None = None, control_dt: float = 1e-3, physics_dt: float | None = None,
                 nthread: int = 1, **rig: Any) -> None:
        base = MujocoPlant(model, output=output, control_dt=control_dt, physics_dt=physics_dt,
                           **rig)
        lanes = self._lane_params(n_lanes, params, base)
        self._keys = [tuple(sorted(p.items())) for p in lanes]
        models: dict[_Key, Any] = {(): base.model}  # one compiled model per distinct override
        path = _mjcf_path(model)
        for i, (key, p) in enumerate(zip(self._keys, lanes)):
            if key not in models:
                models[key] = _compile(path, p, base, i)
        self._models = models
        self._twins: dict[_Key, MujocoPlant] = {(): base}  # lane_plant's, built on demand
        self._params, self._base = lanes, base
        self.ts, self.physics_dt, self.n_substeps = base.ts, base.physics_dt, base.n_substeps
        self.output, self.n_lanes = base.output, len(lanes)
        self.u_min, self.u_max = base.u_min, base.u_max  # no parameter changes the ctrlrange
        self._u_range = np.array(self.u_min), np.array(self.u_max)  # 0-d: faster in ufuncs
        self._batch = mjbatch.Batch(base.model, nsim=self.n_lanes,
                                    nthread=integer("nthread", nthread, 1))
        if len(models) > 1:
            self._batch.set_models([models[key] for key in self._keys])
        self._changed: dict[int, Any] = {}  # lane -> its own model, changed during the run
        self._bind()
        self.reset()

    @staticmethod
    def _lane_params(n_lanes: int | None, params: Sequence[Mapping[str, Any] | None] | None,
                     base: MujocoPlant) -> list[dict[str, float]]:
        """Every lane's checked overrides (ValueError on a count mismatch or a bad value)."""
        if params is None:
            return [{}] * (1 if n_lanes is None else integer("n_lanes", n_lanes, 1))
        if isinstance(params, (str, Mapping)) or not isinstance(params, Sequence):
            raise ValueError(f"params must be a sequence of one dict (or None) per lane, got "
                             f"{params!r}")
        if n_lanes is not None and integer("n_lanes", n_lanes, 1) != len(params):
            raise ValueError(f"params must have n_lanes = {n_lanes} entries, got "
                             f"{len(params)}")
        if not params:
            raise ValueError("params must have at least one entry (one per lane), got []")
        return [_check_lane_params(i, p, base) for i, p in enumerate(params)]

    def _bind(self) -> None:
        """Views of the state rows and the per-lane constants that step/outputs use."""
        b, base = self._batch, self._base
        self._state, self._warning = b.state, b.warning
        self._saved = np.empty_like(self._state)
        self._time, self._act = b.bind("time"), b.bind("act")
        self._counts = self._warning[:, :, _NUMBER]  # (N, warnings)
        at = base.indices
        arrays = {"qpos": b.bind("qpos"), "qvel": b.bind("qvel")}
        # views (N,) of the state rows: what step writes and reads
        self._reads = {name: arrays[array][:, idx] for name, (array, idx) in at.reads.items()}
        self._y, self._motor_speed = self._reads[self.output], arrays["qvel"][:, at.motor_dof]
        self._load = b.bind("qfrc_applied")[:, at.load_dof]
        act = at.actuator  # dcmotor: gainprm = (R, sqrt(Kt Ke))
        self._v = b.bind("ctrl")[:, act]
        models = [self._models[key] for key in self._keys]
        self._R, self._K, self._N = (np.array([m.actuator_gainprm[act, 0] for m in models]),
                                     np.array([m.actuator_gainprm[act, 1] for m in models]),
                                     np.array([m.actuator_gear[act, 0] for m in models]))
        self._act_adr = at.act_adr

    # -- batch plant protocol -----------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Every lane at rest at qpos0 at t = 0 (ctrl, load torque, warnings, ``diverged``
        cleared), as MujocoPlant.reset.

        Returns
        -------
        ndarray (N,)
            The initial outputs.
        """
        self._restore_models()
        self._batch.reset()
        self._warning[...] = 0
        self._initial = self._state.copy()
        self.diverged = np.zeros(self.n_lanes, dtype=bool)
        self.diverged_at = np.full(self.n_lanes, math.nan)
        self.divergence_cause = [""] * self.n_lanes
        self._d = np.zeros(self.n_lanes)
        return self._y.copy()

    def reset_lanes(self, lanes: Any) -> np.ndarray:
        """Put only ``lanes`` (indices or a boolean mask (N,)) back at rest at qpos0 at t = 0,
        as :meth:`reset` does for all; the other lanes keep their state.

        Returns
        -------
        ndarray (N,)
            Every lane's output now.
        """
        index = np.flatnonzero(np.asarray(lanes)) if np.asarray(lanes).dtype == bool else \
            np.asarray(lanes, dtype=int)
        self._state[index] = self._initial[index]
        self._warning[index] = 0
        self.diverged[index] = False
        self.diverged_at[index] = math.nan
        for i in index.tolist():
            self.divergence_cause[i] = ""
        self._d[index] = 0.0
        if [self._changed.pop(i) for i in index.tolist() if i in self._changed]:
            self._set_lane_models()
        return self._y.copy()

    def step(self, u: Any, d: Any) -> np.ndarray:
        """Hold each lane's voltage ``u[i]`` (V, clipped to its ctrlrange) and load torque
        ``d[i]`` (N m about the load joint's axis) over one control period.

        Parameters
        ----------
        u, d : array_like (N,)
            Real numbers, finite on every lane not yet diverged (ignored on the others).

        Returns
        -------
        ndarray (N,)
            The outputs at the end of the period (a diverged lane's: its frozen output).
        """
        u, d = _lane_inputs("u", u, self.diverged), _lane_inputs("d", d, self.diverged)
        np.copyto(self._saved, self._state)
        low, high = self._u_range
        np.minimum(np.maximum(u, low, out=self._v), high, out=self._v)
        self._load[:] = d
        frozen = bool(np.count_nonzero(self.diverged))
        self._batch.step(np.flatnonzero(~self.diverged) if frozen else None,
                         nstep=self.n_substeps)
        warned = bool(np.count_nonzero(self._counts))
        if warned:
            self._freeze(np.flatnonzero(self._counts.any(axis=1)))
        if frozen:
            self._state[self.diverged] = self._saved[self.diverged]
        if frozen or warned:
            np.copyto(self._d, d, where=~self.diverged)
        else:
            self._d[:] = d
        return self._y.copy()

    def set_parameter(self, lanes: Any, name: str, value: float) -> None:
        """Change a model parameter of ``lanes`` (indices) from the next step on, as
        :meth:`adrc_mj.plants.MujocoPlant.set_parameter` does on one plant (``load_inertia``
        kg m^2, ``friction`` N m, ``motor_damping`` N m s/rad): each lane gets its own copy
        of its model; ``reset`` puts the compiled models back."""
        from adrc_mj.plants import parameters

        lanes = [integer("lane", i, 0, self.n_lanes - 1) for i in np.ravel(lanes).tolist()]
        for i in lanes:
            if i not in self._changed:
                self._changed[i] = copy.copy(self._models[self._keys[i]])
            parameters.change_model(self._base, self._changed[i], name, value)
        if lanes:
            self._set_lane_models()

    def nominal_parameter(self, lane: int, name: str) -> float:
        """Lane ``lane``'s model's own value of a parameter :meth:`set_parameter` changes."""
        return self.lane_plant(lane).nominal_parameter(name)

    def _restore_models(self) -> None:
        """Undo every :meth:`set_parameter` (the lanes on their compiled models again)."""
        if self._changed:
            self._changed = {}
            self._set_lane_models()

    def _set_lane_models(self) -> None:
        """Each lane on its own changed model or its compiled one (None: all the base's)."""
        models = [self._changed.get(i, self._models[key]) for i, key in enumerate(self._keys)]
        self._batch.set_models(models if self._changed or len(self._models) > 1 else None)

    def _freeze(self, lanes: np.ndarray) -> None:
        """Put ``lanes`` back to their saved rows, clear their counters, mark them diverged
        with the time and MuJoCo's warning names (as MujocoPlant's DivergenceError)."""
        for i in lanes.tolist():
            counts = self._warning[i, :, _NUMBER].tolist()
            self.divergence_cause[i] = ", ".join(mujoco.mjtWarning(w).name
                                                 for w, n in enumerate(counts) if n)
        self._state[lanes] = self._saved[lanes]
        self._warning[lanes] = 0
        self.diverged[lanes] = True
        self.diverged_at[lanes] = self._time[lanes]

    def outputs(self) -> dict[str, np.ndarray]:
        """Every measured quantity now, each (N,), with MujocoPlant.outputs()' names and
        units: the sensors' joint angles and speeds, ``shaft_twist`` (two-mass),
        ``current``, ``voltage`` (applied) and ``load_torque``."""
        out = {name: view.copy() for name, view in self._reads.items()}
        if "load_angle" in out:
            out["shaft_twist"] = self.read("shaft_twist")
        v = self._v.copy()
        if self._base.rig is not None:  # any MJCF: no motor model
            out["ctrl"] = v
        elif self._act_adr >= 0:
            out["current"] = self._act[:, self._act_adr].copy()
        else:  # quasi-static armature: v = R i + K N omega
            out["current"] = (v - self._K * self._N * self._motor_speed) / self._R
        if self._base.rig is None:
            out["voltage"] = v
        out["load_torque"] = self._d.copy()
        return out

    def read(self, name: str) -> np.ndarray:
        """``outputs()[name]`` (a new array (N,)), reading a joint quantity or the shaft
        twist without computing the others."""
        if name in self._reads:
            return self._reads[name].copy()
        if name == "shaft_twist" and "load_angle" in self._reads:
            return self._reads["motor_angle"] - self._reads["load_angle"]
        return self.outputs()[name]

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane ``i``: the scalar plant's config with its
        parameter overrides (``params``)."""
        i = integer("i", i, 0, self.n_lanes - 1)
        return {**self._base.config(), "params": dict(self._params[i])}

    def lane_plant(self, i: int) -> MujocoPlant:
        """A scalar MujocoPlant on lane ``i``'s model (shared by lanes with the same
        overrides; its own MjData, not the lane's state)."""
        key = self._keys[integer("i", i, 0, self.n_lanes - 1)]
        if key not in self._twins:
            self._twins[key] = MujocoPlant.from_model(self._models[key], self._base)
        return self._twins[key]

    @functools.cached_property
    def nominal_b0(self) -> np.ndarray:
        """Each lane's scalar plant's ``nominal_b0``, (N,)."""
        return np.array([self.lane_plant(i).nominal_b0 for i in range(self.n_lanes)])

    @functools.cached_property
    def disturbance_gain(self) -> np.ndarray:
        """Each lane's scalar plant's ``disturbance_gain``, (N,)."""
        return np.array([self.lane_plant(i).disturbance_gain for i in range(self.n_lanes)])

    def linear_model(self, i: int, input: str = "u") -> Any:
        """Lane ``i``'s analytic linear model (MujocoPlant.linear_model)."""
        return self.lane_plant(i).linear_model(input)
