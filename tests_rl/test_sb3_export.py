"""The rl path (``make rl-test``, needs the rl extra; not part of ``make test``): the numpy
export of a SAC actor equals stable-baselines3's ``predict(deterministic=True)`` to 1e-6."""

import importlib.util
from pathlib import Path

import numpy as np

from adrc_mj.agents.mlp import MLPPolicy

ROOT = Path(__file__).resolve().parents[1]


def train_script():
    spec = importlib.util.spec_from_file_location("train_sac", ROOT / "scripts/train_sac.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_export_equals_sb3_predict(tmp_path):
    from stable_baselines3 import SAC

    script = train_script()
    env = script.make_env(seed=1, config={**script.CONFIG, "normalize": True, "frame_stack": 1,
                                          "privileged_critic": {}})
    model = SAC("MlpPolicy", env, seed=1, device="cpu", learning_starts=50, batch_size=32,
                policy_kwargs={"net_arch": [32, 32]})
    model.learn(total_timesteps=150)  # weights moved away from their initialisation

    class Norm:
        obs_rms, epsilon = env.get_wrapper_attr("obs_rms"), env.get_wrapper_attr("epsilon")

    policy = script.export(model, Norm, 150, {"features": env.unwrapped.features.config()})
    policy.save(tmp_path / "p.npz")
    loaded = MLPPolicy.load(tmp_path / "p.npz")
    x = np.random.default_rng(0).normal(size=(500, loaded.n_obs)).astype(np.float32)
    sb3, _ = model.predict(x, deterministic=True)
    assert np.max(np.abs(loaded.actor(x.astype(float)) - sb3)) < 1e-6
    # and through the normalisation, as the wrapped env feeds SB3
    raw = 3.0 * x
    mean, var = Norm.obs_rms.mean, Norm.obs_rms.var
    sb3_raw, _ = model.predict(((raw - mean) / np.sqrt(var + Norm.epsilon)).astype(np.float32),
                               deterministic=True)
    assert np.max(np.abs(loaded(raw.astype(float)) - sb3_raw)) < 1e-6


def test_committed_policy_records_its_training():
    policy = MLPPolicy.load(ROOT / "scripts/sac_two_mass.npz")
    meta = policy.meta
    assert meta["steps"] > 0 and meta["config"]["algorithm"] == "SAC"
    assert meta["export_max_abs_diff"] < 1e-6 and meta["wall_s"] <= 30 * 60
    assert meta["steps"] == meta["steps_of_exported"] <= meta["steps_trained"]
    assert meta["steps"] in meta["curve"]["validation"]["steps"]


def test_asymmetric_actor_reads_only_the_env_observation(tmp_path):
    """privileged_critic: the critics also read true signals appended to the observation,
    the actor only the env's own entries (frame-stacked here): its export takes the stacked
    env observation, equals SB3's predict whatever the privileged entries are, and runs as
    an MLPController with the stack read from the meta."""
    from stable_baselines3 import SAC

    from adrc_mj.agents.features import ObservationSpec
    from adrc_mj.agents.mlp import MLPController

    script = train_script()
    config = {**script.CONFIG, "frame_stack": 3,
              "privileged_critic": {"motor_speed": 5.0, "shaft_twist": 0.5}}
    env = script.make_env(seed=1, config=config, train=True)
    public = script.make_env(seed=1, config=config).observation_space.shape[0]
    assert public == 3 * 7 and env.observation_space.shape[0] == public + 2
    model = SAC(script.asymmetric_policy(public), env, seed=1, device="cpu",
                learning_starts=50, batch_size=32, policy_kwargs={"net_arch": [32, 32]})
    model.learn(total_timesteps=150)
    policy = script.export(model, None, 150, {"features": env.unwrapped.features.config(),
                                              "frame_stack": 3})
    assert policy.n_obs == public
    x = np.random.default_rng(0).normal(size=(500, public)).astype(np.float32)
    for hidden in (np.zeros((500, 2)), 5.0 * np.random.default_rng(1).normal(size=(500, 2))):
        sb3, _ = model.predict(np.hstack([x, hidden]).astype(np.float32), deterministic=True)
        assert np.max(np.abs(policy.actor(x.astype(float)) - sb3)) < 1e-6
    policy.save(tmp_path / "p.npz")
    controller = MLPController(tmp_path / "p.npz")
    assert controller.frame_stack == 3 and controller.features == ObservationSpec(
        **env.unwrapped.features.config())
    assert -10.0 <= controller.step(0.5, 0.0, (0.0, 0.0)) <= 10.0
