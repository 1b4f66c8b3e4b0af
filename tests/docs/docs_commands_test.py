#!/usr/bin/env python3
"""The docs test's own checks: what it takes from a page, and that a drifted line fails."""

import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import docs_commands  # noqa: E402

SRF = None

PAGE = """# A page

```sh
R=configs/rigs/sim-small.yaml
srf rig show --rig $R          # a comment
srf render SCAN --anim A --out DIR --frames 0:2 \\
    --exposure -9
srf run --rig R --out SCAN [--anim A] [--from STAGE]
        [--sim-speed N]
```

Prose with `srf build SCAN` inline is not a command line.

```
$ srf acquire --resume scans/tiny --bracket adaptive
srf: error: something it printed
```
"""


class ShownLines(unittest.TestCase):
    def test_takes_block_lines_with_continuations_and_transcripts(self):
        with tempfile.NamedTemporaryFile("w", suffix=".md", delete=False) as f:
            f.write(PAGE)
        try:
            lines = docs_commands.shown_lines(f.name)
        finally:
            os.unlink(f.name)
        self.assertEqual([n for n, _, _ in lines], [4, 5, 6, 8, 15])
        self.assertEqual(lines[1][1], "srf rig show --rig $R")
        self.assertEqual(lines[2][1],
                         "srf render SCAN --anim A --out DIR --frames 0:2 --exposure -9")
        self.assertEqual(lines[4][2], "srf: error: something it printed")
        self.assertIsNone(lines[2][2])

    def test_expands_placeholders_and_drops_optional_groups(self):
        env = {"R": "configs/rigs/sim-small.yaml"}
        self.assertEqual(docs_commands.expand("srf rig show --rig $R", env),
                         ["srf", "rig", "show", "--rig", "configs/rigs/sim-small.yaml"])
        self.assertEqual(
            docs_commands.expand("srf run --rig R --out SCAN [--anim A] [--set K=V]...", env),
            ["srf", "run", "--rig", "configs/rigs/sim-small.yaml", "--out", "scans/doc"])
        self.assertEqual(docs_commands.expand("srf bench --suite NAME|all --out DIR", env),
                         ["srf", "bench", "--suite", "intrinsics", "--out", "frames"])
        self.assertEqual(docs_commands.expand("srf render --shard 0/N --video DIR/a.mp4", env),
                         ["srf", "render", "--shard", "0/2", "--video", "frames/a.mp4"])


class ParseOnly(unittest.TestCase):
    """SRF_PARSE_ONLY=1 must still refuse what the parser refuses, or the test could not fail."""

    def run_srf(self, *args):
        env = dict(os.environ, SRF_PARSE_ONLY="1")
        return subprocess.run([SRF] + list(args), env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)

    def test_a_known_line_parses(self):
        self.assertEqual(self.run_srf("hw", "list").returncode, 0)

    def test_a_removed_flag_fails(self):
        r = self.run_srf("hw", "list", "--no-such-flag")
        self.assertEqual(r.returncode, 2, r.stdout)
        self.assertIn("--no-such-flag", r.stdout)

    def test_an_unknown_command_fails(self):
        self.assertEqual(self.run_srf("rendr", "x").returncode, 2)


if __name__ == "__main__":
    SRF = sys.argv.pop(1)
    unittest.main()
