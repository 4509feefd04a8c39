"""Unbounded work refused up front, naming the limit (issue 19, items 10, 12, 13): a study of
1e12 runs, a 1e9-point axis, a huge keep="all" batch, compare's 10**6 seeds, a run of 1e9 s
or ts = 1e-12 in a sweep. Memory is checked under a real RLIMIT_AS in a subprocess; the
spec check's work is counted (builds per distinct probe), not timed."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys
import textwrap
from typing import Any

import pytest

from adrc_mj import cli
from adrc_mj.core import limits
from adrc_mj.studies.sweep import build, check_spec, spec_from_dict
from adrc_mj.studies.sweep.store import StudyStore


def doc(**sections: Any) -> dict[str, Any]:
    study = {"name": "x", "plant": "GP2", "duration": 1.0, **sections.pop("study", {})}
    return {"study": study, **sections}


def run_limited(code: str, headroom: int) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter capped (RLIMIT_AS) at its size after importing
    numpy and adrc_mj plus ``headroom`` bytes."""
    script = textwrap.dedent(f"""
        import resource
        import numpy as np
        import adrc_mj, adrc_mj.batch, adrc_mj.studies.sweep.runner
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + {headroom}, resource.RLIM_INFINITY))
    """) + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)


def test_huge_studies_are_refused_naming_the_limit() -> None:
    with pytest.raises(ValueError, match=r"random.samples must be an integer in 1..10000000, "
                                         r"got 1000000000000"):
        spec_from_dict(doc(random={"samples": 10**12,
                                   "scenario.step": {"uniform": [0.5, 1.0]}}))
    grid = {"plant.gain_ratio": {"linear": [0.5, 2.0, 10**4]},
            "scenario.step": {"linear": [0.5, 2.0, 10**4]}}
    with pytest.raises(ValueError, match=r"the study has 100000000 runs \(grid x samples = "
                                         r"10000 x 10000 x 1\), more than the limit of "
                                         r"10000000 runs per study"):
        spec_from_dict(doc(grid=grid))


def test_a_1e9_point_axis_is_refused_before_it_is_allocated() -> None:
    """It allocated 7.45 GiB; here under a 256 MB headroom."""
    done = run_limited("""
        from adrc_mj.studies.sweep import spec_from_dict
        try:
            spec_from_dict({"study": {"name": "x", "plant": "GP2", "duration": 1.0},
                            "grid": {"scenario.step": {"log": [1.0, 10.0, 10**9]}}})
        except ValueError as err:
            print(err)
    """, 256 * 2**20)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ("scenario.step.log[2] must be an integer in 1..10000000, got "
                           "1000000000\n")


def test_keep_all_beyond_the_memory_budget_is_a_valueerror_not_a_memoryerror() -> None:
    """simulate_batch(keep="all") of 5000 lanes x 20001 samples: a bare MemoryError before.
    Its 6 signals of 8 bytes need 4.5 GiB, over the budget (at most 4 GiB; here also at most
    half of what RLIMIT_AS leaves)."""
    done = run_limited("""
        from adrc_mj.batch import BatchADRC, BatchLTIPlant, simulate_batch
        from adrc_mj.kernel.design import ADRCDesign
        from adrc_mj.plants import LTIPlant
        from adrc_mj.simulation.signals import FilteredStep, Scenario
        n = 5000
        plant = BatchLTIPlant([LTIPlant([1.0], [1.0, 2.0, 1.0], ts=1e-3)] * n)
        ctrl = BatchADRC([ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)] * n)
        try:
            simulate_batch(ctrl, plant, Scenario(FilteredStep(), 20.0), keep="all")
        except ValueError as err:
            print(err)
    """, 1 * 2**30)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("keep='all' of 5000 lanes x 20001 samples x ")
    assert "over the memory budget of" in done.stdout and "GiB" in done.stdout


def test_memory_budget_is_the_least_of_the_cap_free_ram_and_the_address_space() -> None:
    done = run_limited("""
        from adrc_mj.core import limits
        print(limits.memory_budget() <= 2**28)  # half of the 512 MB headroom at most
    """, 512 * 2**20)
    assert done.stdout == "True\n", done.stderr
    assert limits.memory_budget() <= limits.MEMORY_CAP


def test_spec_check_builds_each_distinct_probe_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The check was quadratic in the distinct probes. A 1000 x 1000 grid over a plant and a
    scenario parameter is 10**6 runs but 1000 + 1000 distinct values: each checked once; a
    controller grid of 30 x 30 builds 900 designs, each once."""
    calls: dict[str, int] = {"setting": 0, "controller": 0}
    real_setting, real_controller = build.setting_of, build.controller_of

    def setting_of(*args: Any) -> Any:
        calls["setting"] += 1
        return real_setting(*args)

    def controller_of(*args: Any) -> Any:
        calls["controller"] += 1
        return real_controller(*args)

    monkeypatch.setattr(build, "setting_of", setting_of)
    monkeypatch.setattr(build, "controller_of", controller_of)
    check_spec(spec_from_dict(doc(grid={"plant.gain_ratio": {"log": [0.5, 2.0, 1000]},
                                        "scenario.step": {"linear": [0.5, 2.0, 1000]}})))
    assert calls == {"setting": 1000, "controller": 1}
    calls.update(setting=0, controller=0)
    check_spec(spec_from_dict(doc(grid={"controller.omega_cl": {"linear": [1.0, 5.0, 30]},
                                        "controller.k_eso": {"linear": [3.0, 10.0, 30]}})))
    assert calls == {"setting": 1, "controller": 900}


def test_opening_a_study_of_10_million_chunks_lists_the_folder_once(
        tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """[random] samples = 10**7 with chunk_size 1 checked every one of its chunk paths."""
    spec = spec_from_dict(doc(study={"chunk_size": 1},
                              random={"samples": 10**7,
                                      "scenario.step": {"uniform": [0.5, 1.0]}}))
    store = StudyStore(tmp_path / "S", spec)
    paths = []
    real_path = StudyStore.chunk_path
    monkeypatch.setattr(StudyStore, "chunk_path",
                        lambda self, i: paths.append(i) or real_path(self, i))
    store.open()
    assert spec.n_chunks == 10**7 and store.completed() == [] and paths == []


@pytest.mark.parametrize("duration, ts, match", [
    (1e9, 1e-3, r"study.duration / study.ts must give fewer than 10000000 samples"),
    (20.0, 1e-12, r"study.duration / study.ts must give fewer than 10000000 samples"),
    (0.20005, 1e-3, r"study.duration must be a whole number of periods study.ts")])
def test_sweep_sizes_are_one_line_exit_2(tmp_path: pathlib.Path, duration: float, ts: float,
                                         match: str, capsys: pytest.CaptureFixture[str]) -> None:
    """duration = 1e9 or ts = 1e-12: MemoryError traceback, exit 1 (a diverged run's code);
    duration = 0.20005 lacked its ``study.`` prefix."""
    spec = tmp_path / "s.toml"
    spec.write_text(f'[study]\nname = "x"\nplant = "GP2"\nduration = {duration!r}\n'
                    f"ts = {ts!r}\n")
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "S")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(match, err)
    assert not (tmp_path / "S").exists()


def test_compare_refuses_a_million_seeds_before_building_plants(
        tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from adrc_mj.plants import LTIPlant

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(LTIPlant, "__init__", lambda *a, **k: pytest.fail("plant built"))
    assert cli.main(["compare", "--plant", "GP2", "--seeds", "1000000"]) == 2
    assert "seeds must be an integer in 1..10000, got 1000000" in capsys.readouterr().err
    assert limits.MAX_SEEDS == 10**4 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text, match", [
    ('[study]\nname = 5\nplant = "GP2"\nduration = 1.0\n',
     r"study.name must be a non-empty string, got 5"),
    ('[study]\nname = {a = 1}\nplant = "GP2"\nduration = 1.0\n',
     r"study.name must be a non-empty string, got \{'a': 1\}"),
    ('[study]\nname = "x"\nplant = "GP2"\nduration = 1.0\n[random]\nsamples = 5\n',
     r"random.samples = 5 needs at least one random parameter"),
    ('[study]\nname = "x"\nplant = "GP2"\nduration = 1.0\n[grid]\n'
     '"scenario.step" = [1979-05-27]\n',
     r"scenario.step: datetime.date\(1979, 5, 27\) is a date; a parameter value is a number"),
    ('[study]\nname = "x"\nplant = "GP2"\nduration = 1.0\n[fixed]\n'
     '"scenario.load" = 07:32:00\n', r"scenario.load: datetime.time\(7, 32\) is a time")])
def test_small_spec_mistakes_are_named(tmp_path: pathlib.Path, text: str, match: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 19 item 22: ``name = 5`` or a table was accepted, ``samples = 5`` without a
    random parameter gave one run per grid point, a TOML date was refused unnamed."""
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "S")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(match, err), err
    assert not (tmp_path / "S").exists()


def test_robustness_draws_beyond_the_run_limit_are_refused(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``robustness --draws 1e12`` hung checking 3.9e9 chunk paths."""
    assert cli.main(["robustness", "--out", str(tmp_path / "R"), "--draws",
                     str(10**12)]) == 2
    err = capsys.readouterr().err
    assert err == ("adrc-mj robustness: error: --draws must be an integer in 1..10000000, got "
                   "1000000000000\n")
    assert list(tmp_path.iterdir()) == []
