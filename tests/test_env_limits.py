"""Envs and MJCF files refused up front (issue 19, items 12, 18 and the env part of 22): a
zero or negative ``timestep``, a FIFO as the model or an ``<include>``, a 40000 x 40000
height field, a sensor delay of 1e9 samples, an episode of 1e9 s or ts = 1e-12 each give a
ValueError naming the problem (no hang, no ZeroDivisionError, no MemoryError); after a
physics divergence ``info`` shares no object with the previous step's."""

from __future__ import annotations

import contextlib
import copy
import os
import pathlib
import re
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import adrc_mj  # noqa: F401  (registers the envs)
from adrc_mj.simulation.signals import StepDisturbance

ROOT = pathlib.Path(__file__).resolve().parents[1]
TWO_MASS = (ROOT / "models" / "two_mass.xml").read_text()


@contextlib.contextmanager
def deadline(seconds: int) -> Iterator[None]:
    """Fail (instead of hanging the suite) if the body blocks for ``seconds``."""
    def expired(signum: int, frame: object) -> None:
        raise AssertionError(f"blocked for {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def variant(tmp_path: pathlib.Path, text: str, name: str = "rig.xml") -> pathlib.Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def with_option(timestep: str) -> str:
    text, n = re.subn(r'timestep="[^"]*"', f'timestep="{timestep}"', TWO_MASS)
    assert n == 1
    return text


@pytest.mark.parametrize("timestep", ["0", "-1e-4"])
def test_a_non_positive_timestep_is_named(tmp_path: pathlib.Path, timestep: str) -> None:
    """``timestep="0"`` gave a ZeroDivisionError, ``"-1e-4"`` suggested negative periods."""
    path = variant(tmp_path, with_option(timestep))
    with pytest.raises(ValueError, match=r"<option timestep> must be > 0 s, got "):
        gym.make("adrc_mj/TwoMass-v0", xml_file=path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_as_model_or_include_is_refused_without_blocking(tmp_path: pathlib.Path) -> None:
    fifo = tmp_path / "pipe.xml"
    os.mkfifo(fifo)
    with deadline(60), pytest.raises(ValueError, match=r"pipe.xml' is a FIFO, not a regular"):
        gym.make("adrc_mj/TwoMass-v0", xml_file=fifo)
    including = TWO_MASS.replace("<worldbody>", '<include file="pipe.xml"/>\n<worldbody>', 1)
    path = variant(tmp_path, including)
    with deadline(60), pytest.raises(ValueError, match=r"included file .*pipe.xml' is a FIFO"):
        gym.make("adrc_mj/TwoMass-v0", xml_file=path)


def test_a_huge_height_field_is_refused_before_mujoco(tmp_path: pathlib.Path) -> None:
    """A 40000 x 40000 hfield: "Caught an unknown exception!" from MuJoCo."""
    asset = '<asset><hfield name="ground" nrow="40000" ncol="40000" size="1 1 1 1"/></asset>'
    path = variant(tmp_path, TWO_MASS.replace("<worldbody>", f"{asset}\n<worldbody>", 1))
    with pytest.raises(ValueError, match=r"<hfield name='ground'> has nrow x ncol = "
                                         r"1600000000 samples, over the limit of 10000000"):
        gym.make("adrc_mj/TwoMass-v0", xml_file=path)


def run_limited(code: str, headroom: int) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter whose address space is capped at its size after the
    imports plus ``headroom`` bytes (RLIMIT_AS): an allocation beyond it is a MemoryError."""
    script = textwrap.dedent(f"""
        import resource
        import gymnasium as gym, numpy as np
        import adrc_mj
        gym.make("adrc_mj/TwoMass-v0", duration=1.0).reset(seed=0)  # warm: every import done
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + {headroom}, resource.RLIM_INFINITY))
    """) + textwrap.dedent(code)
    # glibc raises its mmap threshold after a large block is freed (up to 32 MB), so a freed
    # 13 MB MuJoCo arena can stay in the heap and count against RLIMIT_AS: fix the threshold
    # so that the address space measures live allocations only (it flaked 1 in 3 without).
    env = {**os.environ, "MALLOC_MMAP_THRESHOLD_": str(2**20)}
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, env=env)


def test_sizes_are_refused_under_a_memory_limit_naming_the_limit() -> None:
    """duration = 1e9 s or ts = 1e-12 (MemoryError before), sensor_delay = 10**9 (an empty
    MemoryError); and a 9000 s episode builds no 9e6-sample time vector (72 MB) to count its
    steps: it is made under a 32 MB headroom (where such a vector is a MemoryError)."""
    done = run_limited("""
        for kwargs in ({"duration": 1e9}, {"control_dt": 1e-12}, {"sensor_delay": 10**9}):
            try:
                gym.make("adrc_mj/TwoMass-v0", **kwargs)
            except ValueError as err:
                print(type(err).__name__, err)
        env = gym.make("adrc_mj/TwoMass-v0", duration=9000.0)
        print("steps", env.unwrapped._n_steps)
        try:
            np.arange(9_000_001) * 1e-3
        except MemoryError:
            print("a time vector would not fit")
    """, 32 * 2**20)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("ValueError duration must be at most 9999999 periods")
    assert lines[1].startswith("ValueError ") and "control_dt" in lines[1]
    assert lines[2] == "ValueError sensor_delay must be an integer in 0..100000, got 1000000000"
    assert lines[3:] == ["steps 9000000", "a time vector would not fit"]


def test_info_after_a_divergence_shares_nothing_with_the_previous_step(
        tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    env = gym.make("adrc_mj/TwoMass-v0", duration=0.1, load=StepDisturbance((0.02,), (1e8,)))
    env.reset(seed=0)
    steps = [env.step(np.array([1.0])) for _ in range(21)]
    before, after = steps[-2][4], steps[-1][4]
    assert "divergence" in after and "divergence" not in before
    kept = copy.deepcopy(before)
    for key, value in after.items():
        if isinstance(value, (dict, np.ndarray)):
            assert value is not before.get(key), key
    after["outputs"]["load_angle"] = 99.0
    after["rd"][...] = 99.0
    assert before["outputs"] == kept["outputs"]
    np.testing.assert_array_equal(before["rd"], kept["rd"])
