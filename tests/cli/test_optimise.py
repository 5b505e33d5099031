#!/usr/bin/env python3
"""End-to-end tests of pkmx optimise / summary / merge on optimise outputs.

Usage: test_optimise.py PKMX SOURCE_DIR
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import optimise_common as common  # noqa: E402  (run, datasets, optimise_once, assert_same_contents)

PKMX = SOURCE = None
JOB = None


def run(*args, **kw):
    return common.run(PKMX, *args, **kw)


class Optimise(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        common.optimise_once(cls, PKMX, JOB)

    def test_threads_give_identical_files(self):
        two = os.path.join(self.tmp.name, "two.h5")
        r = run("optimise", JOB, "-o", two, "--threads", "2", "-q")
        self.assertEqual(r.returncode, 0, r.stderr)
        common.assert_same_contents(self, self.one, two)

    def test_optimum_never_worse_than_grid_and_inside_bounds(self):
        with h5py.File(self.one, "r") as f:
            g = f["studies/3(P)RRR"]
            lo, hi = g.attrs["lower"], g.attrs["upper"]
            x = g["trace/x"][()]
            self.assertTrue(np.all(x >= lo) and np.all(x <= hi))
            grid = g["grid/best/objectives"][()]
            best = g["optimum/design/objectives"][0]
            self.assertLessEqual(best, grid[0])
            # The optimum is the best feasible trace row.
            feasible = g["trace/violation"][()] == 0
            self.assertEqual(best, g["trace/objectives"][()][feasible].min())
            self.assertEqual(g["optimum/tau"].shape[1], 3)
            self.assertEqual(np.abs(g["optimum/tau"][()]).max(), g["optimum/design/peak_torque"][0])
        self.assertIn("grid best", self.stderr)
        self.assertIn("-> optimum peak_torque", self.stderr)

    def test_front_members_are_non_dominated(self):
        with h5py.File(self.one, "r") as f:
            g = f["studies/front"]
            sign = np.where(g.attrs["maximise"] == 1, -1.0, 1.0)
            fr = g["front/objectives"][()] * sign
            ok = g["trace/violation"][()] == 0
            tr = g["trace/objectives"][()][ok] * sign
            self.assertGreater(len(fr), 0)
            self.assertEqual(g.attrs["front_size"], len(fr))
            for m in fr:
                dominated = np.all(tr <= m, axis=1) & np.any(tr < m, axis=1)
                self.assertFalse(dominated.any())
            rows = g["front/row"][()]
            np.testing.assert_array_equal(g["trace/objectives"][()][rows] * sign, fr)

    def test_infeasible_study_is_a_result(self):
        self.assertIn("study 'impossible':", self.stderr)
        self.assertIn("no feasible design found", self.stderr)
        r = run("summary", self.one, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        studies = {s["study"]: s for s in json.loads(r.stdout)}
        self.assertIsNone(studies["impossible"]["max_torque"])
        self.assertIsNone(studies["impossible"]["grid_max_torque"])
        self.assertEqual(studies["impossible"]["feasible_count"], 0)

    def test_summary_json_keys(self):
        r = run("summary", self.one, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        studies = json.loads(r.stdout)
        self.assertEqual([s["study"] for s in studies], ["3(P)RRR", "front", "impossible"])
        s = studies[0]
        for key in ["study", "index", "offsets", "mode", "max_torque", "min_type2_margin", "feasible_count",
                    "total_count", "crank_length", "coupler_length", "platform_radius", "grid_max_torque"]:
            self.assertIn(key, s)
        self.assertEqual(len(s["crank_length"]), 3)
        self.assertLessEqual(s["max_torque"], s["grid_max_torque"])
        self.assertAlmostEqual(s["platform_radius"], 0.2, places=12)
        self.assertIn("front_size", studies[1])
        self.assertNotIn("front_size", s)
        with h5py.File(self.one, "r") as f:
            self.assertEqual(s["total_count"], f["studies/3(P)RRR"].attrs["evaluations"])
            self.assertEqual(s["max_torque"], f["studies/3(P)RRR/optimum/design/peak_torque"][0])
        text = run("summary", self.one)
        self.assertEqual(text.returncode, 0)
        self.assertIn("grid best", text.stdout)

    def test_shards_merged_equal_one_process(self):
        d = os.path.join(self.tmp.name, "shards")
        for k in (1, 2):
            r = run("optimise", JOB, "--shard", f"{k}/2", "-o", d + "/", "-q", "--threads", "2")
            self.assertEqual(r.returncode, 0, r.stderr)
        merged = os.path.join(self.tmp.name, "merged.h5")
        shards = [os.path.join(d, f"optimise-{k}-of-2.h5") for k in (2, 1)]
        r = run("merge", *shards, "-o", merged)
        self.assertEqual(r.returncode, 0, r.stderr)
        a, b = common.datasets(self.one), common.datasets(merged)
        # Study 3(P)RRR asks for 2 restarts in one process: all of it agrees with the 2 shards merged.
        for k in a:
            if not k.startswith("studies/3(P)RRR"):
                continue
            self.assertIn(k, b)
            self.assertEqual(a[k], b[k], k)
        # Refusals: missing, duplicated, foreign.
        self.assertEqual(run("merge", shards[0], "-o", merged + "x").returncode, 2)
        self.assertEqual(run("merge", shards[1], shards[1], "-o", merged + "x").returncode, 2)
        self.assertEqual(run("merge", shards[0], self.one, "-o", merged + "x").returncode, 2)
        self.assertFalse(os.path.exists(merged + "x"))

    def test_export_optimum_front_member_and_refusals(self):
        d = os.path.join(self.tmp.name, "export")
        r = run("export", self.one, "--best", "3(P)RRR", "-o", d)
        self.assertEqual(r.returncode, 0, r.stderr + r.stdout)
        with open(os.path.join(d, "machine.json")) as f:
            config = json.load(f)
        with h5py.File(self.one, "r") as f:
            g = f["studies/3(P)RRR/optimum/design"]
            offsets = g["offsets"][0]
            peak = g["peak_torque"][0]
            row = g["row"][0]
        self.assertEqual([a["offset"] for a in config["axes"]], list(offsets))
        self.assertIn(f"'3(P)RRR':{row} ", r.stdout)  # the optimum's trace row
        self.assertEqual(run("export", "--check", d).returncode, 0)
        r = run("export", self.one, "--index", "front:0", "-o", d + "-front")
        self.assertEqual(r.returncode, 0, r.stderr + r.stdout)
        r = run("export", self.one, "--best", "impossible", "-o", d + "-no")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("no feasible design", r.stderr)
        r = run("export", self.one, "--index", "impossible:0", "-o", d + "-no")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("infeasible design", r.stderr)
        r = run("export", self.one, "--index", "front:100000", "-o", d + "-no")
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertFalse(os.path.exists(d + "-no"))
        self.assertGreater(peak, 0)

    def test_seed_changes_the_run(self):
        other = os.path.join(self.tmp.name, "seed.h5")
        r = run("optimise", JOB, "-o", other, "--seed", "12345", "--study", "3(P)RRR", "-q")
        self.assertEqual(r.returncode, 0, r.stderr)
        with h5py.File(other, "r") as f, h5py.File(self.one, "r") as g:
            self.assertEqual(list(f["studies"].attrs["names"]), [b"3(P)RRR"])
            self.assertEqual(f["studies/3(P)RRR"].attrs["seed"], 12345)
            self.assertFalse(np.array_equal(f["studies/3(P)RRR/restarts/seed"][()], g["studies/3(P)RRR/restarts/seed"][()]))


class BadInput(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()

    def job(self, old, new):
        with open(JOB) as f:
            text = f.read()
        self.assertIn(old, text)
        path = os.path.join(self.tmp.name, "bad.toml")
        with open(path, "w") as f:
            f.write(text.replace(old, new, 1))
        return path

    def expect_error(self, path, key, *args):
        out = os.path.join(self.tmp.name, "out.h5")
        r = run("optimise", path, "-o", out, *args)
        self.assertEqual(r.returncode, 2, r.stderr)
        lines = r.stderr.strip().split("\n")
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertTrue(lines[0].startswith("pkmx: error: "), lines[0])
        self.assertIn(key, lines[0])
        self.assertFalse(os.path.exists(out))
        self.assertFalse(os.path.exists(out + ".partial"))

    def test_bad_optimise_keys(self):
        self.expect_error(self.job('algorithm = "cmaes"', 'algorithm = "simplex"'),
                          "key 'study[0].optimise.algorithm': expected one of cmaes")
        self.expect_error(self.job("population = 8\ngenerations = 30", "population = 8\ngenerations = 30\nspeed = 1"),
                          "key 'study[0].optimise.speed'")
        self.expect_error(self.job('objectives = ["peak_torque", "workspace_area"]', 'objectives = ["area"]'),
                          "key 'study[1].optimise.objectives[0]'")
        self.expect_error(self.job("crank_length = { min = 0.9, max = 1.1 }", "crank_length = { min = 0.9 }"),
                          "key 'study[1].optimise.crank_length.max'")

    def test_bad_options(self):
        self.expect_error(JOB, "--study", "--study", "nope")
        r = run("optimise", JOB, "--shard", "3/2", "-o", self.tmp.name)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertEqual(r.stderr.strip(), "pkmx: error: --shard: expected K/N with 1 <= K <= N (e.g. 2/8), got '3/2'")


class Interrupted(unittest.TestCase):
    def test_sigterm_leaves_nothing(self):
        with tempfile.TemporaryDirectory() as tmp:
            with open(JOB) as f:
                # Long enough whatever the machine's speed: CMA-ES may still stop early, NSGA-II
                # runs every generation.
                text = f.read().replace("generations = 30", "generations = 1000000\nftol = 0\nxtol = 0")
                text = text.replace("generations = 4", "generations = 1000000")
            job = os.path.join(tmp, "long.toml")
            with open(job, "w") as f:
                f.write(text)
            out = os.path.join(tmp, "out.h5")
            p = subprocess.Popen([PKMX, "optimise", job, "-o", out, "-q"], stderr=subprocess.PIPE, text=True)
            time.sleep(1.5)
            p.send_signal(signal.SIGTERM)
            _, err = p.communicate(timeout=60)
            self.assertEqual(p.returncode, 143, err)
            self.assertIn("nothing written", err)
            self.assertFalse(os.path.exists(out))
            self.assertFalse(os.path.exists(out + ".partial"))



class Resume(unittest.TestCase):
    """--resume after SIGKILL or SIGTERM at any moment gives the file an uninterrupted run gives,
    retracing the logged evaluations (OUT.ckpt) without their cost; a complete output needs
    nothing; a checkpoint of another job is refused (exit 2)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        with open(JOB) as f:
            text = f.read()
        # Several seconds of CMA-ES and NSGA-II generations (ftol = xtol = 0: no early stop).
        text = text.replace("generations = 30\nrestarts = 2", "generations = 500\nrestarts = 2\nftol = 0\nxtol = 0")
        text = text.replace("generations = 4", "generations = 40").replace("rate = 200", "rate = 1000")
        cls.job = os.path.join(cls.tmp.name, "long.toml")
        with open(cls.job, "w") as f:
            f.write(text)
        cls.ref = os.path.join(cls.tmp.name, "ref.h5")
        r = common.run(PKMX, "optimise", cls.job, "-o", cls.ref, "-q", "--threads", "2")
        assert r.returncode == 0, r.stderr
        assert not os.path.exists(cls.ref + ".ckpt")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def interrupted(self, name, sig, min_bytes):
        """A run stopped by sig once its checkpoint holds min_bytes: its output path."""
        out = os.path.join(self.tmp.name, name + ".h5")
        p = subprocess.Popen([PKMX, "optimise", self.job, "-o", out, "-q", "--threads", "2"], stderr=subprocess.PIPE,
                             text=True)
        start = time.monotonic()
        while time.monotonic() - start < 60 and p.poll() is None:
            if os.path.exists(out + ".ckpt") and os.path.getsize(out + ".ckpt") >= min_bytes:
                break
            time.sleep(0.02)
        self.assertIsNone(p.poll(), "the run ended before it could be interrupted")
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        self.assertFalse(os.path.exists(out))
        self.assertTrue(os.path.exists(out + ".ckpt"))
        return out, p.returncode, err

    def resumed(self, out):
        r = common.run(PKMX, "optimise", self.job, "-o", out, "--resume", "--threads", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("pkmx: resumed from the checkpoint (", r.stderr)
        self.assertFalse(os.path.exists(out + ".ckpt"), "the checkpoint is removed once the output is whole")
        common.assert_same_contents(self, self.ref, out)

    def test_sigkill_at_several_moments_then_resume(self):
        for k, size in enumerate((2_000, 20_000, 60_000)):
            out, code, _ = self.interrupted("kill%d" % k, signal.SIGKILL, size)
            self.assertEqual(code, -signal.SIGKILL)
            self.resumed(out)

    def test_sigterm_keeps_the_checkpoint(self):
        out, code, err = self.interrupted("term", signal.SIGTERM, 15_000)
        self.assertEqual(code, 143, err)
        self.assertIn("nothing written (" + out + ".ckpt kept: --resume continues)", err)
        self.resumed(out)
        # Complete: nothing to do, the file untouched.
        before = os.stat(out).st_mtime_ns
        r = common.run(PKMX, "optimise", self.job, "-o", out, "--resume")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("is complete: nothing to do", r.stderr)
        self.assertEqual(os.stat(out).st_mtime_ns, before)

    def test_a_torn_or_foreign_checkpoint(self):
        out, _, _ = self.interrupted("torn", signal.SIGKILL, 15_000)
        with open(out + ".ckpt", "r+b") as f:  # a torn last record: discarded
            f.truncate(os.path.getsize(out + ".ckpt") - 7)
        self.resumed(out)
        # Another job's checkpoint: refused, named, nothing written.
        other = os.path.join(self.tmp.name, "other.toml")
        with open(self.job) as f, open(other, "w") as g:
            g.write(f.read().replace("seed", "# seed") + "\n# edited\n")
        out2, _, _ = self.interrupted("foreign", signal.SIGKILL, 2_000)
        r = common.run(PKMX, "optimise", other, "-o", out2, "--resume")
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("belongs to another job", r.stderr)
        self.assertFalse(os.path.exists(out2))
        # Without --resume a stale checkpoint is no matter: the run starts afresh.
        r = common.run(PKMX, "optimise", self.job, "-o", out2, "-q", "--threads", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        common.assert_same_contents(self, self.ref, out2)


if __name__ == "__main__":
    PKMX, SOURCE = sys.argv[1], sys.argv[2]
    JOB = os.path.join(SOURCE, "tests", "cli", "optimise.toml")
    unittest.main(argv=sys.argv[:1], verbosity=2)
