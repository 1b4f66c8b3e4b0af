"""A small Chrome DevTools protocol client on the standard library only (tests/view/).

    with cdp.Browser() as browser:              # headless Chromium in a temporary profile
        page = browser.new_page()               # a tab, attached with flatten=true
        page.navigate("http://127.0.0.1:8000/")
        page.wait_for("document.readyState == 'complete'", timeout=10)
        value = page.evaluate("1 + 1")          # returnByValue; await_promise=True awaits
        page.drag(10, 10, 100, 50, steps=8)     # Input.dispatchMouseEvent, left button
        page.screenshot("shot.png")

The WebSocket client (RFC 6455, client side) is `WebSocket`; `handshake()` is its HTTP upgrade
alone, for tests that want to see a refused handshake's status. Every wait has a timeout and
raises `CDPTimeout` naming what it waited for.
"""

import base64
import hashlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import tempfile
import threading
import time
import urllib.parse
import urllib.request

WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"


class CDPError(Exception):
    """A command answered with an error, a script that threw, or a dead connection."""


class CDPTimeout(CDPError):
    """A wait ran past its timeout."""


# --- WebSocket -------------------------------------------------------------------------------


def handshake(url, timeout=10.0, headers=None):
    """The HTTP upgrade of a WebSocket at `url` (ws://host:port/path?query).

    Returns (status, reason, response_headers (lower-case names), socket, bytes read past the
    headers, key). The socket is left open whatever the status; the caller closes it.
    """
    u = urllib.parse.urlsplit(url)
    if u.scheme not in ("ws", "http"):
        raise CDPError(f"handshake: only ws:// URLs, got {url!r}")
    host, port = u.hostname, u.port or 80
    path = (u.path or "/") + (("?" + u.query) if u.query else "")
    key = base64.b64encode(os.urandom(16)).decode("ascii")
    lines = [f"GET {path} HTTP/1.1", f"Host: {host}:{port}", "Upgrade: websocket",
             "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
    for name, value in (headers or {}).items():
        lines.append(f"{name}: {value}")
    sock = socket.create_connection((host, port), timeout=timeout)
    try:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode("ascii"))
        data = b""
        deadline = time.monotonic() + timeout
        while b"\r\n\r\n" not in data:
            if time.monotonic() > deadline:
                raise CDPTimeout(f"handshake {url}: no complete answer in {timeout}s, "
                                 f"got {data[:200]!r}")
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
            if len(data) > 1 << 20:
                raise CDPError(f"handshake {url}: headers over 1 MiB")
        if b"\r\n\r\n" not in data:
            raise CDPError(f"handshake {url}: the server closed after {data[:200]!r}")
    except BaseException:
        sock.close()
        raise
    head, rest = data.split(b"\r\n\r\n", 1)
    head_lines = head.decode("iso-8859-1").split("\r\n")
    parts = head_lines[0].split(" ", 2)
    if len(parts) < 2 or not parts[0].startswith("HTTP/") or not parts[1].isdigit():
        sock.close()
        raise CDPError(f"handshake {url}: not an HTTP status line: {head_lines[0]!r}")
    status, reason = int(parts[1]), (parts[2] if len(parts) > 2 else "")
    response = {}
    for line in head_lines[1:]:
        if ":" in line:
            name, value = line.split(":", 1)
            response[name.strip().lower()] = value.strip()
    return status, reason, response, sock, rest, key


def _mask(data, mask):
    n = len(data)
    if n == 0:
        return b""
    pad = (mask * (n // 4 + 1))[:n]
    return (int.from_bytes(data, "big") ^ int.from_bytes(pad, "big")).to_bytes(n, "big")


class WebSocket:
    """A client WebSocket: masked frames out; text and binary messages in, fragmented or not.

    Pings are answered with pongs, pongs are ignored. recv() returns (opcode, payload) with
    opcode 1 (text, payload str) or 2 (binary, bytes), or raises CDPError once the socket closed.
    """

    def __init__(self, url, timeout=10.0, headers=None):
        status, reason, response, sock, rest, key = handshake(url, timeout, headers)
        if status != 101:
            sock.close()
            raise CDPError(f"WebSocket {url}: expected HTTP 101, got {status} {reason}")
        accept = base64.b64encode(hashlib.sha1((key + WS_GUID).encode()).digest()).decode()
        if response.get("sec-websocket-accept") != accept:
            sock.close()
            raise CDPError(f"WebSocket {url}: Sec-WebSocket-Accept "
                           f"{response.get('sec-websocket-accept')!r}, expected {accept!r}")
        self.url = url
        self.sock = sock
        self._buf = bytearray(rest)
        self._frag = (None, [])
        self._send_lock = threading.Lock()
        self.closed = False

    def _parse_frame(self):
        """(fin, opcode, payload) of the frame at the buffer's start, taken from it; None while
        the buffer holds less than one whole frame (so a timeout never splits a frame)."""
        buf = self._buf
        if len(buf) < 2:
            return None
        b0, b1 = buf[0], buf[1]
        n, pos = b1 & 0x7F, 2
        if n == 126:
            if len(buf) < 4:
                return None
            n, pos = struct.unpack_from("!H", buf, 2)[0], 4
        elif n == 127:
            if len(buf) < 10:
                return None
            n, pos = struct.unpack_from("!Q", buf, 2)[0], 10
        mask = None
        if b1 & 0x80:
            if len(buf) < pos + 4:
                return None
            mask, pos = bytes(buf[pos:pos + 4]), pos + 4
        if len(buf) < pos + n:
            return None
        payload = bytes(buf[pos:pos + n])
        del buf[:pos + n]
        return bool(b0 & 0x80), b0 & 0x0F, (_mask(payload, mask) if mask else payload)

    def _next_frame(self, deadline):
        while True:
            frame = self._parse_frame()
            if frame is not None:
                return frame
            if deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise socket.timeout()
                self.sock.settimeout(left)
            else:
                self.sock.settimeout(None)
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise CDPError(f"WebSocket {self.url}: connection closed by the peer")
            self._buf += chunk

    def _send_frame(self, opcode, payload):
        header = bytearray([0x80 | opcode])
        n = len(payload)
        if n < 126:
            header.append(0x80 | n)
        elif n < 1 << 16:
            header.append(0x80 | 126)
            header += struct.pack("!H", n)
        else:
            header.append(0x80 | 127)
            header += struct.pack("!Q", n)
        mask = os.urandom(4)
        with self._send_lock:
            self.sock.sendall(bytes(header) + mask + _mask(payload, mask))

    def send_text(self, text):
        self._send_frame(0x1, text.encode("utf-8"))

    def send_binary(self, data):
        self._send_frame(0x2, bytes(data))

    def recv(self, timeout=None):
        """The next message; timeout in seconds, None: wait for ever."""
        deadline = None if timeout is None else time.monotonic() + timeout
        # A fragmented message's opcode and parts so far (kept across a timeout).
        opcode, parts = self._frag
        while True:
            try:
                fin, op, payload = self._next_frame(deadline)
            except socket.timeout:
                self._frag = (opcode, parts)
                raise CDPTimeout(f"WebSocket {self.url}: no message in {timeout}s")
            if op == 0x8:  # close: answer it and stop
                self.closed = True
                try:
                    self._send_frame(0x8, payload[:2])
                except OSError:
                    pass
                code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else None
                raise CDPError(f"WebSocket {self.url}: closed by the peer (code {code}, "
                               f"{payload[2:].decode('utf-8', 'replace')!r})")
            if op == 0x9:
                self._send_frame(0xA, payload)
                continue
            if op == 0xA:
                continue
            if op in (0x1, 0x2):
                if opcode is not None:
                    raise CDPError(f"WebSocket {self.url}: a new message inside a fragmented one")
                opcode = op
            elif op == 0x0:
                if opcode is None:
                    raise CDPError(f"WebSocket {self.url}: a continuation frame first")
            else:
                raise CDPError(f"WebSocket {self.url}: unknown opcode {op}")
            parts.append(payload)
            if fin:
                self._frag = (None, [])
                data = b"".join(parts)
                return opcode, (data.decode("utf-8") if opcode == 0x1 else data)

    def close(self, code=1000):
        if not self.closed:
            self.closed = True
            try:
                self._send_frame(0x8, struct.pack("!H", code))
            except OSError:
                pass
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


# --- the DevTools connection ------------------------------------------------------------------


class Connection:
    """The browser's DevTools socket: commands by id, events kept in arrival order.

    A reader thread takes every message; send() waits for its answer. Events are
    (session_id, method, params, monotonic time) in self.events.
    """

    def __init__(self, ws_url, timeout=10.0):
        self.ws = WebSocket(ws_url, timeout=timeout)
        self._cond = threading.Condition()
        self._next_id = 0
        self._results = {}
        self.events = []
        self.error = None
        self._reader = threading.Thread(target=self._read, name="cdp-reader", daemon=True)
        self._reader.start()

    def _read(self):
        try:
            while True:
                opcode, data = self.ws.recv(None)
                if opcode != 0x1:
                    continue
                msg = json.loads(data)
                with self._cond:
                    if "id" in msg:
                        self._results[msg["id"]] = msg
                    else:
                        self.events.append((msg.get("sessionId"), msg.get("method"),
                                            msg.get("params", {}), time.monotonic()))
                    self._cond.notify_all()
        except (CDPError, OSError, ValueError) as e:
            with self._cond:
                self.error = e
                self._cond.notify_all()

    def send(self, method, params=None, session_id=None, timeout=30.0):
        """The command's result (a dict); CDPError on an error answer, CDPTimeout past timeout."""
        with self._cond:
            if self.error is not None:
                raise CDPError(f"{method}: the DevTools connection is gone ({self.error})")
            self._next_id += 1
            mid = self._next_id
        msg = {"id": mid, "method": method, "params": params or {}}
        if session_id:
            msg["sessionId"] = session_id
        try:
            self.ws.send_text(json.dumps(msg))
        except OSError as e:
            raise CDPError(f"{method}: could not send ({e})")
        deadline = time.monotonic() + timeout
        with self._cond:
            while mid not in self._results:
                if self.error is not None:
                    raise CDPError(f"{method}: the DevTools connection is gone ({self.error})")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CDPTimeout(f"{method}: no answer from the browser in {timeout}s")
                self._cond.wait(left)
            answer = self._results.pop(mid)
        if "error" in answer:
            err = answer["error"]
            raise CDPError(f"{method}: {err.get('message')} ({err.get('code')}) "
                           f"{err.get('data', '')}".rstrip())
        return answer.get("result", {})

    def wait_event(self, method, session_id=None, predicate=None, timeout=30.0, since=0):
        """The first event `method` at index >= since (of self.events) that predicate(params)
        accepts; returns (index, params)."""
        deadline = time.monotonic() + timeout
        i = since
        with self._cond:
            while True:
                while i < len(self.events):
                    sid, m, params, _ = self.events[i]
                    if m == method and (session_id is None or sid == session_id) and \
                            (predicate is None or predicate(params)):
                        return i, params
                    i += 1
                if self.error is not None:
                    raise CDPError(f"waiting for {method}: the DevTools connection is gone "
                                   f"({self.error})")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CDPTimeout(f"no {method} event in {timeout}s")
                self._cond.wait(left)

    def event_count(self):
        with self._cond:
            return len(self.events)

    def close(self):
        self.ws.close()
        self._reader.join(timeout=5)


# --- a page ---------------------------------------------------------------------------------


class Page:
    """One tab, attached to the browser connection with flatten=true (its own session id)."""

    def __init__(self, conn, target_id, session_id):
        self.conn = conn
        self.target_id = target_id
        self.session_id = session_id

    def send(self, method, params=None, timeout=30.0):
        return self.conn.send(method, params, session_id=self.session_id, timeout=timeout)

    def events(self, method):
        with self.conn._cond:
            return [p for sid, m, p, _ in self.conn.events
                    if m == method and sid == self.session_id]

    def exceptions(self):
        """Runtime.exceptionThrown events, as one line each."""
        out = []
        for p in self.events("Runtime.exceptionThrown"):
            d = p.get("exceptionDetails", {})
            exc = d.get("exception", {})
            text = exc.get("description") or d.get("text", "")
            out.append(f"{d.get('url', '')}:{d.get('lineNumber', '?')}:"
                       f"{d.get('columnNumber', '?')}: {text}")
        return out

    def console(self):
        """Console messages (Runtime.consoleAPICalled), as 'type: text' lines."""
        out = []
        for p in self.events("Runtime.consoleAPICalled"):
            args = [str(a.get("value", a.get("description", a.get("type"))))
                    for a in p.get("args", [])]
            out.append(f"{p.get('type')}: {' '.join(args)}")
        return out

    def evaluate(self, expression, await_promise=False, timeout=30.0):
        """The expression's value (returnByValue); CDPError with the message if it threw."""
        params = {"expression": expression, "returnByValue": True,
                  "awaitPromise": await_promise, "userGesture": True}
        if await_promise:
            params["timeout"] = int(timeout * 1000)
        r = self.send("Runtime.evaluate", params, timeout=timeout + 5)
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            text = d.get("exception", {}).get("description") or d.get("text")
            raise CDPError(f"evaluate {expression[:120]!r}: {text}")
        res = r.get("result", {})
        if res.get("type") == "undefined":
            return None
        if "value" not in res and res.get("subtype") not in ("null",):
            # Not serialisable by value (a DOM node, a function): its description.
            return res.get("description")
        return res.get("value")

    def wait_for(self, expression, timeout=30.0, interval=0.05, what=None):
        """Polls expression until its value is truthy; returns that value. A script that throws
        counts as false until the timeout (the page may still be loading)."""
        deadline = time.monotonic() + timeout
        last, err = None, None
        while True:
            try:
                last = self.evaluate(expression, timeout=max(1.0, min(10.0, timeout)))
                err = None
                if last:
                    return last
            except CDPTimeout:
                raise
            except CDPError as e:
                err = e
            if time.monotonic() > deadline:
                seen = f"the last value was {last!r}" if err is None else f"it threw: {err}"
                raise CDPTimeout(f"waited {timeout}s for {what or expression!r}; {seen}")
            time.sleep(interval)

    def navigate(self, url, timeout=30.0, wait_load=True):
        since = self.conn.event_count()
        r = self.send("Page.navigate", {"url": url}, timeout=timeout)
        if r.get("errorText"):
            raise CDPError(f"Page.navigate {url}: {r['errorText']}")
        if wait_load:
            try:
                self.conn.wait_event("Page.loadEventFired", self.session_id, timeout=timeout,
                                     since=since)
            except CDPTimeout:
                raise CDPTimeout(f"Page.navigate {url}: no load event in {timeout}s")
        return r

    def mouse(self, kind, x, y, button="left", buttons=None, click_count=None, modifiers=0):
        """Input.dispatchMouseEvent: kind mousePressed, mouseMoved, mouseReleased or
        mouseWheel; buttons defaults to the pressed state that kind implies."""
        if buttons is None:
            buttons = 1 if kind in ("mousePressed",) else 0
        params = {"type": kind, "x": float(x), "y": float(y), "button": button,
                  "buttons": buttons, "modifiers": modifiers}
        if click_count is not None:
            params["clickCount"] = click_count
        elif kind in ("mousePressed", "mouseReleased"):
            params["clickCount"] = 1
        self.send("Input.dispatchMouseEvent", params)

    def wheel(self, x, y, delta_y, delta_x=0.0):
        self.send("Input.dispatchMouseEvent", {"type": "mouseWheel", "x": float(x),
                                               "y": float(y), "deltaX": float(delta_x),
                                               "deltaY": float(delta_y)})

    def drag(self, x0, y0, x1, y1, steps=8, step_delay=0.02, hold=True):
        """Left-button drag from (x0, y0) to (x1, y1) in `steps` moves."""
        self.mouse("mousePressed", x0, y0)
        for i in range(1, steps + 1):
            t = i / steps
            self.mouse("mouseMoved", x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, buttons=1)
            if step_delay:
                time.sleep(step_delay)
        self.mouse("mouseReleased", x1, y1, buttons=0)

    def screenshot(self, path=None, timeout=30.0):
        """Page.captureScreenshot as PNG bytes; written to path when given."""
        data = base64.b64decode(self.send("Page.captureScreenshot", {"format": "png"},
                                          timeout=timeout)["data"])
        if path:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            with open(path, "wb") as f:
                f.write(data)
        return data


# --- the browser ----------------------------------------------------------------------------


def _prctl():
    try:
        import ctypes
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _prctl()


def die_with_parent():
    """A Popen preexec_fn: the child is sent SIGKILL when this process dies, however it dies
    (Linux PR_SET_PDEATHSIG), so a killed test leaves no browser or server behind."""
    if _PRCTL is not None:
        _PRCTL(1, int(signal.SIGKILL), 0, 0, 0)


def find_chromium():
    for p in (os.environ.get("CHROMIUM"), "/usr/bin/chromium", "/usr/bin/chromium-browser",
              "/usr/bin/google-chrome"):
        if p and os.path.exists(p):
            return p
    raise CDPError("no Chromium: set CHROMIUM or install Debian's chromium")


class Browser:
    """Headless Chromium in a temporary profile, its DevTools socket found through the
    profile's DevToolsActivePort file. close() (or leaving the with block) ends it: Browser.close,
    then the process group killed by pid, then the profile removed."""

    def __init__(self, binary=None, window=(1280, 900), extra_args=(), timeout=30.0):
        self.binary = binary or find_chromium()
        self.profile = tempfile.mkdtemp(prefix="srf-cdp-")
        self.log_path = os.path.join(self.profile, "chromium.log")
        args = [self.binary, "--headless=new", "--no-sandbox", "--disable-gpu",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                "--disable-background-networking", "--disable-sync",
                "--disable-component-update", "--disable-dev-shm-usage",
                "--mute-audio", "--password-store=basic", "--use-mock-keychain",
                f"--window-size={window[0]},{window[1]}",
                f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
                *extra_args, "about:blank"]
        self._log = open(self.log_path, "wb")
        self.proc = None
        self.conn = None
        try:
            self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=self._log,
                                         stderr=subprocess.STDOUT, start_new_session=True,
                                         preexec_fn=die_with_parent)
            port, path = self._wait_port(timeout)
            self.port = port
            self.ws_url = f"ws://127.0.0.1:{port}{path}"
            self.conn = Connection(self.ws_url, timeout=timeout)
            self.version = self.conn.send("Browser.getVersion", timeout=timeout)
        except BaseException:
            self.close()
            raise

    def log_tail(self, n=2000):
        try:
            with open(self.log_path, "rb") as f:
                return f.read()[-n:].decode("utf-8", "replace")
        except OSError:
            return ""

    def _wait_port(self, timeout):
        active = os.path.join(self.profile, "DevToolsActivePort")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise CDPError(f"chromium exited with {self.proc.returncode} before it opened "
                               f"its DevTools port:\n{self.log_tail()}")
            try:
                with open(active, encoding="utf-8") as f:
                    lines = f.read().split("\n")
                if len(lines) >= 2 and lines[0].strip().isdigit() and lines[1].strip():
                    return int(lines[0]), lines[1].strip()
            except OSError:
                pass
            time.sleep(0.05)
        raise CDPTimeout(f"chromium wrote no {active} in {timeout}s:\n{self.log_tail()}")

    def json_list(self, timeout=10.0):
        """The /json/list targets (the HTTP endpoint beside the socket)."""
        with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/list",
                                    timeout=timeout) as r:
            return json.load(r)

    def new_page(self, url="about:blank", timeout=30.0, width=None, height=None):
        """A new tab with Runtime and Page enabled (so exceptions from its first load are
        seen), then navigated to url and loaded."""
        target = self.conn.send("Target.createTarget", {"url": "about:blank"},
                                timeout=timeout)["targetId"]
        session = self.conn.send("Target.attachToTarget",
                                 {"targetId": target, "flatten": True},
                                 timeout=timeout)["sessionId"]
        page = Page(self.conn, target, session)
        page.send("Runtime.enable", timeout=timeout)
        page.send("Page.enable", timeout=timeout)
        if width and height:
            page.send("Emulation.setDeviceMetricsOverride",
                      {"width": width, "height": height, "deviceScaleFactor": 1,
                       "mobile": False}, timeout=timeout)
        if url and url != "about:blank":
            page.navigate(url, timeout=timeout)
        return page

    def close(self, timeout=10.0):
        if self.conn is not None:
            try:
                self.conn.send("Browser.close", timeout=5)
            except CDPError:
                pass
            try:
                self.conn.close()
            except OSError:
                pass
            self.conn = None
        if self.proc is not None:
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
            # The browser's helpers (zygote, renderers, GPU process) share its process group.
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.proc.pid, sig)
                except (ProcessLookupError, PermissionError):
                    break
                time.sleep(0.2)
            if self.proc.poll() is None:
                self.proc.kill()
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
            self.proc = None
        if self._log:
            self._log.close()
            self._log = None
        if self.profile:
            for _ in range(10):
                shutil.rmtree(self.profile, ignore_errors=True)
                if not os.path.exists(self.profile):
                    break
                time.sleep(0.2)
            self.profile = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
