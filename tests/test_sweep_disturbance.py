"""Sweeps over the disturbance models (``[disturbance.KIND]`` tables and their
``disturbance.KIND.KEY`` axes): the example study, reduced, runs end to end; with one noise
seed the OU part of d scales with its std (zero mean: the exact recursion is linear in std),
the plant change acts at its time, and bad values are refused before any run."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from adrc_mj.studies.sweep import check_spec, load_spec, run_study, spec_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "scripts" / "sweeps" / "two_mass_ou.toml"


def test_ou_std_sweep_runs_end_to_end(tmp_path):
    full = load_spec(EXAMPLE)
    check_spec(full)
    assert full.n_runs == 12 and full.grid["disturbance.ou.std"] == (0.0, 0.01, 0.02, 0.04)
    assert full.fixed["disturbance.ou.tau"] == 0.2 and "disturbance.ou.std" not in full.fixed
    doc = tomllib.loads(EXAMPLE.read_text())
    doc["study"].update(duration=1.0, keep=[0, 1, 2, 3], chunk_size=4)
    doc["grid"]["controller.structure"] = ["eADRC"]
    doc["disturbance"]["plant_change"]["time"] = 0.6
    table = run_study(spec_from_dict(doc), tmp_path / "ou")
    assert list(table["disturbance.ou.std"]) == [0.0, 0.01, 0.02, 0.04]
    assert set(table["status"]) == {"ok"}
    runs = [np.load(tmp_path / "ou" / "trajectories" / f"run-{i:06d}.npz") for i in range(4)]
    ou = [r["d"] for r in runs]  # the model's load steps (5 s, 15 s) are cut off at 1 s
    assert np.array_equal(ou[0], np.zeros_like(runs[0]["t"]))
    unit = ou[1] / 0.01
    for k, std in ((2, 0.02), (3, 0.04)):
        np.testing.assert_allclose(ou[k], std * unit, rtol=1e-12, atol=1e-15)
    # the doubled load inertia from 0.6 s: the same d and u history before it, the outputs
    # after it differ from a run without the change (the same OU path)
    doc["disturbance"].pop("plant_change")
    same = run_study(spec_from_dict(doc), tmp_path / "nochange")
    plain = np.load(tmp_path / "nochange" / "trajectories" / "run-000003.npz")
    k = int(round(0.6 / 1e-3))
    assert np.array_equal(plain["y"][:k + 1], runs[3]["y"][:k + 1])
    assert np.max(np.abs(plain["y"][k + 2:] - runs[3]["y"][k + 2:])) > 1e-6
    assert len(same) == 4
    import pyarrow.parquet as pq

    schema = pq.read_schema(tmp_path / "ou" / "results.parquet")
    units = {name: schema.field(name).metadata[b"unit"].decode() for name in (
        "disturbance.ou.std", "disturbance.ou.tau", "disturbance.plant_change.time")}
    assert units == {"disturbance.ou.std": "N m", "disturbance.ou.tau": "s",
                     "disturbance.plant_change.time": "s"}


@pytest.mark.parametrize("extra, message", [
    ({"disturbance": {"wind": {"speed": 1.0}}}, "unknown parameter 'disturbance.wind.speed'"),
    ({"disturbance": {"ou": {"std": 0.1}}}, "disturbance.ou: ou needs tau"),
    ({"disturbance": {"ou": {"tau": 0.1}}, "grid": {"disturbance.ou.std": [0.1, -1.0]}},
     "disturbance.ou.std = -1.0"),
    ({"disturbance": {"plant_change": {"parameter": "friction", "value": 0.1, "time": 1.0}}},
     "disturbance.plant_change needs a MuJoCo model"),
    ({"disturbance": {"cogging": {"amp": [0.1], "per_rev": 4}}},
     "disturbance.cogging.output must be an output of the plant"),
])
def test_bad_disturbance_values_are_refused_before_any_run(extra, message):
    doc = {"study": {"name": "x", "plant": "GP2", "duration": 1.0}, **extra}
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        check_spec(spec_from_dict(doc))
