"""Train SAC (stable-baselines3) on adrc_mj/TwoMass-v1 and export its actor to plain numpy.

Needs the ``rl`` extra (``make rl-train`` installs it and runs this). The env draws the
reference steps, the load steps and an Ornstein-Uhlenbeck load anew each episode and adds
encoder noise; its observation is already scaled (:mod:`adrc_mj.agents.features`), SB3's
``Monitor`` logs the episodes. Seeds are fixed (``--seed``). Training stops at ``--steps``
or at ``--minutes`` of wall time, whichever comes first.

Every ``validation.every`` steps the deterministic actor (exported to numpy) runs one
episode on each validation seed (the training distribution, seeds never used in training)
and, for information only, :mod:`adrc_mj.studies.baseline`'s compare scenario (seed 0); the
snapshot of the best validation return is exported (its step count in the meta, beside
the steps trained, the configuration, wall time, load and the whole curve).

Outputs: ``--out`` (``.npz``, :class:`adrc_mj.agents.mlp.MLPPolicy`), ``--curve`` (PNG of the
episode returns, the validation returns and the compare IAE), both written atomically. The
export is checked against SB3's ``predict(deterministic=True)`` on 2000 observations
(largest difference printed).

    nice -n 10 .venv/bin/python scripts/train_sac.py --minutes 29
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

# imported before training starts, so that a long run uses one version of the package
import adrc_mj  # noqa: F401  (registers the envs)
from adrc_mj.core.atomic import atomic_file
from adrc_mj.agents.mlp import MLPPolicy

HERE = Path(__file__).resolve().parent


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=400_000, help="most env steps (default 400000)")
    p.add_argument("--minutes", type=float, default=28.0, help="wall-time limit (min)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                   help="override one CONFIG entry, e.g. --set 'net_arch=[128, 128]'")
    p.add_argument("--out", default=str(HERE / "sac_two_mass.npz"))
    p.add_argument("--curve", default=str(HERE / "sac_two_mass_curve.png"))
    return p.parse_args()


def configure(overrides: list[str]) -> dict:
    """CONFIG with ``KEY=JSON`` overrides (top-level keys only, each one known)."""
    config = json.loads(json.dumps(CONFIG))
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or key not in config:
            raise ValueError(f"--set must be KEY=JSON with KEY one of {sorted(config)}, "
                             f"got {item!r}")
        config[key] = json.loads(value)
    return config


#: Training configuration (written into the .npz meta; ``--set KEY=JSON`` overrides one entry).
#: Against the first committed run (88,933 steps, IAE 48 on compare's scenario): no
#: ``NormalizeObservation`` (the v1 observation is already scaled to order 1, and the
#: wrapper's running statistics drift under an off-policy replay buffer: old samples stay
#: normalised by old statistics); gamma 0.99 (a 1 s horizon at control_dt 10 ms, the load
#: step's recovery time; 0.98 saw 0.5 s); batch 256; 5000 uniform random steps before
#: learning; episodes of 6 s (two reference steps and two load steps each, levels held
#: longer). Against the second run (1e-3, the env's whole penalty: its validation return
#: fell from -93 at 10 k steps to -247 at 80 k): the termination penalty capped at its
#: discounted worst case (:func:`discounted_penalty`) and a learning rate of 5e-4. That
#: third run (123,783 steps in 29 min) still did not learn: its validation return stayed
#: between -80 and -560, no better than doing nothing. The cause is the hidden state: the
#: load angle alone does not tell the critic the shaft's twist and the motor's speed, which
#: decide where a flexible mode goes (7-minute probes, seed 0, validation returns: -600 to
#: -370 without the twist limit, -61 with the true speeds and twist in the actor's and
#: critic's observation, -37 with the last 8 observations stacked). Now: the critics read
#: the true motor and load speeds, the twist and the load torque as well
#: (``privileged_critic``, :func:`privileged`; never the actor, which sees what a deployed
#: policy gets), and the actor reads the last 4 observations (``frame_stack``, as
#: :class:`adrc_mj.agents.mlp.MLPController` rebuilds them): -4.4 after 400,000 steps in
#: 23 min, against -10.6 with the critics' signals alone.
CONFIG: dict = {
    "env": "adrc_mj/TwoMass-v1",
    "env_kwargs": {"noise_std": 2e-4, "du_weight": 0.1, "duration": 6.0,
                   "reference": {"windows": [[0.0, 1.0], [3.0, 4.0]], "levels": [-1.0, 1.0],
                                 "tau": 0.2},
                   "load": {"count": 2, "times": [1.0, 5.5], "torques": [-0.05, 0.05],
                            "ou_std": 0.01, "ou_tau": 0.2}},
    "algorithm": "SAC", "net_arch": [64, 64], "learning_rate": 5e-4, "buffer_size": 300_000,
    "batch_size": 256, "learning_starts": 5_000, "gamma": 0.99, "tau": 0.01,
    "train_freq": 1, "gradient_steps": 1, "ent_coef": "auto", "target_entropy": "auto",
    "use_sde": False, "sde_sample_freq": -1, "policy_kwargs": {},
    "privileged_critic": {"motor_speed": 5.0, "load_speed": 5.0, "shaft_twist": 0.5,
                          "load_torque": 0.05},
    "frame_stack": 4,
    "normalize": False, "discounted_penalty": True,
    "validation": {"every": 10_000, "seeds": [10_000, 10_001, 10_002, 10_003, 10_004]},
}


def env_kwargs(config: dict) -> dict:
    """The env's keyword arguments of ``config`` (reference and load as their objects)."""
    from adrc_mj.envs.learning import EpisodeLoad, RandomReference

    kwargs = dict(config["env_kwargs"])
    if "reference" in kwargs:
        ref = kwargs["reference"]
        kwargs["reference"] = RandomReference(tuple(map(tuple, ref["windows"])),
                                              tuple(ref["levels"]), ref["tau"])
    if "load" in kwargs:
        load = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs["load"].items()}
        kwargs["load"] = EpisodeLoad(**load)
    return kwargs


def discounted_penalty(env, gamma: float):  # type: ignore[no-untyped-def]
    """The env with its termination penalty (``max_step_cost`` for every step left, up to
    2640 in a 6 s episode, beside step costs of 0.01-1) capped at ``max_step_cost / (1 -
    gamma)``: the discounted return of the worst possible continuation, so that ending early
    still never pays in the objective SAC maximises, and the critic's targets span two
    orders of magnitude less."""
    import gymnasium as gym

    cap = env.unwrapped.max_step_cost / (1.0 - gamma)

    class DiscountedPenalty(gym.Wrapper):  # type: ignore[misc]
        def step(self, action):  # type: ignore[no-untyped-def]
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, max(reward, -cap) if terminated else reward, terminated, truncated, info

    return DiscountedPenalty(env)


def privileged(env, scales: dict[str, float]):  # type: ignore[no-untyped-def]
    """The env with the true signals ``info["outputs"][name] / scale`` (clipped to the
    observation bound) appended to its observation, for the critic only: the actor of
    :func:`asymmetric_policy` reads the env's own entries, which is all a deployed policy
    gets (asymmetric actor-critic, Pinto et al. 2018, "Asymmetric Actor Critic for
    Image-Based Robot Learning")."""
    import gymnasium as gym

    names, scale = list(scales), np.array(list(scales.values()), dtype=float)
    bound = float(env.observation_space.high[0])

    class Privileged(gym.Wrapper):  # type: ignore[misc]
        def __init__(self, inner):  # type: ignore[no-untyped-def]
            super().__init__(inner)
            n = inner.observation_space.shape[0] + len(names)
            self.observation_space = gym.spaces.Box(-bound, bound, (n,), np.float32)

        def _with(self, obs, info):  # type: ignore[no-untyped-def]
            true = np.array([info["outputs"][k] for k in names]) / scale
            return np.concatenate([obs, np.clip(true, -bound, bound)]).astype(np.float32)

        def reset(self, **kwargs):  # type: ignore[no-untyped-def]
            obs, info = self.env.reset(**kwargs)
            unknown = set(names) - set(info["outputs"])  # the plant's outputs: once, here
            if unknown:
                raise ValueError(f"privileged_critic must name outputs of the env's plant "
                                 f"{sorted(info['outputs'])}, got {sorted(unknown)}")
            return self._with(obs, info), info

        def step(self, action):  # type: ignore[no-untyped-def]
            obs, reward, terminated, truncated, info = self.env.step(action)
            return self._with(obs, info), reward, terminated, truncated, info

    return Privileged(env)


def asymmetric_policy(n_public: int):  # type: ignore[no-untyped-def]
    """SB3's SAC policy whose actor reads only the first ``n_public`` observation entries
    (the env's own; the critics read all of them, :func:`privileged`)."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.sac.policies import SACPolicy

    class PublicPart(BaseFeaturesExtractor):  # type: ignore[misc]
        def __init__(self, observation_space):  # type: ignore[no-untyped-def]
            super().__init__(observation_space, n_public)

        def forward(self, obs):  # type: ignore[no-untyped-def]
            return obs[:, :n_public]

    class AsymmetricSACPolicy(SACPolicy):  # type: ignore[misc]
        def make_actor(self, features_extractor=None):  # type: ignore[no-untyped-def]
            return super().make_actor(PublicPart(self.observation_space))

    return AsymmetricSACPolicy


def make_env(seed: int, config: dict | None = None, *, train: bool = False
             ):  # type: ignore[no-untyped-def]
    """The env: the v1 env, ``NormalizeObservation`` if ``config["normalize"]``, SB3's
    ``Monitor`` (the env's own returns), the last ``config["frame_stack"]`` observations
    flattened (if more than 1), in training (``train``) :func:`discounted_penalty` if
    ``config["discounted_penalty"]`` and :func:`privileged` if
    ``config["privileged_critic"]``; reset with ``seed``."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    config = CONFIG if config is None else config
    env = gym.make(config["env"], **env_kwargs(config))
    if config["normalize"]:
        env = gym.wrappers.NormalizeObservation(env)
    env = Monitor(env)  # logs the env's own returns
    if config.get("frame_stack", 1) > 1:  # the last k observations, oldest first
        env = gym.wrappers.FlattenObservation(
            gym.wrappers.FrameStackObservation(env, config["frame_stack"]))
    if train and config.get("discounted_penalty"):
        env = discounted_penalty(env, config["gamma"])
    if train and config.get("privileged_critic"):
        env = privileged(env, config["privileged_critic"])
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def export(model, norm, steps: int, meta: dict) -> MLPPolicy:  # type: ignore[no-untyped-def]
    """The SB3 actor (latent_pi ReLU layers, mu, tanh) and the frozen normalisation
    (``norm`` None: none)."""
    import torch

    actor = model.policy.actor
    linears = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]
    weights = [(m.weight.detach().cpu().numpy().T.astype(float),
                m.bias.detach().cpu().numpy().astype(float)) for m in linears]
    if norm is None:
        return MLPPolicy(weights, meta={**meta, "steps": steps})
    rms = norm.obs_rms
    return MLPPolicy(weights, obs_mean=np.asarray(rms.mean, dtype=float),
                     obs_var=np.asarray(rms.var, dtype=float), obs_epsilon=float(norm.epsilon),
                     meta={**meta, "steps": steps})


def check_export(model, policy, seed: int) -> float:  # type: ignore[no-untyped-def]
    """Largest |numpy actor - SB3 predict(deterministic=True)| on normalised observations."""
    x = np.random.default_rng(seed).normal(size=(2000, policy.n_obs)).astype(np.float32)
    hidden = model.observation_space.shape[0] - policy.n_obs  # the critic's privileged part
    sb3, _ = model.predict(np.hstack([x, np.zeros((len(x), hidden), np.float32)]),
                           deterministic=True)
    return float(np.max(np.abs(policy.actor(x.astype(float)) - sb3)))


def validate(policy: MLPPolicy, env, seeds: list[int]) -> float:  # type: ignore[no-untyped-def]
    """Mean return of the deterministic policy (numpy) over one episode per seed of the
    training distribution (seeds not used in training)."""
    total = 0.0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            a = np.float32(policy(obs.astype(float)))
            obs, reward, terminated, truncated, _ = env.step(a)
            total += float(reward)
            done = terminated or truncated
    return total / len(seeds)


def compare_iae(policy: MLPPolicy) -> float:
    """IAE (rad s) of the policy on :mod:`adrc_mj.studies.baseline`'s ``compare default`` scenario,
    seed 0 (inf if it diverges): information only, never used to choose a policy."""
    from adrc_mj.studies import baseline
    from adrc_mj.simulation import metrics
    from adrc_mj.core.errors import DivergenceError
    from adrc_mj.agents.mlp import MLPController
    from adrc_mj.simulation.simulate import simulate

    config = baseline._config()
    plant = config.model.make_plant(config.output, baseline.SAC_DT)
    controller = MLPController(policy, u_min=plant.u_min, u_max=plant.u_max)
    try:
        return metrics.iae(simulate(controller, plant, baseline.scenario("compare default", 0,
                                                                         config)))
    except DivergenceError:
        return float("inf")


def plot_curve(path: str, curve: dict, title: str) -> None:
    """Episode returns (training, stochastic), validation returns (deterministic) and the
    compare-scenario IAE against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, returns = curve["steps"], curve["returns"]
    fig, (ax, ax_iae) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    ax.plot(steps, returns, ".", ms=3, alpha=0.35, label="training episode return")
    if len(returns) >= 10:
        k = 10
        ax.plot(steps[k - 1:], np.convolve(returns, np.ones(k) / k, "valid"),
                label=f"mean of {k} training episodes")
    v = curve["validation"]
    ax.plot(v["steps"], v["returns"], "o-", ms=4, color="k",
            label=f"validation (deterministic, {len(CONFIG['validation']['seeds'])} episodes)")
    ax.set_ylabel("episode return (symlog)")
    ax.set_title(title, fontsize=9)
    ax.set_yscale("symlog", linthresh=100.0)  # terminated episodes carry their penalty
    ax.set_ylim(min(min(returns), min(v["returns"], default=0)) * 1.1, 0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    iae = np.array(v["compare_iae"], dtype=float)  # NaN: not the two-mass env
    ax_iae.semilogy(v["steps"], np.where(np.isfinite(iae), iae, np.nan), "s-", ms=4,
                    color="tab:red", label="SAC, compare default seed 0 (20 s)")
    if not np.isfinite(iae).any():
        ax_iae.text(0.5, 0.5, "no compare-scenario IAE recorded in this run", ha="center",
                    transform=ax_iae.transAxes)
    ax_iae.set_ylabel("IAE (rad s)")
    ax_iae.set_xlabel("env steps")
    ax_iae.grid(alpha=0.3, which="both")
    ax_iae.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main() -> None:
    args = parse_args()
    config = configure(args.set)
    CONFIG.update(config)
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    if config["normalize"]:
        raise ValueError("normalize must be false for a training run: the validation runs "
                         "the exported policy on raw (already scaled) observations")
    torch.set_num_threads(1)
    load = os.getloadavg()
    env = make_env(args.seed, config, train=True)
    val_env = make_env(args.seed + 1, config)
    public = val_env.observation_space.shape[0]
    policy_class = asymmetric_policy(public) if config["privileged_critic"] else "MlpPolicy"
    model = SAC(policy_class, env, seed=args.seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": config["net_arch"], **config["policy_kwargs"]},
                **{k: config[k] for k in ("learning_rate", "buffer_size", "batch_size",
                                          "learning_starts", "gamma", "tau", "train_freq",
                                          "gradient_steps", "ent_coef", "target_entropy",
                                          "use_sde", "sde_sample_freq")})
    curve: dict = {"steps": [], "returns": [],
                   "validation": {"steps": [], "returns": [], "compare_iae": []}}
    best: dict = {"return": -np.inf}
    start = time.monotonic()

    def validation_point() -> None:
        policy = export(model, None, int(model.num_timesteps),
                        {"features": env.unwrapped.features.config(),
                         "frame_stack": config["frame_stack"]})
        ret = validate(policy, val_env, config["validation"]["seeds"])
        iae = compare_iae(policy) if config["env"] == "adrc_mj/TwoMass-v1" else float("nan")
        v = curve["validation"]
        v["steps"].append(int(model.num_timesteps))
        v["returns"].append(round(ret, 3))
        v["compare_iae"].append(iae)
        if ret > best["return"]:  # SB3 holds this actor now: check the export against it
            best.update({"return": ret, "policy": policy, "steps": int(model.num_timesteps),
                         "diff": check_export(model, policy, args.seed)})
        print(f"{model.num_timesteps} steps, {time.monotonic() - start:.0f} s: validation "
              f"return {ret:.1f}, compare-default IAE {iae:.3f} rad s, last 20 training "
              f"episodes {np.mean(curve['returns'][-20:]):.1f}", flush=True)

    class Log(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    curve["steps"].append(self.num_timesteps)
                    curve["returns"].append(round(float(info["episode"]["r"]), 3))
            if self.num_timesteps % config["validation"]["every"] == 0:
                validation_point()
            return time.monotonic() - start < args.minutes * 60

    model.learn(total_timesteps=args.steps, callback=Log())
    wall = time.monotonic() - start
    validation_point()
    model.save(Path(args.out).with_suffix(".sb3.zip"))  # the full SB3 model, not committed
    meta = {"config": config, "seed": args.seed, "wall_s": round(wall, 1),
            "steps_trained": int(model.num_timesteps), "steps_of_exported": best["steps"],
            "exported": "the snapshot of the best validation return",
            "load_at_start": [round(v, 2) for v in load], "load_at_end":
            [round(v, 2) for v in os.getloadavg()], "episodes": len(curve["returns"]),
            "features": env.unwrapped.features.config(), "torch": torch.__version__,
            "curve": curve, "nproc": os.cpu_count(), "uptime": subprocess.run(
                ["uptime"], capture_output=True, text=True).stdout.strip()}
    diff = best["diff"]
    policy: MLPPolicy = best["policy"]
    policy.meta.update(meta, export_max_abs_diff=diff, steps=best["steps"])
    policy.save(args.out)
    plot_curve(args.curve, curve,
               f"SAC on {config['env']}: {model.num_timesteps} steps in {wall / 60:.1f} min "
               f"(seed {args.seed}, load {load[0]:.1f} at start); exported: {best['steps']}")
    print(json.dumps({k: meta[k] for k in ("seed", "wall_s", "episodes", "load_at_start",
                                           "load_at_end", "steps_of_exported")}))
    print(f"steps {model.num_timesteps}, export max |numpy - SB3 predict| = {diff:.2e}, "
          f"wrote {args.out} and {args.curve}")


if __name__ == "__main__":
    main()
