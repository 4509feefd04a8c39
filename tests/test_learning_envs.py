"""The v1 envs (TwoMass-v1, DCMotor-v1): gymnasium's checker, observations and rewards
recomputed by hand from ``info``, the no-trap termination penalty, episode draws, the vector
env lane by lane against plain envs, and the numpy MLP policy against hand computations."""

import math
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import adrc_mj  # noqa: F401
from adrc_mj import simulate
from adrc_mj.envs import LEARNING_ENVS
from adrc_mj.simulation.disturbances import (AngleHarmonics, PlantChange,
                                             StepDisturbance, Sum)
from adrc_mj.envs.learning import EpisodeLoad
from adrc_mj.agents.features import ObservationSpec
from adrc_mj.agents.mlp import MLPController, MLPPolicy


@pytest.mark.parametrize("env_id, steps", [("adrc_mj/DCMotor-v1", 400),   # 2 s at 5 ms
                                           ("adrc_mj/TwoMass-v1", 400)])  # 4 s at 10 ms
def test_check_env_spaces_and_registration(env_id, steps):
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []  # v0 warned of its spaces
    u = env.unwrapped
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and env.observation_space.high[0] == 10
    assert env.action_space.low[0] == -1 and env.action_space.high[0] == 1
    assert env.spec.max_episode_steps == u.n_steps == round(u.duration / u.control_dt)
    assert env.spec.max_episode_steps == steps and sorted(LEARNING_ENVS) == [
        "adrc_mj/DCMotor-v1", "adrc_mj/TwoMass-v1"]
    assert gym.spec(env_id).max_episode_steps is None  # no default length to cut at
    assert u.metadata["render_fps"] == round(1 / u.control_dt)
    for section in ("## Action space", "## Observation space", "## Rewards", "## Starting state",
                    "## Episode end", "## Arguments", "## Version history"):
        assert section in type(u).__doc__, section


def test_control_dt_refusal_names_it_and_the_allowed_values():
    with pytest.raises(ValueError, match=r"control_dt must be one of \[0.001, 0.002, 0.005, "
                                         r"0.01\] s.*got 0.0033"):
        gym.make("adrc_mj/TwoMass-v1", control_dt=0.0033)


@pytest.mark.parametrize("kwargs, steps", [({}, 400), ({"duration": 6.0}, 600),
                                           ({"control_dt": 0.001}, 4000)])
def test_episode_runs_its_duration_whatever_duration_and_control_dt(kwargs, steps):
    """An episode lasts duration / control_dt steps (4 s / 10 ms by default; 6 s / 10 ms;
    4 s / 1 ms), and the made env's spec says so: the registered max_episode_steps of 400
    cut the longer two at 400 steps without a word (gym.make's TimeLimit). Plain env and
    vector lanes alike; an explicit max_episode_steps still cuts."""
    env = gym.make("adrc_mj/TwoMass-v1", noise_std=0.0, **kwargs)
    assert env.spec.max_episode_steps == steps
    env.reset(seed=0)
    for k in range(1, steps + 1):
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        assert not terminated and truncated == (k == steps)
    assert info["t"] == pytest.approx(kwargs.get("duration", 4.0))
    venv = gym.make_vec("adrc_mj/TwoMass-v1", num_envs=2, vectorization_mode="vector_entry_point",
                        noise_std=0.0, **kwargs)
    venv.reset(seed=0)
    ends = [int(np.flatnonzero(venv.step(np.zeros((2, 1), np.float32))[3]).size)
            for _ in range(steps)]
    assert ends[-1] == 2 and sum(ends) == 2
    short = gym.make("adrc_mj/TwoMass-v1", max_episode_steps=50, **kwargs)
    short.reset(seed=0)
    assert [short.step(np.zeros(1, np.float32))[3] for _ in range(50)][-1]


def quiet_env(**kwargs):
    return gym.make("adrc_mj/TwoMass-v1", noise_std=0.0, encoder_counts=0, **kwargs)


def test_observation_and_reward_recomputed_from_info():
    env = quiet_env()
    obs, info = env.reset(seed=3)
    dt, a_prev, z, y_prev = 0.01, 0.0, 0.0, info["y"]
    rng = np.random.default_rng(0)
    for k in range(120):
        a = float(rng.uniform(-0.4, 0.4))
        obs, reward, term, trunc, info = env.step(np.array([a], np.float32))
        r, (r1, r2), y = info["r"], info["rd"], info["y"]  # noise-free: y_meas = y
        z += (r - y) * dt
        v = (y - y_prev) / dt
        a32 = float(np.float32(a))  # the action applied over the period just ended
        # scales: Y = 1 rad, T = 0.2 s (the reference filter), integral time 1 s
        expected = [r - y, r, r1 * 0.2, r2 * 0.04, v * 0.2, a32, z]
        assert np.allclose(obs, np.clip(expected, -10, 10), rtol=1e-6, atol=1e-6), k
        assert math.isclose(reward, -(abs(r - y) + 0.1 * (a32 - a_prev) ** 2), rel_tol=1e-12)
        a_prev, y_prev = a32, y
        assert not (term or trunc)


def test_ending_early_never_pays():
    env = quiet_env()
    env.reset(seed=0)
    rewards, u = [], env.unwrapped
    while True:  # full voltage: the shaft twists too far or the error runs away
        _, reward, term, trunc, info = env.step(np.array([1.0], np.float32))
        rewards.append(reward)
        if term or trunc:
            break
    assert term and "termination" in info
    steps_left = u.n_steps - len(rewards)
    assert steps_left > 0
    # the last reward carries the worst possible cost of every step left
    assert rewards[-1] <= -u.max_step_cost * steps_left
    assert all(-u.max_step_cost <= r <= 0 for r in rewards[:-1])
    assert sum(rewards) <= -u.max_step_cost * steps_left + sum(rewards[:-1])
    assert u.max_step_cost == 4.0 + 0.0 + 4 * 0.1


def test_reference_and_load_drawn_per_episode_from_the_seed():
    env = gym.make("adrc_mj/TwoMass-v1")
    env.reset(seed=5)
    first = env.unwrapped.scenario
    env.reset()
    second = env.unwrapped.scenario
    env.reset(seed=5)
    again = env.unwrapped.scenario
    assert first.reference != second.reference and first.disturbance != second.disturbance
    assert first == again
    assert [type(p).__name__ for p in first.disturbance.parts] == ["StepDisturbance",
                                                                   "OrnsteinUhlenbeck"]


SCENARIO_MODELS = {  # plant changes and encoder faults in every episode
    "changes": (PlantChange(0.2, "load_inertia", 2.0, relative=True),
                PlantChange(0.3, "friction", 0.02)),
    "sensor_faults": {"outlier_rate": 20.0, "outlier_std": 0.01, "dropout_rate": 10.0,
                      "dropout_length": 0.02}}


COGGING = {"load": Sum((StepDisturbance((0.2,), (0.02,)),
                         AngleHarmonics("motor_angle", 12, (0.02, 0.005), (1, 2))))}


@pytest.mark.parametrize("models", [{}, SCENARIO_MODELS, COGGING],
                         ids=["plain", "changes+faults", "cogging"])
def test_vector_env_lanes_equal_plain_envs(models):
    load = EpisodeLoad(1, (0.1, 0.4), (-0.05, 0.05), ou_std=0.01)
    n, kwargs = 2, {"duration": 0.5, "load": load, **models}  # 50-step episodes: autoresets
    venv = gym.make_vec("adrc_mj/TwoMass-v1", num_envs=n, vectorization_mode="vector_entry_point",
                        **kwargs)
    envs = [gym.make("adrc_mj/TwoMass-v1", **kwargs) for _ in range(n)]
    obs, _ = venv.reset(seed=10)
    assert np.array_equal(obs, [e.reset(seed=10 + i)[0] for i, e in enumerate(envs)])
    rng, done, ends = np.random.default_rng(1), [False] * n, 0
    for k in range(130):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(a)
        assert info == {}
        for i, e in enumerate(envs):
            o, r, t1, t2 = (*e.reset()[:1], 0.0, False, False) if done[i] else e.step(a[i])[:4]
            assert np.array_equal(o, obs[i]) and math.isclose(r, rew[i], abs_tol=1e-12), (k, i)
            assert (t1, t2) == (term[i], trunc[i]), (k, i)
            done[i] = t1 or t2
            ends += done[i]
    assert ends >= 2 * n


def test_plant_changes_and_faults_act_in_the_v1_env():
    """One episode with and without each: a plant change leaves the run equal up to its time
    (0.2 s: sample 20 at 10 ms) and changes it after; dropouts hold the measured angle."""
    def episode(**models):
        env = gym.make("adrc_mj/TwoMass-v1", duration=0.5, record=True,
                       load=EpisodeLoad(1, (0.1, 0.4), (-0.05, 0.05)), **models).unwrapped
        env.reset(seed=4)
        for _ in range(50):
            env.step(np.array([0.3], dtype=np.float32))
        return env.trajectory("run")

    plain = episode()
    changed = episode(changes=SCENARIO_MODELS["changes"])
    assert np.array_equal(plain.y[:21], changed.y[:21])
    assert np.max(np.abs(plain.y[22:] - changed.y[22:])) > 1e-4
    faulty = episode(sensor_faults={"dropout_rate": 10.0, "dropout_length": 0.05})
    held = np.count_nonzero(np.diff(faulty.y_meas) == 0)
    assert held > np.count_nonzero(np.diff(plain.y_meas) == 0) + 4  # >= one 5-sample hold
    with pytest.raises(ValueError, match="sensor_faults may set"):
        gym.make("adrc_mj/TwoMass-v1", sensor_faults={"spikes": 1.0})



def test_headless_render_without_mujoco_gl_names_it():
    code = ("import gymnasium as gym, adrc_mj\n"
            "env = gym.make('adrc_mj/TwoMass-v1', render_mode='rgb_array'); env.reset(seed=0)\n"
            "env.render()\n")
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY",
                                                                "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode != 0 and "MUJOCO_GL=egl" in out.stderr


def test_mlp_forward_by_hand():
    # h = relu(x W0 + b0) = relu([1 + 4 + 0.5, -1 + 1 - 1]) = [5.5, 0]; a = tanh(0.55 - 0.2)
    policy = MLPPolicy([(np.array([[1.0, -1.0], [2.0, 0.5]]), np.array([0.5, -1.0])),
                        (np.array([[0.1], [3.0]]), np.array([-0.2]))],
                       obs_mean=np.array([1.0, -2.0]), obs_var=np.array([4.0, 0.25]),
                       obs_epsilon=0.0)
    # normalised (3 - 1)/2 = 1, (-1 + 2)/0.5 = 2
    assert math.isclose(policy(np.array([3.0, -1.0]))[0], math.tanh(0.35), rel_tol=1e-15)


def test_mlp_forward_equals_a_loop_reimplementation(tmp_path):
    rng = np.random.default_rng(2)
    sizes = [7, 16, 16, 1]
    layers = [(rng.normal(size=(a, b)), rng.normal(size=b)) for a, b in zip(sizes, sizes[1:])]
    policy = MLPPolicy(layers, obs_mean=rng.normal(size=7), obs_var=rng.uniform(0.5, 2, 7),
                       meta={"note": "test"})
    path = tmp_path / "p.npz"
    policy.save(path)
    loaded = MLPPolicy.load(path)
    x = rng.normal(size=(20, 7))
    for row in x:
        h = [(v - m) / math.sqrt(s + 1e-8) for v, m, s in zip(row, policy.obs_mean,
                                                              policy.obs_var)]
        for j, (W, b) in enumerate(layers):
            h = [sum(h[i] * W[i][o] for i in range(len(h))) + b[o] for o in range(len(b))]
            h = [math.tanh(v) for v in h] if j == len(layers) - 1 else [max(v, 0.0) for v in h]
        assert math.isclose(loaded(row)[0], h[0], rel_tol=1e-12, abs_tol=1e-14)
        row32 = row.astype(np.float32)  # act1 rounds its input to float32, as the env does
        assert math.isclose(loaded.act1(row.tolist()), loaded(row32)[0], rel_tol=1e-12,
                            abs_tol=1e-14)
    assert np.array_equal(loaded(x), policy(x)) and loaded.meta == {"note": "test"}


def test_mlp_as_env_policy_and_as_controller_give_the_same_run():
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    rng = np.random.default_rng(4)
    sizes = [7, 8, 1]
    policy = MLPPolicy([(0.3 * rng.normal(size=(a, b)), 0.1 * rng.normal(size=b))
                        for a, b in zip(sizes, sizes[1:])])
    env = gym.make("adrc_mj/TwoMass-v1", duration=1.0,
                   load=EpisodeLoad(1, (0.2, 0.8), (-0.05, 0.05), ou_std=0.01))
    obs, _ = env.reset(seed=8)
    u_env = []
    for _ in range(100):
        obs, _, term, trunc, info = env.step(policy(obs).astype(np.float32))
        u_env.append(info["u"])
    controller = MLPController(policy, features=ObservationSpec(0.01, time_scale=0.2))
    traj = simulate(controller, MujocoPlant("two_mass", output="load_angle", control_dt=0.01),
                    env.unwrapped.scenario)
    assert np.allclose(traj.u[:100], u_env, rtol=0, atol=1e-9)
    assert np.ptp(traj.u) > 0.1


def test_frame_stacked_mlp_controller_is_gymnasiums_frame_stack_on_the_env():
    """A policy of 3 stacked observations: MLPController's stack against gymnasium's
    FrameStackObservation (padding with the reset observation) + FlattenObservation on the
    env, over an episode; a stack of the wrong size is refused."""
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    rng = np.random.default_rng(5)
    sizes = [21, 8, 1]
    policy = MLPPolicy([(0.15 * rng.normal(size=(a, b)), 0.05 * rng.normal(size=b))
                        for a, b in zip(sizes, sizes[1:])], meta={"frame_stack": 3})
    env = gym.make("adrc_mj/TwoMass-v1", duration=1.0,
                   load=EpisodeLoad(1, (0.2, 0.8), (-0.05, 0.05), ou_std=0.01))
    stacked = gym.wrappers.FlattenObservation(gym.wrappers.FrameStackObservation(env, 3))
    obs, _ = stacked.reset(seed=8)
    u_env = []
    for _ in range(100):
        obs, _, term, trunc, info = stacked.step(policy(obs).astype(np.float32))
        u_env.append(info["u"])
        assert not term, info["termination"]
    controller = MLPController(policy, features=ObservationSpec(0.01, time_scale=0.2))
    assert controller.frame_stack == 3
    traj = simulate(controller, MujocoPlant("two_mass", output="load_angle", control_dt=0.01),
                    env.unwrapped.scenario)
    assert np.allclose(traj.u[:100], u_env, rtol=0, atol=1e-9)
    assert np.ptp(traj.u) > 0.1
    with pytest.raises(ValueError, match="frame_stack 2, the policy takes 21"):
        MLPController(policy, features=ObservationSpec(0.01, time_scale=0.2), frame_stack=2)


def _small_policy(seed=4):
    rng = np.random.default_rng(seed)
    sizes = [7, 8, 1]
    return MLPPolicy([(0.3 * rng.normal(size=(a, b)), 0.1 * rng.normal(size=b))
                      for a, b in zip(sizes, sizes[1:])],
                     meta={"features": ObservationSpec(0.01, time_scale=0.2).config()})


def test_held_controller_at_1ms_is_the_10ms_loop():
    """A 10 ms policy stepped at 1 ms (acting every 10th sample, holding u) on a 1 ms plant
    runs the loop of the same policy at 10 ms on a 10 ms plant: the same mj_step sequence."""
    from adrc_mj.plants.mujoco_plant import MujocoPlant
    from adrc_mj.simulation.signals import FilteredSteps, Scenario, SensorModel, StepDisturbance

    policy = _small_policy()
    sc = Scenario(FilteredSteps((0.0, 0.6), (0.5, -0.3), 0.2, 2), 1.0,
                  StepDisturbance((0.4,), (0.03,)), SensorModel(noise_std=0.0))
    slow = simulate(MLPController(policy), MujocoPlant("two_mass", output="load_angle",
                                                        control_dt=0.01), sc)
    fast = simulate(MLPController(policy, ts=1e-3),
                    MujocoPlant("two_mass", output="load_angle", control_dt=1e-3), sc)
    assert np.ptp(slow.u) > 0.1
    assert np.allclose(fast.u[::10], slow.u, rtol=0, atol=1e-12)
    assert np.allclose(fast.y[::10], slow.y, rtol=0, atol=1e-12)
    blocks = fast.u[:1000].reshape(100, 10)
    assert np.all(blocks == blocks[:, :1])  # held within each 10 ms
    with pytest.raises(ValueError, match="ts must divide the policy's control_dt"):
        MLPController(policy, ts=3e-3)


def test_sac_in_the_robustness_lanes_is_the_held_controller_on_the_varied_plant():
    """The SAC lanes of baseline.run_robustness (the sweep's custom-controller path at 1 ms,
    gain ratio and MJCF overrides of the study) against simulate() of the held controller on
    a MujocoPlant with the same overrides and the gain applied by hand."""
    from adrc_mj.studies import baseline
    from adrc_mj.simulation import metrics
    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.studies.robustness import studies as rs
    from adrc_mj.studies.sweep import runner

    policy = _small_policy(5)
    study = next(s for s in rs.studies(2) if s.kind == "mc" and s.plant == "two_mass")
    lanes = baseline._sac_lanes(baseline._study_lanes(study)[:1], study.model, policy)
    got, status = runner.run_lanes(study.model, lanes, study.spec.duration)
    lane = lanes[0]
    assert lane.mjcf and lane.scenario.reference.filter_order == 2

    class Gain:  # the amplifier error, by hand
        def __init__(self, c, g):
            self.c, self.g, self.ts, self.ref_derivatives = c, g, c.ts, c.ref_derivatives
            self.state = None

        def reset(self, y0=0.0):
            self.c.reset(y0)

        def step(self, r, y, rd=()):
            return self.g * self.c.step(r, y, rd)

    plant = BatchMujocoPlant("two_mass", output="load_angle", params=[lane.mjcf],
                             control_dt=1e-3).lane_plant(0)
    traj = simulate(Gain(MLPController(policy, ts=1e-3), lane.gain_ratio), plant,
                    lane.scenario)
    assert status[0] == "ok"
    assert math.isclose(got["iae"][0], metrics.iae(traj, lane.windows.step), rel_tol=1e-6)
