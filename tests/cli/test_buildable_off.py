#!/usr/bin/env python3
"""Issue 20: a job without any buildable key gives the file pkmx wrote before the buildable
measures existed, bit for bit in every dataset and attribute (tests/data/buildable-off.h5, written by that pkmx from
tests/data/buildable-off.toml copied to job.toml, `pkmx explore job.toml -o out.h5 -q` in its
folder); the same job with link widths and a resolution gains the buildable columns and the
15 status names, and keeps every other dataset's shape.

Usage: test_buildable_off.py PKMX SOURCE_DIR"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py

PKMX, SOURCE = sys.argv[1], sys.argv[2]
DATA = os.path.join(SOURCE, "tests", "data")


def explore(folder, text):
    with open(os.path.join(folder, "job.toml"), "w") as f:
        f.write(text)
    subprocess.run([PKMX, "explore", "job.toml", "-o", "out.h5", "-q"], cwd=folder, check=True)
    return os.path.join(folder, "out.h5")


class BuildableOff(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp()
        with open(os.path.join(DATA, "buildable-off.toml")) as f:
            self.text = f.read()

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def test_off_is_the_old_file_bit_for_bit(self):
        # Every dataset's bytes, type, shape, chunks and filters and every attribute; the file's
        # own bytes also hold HDF5's object times, which differ from run to run.
        out = explore(self.tmp, self.text)
        version = subprocess.run([PKMX, "--version"], capture_output=True, text=True, check=True).stdout.split()[1]

        def same_attrs(x, y):
            self.assertEqual(sorted(x.attrs.keys()), sorted(y.attrs.keys()), x.name)
            for k in x.attrs:
                if k == "pkmx_version":
                    self.assertEqual(x.attrs[k].decode() if isinstance(x.attrs[k], bytes) else x.attrs[k], version)
                    continue
                va, vb = x.attrs[k], y.attrs[k]
                self.assertEqual(repr(va), repr(vb), f"{x.name} attribute {k}")

        def walk(g, h):
            self.assertEqual(sorted(g.keys()), sorted(h.keys()), g.name)
            same_attrs(g, h)
            for k in g:
                if isinstance(g[k], h5py.Group):
                    walk(g[k], h[k])
                    continue
                d, e = g[k], h[k]
                self.assertEqual((d.dtype, d.shape, d.chunks, d.compression, d.compression_opts, d.shuffle),
                                 (e.dtype, e.shape, e.chunks, e.compression, e.compression_opts, e.shuffle), d.name)
                if d.shape is not None and 0 not in d.shape:
                    self.assertEqual(d[()].tobytes(), e[()].tobytes(), d.name)
                same_attrs(d, e)

        with h5py.File(out) as a, h5py.File(os.path.join(DATA, "buildable-off.h5")) as b:
            walk(a, b)

    def test_on_adds_the_columns_and_statuses(self):
        text = self.text.replace("[design.crank]\n", "[design.crank]\nwidth = 0.015\nresolution = 4e-4\n")
        out = explore(self.tmp, text)
        with h5py.File(out) as f:
            self.assertEqual(len(f.attrs["status_names"]), 15)
            g = f["studies"]["3(P)RRR-21"]
            extra = [e.decode() for e in g.attrs["extra_columns"]]
            for name in ("min_clearance", "min_link_clearance", "elbow_min_1", "platform_joint_max_3",
                         "max_position_error", "max_orientation_error", "min_dexterity", "max_motor_speed",
                         "max_motor_acceleration", "footprint_width", "footprint_height", "footprint_area"):
                self.assertIn(name, extra)
                self.assertEqual(g[name].shape, g["status"].shape)
                self.assertIn("units", g[name].attrs)

    def test_on_does_not_depend_on_the_thread_count(self):
        # The batch route's tables are built in parallel; every value is the same for 1 and 2
        # threads (all modes, so that kept modes fall back to others).
        text = self.text.replace("[design.coupler]\n", "[design.coupler]\nwidth = 0.015\n")
        text = text.replace("[design.crank]\n", "[design.crank]\nwidth = 0.01\nresolution = 4e-4\n")
        text = text.replace('mode = "-++"', 'mode = "all"')
        with open(os.path.join(self.tmp, "job.toml"), "w") as f:
            f.write(text)
        for n in ("1", "2"):
            subprocess.run([PKMX, "explore", "job.toml", "-o", f"t{n}.h5", "-q", "--threads", n], cwd=self.tmp,
                           check=True)
        with h5py.File(os.path.join(self.tmp, "t1.h5")) as a, h5py.File(os.path.join(self.tmp, "t2.h5")) as b:
            g, h = a["studies"]["3(P)RRR-21"], b["studies"]["3(P)RRR-21"]
            self.assertIn("min_clearance", g)
            for k in g:
                if isinstance(g[k], h5py.Dataset) and g[k].shape and 0 not in g[k].shape:
                    self.assertEqual(g[k][()].tobytes(), h[k][()].tobytes(), k)

    def test_export_refuses_an_interfering_design(self):
        # Couplers in one plane with the platform: the paper's torque-optimal mode has two
        # couplers crossing, so rows interfere (status 6); export refuses them with exit 3.
        text = self.text.replace("[design.coupler]\n", "[design.coupler]\nwidth = 0.015\n")
        out = explore(self.tmp, text)
        with h5py.File(out) as f:
            g = f["studies"]["3(P)RRR-21"]
            names = [n.decode() for n in f.attrs["status_names"]]
            status = g["status"][()]
        rows = [i for i, s in enumerate(status) if names[s] == "interference"]
        self.assertTrue(rows)
        r = subprocess.run([PKMX, "export", "out.h5", "--index", f"3(P)RRR-21:{rows[0]}", "-o", "exp"],
                           cwd=self.tmp, capture_output=True, text=True)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("interference", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "exp")))
        # A feasible design of a buildable study is exported: the export's re-check along its own
        # (finer) path passes.
        text = self.text.replace("[design.crank]\n", "[design.crank]\nwidth = 0.001\n")
        out = explore(self.tmp, text.replace('mode = "-++"', 'mode = "all"'))
        r = subprocess.run([PKMX, "export", "out.h5", "--best", "3(P)RRR-21", "-o", "exp2", "--rate", "500"],
                           cwd=self.tmp, capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_export_refuses_a_joint_outside_the_machine_ranges(self):
        # [machine] elbow_range / platform_joint_range describe the real joints: checked by the
        # export along its path for any offline design, buildable study or not (exit 3).
        def export(machine, name):
            explore(self.tmp, self.text + "\n[machine]\n" + machine)
            return subprocess.run([PKMX, "export", "out.h5", "--best", "3(P)RRR-21", "-o", name],
                                  cwd=self.tmp, capture_output=True, text=True)
        r = export("elbow_range = [0, 1]\n", "narrow")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("pkmx: refused: machine.elbow_range: leg ", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "narrow")))
        r = export("platform_joint_range = [-1, 0]\n", "narrow2")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("pkmx: refused: machine.platform_joint_range: leg ", r.stderr)
        r = export("elbow_range = [-720, 720]\nplatform_joint_range = [-720, 720]\n", "wide")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(self.tmp, "wide", "machine.json")) as f:
            limits = json.load(f)["limits"]
        self.assertEqual(limits["elbow_range"], [-720.0, 720.0])
        self.assertEqual(limits["platform_joint_range"], [-720.0, 720.0])
        self.assertEqual(limits["sources"]["elbow_range"], "job")
        # The command line wins over [machine]: narrow there refuses the wide job's design,
        # wide there exports the narrow job's; machine.json records what was checked.
        def export_cli(name, *args):
            return subprocess.run([PKMX, "export", "out.h5", "--best", "3(P)RRR-21", "-o", name, *args],
                                  cwd=self.tmp, capture_output=True, text=True)
        r = export_cli("cli-narrow", "--elbow-range", "0,1")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("pkmx: refused: machine.elbow_range: leg ", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "cli-narrow")))
        explore(self.tmp, self.text + "\n[machine]\nelbow_range = [0, 1]\n")
        r = export_cli("cli-wide", "--elbow-range=-360,360", "--platform-joint-range=-400,400")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(self.tmp, "cli-wide", "machine.json")) as f:
            limits = json.load(f)["limits"]
        self.assertEqual(limits["elbow_range"], [-360.0, 360.0])
        self.assertEqual(limits["platform_joint_range"], [-400.0, 400.0])
        self.assertEqual(limits["sources"]["elbow_range"], "command line")
        explore(self.tmp, self.text)
        r = export_cli("none")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(self.tmp, "none", "machine.json")) as f:
            limits = json.load(f)["limits"]
        self.assertIsNone(limits["elbow_range"])
        self.assertEqual(limits["sources"]["platform_joint_range"], "not given")
        for bad in ("10,-10", "10", "a,b", "0,inf"):
            r = export_cli("bad", "--elbow-range=" + bad)
            self.assertEqual(r.returncode, 2, bad + ": " + r.stderr)
            self.assertIn("--elbow-range: expected MIN,MAX in degrees", r.stderr)
        # A bad range fails the job like any bad [machine] key (exit 2).
        with open(os.path.join(self.tmp, "bad.toml"), "w") as f:
            f.write(self.text + "\n[machine]\nelbow_range = [10, -10]\n")
        r = subprocess.run([PKMX, "explore", "bad.toml", "-o", "bad.h5"], cwd=self.tmp, capture_output=True, text=True)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("machine.elbow_range", r.stderr)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
