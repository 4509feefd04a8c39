"""Running a study: chunks in-process, on all local cores, or on a Dask cluster.

Each chunk is computed by :func:`adrc_mj.studies.sweep.runner.run_chunk` from the plain-data spec
and the chunk's index alone, so its rows are bitwise the same whichever executor, worker or
chunk size computed them; the client stores every finished chunk at once
(:class:`adrc_mj.studies.sweep.store.StudyStore`), so a killed study started again continues from
the completed chunks.

Local worker processes (at most :func:`adrc_mj.core.limits.max_workers`) end with their parent:
each asks the kernel for SIGKILL when its parent dies (``PR_SET_PDEATHSIG``, Linux), and
while they run the parent turns SIGTERM into :class:`adrc_mj.core.errors.Terminated`, which stops
them before it exits. A worker that dies (the out-of-memory killer) is reported as
:class:`adrc_mj.core.errors.WorkerError`, the completed chunks kept.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import sys
from collections.abc import Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from adrc_mj.io.children import die_with_parent, sigterm_raises
from adrc_mj.core.errors import WorkerError
from adrc_mj.core.limits import WORKERS_PER_CPU, max_workers
from adrc_mj.studies.sweep.spec import SweepSpec, load_spec
from adrc_mj.studies.sweep.store import StudyStore

if TYPE_CHECKING:
    import pandas as pd

    from adrc_mj.studies.sweep.runner import ChunkResult

__all__ = ["run_study", "run_studies", "executor", "check_workers", "CONNECT_TIMEOUT"]

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 10.0


@contextlib.contextmanager
def executor(workers: int | None = None, scheduler: str | None = None, *,
             timeout: float | None = None) -> Iterator[concurrent.futures.Executor | None]:
    """The executor of a study: None (in-process), a pool of ``workers`` processes, or the
    Dask cluster at ``scheduler`` (an address such as ``tcp://127.0.0.1:8786``).

    Raises
    ------
    ValueError
        For both options at once, a bad worker count, or a scheduler that cannot be reached
        within ``timeout`` s (default :data:`CONNECT_TIMEOUT`).
    """
    if workers is not None and scheduler is not None:
        raise ValueError(f"give either workers or scheduler, not both (got workers={workers!r}, "
                         f"scheduler={scheduler!r})")
    if scheduler is not None:
        with _dask_client(scheduler, CONNECT_TIMEOUT if timeout is None else timeout) as client:
            yield client.get_executor()
        return
    if workers is None or check_workers(workers) == 1:
        yield None
        return
    with _process_pool(workers) as pool:
        yield pool


def check_workers(workers: Any) -> int:
    """``workers`` as int, ValueError unless in 1 .. :func:`adrc_mj.core.limits.max_workers`."""
    cap = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= cap:
        raise ValueError(f"workers must be an integer in 1..{cap} ({WORKERS_PER_CPU} per CPU, "
                         f"{os.cpu_count()} CPUs here), got {workers!r}")
    return workers


@contextlib.contextmanager
def _process_pool(workers: int) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    """Spawned worker processes that end with this one (module docstring): on leaving by
    an exception (a SIGTERM, Ctrl-C, an error) they are terminated, not waited for."""
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent, initargs=(os.getpid(),))
    with sigterm_raises():
        try:
            yield pool
        except BaseException:
            processes = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(5.0)
            raise
        pool.shutdown(wait=True)


@contextlib.contextmanager
def _dask_client(scheduler: str, timeout: float) -> Iterator[Any]:
    """A connected ``dask.distributed.Client`` (ValueError if it cannot connect)."""
    if not isinstance(scheduler, str) or not scheduler:
        raise ValueError(f"scheduler must be an address such as 'tcp://HOST:8786', got "
                         f"{scheduler!r}")
    try:
        from dask.distributed import Client
    except ImportError:
        raise ValueError("scheduler needs dask.distributed: install the project with its "
                         "'distributed' extra (pip install 'adrc-mj[distributed]')") from None
    try:
        client = Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        detail = " ".join(str(err).split()) or type(err).__name__
        raise ValueError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} "
                         f"s: {detail}") from None
    try:
        yield client
    finally:
        client.close()


def run_study(spec: SweepSpec | str | os.PathLike[str], out: str | os.PathLike[str], *,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool | None = None,
              pool: concurrent.futures.Executor | None = None) -> pd.DataFrame:
    """Run (or resume) a study into ``out`` and return its table.

    Everything is checked before any run (spec, output folder, executor); then the chunks
    not yet in ``out`` are computed and stored as they finish.

    Parameters
    ----------
    spec : SweepSpec or path
        The study, or its TOML file (:func:`adrc_mj.studies.sweep.spec.load_spec`).
    out : path
        Output folder (see :mod:`adrc_mj.studies.sweep.store`); a folder of the same study resumes.
    workers : int, optional
        Local worker processes (None or 1: in-process).
    scheduler : str, optional
        Address of a Dask scheduler (not with ``workers``).
    progress : bool, optional
        Show a progress bar (runs/s, remaining time); default: when stderr is a terminal.
    pool : concurrent.futures.Executor, optional
        An executor of your own instead of ``workers`` / ``scheduler``.

    Returns
    -------
    pandas.DataFrame
        One row per run, in run order: every parameter, metric and the status (also in
        ``out/results.parquet``).
    """
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    return run_studies([(spec, out)], workers=workers, scheduler=scheduler, progress=progress,
                       pool=pool, desc=spec.name)[0]


def run_studies(studies: Sequence[tuple[SweepSpec, str | os.PathLike[str]]], *,
                workers: int | None = None, scheduler: str | None = None,
                progress: bool | None = None, pool: concurrent.futures.Executor | None = None,
                desc: str = "studies") -> list[pd.DataFrame]:
    """Run (or resume) several studies on one executor with one progress bar.

    As :func:`run_study` for each ``(spec, out)``, but every study is checked (specs and
    folders) before any run, and the chunks of all of them are submitted together, so the
    workers stay busy across studies. ``desc`` labels the progress bar.

    Returns
    -------
    list of pandas.DataFrame
        Each study's table, in the order of ``studies``.
    """
    from tqdm import tqdm  # type: ignore[import-untyped]

    from adrc_mj.studies.sweep.runner import check_spec

    specs = [spec for spec, _ in studies]
    stores = [StudyStore(out, spec) for spec, out in studies]
    fresh = []
    for spec, store in zip(specs, stores):
        check_spec(spec)
        fresh.append(store.check())
    show = sys.stderr.isatty() if progress is None else bool(progress)
    with contextlib.ExitStack() as stack:
        if pool is None:
            pool = stack.enter_context(executor(workers, scheduler))
        todo = []
        for k, (spec, store) in enumerate(zip(specs, stores)):
            store.open()
            for note in store.notes:
                print(note, file=sys.stderr)
            done = set(store.completed())
            todo += [(k, i) for i in range(spec.n_chunks) if i not in done]
        total = sum(spec.n_runs for spec in specs)
        bar = stack.enter_context(tqdm(
            total=total, initial=total - sum(len(specs[k].chunk(i)) for k, i in todo),
            unit="run", desc=desc, disable=not show, smoothing=0.1))
        try:
            for k, result in _results(pool, specs, todo):
                stores[k].write_chunk(result.index, result.table, result.trajectories)
                bar.update(len(result.table))
        except ValueError:  # a run refused: the study folders this call created are void
            for store, new in zip(stores, fresh):
                if new:
                    store.discard()
            raise
        except BrokenProcessPool:
            stored = sum(len(store.completed()) for store in stores)
            chunks = sum(spec.n_chunks for spec in specs)
            folders = ", ".join(str(store.path) for store in stores[:2])
            raise WorkerError(
                f"a worker process died (killed by a signal or the out-of-memory killer); "
                f"{stored} of {chunks} chunks are stored in {folders}"
                f"{' ...' if len(stores) > 2 else ''}: start the same command again to "
                f"resume") from None
    tables = []
    for spec, store in zip(specs, stores):
        table = store.read_chunks(range(spec.n_chunks))
        store.write_results(table)
        tables.append(table)
    return tables


def _results(pool: concurrent.futures.Executor | None, specs: Sequence[SweepSpec],
             todo: list[tuple[int, int]]) -> Iterator[tuple[int, ChunkResult]]:
    """The computed chunks ``(study, chunk index)`` of ``todo`` as ``(study, result)``, as
    they finish; on an error the pending ones are cancelled."""
    from adrc_mj.studies.sweep.runner import run_chunk

    docs = [spec.to_dict() for spec in specs]
    if pool is None:
        for k, index in todo:
            yield k, run_chunk(docs[k], index)
        return
    futures = {pool.submit(run_chunk, docs[k], index): k for k, index in todo}
    try:
        for future in concurrent.futures.as_completed(futures):
            yield futures[future], future.result()
    finally:
        for future in futures:
            future.cancel()
