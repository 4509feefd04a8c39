"""The rerun viewer of ``adrc-mj replay``: its ports, its address and its command line.

Every server binds :data:`HOST` only; the recording is passed as an absolute path, so that
no file name (``--bind=0.0.0.0.rrd``) can be read as an option by rerun.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import urllib.parse
from pathlib import Path
from typing import Any

from adrc_mj.core.validation import integer

__all__ = ["HOST", "free_port", "check_port", "viewer_ports", "viewer_url",
           "rerun_executable", "viewer_command"]

#: The only address the viewer's servers listen on.
HOST = "127.0.0.1"


def free_port(host: str = HOST) -> int:
    """A TCP port free on ``host`` now (the kernel's choice for port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def check_port(port: Any, option: str, what: str, host: str = HOST) -> int:
    """``port`` as int if it can be listened on at ``host``, else an error saying which
    port is taken and how to choose another.

    Raises
    ------
    ValueError
        If ``port`` is not an integer in 1..65535.
    OSError
        If it is in use (or may not be bound).
    """
    port = integer(option, port, 1, 65535)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the viewer binds
        try:
            sock.bind((host, port))
        except OSError as err:
            raise OSError(f"port {port} ({option}, {what}) is not free on {host} "
                          f"({err.strerror or err}): pick another with {option} N, or leave "
                          f"{option} out to use a free port") from err
    return port


def viewer_ports(web_port: int | None = None, grpc_port: int | None = None,
                 host: str = HOST) -> tuple[int, int]:
    """The (web viewer, gRPC) ports: each the one given (checked free) or a free one."""
    web = (free_port(host) if web_port is None
           else check_port(web_port, "--port", "the web viewer", host))
    grpc = None
    while grpc is None or grpc == web:
        grpc = (free_port(host) if grpc_port is None
                else check_port(grpc_port, "--grpc-port", "rerun's data server", host))
        if grpc == web and grpc_port is not None:
            raise ValueError(f"--port and --grpc-port must differ, got {web} for both")
    return web, grpc


def viewer_url(web_port: int, grpc_port: int, host: str = HOST) -> str:
    """Address that opens the served recording in the web viewer: the viewer page with the
    data server's proxy URL ``rerun+http://HOST:G/proxy`` URL-encoded in its ``url``
    parameter (the bare page opens rerun's welcome screen)."""
    data = urllib.parse.quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_port}/?url={data}"


def rerun_executable() -> str:
    """The rerun viewer binary (not the ``rerun`` Python wrapper, whose pid is not the
    viewer's), else whatever ``rerun`` is on the PATH."""
    try:
        import rerun_cli  # type: ignore[import-untyped]
    except ImportError:
        rerun_cli = None
    if rerun_cli is not None:
        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file():
            return str(binary)
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def viewer_command(path: str | os.PathLike[str], *, display: bool, web: bool = False,
                   web_port: int, grpc_port: int, host: str = HOST) -> list[str]:
    """The rerun command that shows ``path``: native with a display, else the web viewer;
    every server bound to ``host`` (rerun binds 0.0.0.0 unless told ``--bind``)."""
    cmd = [rerun_executable(), "--bind", host, "--port", str(grpc_port)]
    if not display or web:
        cmd += ["--web-viewer", "--web-viewer-port", str(web_port)]
    return [*cmd, os.path.abspath(path)]  # absolute: a name such as --bind=0.0.0.0 is no option
