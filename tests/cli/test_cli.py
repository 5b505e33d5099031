#!/usr/bin/python3
"""End-to-end tests of the pkmx command line: explore, summary, inspect, error handling, and
the HDF5 layout document checked against a real file with h5py.

usage: test_cli.py PKMX SOURCE_DIR [unittest args]"""
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import h5py
import numpy as np

PKMX = sys.argv[1]
SOURCE = sys.argv[2]
SMALL = os.path.join(SOURCE, "tests", "cli", "small.toml")


def read(path):
    with open(path) as f:
        return f.read()


def run(*args, **kw):
    return subprocess.run([PKMX, *args], capture_output=True, text=True, **kw)


class Base(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="pkmx-cli-")

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def path(self, name):
        return os.path.join(self.dir, name)

    def explore(self, job=SMALL, out="out.h5", *extra):
        r = run("explore", job, "-o", self.path(out), "--quiet", *extra)
        self.assertEqual(r.returncode, 0, r.stderr)
        return self.path(out)


class Explore(Base):
    def test_threads_give_identical_files(self):
        one = self.explore(SMALL, "one.h5", "--threads", "1", "--block", "16")
        two = self.explore(SMALL, "two.h5", "--threads", "2", "--block", "16")
        if shutil.which("h5diff") is None:
            self.skipTest("h5diff not installed")
        r = subprocess.run(["h5diff", "-r", one, two], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stdout[-2000:])

    def test_h5dump_reads_the_file(self):
        out = self.explore()
        if shutil.which("h5dump") is None:
            self.skipTest("h5dump not installed")
        r = subprocess.run(["h5dump", "-H", out], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("peak_torque", r.stdout)

    def test_summary_json_matches_the_datasets(self):
        out = self.explore()
        r = run("summary", out, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        studies = json.loads(r.stdout)
        self.assertEqual([s["study"] for s in studies], ["3RRR", "3(P)RRR"])
        with h5py.File(out) as f:
            for s in studies:
                self.assertEqual(set(s), {"study", "index", "offsets", "mode", "max_torque", "min_type2_margin",
                                          "feasible_count", "total_count"})
                g = f["studies"][s["study"]]
                status, peak = g["status"][:], g["peak_torque"][:]
                self.assertEqual(s["total_count"], len(status))
                self.assertEqual(s["feasible_count"], int((status == 0).sum()))
                feasible = np.where(status == 0)[0]
                best = int(feasible[np.argmin(peak[feasible])])
                self.assertEqual(s["index"], best)
                self.assertEqual(s["max_torque"], peak[best])
                self.assertEqual(s["offsets"], list(g["offsets"][best]))
                self.assertEqual(s["mode"], f.attrs["mode_names"][g["mode"][best]].decode())
                self.assertEqual(int(g.attrs["best_index"]), best)
        table = run("summary", out)
        self.assertEqual(table.returncode, 0)
        self.assertIn("3(P)RRR", table.stdout)

    def test_dry_run_counts_and_writes_nothing(self):
        r = run("explore", SMALL, "--dry-run", "-o", self.path("x.h5"))
        self.assertEqual(r.returncode, 0, r.stderr)
        # 3RRR: 2 trajectories; 3(P)RRR: 2 trajectories x 2 crank lengths x 5^3 offsets.
        self.assertRegex(r.stdout, r"total: 502 design points")
        self.assertIn("estimate:", r.stdout)
        self.assertFalse(os.path.exists(self.path("x.h5")))

    def test_throughput_line(self):
        r = run("explore", SMALL, "-o", self.path("t.h5"))
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertRegex(r.stderr, r"design points/s, .* pose evaluations/s")


class Interrupted(Base):
    def big_job(self):
        text = read(SMALL).replace("step = 0.25", "step = 0.005").replace("rate = 200", "rate = 1000")
        job = self.path("big.toml")
        with open(job, "w") as f:
            f.write(text)
        return job

    def test_sigkill_leaves_no_output(self):
        out = self.path("big.h5")
        p = subprocess.Popen([PKMX, "explore", self.big_job(), "-o", out, "--quiet"])
        time.sleep(1.0)
        self.assertIsNone(p.poll(), "the run should still be going")
        p.kill()
        p.wait()
        self.assertFalse(os.path.exists(out))

    def test_sigterm_stops_cleanly(self):
        out = self.path("big.h5")
        p = subprocess.Popen([PKMX, "explore", self.big_job(), "-o", out, "--quiet"], stderr=subprocess.PIPE,
                             text=True)
        time.sleep(1.0)
        self.assertIsNone(p.poll())
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
        self.assertEqual(p.returncode, 128 + signal.SIGTERM, err)
        self.assertFalse(os.path.exists(out))
        self.assertFalse(os.path.exists(out + ".partial"))
        self.assertIn("interrupted", err)


class BadInput(Base):
    def write(self, text):
        job = self.path("bad.toml")
        with open(job, "w") as f:
            f.write(text)
        return job

    def check_error(self, job, key, command="explore"):
        args = [command, job] + (["--pose", "0,0,0"] if command == "inspect" else ["-o", self.path("o.h5")])
        r = run(*args)
        self.assertEqual(r.returncode, 2, r.stderr)
        lines = r.stderr.strip().splitlines()
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertIn(job, lines[0])
        self.assertIn(key, lines[0])
        self.assertIn("expected", lines[0])
        self.assertFalse(os.path.exists(self.path("o.h5")))

    def test_errors_name_file_key_and_expectation(self):
        good = read(SMALL)
        cases = {
            "design.crank_length": good.replace("crank_length = 1.0\ncoupler", "crank_length = -1.0\ncoupler"),
            "design.colour": good.replace("[design]\n", "[design]\ncolour = 3\n"),
            "study[1].offsets": good.replace("max = 0.5, step = 0.25", "max = 0.9, step = 0.25"),
            "study[1].limits.max_torque": good.replace("max_torque = 20.0", "max_torque = \"big\""),
            "design.base": good.replace("base = [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]\n", ""),
        }
        for key, text in cases.items():
            with self.subTest(key=key):
                self.check_error(self.write(text), key)
        self.check_error(self.write(cases["design.colour"]), "design.colour", "inspect")

    def test_not_toml(self):
        job = self.write("[design\nbase = ")
        r = run("explore", job)
        self.assertEqual(r.returncode, 2)
        self.assertIn("TOML", r.stderr)

    def test_missing_file(self):
        r = run("inspect", self.path("nope.toml"), "--pose", "0,0,0")
        self.assertEqual(r.returncode, 2)
        self.assertIn("nope.toml", r.stderr)

    def test_bad_pose(self):
        r = run("inspect", SMALL, "--pose", "1,2")
        self.assertEqual(r.returncode, 2)
        self.assertIn("--pose", r.stderr)


class Inspect(Base):
    KEYS = {"reachable", "reason", "mode", "theta", "alpha", "Jp", "Jtheta", "J", "det_Jp", "type1_margin",
            "type2_margin", "tau"}

    def test_json_keys_and_negative_values(self):
        r = run("inspect", SMALL, "--pose=-0.1,0.05,0.1", "--vel=0.1,-0.2,0.3", "--acc=1,2,-3", "--mode", "+-+",
                "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        j = json.loads(r.stdout)
        self.assertEqual(set(j), self.KEYS)
        self.assertTrue(j["reachable"])
        self.assertEqual(j["mode"], "+-+")
        self.assertEqual(len(j["Jp"]), 3)
        # thetadot = J pdot: tau . thetadot is the power, finite.
        self.assertTrue(all(math.isfinite(t) for t in j["tau"]))
        # J = J_theta^-1 J_p
        for r_ in range(3):
            for c in range(3):
                self.assertAlmostEqual(j["J"][r_][c], j["Jp"][r_][c] / j["Jtheta"][r_], places=12)

    def test_unreachable_is_a_result(self):
        r = run("inspect", SMALL, "--pose", "3,0,0", "--mode", "+++", "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        j = json.loads(r.stdout)
        self.assertFalse(j["reachable"])
        self.assertIn("out of reach", j["reason"])
        self.assertIsNone(j["tau"])

    def test_all_modes_and_offsets(self):
        r = run("inspect", SMALL, "--pose", "0,0,0", "--mode", "all", "--offsets=0.1,-0.2,0.3", "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        j = json.loads(r.stdout)
        self.assertEqual(sorted(m["mode"] for m in j), sorted(set(m["mode"] for m in j)))
        self.assertEqual(len(j), 8)
        r = run("inspect", SMALL, "--pose", "0,0,0", "--offsets", "0.6,0,0")
        self.assertEqual(r.returncode, 2)
        self.assertIn("stroke", r.stderr)


class LayoutDocument(Base):
    """Every dataset the layout document lists exists in a real file with the documented shape."""

    def doc_tables(self):
        text = read(os.path.join(SOURCE, "docs", "hdf5-layout.md"))
        per_design = text.split("### Per-design datasets")[1].split("Torque metrics")[0]
        rows = re.findall(r"^\| `(\w+)`\s*\| (\w+)\s*\| ([^|]+?)\s*\|", per_design, re.M)
        return rows

    def test_per_design_datasets(self):
        out = self.explore()
        rows = self.doc_tables()
        self.assertGreaterEqual(len(rows), 15)
        dtypes = {"f64": np.float64, "int32": np.int32, "uint8": np.uint8, "int8": np.int8}
        with h5py.File(out) as f:
            self.assertEqual(f.attrs["format"].decode(), "pkmx-explore")
            names = [n.decode() for n in f["studies"].attrs["names"]]
            for study in names:
                g = f["studies"][study]
                n = int(g.attrs["count"])
                documented = set()
                for name, dtype, shape in rows:
                    documented.add(name)
                    d = g[name]
                    self.assertEqual(d.dtype, dtypes[dtype], name)
                    self.assertEqual(d.shape, (n, 3) if "x 3" in shape else (n,), name)
                    self.assertIn("units", d.attrs)
                # Nothing undocumented in the group beyond the documented subgroups.
                for key in g.keys():
                    self.assertTrue(key in documented or key in ("axes", "best"), key)
                # Row order: mixed radix over axes, offset_3 fastest.
                axes = [a.decode() for a in g.attrs["axes"]]
                sizes = [len(g["axes"][a]) for a in axes]
                self.assertEqual(int(np.prod(sizes)), n)
                offs = g["offsets"][:]
                for i in (0, 1, n - 1):
                    digits, rest = [], i
                    for size in reversed(sizes):
                        digits.append(rest % size)
                        rest //= size
                    digits.reverse()
                    for k in range(3):
                        self.assertEqual(offs[i, k], g["axes"][f"offset_{k + 1}"][digits[-3 + k]])
                best = g["best"]
                k = len(best["index"])
                if k:
                    self.assertEqual(best["tau"].shape[0], k)
                    self.assertEqual(best["tau"].shape[2], 3)
                    self.assertEqual(best["det_Jp"].shape, (k, 2, 31, 31))
            t = f["trajectories"]
            self.assertEqual([n.decode() for n in t.attrs["names"]], ["line", "back"])
            self.assertEqual(t["line"]["p"].shape[1], 3)
            self.assertIn("[[study]]", f.attrs["job_text"].decode())
            self.assertEqual(len(f.attrs["status_names"]), 6)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[3:], verbosity=2)
