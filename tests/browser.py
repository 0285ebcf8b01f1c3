"""Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON
messages ending in a NUL byte, the browser reading fd 3 and writing fd 4), so a test needs no port
and no package beyond the standard library.

Screenshots are taken in real time: Rerun's web viewer loads its WebAssembly bundle and draws with
SwiftShader (software WebGL), which takes some 20 s before the first picture on an idle machine;
Chromium's virtual-time screenshots stop at "Loading Application Bundle".
"""
from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import tempfile
import time

CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--no-first-run", "--no-default-browser-check",
                  "--disable-gpu-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                  "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                  "--remote-debugging-pipe")


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Browser:
    """One headless Chromium with one page, its processes at the scheduling priority ``nice``, in a
    session of its own as a browser the user starts is (its own autogroup: ros/process.py);
    ``screenshot()`` returns PNG bytes."""

    def __init__(self, url: str, width: int = 1280, height: int = 800, nice: int = 0):
        executable = chromium()
        if executable is None:
            raise FileNotFoundError("chromium is not installed (scripts/setup.sh installs it)")
        self.profile = tempfile.mkdtemp(prefix="palpation-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()

        # bash (dash takes no fd above 9) hands the pipes over as the browser's fds 3 and 4, then becomes the
        # browser, at ``nice`` (nice(1) warns and runs it at the default priority where it may not).
        command = ["nice", "-n", str(nice), executable, *CHROMIUM_FLAGS, f"--window-size={width},{height}", f"--user-data-dir={self.profile}",
                   "about:blank"]
        self.process = subprocess.Popen(
            ["bash", "-c", f'exec "$@" 3<&{to_browser_r} 4>&{from_browser_w}', "bash", *command],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(to_browser_r, from_browser_w), start_new_session=True)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._next_id = 0
        self._buffer = b""
        target = self.call("Target.createTarget", url=url)["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    def call(self, method: str, session: bool = False, timeout_s: float = 120.0, **params) -> dict:
        """Send one command and wait for its answer (events in between are dropped)."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if session:
            message["sessionId"] = self.session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            while b"\0" not in self._buffer:
                if time.monotonic() > deadline or self.process.poll() is not None:
                    raise TimeoutError(f"chromium did not answer {method} within {timeout_s:.0f} s "
                                       f"(exit code {self.process.poll()})")
                if not select.select([self._from_browser], [], [], 0.5)[0]:
                    continue
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise ConnectionError(f"chromium closed its pipe (exit code {self.process.poll()})")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            answer = json.loads(raw)
            if answer.get("id") == self._next_id:
                if "error" in answer:
                    raise RuntimeError(f"{method}: {answer['error']}")
                return answer["result"]

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", session=True, format="png")["data"])

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout_s=5.0)
        except (TimeoutError, ConnectionError, RuntimeError, OSError):
            pass
        try:
            self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for fd in (self._to_browser, self._from_browser):
            os.close(fd)
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
