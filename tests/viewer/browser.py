"""Headless Chromium driven over the DevTools protocol: open a page, wait for a condition, read it, screenshot it.

One browser per test module, talking to it through its remote-debugging port (localhost only), so a test
waits for what it needs (the viewer connected, the canvas drawn) instead of guessing a fixed time. The
flags are those that work on these machines (software WebGL through SwiftShader).
"""

from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from websockets.sync.client import ClientConnection, connect

WINDOW_SIZE_PX = (1280, 800)
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
    "--window-size={},{}".format(*WINDOW_SIZE_PX),
    "--remote-debugging-port=0",
)


def find_chromium() -> str | None:
    """The Chromium executable on PATH (Debian's `chromium`), if any."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """A headless Chromium with one page; use as a context manager (the process is ended on exit)."""

    def __init__(self, executable: str, user_data_dir: Path, timeout_s: float = 30.0) -> None:
        self._timeout_s = timeout_s
        self._next_id = 0
        user_data_dir.mkdir(parents=True, exist_ok=True)
        (user_data_dir / "DevToolsActivePort").unlink(missing_ok=True)  # a reused profile's is stale
        self._process = subprocess.Popen(
            [executable, *CHROMIUM_FLAGS, f"--user-data-dir={user_data_dir}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            port = self._wait_for_port(user_data_dir / "DevToolsActivePort")
            self._socket = connect(self._page_socket_url(port), max_size=None, open_timeout=timeout_s)
            self.call("Page.enable")
            self.call("Runtime.enable")
            width, height = WINDOW_SIZE_PX
            self.call(
                "Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False
            )
        except BaseException:
            self._process.kill()
            self._process.wait()
            raise

    def _wait_for_port(self, file: Path) -> int:
        deadline = time.monotonic() + self._timeout_s
        while time.monotonic() < deadline:
            if file.is_file() and file.read_text().strip():
                return int(file.read_text().split()[0])
            if self._process.poll() is not None:
                raise RuntimeError(f"chromium exited with status {self._process.returncode}")
            time.sleep(0.05)
        raise TimeoutError("chromium did not open its DevTools port")

    def _page_socket_url(self, port: int) -> str:
        deadline = time.monotonic() + self._timeout_s
        while time.monotonic() < deadline:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as response:
                targets = json.load(response)
            pages = [t for t in targets if t.get("type") == "page"]
            if pages:
                return str(pages[0]["webSocketDebuggerUrl"])
            time.sleep(0.05)
        raise TimeoutError("chromium opened no page")

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Send one DevTools command and return its result (events in between are skipped)."""
        self._next_id += 1
        self._socket.send(json.dumps({"id": self._next_id, "method": method, "params": params}))
        socket: ClientConnection = self._socket
        while True:
            message = json.loads(socket.recv(timeout=self._timeout_s))
            if message.get("id") == self._next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return dict(message.get("result", {}))

    def navigate(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout_s: float | None = None) -> None:
        """Poll a JavaScript expression until it is truthy; TimeoutError otherwise."""
        deadline = time.monotonic() + (timeout_s or self._timeout_s)
        while time.monotonic() < deadline:
            if self.evaluate(expression):
                return
            time.sleep(0.2)
        raise TimeoutError(f"page never satisfied: {expression}")

    def text(self) -> str:
        return str(self.evaluate("document.body ? document.body.innerText : ''"))

    def click_text(self, text: str) -> bool:
        """Click (a real mouse press and release) the first button or tab whose text is `text`; whether found."""
        script = (
            "(() => { const el = [...document.querySelectorAll('button, [role=tab]')]"
            f".find(e => e.innerText.trim() === {json.dumps(text)}); if (!el) return null;"
            " const r = el.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()"
        )
        centre = self.evaluate(script)
        if not centre:
            return False
        for event in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=event, x=centre[0], y=centre[1], button="left", clickCount=1)
        return True

    def screenshot(self) -> NDArray[np.uint8]:
        """The page as an (H, W, 3) uint8 array."""
        data = self.call("Page.captureScreenshot", format="png")["data"]
        with Image.open(io.BytesIO(base64.b64decode(data))) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8)

    def close(self) -> None:
        try:
            self._socket.close()
        finally:
            self._process.terminate()
            try:
                self._process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
