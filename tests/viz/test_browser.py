"""End to end in a real browser: serve a recording with rerun's web viewer, open it in headless Chromium."""

from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from capreq.trials._record import TrialRecord
from capreq.viz import log_trial, save_recording, serve_web, trial_blueprint
from capreq.viz._style import type_colors
from capreq.viz._viewer import free_port

CHROMIUM = next(
    (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None
)
websockets_client = pytest.importorskip("websockets.sync.client")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.integration,
    pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed"),
]

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=1280,800",
]
TYPES = ("scout", "lifter")
BUDGET_S = 90.0  # the WebAssembly viewer needs ~10-25 s on a quiet machine, more on a busy one


class DevTools:
    """A minimal Chrome DevTools Protocol client over the page's websocket."""

    def __init__(self, ws_url: str) -> None:
        self.ws = websockets_client.connect(ws_url, max_size=None, open_timeout=30)
        self.next_id = 0

    def call(self, method: str, **params) -> dict:
        """Send one command and wait for its answer (events in between are skipped)."""
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv(timeout=60))
            if message.get("id") == self.next_id:
                return message.get("result", {})

    def close(self) -> None:
        """Close the websocket."""
        self.ws.close()


def wide_record() -> TrialRecord:
    """Two robots of two types sweeping the whole region: lots of pixels in both type colours."""
    steps = 40
    t = np.arange(steps) * 0.5
    poses = np.zeros((steps, 2, 3))
    poses[:, 0, 0] = np.linspace(0.5, 5.5, steps)
    poses[:, 0, 1] = 1.0
    poses[:, 1, 0] = 3.0
    poses[:, 1, 1] = np.linspace(0.5, 5.5, steps)
    return TrialRecord(
        task="explore",
        kind="explore",
        team_counts=(1, 1),
        robot_types=TYPES,
        trial=0,
        seed=1,
        completed=True,
        completion_s=19.5,
        times=t,
        poses=poses,
        coverage=np.linspace(0, 1, steps),
    )


def colour_pixels(png: bytes, rgb: tuple[int, int, int], tolerance: int = 40) -> int:
    """How many pixels of a PNG are within `tolerance` of `rgb` on every channel."""
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    return int(np.all(np.abs(image - np.array(rgb)) <= tolerance, axis=-1).sum())


def page_socket(port: int, deadline: float) -> str:
    """The websocket address of Chromium's first page, once its DevTools endpoint answers."""
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as answer:
                pages = [t for t in json.load(answer) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        time.sleep(0.2)
    raise AssertionError("Chromium's DevTools endpoint never answered")


def test_web_viewer_renders_the_recording_in_chromium(tmp_path: Path) -> None:
    record = wide_record()
    palette = type_colors(TYPES)
    rrd = save_recording(
        tmp_path / "browser.rrd", lambda rec: trial_blueprint([log_trial(rec, record, "trial", palette)])
    )
    viewer = serve_web([rrd], web_port=free_port(), grpc_port=free_port())
    profile = Path(tempfile.mkdtemp(prefix="capreq-chromium-"))
    debug_port = free_port()
    browser = subprocess.Popen(
        [
            CHROMIUM,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--remote-debugging-port={debug_port}",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + BUDGET_S
    shot_path = tmp_path / "viewer.png"
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        tools = DevTools(page_socket(debug_port, deadline))
        try:
            tools.call("Page.navigate", url=viewer.url)
            counts = {name: 0 for name in TYPES}
            while time.monotonic() < deadline:
                time.sleep(3.0)
                png = base64.b64decode(tools.call("Page.captureScreenshot", format="png")["data"])
                shot_path.write_bytes(png)
                counts = {name: colour_pixels(png, palette[name]) for name in TYPES}
                if min(counts.values()) >= 40:
                    break
        finally:
            tools.close()
    finally:
        browser.terminate()
        browser.wait(timeout=20)
        viewer.stop()
        shutil.rmtree(profile, ignore_errors=True)
    # Both robots' type colours are on screen (the lifter's only on the map): the viewer drew our
    # recording, not its loading screen (which is a dark page with the logo).
    assert min(counts.values()) >= 40, f"viewer did not render the recording: {counts}; see {shot_path}"
