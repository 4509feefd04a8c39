"""A policy handing an env's loop from PID to eADRC bumplessly (issue 16)."""

import gymnasium as gym
import numpy as np
import pytest

import adrc_mj  # noqa: F401  (registers the envs)
from adrc_mj.agents.policies import ADRCPolicy, PIDPolicy, SwitchingPolicy, run_episode
from adrc_mj.studies.registry import default_tuning


@pytest.fixture(scope="module")
def env_and_tuning():
    env = gym.make("adrc_mj/TwoMass-v0", duration=7.0)
    return env, default_tuning(env)


def test_pid_to_eadrc_at_5_s_is_bumpless(env_and_tuning):
    """The jump of u at the switch is no larger than the largest per-sample change of u over
    the 100 samples before it (the issue's criterion)."""
    env, tuning = env_and_tuning
    pid = PIDPolicy(tuning.pid(), env)
    policy = SwitchingPolicy([pid, (5.0, ADRCPolicy(tuning.adrc("eADRC"), env))])
    traj = run_episode(env, policy, seed=0)
    k = int(round(5.0 / 1e-3))
    assert traj.label == "PID->eADRC" and np.isclose(traj.t[k], 5.0)
    before = np.max(np.abs(np.diff(traj.u[k - 100:k])))
    assert abs(traj.u[k] - traj.u[k - 1]) <= before
    assert policy.active.label == "eADRC"


def test_bad_switches_are_refused(env_and_tuning):
    env, tuning = env_and_tuning
    pid, adrc = PIDPolicy(tuning.pid(), env), ADRCPolicy(tuning.adrc("eADRC"), env)
    for bad in ([], [(1.0, adrc)], [pid, adrc], [pid, (2.0, adrc), (1.0, pid)],
                [pid, (-1.0, adrc)]):
        with pytest.raises(ValueError):
            SwitchingPolicy(bad)


def test_switch_times_at_or_after_the_episode_end_are_refused(env_and_tuning):
    """Issue 19 item 6: a switch at or after the end was accepted and the run labelled
    "PID->eADRC" though the eADRC never ran. The episode of 7 s has its last step at
    6.999 s: a switch there runs the eADRC for one step, one at 7 s or later is refused."""
    env, tuning = env_and_tuning
    pid, adrc = PIDPolicy(tuning.pid(), env), ADRCPolicy(tuning.adrc("eADRC"), env)
    for t in (7.0, 8.0):
        with pytest.raises(ValueError, match=r"before the episode's last step at 6.999 s "
                                             r"\(episodes of 7 s\)"):
            SwitchingPolicy([pid, (t, adrc)])
    policy = SwitchingPolicy([pid, (6.999, adrc)])
    traj = run_episode(env, policy, seed=0)
    assert traj.label == "PID->eADRC" and policy.active is adrc and traj.t.size == 7000
    policy.reset_count()
    assert policy.episode_label == "PID"
