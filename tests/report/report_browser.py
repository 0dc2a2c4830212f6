"""A headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``).

No WebDriver, no Python package: only Debian's ``chromium``. The browser reads
NUL-terminated JSON commands on fd 3 and writes replies and events on fd 4.
:class:`Chromium` records every console call, log entry, uncaught exception and
JavaScript dialog (dialogs are dismissed so the page never blocks).

``find_chromium()`` looks at ``$CHROMIUM``, then ``chromium``, ``chromium-browser``,
``google-chrome`` on ``PATH``; it returns ``None`` when there is none.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-extensions", "--disable-default-apps", "--hide-scrollbars", "--mute-audio",
    "--force-device-scale-factor=1", "--remote-debugging-pipe",
]  # fmt: skip


def find_chromium() -> str | None:
    env = os.environ.get("CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


class BrowserError(RuntimeError):
    pass


def _high_fd(fd: int) -> int:
    """Move ``fd`` above 9 so the child's ``3<&`` / ``4>&`` redirections cannot clobber it (bash: dash takes no fd above 9)."""
    new = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return new


class Chromium:
    def __init__(self, executable: str, timeout: float = 30.0, width: int = 1400, height: int = 900):
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="report-chromium-")
        self.log_path = Path(self.profile) / "chromium-stderr.log"
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        to_child_r, from_child_w = _high_fd(to_child_r), _high_fd(from_child_w)
        args = [executable, *FLAGS, f"--user-data-dir={self.profile}", f"--window-size={width},{height}", "about:blank"]
        script = f'exec "$@" 3<&{to_child_r} 4>&{from_child_w} {to_child_r}<&- {from_child_w}>&-'
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen([shutil.which("bash") or "/bin/bash", "-c", script, "bash", *args], pass_fds=(to_child_r, from_child_w),
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log)  # fmt: skip
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._next_id = 0
        self.events: list[dict] = []
        self.session: str | None = None
        self.target: str | None = None
        self.version = self.call("Browser.getVersion", session=None)

    # -- protocol ---------------------------------------------------------------------------

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self._from_child], [], [], max(left, 0))
            if not ready:
                raise BrowserError(f"Chromium did not answer within {self.timeout:g} s (stderr: {self.log_path})")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise BrowserError(f"Chromium closed the pipe (exit {self.proc.poll()}, stderr: {self.log_path})")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def _event(self, msg: dict) -> None:
        self.events.append(msg)
        if msg.get("method") == "Page.javascriptDialogOpening":  # never let a dialog block the page
            self._send("Page.handleJavaScriptDialog", {"accept": False}, msg.get("sessionId"))

    def _send(self, method: str, params: dict | None, session: str | None) -> int:
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        return self._next_id

    def call(self, method: str, params: dict | None = None, session: str | None | bool = True) -> dict:
        sid = self.session if session is True else session
        want = self._send(method, params, sid)
        deadline = time.monotonic() + self.timeout
        while True:
            msg = self._read_message(deadline)
            if msg.get("id") == want:
                if "error" in msg:
                    raise BrowserError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self._event(msg)

    def wait_for(self, method: str, timeout: float | None = None) -> dict:
        deadline = time.monotonic() + (timeout or self.timeout)
        seen = len(self.events)
        for msg in self.events[:seen]:
            if msg.get("method") == method and not msg.get("_consumed"):
                msg["_consumed"] = True
                return msg
        while True:
            msg = self._read_message(deadline)
            if "method" in msg:
                self._event(msg)
                if msg["method"] == method:
                    msg["_consumed"] = True
                    return msg

    def pump(self, seconds: float) -> None:
        """Collect events for a while (late console messages, image loads)."""
        deadline = time.monotonic() + seconds
        try:
            while True:
                msg = self._read_message(deadline)
                if "method" in msg:
                    self._event(msg)
        except BrowserError:
            if self.proc.poll() is not None:
                raise

    # -- page -------------------------------------------------------------------------------

    def open(self, url: str, width: int = 1400, height: int = 900, scripts: bool = True) -> None:
        if self.target:
            self.call("Target.closeTarget", {"targetId": self.target}, session=None)
        self.events.clear()
        target = self.target = self.call("Target.createTarget", {"url": "about:blank"}, session=None)["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True}, session=None)[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable")
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )
        if not scripts:
            self.call("Emulation.setScriptExecutionDisabled", {"value": True})
        self.navigate(url)

    def navigate(self, url: str) -> None:
        for msg in self.events:
            if msg.get("method") == "Page.loadEventFired":
                msg["_consumed"] = True
        result = self.call("Page.navigate", {"url": url})
        if result.get("errorText"):
            raise BrowserError(f"navigation to {url} failed: {result['errorText']}")
        self.wait_for("Page.loadEventFired")

    def evaluate(self, expression: str):
        """Evaluate in the page (works even with page scripts disabled) and return the value."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise BrowserError(f"evaluation failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def mouse_move(self, x: float, y: float) -> None:
        self.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y})

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1})

    def screenshot(
        self,
        path: Path,
        selector: str | None = None,
        full_page: bool = False,
        max_height: int = 16000,
        clip: dict | None = None,
    ) -> Path:
        """PNG of the viewport, of the whole page, of the element ``selector`` matches, or of ``clip`` (CSS px)."""
        params: dict = {"format": "png"}
        if clip:
            params.update(clip=clip, captureBeyondViewport=True)
        elif selector:
            box = self.evaluate(
                f"(() => {{ const r = document.querySelector({json.dumps(selector)}).getBoundingClientRect();"
                " return {x: r.left + scrollX, y: r.top + scrollY, width: r.width, height: r.height}; })()"
            )
            box["height"] = min(box["height"], max_height)
            params.update(clip={**box, "scale": 1}, captureBeyondViewport=True)
        elif full_page:
            size = self.call("Page.getLayoutMetrics")["cssContentSize"]
            params.update(clip={"x": 0, "y": 0, "width": size["width"], "height": min(size["height"], max_height),
                                "scale": 1}, captureBeyondViewport=True)  # fmt: skip
        data = self.call("Page.captureScreenshot", params)["data"]
        path = Path(path)
        path.write_bytes(base64.b64decode(data))
        return path

    # -- what happened ----------------------------------------------------------------------

    def console_messages(self) -> list[str]:
        """Every console call, log entry and uncaught exception seen so far, as text."""
        out = []
        for msg in self.events:
            method, p = msg.get("method"), msg.get("params", {})
            if method == "Runtime.consoleAPICalled":
                out.append(
                    f"console.{p.get('type')}: "
                    + " ".join(str(a.get("value", a.get("description"))) for a in p.get("args", []))
                )
            elif method == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append(f"exception: {d.get('text')} {d.get('exception', {}).get('description', '')}")
            elif method == "Log.entryAdded":
                e = p.get("entry", {})
                out.append(f"log.{e.get('level')} ({e.get('source')}): {e.get('text')} {e.get('url', '')}")
        return out

    def dialogs(self) -> list[str]:
        return [
            m["params"].get("message", "") for m in self.events if m.get("method") == "Page.javascriptDialogOpening"
        ]

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                self.call("Browser.close", session=None)
        except (BrowserError, OSError):
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)
