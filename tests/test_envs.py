"""The gymnasium envs: API conformance, seeding, observation layout, actions, reward, ends."""

import dataclasses
import importlib
import importlib.util
import math
import os
import pathlib
import subprocess
import sys
import textwrap
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import adrc_mj.envs
from adrc_mj.envs.tracking import RandomLoadSteps, TrackingEnv
from adrc_mj.core.errors import DivergenceError
from adrc_mj.plants.mujoco_plant import MujocoPlant
from adrc_mj.agents.policies import ADRCPolicy, run_episode
from adrc_mj.studies.registry import default_tuning
from adrc_mj.simulation.signals import (CallableReference, FilteredSteps, MotionProfile, Sine,
                             StepDisturbance)
from adrc_mj.simulation.simulate import simulate

ENV_IDS = tuple(adrc_mj.envs.ENV_MODELS)
ENCODER_STEP = 2 * math.pi / 4096  # rad, the default 4096 counts per revolution
#: the warnings check_env gives for an env in physical units, and no others
EXPECTED_WARNINGS = ("symmetric and normalized", "minimum value is -infinity",
                     "maximum value is infinity",
                     # gymnasium's own note on a v0 id once v1 is registered (the v1 envs)
                     "is out of date. You should consider upgrading to version `v1`")


def rollout(env, actions, seed):
    """Observations, rewards, flags and infos of one seeded run of ``actions``."""
    out = [env.reset(seed=seed)]
    out += [env.step(a) for a in actions]
    return out


def test_registration_is_idempotent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(adrc_mj.envs)
        importlib.reload(adrc_mj.envs)
    for env_id, model in adrc_mj.envs.ENV_MODELS.items():
        spec = gym.spec(env_id)
        assert spec.entry_point == "adrc_mj.envs.tracking:TrackingEnv"
        assert spec.kwargs == {"model": model}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_passes_with_only_the_physical_units_warnings(env_id):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped, skip_render_check=True)  # rendering: below
    unexpected = [str(w.message) for w in caught
                  if not any(text in str(w.message) for text in EXPECTED_WARNINGS)]
    assert unexpected == []


def test_make_vec_sync_steps_independent_seeded_copies():
    envs = gym.make_vec("adrc_mj/TwoMass-v0", num_envs=2, vectorization_mode="sync")
    obs, info = envs.reset(seed=5)
    assert obs.shape == (2, 7)
    for _ in range(20):
        obs, reward, terminated, truncated, info = envs.step(np.full((2, 1), 2.0))
    assert reward.shape == (2,) and not terminated.any() and not truncated.any()
    np.testing.assert_array_equal(info["u"], [2.0, 2.0])
    # same plant and action: equal true state, different noise (seeds 5 and 6)
    assert info["outputs"]["load_angle"][0] == info["outputs"]["load_angle"][1]
    assert obs[0, 5] != obs[1, 5]
    envs.close()


def test_observation_layout_and_info():
    env = gym.make("adrc_mj/TwoMass-v0", ref_derivatives=2, noise_std=0.0, encoder_counts=0)
    names = env.get_wrapper_attr("observation_names")
    assert names == ("r", "r'", "r''", "load_angle", "motor_angle")
    obs, info = env.reset(seed=0)
    for _ in range(50):
        obs, _, _, _, info = env.step(np.array([3.0]))
    r = env.get_wrapper_attr("reference").evaluate(np.array([info["t"]]), 2)[0]
    np.testing.assert_array_equal(obs[:3], r)
    np.testing.assert_array_equal(info["rd"], r[1:])
    assert info["t"] == pytest.approx(50e-3, rel=1e-12)
    # a perfect sensor shows the true angles
    assert obs[3] == info["y"] == info["outputs"]["load_angle"]
    assert obs[4] == info["outputs"]["motor_angle"]
    assert info["u"] == 3.0 and info["outputs"]["voltage"] == 3.0
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observation_carries_no_true_state(env_id):
    """With the default (noisy, quantised) sensor every measured entry differs from the true
    value of its output, by at most half an encoder step plus 6 noise stds."""
    env = gym.make(env_id)
    names = env.get_wrapper_attr("observation_names")
    m = env.get_wrapper_attr("ref_derivatives")
    sigma = env.unwrapped.sensor.noise_std
    assert sigma > 0.0  # the default sensor is noisy
    obs, _ = env.reset(seed=1)
    for k in range(300):
        obs, _, _, _, info = env.step(np.array([4.0 * math.sin(0.02 * k)]))
        for i, name in enumerate(names[m + 1:], start=m + 1):
            true = info["outputs"][name]
            assert obs[i] != true
            assert abs(obs[i] - true) <= ENCODER_STEP / 2 + 6 * sigma
        true_values = set(info["outputs"].values())
        assert not true_values & set(obs[m + 1:].tolist())


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_and_actions_give_a_bitwise_identical_episode(env_id):
    env = gym.make(env_id, duration=0.2, load=RandomLoadSteps(2, (0.0, 0.2), (-0.05, 0.05)))
    actions = np.random.default_rng(0).uniform(-10, 10, (200, 1))
    first, second = rollout(env, actions, seed=7), rollout(env, actions, seed=7)
    for a, b in zip(first, second):
        for x, y in zip(a, b):
            np.testing.assert_equal(x, y)  # arrays, floats, flags and info dicts, exactly
    assert first[-1][3]  # truncated after duration / control_dt steps
    other = rollout(env, actions, seed=8)
    assert not np.array_equal(first[5][0], other[5][0])  # other noise ...
    loads = [[step[-1]["load_torque"] for step in run[1:]] for run in (first, other)]
    assert loads[0] != loads[1]  # ... and other random loads


def test_random_load_steps_are_drawn_in_their_ranges():
    spec = RandomLoadSteps(count=3, times=(0.1, 0.4), torques=(0.02, 0.08))
    env = gym.make("adrc_mj/DCMotor-v0", duration=0.5, load=spec)
    seen = set()
    for seed in range(3):
        env.reset(seed=seed)
        load = env.get_wrapper_attr("scenario").disturbance
        assert isinstance(load, StepDisturbance) and len(load.times) == 3
        assert all(0.1 <= t <= 0.4 for t in load.times) and list(load.times) == sorted(load.times)
        assert all(0.02 <= a <= 0.08 for a in load.amplitudes)
        seen.add(load.times)
        torques = [env.step(np.zeros(1))[-1]["load_torque"] for _ in range(500)]
        # the torque held over [t_k, t_k + ts) is the sum of the steps at or before t_k
        t = np.arange(500) * 1e-3
        expected = [sum(a for ti, a in zip(load.times, load.amplitudes) if ti <= tk + 1e-12)
                    for tk in t]
        np.testing.assert_allclose(torques, expected, rtol=0, atol=1e-15)
    assert len(seen) == 3
    with pytest.raises(ValueError, match="load.times"):
        TrackingEnv("dc_motor", duration=0.5, load=RandomLoadSteps(times=(0.1, 0.9)))


def test_action_is_validated_and_saturated_at_the_ctrlrange():
    env = gym.make("adrc_mj/DCMotor-v0", duration=0.1, record=True)
    env.reset(seed=0)
    bad = [np.array([np.nan]), np.array([np.inf]), np.array([-np.inf]), np.array([1.0, 2.0]),
           np.float64(1.0), np.zeros((1, 1)), np.array([1.0 + 0.0j]), np.array([1.0 + 2.0j]),
           np.array([True]), np.array(["1.0"]), ["1.0"], np.array([1.0], dtype=object)]
    for action in bad:
        with pytest.raises(ValueError, match="action"):
            env.step(action)
    assert env.unwrapped.plant.data.time == 0.0  # none of them was applied
    lo, hi = env.action_space.low[0], env.action_space.high[0]
    assert (lo, hi) == (-10.0, 10.0)  # models/dc_motor.xml ctrlrange
    _, _, _, _, info = env.step(np.array([25.0]))
    assert info["u"] == hi and info["outputs"]["voltage"] == hi
    _, _, _, _, info = env.step(np.array([-1e300]))
    assert info["u"] == lo
    _, _, _, _, info = env.step(np.array([3], dtype=np.int32))  # integers are real numbers
    assert info["u"] == 3.0
    traj = env.get_wrapper_attr("trajectory")("open loop")
    np.testing.assert_array_equal(traj.u, [hi, lo, 3.0])


def test_reward_is_the_weighted_true_error_and_voltage():
    w = 0.3
    env = gym.make("adrc_mj/DCMotor-v0", reward_weight=w, duration=0.05)
    env.reset(seed=0)
    for u in np.linspace(-12, 12, 50):
        _, reward, _, _, info = env.step(np.array([u]))
        e = info["r"] - info["outputs"]["angle"]
        assert reward == pytest.approx(-(e**2 + w * min(max(u, -10), 10) ** 2) * 1e-3,
                                       rel=1e-12)


def test_terminates_when_leaving_the_safe_range_when_the_linear_model_says():
    """At 10 V the free shaft's angle follows the step response of the linear model; the
    episode terminates at the first sample past 0.5 rad (friction shifts it by < 1 %)."""
    env = gym.make("adrc_mj/DCMotor-v0", safe_range={"angle": 0.5}, noise_std=0.0)
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.array([10.0]))
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert "angle" in info["termination"] and info["outputs"]["angle"] > 0.5
    import control
    G = MujocoPlant("dc_motor", output="angle").linear_model()
    t = np.arange(0, 1.0, 1e-4)
    _, y = control.step_response(10.0 * G, t)
    t_cross = t[np.argmax(y > 0.5)]
    assert steps * 1e-3 == pytest.approx(t_cross, abs=0.01 * t_cross + 1e-3)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.array([0.0]))


def test_truncates_after_duration_over_control_dt_steps():
    env = gym.make("adrc_mj/TwoMassVertical-v0", duration=0.25, control_dt=5e-4)
    env.reset(seed=0)
    flags = [env.step(np.zeros(1))[2:5] for _ in range(500)]
    assert all(not t and not tr for t, tr, _ in flags[:-1])
    terminated, truncated, info = flags[-1]
    assert truncated and not terminated and info["t"] == pytest.approx(0.25)


def test_episode_is_the_foundations_closed_loop_run():
    """run_episode through gym.make equals simulate() on the episode's own scenario, bitwise
    (noise included: the scenario's seed drives the controlled output's sensor)."""
    env = gym.make("adrc_mj/DCMotor-v0", duration=0.5, load=StepDisturbance((0.25,), (0.2,)))
    tuning = default_tuning(env)
    traj = run_episode(env, ADRCPolicy(tuning.adrc("oADRC-B"), env), seed=11)
    scenario = env.get_wrapper_attr("scenario")
    ref = simulate(tuning.adrc("oADRC-B", u_min=-10.0, u_max=10.0),
                   MujocoPlant("dc_motor", output="angle"), scenario)
    n = traj.t.size
    assert n == ref.t.size - 1  # simulate also applies u at t = duration
    for name in ("t", "r", "rd", "y", "y_meas", "u", "d", "x_hat"):
        np.testing.assert_array_equal(getattr(traj, name), getattr(ref, name)[:n])


@pytest.mark.parametrize("reference, m", [
    (Sine(0.5, 3.0), 3),
    (MotionProfile(0.0, 1.0, 0.1, 0.4, smoothness=3), 4),
    (FilteredSteps((0.0, 0.2), (1.0, -0.5), tau=0.05, filter_order=2), 2),
    (CallableReference(lambda t, m: np.column_stack([t**2, 2 * t, 2 + 0 * t][:m + 1]), 2), 2),
])
def test_references_with_their_derivatives_reach_the_observation(reference, m):
    env = gym.make("adrc_mj/DCMotor-v0", reference=reference, ref_derivatives=m, duration=0.3)
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for _ in range(300):
        rows.append(env.step(np.zeros(1))[0])
    expected = reference.evaluate(np.arange(301) * 1e-3, m)
    np.testing.assert_array_equal(np.array(rows)[:, :m + 1], expected)


def test_bad_task_arguments_raise_value_errors():
    cases = [
        (dict(model="pendulum"), "model"),
        (dict(reference=lambda t: t), "reference"),
        (dict(reference=Sine(), ref_derivatives=-1), "ref_derivatives"),
        (dict(ref_derivatives=3), "derivatives"),  # default FilteredStep has 2
        (dict(load=0.1), "load"),
        (dict(noise_std=-1.0), "noise_std"),
        (dict(encoder_counts=2.5), "encoder_counts"),
        (dict(sensor_delay=-1), "sensor_delay"),
        (dict(duration=0.0105), "duration"),
        (dict(control_dt=1.5e-4), "control_dt"),
        (dict(reward_weight=math.nan), "reward_weight"),
        (dict(safe_range={"torque": 1.0}), "safe_range"),
        (dict(safe_range={"speed": 0.0}), "safe_range"),
        (dict(render_mode="human"), "render_mode"),
        (dict(safe_range={"speed": True}), "safe_range"),
        (dict(safe_range={"speed": "20"}), "safe_range"),
        (dict(reward_weight=1e-4 + 0j), "reward_weight"),
        (dict(noise_std="0.1"), "noise_std"),
        (dict(encoder_counts=True), "encoder_counts"),
        (dict(sensor_delay=1.0), "sensor_delay"),
        (dict(ref_derivatives=False), "ref_derivatives"),
        (dict(duration="1"), "duration"),
        (dict(control_dt=True), "control_dt"),
        (dict(render_size=(481, 640)), "render_size height"),
        (dict(render_size=(480, 640.0)), "render_size width"),
        (dict(render_size=480), "render_size"),
        (dict(record=1), "record"),
        (dict(load=RandomLoadSteps(count=1), duration=1.0), "load.times"),
    ]
    for kwargs, name in cases:
        with pytest.raises(ValueError, match=name):
            TrackingEnv(**{"model": "dc_motor", **kwargs})


@pytest.mark.parametrize("kwargs, name", [
    (dict(count=True), "count"), (dict(count=2.0), "count"), (dict(times=("0.1", 0.2)), "times"),
    (dict(times=0.1), "times"), (dict(torques=(0.1, 1j)), "torques"),
    (dict(torques=(0.1, math.inf)), "torques"), (dict(torques=(0.2, 0.1)), "torques"),
])
def test_bad_random_load_steps_raise_value_errors(kwargs, name):
    with pytest.raises(ValueError, match=name):
        RandomLoadSteps(**kwargs)


def test_sensor_delay_shifts_the_measurement():
    env = gym.make("adrc_mj/DCMotor-v0", sensor_delay=3, noise_std=0.0, encoder_counts=0,
                   duration=0.1)
    obs, info = env.reset(seed=0)
    measured, true = [obs[3]], [info["y"]]
    for _ in range(60):
        obs, _, _, _, info = env.step(np.array([5.0]))
        measured.append(obs[3])
        true.append(info["y"])
    assert measured[3:] == true[:-3]


def test_rgb_array_rendering_with_egl():
    """Rendering needs MUJOCO_GL set before mujoco is imported, so it runs in a subprocess;
    that also runs check_env's render checks."""
    script = textwrap.dedent("""
        import numpy as np, gymnasium as gym, adrc_mj.envs
        from gymnasium.utils.env_checker import check_env
        env = gym.make("adrc_mj/TwoMassVertical-v0", render_mode="rgb_array")
        check_env(env.unwrapped)
        env.reset(seed=0)
        first = env.render()
        for _ in range(300):
            env.step(np.array([6.0]))
        last = env.render()
        assert first.shape == (480, 640, 3) and first.dtype == np.uint8, first.shape
        assert first.std() > 5 and np.abs(last.astype(int) - first).mean() > 0.1
        env.close()
        print("rendered")
    """)
    env = {**os.environ, "MUJOCO_GL": "egl"}
    probe = subprocess.run([sys.executable, "-c", "import mujoco; mujoco.GLContext(8, 8)"
                            ".make_current()"], env=env, capture_output=True, text=True,
                           timeout=60)
    if probe.returncode:
        pytest.skip(f"no EGL OpenGL context here: {probe.stderr.strip().splitlines()[-1]}")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "rendered" in done.stdout


def test_render_without_render_mode_warns_and_returns_none():
    env = TrackingEnv("dc_motor")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_step_overhead_reports_both_costs():
    """The report's layout only: the costs themselves are measured by scripts/benchmark.py
    (no timed unit tests)."""
    spec = importlib.util.spec_from_file_location(
        "timing", pathlib.Path(__file__).resolve().parents[1] / "scripts" / "timing.py")
    timing = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(timing)
    step_overhead = timing.step_overhead

    result = step_overhead("adrc_mj/DCMotor-v0", n_steps=20, repeat=1)
    assert set(result) == {"env_id", "n_steps", "env_step_us", "plant_step_us", "ratio"}
    assert (result["env_id"], result["n_steps"]) == ("adrc_mj/DCMotor-v0", 20)
    with pytest.raises(ValueError, match="n_steps must be an integer >= 1, got 0"):
        step_overhead("adrc_mj/DCMotor-v0", n_steps=0)


# --- divergence, recording, memory --------------------------------------------------------
def test_physics_divergence_terminates_the_episode_at_the_state_before_it(tmp_path, monkeypatch):
    """A 1e8 N m load from t = 20 ms: its acceleration of the load, 1e8 / 5.45e-4 kg m^2
    = 1.8e11 rad/s^2, is beyond MuJoCo's 1e10 bound, so the 21st step (from t = 20 ms)
    diverges; the episode ends there, at the state of t = 20 ms, instead of going on from
    MuJoCo's reset."""
    monkeypatch.chdir(tmp_path)  # where MuJoCo's own handler would write MUJOCO_LOG.TXT
    env = gym.make("adrc_mj/TwoMass-v0", duration=0.1, load=StepDisturbance((0.02,), (1e8,)))
    obs, info = env.reset(seed=0)
    steps = [(obs, 0.0, False, False, info)]
    while not (steps[-1][2] or steps[-1][3]):
        steps.append(env.step(np.array([1.0])))
    obs, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and len(steps) - 1 == 21
    err = info["divergence"]
    assert isinstance(err, DivergenceError) and err.cause == "mjWARN_BADQACC"
    assert "mjWARN_BADQACC" in info["termination"]
    assert info["t"] == pytest.approx(0.02, rel=1e-12)
    assert err.t == pytest.approx(0.02, rel=1e-12)  # MuJoCo's clock: 200 steps of 0.1 ms
    np.testing.assert_array_equal(obs, steps[-2][0])
    assert info["outputs"] == steps[-2][4]["outputs"]
    assert env.unwrapped.plant.data.time == pytest.approx(0.02, rel=1e-12)
    assert info["y"] > 0.0  # the 1 V moved the load: not MuJoCo's reset state
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([1.0]))
    env.reset(seed=0)  # a new episode runs normally up to the load step
    for _ in range(20):
        assert not env.step(np.array([1.0]))[2]
    assert list(tmp_path.iterdir()) == []  # MuJoCo's warning went to the log, not a file


def test_episodes_are_recorded_only_on_request():
    env = gym.make("adrc_mj/DCMotor-v0", duration=0.05)
    env.reset(seed=0)
    env.step(np.zeros(1))
    with pytest.raises(RuntimeError, match="record"):
        env.get_wrapper_attr("trajectory")("open loop")
    env.reset(seed=0, options={"record": True})
    for _ in range(3):
        env.step(np.ones(1))
    assert env.get_wrapper_attr("trajectory")("open loop").u.tolist() == [1.0, 1.0, 1.0]
    for options in ({"record": "yes"}, {"recrod": True}, ["record"]):
        with pytest.raises(ValueError, match="options"):
            env.reset(seed=0, options=options)


def traced_memory(env, n_steps, marks):
    """Traced memory (bytes) after each step count in ``marks`` of ``n_steps`` steps of 1 V
    from a fresh episode, and the peak over them (tracemalloc)."""
    env.reset(seed=0)
    action, current = np.array([1.0]), {}
    tracemalloc.start()
    try:
        for k in range(1, n_steps + 1):
            env.step(action)
            if k in marks:
                current[k] = tracemalloc.get_traced_memory()[0]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return current, peak


def test_memory_stays_flat_over_an_episode_unless_it_is_recorded():
    """Over 20 k steps without recording, memory held after 4 k and after 20 k steps (the
    same phase of the loop's blocks of 1024 reference samples and the sensors' chunks of
    4096 noise samples) is the same to 32 kB, 2 bytes a step; the peak is a few blocks
    (about 0.3 MB each). Recording keeps every sample, hundreds of bytes each."""
    env = gym.make("adrc_mj/TwoMass-v0", duration=25.0)
    current, peak = traced_memory(env, 5 * 4096, {4096, 5 * 4096})
    assert abs(current[5 * 4096] - current[4096]) < 32_000
    assert peak < 2_000_000
    recorded = gym.make("adrc_mj/TwoMass-v0", duration=25.0, record=True)
    current, _ = traced_memory(recorded, 2 * 4096, {4096, 2 * 4096})
    assert current[2 * 4096] - current[4096] > 4096 * 200


# --- own MJCF files and tasks -------------------------------------------------------------
def test_xml_file_runs_your_own_mjcf_of_the_models_layout(tmp_path):
    """Two-mass file with both disc weights doubled (0.123 -> 0.246 kg): the env's plant has
    the heavier load. Inertias by hand (models/two_mass.xml's comment): motor side
    J1 = 70^2 4.606e-7 + 5.2822e-5 + 1.0e-4; load J2 = bar m (l^2 + w^2) / 12 + per disc
    m (r^2 / 2 + d^2); the load angle's rigid-body inertia is J1 + J2, so
    disturbance_gain = 1 / (J1 + J2)."""
    from adrc_mj.studies.registry import MODELS

    text = MODELS["two_mass"].path().read_text()
    assert text.count('mass="0.123"') == 2
    heavy = tmp_path / "heavy.xml"
    heavy.write_text(text.replace('mass="0.123"', 'mass="0.246"'))
    env = gym.make("adrc_mj/TwoMass-v0", xml_file=str(heavy))
    plant = env.unwrapped.plant
    J1 = 70**2 * 4.606e-7 + 5.2822e-5 + 1.0e-4
    bar = 0.021 * (0.102**2 + 0.006**2) / 12
    J2 = bar + 2 * 0.246 * (0.01905**2 / 2 + 0.0443**2)
    assert plant.disturbance_gain == pytest.approx(1.0 / (J1 + J2), rel=1e-9)
    light = gym.make("adrc_mj/TwoMass-v0").unwrapped.plant
    J2_light = bar + 2 * 0.123 * (0.01905**2 / 2 + 0.0443**2)
    assert light.disturbance_gain == pytest.approx(1.0 / (J1 + J2_light), rel=1e-9)
    # the same task on it: layout, bounds, default episode
    assert env.get_wrapper_attr("observation_names") == (
        "r", "r'", "r''", "r'''", "r''''", "load_angle", "motor_angle")
    obs, _ = env.reset(seed=0)
    obs, _, terminated, truncated, info = env.step(np.array([1.0]))
    assert not terminated and not truncated and info["u"] == 1.0
    env.close()


def test_xml_file_of_another_layout_is_refused(tmp_path):
    from adrc_mj.studies.registry import MODELS

    with pytest.raises(ValueError, match="lacks required elements"):
        gym.make("adrc_mj/TwoMass-v0", xml_file=str(MODELS["dc_motor"].path()))


def test_one_model_serves_another_task():
    """A motor-angle task on the two-mass model: the controlled and first observed output is
    the motor encoder, the true y the plant's motor angle."""
    from adrc_mj.envs.tasks import TrackingTask

    task = TrackingTask(output="motor_angle", measured=("motor_angle", "load_angle"),
                        reference=Sine(0.5, 2.0), load=StepDisturbance((), ()),
                        duration=0.2, ref_derivatives=1, safe_range={"shaft_twist": 0.5},
                        noise_std=0.0, encoder_counts=0)
    env = gym.make("adrc_mj/TwoMass-v0", task=task)
    assert env.get_wrapper_attr("observation_names") == ("r", "r'", "motor_angle", "load_angle")
    env.reset(seed=0)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.array([3.0]))
    assert info["y"] == info["outputs"]["motor_angle"] == obs[2] != info["outputs"]["load_angle"]
    assert info["r"] == pytest.approx(0.5 * math.sin(2.0 * 0.02), rel=1e-12)
    with pytest.raises(ValueError, match="measured must start with the controlled output"):
        TrackingTask(output="load_angle", measured=("motor_angle",), reference=Sine(),
                     load=StepDisturbance((), ()), duration=1.0, ref_derivatives=0,
                     safe_range={})
    with pytest.raises(ValueError, match="output must be one of"):
        gym.make("adrc_mj/TwoMass-v0",
                 task=dataclasses.replace(task, output="angle", measured=("angle",)))
