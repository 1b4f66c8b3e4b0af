#!/usr/bin/env python3
"""`srf view` in a real browser: headless Chromium driven through the DevTools protocol.

    python3 tests/view/view_browser_test.py --srf out/cli/srf --root . \
        [--scan DIR] [--screenshot docs/images/view.png] [--bench OUT.json]

It makes a tiny simulated scan (8 views of 64 x 64 pixels under 2 lamps, as
tests/docs/docs_commands.py does) unless --scan names a built one, starts
`srf view SCAN --anim configs/anims/wave.yaml --port 0`, and checks (docs/VIEWER.md):

  token      HTTP without the token or with another one is 403; /api/scene with it is JSON
  ws         the /ws handshake without the token is 403, with it 101; a bad request on the
             socket is answered by an error message naming the field, a good one by a frame
  first      the page's first frame, full quality, is `srf render --frame 0`'s still.png, bit
             for bit
  light      light handle 0 is on the picture (a light behind the camera is pinned to its
             edge); dragging it moves light 0 and changes the picture (when handle 0 cannot be
             found, that fails, and a light added by #add-light is dragged instead, so the
             other checks still run)
  time       scrubbing #time to the middle changes the picture and the object's silhouette
             (the wave warp deforms it; wave.yaml animates neither camera nor lights)
  errors     no JavaScript exception, srfView.errors empty
  server     `srf view` still runs at the end and exits 0 on SIGTERM

--anim A takes another animation (relative to --root). --screenshot saves the page after the
light drag. --bench OUT.json measures latencies from
the browser (without --scan it builds configs/rigs/sim-small.yaml's scan first, minutes):
the page's own answer to an orbit drag (srfView.latencies, draft frames), and full frames at
256 and 512 pixels requested through the page's socket (srfView.request: decode and draw
included), and writes them with the machine and the scan. Only the standard library is used;
PNG frames are decoded here (zlib). Every failure says what was expected and what was seen;
the exit code is then 1.
"""

import argparse
import base64
import json
import math
import os
import re
import secrets
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import cdp  # noqa: E402

URL_RE = re.compile(r"http://127\.0\.0\.1:(\d+)/\?token=([0-9a-fA-F]+)")
ANIM = "configs/anims/wave.yaml"
SKIP = 77  # no browser here: CTest's SKIP_RETURN_CODE

# Thresholds of the picture checks. Full frames are deterministic PNGs (the first one is srf
# render's still, bit for bit), so a difference is the change asked for, never noise; the margins
# only keep a change of a few rounding steps in a few pixels from passing for "the picture
# changed". Pictures are compared over the object's pixels (those not background-black in either
# picture). A light moved across 40% of the picture in the plane facing the camera turns its
# direction, seen from the object, by a few degrees when the light is near the camera (6 degrees
# on the test scan: mean |d| 1.7, 40% of the object's pixels) to tens of degrees near the
# object: the shading of most of the object changes, by little or by much. Relighting leaves the
# silhouette as it is (0 pixels). wave.yaml displaces along x, nearly the viewing axis of
# captured view 0, so half a period later the contour moves by a fraction of a pixel on
# average: 30 pixels in one silhouette only for a contour of 132 at 64 x 64, 259 for 588 at
# 256 x 256 (the small rig's doll); the shading changes by a mean |d| of 13 to 18.
LIGHT_MIN_MEAN_ABS_DIFF = 0.5    # mean |a - b| over the object's pixels and channels, of 255
LIGHT_MIN_CHANGED = 0.10         # object pixels that differ at all, fraction
TIME_MIN_MEAN_ABS_DIFF = 2.0
MIN_SILHOUETTE_CHANGE = 0.10     # pixels in exactly one silhouette, per contour pixel
MIN_SILHOUETTE_PIXELS = 4        # ... and at least this many pixels


class Fatal(Exception):
    """A failure after which the remaining checks cannot run."""


# --- PNG ------------------------------------------------------------------------------------


class Image:
    def __init__(self, width, height, channels, pixels):
        self.width, self.height, self.channels, self.pixels = width, height, channels, pixels

    def rgb(self):
        """The pixels as RGB bytes (grey expanded, alpha dropped)."""
        c, p = self.channels, self.pixels
        if c == 3:
            return p
        if c == 4:
            out = bytearray(len(p) // 4 * 3)
            out[0::3], out[1::3], out[2::3] = p[0::4], p[1::4], p[2::4]
            return bytes(out)
        g = p[0::c]
        out = bytearray(len(g) * 3)
        out[0::3] = out[1::3] = out[2::3] = g
        return bytes(out)


def decode_png(data):
    """An 8- or 16-bit grey, grey-alpha, RGB or RGBA non-interlaced PNG (16-bit: the high
    bytes). Raises ValueError on anything else."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG (signature)")
    pos, idat, ihdr = 8, [], None
    while pos + 8 <= len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if zlib.crc32(kind + body) != int.from_bytes(data[pos + 8 + n:pos + 12 + n], "big"):
            raise ValueError(f"PNG chunk {kind!r}: bad CRC")
        pos += 12 + n
        if kind == b"IHDR":
            ihdr = body
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if ihdr is None:
        raise ValueError("PNG without IHDR")
    width, height = int.from_bytes(ihdr[0:4], "big"), int.from_bytes(ihdr[4:8], "big")
    depth, ctype, _, _, interlace = ihdr[8:13]
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if channels is None or depth not in (8, 16) or interlace:
        raise ValueError(f"PNG colour type {ctype}, depth {depth}, interlace {interlace}: "
                         f"not decoded here")
    raw = zlib.decompress(b"".join(idat))
    bpp = channels * depth // 8
    stride = width * bpp
    if len(raw) != height * (stride + 1):
        raise ValueError(f"PNG data {len(raw)} bytes, expected {height * (stride + 1)}")
    out = bytearray(height * stride)
    prev = bytearray(stride)
    for y in range(height):
        base = y * (stride + 1)
        ft = raw[base]
        line = bytearray(raw[base + 1:base + 1 + stride])
        if ft == 0:
            pass
        elif ft == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif ft == 2:
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        elif ft == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif ft == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 0xFF
        else:
            raise ValueError(f"PNG row {y}: filter type {ft}")
        out[y * stride:(y + 1) * stride] = line
        prev = line
    if depth == 16:
        out = out[0::2]
    return Image(width, height, channels, bytes(out))


def silhouette(img):
    """The set of pixel indices that are not background (black, or transparent)."""
    if img.channels in (2, 4):
        a = img.pixels[img.channels - 1::img.channels]
        return {i for i, v in enumerate(a) if v}
    rgb = img.rgb()
    return {i for i in range(img.width * img.height) if rgb[3 * i] or rgb[3 * i + 1] or
            rgb[3 * i + 2]}


def contour(sil, width, height):
    """The silhouette's pixels with a 4-neighbour outside it (or on the picture's edge)."""
    n = 0
    for i in sil:
        x, y = i % width, i // width
        if (x == 0 or y == 0 or x == width - 1 or y == height - 1 or i - 1 not in sil or
                i + 1 not in sil or i - width not in sil or i + width not in sil):
            n += 1
    return n


def compare(a, b):
    """Differences between two pictures of one size: a dict of measures."""
    if (a.width, a.height) != (b.width, b.height):
        return {"size": f"{a.width}x{a.height} vs {b.width}x{b.height}"}
    ra, rb = a.rgb(), b.rgb()
    sa, sb = silhouette(a), silhouette(b)
    union = sa | sb
    diff_px = sum(1 for i in range(a.width * a.height)
                  if ra[3 * i:3 * i + 3] != rb[3 * i:3 * i + 3])
    obj = sorted(union)
    total = sum(abs(ra[3 * i + c] - rb[3 * i + c]) for i in obj for c in range(3))
    maxd = max((abs(x - y) for x, y in zip(ra, rb)), default=0)
    return {"pixels": a.width * a.height, "differing_pixels": diff_px, "max_abs_diff": maxd,
            "object_pixels": len(union),
            "object_mean_abs_diff": total / (3 * len(union)) if union else 0.0,
            "silhouette_a": len(sa), "silhouette_b": len(sb),
            "silhouette_xor": len(sa ^ sb), "contour_a": contour(sa, a.width, a.height)}


def fmt_cmp(c):
    if "size" in c:
        return f"sizes differ: {c['size']}"
    return (f"{c['differing_pixels']} of {c['pixels']} pixels differ "
            f"(max |d| {c['max_abs_diff']}), "
            f"mean |d| {c['object_mean_abs_diff']:.2f} over {c['object_pixels']} object pixels, "
            f"silhouettes {c['silhouette_a']} / {c['silhouette_b']} px, "
            f"{c['silhouette_xor']} px in only one (contour {c['contour_a']} px)")


# --- the scan and the server ----------------------------------------------------------------


def tiny_rig_yaml():
    """docs_commands.py's small rig (8 views of 64 x 64 under 2 lamps), its own copy if that
    file cannot be imported."""
    try:
        sys.path.insert(0, os.path.join(HERE, "..", "docs"))
        import docs_commands
        return docs_commands.tiny_rig_yaml()
    except Exception:  # pragma: no cover - the fallback keeps the test independent
        side, f = 64, 200.0
        y = "rig: {name: sim-view, backend: sim}\ncameras:\n"
        for i in range(2):
            el = math.radians(10 + 60.0 * i)
            y += (f"  - {{id: cam{i}, width: {side}, height: {side}, pixel_format: RGB16, "
                  f"bit_depth: 12, intrinsics: {{fx: {f}, fy: {f}, cx: 31.5, cy: 31.5}}, "
                  f"cam_from_rig: {{eye_m: [{math.cos(el):.4f}, 0, {0.1 + math.sin(el):.4f}], "
                  f"look_at: [0, 0, 0.1]}}, exposure_min_us: 20, exposure_max_us: 500000, "
                  f"readout_s: 0.03}}\n")
        y += ("turntable: {steps: 4, steps_per_rev: 3200, set_step_mode: true, gear_ratio: 18, "
              "speed_deg_s: 20, accel_deg_s2: 40}\nlamps:\n")
        for j in range(2):
            y += (f"  - {{id: lamp{j}, line: {{chip: simchip0, offset: {j}}}, "
                  f"elevation_deg: {10 + 60.0 * j}, azimuth_deg: 30, distance_m: 1.5}}\n")
        return y + "sim: {scene: doll, seed: 1, samples_per_pixel: 1}\n"


def run_srf(srf, args, cwd, timeout):
    t0 = time.monotonic()
    try:
        p = subprocess.run([srf] + args, cwd=cwd, stdin=subprocess.DEVNULL,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise Fatal(f"srf {' '.join(args)}: expected to finish in {timeout} s, it did not")
    if p.returncode != 0:
        raise Fatal(f"srf {' '.join(args)}: expected exit 0, got {p.returncode}:\n"
                    f"{p.stdout.decode('utf-8', 'replace')}")
    return time.monotonic() - t0


def make_scan(srf, root, scratch, big):
    """A built simulated scan in scratch: the tiny rig, or configs/rigs/sim-small.yaml."""
    scan = os.path.join(scratch, "scan")
    if big:
        rig = os.path.join(root, "configs/rigs/sim-small.yaml")
        timeout = 3600
    else:
        rig = os.path.join(scratch, "rig.yaml")
        with open(rig, "w", encoding="utf-8") as f:
            f.write(tiny_rig_yaml())
        timeout = 300
    t = run_srf(srf, ["-q", "sim", "scan", "--rig", rig, "--out", scan], scratch, timeout)
    t += run_srf(srf, ["-q", "build", scan], scratch, timeout)
    return scan, t


class Server:
    """`srf view` in its own process group; its output collected by a thread."""

    def __init__(self, srf, scan, anim, cwd, timeout):
        self.cmd = [srf, "view", scan, "--anim", anim, "--port", "0"]
        self.lines = []
        self._found = threading.Event()
        self.port = self.token = None
        self.proc = subprocess.Popen(self.cmd, cwd=cwd, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True,
                                     preexec_fn=cdp.die_with_parent)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        deadline = time.monotonic() + timeout
        while not self._found.wait(0.05):
            if self.proc.poll() is not None:
                self._reader.join(2)
                raise Fatal(f"srf view: expected it to print http://127.0.0.1:PORT/?token=TOKEN "
                            f"and serve; it exited with {self.proc.returncode}:\n{self.output()}")
            if time.monotonic() > deadline:
                self.stop(5)
                raise Fatal(f"srf view: expected a line with http://127.0.0.1:PORT/?token=TOKEN "
                            f"within {timeout} s; it printed:\n{self.output()}")
        self.url = f"http://127.0.0.1:{self.port}/?token={self.token}"

    def _read(self):
        for raw in iter(self.proc.stdout.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            self.lines.append(line)
            m = URL_RE.search(line)
            if m and not self._found.is_set():
                self.port, self.token = int(m.group(1)), m.group(2)
                self._found.set()

    def output(self, last=40):
        return "\n".join("  | " + s for s in self.lines[-last:]) or "  | (nothing)"

    def stop(self, timeout=10.0):
        """SIGTERM, then SIGKILL to its group after timeout. Returns (returncode, how)."""
        if self.proc.poll() is not None:
            self._reader.join(2)
            return self.proc.returncode, "had already exited"
        os.kill(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(timeout)
            how = "exited on SIGTERM"
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(10)
            how = f"did not exit within {timeout} s of SIGTERM; killed"
        self._reader.join(2)
        return self.proc.returncode, how


def http_get(url, timeout=10.0):
    """(status, body bytes), errors included."""
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
    except (urllib.error.URLError, OSError) as e:
        raise Fatal(f"GET {url.split('?')[0]}: expected an answer, got {e}")


# --- the checks -----------------------------------------------------------------------------


class Checks:
    def __init__(self):
        self.failures = []
        self.t0 = time.monotonic()

    def ok(self, name, cond, expected, seen):
        if cond:
            print(f"ok    {name}: {seen}  [{time.monotonic() - self.t0:.1f} s]", flush=True)
        else:
            msg = f"FAIL  {name}\n      expected: {expected}\n      seen:     {seen}"
            print(msg, flush=True)
            self.failures.append(name)
        return bool(cond)


FRAMES_JS = """(() => { const v = window.srfView, f = v.frames, l = f[f.length - 1];
  return {n: f.length, last: l || null, lastFrame: v.lastFrame ? {seq: v.lastFrame.seq,
    quality: v.lastFrame.quality, format: v.lastFrame.format} : null}; })()"""


def wait_settled(page, n_before, timeout=60.0, quiet=0.6, what="a full frame"):
    """Waits until a frame beyond the first n_before is on the canvas, the newest is full
    quality and is srfView.lastFrame, and no frame came for `quiet` seconds. Returns the
    frames info."""
    deadline = time.monotonic() + timeout
    last_n, since = None, time.monotonic()
    info = None
    while True:
        info = page.evaluate(FRAMES_JS)
        now = time.monotonic()
        if info["n"] != last_n:
            last_n, since = info["n"], now
        done = (info["n"] > n_before and info["last"] and info["last"]["quality"] == "full"
                and info["lastFrame"] and info["lastFrame"]["seq"] == info["last"]["seq"]
                and info["lastFrame"]["quality"] == "full")
        if done and now - since >= quiet:
            return info
        if now > deadline:
            raise Fatal(f"{what}: expected a new full-quality frame on the canvas within "
                        f"{timeout} s after the input (srfView.frames beyond {n_before}, the last "
                        f"one full); seen {json.dumps(info)}")
        time.sleep(0.05)


def last_frame_png(page):
    lf = page.evaluate("(() => { const l = srfView.lastFrame; return l ? "
                       "{seq: l.seq, quality: l.quality, format: l.format, bytes: l.bytes} : "
                       "null; })()", timeout=30)
    if not lf or not lf.get("bytes"):
        raise Fatal(f"srfView.lastFrame: expected {{seq, quality, format, bytes}}, got "
                    f"{json.dumps(lf)[:300]}")
    return lf, base64.b64decode(lf["bytes"])


def element_box(page, selector):
    return page.evaluate(
        "(() => { const e = document.querySelector(%s); if (!e) return null; "
        "const r = e.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; })()"
        % json.dumps(selector))


def hit(page, x, y):
    """What is at (x, y): 'tag#id.class[data-index]'."""
    return page.evaluate(
        "(() => { const e = document.elementFromPoint(%f, %f); if (!e) return null; "
        "const c = e.getAttribute('class'); const d = e.getAttribute('data-index'); "
        "return e.tagName.toLowerCase() + (e.id ? '#' + e.id : '') + (c ? '.' + "
        "c.trim().split(/\\s+/).join('.') : '') + (d !== null ? '[data-index=' + d + ']' : '');"
        " })()" % (x, y))


def visible_handle(page, index):
    """((x, y), None): light handle `index`'s centre, where it takes the mouse; or
    (None, why not)."""
    sel = f'circle.light-handle[data-index="{index}"]'
    box = element_box(page, sel)
    if not box:
        return None, f"there is no {sel}"
    if box[2] <= 0 or box[3] <= 0:
        shown = page.evaluate("getComputedStyle(document.querySelector(%s)).display"
                              % json.dumps(sel))
        return None, (f"{sel} has an empty box {box} (display {shown}): the page hides it, "
                      f"the light is not in front of the camera")
    x, y = box[0] + box[2] / 2, box[1] + box[3] / 2
    at = hit(page, x, y)
    if not at or "light-handle" not in at:
        canvas = element_box(page, "#view")
        off = "" if (canvas and canvas[0] <= x <= canvas[0] + canvas[2] and
                     canvas[1] <= y <= canvas[1] + canvas[3]) else ", off the canvas"
        return None, f"under its centre ({x:.0f}, {y:.0f}) there is {at}{off} (box {box})"
    return (x, y), None


def decode_or_fatal(png, what):
    try:
        return decode_png(png)
    except ValueError as e:
        raise Fatal(f"{what}: expected a PNG (8-bit RGB/RGBA), {e}")


def interactive_checks(args, checks, page, scene, still_png, first, results):
    """a (the first frame), b (a light drag), f (the screenshot) and c (the timeline)."""
    # a. the first frame is srf render's still.
    frames = page.evaluate("srfView.frames")
    f0 = frames[0]
    checks.ok("first.quality", f0.get("quality") == "full" and
              (f0.get("width"), f0.get("height")) == (scene["width"], scene["height"]),
              f"srfView.frames[0] full, {scene['width']}x{scene['height']}",
              f"{f0.get('quality')}, {f0.get('width')}x{f0.get('height')}, "
              f"render_s {f0.get('render_s')}, {len(frames)} frame(s) so far")
    lf, png0 = last_frame_png(page)
    if lf["seq"] != f0.get("seq"):
        checks.ok("first.lastFrame", False, f"srfView.lastFrame the first frame "
                  f"(seq {f0.get('seq')})", f"seq {lf['seq']} ({len(frames)} frames)")
    same = png0 == still_png
    detail = f"{len(png0)} bytes, format {lf.get('format')}"
    if not same:
        try:
            detail += "; pixels: " + fmt_cmp(compare(decode_png(still_png),
                                                     decode_png(png0)))
        except ValueError as e:
            detail += f"; not decoded: {e}"
    checks.ok("first.still", same, f"the first frame's file, byte for byte, srf render "
              f"--frame 0's still.png ({len(still_png)} bytes)", detail + (
                  " (identical)" if same else ""))
    img0 = decode_or_fatal(png0, "the first frame")

    # b. dragging light handle 0 (or, when it is hidden, a light added by #add-light).
    img1 = None
    try:
        canvas = element_box(page, "#view")
        if not canvas:
            raise Fatal("light: expected a #view canvas; there is none")
        index, ref_img, n_before = 0, img0, first["n"]
        handle = visible_handle(page, 0)
        checks.ok("light.handle0", handle[0] is not None, "light handle 0 on the picture, "
                  "under the mouse", "shown at (%.0f, %.0f)" % handle[0] if handle[0] else
                  f"{handle[1]}; light 0 {scene['lights'][0]['position_m']}, camera eye "
                  f"{scene['camera']['eye_m']} looking at {scene['camera']['look_at_m']}")
        if handle[0] is None:
            box = element_box(page, "#add-light")
            count = page.evaluate("document.querySelectorAll('circle.light-handle').length")
            page.mouse("mousePressed", box[0] + box[2] / 2, box[1] + box[3] / 2)
            page.mouse("mouseReleased", box[0] + box[2] / 2, box[1] + box[3] / 2)
            wait_settled(page, n_before, what="#add-light")
            index = count
            handle = visible_handle(page, index)
            print(f"      note: dragging light {index}, added by #add-light, instead", flush=True)
            if handle[0] is None:
                raise Fatal(f"light: expected the light that #add-light added to have a handle "
                            f"on the picture; {handle[1]}")
            _, png = last_frame_png(page)
            ref_img = decode_or_fatal(png, "the frame after #add-light")
            n_before = page.evaluate("srfView.frames.length")

        def light_position():
            return page.evaluate("(() => { const s = srfView.state(); return s.lights && "
                                 "s.lights[%d] ? s.lights[%d].position_m : null; })()"
                                 % (index, index))
        before = light_position() or scene["lights"][index]["position_m"]
        hx, hy = handle[0]
        cx, cy = canvas[0] + canvas[2] / 2, canvas[1] + canvas[3] / 2
        # Across 40% of the picture, towards its other side, kept on the canvas.
        tx = hx + (-1 if hx > cx else 1) * canvas[2] * 0.4
        ty = hy + (-1 if hy > cy else 1) * canvas[3] * 0.2
        tx = min(max(tx, canvas[0] + 4), canvas[0] + canvas[2] - 4)
        ty = min(max(ty, canvas[1] + 4), canvas[1] + canvas[3] - 4)
        page.drag(hx, hy, tx, ty, steps=10, step_delay=0.03)
        wait_settled(page, n_before, what="light drag")
        after = light_position()
        moved = after is not None and any(abs(a - b) > 1e-6 for a, b in zip(after, before))
        checks.ok("light.state", moved, f"srfView.state().lights[{index}].position_m changed",
                  f"{before} -> {after} (dragged ({hx:.0f}, {hy:.0f}) -> ({tx:.0f}, {ty:.0f}))")
        _, png1 = last_frame_png(page)
        img1 = decode_or_fatal(png1, "the frame after the light drag")
        c = compare(ref_img, img1)
        checks.ok("light.picture", "size" not in c and
                  c["object_mean_abs_diff"] > LIGHT_MIN_MEAN_ABS_DIFF and
                  c["differing_pixels"] >= LIGHT_MIN_CHANGED * c["object_pixels"],
                  f"the full frame after the drag differs from the one before: mean |d| > "
                  f"{LIGHT_MIN_MEAN_ABS_DIFF} over the object, and at least "
                  f"{LIGHT_MIN_CHANGED:.0%} of its pixels changed", fmt_cmp(c))
        results["light"] = c
    except Fatal as e:  # the timeline can still be checked, against the frame there is now
        print(f"FAIL  {e}", flush=True)
        checks.failures.append("light")
    if img1 is None:
        wait_settled(page, 0, what="the frame after the light checks")
        img1 = decode_or_fatal(last_frame_png(page)[1], "the frame after the light checks")
    if args.screenshot:
        shot = page.screenshot(args.screenshot)
        checks.ok("screenshot", len(shot) > 1000 and shot[:8] == b"\x89PNG\r\n\x1a\n",
                  f"a PNG screenshot in {args.screenshot}",
                  f"{os.path.abspath(args.screenshot)}, {len(shot)} bytes")

    # c. scrubbing the timeline to its middle.
    n_before = page.evaluate("srfView.frames.length")
    t_state0 = page.evaluate("srfView.state().time_s")
    rng = page.evaluate("(() => { const t = document.getElementById('time'); if (!t) "
                        "return null; const r = t.getBoundingClientRect(); return {min: "
                        "+t.min, max: +t.max, step: t.step, value: +t.value, box: [r.x, r.y, "
                        "r.width, r.height]}; })()")
    if not rng:
        raise Fatal("time: expected a #time range input; there is none")
    bx, by, bw, bh = rng["box"]
    y = by + bh / 2
    at = hit(page, bx + bw / 2, y)
    if not at or not at.startswith("input#time"):
        raise Fatal(f"time: expected #time under its own centre; there is {at}")
    # Press on the track near its start (the thumb jumps there), slide to the middle.
    page.mouse("mousePressed", bx + 0.2 * bw, y)
    for i in range(1, 7):
        page.mouse("mouseMoved", bx + (0.2 + 0.3 * i / 6) * bw, y, buttons=1)
        time.sleep(0.03)
    page.mouse("mouseReleased", bx + 0.5 * bw, y)
    value = page.evaluate("+document.getElementById('time').value")
    mid = (rng["min"] + rng["max"]) / 2
    span = rng["max"] - rng["min"]
    checks.ok("time.slider", span > 0 and abs(value - mid) <= 0.1 * span,
              f"#time moved to about the middle of [{rng['min']}, {rng['max']}]",
              f"value {value} (was {rng['value']})")
    wait_settled(page, n_before, what="timeline scrub")
    t_state = page.evaluate("srfView.state().time_s")
    dur = scene.get("duration_s", 0)
    checks.ok("time.state", t_state is not None and abs(t_state - dur / 2) <= 0.1 * dur,
              f"srfView.state().time_s about {dur / 2} (half of duration_s {dur})",
              f"{t_state} (was {t_state0})")
    _, png2 = last_frame_png(page)
    img2 = decode_or_fatal(png2, "the frame after the scrub")
    c = compare(img1, img2)
    checks.ok("time.picture", "size" not in c and
              c["object_mean_abs_diff"] > TIME_MIN_MEAN_ABS_DIFF,
              f"the frame at mid-time differs from the one before, mean |d| > "
              f"{TIME_MIN_MEAN_ABS_DIFF} over the object", fmt_cmp(c))
    need = max(MIN_SILHOUETTE_PIXELS, math.ceil(MIN_SILHOUETTE_CHANGE * c.get("contour_a", 0)))
    checks.ok("time.silhouette", "size" not in c and c["silhouette_xor"] >= need,
              f"the silhouette changed (a deformation): at least {need} pixels in only one "
              f"silhouette ({MIN_SILHOUETTE_CHANGE} per contour pixel)", fmt_cmp(c))
    results["time"] = c


def browser_checks(args, checks, server, scene, still_png, scratch):
    t_launch = time.monotonic()
    with cdp.Browser(window=(1280, 900)) as browser:
        page = browser.new_page()
        page.send("Log.enable")
        page.navigate(server.url, timeout=30)
        print(f"      chromium {browser.version.get('product')}: page loaded in "
              f"{time.monotonic() - t_launch:.1f} s", flush=True)
        try:
            page.wait_for("window.srfView && window.srfView.ready", timeout=30,
                          what="window.srfView.ready")
        except cdp.CDPTimeout as e:
            raise Fatal(f"page: {e}\n      exceptions: {page.exceptions()}\n      console: "
                        f"{page.console()[-10:]}")
        try:
            page.wait_for("srfView.frames.length >= 1 && srfView.lastFrame && "
                          "srfView.lastFrame.bytes", timeout=60, what="the first frame")
        except cdp.CDPTimeout as e:
            raise Fatal(f"page: {e}\n      exceptions: {page.exceptions()}")
        first = wait_settled(page, 0, what="the first frame")
        results = {"browser": browser.version.get("product")}

        try:
            interactive_checks(args, checks, page, scene, still_png, first, results)
        except (Fatal, cdp.CDPError) as e:
            print(f"FAIL  {e}\n      {page_diagnostics(page)}", flush=True)
            checks.failures.append("interactive")

        # e. no exceptions, no page errors.
        exc = page.exceptions()
        checks.ok("errors.exceptions", not exc, "no Runtime.exceptionThrown",
                  "none" if not exc else "\n        ".join(exc))
        errs = page.evaluate("Array.isArray(srfView.errors) ? srfView.errors : "
                             "'(srfView.errors is ' + typeof srfView.errors + ')'")
        checks.ok("errors.srfView", errs == [], "srfView.errors an empty array",
                  json.dumps(errs)[:500] if errs != [] else "[]")
        logs = [f"{p['entry'].get('level')}: {p['entry'].get('text')} {p['entry'].get('url', '')}"
                for p in page.events("Log.entryAdded")]
        errors = [m for m in page.console() if m.startswith(("error", "assert"))]
        if logs or errors:
            print("      note: console/log messages (not failures):\n        " +
                  "\n        ".join((errors + logs)[:10]), flush=True)

        if args.bench:
            try:
                page.navigate(server.url, timeout=30)  # the bench starts from the scene's state
                page.wait_for("window.srfView && window.srfView.ready", timeout=60,
                              what="window.srfView.ready after a reload")
                wait_settled(page, 0, what="the first frame after a reload")
                results["bench"] = bench(args, page, scene)
            except (Fatal, cdp.CDPError) as e:
                raise Fatal(f"bench: {e}\n      {page_diagnostics(page)}")
            exc = page.exceptions()[len(exc):]
            checks.ok("bench.exceptions", not exc, "no Runtime.exceptionThrown in the bench",
                      "none" if not exc else "\n        ".join(exc))
    return results


def page_diagnostics(page):
    """The page's errors, exceptions and last frames, for a failure message."""
    try:
        d = page.evaluate("({errors: srfView.errors, frames: srfView.frames.slice(-3), "
                          "n: srfView.frames.length, latencies: srfView.latencies.length, "
                          "status: document.getElementById('status').textContent})")
    except cdp.CDPError as e:
        d = f"(the page did not answer: {e})"
    return f"page: {json.dumps(d)[:1500]}; exceptions: {page.exceptions()[:5]}"


# --- the socket checks (d) ------------------------------------------------------------------


def socket_checks(checks, server):
    base = f"ws://127.0.0.1:{server.port}/ws"
    wrong = secrets.token_hex(16)
    while wrong == server.token.lower():
        wrong = secrets.token_hex(16)
    for name, url in (("ws.no-token", base), ("ws.wrong-token", f"{base}?token={wrong}")):
        status, reason, _, sock, _, _ = cdp.handshake(url)
        sock.close()
        checks.ok(name, status == 403, "HTTP 403 to the handshake", f"{status} {reason}")
    try:
        ws = cdp.WebSocket(f"{base}?token={server.token}")
    except cdp.CDPError as e:
        checks.ok("ws.token", False, "HTTP 101 and a valid Sec-WebSocket-Accept", str(e))
        return
    checks.ok("ws.token", True, "", "101 Switching Protocols")
    try:
        ws.send_text(json.dumps({"type": "render", "seq": 5, "quality": "draft",
                                 "state": {"width": 5}}))
        op, msg = ws.recv(30)
        err = json.loads(msg) if op == 1 else None
        checks.ok("ws.error", err and err.get("type") == "error" and err.get("seq") == 5 and
                  "state.width" in err.get("message", ""),
                  '{"type": "error", "seq": 5, "message": naming state.width}',
                  msg if op == 1 else f"a binary message of {len(msg)} bytes")
        ws.send_text(json.dumps({"type": "render", "seq": 6, "quality": "draft",
                                 "state": {"width": 32, "height": 32}}))
        op, msg = ws.recv(60)
        header, image = None, b""
        if op == 2 and len(msg) >= 4:
            n = int.from_bytes(msg[:4], "little")
            header, image = json.loads(msg[4:4 + n]), msg[4 + n:]
        checks.ok("ws.frame", header and header.get("type") == "frame" and
                  header.get("seq") == 6 and (header.get("width"), header.get("height")) ==
                  (32, 32) and image[:3] == b"\xff\xd8\xff",
                  "a binary frame: seq 6, 32x32, a JPEG", json.dumps(header) if header else
                  (msg[:200] if op == 1 else f"{len(msg)} bytes"))
    except cdp.CDPError as e:
        checks.ok("ws.answer", False, "answers to two requests", str(e))
    finally:
        ws.close()


# --- the benchmark --------------------------------------------------------------------------


def percentile(xs, q):
    s = sorted(xs)
    return s[max(0, math.ceil(q * len(s)) - 1)] if s else None


def summary(ms, render_s, extra=None):
    d = {"n": len(ms), "median_ms": round(statistics.median(ms), 2) if ms else None,
         "p95_ms": round(percentile(ms, 0.95), 2) if ms else None,
         "mean_render_s": round(statistics.fmean(render_s), 4) if render_s else None}
    d.update(extra or {})
    return d


def orbit_cameras(scene, n, step_deg):
    """The scene's camera turned about the centre, about its up axis, step_deg per frame."""
    cam = scene["camera"]
    c = scene["centre_m"]
    u = cam["up"]
    un = math.sqrt(sum(x * x for x in u))
    u = [x / un for x in u]
    out = []
    for i in range(n):
        a = math.radians(step_deg * (i + 1))
        v = [e - cc for e, cc in zip(cam["eye_m"], c)]
        # Rodrigues: v cos a + (u x v) sin a + u (u . v)(1 - cos a)
        cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        dot = sum(x * y for x, y in zip(u, v))
        r = [v[k] * math.cos(a) + cross[k] * math.sin(a) + u[k] * dot * (1 - math.cos(a))
             for k in range(3)]
        out.append({"eye_m": [c[k] + r[k] for k in range(3)], "look_at_m": cam["look_at_m"],
                    "up": cam["up"], "fov_deg": cam["fov_deg"]})
    return out


REQUEST_BENCH_JS = """(async (reqs) => {
  const out = [];
  for (const r of reqs) out.push(await srfView.request(r.quality, r.patch));
  return out;
})"""


def request_bench(page, scene, side, quality, n):
    """n orbit steps, each one request of `quality` at side x side through the page's own socket
    (srfView.request): from sending to the frame drawn on #view."""
    reqs = [{"quality": quality, "patch": {"width": side, "height": side, "camera": cam}}
            for cam in orbit_cameras(scene, n, 1.0)]
    res = page.evaluate(f"({REQUEST_BENCH_JS})({json.dumps(reqs)})", await_promise=True,
                        timeout=600)
    if not res or any(r is None for r in res):
        raise Fatal(f"bench: srfView.request answered {res!r:.200}")
    return summary([r["ms"] for r in res], [r["render_s"] for r in res],
                   {"via": "srfView.request: the page's socket, request sent to frame drawn",
                    "quality": quality, "frame": [res[0]["width"], res[0]["height"]]})


def drag_bench(page, steps, pace_s):
    """Orbit drag on the canvas; pace_s None: each move after the last one's frame."""
    box = element_box(page, "#view")
    cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
    start = None
    for dx, dy in ((0, 0), (0, -0.3), (0, 0.3), (-0.3, 0), (0.3, 0), (0.3, 0.3), (-0.3, -0.3)):
        x, y = cx + dx * box[2], cy + dy * box[3]
        at = hit(page, x, y)
        if at and (at.startswith("canvas#view") or at.startswith("svg#handles")):
            start = (x - 0.25 * box[2], y) if x - 0.25 * box[2] > box[0] else (x, y)
            if hit(page, *start) not in (at,):
                start = (x, y)
            break
    if start is None:
        raise Fatal(f"bench: expected a spot of #view that takes the mouse; found none "
                    f"(canvas {box})")
    step = min(4.0, 0.5 * box[2] / steps)
    n_lat0 = page.evaluate("srfView.latencies.length")
    n_fr0 = page.evaluate("srfView.frames.length")
    x, y = start
    page.mouse("mousePressed", x, y)
    t_next = time.monotonic()
    for i in range(steps):
        x += step
        n_fr = page.evaluate("srfView.frames.length") if pace_s is None else 0
        page.mouse("mouseMoved", x, y, buttons=1)
        if pace_s is None:
            # The draft's frame (or, when the draft waited past the page's 150 ms, the full
            # request that replaced it).
            page.wait_for(f"srfView.frames.length > {n_fr}", timeout=30, interval=0.005,
                          what="a frame after the drag step")
        else:
            t_next += pace_s
            time.sleep(max(0.0, t_next - time.monotonic()))
    page.mouse("mouseReleased", x, y)
    # Let the last drafts and the full frame arrive.
    wait_settled(page, n_fr0, what="bench drag")
    lat = page.evaluate(f"srfView.latencies.slice({n_lat0})")
    frames = page.evaluate(f"srfView.frames.slice({n_fr0})")
    drafts = [f for f in frames if f.get("quality") == "draft"]
    sizes = sorted({(f.get("width"), f.get("height")) for f in drafts})
    return summary(lat, [f["render_s"] for f in drafts if f.get("render_s") is not None],
                   {"via": "orbit drag on #view (Input.dispatchMouseEvent), srfView.latencies: "
                           "input event to the frame on the canvas",
                    "quality": "draft", "moves": steps,
                    "pace_ms": None if pace_s is None else round(pace_s * 1000),
                    "draft_frames": len(drafts), "frame": list(sizes[0]) if sizes else None})


def bench(args, page, scene):
    n = args.bench_frames
    out = {"draft_drag_paced": drag_bench(page, n, 0.05),
           "draft_drag_each": drag_bench(page, n, None)}
    sides = {}
    for side in (256, 512):
        sides[str(side)] = {"full": request_bench(page, scene, side, "full", n // 2)}
    for name, d in out.items():
        if d["frame"] and d["frame"][0] in (256, 512) and d["frame"] == [d["frame"][0]] * 2:
            sides[str(d["frame"][0])][name] = d
        else:
            sides.setdefault("draft", {})[name] = d
    return sides


# --- main -----------------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--srf", required=True, help="the srf program")
    ap.add_argument("--root", required=True, help="the repository (configs/)")
    ap.add_argument("--scan", help="a built scan to view (default: a tiny simulated one)")
    ap.add_argument("--anim", default=ANIM, help=f"the animation, relative to --root ({ANIM})")
    ap.add_argument("--screenshot", help="save a screenshot of the page here (PNG)")
    ap.add_argument("--bench", help="measure latencies, write them here (JSON)")
    ap.add_argument("--bench-frames", type=int, default=60, help="drag steps per run (60)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch directory")
    args = ap.parse_args()
    srf = os.path.abspath(args.srf)
    root = os.path.abspath(args.root)
    anim = os.path.join(root, args.anim)
    try:
        cdp.find_chromium()
    except cdp.CDPError as e:
        print(f"view browser test: skipped, {e}")
        return SKIP
    checks = Checks()
    scratch = tempfile.mkdtemp(prefix="srf-view-test-")
    server = None
    results = {}
    try:
        if args.scan:
            scan = os.path.abspath(args.scan)
            if not os.path.isfile(os.path.join(scan, "scan.json")):
                raise Fatal(f"--scan {scan}: expected a scan folder (scan.json), there is none")
            print(f"      scan {scan}", flush=True)
        else:
            scan, t = make_scan(srf, root, scratch, big=bool(args.bench))
            print(f"      scan {'configs/rigs/sim-small.yaml' if args.bench else 'tiny'} "
                  f"simulated and built in {t:.1f} s", flush=True)
        still_dir = os.path.join(scratch, "still")
        t = run_srf(srf, ["-q", "render", scan, "--anim", anim, "--frame", "0", "--out",
                          still_dir], scratch, 600)
        with open(os.path.join(still_dir, "still.png"), "rb") as f:
            still_png = f.read()
        print(f"      srf render --frame 0: {t:.1f} s", flush=True)

        t = time.monotonic()
        server = Server(srf, scan, anim, scratch, timeout=60)
        print(f"      srf view serves {server.url.split('?')[0]} "
              f"({time.monotonic() - t:.1f} s)", flush=True)

        # Token checks.
        base = f"http://127.0.0.1:{server.port}"
        wrong = secrets.token_hex(16)
        for name, path in (("token.missing", "/"), ("token.wrong", f"/?token={wrong}"),
                           ("token.missing-js", "/app.js"),
                           ("token.missing-scene", "/api/scene")):
            status, body = http_get(base + path)
            checks.ok(name, status == 403, f"GET {path.split('?')[0]} -> 403",
                      f"{status} {body[:100].decode('utf-8', 'replace').strip()!r}")
        status, body = http_get(f"{base}/api/scene?token={server.token}")
        scene = None
        try:
            scene = json.loads(body)
        except ValueError:
            pass
        checks.ok("token.scene", status == 200 and isinstance(scene, dict) and "state" in scene
                  and scene.get("lights"), "GET /api/scene?token=T -> 200, the scene JSON with "
                  "its state and lights", f"{status} {body[:160].decode('utf-8', 'replace')}")
        if not isinstance(scene, dict) or not scene.get("lights"):
            raise Fatal("the scene: no point lights to drag, or no scene")
        print(f"      scene {scene.get('scan')}: {scene.get('width')}x{scene.get('height')}, "
              f"{scene.get('frames')} frames, {len(scene.get('lights', []))} light(s), "
              f"warps {[w.get('type') for w in scene.get('warps', [])]}", flush=True)

        socket_checks(checks, server)
        results = browser_checks(args, checks, server, scene, still_png, scratch)

        alive = server.proc.poll() is None
        checks.ok("server.alive", alive, "srf view still running after the checks",
                  "running" if alive else f"exited with {server.proc.returncode}:\n"
                  f"{server.output()}")
    except (Fatal, cdp.CDPError) as e:
        print(f"FAIL  {e}", flush=True)
        checks.failures.append("fatal")
        if server:
            print(f"      srf view's output:\n{server.output()}", flush=True)
    finally:
        if server:
            rc, how = server.stop()
            if not checks.ok("server.exit", rc == 0, "srf view exits 0 on SIGTERM",
                             f"{how}, exit code {rc}" + (f" (signal {-rc})" if rc < 0 else "")):
                print(f"      srf view's output:\n{server.output()}", flush=True)
        if args.keep:
            print(f"      scratch kept: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)

    if args.bench and "bench" in results:
        nproc = os.cpu_count()
        cpu = ""
        try:
            with open("/proc/cpuinfo", encoding="utf-8") as f:
                cpu = next((ln.split(":", 1)[1].strip() for ln in f
                            if ln.startswith("model name")), "")
        except OSError:
            pass
        doc = {"machine": {"nproc": nproc, "cpu": cpu, "browser": results.get("browser")},
               "scan": os.path.abspath(args.scan) if args.scan else
               "configs/rigs/sim-small.yaml (simulated, built)",
               "scene": {"width": scene["width"], "height": scene["height"],
                         "animation": scene.get("animation")},
               "sides": results["bench"]}
        with open(args.bench, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
            f.write("\n")
        parts = []
        for side, modes in results["bench"].items():
            for name, d in modes.items():
                parts.append(f"{side} {name}: median {d['median_ms']} ms, p95 {d['p95_ms']} ms, "
                             f"render {d['mean_render_s']} s (n {d['n']})")
        print(f"bench ({nproc} cores) -> {args.bench}\n  " + "\n  ".join(parts))

    total = time.monotonic() - checks.t0
    if checks.failures:
        print(f"view browser test: {len(checks.failures)} failed "
              f"({', '.join(checks.failures)}), {total:.1f} s")
        return 1
    print(f"view browser test: all checks passed, {total:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
