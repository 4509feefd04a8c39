"""Train SAC (stable-baselines3) on adrc_mj/TwoMass-v1 and export its actor to plain numpy.

Needs the ``rl`` extra (``make rl-train`` installs it and runs this). The env draws the
reference steps, the load steps and an Ornstein-Uhlenbeck load anew each episode and adds
encoder noise; gymnasium's ``NormalizeObservation`` scales the observations (its statistics
are frozen and exported with the weights), SB3's ``Monitor`` logs the episodes. Seeds are
fixed (``--seed``). Training stops at ``--steps`` or at ``--minutes`` of wall time, whichever
comes first; the step count reached is written into the ``.npz``'s meta.

Outputs: ``--out`` (``.npz``, :class:`adrc_mj.mlp.MLPPolicy`), ``--curve`` (PNG of the
episode returns), both written atomically. The export is checked against SB3's
``predict(deterministic=True)`` on 2000 observations (largest difference printed).

    nice -n 15 .venv/bin/python scripts/train_sac.py --minutes 28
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
from adrc_mj.atomic import atomic_file
from adrc_mj.mlp import MLPPolicy

HERE = Path(__file__).resolve().parent


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300_000, help="most env steps (default 300000)")
    p.add_argument("--minutes", type=float, default=28.0, help="wall-time limit (min)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(HERE / "sac_two_mass.npz"))
    p.add_argument("--curve", default=str(HERE / "sac_two_mass_curve.png"))
    return p.parse_args()


#: Training configuration (written into the .npz meta).
CONFIG = {
    "env": "adrc_mj/TwoMass-v1", "env_kwargs": {"noise_std": 2e-4, "du_weight": 0.1},
    "algorithm": "SAC", "net_arch": [64, 64], "learning_rate": 1e-3, "buffer_size": 200_000,
    "batch_size": 64, "learning_starts": 1_000, "gamma": 0.98, "tau": 0.01,
    "train_freq": 1, "gradient_steps": 1, "wrappers": ["NormalizeObservation", "Monitor"],
}


def make_env(seed: int):  # type: ignore[no-untyped-def]
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(CONFIG["env"], **CONFIG["env_kwargs"])
    env = gym.wrappers.NormalizeObservation(env)
    env = Monitor(env)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def export(model, norm, steps: int, meta: dict) -> MLPPolicy:  # type: ignore[no-untyped-def]
    """The SB3 actor (latent_pi ReLU layers, mu, tanh) and the frozen normalisation."""
    import torch

    actor = model.policy.actor
    linears = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]
    weights = [(m.weight.detach().cpu().numpy().T.astype(float),
                m.bias.detach().cpu().numpy().astype(float)) for m in linears]
    rms = norm.obs_rms
    return MLPPolicy(weights, obs_mean=np.asarray(rms.mean, dtype=float),
                     obs_var=np.asarray(rms.var, dtype=float), obs_epsilon=float(norm.epsilon),
                     meta={**meta, "steps": steps})


def check_export(model, policy, seed: int) -> float:  # type: ignore[no-untyped-def]
    """Largest |numpy actor - SB3 predict(deterministic=True)| on normalised observations."""
    x = np.random.default_rng(seed).normal(size=(2000, policy.n_obs)).astype(np.float32)
    sb3, _ = model.predict(x, deterministic=True)
    return float(np.max(np.abs(policy.actor(x.astype(float)) - sb3)))


def plot_curve(path: str, steps: list[int], returns: list[float], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(steps, returns, ".", ms=3, alpha=0.4, label="episode return")
    if len(returns) >= 10:
        k = 10
        ax.plot(steps[k - 1:], np.convolve(returns, np.ones(k) / k, "valid"),
                label=f"mean of {k} episodes")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return (symlog)")
    ax.set_title(title, fontsize=9)
    ax.set_yscale("symlog", linthresh=100.0)  # terminated episodes carry their penalty
    ax.set_ylim(min(returns) * 1.1, 0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main() -> None:
    args = parse_args()
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    load = os.getloadavg()
    env = make_env(args.seed)
    model = SAC("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": CONFIG["net_arch"]},
                **{k: CONFIG[k] for k in ("learning_rate", "buffer_size", "batch_size",
                                          "learning_starts", "gamma", "tau", "train_freq",
                                          "gradient_steps")})
    curve_steps: list[int] = []
    curve: list[float] = []
    start = time.monotonic()

    class Log(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    curve_steps.append(self.num_timesteps)
                    curve.append(float(info["episode"]["r"]))
                    if len(curve) % 20 == 0:
                        print(f"{self.num_timesteps} steps, {time.monotonic() - start:.0f} s: "
                              f"mean return of the last 20 episodes "
                              f"{np.mean(curve[-20:]):.1f}", flush=True)
            return time.monotonic() - start < args.minutes * 60

    model.learn(total_timesteps=args.steps, callback=Log())
    wall = time.monotonic() - start
    model.save(Path(args.out).with_suffix(".sb3.zip"))  # the full SB3 model, not committed
    norm = env.get_wrapper_attr("obs_rms"), env.get_wrapper_attr("epsilon")
    features = env.unwrapped.features.config()
    meta = {"config": CONFIG, "seed": args.seed, "wall_s": round(wall, 1),
            "load_at_start": [round(v, 2) for v in load], "load_at_end":
            [round(v, 2) for v in os.getloadavg()], "episodes": len(curve),
            "features": features, "torch": torch.__version__,
            "curve": {"steps": curve_steps, "returns": [round(r, 3) for r in curve]},
            "nproc": os.cpu_count(), "uptime": subprocess.run(
                ["uptime"], capture_output=True, text=True).stdout.strip()}

    class _Norm:
        obs_rms, epsilon = norm

    policy = export(model, _Norm, int(model.num_timesteps), meta)
    diff = check_export(model, policy, args.seed)
    policy.meta["export_max_abs_diff"] = diff
    policy.save(args.out)
    plot_curve(args.curve, curve_steps, curve,
               f"SAC on TwoMass-v1: {model.num_timesteps} steps in {wall / 60:.1f} min "
               f"(seed {args.seed}, load {load[0]:.1f} at start)")
    print(json.dumps({k: meta[k] for k in ("seed", "wall_s", "episodes", "load_at_start",
                                           "load_at_end")}))
    print(f"steps {model.num_timesteps}, export max |numpy - SB3 predict| = {diff:.2e}, "
          f"wrote {args.out} and {args.curve}")


if __name__ == "__main__":
    main()
