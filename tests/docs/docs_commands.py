#!/usr/bin/env python3
"""Runs the command lines that README.md and docs/*.md show, so the docs cannot drift.

Every `srf ...` line inside a fenced code block is taken, with its continuation lines, in the
order the page shows them. Placeholders (R, RIG.yaml, SCAN, A, DIR, ...) become the simulated
small rig, a scan folder, an animation and folders of a scratch directory; optional groups
`[...]` of a synopsis are left out and `a|b` takes `a`.

A line is *run* when it takes seconds on the simulated rig: `--help` and `--version` forms, dry
runs, `rig show`, `hw list`, `hw check`, `sim render`, `image ...`, `bench --suite intrinsics`,
and verify, build, render, report, `sim compare` and `scan info` of a scan, which run on a truth
scan of 8 views of 64 × 64 pixels under 2 lamps made first (`srf sim scan`, `srf build`).
Every other line (a capture, a calibration, the whole chain) is *parsed*: srf runs
with SRF_PARSE_ONLY=1, which parses the line, checks every flag and value and exits without
running the command. A transcript line (`$ srf ...`) followed by `srf: error: ...` must fail with
that message.

Each line it ran or parsed is listed with its page and line number in --log (and on stdout);
any line that fails is reported with what srf printed, and the exit code is 1.
"""

import argparse
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile

# README.md last: its table names files that the guide's lines make (truth.exr). The lines of the
# cluster and hardware pages are parsed only: they loop over shards or need devices.
PAGES = ["docs/GUIDE.md", "docs/CLUSTER.md", "docs/HARDWARE.md", "README.md"]
RUN_PAGES = ["docs/GUIDE.md", "README.md"]

# Debian's chessboard images (opencv-doc), the intrinsics lines' `--images` folder.
CHESSBOARDS = "/usr/share/doc/opencv-doc/examples/data"

# Placeholders as the docs write them, and what they stand for here. Paths are relative to the
# scratch directory, which holds a link `configs` to the repository's configs/.
RIG = "configs/rigs/sim-small.yaml"
PLACEHOLDERS = {
    "R": RIG,
    "$R": RIG,
    "RIG": RIG,
    "RIG.yaml": RIG,
    "sim-tiny.yaml": RIG,
    "FILE": RIG,
    "SCAN": "scans/doc",
    "scans/small": "scans/doc",
    "scans/tiny": "scans/doc",
    "A": "configs/anims/orbit_rgb.yaml",
    "DIR": "frames",
    "I/N": "0/2",
    "N": "2",
    "K": "1",
    "F": "truth.exr",
    "F.exr": "truth.exr",
    "IN.exr": "truth.exr",
    "OUT.png": "truth.png",
    "C:T": "cam2:3",
    "J": "9",
    "H": "0.1",
    "D": "10",
    "S": "0",
    "STAGE": "build",
    "NAME": "intrinsics",
}

# A placeholder that stands for something else after this flag.
AFTER_FLAG = {("--images", "DIR"): "shots/cam0", ("--bench", "DIR"): "bench"}

# Subcommands that take seconds on the simulated rig (the first words after `srf`); those after
# the blank line read a scan, and run on the tiny scan that prepare() makes.
FAST = [
    ["rig", "show"],
    ["hw", "list"],
    ["hw", "check"],
    ["sim", "render"],
    ["image", "info"],
    ["image", "tonemap"],

    ["verify"],
    ["build"],
    ["render"],
    ["sim", "compare"],
    ["report"],
    ["scan", "info"],
]


def shown_lines(page_path):
    """(line number, command text, expected error or None) for each srf line in a code block."""
    with open(page_path, encoding="utf-8") as f:
        lines = f.read().split("\n")
    out = []
    in_block = False
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            in_block = not in_block
            i += 1
            continue
        m = re.match(r"^\s*(\$ )?(srf\s.*|[A-Z_]+=\S+)$", line) if in_block else None
        if not m:
            i += 1
            continue
        start = i + 1
        text = strip_comment(m.group(2))
        # A line ending in `\`, or a synopsis whose next line starts with spaces and `[`.
        while i + 1 < len(lines) and (text.endswith("\\") or
                                      re.match(r"^\s+\[", lines[i + 1])):
            text = text.rstrip("\\").rstrip() + " " + strip_comment(lines[i + 1].strip())
            i += 1
        expected_error = None
        if m.group(1):  # a transcript: the lines up to the next `$ ` are what srf printed
            j = i + 1
            while j < len(lines) and not lines[j].startswith("$ ") and \
                    not lines[j].startswith("```"):
                if lines[j].startswith("srf: error:"):
                    expected_error = lines[j]
                j += 1
        out.append((start, text.strip(), expected_error))
        i += 1
    if os.path.basename(page_path) == "README.md":
        for number, line in enumerate(lines, 1):  # the table of commands: its first column
            cells = re.split(r"(?<!\\)\|", line)
            if len(cells) < 3 or cells[0].strip():
                continue
            for span in re.findall(r"`(srf [^`]*)`", cells[1]):
                out.append((number, span.replace("\\|", "|"), None))
    return out


def strip_comment(text):
    at = text.find("  #")
    return (text[:at] if at >= 0 else text).rstrip()


def expand(text, env):
    """The words of a shown line with its placeholders and shell variables replaced."""
    if re.match(r"^[A-Z_]+=\S+$", text):
        return None
    text = re.sub(r"\[[^\[\]]*\](\.\.\.)?", "", text)  # optional groups of a synopsis
    words = []
    for word in shlex.split(text):
        if word == "...":
            continue
        if "|" in word and not word.startswith("-"):
            word = word.split("|")[0]
        for name, value in env.items():
            word = word.replace("$" + name, value)
        if words and (words[-1], word) in AFTER_FLAG:
            word = AFTER_FLAG[(words[-1], word)]
        elif word in PLACEHOLDERS:
            word = PLACEHOLDERS[word]
        elif "/" in word and not word.startswith("-"):  # DIR/anim.mp4, 0/N
            word = "/".join(PLACEHOLDERS.get(p, p) if p in ("DIR", "N", "SCAN") else p
                            for p in word.split("/"))
        words.append(word)
    return words


def is_fast(words, scratch):
    args = words[1:]
    if args[:2] == ["calibrate", "intrinsics"] and "--images" in args:
        images = os.path.join(scratch, args[args.index("--images") + 1])
        return os.path.isdir(images) and len(os.listdir(images)) > 0
    if any(a in ("--help", "-h", "--version", "--dry-run") for a in args):
        return True
    plain = [a for a in args if not a.startswith("-")]
    if any(plain[:len(f)] == f for f in FAST):
        return True
    return plain[:1] == ["bench"] and "intrinsics" in args


def tiny_rig_yaml(side=64, cameras=2, steps=4, lamps=2):
    """The small rig's shape at a few views and pixels (tests/render/sim_scan_fixture.h)."""
    f, c = 800.0 * side / 256, 0.5 * (side - 1)
    y = "rig: {name: sim-docs, backend: sim}\ncameras:\n"
    for i in range(cameras):
        el = math.radians(10 + 60.0 * i / max(1, cameras - 1))
        y += (f"  - {{id: cam{i}, width: {side}, height: {side}, pixel_format: RGB16, "
              f"bit_depth: 12, intrinsics: {{fx: {f}, fy: {f}, cx: {c}, cy: {c}}}, "
              f"cam_from_rig: {{eye_m: [{math.cos(el):.4f}, 0, {0.1 + math.sin(el):.4f}], "
              f"look_at: [0, 0, 0.1]}}, exposure_min_us: 20, exposure_max_us: 500000, "
              f"readout_s: 0.03}}\n")
    y += (f"turntable: {{steps: {steps}, steps_per_rev: 3200, set_step_mode: true, "
          f"gear_ratio: 18, speed_deg_s: 20, accel_deg_s2: 40}}\nlamps:\n")
    for j in range(lamps):
        y += (f"  - {{id: lamp{j}, line: {{chip: simchip0, offset: {j}}}, "
              f"elevation_deg: {10 + 60.0 * j / max(1, lamps - 1)}, azimuth_deg: 30, "
              f"distance_m: 1.5}}\n")
    return y + "sim: {scene: doll, seed: 1, samples_per_pixel: 1}\n"


def prepare(srf, scratch, repo):
    """The scratch directory: configs/, the folders the lines name, and a tiny built scan."""
    os.symlink(os.path.join(repo, "configs"), os.path.join(scratch, "configs"))
    for d in ("scans", "scans/truth", "frames", "intr", "shots/cam0", "bench"):
        os.makedirs(os.path.join(scratch, d), exist_ok=True)
    if os.path.isdir(CHESSBOARDS):
        for name in sorted(os.listdir(CHESSBOARDS)):
            if re.match(r"^left\d+\.jpg$", name):
                shutil.copy(os.path.join(CHESSBOARDS, name), os.path.join(scratch, "shots/cam0"))
    with open(os.path.join(scratch, "docs-rig.yaml"), "w", encoding="utf-8") as f:
        f.write(tiny_rig_yaml())
    for line in (["-q", "sim", "scan", "--rig", "docs-rig.yaml", "--out", "scans/doc"],
                 ["-q", "build", "scans/doc"]):
        subprocess.run([srf] + line, cwd=scratch, check=True, stdin=subprocess.DEVNULL)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--srf", required=True, help="the srf program to run")
    ap.add_argument("--root", required=True, help="the repository")
    ap.add_argument("--log", help="write the list of lines run and parsed here")
    args = ap.parse_args()

    failures = []
    report = []
    with tempfile.TemporaryDirectory(prefix="srf-docs-") as scratch:
        prepare(args.srf, scratch, args.root)
        for page in PAGES:
            env = {}
            for number, text, expected_error in shown_lines(os.path.join(args.root, page)):
                m = re.match(r"^([A-Z_]+)=(\S+)$", text)
                if m:
                    env[m.group(1)] = m.group(2)
                    continue
                words = expand(text, env)
                fast = page in RUN_PAGES and is_fast(words, scratch)
                mode = "run" if (fast or expected_error) else "parse"
                proc_env = dict(os.environ)
                if mode == "parse":
                    proc_env["SRF_PARSE_ONLY"] = "1"
                proc = subprocess.run([args.srf] + words[1:], cwd=scratch, env=proc_env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, timeout=120, text=True)
                where = f"{page}:{number}"
                shown = " ".join(shlex.quote(w) for w in words)
                report.append(f"{mode:5} {where}: {shown}")
                if expected_error:
                    if proc.returncode == 0 or expected_error not in proc.stdout:
                        failures.append(f"{where}: {text}\n  expected: {expected_error}\n"
                                        f"  exit {proc.returncode}:\n{proc.stdout}")
                elif proc.returncode != 0:
                    failures.append(f"{where}: {text}\n  ran: {shown}\n"
                                    f"  exit {proc.returncode}:\n{proc.stdout}")
    listing = "\n".join(report) + "\n"
    if args.log:
        with open(args.log, "w", encoding="utf-8") as f:
            f.write(listing)
    sys.stdout.write(listing)
    runs = sum(1 for r in report if r.startswith("run"))
    print(f"docs: {len(report)} command lines, {runs} run, {len(report) - runs} parsed, "
          f"{len(failures)} failed")
    for f in failures:
        print("FAILED " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
