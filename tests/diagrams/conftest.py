"""Headless Chromium for the browser tests of the Meshcat pages (the offline replay and the
live viewer).

The browser is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``:
JSON messages separated by NUL on file descriptors 3 and 4, no network, no extra
package), which reports console errors and uncaught exceptions with their level and lets
the tests seek an animation and take a screenshot. Without a Chromium binary (Debian
package ``chromium``; ``.ci/run`` installs it) the browser tests skip, and fail under CI.
"""

import base64
import fcntl
import io
import json
import os
import select
import shutil
import subprocess
import tempfile
import time

import matplotlib.image
import numpy as np
import pytest

WIDTH, HEIGHT = 1024, 768


def chromium_binary() -> str | None:
    for candidate in ("chromium", "chromium-browser", "/usr/bin/chromium"):
        found = shutil.which(candidate)
        if found:
            return found
    return None


def _high_pipe() -> tuple[int, int]:
    """A pipe whose ends are numbered 10 or above (so they never clash with 3 and 4)."""
    ends = []
    for fd in os.pipe():
        ends.append(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10))
        os.close(fd)
    return ends[0], ends[1]


class HeadlessChromium:
    """Minimal DevTools-protocol client over ``--remote-debugging-pipe``."""

    def __init__(self, *, binary: str, width: int = WIDTH, height: int = HEIGHT):
        self._commands_read, self._commands_write = _high_pipe()
        self._replies_read, self._replies_write = _high_pipe()
        self._profile = tempfile.mkdtemp(prefix="meshcat-test-chromium-")
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-extensions",
                 f"--user-data-dir={self._profile}", f"--window-size={width},{height}",
                 "--remote-debugging-pipe", "about:blank"]
        # The browser reads commands on fd 3 and writes replies on fd 4.
        script = f'exec "$0" "$@" 3<&{self._commands_read} 4>&{self._replies_write}'
        self._process = subprocess.Popen(
            ["bash", "-c", script, binary, *flags],
            pass_fds=(self._commands_read, self._replies_write),
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(self._commands_read)
        os.close(self._replies_write)
        self._buffer = b""
        self._last_id = 0
        self._session = None
        self.events = []
        try:
            targets = self.send("Target.getTargets", in_session=False)["targetInfos"]
            page = next(t for t in targets if t["type"] == "page")
            self._session = self.send("Target.attachToTarget",
                                      {"targetId": page["targetId"], "flatten": True},
                                      in_session=False)["sessionId"]
            for domain in ("Runtime", "Log", "Page", "Network"):
                self.send(f"{domain}.enable")
            self.send("Emulation.setDeviceMetricsOverride",
                      {"width": width, "height": height, "deviceScaleFactor": 1,
                       "mobile": False})
        except BaseException:
            self.close()
            raise

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise TimeoutError("no message from chromium in time")
            ready, _, _ = select.select([self._replies_read], [], [], remaining)
            if ready:
                chunk = os.read(self._replies_read, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed its DevTools pipe")
                self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def send(self, method: str, params: dict | None = None, *, in_session: bool = True,
             timeout: float = 30.0) -> dict:
        self._last_id += 1
        message = {"id": self._last_id, "method": method, "params": params or {}}
        if in_session and self._session:
            message["sessionId"] = self._session
        os.write(self._commands_write, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self._last_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def evaluate(self, expression: str, *, await_promise: bool = False):
        result = self.send("Runtime.evaluate", {"expression": expression,
                                                "returnByValue": True,
                                                "awaitPromise": await_promise})
        if "exceptionDetails" in result:
            raise RuntimeError(f"page script failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def navigate(self, url: str):
        self.send("Page.navigate", {"url": url})

    def collect_events(self, seconds: float):
        deadline = time.monotonic() + seconds
        try:
            while True:
                self.events.append(self._read_message(deadline))
        except TimeoutError:
            pass

    def screenshot(self) -> np.ndarray:
        data = self.send("Page.captureScreenshot", {"format": "png"})["data"]
        return matplotlib.image.imread(io.BytesIO(base64.b64decode(data)), format="png")

    def errors(self) -> list[str]:
        """Console errors and assertions, uncaught exceptions, and error log entries."""
        found = []
        for event in self.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.consoleAPICalled" and params["type"] in ("error", "assert"):
                found.append("console." + params["type"] + ": " + " ".join(
                    str(a.get("value", a.get("description", ""))) for a in params["args"]))
            elif method == "Runtime.exceptionThrown":
                details = params["exceptionDetails"]
                found.append("uncaught: " + details.get("exception", {}).get(
                    "description", details.get("text", "")))
            elif method == "Log.entryAdded" and params["entry"]["level"] == "error":
                found.append("log: " + params["entry"]["text"])
        return found

    def requested_urls(self) -> list[str]:
        return [event["params"]["request"]["url"] for event in self.events
                if event.get("method") == "Network.requestWillBeSent"]

    def close(self):
        try:
            self.send("Browser.close", in_session=False, timeout=5.0)
        except Exception:
            pass
        try:
            self._process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        for fd in (self._commands_write, self._replies_read):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self._profile, ignore_errors=True)


@pytest.fixture
def browser():
    binary = chromium_binary()
    if binary is None:
        message = ("no chromium binary on PATH or at /usr/bin/chromium (Debian package "
                   "`chromium`; .ci/run installs it)")
        if os.environ.get("CI"):  # CI installs it: a missing browser is a failure there
            pytest.fail(message)
        pytest.skip(message)
    client = HeadlessChromium(binary=binary)
    yield client
    client.close()
