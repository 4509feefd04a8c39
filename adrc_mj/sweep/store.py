"""A study's output folder: chunk files and a manifest, so a killed sweep resumes.

Layout of ``DIR``::

    .adrc_mj_output          marker: the folder is an adrc-mj output
    study.json               the spec (plain data) and its digest
    chunks/chunk-NNNNNN.parquet   one table per completed chunk (written atomically)
    trajectories/run-NNNNNN.npz   the signals of the runs of ``[study] keep`` (atomically)
    manifest.json            digest, run and chunk counts, completed chunks (atomically)
    results.parquet          every run, in run order, with the spec in its metadata

Every file is written through :func:`adrc_mj.atomic.atomic_file` (a ``*.partial.*``
temporary moved into place when complete), and a chunk's trajectories before its table,
so a chunk file exists only when the chunk is complete: on resume the chunk files present
(with the right number of rows) are read back and only the missing chunks are computed;
temporaries a killed run left behind are never read. A folder holding another study (other
digest) or files adrc-mj did not write is refused.
"""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj import atomic
from adrc_mj.sweep.spec import SweepSpec, spec_from_dict

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["StudyStore", "read_results", "SPEC_METADATA_KEY"]

#: Key of the spec (JSON) in the Parquet schema metadata of ``results.parquet``.
SPEC_METADATA_KEY = b"adrc_mj.sweep.spec"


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

    def check(self) -> None:
        """ValueError unless the folder is missing, empty, or holds this very study (or
        only the marker a killed first start left); writes nothing."""
        if not self.path.exists():
            atomic.check_writable(self.path / "study.json", "--out")
            return
        if not self.path.is_dir():
            raise ValueError(f"--out must be a folder, but {str(self.path)!r} is a file")
        entries = {p.name for p in self.path.iterdir()}
        if not entries:
            return
        if atomic.MARKER not in entries:
            raise ValueError(f"--out {str(self.path)!r} holds files adrc-mj did not write "
                             f"(no {atomic.MARKER}); choose a new or empty folder")
        study = self.path / "study.json"
        if not study.is_file():
            if entries != {atomic.MARKER}:
                raise ValueError(f"--out {str(self.path)!r} holds another adrc-mj output (no "
                                 f"study.json); choose a new or empty folder")
            return
        try:
            old = json.loads(study.read_text()).get("digest")
        except (OSError, ValueError, AttributeError):
            old = None
        if old != self.digest:
            raise ValueError(f"--out {str(self.path)!r} holds another study (digest "
                             f"{str(old)[:12]}, this one {self.digest[:12]}); choose another "
                             f"folder or remove it")

    def open(self) -> None:
        """Create the folder, or check that an existing one holds this very study; find the
        completed chunks.

        Raises
        ------
        ValueError
            If the folder holds another study, or files adrc-mj did not write.
        """
        self.check()
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / atomic.MARKER).touch()  # first: a folder with it is ours
        study = self.path / "study.json"
        if not study.is_file():
            with atomic.atomic_file(study) as tmp:
                tmp.write_text(json.dumps({"digest": self.digest, "spec": self.spec.to_dict()},
                                          indent=1) + "\n")
        self.chunk_dir.mkdir(exist_ok=True)
        self._done = {i for i in range(self.spec.n_chunks) if self._complete(i)}

    def _complete(self, index: int) -> bool:
        """Whether chunk ``index``'s file is there with its number of rows."""
        import pyarrow.parquet as pq

        path = self.chunk_path(index)
        if not path.is_file():
            return False
        try:
            rows = pq.read_metadata(path).num_rows
        except (OSError, ValueError):
            return False
        return bool(rows == len(self.spec.chunk(index)))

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
            table.to_parquet(tmp, index=False)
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

        tables = [pd.read_parquet(self.chunk_path(i)) for i in sorted(indices)]
        return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()

    def write_results(self, table: pd.DataFrame) -> pathlib.Path:
        """``results.parquet`` (atomically) with the spec in its schema metadata."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrow = pa.Table.from_pandas(table, preserve_index=False)
        meta = dict(arrow.schema.metadata or {})
        meta[SPEC_METADATA_KEY] = json.dumps(self.spec.to_dict()).encode()
        arrow = arrow.replace_schema_metadata(meta)
        path = self.path / "results.parquet"
        with atomic.atomic_file(path) as tmp:
            pq.write_table(arrow, tmp)
        return path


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
        arrow = pq.read_table(path)
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read the results {str(path)!r}: {err}") from None
    raw = (arrow.schema.metadata or {}).get(SPEC_METADATA_KEY)
    if raw is None:
        raise ValueError(f"{str(path)!r} has no study spec in its metadata: not a results "
                         f"table of adrc-mj sweep")
    doc: dict[str, Any] = json.loads(raw)
    return arrow.to_pandas(), spec_from_dict(doc)
