"""A small client of the Chrome DevTools Protocol, to drive Debian's headless Chromium from the dashboard's
browser test (test_dashboard_browser.py) and latency measurement (dashboard_measure.py), and the pixel statistics of
its screenshots.

Chromium is started with a fresh --user-data-dir and --remote-debugging-port=0; the port it chose is read from
the DevToolsActivePort file it writes there. Commands go over one WebSocket (websocket-client) to the page
target. Everything is loopback; the browser is stopped by its PID.
"""

import base64
import io
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import time
import urllib.request

import numpy as np
import websocket  # websocket-client, tests/python/requirements.txt

# What the machine probe found Chromium needs as root in a container, plus a fresh profile each time.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars"]


def chromium_binary():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """Headless Chromium with one page, driven over CDP."""

    def __init__(self, width=1440, height=1000):
        binary = chromium_binary()
        if binary is None:
            raise RuntimeError("chromium is not installed (scripts/setup.sh installs Debian's chromium)")
        self.profile = tempfile.mkdtemp(prefix="vsj-chromium-")
        self.proc = subprocess.Popen(
            [binary, *FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
             "--remote-debugging-address=127.0.0.1", f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            port = self._devtools_port(timeout=30)
            page = self._page_target(port, timeout=10)
            self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=30,
                                                  suppress_origin=True)
        except Exception:
            self.close()
            raise
        self.next_id = 0
        self.send("Page.enable")
        self.send("Runtime.enable")
        self.width, self.height = width, height
        self.resize(width, height)

    def resize(self, width, height):
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})

    def _devtools_port(self, timeout):
        marker = pathlib.Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited ({self.proc.returncode}): {self.proc.stderr.read().decode()[-2000:]}")
            if marker.exists():
                lines = marker.read_text().split()
                if lines:
                    return int(lines[0])
            time.sleep(0.05)
        raise RuntimeError("chromium did not open its DevTools port")

    @staticmethod
    def _page_target(port, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            if pages:
                return pages[0]
            time.sleep(0.05)
        raise RuntimeError("chromium has no page target")

    def send(self, method, params=None, timeout=30):
        """Sends a command and returns its result (events in between are skipped)."""
        self.next_id += 1
        mine = self.next_id
        self.ws.send(json.dumps({"id": mine, "method": method, "params": params or {}}))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.ws.settimeout(max(0.1, deadline - time.monotonic()))
            message = json.loads(self.ws.recv())
            if message.get("id") == mine:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
        raise TimeoutError(method)

    def navigate(self, url):
        self.send("Page.navigate", {"url": url})

    def evaluate(self, expression):
        """The value of a JS expression (JSON-serialisable), evaluated in the page."""
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:80]}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression, timeout, what=None):
        """Waits until a JS expression is truthy; returns its value."""
        deadline = time.monotonic() + timeout
        last = None
        while time.monotonic() < deadline:
            try:
                last = self.evaluate(expression)
            except RuntimeError as e:
                last = e
            if last and not isinstance(last, Exception):
                return last
            time.sleep(0.05)
        raise AssertionError(f"{what or expression}: still {last!r} after {timeout} s")

    def screenshot(self, path):
        """A PNG of the whole page (the viewport grown to the page's height for the shot), saved to `path`."""
        height = int(self.evaluate("Math.ceil(document.documentElement.scrollHeight)"))
        self.resize(self.width, max(self.height, height))
        try:
            self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            data = self.send("Page.captureScreenshot", {"format": "png"})["data"]
        finally:
            self.resize(self.width, self.height)
        png = base64.b64decode(data)
        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(path).write_bytes(png)
        return png

    def close(self):
        try:
            if getattr(self, "ws", None):
                self.ws.close()
        except Exception:
            pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if self.proc.stderr:
            self.proc.stderr.close()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_png(png):
    """The pixels of a PNG as an HxWxC uint8 array (Pillow)."""
    from PIL import Image
    with Image.open(io.BytesIO(png)) as image:
        return np.asarray(image.convert("RGB"))


def pixel_stats(pixels, box):
    """Statistics of the region box = (x, y, w, h) in CSS pixels (device scale 1): the share of pixels that differ
    from the region's most common colour, the number of distinct colours, and the standard deviation."""
    x, y, w, h = (int(round(v)) for v in box)
    region = pixels[y:y + h, x:x + w, :3].reshape(-1, 3)
    keys = (region[:, 0].astype(np.int64) << 16) | (region[:, 1].astype(np.int64) << 8) | region[:, 2]
    values, counts = np.unique(keys, return_counts=True)
    return {"pixels": int(len(keys)), "non_background": float(1 - counts.max() / len(keys)),
            "colours": int(len(values)), "std": float(region.std())}


def env_flag(name):
    return os.environ.get(name, "") not in ("", "0")
