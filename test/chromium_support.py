"""
Headless Chromium driven over the DevTools protocol on a pipe (no websocket, no extra package).

Chromium started with ``--remote-debugging-pipe`` reads NUL-terminated JSON commands on fd 3 and
writes replies and events on fd 4. ``open_page`` loads a file, records every console message,
exception, log entry and network request, and can evaluate script and take screenshots.
"""

from __future__ import annotations

import base64
import json
import os
from pathlib import Path
import select
import shutil
import subprocess
import time
from typing import Any

#: Flags for a quiet, offline, reproducible headless run.
CHROMIUM_FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                  '--no-first-run', '--disable-background-networking',
                  '--disable-component-update', '--disable-sync', '--hide-scrollbars',
                  '--mute-audio', '--no-default-browser-check', '--remote-debugging-pipe')
CANDIDATES = ('chromium', 'chromium-browser', 'google-chrome', 'google-chrome-stable')


def find_chromium() -> str | None:
    """Path of an installed Chromium (or Chrome), or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


class DevToolsError(RuntimeError):
    """The browser answered a command with an error, or did not answer in time."""


class Browser:
    """One headless Chromium process and one page in it."""

    def __init__(self, executable: str, profile_dir: Path, timeout_s: float = 60.0) -> None:
        """Start the browser with a fresh profile and attach to a new blank page."""
        self.timeout_s = timeout_s
        to_child_read, self._write_fd = os.pipe()
        self._read_fd, from_child_write = os.pipe()

        def wire_pipes() -> None:    # runs in the child before exec
            os.dup2(to_child_read, 3)
            os.dup2(from_child_write, 4)

        self.process = subprocess.Popen(
            [executable, *CHROMIUM_FLAGS, f'--user-data-dir={profile_dir}', 'about:blank'],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(3, 4), preexec_fn=wire_pipes)
        os.close(to_child_read)
        os.close(from_child_write)
        self._buffer = b''
        self._next_id = 0
        self.events: list[dict[str, Any]] = []
        self.session = ''
        target = self.command('Target.createTarget', {'url': 'about:blank'})['targetId']
        self.session = self.command('Target.attachToTarget',
                                    {'targetId': target, 'flatten': True},
                                    browser_level=True)['sessionId']
        for domain in ('Page', 'Runtime', 'Log', 'Network'):
            self.command(f'{domain}.enable')

    def command(self, method: str, params: dict | None = None,
                browser_level: bool = False) -> dict[str, Any]:
        """Send one command and wait (with the deadline) for its reply; events are kept."""
        self._next_id += 1
        message: dict[str, Any] = {'id': self._next_id, 'method': method,
                                   'params': params or {}}
        if self.session and not browser_level:
            message['sessionId'] = self.session
        os.write(self._write_fd, json.dumps(message).encode() + b'\0')
        deadline = time.monotonic() + self.timeout_s
        while True:
            reply = self._read_message(deadline)
            if reply.get('id') == self._next_id:
                if 'error' in reply:
                    raise DevToolsError(f'{method}: {reply["error"]}')
                return reply.get('result', {})
            if 'method' in reply:
                self.events.append(reply)

    def wait_for_event(self, method: str) -> dict[str, Any]:
        """Wait (with the deadline) for an event, looking first at the ones already received."""
        for event in self.events:
            if event['method'] == method:
                return event
        deadline = time.monotonic() + self.timeout_s
        while True:
            message = self._read_message(deadline)
            if 'method' in message:
                self.events.append(message)
                if message['method'] == method:
                    return message

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b'\0' not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise DevToolsError(f'no DevTools message within {self.timeout_s:g} s')
            ready, _, _ = select.select([self._read_fd], [], [], remaining)
            if ready:
                chunk = os.read(self._read_fd, 1 << 20)
                if not chunk:
                    raise DevToolsError('the browser closed its DevTools pipe')
                self._buffer += chunk
        text, self._buffer = self._buffer.split(b'\0', 1)
        return json.loads(text)

    def load(self, path: Path, width: int, height: int) -> None:
        """Set the viewport and load a local file; wait for its load event."""
        self.command('Emulation.setDeviceMetricsOverride',
                     {'width': width, 'height': height, 'deviceScaleFactor': 1,
                      'mobile': False})
        self.events.clear()
        self.command('Page.navigate', {'url': path.resolve().as_uri()})
        self.wait_for_event('Page.loadEventFired')

    def evaluate(self, expression: str) -> Any:
        """Value of a script expression in the page (JSON-serialisable)."""
        reply = self.command('Runtime.evaluate', {'expression': expression,
                                                  'returnByValue': True})
        if 'exceptionDetails' in reply:
            raise DevToolsError(f'script failed: {reply["exceptionDetails"]}')
        return reply['result'].get('value')

    def screenshot(self, path: Path, full_page: bool = False) -> Path:
        """Write a PNG of the viewport (or of the whole page)."""
        params: dict[str, Any] = {'format': 'png'}
        if full_page:
            size = self.command('Page.getLayoutMetrics')['cssContentSize']
            params.update(captureBeyondViewport=True,
                          clip={'x': 0, 'y': 0, 'width': size['width'],
                                'height': size['height'], 'scale': 1})
        data = self.command('Page.captureScreenshot', params)['data']
        path.write_bytes(base64.b64decode(data))
        return path

    def messages(self) -> list[str]:
        """Console calls, uncaught exceptions and log entries since the last load."""
        out = []
        for event in self.events:
            method, params = event['method'], event.get('params', {})
            if method == 'Runtime.consoleAPICalled':
                out.append(f'console.{params.get("type")}: {params.get("args")}')
            elif method == 'Runtime.exceptionThrown':
                out.append(f'exception: {params.get("exceptionDetails")}')
            elif method == 'Log.entryAdded':
                entry = params.get('entry', {})
                out.append(f'log {entry.get("level")}: {entry.get("text")} '
                           f'({entry.get("url", "")})')
        return out

    def requests(self) -> list[str]:
        """Return the URL of every request the page made since the last load."""
        return [event['params']['request']['url'] for event in self.events
                if event['method'] == 'Network.requestWillBeSent']

    def close(self) -> None:
        """Close the browser (SIGKILL if it does not exit within the deadline)."""
        try:
            self.command('Browser.close', browser_level=True)
        except (DevToolsError, OSError):
            pass
        try:
            self.process.wait(self.timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(self.timeout_s)
        for fd in (self._read_fd, self._write_fd):
            try:
                os.close(fd)
            except OSError:
                pass
