# Drives `smoe view`'s page in a real browser, with Python's standard library only:
#   Viewer    `smoe view` in its own process group on a free port, stopped by Ctrl-C (SIGINT);
#   Chromium  headless Chromium driven over the DevTools protocol on a pipe
#             (--remote-debugging-pipe: the browser reads JSON commands from its fd 3 and writes
#             replies and events to its fd 4, each message ended by a NUL byte), so no WebSocket
#             client is needed; real input events (Input.dispatchMouseEvent), screenshots, the
#             page's errors;
#   read_png  a minimal PNG reader for the screenshots (8-bit RGB or RGBA, not interlaced: what
#             Page.captureScreenshot writes).
# Used by tests/view/browser_test.py and scripts/viewer-screenshot.py.
import base64
import json
import os
import re
import select
import shutil
import signal
import struct
import subprocess
import tempfile
import time
import zlib


class DriverError(RuntimeError):
    """The browser or the server did not do what was asked in time."""


class Viewer:
    """`smoe view ARGS --port 0`, its output in log_path; url is the page's address once it listens."""

    def __init__(self, smoe, args, log_path, timeout=60):
        self.log_path = log_path
        with open(log_path, "wb") as log:
            self.proc = subprocess.Popen([smoe, "view"] + list(args) + ["--port", "0"], stdout=log,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and self.proc.poll() is None:
                m = re.search(r"http://127\.0\.0\.1:(\d+)/", self.log())
                if m:
                    self.url = "http://127.0.0.1:%s/" % m.group(1)
                    return
                time.sleep(0.1)
            raise DriverError("smoe view did not start: " + self.log()[-2000:])
        except BaseException:  # also a deadline or SIGTERM while waiting: no server left behind
            self.close()
            raise

    def log(self):
        with open(self.log_path, errors="replace") as f:
            return f.read()

    def close(self):
        """Ctrl-C as a user would stop it, SIGKILL if it is still there after 10 s; its exit status."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Chromium:
    """One headless browser with one page (a tab) attached; close() ends it on every path."""

    def __init__(self, binary, width=1000, height=640, log_path=os.devnull):
        self.profile = tempfile.mkdtemp(prefix="smoe-chromium-")
        self.events = []  # every event seen, in order: (method, params)
        self._next_id = 0
        self._buf = b""
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()

        def fds_3_and_4():  # in the child, before exec: its ends of the pipes become fds 3 and 4
            r, w = os.dup(to_browser_r), os.dup(from_browser_w)
            os.dup2(r, 3)
            os.dup2(w, 4)

        args = [binary, "--headless", "--remote-debugging-pipe", "--user-data-dir=" + self.profile,
                "--no-first-run", "--no-default-browser-check", "--disable-gpu", "--disable-dev-shm-usage",
                "--disable-extensions", "--disable-background-networking", "--hide-scrollbars", "--mute-audio",
                "--window-size=%d,%d" % (width, height), "about:blank"]
        if os.geteuid() == 0:
            args.insert(1, "--no-sandbox")  # Chromium's sandbox refuses to run as root
        self._log = open(log_path, "wb")
        # Its own process group, so that close() can end the renderer and GPU processes too.
        self.proc = subprocess.Popen(args, pass_fds=(3, 4), preexec_fn=fds_3_and_4, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        os.close(to_browser_r)
        os.close(from_browser_w)
        try:
            target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
            self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            self.width, self.height = width, height
            for domain in ("Page", "Runtime", "Log"):  # their events: load, exceptions, console, errors
                self.page(domain + ".enable")
            self.page("Emulation.setDeviceMetricsOverride",
                      {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
        except BaseException:
            self.close()
            raise

    def call(self, method, params=None, session=None, timeout=30):
        """Sends one command and returns its result; events that arrive meanwhile are kept."""
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_browser, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline)
            if m is None:
                raise DriverError("%s: no reply within %g s" % (method, timeout))
            if m.get("id") == self._next_id:
                if "error" in m:
                    raise DriverError("%s: %s" % (method, m["error"].get("message")))
                return m.get("result", {})

    def page(self, method, params=None, timeout=30):
        """A command to the attached page."""
        return self.call(method, params, self.session, timeout)

    def navigate(self, url, timeout=30):
        """Loads url and returns once its load event fired."""
        seen = len(self.events)
        r = self.page("Page.navigate", {"url": url})
        if r.get("errorText"):
            raise DriverError("loading %s: %s" % (url, r["errorText"]))
        deadline = time.monotonic() + timeout
        while not any(m == "Page.loadEventFired" for m, _ in self.events[seen:]):
            if self._read(deadline) is None:
                raise DriverError("loading %s: no load event within %g s" % (url, timeout))

    def evaluate(self, expression, timeout=30):
        """The value of a JavaScript expression in the page (JSON-serialisable values)."""
        r = self.page("Runtime.evaluate", {"expression": expression, "returnByValue": True}, timeout)
        if "exceptionDetails" in r:
            raise DriverError("evaluating %s: %s" % (expression, r["exceptionDetails"].get("text")))
        return r["result"].get("value")

    def wait_for(self, expression, timeout, what):
        """Polls a JavaScript expression until it is truthy; returns its value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            v = self.evaluate(expression)
            if v:
                return v
            self.pump(0.05)
        raise DriverError("timed out after %g s waiting for %s" % (timeout, what))

    def pump(self, seconds):
        """Collects events for a while."""
        deadline = time.monotonic() + seconds
        while self._read(deadline) is not None:
            pass

    def screenshot(self, clip=None):
        """A PNG of the page (or of clip = {x, y, width, height} in CSS pixels), as bytes."""
        params = {"format": "png"}
        if clip:
            params["clip"] = dict(clip, scale=1)
        return base64.b64decode(self.page("Page.captureScreenshot", params)["data"])

    def drag(self, x0, y0, x1, y1, steps=8, pause=0.03):
        """A left-button drag by real input events: press at (x0, y0), moves, release at (x1, y1)."""
        mouse = lambda kind, x, y, **kw: self.page("Input.dispatchMouseEvent",
                                                  dict({"type": kind, "x": x, "y": y}, **kw))
        mouse("mouseMoved", x0, y0)
        mouse("mousePressed", x0, y0, button="left", buttons=1, clickCount=1)
        for i in range(1, steps + 1):
            mouse("mouseMoved", x0 + (x1 - x0) * i / steps, y0 + (y1 - y0) * i / steps, button="left", buttons=1)
            self.pump(pause)
        mouse("mouseReleased", x1, y1, button="left", buttons=0, clickCount=1)

    def errors(self):
        """What the page reported as errors: uncaught exceptions, console.error, error log entries."""
        out = []
        for method, p in self.events:
            if method == "Runtime.exceptionThrown":
                d = p["exceptionDetails"]
                out.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console.%s: %s" % (p["type"], " ".join(str(a.get("value", a.get("description")))
                                                                  for a in p.get("args", []))))
            elif method == "Log.entryAdded" and p["entry"].get("level") == "error":
                out.append("log: %s (%s)" % (p["entry"].get("text"), p["entry"].get("url", "")))
        return out

    def close(self):
        """Ends the browser (Browser.close, then SIGKILL to its group if it lingers) and removes its profile."""
        if self.proc.poll() is None:
            try:
                self._next_id += 1
                os.write(self._to_browser, json.dumps({"id": self._next_id, "method": "Browser.close"}).encode() + b"\0")
                self.proc.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # renderer and GPU processes too
        except ProcessLookupError:
            pass
        self.proc.wait()
        for fd in (self._to_browser, self._from_browser):
            try:
                os.close(fd)
            except OSError:
                pass
        self._log.close()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _read(self, deadline):
        """The next message, or None at the deadline; events are appended to self.events."""
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_browser], [], [], left)[0]:
                return None
            data = os.read(self._from_browser, 1 << 20)
            if not data:
                raise DriverError("the browser closed its pipe (exit status %s)" % self.proc.poll())
            self._buf += data
        raw, _, self._buf = self._buf.partition(b"\0")
        m = json.loads(raw)
        if "method" in m:
            self.events.append((m["method"], m.get("params", {})))
        return m


def read_png(data):
    """(width, height, channels, pixels as bytes, row-major) of an 8-bit RGB or RGBA PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, width = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in (2, 6) or interlace:
                raise ValueError("PNG of depth %d, colour type %d, interlace %d: not read" % (depth, colour, interlace))
            ch = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    raw, stride = zlib.decompress(idat), width * ch
    out, prev = bytearray(), bytearray(stride)
    for y in range(height):
        f, row = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):  # the five PNG filters, undone in place
            a = row[i - ch] if i >= ch else 0
            b, c = prev[i], (prev[i - ch] if i >= ch else 0)
            if f == 1:
                row[i] = (row[i] + a) & 255
            elif f == 2:
                row[i] = (row[i] + b) & 255
            elif f == 3:
                row[i] = (row[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                row[i] = (row[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out += row
        prev = row
    return width, height, ch, bytes(out)
