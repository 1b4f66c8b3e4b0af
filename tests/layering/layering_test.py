#!/usr/bin/env python3
"""scripts/check_layering on its fixture (tests/layering/fixture/: a tiny source tree whose
calibrate/calibrate.cc:3 includes build/hull.h, the one forbidden edge): it must fail naming that
file, line and edge, and pass once the line is gone; and on variants of the fixture: render
(which reads the scan's files through scan/) including a build header, core including another
folder, and a folder without a rule."""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
CHECKER = os.path.join(HERE, "..", "..", "scripts", "check_layering")
RULES = os.path.join(HERE, "allowed_includes.txt")
FIXTURE = os.path.join(HERE, "fixture")
PLANTED = ('calibrate/calibrate.cc:3: calibrate -> build: #include "build/hull.h" is not allowed '
           "(calibrate may include: core scan)")


def check(root):
    r = subprocess.run([sys.executable, CHECKER, "--root", root, "--rules", RULES],
                       capture_output=True, text=True)
    return r.returncode, r.stdout.splitlines()


class Layering(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="srf_layering_")
        self.tree = os.path.join(self.tmp, "tree")
        shutil.copytree(FIXTURE, self.tree)

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def edit(self, rel, old, new):
        p = os.path.join(self.tree, rel)
        with open(p) as f:
            text = f.read()
        self.assertIn(old, text)
        with open(p, "w") as f:
            f.write(text.replace(old, new))

    def test_planted_include_fails_naming_file_line_and_edge(self):
        code, lines = check(FIXTURE)
        self.assertEqual(code, 1)
        self.assertEqual(lines, [PLANTED])

    def test_fixture_without_the_planted_include_passes(self):
        self.edit("calibrate/calibrate.cc", '#include "build/hull.h"\n', "")
        self.assertEqual(check(self.tree), (0, []))

    def test_render_may_read_the_scan_but_not_build_headers(self):
        self.edit("calibrate/calibrate.cc", '#include "build/hull.h"\n', "")
        self.edit("render/render.h", '#include "core/util.h"\n',
                  '#include "core/util.h"\n#include "build/hull.h"\n')
        code, lines = check(self.tree)
        self.assertEqual(code, 1)
        self.assertEqual(len(lines), 1)
        self.assertTrue(lines[0].startswith(
            'render/render.h:4: render -> build: #include "build/hull.h" is not allowed'), lines)

    def test_core_may_include_no_other_folder(self):
        self.edit("core/util.h", "inline int", '#include "render/render.h"\ninline int')
        code, lines = check(self.tree)
        self.assertEqual(code, 1)
        self.assertIn('core/util.h:3: core -> render: #include "render/render.h" is not allowed '
                      "(core may include: nothing but itself)", lines)

    def test_a_folder_without_a_rule_fails(self):
        self.edit("calibrate/calibrate.cc", '#include "build/hull.h"\n', "")
        os.makedirs(os.path.join(self.tree, "newstage"))
        with open(os.path.join(self.tree, "newstage", "stage.cc"), "w") as f:
            f.write('#include "core/util.h"\n')
        code, lines = check(self.tree)
        self.assertEqual(code, 1)
        self.assertEqual(len(lines), 1)
        self.assertTrue(lines[0].startswith("newstage/stage.cc:1: folder newstage/ has no line"),
                        lines)


if __name__ == "__main__":
    unittest.main(verbosity=2)
