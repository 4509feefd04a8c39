"""The one closed loop: a controller drives a plant through a scenario, sample by sample.

Per sample k (t = k ts): the sensor measures the plant output, the controller computes
``u[k] = step(r[k], y_meas[k], rd[k])``, and the plant advances one period with ``u[k]``
and the disturbance ``d[k]`` held. Controllers never see plants and vice versa: this module
and the gymnasium envs are where they meet.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Trajectory", "ClosedLoop", "simulate", "check_same_ts", "describe"]


@dataclasses.dataclass
class Trajectory:
    """Closed-loop signals of one run, sampled at ``t = k ts``.

    Attributes
    ----------
    t : ndarray (N,)
        Time (s).
    r : ndarray (N,)
        Reference.
    rd : ndarray (N, m)
        Reference derivatives given to the controller (m = its ``ref_derivatives``).
    y : ndarray (N,)
        True plant output.
    y_meas : ndarray (N,)
        Measured output (noise, quantisation, delay) that the controller saw.
    u : ndarray (N,)
        Control signal applied over ``[t_k, t_k + ts)`` (after the controller's saturation).
    d : ndarray (N,)
        Disturbance held over ``[t_k, t_k + ts)`` (plant-input or load torque).
    x_hat : ndarray (N, ns) or None
        Controller state after sample k (for ADRC the ESO estimate, length order+1).
    outputs : dict of str to ndarray (N,)
        Every quantity the plant reports in ``plant.outputs()`` (before the plant step).
    config : dict
        Plain-data description of controller, plant and scenario that produced the run.
    label : str
        Name of the run (for ADRC the paper's case name, e.g. ``oADRC-B``).
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    d: np.ndarray
    x_hat: np.ndarray | None
    outputs: dict
    config: dict
    label: str

    @property
    def e(self):
        """Tracking error ``r - y`` (true output)."""
        return self.r - self.y

    @property
    def ts(self):
        """Sample time (s)."""
        return float(self.t[1] - self.t[0])


def describe(obj):
    """Plain-data description: ``obj.config()`` / ``obj.to_dict()`` where defined, else repr."""
    for method in ("config", "to_dict"):
        if hasattr(obj, method):
            return getattr(obj, method)()
    return repr(obj)


def check_same_ts(controller, plant):
    """Raise ``ValueError`` unless controller and plant share the sample time."""
    if not math.isclose(controller.ts, plant.ts, rel_tol=1e-9, abs_tol=0.0):
        raise ValueError(f"controller ts ({controller.ts!r} s) and plant ts ({plant.ts!r} s) "
                         "must be equal")


class ClosedLoop:
    """Plant and scenario set up for one run: the per-sample mechanics of every closed loop.

    :func:`simulate` drives it with a controller; the gymnasium envs drive it with actions.
    Sample k is ``observe()`` (reference, derivatives and measured output at t_k), then
    ``apply(u)`` (hold u and d[k] over one period). The recorded samples can be turned into a
    :class:`Trajectory` at any time, also after a failure midway.

    Parameters
    ----------
    plant : plant protocol
        Reset here.
    scenario : adrc_mj.signals.Scenario
    ref_derivatives : int
        Reference derivatives to provide (m).
    rng : numpy.random.Generator, optional
        Source of sensor noise; defaults to ``scenario.rng()``.
    """

    def __init__(self, plant, scenario, ref_derivatives, rng=None):
        self.plant, self.scenario = plant, scenario
        self.t = scenario.times(plant.ts)
        self.m = ref_derivatives
        self.ref = scenario.reference.evaluate(self.t, ref_derivatives)
        self.d = np.asarray(scenario.disturbance.evaluate(self.t), dtype=float)
        self._r = self.ref[:, 0].tolist()
        self._rd = self.ref[:, 1:].tolist() if ref_derivatives else [()] * len(self.t)
        self._d = self.d.tolist()
        rng = scenario.rng() if rng is None else rng
        self._measure = scenario.sensor.make(plant.ts, rng).measure
        self._y_true, self._y_meas, self._u, self._states, self._outputs = [], [], [], [], []
        self._y = plant.reset()
        self.k = 0

    @property
    def done(self):
        """True once every sample of the scenario has been applied."""
        return self.k == len(self.t)

    @property
    def outputs(self):
        """``plant.outputs()`` as recorded by the last :meth:`observe` (true values)."""
        return self._outputs[-1]

    def observe(self):
        """Sample k: return ``(r[k], rd[k], y_meas[k])`` and record the true output."""
        k, y = self.k, self._y
        ym = self._measure(y)
        self._y_true.append(y)
        self._y_meas.append(ym)
        self._outputs.append(self.plant.outputs())
        return self._r[k], self._rd[k], ym

    def apply(self, u, state=None):
        """Hold ``u`` and ``d[k]`` over one period; record u and the controller state."""
        self._u.append(u)
        self._states.append(state)
        self._y = self.plant.step(u, self._d[self.k])
        self.k += 1
        return self._y

    def trajectory(self, label, controller_config=None):
        """The samples applied so far as a :class:`Trajectory`."""
        n = self.k
        states = self._states[:n]
        return Trajectory(
            t=self.t[:n].copy(), r=self.ref[:n, 0].copy(), rd=self.ref[:n, 1:].copy(),
            y=np.array(self._y_true[:n]), y_meas=np.array(self._y_meas[:n]),
            u=np.array(self._u[:n]), d=self.d[:n].copy(),
            x_hat=np.array(states) if states and states[0] is not None else None,
            outputs={key: np.array([o[key] for o in self._outputs[:n]])
                     for key in (self._outputs[0] if n else ())},
            config={"controller": controller_config, "plant": describe(self.plant),
                    "scenario": describe(self.scenario)},
            label=label,
        )


def simulate(controller, plant, scenario, *, label=None):
    """Run one closed-loop simulation.

    Parameters
    ----------
    controller : controller protocol
        E.g. :class:`adrc_mj.OutputADRC`; it is reset to the first measurement.
    plant : plant protocol
        E.g. :class:`adrc_mj.plants.LTIPlant`; it is reset first.
    scenario : adrc_mj.signals.Scenario
        Reference (with the derivatives the controller needs), disturbance, sensor, duration,
        seed.
    label : str, optional
        Run name; defaults to ``controller.label``.

    Returns
    -------
    Trajectory

    Raises
    ------
    Exception
        Whatever the controller or plant raises midway; the samples run until then are
        attached to the exception as ``partial_trajectory`` (a :class:`Trajectory`), so a
        caller can still log them.
    """
    check_same_ts(controller, plant)
    loop = ClosedLoop(plant, scenario, controller.ref_derivatives)
    label = label if label is not None else getattr(controller, "label", type(controller).__name__)
    step, observe, apply = controller.step, loop.observe, loop.apply
    try:
        r, rd, ym = observe()
        controller.reset(ym)
        for _ in range(len(loop.t)):
            if loop.k:
                r, rd, ym = observe()
            apply(step(r, ym, rd), controller.state)
    except Exception as err:
        err.partial_trajectory = loop.trajectory(label, describe(controller))
        raise
    return loop.trajectory(label, describe(controller))
