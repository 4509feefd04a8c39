"""Reading a recording back into trajectories, with its completeness checked."""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from adrc_mj.io.recording.layout import (FORMAT, FORMATS, MANIFEST_FORMAT, SCALARS, TABLE, TEXT,
                                      TIMELINE, column_names, decode_table, restore)
from adrc_mj.simulation.simulate import Trajectory

__all__ = ["load"]

#: What rerun's reader warns about a truncated file (0.46: "no footer", "incomplete").
_TRUNCATION_WARNING = re.compile("footer|truncat|incomplete", re.IGNORECASE)
#: Per entity, its Scalars chunks: (times in ns, values).
Samples = dict[str, list[tuple[np.ndarray, Any]]]


def _rrd_chunks(path: str | Path) -> tuple[list[Any], str | None]:
    """Every chunk of the file's recording store, by rerun's reader, and what the reader
    warned about truncation (None if nothing; other warnings pass through)."""
    path = Path(path)
    if not path.is_file():
        raise (IsADirectoryError(f"{str(path)!r} is a directory, not a recording (.rrd)")
               if path.is_dir() else FileNotFoundError(f"no recording at {str(path)!r}"))
    with warnings.catch_warnings(record=True) as caught, _native_stderr() as native:
        warnings.simplefilter("always")
        try:
            chunks = list(rr.chunk.RrdReader(path).stream())
        except (RuntimeError, ValueError, OSError) as err:
            raise ValueError(f"{str(path)!r} is not a readable rerun recording (.rrd): "
                             f"{err}") from err
    truncated = None
    for warning in caught:
        if _TRUNCATION_WARNING.search(str(warning.message)):
            truncated = f"it is truncated (rerun: {warning.message})"
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                   warning.lineno)
    for line in native:  # rerun's own log lines (its Rust logger writes to fd 2)
        if _TRUNCATION_WARNING.search(line):
            truncated = truncated or "it is truncated (rerun: its last message is incomplete)"
        else:
            sys.stderr.write(line)
    return chunks, truncated


@contextlib.contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what native code writes to file descriptor 2 meanwhile; the lines are in the
    yielded list afterwards (so that a refusal stays one line, not rerun's WARN first)."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            text = capture.read().decode(errors="replace")
            lines.extend(re.sub(r"\x1b\[[0-9;]*m", "", text).splitlines(keepends=True))


def _documents(batch: Any) -> Iterator[dict[str, Any]]:
    """The adrc_mj JSON documents of a static chunk."""
    for text in batch.column(TEXT).flatten().to_pylist():
        try:
            doc = json.loads(text)
        except ValueError:
            continue
        if isinstance(doc, dict) and doc.get("format") in (*FORMATS, MANIFEST_FORMAT):
            yield doc


def _run_root(entity: str) -> str | None:
    """``/runs/<label>`` of an entity path below it (escaped parts kept as written), or None."""
    match = re.match(r"/runs/((?:[^/\\]|\\.)+)", entity)
    return match.group(0) if match else None


def _read_chunks(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any] | None,
                                          Samples, set[str], str | None]:
    """Run documents, the manifest (or None), per entity its Scalars chunks
    ``[(time ns, values), ...]`` (a run's table as one entry ``(no times, its
    compressed bytes)``), the run roots (``/runs/<label>``) that hold data, and the reader's
    truncation warning (or None)."""
    docs: list[dict[str, Any]] = []
    manifest: dict[str, Any] | None = None
    samples: Samples = {}
    roots: set[str] = set()
    chunks, truncated = _rrd_chunks(path)
    for chunk in chunks:
        batch = chunk.to_record_batch()
        names = batch.schema.names
        root = _run_root(str(chunk.entity_path))
        if root:
            roots.add(root)
        if TABLE in names:  # one row: static (older files) or at the run's end
            samples[str(chunk.entity_path)] = [(np.zeros(0, dtype=np.int64), batch.column(
                TABLE).flatten().to_numpy(zero_copy_only=False).astype(np.uint8).tobytes())]
        elif chunk.is_static and TEXT in names:
            for doc in _documents(batch):
                if doc["format"] == MANIFEST_FORMAT:
                    manifest = doc
                else:
                    docs.append(doc)
        elif not chunk.is_static and SCALARS in names and TIMELINE in names:
            samples.setdefault(chunk.entity_path, []).append(
                (batch.column(TIMELINE).cast("int64").to_numpy(), batch.column(SCALARS)))
    return docs, manifest, samples, roots, truncated


def _signal(samples: Samples, entity: str, N: int, columns: int | None,
            path: str | Path) -> np.ndarray:
    """Rebuild one (N,) or (N, k) float64 signal from its chunks, in time order."""
    parts = samples.get(entity, [])
    k = 1 if columns is None else columns
    times = np.concatenate([s for s, _ in parts]) if parts else np.empty(0, dtype=np.int64)
    order = np.argsort(times, kind="stable")
    if len(times) != N or any(
            np.any(v.value_lengths().to_numpy(zero_copy_only=False) != k) for _, v in parts):
        raise ValueError(f"recording {str(path)!r} is incomplete: {entity} does not hold "
                         f"{N} samples with {k} value(s) each")
    values = np.concatenate([v.flatten().to_numpy(zero_copy_only=False) for _, v in parts])
    values = values.astype(np.float64, copy=False).reshape(N, k)[order]
    return values[:, 0] if columns is None else values


def _table(samples: Samples, doc: dict[str, Any], path: str | Path) -> np.ndarray:
    """A run's table of exact samples, (N, K): format 2 a static table, format 1 the
    ``data`` series."""
    root, N, K = doc["entity"], doc["samples"], len(column_names(doc["data"]))
    if doc["format"] != FORMAT:
        return _signal(samples, f"{root}/data", N, K, path) if K else np.empty((N, 0))
    if not K:
        return np.empty((N, 0))
    parts = samples.get(f"{root}/{TABLE}", [])
    try:
        return decode_table(parts[0][1] if parts else b"", N, K)
    except ValueError as err:
        raise ValueError(f"recording {str(path)!r} is incomplete: {root}/{TABLE} does not "
                         f"hold {N} samples of {K} signals ({err})") from err


def _column(where: Any, width: int | None, data: np.ndarray, tables: dict[int, np.ndarray],
            N: int, root: str, path: str | Path) -> np.ndarray:
    """The samples a layout entry's ``where`` names (:data:`LayoutEntry`)."""
    if isinstance(where, dict) and "minus" in where:
        a, b = (_column(w, width, data, tables, N, root, path) for w in where["minus"])
        return a - b
    source, start = ((tables.get(where["run"]), where["column"]) if isinstance(where, dict)
                     else (data, where))
    if source is None or len(source) != N:
        raise ValueError(f"recording {str(path)!r} is incomplete: {root} refers to the table "
                         f"of run {where}")
    values = source[:, start] if width is None else source[:, start:start + width]
    if isinstance(where, dict) and where.get("shift"):
        values = np.concatenate([[float(where["first"])], values[:-1]])
    return values


def _trajectory(doc: dict[str, Any], samples: Samples, path: str | Path,
                tables: dict[int, np.ndarray]) -> Trajectory:
    """The run of one document, from its table (and, format 1, its y, u and f_hat series;
    ``tables`` the earlier runs' by position); ValueError if a signal is incomplete."""
    root, N, layout = doc["entity"], doc["samples"], doc["data"]
    data = tables[doc["position"]] = _table(samples, doc, path)
    fields: dict[str, Any] = {"rd": np.empty((N, 0)), "x_hat": None, "f_hat": None}
    if doc["format"] != FORMAT:  # format 1: y, u and f_hat as series of their own
        fields.update(y=_signal(samples, f"{root}/y", N, None, path),
                      u=_signal(samples, f"{root}/u", N, None, path))
        if doc.get("f_hat", f"{root}/f_hat" in samples):  # older writers: no "f_hat" key
            fields["f_hat"] = _signal(samples, f"{root}/f_hat", N, None, path)
    outputs: dict[str, np.ndarray] = {}
    for kind, name, where, width in layout:
        values = (np.arange(N) * float(where["grid"]) if isinstance(where, dict)
                  and "grid" in where else _column(where, width, data, tables, N, root, path))
        (fields if kind == "field" else outputs)[name] = values.copy()
    return Trajectory(**fields, outputs=outputs, config=restore(doc["config"]),
                      label=doc["label"])


def _missing(manifest: dict[str, Any] | None, runs: list[Trajectory], incomplete: list[str],
             truncated: str | None) -> str | None:
    """Why a recording is not complete (None if it is): no end marker, runs that differ from
    its manifest, or rerun's reader finding it truncated (e.g. only its footer cut)."""
    if manifest is None:
        return ("it has no end marker (it was truncated, or its writer stopped before "
                "finishing, or an adrc-mj older than the end marker wrote it)")
    listed = [tuple(entry) for entry in manifest["runs"]]
    found = [(run.label, len(run.t)) for run in runs]
    if incomplete or listed != found:
        return (f"its manifest lists runs {listed} (label, samples), complete in the file "
                f"are {found}" + (f", incomplete {incomplete}" if incomplete else ""))
    return truncated


def load(path: str | Path, *, allow_partial: bool = False) -> list[Trajectory]:
    """Read a recording written by :func:`record` / :class:`Recorder` back into trajectories.

    Uses rerun's own reader (``rr.chunk.RrdReader``) for the chunks, and checks completeness
    itself, whatever rerun does with a truncated file: a complete recording ends with the
    manifest (end marker) and holds exactly the runs, with the sample counts, that it lists.
    Signals come back exactly as float64 (``f_hat`` too where the run has one), t exactly (it
    is stored as data, not only as the ns timeline), label and config from the run's JSON
    document (numpy scalars in the config come back as Python numbers, tuples as lists,
    +-inf as floats).

    Parameters
    ----------
    path : str or path-like
        A ``.rrd``.
    allow_partial : bool
        Also read an incomplete recording (a ``NAME.<pid>.partial.rrd`` left by a failed or
        interrupted run, or a truncated file): return its complete runs and warn
        (``UserWarning``) naming the incomplete ones.

    Returns
    -------
    list of Trajectory
        In the order they were added.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file is not a readable rerun recording, or (unless ``allow_partial``) it is
        truncated or incomplete; the message names the file.
    """
    docs, manifest, samples, roots, truncated = _read_chunks(path)
    runs: list[Trajectory] = []
    incomplete = sorted(roots - {doc["entity"] for doc in docs})
    tables: dict[int, np.ndarray] = {}
    for doc in sorted(docs, key=lambda d: d["position"]):
        try:
            runs.append(_trajectory(doc, samples, path, tables))
        except ValueError:
            incomplete.append(doc["entity"])
    problem = _missing(manifest, runs, incomplete, truncated)
    if problem and not allow_partial:
        raise ValueError(f"recording {str(path)!r} is incomplete: {problem}; "
                         "load(path, allow_partial=True) (adrc-mj replay --partial) reads its "
                         "complete runs")
    if problem and incomplete:
        warnings.warn(f"recording {str(path)!r} is incomplete: runs {incomplete} left out, "
                      f"complete runs {[run.label for run in runs]} read", stacklevel=2)
    elif problem:
        warnings.warn(f"recording {str(path)!r} is incomplete ({problem}): its complete runs "
                      f"{[run.label for run in runs]} read", stacklevel=2)
    return runs


