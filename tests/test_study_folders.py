"""Study folders (issue 19, items 1-3, 8, 19): a command replaces or resumes only its own kind
of output; resume keeps a chunk only if it is that chunk of this study; corrupt chunks and
lost trajectories are recomputed, named. Checked on real files through the command line:
the reference is the same study run uninterrupted into a fresh folder."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
from typing import Any

import numpy as np
import pandas as pd
import pytest

from adrc_mj import cli
from adrc_mj.core import atomic
from adrc_mj.studies.sweep import runner

#: The issue's S: a 48-run GP2 study in 12 chunks (4 omega_cl x 12 gain ratios), 1 s runs.
SPEC = """\
[study]
name = "s48"
plant = "GP2"
duration = 1.0
ts = 0.001
chunk_size = 4
keep = [5, 21]

[grid]
"controller.omega_cl" = [2.0, 3.0, 4.0, 5.0]
"plant.gain_ratio" = { log = [0.5, 2.0, 12] }
"""


def write_spec(folder: pathlib.Path, text: str = SPEC, name: str = "s.toml") -> pathlib.Path:
    path = folder / name
    path.write_text(text)
    return path


def sweep(spec: pathlib.Path, out: pathlib.Path, *extra: str) -> int:
    return cli.main(["sweep", str(spec), "--out", str(out), "--no-progress", *extra])


def table(out: pathlib.Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


def bitwise(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return False
    for name in a.columns:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        same = (np.array_equal(x.view(np.uint64), y.view(np.uint64)) if x.dtype.kind == "f"
                else bool((x == y).all()))
        if not same:
            return False
    return True


def snapshot(folder: pathlib.Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """The study run once, uninterrupted, into a fresh folder."""
    base = tmp_path_factory.mktemp("ref")
    assert sweep(write_spec(base), base / "S") == 0
    return table(base / "S")


@pytest.fixture
def study(tmp_path: pathlib.Path, reference: pd.DataFrame) -> tuple[pathlib.Path, pathlib.Path]:
    spec = write_spec(tmp_path)
    assert sweep(spec, tmp_path / "S") == 0
    return spec, tmp_path / "S"


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# --- item 1: a command replaces only its own kind of output -----------------------------------


def test_paper_and_robustness_refuse_a_study_folder_and_keep_it(
        study: tuple[pathlib.Path, pathlib.Path], capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's ``A sweep SPEC --out V; A paper --out V`` deleted the study: now refused
    (exit 2, one line naming the kind), every byte of the study kept."""
    _, out = study
    before = snapshot(out)
    capsys.readouterr()
    assert cli.main(["paper", "--out", str(out), "--grid", "reduced"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds the output of adrc-mj sweep" in err
    assert cli.main(["robustness", "--out", str(out), "--quick", "--no-progress"]) == 2
    assert "holds the output of adrc-mj sweep" in capsys.readouterr().err
    assert snapshot(out) == before


def test_a_sweep_refuses_a_paper_folder_and_an_old_marker(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = write_spec(tmp_path)
    with atomic.atomic_dir(tmp_path / "P", kind="paper") as tmp:
        (tmp / "results.json").write_text("{}")
    before = snapshot(tmp_path / "P")
    assert sweep(spec, tmp_path / "P") == 2
    assert "holds the output of adrc-mj paper" in capsys.readouterr().err
    assert snapshot(tmp_path / "P") == before
    old = tmp_path / "old"
    old.mkdir()
    (old / atomic.MARKER).write_text("written by adrc-mj: this folder is replaced as a whole\n")
    (old / "results.json").write_text("{}")
    assert sweep(spec, old) == 2
    err = capsys.readouterr().err
    assert "unknown kind" in err and "remove that folder" in err
    assert cli.main(["paper", "--out", str(old), "--grid", "reduced"]) == 2
    assert "unknown kind" in capsys.readouterr().err
    assert sorted(p.name for p in old.iterdir()) == [atomic.MARKER, "results.json"]


# --- item 2: resume keeps a chunk only if it is that chunk of this study -----------------------


def test_a_copied_chunk_is_recomputed_and_named(
        study: tuple[pathlib.Path, pathlib.Path], reference: pd.DataFrame,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``cp chunk-000002 chunk-000003`` gave runs 4-7 twice and 8-11 missing (exit 0)."""
    spec, out = study
    chunks = out / "chunks"
    (chunks / "chunk-000003.parquet").write_bytes((chunks / "chunk-000002.parquet").read_bytes())
    (out / "results.parquet").unlink()
    capsys.readouterr()
    assert sweep(spec, out) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{chunks / 'chunk-000003.parquet'}: holds runs [8]..[11] (4 rows), chunk 3 "
                   f"is runs 12..15; recomputing it"]
    assert bitwise(table(out), reference)
    assert table(out)["run"].tolist() == list(range(48))


def test_a_chunk_of_another_study_or_other_columns_is_recomputed(
        study: tuple[pathlib.Path, pathlib.Path], reference: pd.DataFrame, tmp_path: pathlib.Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    """A chunk of another study (same runs, other spec) was merged in with NaN columns."""
    spec, out = study
    other = write_spec(tmp_path, SPEC.replace("[2.0, 3.0, 4.0, 5.0]", "[2.5, 3.0, 4.0, 5.0]")
                       .replace('"s48"', '"other"'), "o.toml")
    assert sweep(other, tmp_path / "W") == 0
    chunks = out / "chunks"
    (chunks / "chunk-000005.parquet").write_bytes(
        (tmp_path / "W" / "chunks" / "chunk-000005.parquet").read_bytes())
    frame = pd.read_parquet(chunks / "chunk-000006.parquet").drop(columns=["iae"])
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(frame, preserve_index=False)
    meta = pq.read_schema(chunks / "chunk-000006.parquet").metadata
    pq.write_table(arrow.replace_schema_metadata(meta), chunks / "chunk-000006.parquet")
    capsys.readouterr()
    assert sweep(spec, out) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith(f"{chunks / 'chunk-000005.parquet'}: of another study (digest ")
    assert err[1].startswith(f"{chunks / 'chunk-000006.parquet'}: columns ")
    assert all(line.endswith("; recomputing it") for line in err)
    assert bitwise(table(out), reference)


# --- item 19: corrupt data, a lost trajectory ----------------------------------------------------


def test_a_corrupt_chunk_and_a_deleted_trajectory_are_recomputed_and_named(
        study: tuple[pathlib.Path, pathlib.Path], reference: pd.DataFrame,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Data bytes overwritten, footer intact: was "Couldn't deserialize thrift" on every
    resume; a deleted kept trajectory went unnoticed."""
    spec, out = study
    chunk = out / "chunks" / "chunk-000007.parquet"
    data = bytearray(chunk.read_bytes())
    data[8:300] = b"\xa5" * 292  # the first column's pages; footer and magic intact
    chunk.write_bytes(bytes(data))
    kept = out / "trajectories" / "run-000021.npz"
    kept_bytes = kept.read_bytes()
    kept.unlink()
    capsys.readouterr()
    assert sweep(spec, out) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith(f"{out / 'chunks' / 'chunk-000005.parquet'}: the kept trajectory "
                             f"run-000021.npz of run 21 is missing")
    assert err[1].startswith(f"{chunk}: unreadable (")
    assert bitwise(table(out), reference)
    assert kept.read_bytes() == kept_bytes
    capsys.readouterr()
    assert sweep(spec, out) == 0 and capsys.readouterr().err == ""  # nothing left to redo


# --- item 3: what a killed or refused start leaves is restartable --------------------------------


def test_a_start_killed_before_its_first_chunk_can_be_started_again(
        tmp_path: pathlib.Path, reference: pd.DataFrame) -> None:
    """The folder held only the marker and ``study.<pid>.partial.json`` of the dead run."""
    spec, out = write_spec(tmp_path), tmp_path / "S"
    out.mkdir()
    atomic.write_marker(out, "sweep")
    (out / f"study.{dead_pid()}.partial.json").write_text('{"digest": "ab')
    assert sweep(spec, out) == 0
    assert bitwise(table(out), reference)
    assert not list(out.glob("*.partial*"))


def test_a_start_still_being_written_is_refused(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec, out = write_spec(tmp_path), tmp_path / "S"
    out.mkdir()
    atomic.write_marker(out, "sweep")
    (out / "study.1.partial.json").write_text("{")  # pid 1 is alive
    assert sweep(spec, out) == 2
    assert "unfinished start of a study" in capsys.readouterr().err


def test_a_study_refused_midway_leaves_no_folder_and_the_corrected_one_runs(
        tmp_path: pathlib.Path, reference: pd.DataFrame, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """A run refused after chunk 0 was stored (as item 7's bool grid was) left a folder
    that blocked the corrected spec."""
    bad = write_spec(tmp_path, SPEC.replace('"s48"', '"bad"'), "bad.toml")
    real_run = runner.run_chunk

    def refuse_chunk_1(doc: dict[str, Any], index: int) -> runner.ChunkResult:
        if index == 1:
            raise ValueError("controller.order = True: order must be an integer")
        return real_run(doc, index)

    monkeypatch.setattr(runner, "run_chunk", refuse_chunk_1)
    assert sweep(bad, tmp_path / "S") == 2
    assert "order must be an integer" in capsys.readouterr().err
    assert not (tmp_path / "S").exists()
    monkeypatch.setattr(runner, "run_chunk", real_run)
    assert sweep(write_spec(tmp_path), tmp_path / "S") == 0
    assert bitwise(table(tmp_path / "S"), reference)


# --- item 8: a refused executor leaves nothing ----------------------------------------------------


@pytest.mark.parametrize("option", [["--workers", "0"], ["--workers", "-2"],
                                    ["--workers", "100000"],
                                    ["--scheduler", "tcp://127.0.0.1:1"]])
def test_robustness_with_a_refused_executor_creates_no_folder(
        tmp_path: pathlib.Path, option: list[str], capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from adrc_mj.studies.sweep import execute

    monkeypatch.setattr(execute, "CONNECT_TIMEOUT", 1.0)
    out = tmp_path / "R"
    assert cli.main(["robustness", "--out", str(out), "--quick", "--no-progress", *option]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("workers must be an integer in 1.." in err
                                     or "cannot reach the Dask scheduler" in err)
    assert list(tmp_path.iterdir()) == []


def test_marker_names_the_kind(tmp_path: pathlib.Path) -> None:
    atomic.write_marker(tmp_path, "robustness")
    assert json.loads((tmp_path / atomic.MARKER).read_text())["kind"] == "robustness"
    assert atomic.marker_kind(tmp_path) == "robustness"
    with pytest.raises(ValueError, match="kind must be one of"):
        atomic.write_marker(tmp_path, "compare")
