"""A trained policy in plain numpy: an MLP read from an ``.npz``, as a policy and a controller.

:class:`MLPPolicy` is the deterministic actor of a SAC policy (stable-baselines3's
``latent_pi`` ReLU layers, then ``mu``, squashed by tanh: what ``predict(obs,
deterministic=True)`` returns for a Box action space of [-1, 1]) after the observation
normalisation it was trained with (gymnasium's ``NormalizeObservation``: ``(obs - mean) /
sqrt(var + epsilon)``). It needs neither torch nor jax.

:class:`MLPController` runs it as an :class:`adrc_mj.core.protocols.Controller`: from ``(r, y_meas,
rd)`` it builds the v1 envs' observation (:mod:`adrc_mj.agents.features`), so a policy trained on
``adrc_mj/TwoMass-v1`` runs in :func:`adrc_mj.simulate`, sweeps and robustness studies.

File layout (``.npz``): ``W0, b0, W1, b1, ...`` (layer i maps ``W_i.shape[0]`` inputs to
``W_i.shape[1]`` outputs; the last layer is the output), ``obs_mean``, ``obs_var`` (shape
(obs,)), ``obs_epsilon`` (scalar) and ``meta`` (a JSON string: the training configuration,
the step count, the observation spec).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from adrc_mj.agents.features import REF_DERIVATIVES, ObservationSpec, ScalarFeatures
from adrc_mj.core.validation import integer, limit, real

__all__ = ["MLPPolicy", "MLPController", "policy_factory"]


class MLPPolicy:
    """``a = tanh(W_L relu(... relu(W_0 x + b_0) ...) + b_L)``, ``x`` the normalised observation.

    Parameters
    ----------
    weights : sequence of (ndarray (n_in, n_out), ndarray (n_out,))
        Layers, input first; all but the last followed by ReLU, the last by tanh.
    obs_mean, obs_var : ndarray (n_obs,), optional
        Observation normalisation (default none: mean 0, var 1 - epsilon).
    obs_epsilon : float
    meta : dict, optional
        Plain-data description (training configuration, steps).
    """

    def __init__(self, weights: Sequence[tuple[np.ndarray, np.ndarray]], *,
                 obs_mean: np.ndarray | None = None, obs_var: np.ndarray | None = None,
                 obs_epsilon: float = 1e-8, meta: dict[str, Any] | None = None) -> None:
        self.weights = [(np.ascontiguousarray(W, dtype=float), np.asarray(b, dtype=float))
                        for W, b in weights]
        if not self.weights:
            raise ValueError("weights must hold at least one layer, got none")
        for i, (W, b) in enumerate(self.weights):
            if W.ndim != 2 or b.shape != (W.shape[1],) or not (
                    np.isfinite(W).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {i} must be a finite (n_in, n_out) matrix and (n_out,) "
                                 f"bias, got shapes {W.shape}, {b.shape}")
            if i and W.shape[0] != self.weights[i - 1][0].shape[1]:
                raise ValueError(f"layer {i} takes {W.shape[0]} inputs, layer {i - 1} gives "
                                 f"{self.weights[i - 1][0].shape[1]}")
        self.n_obs, self.n_act = self.weights[0][0].shape[0], self.weights[-1][0].shape[1]
        eps = real("obs_epsilon", obs_epsilon, nonnegative=True)
        mean = np.zeros(self.n_obs) if obs_mean is None else np.asarray(obs_mean, dtype=float)
        var = np.full(self.n_obs, 1.0 - eps) if obs_var is None else np.asarray(obs_var, float)
        if mean.shape != (self.n_obs,) or var.shape != (self.n_obs,) or not np.all(var + eps > 0):
            raise ValueError(f"obs_mean and obs_var must have shape ({self.n_obs},), var + "
                             f"epsilon > 0, got {mean.shape}, {var.shape}")
        self.obs_mean, self.obs_var, self.obs_epsilon = mean, var, eps
        self._inv_std = 1.0 / np.sqrt(var + eps)
        self.meta = dict(meta or {})
        # the normalisation folded into the first layer: x_n W0 + b0 = x W + b
        W0, b0 = self.weights[0]
        self._first = (W0 * self._inv_std[:, None], b0 - (mean * self._inv_std) @ W0)
        if self.n_act == 1:
            self._per_sample()

    def actor(self, x: np.ndarray) -> np.ndarray:
        """The action of already normalised observations ``x`` (n_obs,) or (N, n_obs)."""
        h = np.asarray(x, dtype=float)
        for W, b in self.weights[:-1]:
            h = h @ W
            h += b
            np.maximum(h, 0.0, out=h)
        W, b = self.weights[-1]
        return np.tanh(h @ W + b)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action in [-1, 1] of raw observations ``obs`` (n_obs,) or (N, n_obs): the
        normalisation folded into the first layer (equal to ``actor`` of the normalised
        observations up to rounding)."""
        W, b = self._first
        h = np.asarray(obs, dtype=float) @ W
        h += b
        if len(self.weights) == 1:
            return np.tanh(h)
        np.maximum(h, 0.0, out=h)
        for W, b in self.weights[1:-1]:
            h = h @ W
            h += b
            np.maximum(h, 0.0, out=h)
        W, b = self.weights[-1]
        return np.tanh(h @ W + b)

    def act1(self, obs: Sequence[float]) -> float:
        """The action (float) of one raw observation given as floats, rounded to float32 as
        an env's observation is: the per-sample path of :class:`MLPController` (one action
        only; biases folded into the matrices, preallocated buffers: not thread-safe)."""
        if self.n_act != 1:
            raise ValueError(f"act1 needs a policy with one action, this one has {self.n_act}")
        x, mats, bufs = self._x, self._aug, self._bufs
        x[:-1] = obs
        h = x
        for M, (buf, view) in zip(mats, bufs):
            np.matmul(h, M, out=view)
            np.maximum(view, 0.0, out=view)
            h = buf
        return math.tanh(float(h.dot(self._w_out)))

    def _per_sample(self) -> None:
        """Buffers of :meth:`act1`: each hidden layer [W; b] with a trailing 1 in its input."""
        W0, b0 = self._first
        layers = [(W0, b0), *self.weights[1:]]
        self._aug = [np.vstack([W, b]) for W, b in layers[:-1]]
        self._bufs = []
        for M in self._aug:
            buf = np.ones(M.shape[1] + 1)
            self._bufs.append((buf, buf[:-1]))
        W_out, b_out = layers[-1]
        self._w_out = np.append(W_out[:, 0], b_out[0])
        self._x = np.ones(self.n_obs + 1, dtype=np.float32)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the ``.npz`` (atomically: a half-written file never replaces an old one)."""
        from adrc_mj.core.atomic import atomic_file

        arrays: dict[str, Any] = {f"{k}{i}": a for i, (W, b) in enumerate(self.weights)
                                  for k, a in (("W", W), ("b", b))}
        arrays.update(obs_mean=self.obs_mean, obs_var=self.obs_var,
                      obs_epsilon=np.float64(self.obs_epsilon),
                      meta=np.array(json.dumps(self.meta)))
        with atomic_file(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MLPPolicy:
        """Read a policy written by :meth:`save` (or ``scripts/train_sac.py``)."""
        with np.load(path, allow_pickle=False) as z:
            n = sum(1 for k in z.files if k.startswith("W"))
            weights = [(z[f"W{i}"], z[f"b{i}"]) for i in range(n)]
            return cls(weights, obs_mean=z["obs_mean"], obs_var=z["obs_var"],
                       obs_epsilon=float(z["obs_epsilon"]), meta=json.loads(str(z["meta"])))


class MLPController:
    """An :class:`MLPPolicy` trained on a v1 env, as a :class:`adrc_mj.core.protocols.Controller`.

    Parameters
    ----------
    policy : MLPPolicy or str or path-like
        The policy, or its ``.npz``.
    features : adrc_mj.agents.features.ObservationSpec, optional
        The observation it was trained on; default from ``policy.meta["features"]``.
    u_min, u_max : float
        The voltage range that actions [-1, 1] map to (V), linearly (the env's ctrlrange).
    frame_stack : int, optional
        Observations the policy reads at once, the last ``frame_stack`` ones oldest first
        (gymnasium's ``FrameStackObservation``, padded at the start with the first one, then
        flattened); default ``policy.meta["frame_stack"]``, else 1.
    ts : float, optional
        The period (s) it is stepped at; default the policy's ``control_dt``. A shorter one
        must divide ``control_dt`` (whole multiple within 1e-9): the policy then acts on
        every ``control_dt / ts``-th sample (the first at k = 0) and the voltage is held in
        between, so a plant sampled at ``ts`` sees the same loop as one at ``control_dt``
        (the sweeps and robustness studies run at the model's 1 ms).
    label : str
    """

    ref_derivatives = REF_DERIVATIVES

    def __init__(self, policy: MLPPolicy | str | os.PathLike[str], *,
                 features: ObservationSpec | None = None, frame_stack: int | None = None,
                 u_min: float = -10.0, u_max: float = 10.0, ts: float | None = None,
                 label: str = "SAC") -> None:
        self.policy = policy if isinstance(policy, MLPPolicy) else MLPPolicy.load(policy)
        if features is None:
            if "features" not in self.policy.meta:
                raise ValueError("features must be given: the policy's meta has no 'features'")
            features = ObservationSpec(**self.policy.meta["features"])
        self.frame_stack = integer("frame_stack", self.policy.meta.get("frame_stack", 1)
                                   if frame_stack is None else frame_stack, 1)
        if features.size * self.frame_stack != self.policy.n_obs:
            raise ValueError(f"features give {features.size} observations x frame_stack "
                             f"{self.frame_stack}, the policy takes {self.policy.n_obs}")
        self.features = features
        self.ts = features.control_dt if ts is None else real("ts", ts, positive=True)
        hold = features.control_dt / self.ts
        self.hold = round(hold)
        if self.hold < 1 or not math.isclose(hold, self.hold, rel_tol=1e-9):
            raise ValueError(f"ts must divide the policy's control_dt = "
                             f"{features.control_dt:g} s (a whole number of periods), got "
                             f"ts = {ts!r} s")
        self._k, self._u = 0, 0.0
        self.u_min, self.u_max = limit("u_min", u_min), limit("u_max", u_max)
        if not self.u_min < self.u_max:
            raise ValueError(f"u_min must be < u_max, got {u_min!r}, {u_max!r}")
        self.label = label
        self._memory = ScalarFeatures(features)
        self._frames: list[float] = []

    @property
    def state(self) -> np.ndarray | None:
        """Last measurement, last action and error integral (a copy)."""
        m = self._memory
        return np.array([m.y_prev, m.a_prev, m.z])

    def reset(self, y0: float = 0.0) -> None:
        self._memory.reset()
        self._k, self._u, self._frames = 0, 0.0, []

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        """Voltage u[k] (V) from reference r, measurement y and ``rd = (r', r'')`` (held
        between the policy's samples, see ``ts``)."""
        k, self._k = self._k, self._k + 1
        if k % self.hold:
            return self._u
        obs = self._memory.observe(r, rd[0], rd[1], y)
        if self.frame_stack > 1:  # the last frame_stack observations, oldest first
            self._frames = self._frames[len(obs):] + obs if self._frames else \
                obs * self.frame_stack
            obs = self._frames
        # as in the env: float32 observation and action
        a = float(np.float32(self.policy.act1(obs)))
        self._memory.a_prev = a
        self._u = self.u_min + (a + 1.0) * 0.5 * (self.u_max - self.u_min)
        return self._u

    def config(self) -> dict[str, Any]:
        """Plain-data description: the features, the limits and the policy's meta."""
        return {"controller": "MLPController", "label": self.label,
                "features": self.features.config(), "frame_stack": self.frame_stack,
                "u_min": self.u_min, "u_max": self.u_max,
                "ts": self.ts,
                "policy": {k: v for k, v in self.policy.meta.items() if k != "curve"}}


def policy_factory(policy: MLPPolicy | str | os.PathLike[str], label: str = "SAC"
                   ) -> Any:
    """A controller factory (:mod:`adrc_mj.agents.custom`'s protocol, ``factory(info)``) of the
    policy: an :class:`MLPController` at the plant's ``ts`` (holding its action over the
    policy's control period) on the plant's voltage range, for ``adrc-mj compare
    --controller``, sweeps and the robustness comparison of :mod:`adrc_mj.studies.baseline`."""
    loaded = policy if isinstance(policy, MLPPolicy) else MLPPolicy.load(policy)

    def factory(info: Any) -> MLPController:
        return MLPController(loaded, u_min=info.u_min, u_max=info.u_max, ts=info.ts,
                             label=label)
    return factory
