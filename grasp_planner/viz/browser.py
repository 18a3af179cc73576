"""Open a page in headless Chromium through the DevTools protocol (tests, docs/make_figures.py).

``render(url)`` starts ``chromium --headless --remote-debugging-port=0`` with a fresh
profile, navigates to ``url``, waits until ``ready`` (a JavaScript expression) is true,
and returns the screenshot (PNG bytes) plus every console error and uncaught exception
the page produced. Uses the ``websockets`` client; nothing is downloaded.
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-debugging-port=0"]


#: true once plotly has drawn its figure (the plot div has data and a WebGL canvas exists)
PLOTLY_READY = ("(() => { const p = document.querySelector('.js-plotly-plot');"
                " return p && p._fullData && p._fullData.length > 0"
                " && document.querySelectorAll('canvas').length > 0; })()")


def chromium() -> str | None:
    """The Chromium executable, or None."""
    for name in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


class _Session:
    def __init__(self, ws):
        self.ws, self.next_id, self.errors = ws, 0, []
        self.loaded = False

    def _note(self, msg: dict) -> None:
        method, params = msg.get("method"), msg.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            args = params.get("args", [])
            self.errors.append("console.error: " + " ".join(
                str(a.get("value", a.get("description", ""))) for a in args))
        elif method == "Runtime.exceptionThrown":
            d = params.get("exceptionDetails", {})
            self.errors.append("exception: " + str(d.get("exception", {}).get("description")
                                                   or d.get("text")))
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            self.errors.append("log: " + params["entry"].get("text", ""))
        elif method == "Page.loadEventFired":
            self.loaded = True

    def call(self, method: str, timeout: float = 30.0, **params) -> dict:
        self.next_id += 1
        ident = self.next_id
        self.ws.send(json.dumps({"id": ident, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
            if msg.get("id") == ident:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._note(msg)

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._note(json.loads(self.ws.recv(timeout=left)))
            except TimeoutError:
                return


def render(url: str, ready: str = "true", width: int = 1400, height: int = 900,
           timeout: float = 60.0) -> tuple[bytes, list[str]]:
    """(screenshot PNG, errors) of ``url`` once the JavaScript ``ready`` is truthy."""
    from websockets.sync.client import connect

    exe = chromium()
    if exe is None:
        raise RuntimeError("no chromium")
    profile = Path(tempfile.mkdtemp(prefix="chromium-"))
    proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile}",
                             f"--window-size={width},{height}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while not (port_file.exists() and len(port_file.read_text().split()) >= 2):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.1)
        port = port_file.read_text().split()[0]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        with connect(pages[0]["webSocketDebuggerUrl"], max_size=None,
                     open_timeout=timeout) as ws:
            s = _Session(ws)
            for domain in ("Runtime", "Log", "Page"):
                s.call(f"{domain}.enable")
            s.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                   deviceScaleFactor=1, mobile=False)
            s.call("Page.navigate", url=url)
            while not s.loaded and time.monotonic() < deadline:
                s.pump(0.2)
            while time.monotonic() < deadline:
                got = s.call("Runtime.evaluate", expression=f"Boolean({ready})",
                             returnByValue=True)
                if got.get("result", {}).get("value"):
                    break
                s.pump(0.2)
            else:
                raise RuntimeError(f"page not ready after {timeout} s: {ready}")
            s.pump(1.0)  # let WebGL draw the first frames
            shot = s.call("Page.captureScreenshot", format="png")
            return base64.b64decode(shot["data"]), s.errors
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)
