"""Headless Debian ``chromium`` for tests, driven over the Chrome DevTools protocol (CDP).

One browser process per test module: navigate, evaluate JavaScript, wait for a
condition, take a screenshot, collect console errors and network requests.
Debian's ``chromium`` (``.ci/run`` installs it when missing; a test that needs it
fails, never skips, without it), a fresh profile, no network but loopback
(``--host-resolver-rules`` maps every other host to nothing, so a page that
reaches for a CDN fails loudly), no first-run, sync, component update or
background traffic, and a CDP session over ``websocket-client``.
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import websocket

from tests.live_server import http_get

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--disable-default-apps", "--mute-audio",
         "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
         "--window-size=1000,1200", "--remote-debugging-port=0", "--remote-allow-origins=*"]


class CDPError(RuntimeError):
    """A CDP command failed, or the browser did not answer in time."""


class Chromium:
    """One headless chromium process and a CDP session on its first page.

    ``events`` collects every CDP event received (console calls, exceptions, log
    entries, network requests), in order.
    """

    def __init__(self, executable: str = CHROMIUM, timeout: float = 30.0):
        if not Path(executable).exists():
            raise AssertionError(f"{executable} is missing: apt-get install -y chromium "
                                 "(.ci/run does)")
        self.profile = Path(tempfile.mkdtemp(prefix="rc-chromium-"))
        self.proc = subprocess.Popen(
            [executable, *FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.events: list[dict[str, Any]] = []
        self._id = 0
        try:
            port = self._devtools_port(timeout)
            deadline = time.monotonic() + timeout
            while True:
                pages = [p for p in http_get(f"http://127.0.0.1:{port}/json/list").json()
                         if p.get("type") == "page"]
                if pages or time.monotonic() > deadline:
                    break
                time.sleep(0.1)
            if not pages:
                raise CDPError("chromium opened no page")
            self.ws = websocket.create_connection(pages[0]["webSocketDebuggerUrl"],
                                                  timeout=timeout, suppress_origin=True)
        except BaseException:
            self.close()
            raise

    def _devtools_port(self, timeout: float) -> int:
        path = self.profile / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise CDPError(f"chromium exited ({self.proc.returncode}): "
                               f"{self.proc.stderr.read().decode(errors='replace')[-2000:]}")
            if path.is_file() and path.read_text().strip():
                return int(path.read_text().split()[0])
            time.sleep(0.05)
        raise CDPError("chromium did not open its DevTools port")

    def send(self, method: str, timeout: float = 30.0, **params) -> dict[str, Any]:
        """Send a command and wait for its result (events that arrive meanwhile are kept)."""
        self._id += 1
        mid = self._id
        self.ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.ws.settimeout(max(0.01, deadline - time.monotonic()))
            msg = json.loads(self.ws.recv())
            if msg.get("id") == mid:
                if "error" in msg:
                    raise CDPError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)
        raise CDPError(f"{method}: no answer in {timeout} s")

    def evaluate(self, expression: str, timeout: float = 30.0) -> Any:
        """Evaluate JavaScript in the page (promises awaited) and return its JSON value."""
        r = self.send("Runtime.evaluate", timeout=timeout, expression=expression,
                      awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in r:
            raise CDPError(f"{expression!r} threw: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.1)
        raise CDPError(f"{expression!r} still false after {timeout} s")

    def watch(self) -> None:
        """Record console calls, exceptions, log entries and network requests in ``events``."""
        for domain in ("Runtime", "Log", "Network", "Page"):
            self.send(f"{domain}.enable")

    def open(self, url: str, ready: str, timeout: float = 60.0) -> Any:
        """Navigate to ``url`` and wait until the JavaScript ``ready`` is truthy; its value.

        While the new page loads, ``ready`` throwing (no ``document.body`` yet) counts as false.
        """
        self.send("Page.navigate", url=url)
        return self.wait_for(f"(() => {{ try {{ return ({ready}); }} catch (e) {{ return false; }} }})()",
                             timeout=timeout)

    def dom(self) -> str:
        """The current DOM, as HTML."""
        return self.evaluate("document.documentElement.outerHTML")

    def screenshot(self, path: Path) -> Path:
        data = self.send("Page.captureScreenshot", format="png", captureBeyondViewport=True)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data["data"]))
        return path

    def console_errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        out = []
        for e in self.events:
            m, p = e["method"], e.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console: " + " ".join(str(a.get("value", a.get("description")))
                                                  for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                out.append(f"exception: {p['exceptionDetails']}")
            elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
                out.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}")
        return out

    def requested_urls(self) -> list[str]:
        return [e["params"]["request"]["url"] for e in self.events
                if e["method"] == "Network.requestWillBeSent"]

    def close(self) -> None:
        ws = getattr(self, "ws", None)
        if ws is not None:
            try:
                ws.close()
            except (OSError, websocket.WebSocketException):
                self.events.append({"method": "close-failed", "params": {}})
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.profile, ignore_errors=True)
