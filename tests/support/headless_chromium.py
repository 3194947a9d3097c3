"""Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``).

A test asks the page what it shows (``evaluate``) until it is done, then takes a screenshot: no virtual-time
budget that a page with an open event stream may never exhaust, no browser left to end on its own. Only the
standard library: messages are JSON, each ended by a NUL byte, Chromium reads fd 3 and writes fd 4.
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import time

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


class BrowserError(RuntimeError):
    """Chromium ended, answered with an error, or did not answer in time."""


class Browser:
    """One headless Chromium with one page; a context manager that always ends the browser."""

    def __init__(self, profile, width=1600, height=900):
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()

        def wire():                      # in the child: the pipe ends at fds 3 and 4, as Chromium expects
            os.dup2(to_chrome_r, 3)
            os.dup2(from_chrome_w, 4)

        self._log = open(os.path.join(profile, "chromium.log"), "w+b")   # a file: a full pipe would block it
        self.process = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", "--remote-debugging-pipe",
             f"--user-data-dir={profile}", f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log,
            preexec_fn=wire, close_fds=False)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buffer = b""
        self._next_id = 0
        self._session = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        try:
            if self.process.poll() is None:
                try:
                    self._send("Browser.close", session=False)
                    self.process.wait(timeout=10)
                except (BrokenPipeError, OSError, subprocess.TimeoutExpired):
                    pass
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.wait()
            self._log.close()
            for fd in (self._to_chrome, self._from_chrome):
                try:
                    os.close(fd)
                except OSError:
                    pass

    # --- the protocol -------------------------------------------------------------------------------------------

    def _send(self, method, params=None, session=True):
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session and self._session:
            message["sessionId"] = self._session
        os.write(self._to_chrome, json.dumps(message).encode() + b"\0")
        return self._next_id

    def call(self, method, params=None, timeout=60.0, session=True):
        """Send one command and wait for its answer (events in between are dropped)."""
        wanted = self._send(method, params, session)
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" not in self._buffer:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BrowserError(f"Chromium gave no answer to {method} in {timeout} s")
                ready, _, _ = select.select([self._from_chrome], [], [], left)
                if ready:
                    chunk = os.read(self._from_chrome, 1 << 20)
                    if not chunk:
                        raise BrowserError(f"Chromium ended during {method}: {self._stderr_tail()}")
                    self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            answer = json.loads(raw)
            if answer.get("id") == wanted:
                if "error" in answer:
                    raise BrowserError(f"{method}: {answer['error']}")
                return answer.get("result", {})

    def _stderr_tail(self):
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        self._log.seek(0)
        return self._log.read()[-500:].decode(errors="replace")

    # --- what a test does -----------------------------------------------------------------------------------------

    def open(self, url):
        """Attach to the browser's page and load ``url`` in it."""
        targets = self.call("Target.getTargets", session=False)["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self._session = self.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True},
                                  session=False)["sessionId"]
        self.call("Page.enable")
        self.call("Page.navigate", {"url": url})

    def evaluate(self, expression):
        """The value of a JavaScript expression in the page (None if it throws)."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        return None if "exceptionDetails" in result else result["result"].get("value")

    def wait_for(self, expression, timeout):
        """Poll ``expression`` until it is truthy; its last value either way."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value or time.monotonic() > deadline:
                return value
            time.sleep(0.1)

    def screenshot(self, path):
        """A PNG of what the page shows now."""
        data = self.call("Page.captureScreenshot", {"format": "png"})["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))
