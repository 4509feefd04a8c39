"""Atomic output files and folders: an output is either complete or not there.

Every command writes each output through these helpers: the writer gets a temporary path in
the target's own folder (``NAME.<pid>.partial.EXT``, so two processes never share one), the
result is flushed to disk (``fsync``) and moved into place with ``os.replace`` only when the
writer finished without an exception. An earlier output at the target stays untouched until
then; of two processes writing the same target, the last one to finish wins. On failure the
temporary output is removed, or kept (``keep_on_failure=True``, e.g. a partial recording) and
named in a note on the exception (``err.__notes__``, shown by the CLI).

Directory outputs (:func:`atomic_dir`, the study folders of :mod:`adrc_mj.studies.sweep.store`) carry
a marker file :data:`MARKER` naming their kind (JSON ``{"kind": "sweep"}``: one of
:data:`KINDS`, the command that wrote it). An existing folder is only replaced or resumed by
a command of its own kind, or if it is empty, so a folder the user keeps other files in, or
the output of another command, is refused before anything is computed
(:func:`check_dir_replaceable`). A marker without a kind (written by an older version) is
an unknown kind: refused, with the remedy in the message.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

__all__ = ["MARKER", "KINDS", "temp_path", "atomic_file", "atomic_files", "atomic_dir",
           "check_writable", "check_dir_replaceable", "kept_note", "write_marker",
           "marker_kind", "check_kind", "stale_partials", "pid_alive"]

#: A path argument: a str or a path-like object.
PathArg = str | os.PathLike[str]
#: Marker file that :func:`atomic_dir` writes into every directory output.
MARKER = ".adrc_mj_output"
#: The kinds of folder output, each the command that writes it.
KINDS = ("sweep", "robustness", "paper", "identify")
#: A temporary output's name: ``NAME.<pid>.partial`` or ``NAME.<pid>.partial.EXT``.
_PARTIAL = re.compile(r".*\.(\d+)\.partial(\..*)?")


def temp_path(path: PathArg, pid: int | None = None) -> Path:
    """``NAME.<pid>.partial.EXT`` beside ``NAME.EXT`` (``NAME.<pid>.partial`` without EXT).

    Parameters
    ----------
    path : str or path-like
        The final output.
    pid : int, optional
        Process id in the name; defaults to this process's.
    """
    path = Path(path)
    pid = os.getpid() if pid is None else pid
    return path.with_name(f"{path.stem}.{pid}.partial{path.suffix}")


def kept_note(path: PathArg, what: str = "partial output") -> str:
    """The note added to an exception when a failed output is kept: ``"<what> kept: PATH"``."""
    return f"{what} kept: {path}"


def _fsync(path: PathArg, directory: bool = False) -> None:
    """Flush the file (or folder entry list) at ``path`` to disk."""
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_folder(path: Path, name: str) -> None:
    """Create and remove a temporary file in the nearest existing folder above ``path``."""
    ancestor = next(p for p in (path.parent, *path.parent.parents) if p.exists())
    if not ancestor.is_dir():
        raise OSError(f"cannot write {name} {str(path)!r}: {str(ancestor)!r} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=ancestor, prefix=".adrc_mj_check_"):
            pass
    except OSError as err:
        raise OSError(f"cannot write {name} {str(path)!r}: {err.strerror or err} "
                      f"({str(ancestor)!r})") from err


def check_writable(path: PathArg, name: str = "output") -> Path:
    """Check, leaving nothing behind, that an output file can be created at ``path``.

    A real write is tried (a temporary file created and removed in the nearest existing
    folder): ``os.access`` says yes to root on any folder, and nothing about read-only
    file systems. Missing parent folders count as writable if they can be created there.

    Parameters
    ----------
    path : str or path-like
    name : str
        What the path is, for the messages (e.g. ``"--png"``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        If ``path`` is an existing directory.
    OSError
        If its nearest existing parent is no folder, or no file can be created in it.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{name} must be a file, but {str(path)!r} is a directory")
    _check_folder(path, name)
    return path


def _make_parents(path: Path) -> list[Path]:
    """Create the missing folders above ``path``; the ones created, deepest first."""
    missing = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_made(folders: Sequence[Path]) -> None:
    """Remove the folders :func:`_make_parents` created, if still empty (a failed output
    leaves no folder behind)."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


@contextlib.contextmanager
def atomic_file(path: PathArg, *, keep_on_failure: bool = False,
                what: str = "partial output") -> Iterator[Path]:
    """Write one output file atomically: yields the temporary path to write to.

    Parameters
    ----------
    path : str or path-like
        Final file; missing parent folders are created (and removed again if the output
        fails).
    keep_on_failure : bool
        Keep the temporary file if the body raises (also on Ctrl-C), and add
        ``kept_note(tmp, what)`` to the exception; else remove it.
    what : str
        Name of the kept file in that note.

    Yields
    ------
    pathlib.Path
        ``NAME.<pid>.partial.EXT`` in the same folder; the body must create it.
    """
    path = Path(path)
    made = _make_parents(path)
    tmp = temp_path(path)
    tmp.unlink(missing_ok=True)  # left by an earlier failure in this process: not this output's
    try:
        yield tmp
        _fsync(tmp)
        os.replace(tmp, path)
        _fsync(path.parent, directory=True)
    except BaseException as err:
        if keep_on_failure and tmp.exists():
            err.add_note(kept_note(tmp, what))
        else:
            tmp.unlink(missing_ok=True)
            _remove_made(made)
        raise


@contextlib.contextmanager
def atomic_files(paths: Sequence[PathArg]) -> Iterator[list[Path]]:
    """Write several files as one output (e.g. a C header and its source): after the body
    they are all new, or, if it or a replace fails, all as they were.

    Yields the temporary paths (as :func:`atomic_file`, one per target). When the body
    returns, each is flushed to disk; then each target in turn is kept as a backup
    (``NAME.<pid>.backup.EXT``, a hard link) and replaced. If a replace fails, the targets
    already replaced are restored from their backups (removed if they were new) and the
    error is raised; the backups are removed in every case.

    Raises
    ------
    OSError
        Naming the target that could not be replaced, saying that the others are restored.
    """
    targets = [Path(p) for p in paths]
    made = [folder for target in targets for folder in _make_parents(target)]
    tmps = [temp_path(t) for t in targets]
    for tmp in tmps:
        tmp.unlink(missing_ok=True)
    try:
        yield tmps
        for tmp in tmps:
            _fsync(tmp)
        _replace_all(tmps, targets)
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        _remove_made(made)
        raise


def _replace_all(tmps: Sequence[Path], targets: Sequence[Path]) -> None:
    """Replace every target by its temporary, or none (see :func:`atomic_files`)."""
    done: list[tuple[Path, Path | None]] = []
    backups: list[Path] = []
    try:
        for tmp, target in zip(tmps, targets):
            backup = None
            if target.is_file():
                backup = target.with_name(f"{target.stem}.{os.getpid()}.backup{target.suffix}")
                backup.unlink(missing_ok=True)
                try:
                    os.link(target, backup)
                except OSError:  # a file system without hard links
                    shutil.copy2(target, backup)
                backups.append(backup)
            try:
                os.replace(tmp, target)
            except OSError as err:
                raise OSError(f"cannot replace {str(target)!r}: "
                              f"{err.strerror or err}; "
                              f"{len(done)} file(s) written before it restored") from err
            done.append((target, backup))
        for parent in {t.parent for t in targets}:
            _fsync(parent, directory=True)
    except BaseException:
        for target, backup in reversed(done):
            if backup is None:
                target.unlink(missing_ok=True)
            else:
                os.replace(backup, target)
        raise
    finally:
        for backup in backups:
            backup.unlink(missing_ok=True)


def _kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return kind


def write_marker(folder: PathArg, kind: str) -> None:
    """Write the :data:`MARKER` of a ``kind`` output (one of :data:`KINDS`) into ``folder``
    (atomically)."""
    doc = {"kind": _kind(kind), "written_by": "adrc-mj",
           "note": f"an output of adrc-mj {kind}: replaced or resumed only by that command"}
    with atomic_file(Path(folder) / MARKER) as tmp:
        tmp.write_text(json.dumps(doc) + "\n")


def marker_kind(folder: PathArg) -> str | None:
    """The kind in ``folder``'s :data:`MARKER`; None without a marker, ``""`` for a marker
    without a kind (an older version's, or not adrc-mj's)."""
    path = Path(folder) / MARKER
    if not path.is_file():
        return None
    try:
        kind = json.loads(path.read_text()).get("kind")
    except (OSError, ValueError, AttributeError):
        return ""
    return kind if kind in KINDS else ""


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (on this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stale_partials(folder: PathArg) -> list[Path]:
    """The temporary outputs (``NAME.<pid>.partial*``) in ``folder`` whose process is dead:
    left by a killed run, never read."""
    return sorted(p for p in Path(folder).iterdir()
                  if (m := _PARTIAL.fullmatch(p.name)) and not pid_alive(int(m.group(1))))


def check_kind(path: PathArg, kind: str, name: str = "output folder") -> None:
    """ValueError unless the existing folder ``path`` is empty or carries the :data:`MARKER`
    of ``kind``: a folder without a marker holds the user's files, one of another kind
    another command's output."""
    path = Path(path)
    if not any(path.iterdir()):
        return
    found = marker_kind(path)
    if found is None:
        raise ValueError(f"{name} {str(path)!r} exists and holds files adrc-mj did not write "
                         f"(no {MARKER} marker): choose a new or empty folder")
    if found == "":
        raise ValueError(f"{name} {str(path)!r} holds an adrc-mj output of unknown kind (its "
                         f"{MARKER} names none: an older version's): remove that folder, or "
                         f"choose a new or empty one")
    if found != _kind(kind):
        raise ValueError(f"{name} {str(path)!r} holds the output of adrc-mj {found}, which "
                         f"adrc-mj {kind} may not replace: choose another folder, or remove "
                         f"that one first")


def check_dir_replaceable(path: PathArg, name: str = "output folder", *,
                          kind: str) -> Path:
    """Check that :func:`atomic_dir` (or a resuming command) of ``kind`` may write ``path``:
    missing, empty, or an earlier output of the same kind. Writes nothing.

    Raises
    ------
    ValueError
        If ``path`` is a file, a non-empty folder without the :data:`MARKER` file (one
        that adrc-mj did not write: replacing it would delete the user's files), or one of
        another kind (:func:`check_kind`).
    OSError
        If the folder's parent cannot be written.
    """
    path = Path(os.path.abspath(path))  # also for "." (a name is needed beside it)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{name} must be a folder, but {str(path)!r} is a file")
    if path.is_dir():
        check_kind(path, kind, name)
    _check_folder(path, name)  # the folder is written beside it and renamed
    return path


def _swap_in(tmp: Path, path: Path) -> None:
    """Move the finished folder ``tmp`` to ``path``, replacing an earlier one (which is moved
    aside first: a folder cannot be replaced in one rename). Retries if another process
    swaps its own output in meanwhile; the last one to finish wins."""
    for attempt in range(100):
        try:
            os.rename(tmp, path)  # succeeds if path is missing (or an empty folder)
            return
        except OSError as err:
            if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
        aside = path.with_name(f"{path.name}.{os.getpid()}.old{attempt}")
        try:
            os.rename(path, aside)
        except FileNotFoundError:
            continue  # another process moved it aside first
        shutil.rmtree(aside, ignore_errors=True)
    raise OSError(f"could not move {str(tmp)!r} to {str(path)!r}: it kept being replaced")


@contextlib.contextmanager
def atomic_dir(path: PathArg, *, kind: str) -> Iterator[Path]:
    """Write a directory output atomically: yields a temporary folder to fill.

    The folder ``NAME.<pid>.partial`` (beside ``NAME``) gets the :data:`MARKER` of ``kind``
    (one of :data:`KINDS`); when the
    body returns, every file in it is flushed to disk and the folder moved to ``NAME``
    (replacing an earlier output, see :func:`check_dir_replaceable`); if the body raises, it
    is removed.

    Yields
    ------
    pathlib.Path
    """
    path = check_dir_replaceable(path, kind=kind)
    made = _make_parents(path)
    tmp = temp_path(path)
    shutil.rmtree(tmp, ignore_errors=True)  # left by a killed earlier process with this pid
    tmp.mkdir()
    try:
        write_marker(tmp, kind)
        yield tmp
        for file in tmp.rglob("*"):
            if file.is_file():
                _fsync(file)
        _fsync(tmp, directory=True)
        _swap_in(tmp, path)
        _fsync(path.parent, directory=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_made(made)
        raise
