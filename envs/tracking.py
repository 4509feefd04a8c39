"""Gymnasium tracking tasks on the MuJoCo plants: follow a reference under load steps and noise.

Physics and task are separate (as in dm_control): a :class:`adrc_mj.plants.mujoco_plant.MujocoPlant`
(a registered model, or your own MJCF of its layout: ``xml_file``) knows nothing of
references or rewards; :class:`TrackingEnv` puts a :class:`adrc_mj.envs.tasks.TrackingTask`
on it, built from the foundation's :mod:`adrc_mj.simulation.signals` pieces (a ``Reference``, a
load-torque ``Disturbance``, a ``SensorModel``), as one :class:`adrc_mj.simulation.signals.Scenario` per
episode, and runs the episode through the foundation's :class:`adrc_mj.simulation.simulate.ClosedLoop`,
so an episode is exactly a closed-loop run whose trajectory :meth:`TrackingEnv.trajectory`
returns. One model serves several tasks (``task=``), one task several models.

Observation (``Box``, float64, physical units), in this order (``env.observation_names``):

====================  ==============================================================
``r``                 reference (rad) at the observation time t_k
``r'`` ... ``r^(m)``  its first m derivatives (rad/s^j), m = ``ref_derivatives``
measured outputs      noisy, quantised, delayed encoder angles (rad): DC motor
                      ``angle``; two-mass models ``load_angle`` (the controlled
                      output) then ``motor_angle`` (the motor-side encoder)
====================  ==============================================================

Both encoders of the two-mass models get the same :class:`~adrc_mj.simulation.signals.SensorModel`,
each with its own noise stream. No true state is observed; ``info`` carries it:

- ``t`` (s), ``r``, ``rd`` (ndarray (m,)): time and reference of the observation;
- ``y``: true controlled output; ``outputs``: every true quantity of ``plant.outputs()``;
- ``u`` (V), ``load_torque`` (N m): the voltage applied (after saturation) and the load
  torque held over the period that ended at t (0.0 after ``reset``);
- ``termination``: only on a terminated step, why: which safe-range limit was exceeded,
  or the message of the physics' divergence;
- ``divergence``: only when the physics diverged, the plant's
  :class:`adrc_mj.core.errors.DivergenceError` (``t``, ``cause``: MuJoCo's warning names).

Action: ``Box`` of shape (1,), the motor's terminal voltage in V, bounds the actuator's
ctrlrange; a value outside it is saturated as the amplifier does (``info["u"]`` is the
applied value). An action that is not an array of real numbers (bool, str, complex), holds
a NaN or inf, or has another shape raises ``ValueError``.

Reward ``-(e**2 + w u**2) dt`` with e = r - y the true tracking error at the end of the step,
u the applied voltage, w ``reward_weight`` and dt the control period. ``terminated`` when a
true output leaves the safe range or the physics diverges (MuJoCo warned of a NaN, inf or
huge value during the step, see :class:`~adrc_mj.plants.mujoco_plant.MujocoPlant`: the
plant keeps its state from before the step, and observation and ``info`` are those of that
state), ``truncated`` after ``duration / control_dt`` steps.

Memory stays flat over an episode of any length unless the episode is recorded
(``record=True``, or ``reset(options={"record": True})`` for one episode): then
:meth:`TrackingEnv.trajectory` returns it, and it grows by every sample.

Seeding goes only through ``reset(seed=...)``: the episode's scenario seed (for the sensor
noise) and any random load steps are drawn from ``self.np_random``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from adrc_mj.core.errors import DivergenceError
from adrc_mj.studies.registry import MODELS
from adrc_mj.simulation.signals import Disturbance, Reference, Scenario
from adrc_mj.simulation.simulate import ClosedLoop, Trajectory
from adrc_mj.core.validation import flag, integer

from .tasks import TASKS, RandomLoadSteps, TrackingTask, pair

__all__ = ["TrackingEnv", "RandomLoadSteps", "TrackingTask", "TASKS", "observation_names"]


def _render_size(value: Any) -> tuple[int, int]:
    """Frame height and width (pixels), within MuJoCo's default 480 x 640 offscreen buffer."""
    height, width = pair("render_size", value)
    return (integer("render_size height", height, 1, 480),
            integer("render_size width", width, 1, 640))


def observation_names(ref_derivatives: int, measured: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the observation entries: ``r``, ``r'``, ..., then the measured outputs."""
    return ("r", *("r" + "'" * j for j in range(1, ref_derivatives + 1)), *measured)


class TrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reference tracking on a MuJoCo plant, the motor voltage as action.

    The plant (a registered model, or your own MJCF file of its layout) and the task (a
    :class:`~adrc_mj.envs.tasks.TrackingTask`) are chosen apart; the keyword arguments from
    ``reference`` to ``safe_range`` override single fields of the task (None: the task's).
    See the module docstring for observation, action, reward and ``info``.

    Parameters
    ----------
    model : {"dc_motor", "two_mass", "two_mass_vertical"}
        Registered model (:data:`adrc_mj.studies.registry.MODELS`); it fixes the layout, the
        render view and the default task in :data:`~adrc_mj.envs.tasks.TASKS`.
    task : TrackingTask, optional
        The task; default: the model's.
    xml_file : str or path-like, optional
        An MJCF file of the model's layout (element names as in ``models/<model>.xml``, see
        :class:`~adrc_mj.plants.mujoco_plant.MujocoPlant`) to run instead of the bundled one;
        with ``output`` (and ``actuator``) any MJCF rig (:mod:`adrc_mj.plants.rig`), the task
        then controlling and measuring that output (safe range: the task's for its output).
    actuator, output : str, optional
        The rig of ``xml_file``: its actuator and ``JOINT[:angle|:speed]``.
    reference : adrc_mj.simulation.signals.Reference, optional
        Reference with exact derivatives: ``FilteredSteps``/``FilteredStep``, ``Sine``,
        ``MotionProfile`` or a user's ``CallableReference``; must provide
        ``ref_derivatives`` derivatives.
    load : adrc_mj.simulation.signals.Disturbance or RandomLoadSteps, optional
        Load torque (N m) on the load joint: a fixed schedule (``StepDisturbance``) or steps
        drawn per episode.
    noise_std : float, optional
        Standard deviation (rad) of the Gaussian encoder noise, >= 0 (default 2e-4 rad,
        0.13 encoder counts).
    encoder_counts : int, optional
        Encoder counts per revolution for quantisation (default 4096, the SRV02 encoders);
        0 turns quantisation off.
    sensor_delay : int, optional
        Measurement delay in samples, >= 0 (default 0).
    ref_derivatives : int, optional
        Number m of reference derivatives in the observation (default: the order of the
        model's default ADRC tuning, 2 for the DC motor, 4 for the two-mass models).
    control_dt : float
        Control period (s), a whole multiple of the model's 0.1 ms physics step.
    duration : float, optional
        Episode length (s), a whole number of control periods.
    reward_weight : float, optional
        Weight w of the voltage in the reward (rad^2/V^2), >= 0 (default 1e-4).
    safe_range : dict of str to float, optional
        Largest allowed magnitude of true outputs (keys of ``plant.outputs()``).
    render_mode : {None, "rgb_array"}
    render_size : (int, int)
        Height and width of rendered frames (pixels), at most 480 x 640.
    record : bool
        Record every episode for :meth:`trajectory` (default False: memory stays flat; one
        episode can be recorded with ``reset(options={"record": True})``).

    Attributes
    ----------
    plant : MujocoPlant
    task : TrackingTask
        The task with the overrides applied.
    observation_names : tuple of str
    output : str
        Name of the controlled output (also its entry in ``observation_names``).
    reference, load, sensor, ref_derivatives, duration, reward_weight, safe_range
        The task's (``sensor``: its :class:`~adrc_mj.simulation.signals.SensorModel`).
    control_dt, record
        As given.
    scenario : adrc_mj.simulation.signals.Scenario or None
        Scenario of the current episode (after ``reset``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, model: str = "dc_motor", *, task: TrackingTask | None = None,
                 xml_file: str | os.PathLike[str] | None = None,
                 actuator: str | int | None = None, output: str | None = None,
                 reference: Reference | None = None,
                 load: Disturbance | RandomLoadSteps | None = None,
                 noise_std: float | None = None, encoder_counts: int | None = None,
                 sensor_delay: int | None = None, ref_derivatives: int | None = None,
                 control_dt: float = 1e-3, duration: float | None = None,
                 reward_weight: float | None = None, safe_range: dict[str, float] | None = None,
                 render_mode: str | None = None, render_size: tuple[int, int] = (480, 640),
                 record: bool = False) -> None:
        if model not in TASKS:
            raise ValueError(f"model must be one of {sorted(TASKS)}, got {model!r}")
        if task is not None and not isinstance(task, TrackingTask):
            raise ValueError(f"task must be an adrc_mj.envs.tasks.TrackingTask, got {task!r}")
        overrides: dict[str, Any] = dict(
            reference=reference, load=load, noise_std=noise_std, encoder_counts=encoder_counts,
            sensor_delay=sensor_delay, ref_derivatives=ref_derivatives, duration=duration,
            reward_weight=reward_weight, safe_range=safe_range)
        self.task = dataclasses.replace(TASKS[model] if task is None else task,
                                        **{k: v for k, v in overrides.items() if v is not None})
        spec = MODELS[model]
        if (actuator, output) != (None, None):
            self.plant = self._rig_plant(xml_file, actuator, output, control_dt)
        else:
            self.plant = spec.make_plant(self.task.output, control_dt, xml_file=xml_file)
        self._check_outputs()
        self.output, self._measured = self.task.output, self.task.measured
        self.control_dt = self.plant.ts
        self.reference, self.load, self.sensor = self.task.reference, self.task.load, \
            self.task.sensor()
        self.ref_derivatives, self.reward_weight = self.task.ref_derivatives, \
            self.task.reward_weight
        self.safe_range = dict(self.task.safe_range)
        probe = Scenario(self.reference, self.task.duration)
        self.duration = probe.duration
        self._n_steps = probe.n_samples(self.control_dt) - 1
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer: mujoco.Renderer | None = None
        self._render_size = _render_size(render_size)
        self.record = flag("record", record)
        self._view = spec.view or (90.0, -40.0)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.control_dt)}
        self.observation_names = observation_names(self.ref_derivatives, self._measured)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (len(self.observation_names),),
                                                np.float64)
        lo, hi = self._ctrlrange()
        self.action_space = gym.spaces.Box(lo, hi, (1,), np.float64)
        self.scenario: Scenario | None = None
        self._loop: ClosedLoop | None = None
        self._extra_sensors: tuple[tuple[str, Any], ...] = ()
        self._done = False
        self._last: tuple[np.ndarray, dict[str, Any]] | None = None  # of the current sample

    # -- construction helpers -----------------------------------------------------------
    def _rig_plant(self, xml_file: Any, actuator: Any, output: Any, control_dt: float) -> Any:
        """The rig of ``xml_file`` (see the class docstring); the task follows its output."""
        from adrc_mj.studies.user_model import user_model

        if xml_file is None or output is None:
            raise ValueError(f"actuator and output select a rig of an xml_file: give both "
                             f"xml_file and output, got xml_file={xml_file!r}, "
                             f"output={output!r}")
        plant = user_model(xml_file, output=output, actuator=actuator,
                           ts=control_dt).make_plant(None, control_dt)
        y, limit = plant.output, self.task.safe_range.get(self.task.output, math.inf)
        self.task = dataclasses.replace(self.task, output=y, measured=(y,),
                                        safe_range={} if math.isinf(limit) else {y: limit})
        return plant

    def _ctrlrange(self) -> tuple[float, float]:
        lo, hi = self.plant.u_min, self.plant.u_max
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError("the model's actuator 'motor' must have a ctrlrange (the action "
                             "space is the amplifier's voltage range)")
        return lo, hi

    def _check_outputs(self) -> None:
        """The task's measured outputs and safe-range keys must be outputs of the plant."""
        known = self.plant.outputs()
        for what, names in (("measured", self.task.measured),
                            ("safe_range keys", tuple(self.task.safe_range))):
            for name in names:
                if name not in known:
                    raise ValueError(f"{what} must be outputs of the plant {sorted(known)}, "
                                     f"got {name!r}")

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: draw its scenario from ``self.np_random``, reset the plant.

        Parameters
        ----------
        seed : int, optional
            Seeds ``self.np_random`` (gymnasium's convention).
        options : dict, optional
            ``{"record": bool}``: record this episode for :meth:`trajectory` or not
            (default: the env's ``record``).

        Returns
        -------
        observation : ndarray (len(observation_names),)
        info : dict
        """
        record = self._record_option(options)
        super().reset(seed=seed)
        scenario_seed = int(self.np_random.integers(2**63 - 1))
        load = self.task.episode_load(self.np_random)
        self.scenario = self._episode_scenario(load, scenario_seed)
        self._loop = ClosedLoop(self.plant, self.scenario, self.ref_derivatives, record=record)
        # the controlled output's sensor draws from scenario.rng(); each further encoder from
        # its own generator seeded (scenario seed, index)
        self._extra_sensors = tuple(
            (name, self.sensor.make(self.control_dt, np.random.default_rng((scenario_seed, i))))
            for i, name in enumerate(self._measured[1:], start=1))
        self._done = False
        return self._observe(0.0, 0.0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the voltage ``action`` (V, shape (1,)) for one control period.

        Returns
        -------
        observation, reward, terminated, truncated, info
        """
        loop = self._loop
        if loop is None or self._done:
            raise RuntimeError("call reset() before step(), at the start and after the "
                               "episode ended")
        u = self._applied(action)
        d = loop.disturbance
        try:
            loop.apply(u)
            obs, info = self._observe(u, d)
            breach = self.task.breach(info["outputs"])
        except DivergenceError as err:  # the plant kept the state of the last observation
            assert self._last is not None  # reset() observed
            obs, info = self._last[0].copy(), {**copy.deepcopy(self._last[1]),
                                               "divergence": err}  # no object shared
            breach = str(err)
        reward = self.task.reward(info["r"] - info["y"], u, self.control_dt)
        terminated = breach is not None
        if terminated:
            info["termination"] = breach
        truncated = not terminated and loop.k == self._n_steps
        self._done = terminated or truncated
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame as an RGB array (H, W, 3) uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode="
                            "'rgb_array' to gym.make")
            return None
        model = self.plant.model
        if self._renderer is None:
            height, width = self._render_size
            self._renderer = mujoco.Renderer(model, height, width)
            self._camera = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(model, self._camera)
            self._camera.azimuth, self._camera.elevation = self._view
        mujoco.mj_kinematics(model, self.plant.data)  # poses at the current qpos
        self._renderer.update_scene(self.plant.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- beyond gymnasium -------------------------------------------------------------------
    def trajectory(self, label: str, controller_config: Any = None) -> Trajectory:
        """The episode so far as an :class:`adrc_mj.simulation.simulate.Trajectory` (applied samples);
        the episode must be recorded (``record``)."""
        if self._loop is None:
            raise RuntimeError("call reset() and step() before trajectory()")
        if not self._loop.record:
            raise RuntimeError("this episode is not recorded: make the env with record=True "
                               "or reset it with options={'record': True}")
        return self._loop.trajectory(label, controller_config)

    # -- internals --------------------------------------------------------------------------
    def _episode_scenario(self, load: Disturbance, seed: int) -> Scenario:
        """The scenario of an episode with its drawn load schedule and scenario seed."""
        return Scenario(self.reference, self.duration, load, self.sensor, seed)

    def _record_option(self, options: dict[str, Any] | None) -> bool:
        """Whether to record the episode: ``options["record"]``, else ``self.record``."""
        options = {} if options is None else options
        if not isinstance(options, dict) or set(options) - {"record"}:
            raise ValueError(f"options must be None or a dict with the only key 'record', "
                             f"got {options!r}")
        return flag("options['record']", options.get("record", self.record))

    def _applied(self, action: Any) -> float:
        a = np.asarray(action)
        if a.dtype.kind not in "iuf":
            raise ValueError(f"action must be an array of real numbers (the voltage in V), "
                             f"got {action!r} of dtype {a.dtype}")
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} (the voltage "
                             f"in V), got shape {a.shape}")
        u = float(a[0])
        if not math.isfinite(u):
            raise ValueError(f"action must be finite (the voltage in V), got {action!r}")
        return min(max(u, self.plant.u_min), self.plant.u_max)  # the amplifier saturates

    def _observe(self, u: float, d: float) -> tuple[np.ndarray, dict[str, Any]]:
        loop = self._loop
        assert loop is not None  # reset() made it
        r, rd, y_meas = loop.observe()
        outputs = dict(loop.outputs)
        extra = [sensor.measure(outputs[name]) for name, sensor in self._extra_sensors]
        obs = np.array([r, *rd, y_meas, *extra])
        info = {"t": loop.time, "r": r, "rd": np.array(rd, dtype=float),
                "y": outputs[self.output], "outputs": outputs, "u": u, "load_torque": d}
        self._last = obs, info
        return obs, info
