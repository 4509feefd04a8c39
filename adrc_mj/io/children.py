"""Child processes that end with their parent.

* :func:`die_with_parent`: the initializer of a study's worker processes: the kernel sends
  them SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux), even by SIGKILL.
* :func:`sigterm_raises`: while it is active, SIGTERM raises :class:`adrc_mj.core.errors.Terminated`
  in the main thread, so that ``with`` blocks stop their children before the process exits.
* :func:`run_in_group`: a command (the rerun viewer) in its own process group, the whole
  group stopped on SIGTERM or Ctrl-C (the rerun binary serves on after its parent if not).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from types import FrameType

from adrc_mj.core.errors import Terminated

__all__ = ["die_with_parent", "sigterm_raises", "run_in_group"]

#: ``PR_SET_PDEATHSIG`` of <linux/prctl.h>.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """In a child: SIGKILL when the parent dies (Linux); exit at once if the parent
    ``parent`` (its pid) died before this ran."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))
    if os.getppid() != parent:
        os._exit(1)


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated("terminated (SIGTERM)")


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """SIGTERM raises :class:`adrc_mj.core.errors.Terminated` meanwhile (main thread only; in
    another thread this does nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_in_group(cmd: list[str]) -> int:
    """Run ``cmd`` in its own process group until it exits and return its exit status; on
    SIGTERM (:class:`adrc_mj.core.errors.Terminated`) or Ctrl-C the whole group is stopped, then
    the exception goes on."""
    proc = subprocess.Popen(cmd, start_new_session=True)
    with sigterm_raises():
        try:
            return proc.wait()
        except BaseException:
            _stop_group(proc)
            raise


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the process group of ``proc``, SIGKILL if it is not gone within 5 s."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(5.0)
            return
        except subprocess.TimeoutExpired:
            continue
