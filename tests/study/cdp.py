"""A headless Chromium driven over the DevTools protocol (for the pages' tests and docs).

``Browser(url)`` starts Chromium on a page; :meth:`Browser.evaluate` runs JavaScript in it
and :meth:`Browser.screenshot` captures what it shows. The protocol's WebSocket is
tornado's client (tornado comes with the viz extra).
"""

from __future__ import annotations

import base64
import json
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from tornado import ioloop, websocket

from pinfollow.viz.snapshot import CHROMIUM_FLAGS, find_chromium


class Browser:
    """A headless Chromium showing ``url`` (a window of ``size`` pixels)."""

    def __init__(self, url: str, size: tuple[int, int] = (960, 600), timeout: float = 30.0):
        exe = find_chromium()
        if exe is None:
            raise RuntimeError("no Chromium")
        self._profile = tempfile.TemporaryDirectory(prefix="pinfollow-cdp-")
        flags = [f for f in CHROMIUM_FLAGS if f != "--headless"]
        self.proc = subprocess.Popen(
            [exe, "--headless=new", *flags, f"--user-data-dir={self._profile.name}",
             f"--window-size={size[0]},{size[1]}", "--remote-debugging-port=0",
             "--autoplay-policy=no-user-gesture-required", url],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
        port_file = Path(self._profile.name) / "DevToolsActivePort"
        end = time.monotonic() + timeout
        while not port_file.is_file() or len(port_file.read_text().split()) < 2:
            if time.monotonic() > end or self.proc.poll() is not None:
                self.close()
                raise RuntimeError("Chromium did not open its DevTools port")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        self.loop = ioloop.IOLoop()
        self._id = 0
        target = self._page_target(port, timeout)
        self.ws = self.loop.run_sync(lambda: websocket.websocket_connect(target), timeout=timeout)

    def _page_target(self, port: int, timeout: float) -> str:
        import http.client

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            conn.request("GET", "/json/list")
            pages = [t for t in json.loads(conn.getresponse().read()) if t["type"] == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
            time.sleep(0.1)
        raise RuntimeError("Chromium shows no page")

    def call(self, method: str, timeout: float = 30.0, **params: Any) -> dict:
        """One DevTools command; returns its result."""
        self._id += 1
        want = self._id

        async def exchange() -> dict:
            await self.ws.write_message(
                json.dumps({"id": want, "method": method, "params": params})
            )
            while True:
                msg = await self.ws.read_message()
                if msg is None:
                    raise RuntimeError("the DevTools connection closed")
                reply = json.loads(msg)
                if reply.get("id") == want:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]

        return self.loop.run_sync(exchange, timeout=timeout)

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (JSON-able)."""
        got = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return got["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        """What the page shows, as a PNG."""
        data = self.call("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def navigate(self, url: str) -> None:
        """Load another page in the tab (or the same one again)."""
        self.call("Page.navigate", url=url)

    def close(self) -> None:
        """Quit the browser and everything it started."""
        try:
            self.ws.close()
        except Exception:  # noqa: BLE001 (never opened)
            pass
        if self.proc.poll() is None:
            import os

            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)
        self._profile.cleanup()
