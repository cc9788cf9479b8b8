"""The rerun viewers: the desktop viewer, or the web viewer served on 127.0.0.1."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun_cli

from capreq.errors import CapreqError, DataError

LOCALHOST = "127.0.0.1"  # never 0.0.0.0: a recording can hold an experiment's data


class ViewerError(CapreqError):
    """The rerun viewer could not be started or reached."""


def rerun_binary() -> Path:
    """The rerun viewer/CLI executable shipped with rerun-sdk (called directly so we can stop it)."""
    candidate = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if candidate.exists():
        return candidate
    found = shutil.which("rerun")
    if found is None:
        raise ViewerError("the rerun executable is missing; reinstall rerun-sdk")
    return Path(found)


def _viewer_env(open_browser: bool) -> dict[str, str]:
    """Environment for a viewer child: analytics off; BROWSER=true suppresses the browser launch."""
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    if not open_browser:
        env["BROWSER"] = "true"
    return env


@dataclass
class WebViewer:
    """A running web viewer serving recordings on 127.0.0.1 (stop() ends it)."""

    process: subprocess.Popen
    url: str
    grpc_port: int
    web_port: int
    log: Any = None  # the viewer's stderr (a temp file)

    def stop(self) -> None:
        """End the viewer process we started."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.log is not None:
            self.log.close()


def web_viewer_url(web_port: int, grpc_port: int) -> str:
    """The web viewer's address, told to load the recordings from our gRPC proxy."""
    proxy = f"rerun+http://{LOCALHOST}:{grpc_port}/proxy"
    return f"http://{LOCALHOST}:{web_port}/?url={urllib.parse.quote(proxy, safe='')}"


def serve_web(
    paths: Iterable[str | os.PathLike[str]],
    *,
    web_port: int = 9090,
    grpc_port: int = 9876,
    open_browser: bool = False,
    startup_s: float = 15.0,
) -> WebViewer:
    """Serve .rrd files with rerun's web viewer on 127.0.0.1; returns once both ports answer.

    Starts rerun's viewer process, which serves the web viewer on `web_port` and the recordings on
    a gRPC proxy at `grpc_port`, both bound to 127.0.0.1 only; open the returned `url` in a
    browser, and call `stop()` to end the process.

    Parameters
    ----------
    paths : iterable of str or PathLike
        The .rrd files to serve.
    web_port : int, default 9090
        Port of the web viewer (the page).
    grpc_port : int, default 9876
        Port of rerun's gRPC proxy that streams the recordings.
    open_browser : bool, default False
        Let rerun open a browser on the page.
    startup_s : float, default 15.0
        How long to wait for both ports to answer.

    Returns
    -------
    WebViewer
        The running viewer: its process, `url`, ports and `stop()`.

    Raises
    ------
    DataError
        When a recording does not exist.
    ViewerError
        When the viewer exits while starting, or does not listen within `startup_s`.

    Examples
    --------
    >>> viewer = serve_web(["data/demo/recordings/model.rrd"])  # doctest: +SKIP
    >>> viewer.url  # doctest: +SKIP
    'http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy'
    >>> viewer.stop()  # doctest: +SKIP
    >>> serve_web(["missing.rrd"])
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: missing.rrd: recording not found
    """
    files = [str(Path(p)) for p in paths]
    for name in files:
        if not Path(name).exists():
            raise DataError(f"{name}: recording not found")
    # No welcome screen: it fetches the example list from rerun.io, which an offline machine lacks.
    command = [
        str(rerun_binary()),
        "--web-viewer",
        "--bind",
        LOCALHOST,
        "--port",
        str(grpc_port),
        "--web-viewer-port",
        str(web_port),
        "--hide-welcome-screen",
        *files,
    ]
    # A file, not a pipe, for the viewer's log: nobody drains a pipe while it serves, and a full pipe
    # would block the viewer.
    log = tempfile.TemporaryFile()  # noqa: SIM115 (lives as long as the viewer; stop() closes it)
    process = subprocess.Popen(command, env=_viewer_env(open_browser), stdout=subprocess.DEVNULL, stderr=log)
    viewer = WebViewer(process, web_viewer_url(web_port, grpc_port), grpc_port, web_port, log)
    deadline = time.monotonic() + startup_s
    while not (_port_open(web_port) and _port_open(grpc_port)):
        if process.poll() is not None:
            log.seek(0)
            err = log.read().decode(errors="replace")
            log.close()
            raise ViewerError(f"rerun web viewer exited ({process.returncode}): {err.strip()[-400:]}")
        if time.monotonic() > deadline:
            viewer.stop()
            raise ViewerError(f"rerun web viewer did not listen on ports {web_port}/{grpc_port}")
        time.sleep(0.1)
    return viewer


def _port_open(port: int) -> bool:
    """Does something accept TCP connections on 127.0.0.1:port?"""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(0.2)
        return sock.connect_ex((LOCALHOST, port)) == 0


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((LOCALHOST, 0))
        return int(sock.getsockname()[1])


def spawn_viewer(paths: Iterable[str | os.PathLike[str]]) -> subprocess.Popen:
    """Open the desktop viewer on .rrd (or .mcap) files, detached from this process."""
    files = [str(Path(p)) for p in paths]
    if (
        not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and os.name == "posix"
        and not _is_macos()
    ):
        raise ViewerError("no display for the desktop viewer (DISPLAY is unset); use --web instead")
    return subprocess.Popen(
        [str(rerun_binary()), "--hide-welcome-screen", *files],
        env=_viewer_env(True),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _is_macos() -> bool:
    """True on macOS, where the viewer needs no DISPLAY."""
    return sys.platform == "darwin"
