"""A screenshot of a saved dashboard in Rerun's web viewer, in headless Chromium.

    uv run --with websocket-client python tools/dashboard_screenshot.py RUN.rrd OUT.png [WAIT_S]

Needs Debian's ``chromium`` (``apt-get install chromium``). Serves ``RUN.rrd`` with the
viewer bundled in ``rerun-sdk`` (ports 9090 and 9876), opens it in Chromium with software
WebGL, waits ``WAIT_S`` seconds (default 120: the software rasteriser loads a recording slowly,
and the viewer follows its end) and captures the page through the DevTools protocol.
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import websocket  # websocket-client, for this tool only

VIEWER_URL = "http://127.0.0.1:9090?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9876%2Fproxy"
DEVTOOLS = "http://127.0.0.1:9222/json"


def _page_socket(timeout_s: float = 20.0) -> str:
    """The DevTools websocket of Chromium's page."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            tabs = json.load(urllib.request.urlopen(DEVTOOLS))
            return next(t for t in tabs if t["type"] == "page")["webSocketDebuggerUrl"]
        except (OSError, StopIteration):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def _capture(ws_url: str) -> bytes:
    ws = websocket.create_connection(ws_url)
    ws.send(json.dumps({"id": 1, "method": "Page.captureScreenshot", "params": {"format": "png"}}))
    while True:
        reply = json.loads(ws.recv())
        if reply.get("id") == 1:
            return base64.b64decode(reply["result"]["data"])


def main(rrd: Path, out: Path, wait_s: float) -> None:
    rerun = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    viewer = subprocess.Popen(
        [rerun, str(rrd), "--web-viewer", "--web-viewer-port", "9090"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    profile = tempfile.mkdtemp(prefix="teleteach-chromium-")
    browser = None
    try:
        time.sleep(3.0)  # the viewer's servers come up
        browser = subprocess.Popen(
            [
                "chromium",
                "--headless=new",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--window-size=1920,1080",
                "--remote-debugging-port=9222",
                "--remote-allow-origins=*",
                f"--user-data-dir={profile}",
                VIEWER_URL,
            ],  # fmt: skip
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        ws_url = _page_socket()
        time.sleep(wait_s)
        out.write_bytes(_capture(ws_url))
    finally:
        for proc in (browser, viewer):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) == 4 else 120.0)
