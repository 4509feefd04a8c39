"""A study's output folder: chunk files and a manifest, so a killed sweep resumes.

Layout of ``DIR``::

    .adrc_mj_output          marker: the folder is an adrc-mj output
    study.json               the spec (plain data) and its digest
    chunks/chunk-NNNNNN.parquet   one table per completed chunk (written atomically)
    trajectories/run-NNNNNN.npz   the signals of the runs of ``[study] keep`` (atomically)
    manifest.json            digest, run and chunk counts, completed chunks (atomically)
    results.parquet          every run, in run order, with the spec, the version, the
                             resolved tuning and the units in its metadata

Every file is written through :func:`adrc_mj.core.atomic.atomic_file` (a ``*.partial.*``
temporary moved into place when complete), and a chunk's trajectories before its table,
so a chunk file exists only when the chunk is complete. On resume a chunk file counts as
complete only if it reads back whole (pages checked against their CRC checksums), its
``run`` column is exactly that chunk's runs, its columns are the study's and the spec digest
in its metadata is the study's, and every kept trajectory of its runs is there; any other
chunk file is recomputed, with one line naming it (:attr:`StudyStore.notes`). Temporaries a
killed run left behind are never read. A folder holding another study (other digest),
another command's output or files adrc-mj did not write is refused
(:func:`adrc_mj.core.atomic.check_kind`); one a killed first start left (the marker and
temporaries of a dead process only) is started again.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import zipfile
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj.core import atomic
from adrc_mj.studies.sweep.spec import SweepSpec, spec_from_dict

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["StudyStore", "read_results", "SPEC_METADATA_KEY"]

#: Key of the spec (JSON) in the Parquet schema metadata of ``results.parquet``; like the
#: digest's, a name in the file format (as earlier versions wrote it), not a module path.
SPEC_METADATA_KEY = b"adrc_mj.sweep.spec"
#: Key of the spec digest in the Parquet schema metadata of every chunk file.
DIGEST_METADATA_KEY = b"adrc_mj.sweep.digest"
#: The kind of output (:data:`adrc_mj.core.atomic.KINDS`) of a study folder.
KIND = "sweep"
_CHUNK = re.compile(r"chunk-(\d{6,})\.parquet")


class StudyStore:
    """The output folder of one study.

    Parameters
    ----------
    path : str or path-like
        The folder; created by :meth:`open` if missing.
    spec : SweepSpec
    """

    def __init__(self, path: str | os.PathLike[str], spec: SweepSpec) -> None:
        self.path = pathlib.Path(path)
        self.spec = spec
        self.digest = spec.digest()
        self._done: set[int] = set()
        #: One line per chunk file found incomplete or foreign by :meth:`open` (recomputed).
        self.notes: list[str] = []

    @property
    def chunk_dir(self) -> pathlib.Path:
        """Folder of the chunk tables."""
        return self.path / "chunks"

    def chunk_path(self, index: int) -> pathlib.Path:
        """The table file of chunk ``index``."""
        return self.chunk_dir / f"chunk-{index:06d}.parquet"

    def trajectory_path(self, run: int) -> pathlib.Path:
        """The signals file of run ``run``."""
        return self.path / "trajectories" / f"run-{run:06d}.npz"

    def check(self) -> bool:
        """ValueError unless the folder is missing, empty, holds this very study, or only
        what a killed first start left (the marker and dead processes' temporaries); writes
        nothing. Returns whether the folder holds no study yet (this run would create it)."""
        if not self.path.exists():
            atomic.check_writable(self.path / "study.json", "--out")
            return True
        if not self.path.is_dir():
            raise ValueError(f"--out must be a folder, but {str(self.path)!r} is a file")
        atomic.check_kind(self.path, KIND, "--out")
        study = self.path / "study.json"
        if not study.is_file():
            left = {p.name for p in self.path.iterdir()} - {atomic.MARKER}
            left -= {p.name for p in atomic.stale_partials(self.path)}
            if left:
                raise ValueError(f"--out {str(self.path)!r} holds an unfinished start of a "
                                 f"study (no study.json) with {sorted(left)[:3]}, still being "
                                 f"written or not adrc-mj's: choose another folder or remove "
                                 f"that one")
            return True
        try:
            old = json.loads(study.read_text()).get("digest")
        except (OSError, ValueError, AttributeError):
            old = None
        if old != self.digest:
            raise ValueError(f"--out {str(self.path)!r} holds another study (digest "
                             f"{str(old)[:12]}, this one {self.digest[:12]}); choose another "
                             f"folder or remove it")
        return False

    def open(self) -> None:
        """Create the folder, or check that an existing one holds this very study; find the
        completed chunks (:meth:`verify`; :attr:`notes` names every chunk file that is not).

        Raises
        ------
        ValueError
            If the folder holds another study, or files adrc-mj did not write.
        """
        self.check()
        self.path.mkdir(parents=True, exist_ok=True)
        if atomic.marker_kind(self.path) != KIND:
            atomic.write_marker(self.path, KIND)  # first: a folder with it is ours
        study = self.path / "study.json"
        if not study.is_file():
            for stale in atomic.stale_partials(self.path):
                stale.unlink()
            with atomic.atomic_file(study) as tmp:
                tmp.write_text(json.dumps({"digest": self.digest, "spec": self.spec.to_dict()},
                                          indent=1) + "\n")
        self.chunk_dir.mkdir(exist_ok=True)
        self.notes = []
        self._done = set()
        for index, path in self._chunk_files():
            problem = self.verify(index)
            if problem is None:
                self._done.add(index)
            else:
                self.notes.append(f"{path}: {problem}; recomputing it")

    def discard(self) -> None:
        """Remove the folder (a study refused midway, whose folder this run created)."""
        import shutil

        if atomic.marker_kind(self.path) == KIND:
            shutil.rmtree(self.path, ignore_errors=True)

    def _chunk_files(self) -> list[tuple[int, pathlib.Path]]:
        """The chunk files present (index, path), in index order: one listing of the folder,
        linear in the files there, whatever the number of chunks."""
        found = []
        with os.scandir(self.chunk_dir) as entries:
            for entry in entries:
                match = _CHUNK.fullmatch(entry.name)
                if match and int(match.group(1)) < self.spec.n_chunks:
                    found.append((int(match.group(1)), pathlib.Path(entry.path)))
        return sorted(found)

    def verify(self, index: int) -> str | None:
        """Why chunk ``index``'s file is not this study's complete chunk, or None if it is:
        it must read back whole (page checksums), its ``run`` column be exactly the chunk's
        runs, its columns the study's, its digest (metadata) the study's, and the
        trajectories of its kept runs be there and readable."""
        import pyarrow.parquet as pq

        from adrc_mj.studies.sweep.runner import columns

        try:
            arrow = pq.read_table(self.chunk_path(index), page_checksum_verification=True)
        except (OSError, ValueError) as err:
            return f"unreadable ({' '.join(str(err).split())[:120]})"
        digest = (arrow.schema.metadata or {}).get(DIGEST_METADATA_KEY, b"").decode()
        if digest != self.digest:
            return (f"of another study (digest {digest[:12] or 'none'}, this one "
                    f"{self.digest[:12]})")
        if arrow.schema.names != columns(self.spec):
            return f"columns {arrow.schema.names[:4]}... are not the study's"
        runs = self.spec.chunk(index)
        if arrow.column("run").to_pylist() != list(runs):
            got = arrow.column("run").to_pylist()
            return (f"holds runs {got[:1]}..{got[-1:]} ({len(got)} rows), chunk {index} is runs "
                    f"{runs.start}..{runs.stop - 1}")
        for run in sorted(set(self.spec.keep) & set(runs)):
            path = self.trajectory_path(run)
            try:
                with zipfile.ZipFile(path) as archive:
                    if archive.testzip() is not None:
                        raise zipfile.BadZipFile("a member fails its CRC")
            except (OSError, zipfile.BadZipFile) as err:
                return f"the kept trajectory {path.name} of run {run} is missing or bad ({err})"
        return None

    def completed(self) -> list[int]:
        """Indices of the completed chunks."""
        return sorted(self._done)

    def write_chunk(self, index: int, table: pd.DataFrame,
                    trajectories: Mapping[int, Mapping[str, np.ndarray]] | None = None) -> None:
        """Store chunk ``index``: its runs' trajectories, then its table, then the
        manifest, each atomically."""
        expected = list(self.spec.chunk(index))
        if table["run"].tolist() != expected:
            raise ValueError(f"chunk {index} must hold runs {expected[0]}..{expected[-1]}, got "
                             f"{table['run'].tolist()[:3]}... ({len(table)} rows)")
        for run, arrays in (trajectories or {}).items():
            with atomic.atomic_file(self.trajectory_path(run)) as tmp, open(tmp, "wb") as f:
                np.savez(f, allow_pickle=False, **arrays)
        with atomic.atomic_file(self.chunk_path(index)) as tmp:
            _write_parquet(table, tmp, {DIGEST_METADATA_KEY: self.digest.encode()})
        self._done.add(index)
        self._write_manifest()

    def _write_manifest(self) -> None:
        doc = {"digest": self.digest, "n_runs": self.spec.n_runs,
               "n_chunks": self.spec.n_chunks, "chunk_size": self.spec.chunk_size,
               "completed": self.completed()}
        with atomic.atomic_file(self.path / "manifest.json") as tmp:
            tmp.write_text(json.dumps(doc) + "\n")

    def read_chunks(self, indices: Iterable[int]) -> pd.DataFrame:
        """The stored chunks, concatenated in run order."""
        import pandas as pd

        tables = [pd.read_parquet(self.chunk_path(i), page_checksum_verification=True)
                  for i in sorted(indices)]
        return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()

    def write_results(self, table: pd.DataFrame) -> pathlib.Path:
        """``results.parquet`` (atomically) with the spec, the package version and the
        resolved default tuning in its schema metadata, the units in its fields'
        (:func:`adrc_mj.studies.sweep.metadata.results_metadata`)."""
        from adrc_mj.studies.sweep.metadata import results_metadata

        path = self.path / "results.parquet"
        metadata, units = results_metadata(self.spec, table)
        with atomic.atomic_file(path) as tmp:
            _write_parquet(table, tmp, {
                SPEC_METADATA_KEY: json.dumps(self.spec.to_dict()).encode(), **metadata},
                units)
        return path


def _write_parquet(table: pd.DataFrame, path: pathlib.Path, metadata: dict[bytes, bytes],
                   units: Mapping[str, str] | None = None) -> None:
    """``table`` as Parquet with ``metadata`` added to its schema's, each column's unit of
    ``units`` in its field metadata (``unit``), and CRC checksums on every page (a corrupt
    page is then detected on reading)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    if units:
        arrow = arrow.cast(pa.schema([f.with_metadata({b"unit": units[f.name].encode()})
                                      if f.name in units else f for f in arrow.schema],
                                     metadata=arrow.schema.metadata))
    arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), **metadata})
    pq.write_table(arrow, path, write_page_checksum=True)


def read_results(path: str | os.PathLike[str]) -> tuple[pd.DataFrame, SweepSpec]:
    """A study's ``results.parquet`` and the spec stored in it; ``path`` is the file or the
    study's folder (``--out DIR``).

    Raises
    ------
    ValueError
        If the file is not a results table of adrc-mj (no spec in its metadata).
    """
    import pyarrow.parquet as pq

    if os.path.isdir(path):
        path = os.path.join(path, "results.parquet")
    try:
        arrow = pq.read_table(path, page_checksum_verification=True)
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read the results {str(path)!r}: {err}") from None
    raw = (arrow.schema.metadata or {}).get(SPEC_METADATA_KEY)
    if raw is None:
        raise ValueError(f"{str(path)!r} has no study spec in its metadata: not a results "
                         f"table of adrc-mj sweep")
    doc: dict[str, Any] = json.loads(raw)
    return arrow.to_pandas(), spec_from_dict(doc)
