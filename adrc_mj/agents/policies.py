"""Baseline policies on the gymnasium envs: controller designs as observation -> action maps.

A policy sees only what an agent sees: the observation, laid out as documented in
:mod:`adrc_mj.envs.tracking` (``env.observation_names``), and the env's spaces. It reads the
reference, the reference derivatives its controller uses and the measured controlled output,
and saturates at the bounds of ``env.action_space`` (the ADRC's ESO is fed the saturated
value: its anti-windup). :func:`run_episode` drives an env with a policy and returns the
foundation's :class:`adrc_mj.simulation.simulate.Trajectory`, produced by the env's own
:class:`adrc_mj.simulation.simulate.ClosedLoop`, so metrics and recordings work unchanged.

:func:`adrc_mj.studies.registry.default_tuning` derives a starting tuning for each env from the
plant's linear model (its bandwidth or resonance, and its gain there) and ``plant.nominal_b0``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

from adrc_mj.core.errors import DivergenceError
from adrc_mj.simulation.simulate import Trajectory, estimate_f
from adrc_mj.core.validation import real

if TYPE_CHECKING:
    from adrc_mj.core.protocols import Controller, LimitableController, LimitableDesign

__all__ = ["ControllerPolicy", "ADRCPolicy", "PIDPolicy", "SwitchingPolicy", "run_episode"]


class ControllerPolicy:
    """A controller design as a policy of a tracking env: one class for every design (ADRC
    of any case, PID, a user's).

    Parameters
    ----------
    controller : LimitableDesign or LimitableController
        A design (:class:`adrc_mj.core.protocols.LimitableDesign`, e.g.
        ``default_tuning(env).design("eADRC")``: its ``replace(u_min=..., u_max=...)``
        with the limits of ``env.action_space`` runs), or a controller
        (:class:`adrc_mj.core.protocols.LimitableController`, copied with them,
        ``controller.with_limits``). Its ``ts`` must equal the env's control period.
    env : gymnasium.Env
        A :class:`adrc_mj.envs.tracking.TrackingEnv`, possibly wrapped; its observation
        must hold at least ``controller.ref_derivatives`` reference derivatives.

    Attributes
    ----------
    controller : adrc_mj.core.protocols.Controller
        The copy that runs (limits from the action space).
    label : str
        The controller's label (e.g. ``oADRC-B``, ``PID``).
    """

    def __init__(self, controller: LimitableDesign | LimitableController,
                 env: gym.Env[Any, Any]) -> None:
        names = tuple(env.get_wrapper_attr("observation_names"))
        dt = float(env.get_wrapper_attr("control_dt"))
        if controller.ts is None or not math.isclose(controller.ts, dt, rel_tol=1e-9,
                                                      abs_tol=0.0):
            raise ValueError(f"controller ts ({controller.ts!r} s) must equal the env's "
                             f"control_dt ({dt!r} s)")
        m = controller.ref_derivatives
        available = int(env.get_wrapper_attr("ref_derivatives"))
        if m > available:
            raise ValueError(f"the controller needs {m} reference derivatives, the env "
                             f"observes {available} (make it with ref_derivatives={m})")
        space: Any = env.action_space  # a Box (its low and high are read)
        if space.shape != (1,):
            raise ValueError(f"env.action_space must have shape (1,), got {space.shape}")
        low, high = float(space.low[0]), float(space.high[0])
        self.controller: Controller
        if hasattr(controller, "step"):  # a controller; a design has no step of its own
            self.controller = cast("LimitableController", controller).with_limits(low, high)
        else:
            self.controller = cast("LimitableDesign", controller).replace(
                u_min=low, u_max=high).controller()
        self.label: str = getattr(self.controller, "label")
        self.duration = float(env.get_wrapper_attr("duration"))  # of the env's episodes (s)
        self._i_y = names.index(env.get_wrapper_attr("output"))
        self._m = m

    def reset(self, obs: np.ndarray) -> None:
        """Start the controller at rest at the first observation's measured output."""
        self.controller.reset(float(obs[self._i_y]))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (ndarray (1,), V) for observation ``obs``."""
        o = obs.tolist()
        return np.array([self.controller.step(o[0], o[self._i_y], o[1:1 + self._m])])

    @property
    def state(self) -> np.ndarray | None:
        """Copy of the controller's state (for ADRC the ESO estimate)."""
        return self.controller.state

    def config(self) -> dict[str, Any]:
        """Plain-data description of the controller."""
        return self.controller.config()


#: The former names of :class:`ControllerPolicy` for an ADRC and a PID (kept: one class).
ADRCPolicy = PIDPolicy = ControllerPolicy


class SwitchingPolicy:
    """Hands a running loop from one policy's controller to the next at given times.

    At the first step at or after each switch time the next policy's controller takes over
    bumplessly (``bumpless(u, y, r, rd)`` with the last applied u, as
    :func:`adrc_mj.simulate` does with ``switch=``; a controller without it is reset at the
    measured output). For example PID to eADRC at 5 s::

        SwitchingPolicy([ControllerPolicy(tuning.design("PID"), env),
                         (5.0, ControllerPolicy(tuning.design("eADRC"), env))])

    Parameters
    ----------
    policies : sequence
        The first :class:`ControllerPolicy`, then ``(t, ControllerPolicy)`` pairs with
        increasing switch times t (s, > 0).

    Attributes
    ----------
    label : str
        ``"PID->eADRC"``: the labels in order.
    active : ControllerPolicy
        The policy whose controller runs now.
    """

    def __init__(self, policies: Sequence[Any]) -> None:
        if not policies or not isinstance(policies[0], ControllerPolicy):
            raise ValueError(f"policies must start with a ControllerPolicy, got {policies!r}")
        first, rest = policies[0], list(policies[1:])
        times = []
        for item in rest:
            if not (isinstance(item, tuple) and len(item) == 2
                    and isinstance(item[1], ControllerPolicy)):
                raise ValueError(f"each switch must be a (t, ControllerPolicy) pair, got "
                                 f"{item!r}")
            times.append(real("switch time", item[0], positive=True))
        if times != sorted(set(times)):
            raise ValueError(f"switch times must increase, got {times}")
        if any(p.controller.ts != first.controller.ts for _, p in rest):
            raise ValueError("every switched policy's controller must have the same ts")
        last = first.duration - first.controller.ts  # the time of an episode's last step
        late = [t for t in times if t > last + 1e-12]
        if late:
            raise ValueError(f"switch times must lie before the episode's last step at "
                             f"{last:g} s (episodes of {first.duration:g} s): at {late} s the "
                             f"controller switched to would never run")
        self._first, self._switches = first, [(t, p) for t, (_, p) in zip(times, rest)]
        self.label = "->".join([first.label, *(p.label for _, p in self._switches)])
        self.reset_count()

    @property
    def episode_label(self) -> str:
        """The labels of the policies that ran since the last reset, in order (``"PID"``
        if the episode ended before the first switch)."""
        return "->".join(p.label for p in [self._first, *(p for _, p in self._switches)]
                         [:self._next + 1])

    def reset_count(self) -> None:
        """Back to the first policy, at sample 0."""
        self.active, self._k, self._next, self._u = self._first, 0, 0, 0.0

    def reset(self, obs: np.ndarray) -> None:
        """Start with the first policy at rest at the first observation."""
        self.reset_count()
        self.active.reset(obs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (ndarray (1,), V) of the policy active at this sample."""
        t = self._k * self.active.controller.ts
        while self._next < len(self._switches) and t >= self._switches[self._next][0] - 1e-12:
            policy = self._switches[self._next][1]
            ctrl, o = policy.controller, obs.tolist()
            if hasattr(ctrl, "bumpless"):
                ctrl.bumpless(self._u, o[policy._i_y], o[0], o[1:1 + policy._m])
            else:
                ctrl.reset(o[policy._i_y])
            self.active, self._next = policy, self._next + 1
        action = self.active(obs)
        self._u, self._k = float(action[0]), self._k + 1
        return action

    def config(self) -> dict[str, Any]:
        """The policies' controllers and the switch times."""
        return {"controller": "switching", "label": self.label,
                "first": self._first.config(),
                "switches": [{"t": t, "controller": p.config()} for t, p in self._switches]}


def run_episode(env: gym.Env[Any, Any], policy: Any, seed: int | None = None) -> Trajectory:
    """Run one recorded episode of ``env`` with ``policy`` until it terminates or is truncated.

    Parameters
    ----------
    env : gymnasium.Env
        A tracking env (possibly wrapped, e.g. by ``gym.make``); this episode is recorded
        (``reset(options={"record": True})``) whatever the env's ``record``.
    policy : ControllerPolicy or any object with ``reset(obs)`` and ``__call__(obs)``
        Optional ``state`` (recorded as ``x_hat``), ``label`` and ``config()``.
    seed : int, optional
        Passed to ``env.reset``.

    Returns
    -------
    adrc_mj.simulation.simulate.Trajectory
        The env's closed loop over the applied samples, ``x_hat`` the policy's states and
        ``f_hat`` its controller's estimate of the total disturbance f from them (an ADRC
        policy; :func:`adrc_mj.simulation.simulate.estimate_f` on the episode's reference).

    Raises
    ------
    adrc_mj.core.errors.DivergenceError
        The physics diverged (the env's ``info["divergence"]``) or the policy's controller
        did; its ``partial_trajectory`` holds the samples run until then, as from
        :func:`adrc_mj.simulate`.
    Exception
        Whatever else policy or env raise, unchanged.
    """
    obs, _ = env.reset(seed=seed, options={"record": True})
    config = policy.config() if hasattr(policy, "config") else repr(policy)
    states: list[Any] | None = [] if hasattr(policy, "state") else None
    try:
        policy.reset(obs)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            if states is not None:
                states.append(policy.state)
            if "divergence" in info:
                raise info["divergence"]
            done = terminated or truncated
    except DivergenceError as err:
        err.partial_trajectory = _episode(env, policy, _label(policy), config, states)
        raise
    return _episode(env, policy, _label(policy), config, states)


def _label(policy: Any) -> str:
    """The run's label: the policies that ran (a :class:`SwitchingPolicy`'s
    ``episode_label``), else the policy's label or class name."""
    return str(getattr(policy, "episode_label", None) or
               getattr(policy, "label", type(policy).__name__))


def _episode(env: gym.Env[Any, Any], policy: Any, label: str, config: Any,
             states: Sequence[Any] | None) -> Trajectory:
    """The env's recorded episode with the policy's ``states`` (None: none) as ``x_hat`` and
    the f estimate of the policy's ``controller`` (if any) from them as ``f_hat``."""
    traj = env.get_wrapper_attr("trajectory")(label, config)
    x_hat = None if states is None else np.array(states[:traj.t.size])
    f_hat = estimate_f(getattr(policy, "controller", None),
                       env.get_wrapper_attr("scenario").reference, traj.t, x_hat)
    return dataclasses.replace(traj, x_hat=x_hat, f_hat=f_hat)
