#!/usr/bin/env python3
"""End-to-end tests of the online stage of pkmx optimise (strategy = "online"): layout, limits
at every sample, the offline start, determinism, summary, shards and merge.

Usage: test_online.py PKMX SOURCE_DIR
"""
import json
import os
import pty
import select
import shutil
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

PKMX = SOURCE = JOB = None
STUDIES = ["3(P)RRR", "(P)RRR+2RRR"]  # online studies of tests/cli/online.toml that run
STROKE = 1.0
MIN_MARGIN = 0.05


def run(*args, **kw):
    return common.run(PKMX, *args, **kw)


def three_axis_job_text():
    """tests/cli/online.toml up to its first study, 3(P)RRR, alone."""
    with open(JOB) as f:
        text = f.read()
    return text[:text.index('[[study]]\nname = "(P)RRR+2RRR"')]


class Online(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        common.optimise_once(cls, PKMX, JOB)

    def test_threads_give_identical_files(self):
        two = os.path.join(self.tmp.name, "two.h5")
        r = run("optimise", JOB, "-o", two, "--threads", "2", "-q")
        self.assertEqual(r.returncode, 0, r.stderr)
        a = common.assert_same_contents(self, self.one, two)
        self.assertTrue(any(k.startswith("studies/3(P)RRR/online/trace") for k in a))

    def test_online_never_worse_than_offline(self):
        with h5py.File(self.one, "r") as f:
            for name in STUDIES:
                g = f["studies"][name]
                o = g["online"]
                self.assertEqual(g.attrs["strategy"], b"online")
                self.assertEqual(o.attrs["has_optimum"], 1)
                self.assertEqual(o.attrs["start_reason"], b"")
                offline = g["optimum/design/peak_torque"][0]
                self.assertEqual(o.attrs["offline_max_torque"], offline)
                self.assertLessEqual(o.attrs["max_torque"], offline)
                # The optimum is the best feasible online trace row, and its series agrees.
                feasible = o["trace/violation"][()] == 0
                objectives = o["trace/objectives"][()]
                self.assertEqual(o["optimum/design/objectives"][0], objectives[feasible].min())
                self.assertEqual(o["optimum/design/peak_torque"][0], o.attrs["max_torque"])
                self.assertEqual(np.abs(o["optimum/tau"][()]).max(), o.attrs["max_torque"])
                self.assertEqual(o.attrs["evaluations"], len(objectives))
                self.assertEqual(o.attrs["feasible_count"], feasible.sum())
                self.assertEqual(o.attrs["mode"], g["optimum/design/mode"][0])
        self.assertIn("study '3(P)RRR' online: offline ", self.stderr)

    def test_constant_path_start_is_the_offline_optimum(self):
        with h5py.File(self.one, "r") as f:
            for name in STUDIES:
                g = f["studies"][name]
                o = g["online"]
                knots = o.attrs["knots"]
                active = o.attrs["active"] - 1
                offsets = g["optimum/design/offsets"][0]
                start = np.concatenate([np.full(knots, offsets[a]) for a in active])
                x = o["trace/x"][()]
                seeds = o["restarts/seed"][()]
                self.assertTrue((seeds != 0).any())
                for first in o["restarts/first_row"][()][seeds != 0]:
                    # Every CMA-ES restart's first individual is the offline optimum as constant
                    # paths, and evaluates to exactly its offline peak torque (the SLSQP starts,
                    # seed 0, begin at the global stage's best points).
                    np.testing.assert_array_equal(x[first], start)
                    self.assertEqual(o["trace/objectives"][first], g["optimum/design/peak_torque"][0])
                    self.assertEqual(o["trace/violation"][first], 0.0)
                self.assertEqual(o["offline"].attrs["max_torque"], o.attrs["offline_max_torque"])
                np.testing.assert_array_equal(o["offline/tau"][()], g["optimum/tau"][()])
                np.testing.assert_array_equal(o["offline/design/x"][()], g["optimum/design/x"][()])

    def test_series_respect_every_limit_at_every_sample(self):
        with h5py.File(self.one, "r") as f:
            for name in STUDIES:
                o = f["studies"][name]["online"]
                m = o["optimum"]
                t, s, sd, sdd = m["time"][()], m["s"][()], m["s_dot"][()], m["s_ddot"][()]
                tau, force = m["tau"][()], m["force"][()]
                n = len(t)
                for key in ["s", "s_dot", "s_ddot", "tau", "force", "theta"]:
                    self.assertEqual(m[key].shape, (n, 3), key)
                for key in ["type1_margin", "type2_margin", "det_Jp"]:
                    self.assertEqual(m[key].shape, (n,), key)
                self.assertAlmostEqual(t[-1], o.attrs["duration"], places=12)
                self.assertTrue(np.all(np.abs(s) <= STROKE / 2))
                self.assertTrue(np.all(np.abs(sd) <= o.attrs["max_axis_speed"]))
                self.assertTrue(np.all(np.abs(sdd) <= o.attrs["max_axis_acceleration"]))
                self.assertTrue(np.all(np.abs(force) <= o.attrs["max_axis_force"]))
                self.assertTrue(np.all(m["type1_margin"][()] >= MIN_MARGIN))
                self.assertTrue(np.all(m["type2_margin"][()] >= MIN_MARGIN))
                det = m["det_Jp"][()]
                self.assertTrue(np.all(det > 0) or np.all(det < 0))
                # Reached peaks as recorded: the axes' over the whole motion (between the samples
                # too), so at least the samples' and within the limits.
                for series, peak, limit in [(sd, "peak_axis_speed", "max_axis_speed"),
                                            (sdd, "peak_axis_acceleration", "max_axis_acceleration")]:
                    self.assertGreaterEqual(o.attrs[peak], np.abs(series).max())
                    self.assertLessEqual(o.attrs[peak], o.attrs[limit])
                    self.assertLess(o.attrs[peak] - np.abs(series).max(), 0.01 * o.attrs[limit])
                self.assertEqual(np.abs(force).max(), o.attrs["peak_force"])
                # At rest at both ends; s(0) is the design row's offsets; the control rows.
                np.testing.assert_array_equal(sd[0], 0.0)
                np.testing.assert_allclose(sd[-1], 0.0, atol=1e-9)
                np.testing.assert_allclose(sdd[[0, -1]], 0.0, atol=1e-6)
                np.testing.assert_array_equal(s[0], m["design/offsets"][0])
                control = m["control"][()]
                self.assertEqual(control.shape, (3, o.attrs["knots"]))
                np.testing.assert_array_equal(s[0], control[:, 0])
                # Rates consistent with positions (central differences, second order).
                h = t[1] - t[0]
                np.testing.assert_allclose((s[2:] - s[:-2]) / (2 * h), sd[1:-1], atol=5e-3 * max(1.0, np.abs(sd).max()))
                np.testing.assert_allclose((sd[2:] - sd[:-2]) / (2 * h), sdd[1:-1], atol=5e-2 * max(1.0, np.abs(sdd).max()))
                # Inactive axes stay at their offsets.
                for a in set(range(3)) - set(o.attrs["active"] - 1):
                    self.assertTrue(np.all(s[:, a] == s[0, a]) and np.all(sd[:, a] == 0))
                self.assertEqual(len(o["knot_vector"][()]), o.attrs["knots"] + 4 + 6)

    def test_series_reproduced_by_inspect(self):
        # tau and F at a few samples, recomputed pose by pose through pkmx inspect with the
        # stored axis state and the trajectory of an explore run of the same job.
        ex = os.path.join(self.tmp.name, "explore.h5")
        r = run("explore", JOB, "-o", ex, "-q")
        self.assertEqual(r.returncode, 0, r.stderr)
        with h5py.File(ex, "r") as e, h5py.File(self.one, "r") as f:
            tr = e["trajectories/line"]
            p, pd, pdd = tr["p"][()], tr["pdot"][()], tr["pddot"][()]
            o = f["studies/3(P)RRR/online"]
            m = o["optimum"]
            modes = [x.decode() for x in f.attrs["mode_names"]]
            mode = modes[o.attrs["mode"]]
            self.assertEqual(len(p), len(m["time"]))
            for k in [len(p) // 4, len(p) // 2, 3 * len(p) // 4]:
                trip = lambda v: ",".join(repr(float(c)) for c in v)
                r = run("inspect", JOB, f"--pose={trip(p[k])}", f"--vel={trip(pd[k])}", f"--acc={trip(pdd[k])}",
                        f"--offsets={trip(m['s'][k])}", f"--axis-vel={trip(m['s_dot'][k])}",
                        f"--axis-acc={trip(m['s_ddot'][k])}", "--mode", mode, "--json")
                self.assertEqual(r.returncode, 0, r.stderr)
                j = json.loads(r.stdout)
                if isinstance(j, list):
                    j = j[0]
                np.testing.assert_allclose(j["tau"], m["tau"][k], rtol=0, atol=1e-9)
                np.testing.assert_allclose(j["force"], m["force"][k], rtol=0, atol=1e-9)

    def test_no_feasible_offline_design_is_a_result(self):
        self.assertIn("study 'impossible' online: not run (no feasible offline design)", self.stderr)
        with h5py.File(self.one, "r") as f:
            o = f["studies/impossible/online"]
            self.assertEqual(o.attrs["has_optimum"], 0)
            self.assertEqual(o.attrs["start_reason"], b"no feasible offline design")
            self.assertEqual(o.attrs["evaluations"], 0)
            self.assertTrue(np.isnan(o.attrs["max_torque"]))
            self.assertTrue(np.isnan(o.attrs["offline_max_torque"]))
            self.assertNotIn("optimum", o)
            self.assertNotIn("offline", o)

    def test_force_weight_enters_the_objective(self):
        """objective = peak |tau| + force_weight x peak |F|, row by row and at the optimum."""
        with open(JOB) as f:
            text = f.read()
        old = "knots = 5\nmax_axis_speed = 1.0\nmax_axis_acceleration = 10.0\n"
        self.assertEqual(text.count(old), 1)
        w = 0.05
        weighted = text.replace(old, old + "force_weight = %r\n" % w)
        with tempfile.TemporaryDirectory() as tmp:
            job, out = os.path.join(tmp, "weighted.toml"), os.path.join(tmp, "out.h5")
            with open(job, "w") as f:
                f.write(weighted)
            r = run("optimise", job, "--study", "(P)RRR+2RRR", "-o", out, "-q")
            self.assertEqual(r.returncode, 0, r.stderr)
            with h5py.File(out, "r") as f, h5py.File(self.one, "r") as g:
                o = f["studies/(P)RRR+2RRR/online"]
                self.assertEqual(o.attrs["force_weight"], w)
                self.assertEqual(list(o.attrs["objectives"]), [b"peak_torque_plus_weighted_force"])
                objectives = o["trace/objectives"][()]
                extra = o["trace/extra"][()]
                feasible = o["trace/violation"][()] == 0
                self.assertGreater(feasible.sum(), 1)
                np.testing.assert_array_equal(objectives[feasible], extra[feasible, 0] + w * extra[feasible, 1])
                best = o["optimum/design/objectives"][0]
                self.assertEqual(best, objectives[feasible].min())
                self.assertEqual(best, o.attrs["max_torque"] + w * o.attrs["peak_force"])
                self.assertGreater(o.attrs["peak_force"], 0.0)
                # Never worse than its start (row 0: the offline optimum's constant paths) in the
                # weighted objective; without a weight the objective is the peak torque alone.
                self.assertLessEqual(best, objectives[0])
                self.assertEqual(extra[0, 0], o.attrs["offline_max_torque"])
                u = g["studies/(P)RRR+2RRR/online"]
                self.assertEqual(u.attrs["force_weight"], 0.0)
                self.assertEqual(u["optimum/design/objectives"][0], u.attrs["max_torque"])

    def test_summary(self):
        r = run("summary", self.one, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        studies = {s["study"]: s for s in json.loads(r.stdout)}
        with h5py.File(self.one, "r") as f:
            for name in STUDIES:
                s, o = studies[name], f["studies"][name]["online"]
                self.assertEqual(s["strategy"], "online")
                self.assertEqual(s["offline_max_torque"], o.attrs["offline_max_torque"])
                self.assertEqual(s["max_torque"], o.attrs["max_torque"])
                self.assertEqual(s["max_axis_force"], o.attrs["peak_force"])
                self.assertEqual(s["max_axis_speed"], o.attrs["peak_axis_speed"])
                self.assertEqual(s["max_axis_acceleration"], o.attrs["peak_axis_acceleration"])
                self.assertEqual(s["offsets"], list(o["optimum/s"][0]))
                self.assertLessEqual(s["max_torque"], s["offline_max_torque"])
        none = studies["impossible"]
        self.assertEqual(none["strategy"], "online")
        for key in ["max_torque", "offline_max_torque", "max_axis_force", "max_axis_speed", "max_axis_acceleration",
                    "offsets"]:
            self.assertIsNone(none[key], key)
        self.assertEqual(none["start_reason"], "no feasible offline design")
        text = run("summary", self.one)
        self.assertEqual(text.returncode, 0, text.stderr)
        self.assertIn("online study", text.stdout)
        self.assertIn("not run: no feasible offline design", text.stdout)

    def test_optimum_exports_at_finer_controller_rates(self):
        # The axis limits hold between the samples too: the 3(P)RRR optimum (at its axis speed
        # limit) exported at 4 and 10 times the study's 100 Hz is accepted (it was refused,
        # exit 3, for a speed 2.00033 m/s against 2 between two samples).
        for rate in ["400", "1000"]:
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "export")
                r = run("export", self.one, "--best", "3(P)RRR", "-o", out, "--rate", rate, "--format", "neutral")
                self.assertEqual(r.returncode, 0, (rate, r.stderr))
                with open(os.path.join(out, "machine.json")) as f:
                    machine = json.load(f)
                self.assertTrue(machine, rate)

    def test_a_file_with_the_samples_axis_peaks_only_is_refused_and_says_why(self):
        # A file written when the axis limits were checked at the samples only stores the
        # samples' peaks: the export recomputes larger ones between the samples, refuses (exit 3)
        # and says to run pkmx optimise again.
        with tempfile.TemporaryDirectory() as tmp:
            old = os.path.join(tmp, "old.h5")
            shutil.copyfile(self.one, old)
            with h5py.File(old, "r+") as f:
                o = f["studies"]["3(P)RRR"]["online"]
                sd, sdd = o["optimum/s_dot"][()], o["optimum/s_ddot"][()]
                self.assertGreater(o.attrs["peak_axis_speed"], np.abs(sd).max())
                o.attrs["peak_axis_speed"] = np.abs(sd).max()
                o.attrs["peak_axis_acceleration"] = np.abs(sdd).max()
            r = run("export", old, "--best", "3(P)RRR", "-o", os.path.join(tmp, "export"), "--format", "neutral")
            self.assertEqual(r.returncode, 3, r.stderr)
            self.assertIn("are its samples' only; between the samples its paths reach", r.stderr)
            self.assertIn("run pkmx optimise again", r.stderr)
            self.assertFalse(os.path.exists(os.path.join(tmp, "export")))

    def test_damaged_online_group_is_bad_input(self):
        import shutil
        for damage in ["del trace/axis_status", "control", "trace"]:
            bad = os.path.join(self.tmp.name, "damaged.h5")
            shutil.copy(self.one, bad)
            with h5py.File(bad, "r+") as f:
                o = f["studies/3(P)RRR/online"]
                if damage == "del trace/axis_status":
                    del o["trace/axis_status"]
                elif damage == "control":
                    del o["optimum/control"]
                    o["optimum/control"] = np.zeros((2, 3))
                else:
                    del o["trace/generation"]
                    o["trace/generation"] = np.zeros(3, dtype=np.int32)
            for args in (["summary", bad], ["summary", bad, "--json"]):
                r = run(*args)
                self.assertEqual(r.returncode, 2, (damage, r.stderr))
                self.assertTrue(r.stderr.startswith("pkmx: error: "), r.stderr)
                self.assertEqual(len(r.stderr.strip().split("\n")), 1, r.stderr)

    def test_shards_merged_equal_one_process(self):
        # 3(P)RRR asks for 2 restarts: shard K of 2 runs the whole offline stage and online
        # restart K-1; merged they give one process's file for that study.
        d = os.path.join(self.tmp.name, "shards")
        for k in (1, 2):
            r = run("optimise", JOB, "--study", "3(P)RRR", "--shard", f"{k}/2", "-o", d + "/", "-q", "--threads", "2")
            self.assertEqual(r.returncode, 0, r.stderr)
        with h5py.File(os.path.join(d, "optimise-2-of-2.h5"), "r") as f:
            restarts = f["studies/3(P)RRR/online/restarts/restart"][()].tolist()
            # Global restart 1, then its SLSQP starts 10000 + 100 x 1 + i.
            self.assertEqual(restarts[0], 1)
            self.assertTrue(restarts[1:] and all(10100 <= r < 10200 for r in restarts[1:]), restarts)
            self.assertEqual(f["studies/3(P)RRR/restarts/restart"][()].tolist(), [0, 1])
        merged = os.path.join(self.tmp.name, "merged.h5")
        r = run("merge", os.path.join(d, "optimise-2-of-2.h5"), os.path.join(d, "optimise-1-of-2.h5"), "-o", merged)
        self.assertEqual(r.returncode, 0, r.stderr)
        common.assert_same_contents(self, self.one, merged, "studies/3(P)RRR")


class BadInput(unittest.TestCase):
    def test_online_study_with_several_objectives_is_refused(self):
        with open(JOB) as f:
            text = f.read()
        old = 'variables = ["offsets"]\nalgorithm = "cmaes"\npopulation = 8\ngenerations = 20'
        self.assertIn(old, text)
        bad = text.replace(old, 'variables = ["offsets"]\nobjectives = ["peak_torque", "rms_torque", "energy"]\n'
                                'algorithm = "cmaes"\npopulation = 8\ngenerations = 20', 1)
        with tempfile.TemporaryDirectory() as tmp:
            job, out = os.path.join(tmp, "bad.toml"), os.path.join(tmp, "out.h5")
            with open(job, "w") as f:
                f.write(bad)
            r = run("optimise", job, "-o", out)
            self.assertEqual(r.returncode, 2, r.stderr)
            lines = r.stderr.strip().split("\n")
            self.assertEqual(len(lines), 1, r.stderr)
            self.assertIn("optimise': expected objectives: one or two of peak_torque, rms_torque, energy, peak_force, "
                          "peak_axis_acceleration for an online study, got 3 objectives", lines[0])
            self.assertFalse(os.path.exists(out) or os.path.exists(out + ".partial"))


    def test_bad_online_keys_are_refused(self):
        with open(JOB) as f:
            text = f.read()
        old = "[study.online]\nknots = 4\n"
        self.assertIn(old, text)
        cases = [
            ('method = "dp"\n', "method", 'expected "hybrid", "cmaes" or "nlp"'),
            ("coarse_knots = 4\n", "coarse_knots", "with refine = true"),
            ("refine_starts = 2\n", "refine_starts", "with refine = true"),
            ("refine = true\nrefine_starts = 0\n", "refine_starts", "an integer from 1 to 64"),
            ("refine = true\ncoarse_knots = 9\n", "coarse_knots", "an integer from 4 to knots"),
            ("starts = 0\n", "starts", "an integer from 1 to 64"),
            ("refine = 1\n", "refine", ""),
            ("nlp_tolerance = 0.0\n", "nlp_tolerance", "a number in [1e-14, 0.01]"),
            ("nlp_tolerance = 0.5\n", "nlp_tolerance", "a number in [1e-14, 0.01]"),
            ('nlp_tolerance = "tight"\n', "nlp_tolerance", "a number in [1e-14, 0.01]"),
        ]
        for extra, key, expected in cases:
            bad = text.replace(old, old + extra, 1)
            with tempfile.TemporaryDirectory() as tmp:
                job, out = os.path.join(tmp, "bad.toml"), os.path.join(tmp, "out.h5")
                with open(job, "w") as f:
                    f.write(bad)
                r = run("optimise", job, "-o", out)
                self.assertEqual(r.returncode, 2, (extra, r.stderr))
                lines = r.stderr.strip().split("\n")
                self.assertEqual(len(lines), 1, r.stderr)
                self.assertIn("online." + key, lines[0])
                self.assertIn(expected, lines[0])
                self.assertFalse(os.path.exists(out))
        # Too few samples per knot span: the path would be free between the samples.
        for rate, knots, expected in [("100", "17", "expected at most 16 control values per axis path on trajectory"),
                                      ("10", "4", "expected a finer trajectory: trajectory")]:
            bad = text.replace("rate = 100\n", "rate = %s\n" % rate, 1).replace(old, "[study.online]\nknots = %s\n" % knots, 1)
            self.assertNotEqual(bad, text)
            with tempfile.TemporaryDirectory() as tmp:
                job, out = os.path.join(tmp, "bad.toml"), os.path.join(tmp, "out.h5")
                with open(job, "w") as f:
                    f.write(bad)
                r = run("optimise", job, "-o", out)
                self.assertEqual(r.returncode, 2, (rate, knots, r.stderr))
                lines = r.stderr.strip().split("\n")
                self.assertEqual(len(lines), 1, r.stderr)
                self.assertIn("bad.toml: key 'study[0].online.knots': " + expected, lines[0])
                self.assertIn("at least 6 samples on every knot interval", lines[0])
                self.assertFalse(os.path.exists(out) or os.path.exists(out + ".ckpt"))
        # An objective an online search cannot minimise.
        bad = text.replace('variables = ["offsets"]\nalgorithm = "cmaes"', 'variables = ["offsets"]\nobjectives = ["min_type2_margin"]\nalgorithm = "cmaes"', 1)
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "bad.toml")
            with open(job, "w") as f:
                f.write(bad)
            r = run("optimise", job, "-o", os.path.join(tmp, "out.h5"))
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn('for an online study, got "min_type2_margin"', r.stderr)
        # A front needs the SLSQP sweep.
        bad = text.replace('variables = ["offsets"]\nalgorithm = "cmaes"', 'variables = ["offsets"]\nobjectives = ["peak_torque", "peak_axis_acceleration"]\nalgorithm = "cmaes"', 1)
        bad = bad.replace(old, old + 'method = "cmaes"\n', 1)
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "bad.toml")
            with open(job, "w") as f:
                f.write(bad)
            r = run("optimise", job, "-o", os.path.join(tmp, "out.h5"))
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn('method = \"cmaes\" (a front is an SLSQP sweep', r.stderr)


class Methods(unittest.TestCase):
    """method = "hybrid" (the default) against "cmaes" with the same seed and budget, and the
    costs: each stored value recomputed from the stored control values."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        with open(JOB) as f:
            text = f.read()
        cls.files = {}
        for method in ("cmaes", "hybrid"):
            job = os.path.join(cls.tmp.name, method + ".toml")
            with open(job, "w") as f:
                f.write(text.replace("[study.online]\n", '[study.online]\nmethod = "%s"\n' % method))
            out = os.path.join(cls.tmp.name, method + ".h5")
            r = run("optimise", job, "-o", out, "-q", "--threads", "2")
            assert r.returncode == 0, r.stderr
            cls.files[method] = out

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_hybrid_never_worse_than_cmaes_alone(self):
        with h5py.File(self.files["cmaes"], "r") as c, h5py.File(self.files["hybrid"], "r") as h:
            for name in STUDIES:
                a, b = c["studies"][name]["online"], h["studies"][name]["online"]
                self.assertEqual(a.attrs["method"], b"cmaes")
                self.assertEqual(b.attrs["method"], b"hybrid")
                self.assertLessEqual(b.attrs["max_torque"], a.attrs["max_torque"], name)
                # The global stage is the same search: its rows are CMA-ES's, bit for bit,
                # restart by restart (each followed by its SLSQP starts in the hybrid's trace).
                ra, rb = a["restarts"], b["restarts"]
                global_b = rb["seed"][()] != 0
                np.testing.assert_array_equal(ra["seed"][()], rb["seed"][()][global_b])
                for fa, na, fb in zip(ra["first_row"][()], ra["evaluations"][()], rb["first_row"][()][global_b]):
                    np.testing.assert_array_equal(a["trace/x"][fa:fa + na], b["trace/x"][fb:fb + na])
                kinds = [k.decode() for k in b.attrs["stage_kind"]]
                self.assertEqual(kinds[0], "cmaes")
                self.assertIn("nlp", kinds)
                self.assertTrue((b.attrs["stage_gradient_evaluations"] > 0).any())

    def test_summary_names_the_cost(self):
        r = run("summary", self.files["hybrid"], "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        studies = {s["study"]: s for s in json.loads(r.stdout)}
        for name in STUDIES:
            self.assertEqual(studies[name]["objective"], "peak_torque")
            self.assertEqual(studies[name]["objective_value"], studies[name]["max_torque"])
            self.assertEqual(studies[name]["method"], "hybrid")
            self.assertTrue(any(st["kind"] == "nlp" for st in studies[name]["stages"]))

    def test_each_cost_recomputed_from_the_stored_control_values(self):
        # Energy, rms_torque and peak_force as the objective: the stored value is the ordinary
        # evaluation of the stored optimum (its series), and no worse than the offline start.
        with open(JOB) as f:
            text = f.read()
        old = 'variables = ["offsets"]\nalgorithm = "cmaes"'
        for cost in ("energy", "rms_torque", "peak_force"):
            job = os.path.join(self.tmp.name, cost + ".toml")
            with open(job, "w") as f:
                f.write(text.replace(old, 'variables = ["offsets"]\nobjectives = ["%s"]\nalgorithm = "cmaes"' % cost))
            out = os.path.join(self.tmp.name, cost + ".h5")
            r = run("optimise", job, "-o", out, "-q", "--study", "3(P)RRR", "--threads", "2")
            self.assertEqual(r.returncode, 0, r.stderr)
            with h5py.File(out, "r") as f:
                o = f["studies/3(P)RRR/online"]
                self.assertEqual(o.attrs["objective"], cost.encode())
                m = o["optimum"]
                value = o["optimum/design/objectives"][0][0] if o["optimum/design/objectives"].ndim > 1 else o["optimum/design/objectives"][0]
                tau, force, t = m["tau"][()], m["force"][()], m["time"][()]
                if cost == "rms_torque":
                    expected = np.sqrt((tau ** 2).mean(axis=0)).max()
                elif cost == "peak_force":
                    expected = np.abs(force).max()
                else:
                    theta = m["theta"][()]
                    # The crank rates from the stored angles by central differences: the energy
                    # to about 1e-3 (the trapezoid of |tau thetadot| + |F sdot|).
                    theta_dot = np.gradient(np.unwrap(theta, axis=0), t, axis=0)
                    sdot = m["s_dot"][()]
                    active = o.attrs["active"] - 1
                    power = np.abs(tau * theta_dot).sum(axis=1) + np.abs(force[:, active] * sdot[:, active]).sum(axis=1)
                    expected = np.trapz(power, t)
                rel = 1e-12 if cost != "energy" else 2e-3
                self.assertAlmostEqual(value / expected, 1.0, delta=rel, msg=cost)
                # Never worse than the offline start (constant paths) in that cost.
                first = o["restarts/first_row"][()][0]
                self.assertLessEqual(value, o["trace/objectives"][first] if o["trace/objectives"].ndim == 1 else o["trace/objectives"][first][0])


class Front(unittest.TestCase):
    """Two objectives (peak torque, peak axis acceleration): the online front of an epsilon-constraint
    sweep of SLSQP, stored like the offline fronts; its members are non-dominated, feasible,
    reproducible at any thread count, and span from the offline design (axes at rest) to the
    torque optimum."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        with open(JOB) as f:
            text = f.read()
        old = 'variables = ["offsets"]\nalgorithm = "cmaes"\npopulation = 8\ngenerations = 20'
        assert old in text
        job = os.path.join(cls.tmp.name, "front.toml")
        with open(job, "w") as f:
            f.write(text.replace(old, 'variables = ["offsets"]\nobjectives = ["peak_torque", "peak_axis_acceleration"]\n'
                                      'algorithm = "cmaes"\npopulation = 8\ngenerations = 20', 1))
        cls.job = job
        cls.files = []
        for threads in ("1", "2"):
            out = os.path.join(cls.tmp.name, "front-%s.h5" % threads)
            r = run("optimise", job, "--study", "3(P)RRR", "-o", out, "-q", "--threads", threads)
            assert r.returncode == 0, r.stderr
            cls.files.append(out)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_front_is_non_dominated_and_feasible(self):
        with h5py.File(self.files[0], "r") as f:
            o = f["studies/3(P)RRR/online"]
            self.assertEqual([n.decode() for n in o.attrs["objectives"]], ["peak_torque", "peak_axis_acceleration"])
            front = o["front"][()].ravel()
            self.assertEqual(o.attrs["front_size"], len(front))
            self.assertGreater(len(front), 3)
            F, v = o["trace/objectives"][()], o["trace/violation"][()]
            usable = (v == 0) & np.isfinite(F).all(axis=1)
            self.assertTrue(usable[front].all())
            for r in front:
                dominated = (F[usable] <= F[r]).all(axis=1) & (F[usable] < F[r]).any(axis=1)
                self.assertFalse(dominated.any(), r)
            # The ends: the axes at rest (acceleration 0, the offline torque) and the optimum.
            self.assertEqual(F[front, 1].min(), 0.0)
            self.assertEqual(F[front, 0].min(), o.attrs["max_torque"])
            self.assertLess(o.attrs["max_torque"], o.attrs["offline_max_torque"])
            kinds = [k.decode() for k in o.attrs["stage_kind"]]
            self.assertIn("front", kinds)

    def test_front_reproducible_at_any_thread_count(self):
        common.assert_same_contents(self, self.files[0], self.files[1], "studies/3(P)RRR/online")

    def test_killed_in_the_sweep_then_resumed_equals_uninterrupted(self):
        # Killed once the checkpoint holds a logged solve of the sweep: --resume takes the logged
        # solves whole (their results start the next ones) and gives the uninterrupted file.
        out = os.path.join(self.tmp.name, "killed.h5")
        p = subprocess.Popen([PKMX, "optimise", self.job, "--study", "3(P)RRR", "-o", out, "-q", "--threads", "2"],
                             stderr=subprocess.DEVNULL)
        start, seen = time.monotonic(), False
        while p.poll() is None and time.monotonic() - start < 120 and not seen:
            try:
                with open(out + ".ckpt", "rb") as f:
                    seen = b"/online-front" in f.read()
            except FileNotFoundError:
                pass
            time.sleep(0.005)
        self.assertTrue(seen, "no solve of the sweep was logged")
        self.assertIsNone(p.poll(), "the run ended before it could be killed")
        p.kill()
        p.wait(timeout=60)
        self.assertFalse(os.path.exists(out))
        r = run("optimise", self.job, "--study", "3(P)RRR", "-o", out, "--resume", "--threads", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("pkmx: resumed from the checkpoint (", r.stderr)
        common.assert_same_contents(self, self.files[1], out)

    def test_summary_reports_the_front(self):
        r = run("summary", self.files[0], "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        s = {x["study"]: x for x in json.loads(r.stdout)}["3(P)RRR"]
        self.assertGreater(s["front_size"], 3)
        self.assertEqual(s["objective"], "peak_torque")


class CoDesign(unittest.TestCase):
    """[study.online] codesign: the link lengths searched for the best online peak torque (an outer
    CMA-ES whose every evaluation is SLSQP on the axis paths)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        with open(JOB) as f:
            text = f.read()
        old = 'variables = ["offsets"]\nalgorithm = "cmaes"\npopulation = 8\ngenerations = 20'
        assert old in text
        text = text.replace(old, 'variables = ["offsets", "crank_length", "coupler_length"]\n'
                                 'crank_length = { min = 0.9, max = 1.1 }\ncoupler_length = { min = 0.9, max = 1.1 }\n'
                                 'algorithm = "cmaes"\npopulation = 8\ngenerations = 20', 1)
        cls.text = text
        job = os.path.join(cls.tmp.name, "codesign.toml")
        with open(job, "w") as f:
            f.write(text.replace("[study.online]\nknots = 4\n", "[study.online]\nknots = 4\ncodesign = true\n", 1))
        cls.files = []
        for threads in ("1", "2"):
            out = os.path.join(cls.tmp.name, "cd-%s.h5" % threads)
            r = run("optimise", job, "--study", "3(P)RRR", "-o", out, "--threads", threads)
            assert r.returncode == 0, r.stderr
            cls.stderr = r.stderr
            cls.files.append(out)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_never_worse_than_online_with_the_offline_dimensions(self):
        with h5py.File(self.files[0], "r") as f:
            o = f["studies/3(P)RRR/online"]
            c = o["codesign"]
            self.assertLessEqual(c.attrs["cost"], c.attrs["baseline_cost"])
            # The baseline is the online optimum with the offline optimum's dimensions.
            self.assertEqual(c.attrs["baseline_cost"], o.attrs["max_torque"])
            x, variables = c["x"][()].ravel(), [v.decode() for v in c.attrs["variables"]]
            self.assertIn("crank_length", variables)
            F, v = c["trace/objectives"][()].ravel(), c["trace/violation"][()]
            best = F[(v == 0) & np.isfinite(F)].min()
            if c.attrs["improved"]:
                # The chosen design is the outer search's best, solved again and re-evaluated.
                self.assertLess(c.attrs["cost"], c.attrs["baseline_cost"])
                self.assertAlmostEqual(c.attrs["cost"], best, delta=1e-9 * best)
            else:
                np.testing.assert_array_equal(x, f["studies/3(P)RRR/optimum/design/x"][0])
            self.assertEqual(c["control"].shape, (3, o.attrs["knots"]))
        self.assertIn("study '3(P)RRR' codesign: online ", self.stderr)

    def test_reproducible_at_any_thread_count(self):
        common.assert_same_contents(self, self.files[0], self.files[1], "studies/3(P)RRR/online")

    def test_sigterm_during_the_codesign_then_resume_equals_uninterrupted(self):
        # SIGTERM while the outer search runs, most likely inside an inner SLSQP solve (which a
        # stop ends early): nothing written; --resume then gives the uninterrupted run's file.
        # The rows of a generation a stop cut short must not be logged as if whole.
        text = self.text.replace("[study.online]\nknots = 4\n",
                                 "[study.online]\nknots = 4\ncodesign = true\ncodesign_generations = 30\n", 1)
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "long-codesign.toml")
            with open(job, "w") as f:
                f.write(text)
            ref, out = os.path.join(tmp, "ref.h5"), os.path.join(tmp, "out.h5")
            r = run("optimise", job, "--study", "3(P)RRR", "-o", ref, "--threads", "2", "-q")
            self.assertEqual(r.returncode, 0, r.stderr)
            sigterm_when_seen(self, job, b"3(P)RRR (codesign): restart 1", out, ("--study", "3(P)RRR"))
            self.assertTrue(os.path.exists(out + ".ckpt"))
            r = run("optimise", job, "--study", "3(P)RRR", "-o", out, "--threads", "2", "--resume", "-q")
            self.assertEqual(r.returncode, 0, r.stderr)
            common.assert_same_contents(self, ref, out)

    def test_codesign_needs_dimension_variables(self):
        with tempfile.TemporaryDirectory() as tmp:
            with open(JOB) as f:
                text = f.read()
            job = os.path.join(tmp, "bad.toml")
            with open(job, "w") as f:
                f.write(text.replace("[study.online]\nknots = 4\n", "[study.online]\nknots = 4\ncodesign = true\n", 1))
            r = run("optimise", job, "-o", os.path.join(tmp, "out.h5"))
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertEqual(len(r.stderr.strip().split("\n")), 1, r.stderr)
            self.assertIn("codesign = true with crank_length, coupler_length or platform_radius", r.stderr)



class Buildable(unittest.TestCase):
    """A buildable online study (link widths, resolutions, a position-error limit): the online
    search measures every candidate along its moving axes, keeps the limit, stores the four
    buildable extras, and the summary reports them for the online optimum."""

    LIMIT = 8.1e-4  # m: above the offline optimum's 8.0e-4, below the unlimited online optimum's

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        with open(JOB) as f:
            text = f.read()
        text = text.replace("[design.crank]\nmass = 0.4\n", "[design.crank]\nmass = 0.4\nwidth = 0.015\nresolution = 3.8e-4\n", 1)
        text = text.replace("[design.carriage]\nmass = 0.4\n", "[design.carriage]\nmass = 0.4\nresolution = 5e-6\n", 1)
        cls.files = {}
        for name, extra in (("free", ""), ("limited", "max_position_error = %r\n" % cls.LIMIT)):
            job = os.path.join(cls.tmp.name, name + ".toml")
            with open(job, "w") as f:
                f.write(text.replace("[study.limits]\n", "[study.limits]\n" + extra, 1))
            out = os.path.join(cls.tmp.name, name + ".h5")
            r = run("optimise", job, "-o", out, "-q", "--study", "3(P)RRR", "--threads", "2")
            assert r.returncode == 0, r.stderr
            cls.files[name] = out

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def extras(self, o, name):
        names = [n.decode() for n in o.attrs["extras"]]
        return o["trace/extra"][()][:, names.index(name)]

    def test_the_limit_holds_along_the_moving_axes(self):
        with h5py.File(self.files["free"], "r") as f, h5py.File(self.files["limited"], "r") as g:
            free, limited = f["studies/3(P)RRR/online"], g["studies/3(P)RRR/online"]
            for o in (free, limited):
                for name in ("min_clearance", "max_position_error", "footprint_area", "min_dexterity"):
                    self.assertTrue(np.isfinite(self.extras(o, name)[o["trace/violation"][()] == 0]).all(), name)
            # Without the limit the online optimum goes past it: the limit bites.
            row = free["optimum/design/row"][0]
            self.assertGreater(self.extras(free, "max_position_error")[row], self.LIMIT)
            # With it, every feasible row keeps it, rows beyond it are refused as position_error
            # (status 11), and the optimum keeps it while still better than offline.
            err = self.extras(limited, "max_position_error")
            feasible = limited["trace/violation"][()] == 0
            self.assertTrue((err[feasible] <= self.LIMIT).all())
            status = limited["trace/status"][()]
            self.assertTrue(((status == 11) & (err > self.LIMIT)).any())
            self.assertTrue((err[status == 11] > self.LIMIT).all())
            self.assertEqual(limited.attrs["has_optimum"], 1)
            self.assertLessEqual(err[limited["optimum/design/row"][0]], self.LIMIT)
            self.assertLess(limited.attrs["max_torque"], limited.attrs["offline_max_torque"])

    def test_summary_reports_the_online_optimum_buildable_measures(self):
        r = run("summary", self.files["limited"], "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        study = {s["study"]: s for s in json.loads(r.stdout)}["3(P)RRR"]
        with h5py.File(self.files["limited"], "r") as f:
            o = f["studies/3(P)RRR/online"]
            row = o["optimum/design/row"][0]
            for name in ("min_clearance", "max_position_error", "footprint_area", "min_dexterity"):
                self.assertEqual(study["buildable"][name], self.extras(o, name)[row], name)



class NlpTolerance(unittest.TestCase):
    """[study.online] nlp_tolerance is SLSQP's ftol_rel per round: a looser one ends the rounds'
    solves sooner (fewer gradient evaluations, the same seeded global stage), and whatever it
    returns is still the ordinary evaluation of the stored control values, never worse than the
    offline optimum."""

    def run_with(self, tmp, tolerance):
        job = os.path.join(tmp, "tol.toml")
        with open(job, "w") as f:
            f.write(three_axis_job_text().replace("knots = 4\n", "knots = 7\nnlp_tolerance = %g\n" % tolerance))
        out = os.path.join(tmp, "tol-%g.h5" % tolerance)
        r = run("optimise", job, "-o", out, "-q", "--threads", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        with h5py.File(out, "r") as f:
            o = f["studies/3(P)RRR/online"]
            return (int(sum(o.attrs["stage_gradient_evaluations"])), o.attrs["max_torque"],
                    o.attrs["offline_max_torque"], o["optimum/tau"][()])

    def test_looser_tolerance_fewer_gradient_evaluations_and_still_judged(self):
        with tempfile.TemporaryDirectory() as tmp:
            tight, loose = self.run_with(tmp, 1e-12), self.run_with(tmp, 1e-4)
        self.assertLess(loose[0], tight[0])
        for evaluations, peak, offline, tau in (tight, loose):
            self.assertLessEqual(peak, offline)
            self.assertEqual(peak, abs(tau).max())  # the stored optimum's own torques


class Refine(unittest.TestCase):
    """refine = true: the levels nested by default (knots 7 -> first level 4, then 7), every start
    at the first level and only each global restart's refine_starts best beyond it; never worse
    with every start carried on; identical at 1 and 2 threads; a run killed in the refine phase
    and resumed equals the uninterrupted one."""

    @classmethod
    def setUpClass(cls):
        base = three_axis_job_text().replace("knots = 4\n", "knots = 7\nrefine = true\nstarts = 3\n")
        cls.tmp = tempfile.TemporaryDirectory()
        cls.jobs, cls.files = {}, {}
        for name, extra in (("one", ""), ("all", "refine_starts = 64\n")):
            job = os.path.join(cls.tmp.name, name + ".toml")
            with open(job, "w") as f:
                f.write(base.replace("refine = true\n", "refine = true\n" + extra))
            out = os.path.join(cls.tmp.name, name + ".h5")
            r = run("optimise", job, "-o", out, "-q", "--threads", "2")
            assert r.returncode == 0, r.stderr
            cls.jobs[name], cls.files[name] = job, out

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def stages(self, name):
        with h5py.File(self.files[name], "r") as f:
            o = f["studies/3(P)RRR/online"]
            return ([k.decode() for k in o.attrs["stage_kind"]], list(o.attrs["stage_knots"]),
                    list(o.attrs["stage_start"]), o.attrs["max_torque"], o["restarts/restart"][()])

    def test_only_the_best_start_of_each_restart_goes_on(self):
        kinds, knots, starts, _, restarts = self.stages("one")
        nlp = [(k, s) for kind, k, s in zip(kinds, knots, starts) if kind == "nlp"]
        self.assertEqual(sorted({k for k, _ in nlp}), [4, 7])  # 7 = 2 x 4 - 1: nested
        coarse = [s for k, s in nlp if k == 4]
        fine = [s for k, s in nlp if k == 7]
        # SLSQP starts are restarts 10000 + 100 g + i (start i of global restart g).
        global_restarts = len({(r - 10000) // 100 for r in restarts if r >= 10000})
        self.assertEqual(global_restarts, 2)
        self.assertGreater(len(coarse), len(fine))
        self.assertEqual(len(fine), global_restarts)  # one per global restart
        kinds_all, knots_all, _, _, _ = self.stages("all")
        self.assertEqual(sum(1 for kind, k in zip(kinds_all, knots_all) if kind == "nlp" and k == 7), len(coarse))

    def test_every_start_carried_on_is_never_better_than_the_best(self):
        # The chosen starts' chains are the same computation in both runs.
        _, _, _, one, _ = self.stages("one")
        _, _, _, every, _ = self.stages("all")
        self.assertLessEqual(every, one)
        with h5py.File(self.files["one"], "r") as f:
            self.assertLess(one, f["studies/3(P)RRR/optimum/design/peak_torque"][0])

    def test_threads_give_identical_files(self):
        out = os.path.join(self.tmp.name, "one-1.h5")
        r = run("optimise", self.jobs["one"], "-o", out, "-q", "--threads", "1")
        self.assertEqual(r.returncode, 0, r.stderr)
        common.assert_same_contents(self, self.files["one"], out)

    def test_killed_in_the_refine_phase_then_resumed_equals_uninterrupted(self):
        out = os.path.join(self.tmp.name, "kill.h5")
        p = subprocess.Popen([PKMX, "optimise", self.jobs["one"], "-o", out, "-q", "--threads", "2"],
                             stderr=subprocess.DEVNULL)
        start, seen = time.monotonic(), b""
        while p.poll() is None and time.monotonic() - start < 120:
            if os.path.exists(out + ".ckpt"):
                with open(out + ".ckpt", "rb") as f:
                    seen = f.read()
                if b"3(P)RRR/online-refine" in seen:
                    break
            time.sleep(0.005)
        self.assertIsNone(p.poll(), "the run ended before it could be killed")
        p.kill()
        p.wait(timeout=60)
        self.assertIn(b"3(P)RRR/online-refine", seen)
        r = run("optimise", self.jobs["one"], "-o", out, "--resume", "--threads", "2")
        self.assertEqual(r.returncode, 0, r.stderr)
        common.assert_same_contents(self, self.files["one"], out)


class Resume(unittest.TestCase):
    """--resume of an online run killed (SIGKILL) at several moments — in the offline stage, the
    online global stage, between SLSQP starts — gives the uninterrupted run's file: the logged
    generations are replayed, the logged SLSQP starts taken whole."""

    def test_killed_then_resumed_equals_uninterrupted(self):
        with open(JOB) as f:
            text = f.read().replace("rate = 100\n", "rate = 1000\n")
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "job.toml")
            with open(job, "w") as f:
                f.write(text)
            ref = os.path.join(tmp, "ref.h5")
            r = run("optimise", job, "-o", ref, "-q", "--threads", "2")
            self.assertEqual(r.returncode, 0, r.stderr)
            for k, size in enumerate((40_000, 140_000, 190_000)):
                out = os.path.join(tmp, "kill%d.h5" % k)
                p = subprocess.Popen([PKMX, "optimise", job, "-o", out, "-q", "--threads", "2"],
                                     stderr=subprocess.DEVNULL)
                start = time.monotonic()
                while p.poll() is None and time.monotonic() - start < 120:
                    if os.path.exists(out + ".ckpt") and os.path.getsize(out + ".ckpt") >= size:
                        break
                    time.sleep(0.01)
                self.assertIsNone(p.poll(), "the run ended before it could be killed")
                p.kill()
                p.wait(timeout=60)
                self.assertFalse(os.path.exists(out))
                r = run("optimise", job, "-o", out, "--resume", "--threads", "2")
                self.assertEqual(r.returncode, 0, r.stderr)
                self.assertIn("pkmx: resumed from the checkpoint (", r.stderr)
                common.assert_same_contents(self, ref, out)


def sigterm_when_seen(test, job, marker, out=None, args=()):
    """Runs `pkmx optimise job -o out` (default: in a temporary folder) with stderr on a terminal
    until `marker` shows on its progress line, then SIGTERM: the output is asserted absent (exit
    143, nothing written; out.ckpt stays). Returns what the terminal showed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = out or os.path.join(tmp, "out.h5")
        master, slave = pty.openpty()
        p = subprocess.Popen([PKMX, "optimise", job, "-o", out, "--threads", "2", *args], stderr=slave,
                             stdout=subprocess.DEVNULL)
        os.close(slave)
        seen, start = b"", time.monotonic()
        while marker not in seen and time.monotonic() - start < 120 and p.poll() is None:
            if select.select([master], [], [], 0.5)[0]:
                seen += os.read(master, 4096)
        test.assertIn(marker, seen)
        p.send_signal(signal.SIGTERM)
        try:
            while p.poll() is None or select.select([master], [], [], 0.2)[0]:
                if select.select([master], [], [], 0.2)[0]:
                    seen += os.read(master, 4096)
        except OSError:  # the terminal closed with the process
            pass
        os.close(master)
        test.assertEqual(p.wait(timeout=60), 143)
        test.assertIn(b"nothing written", seen)
        test.assertFalse(os.path.exists(out))
        test.assertFalse(os.path.exists(out + ".partial"))
        return seen


class Interrupted(unittest.TestCase):
    def test_sigterm_during_the_online_stage_leaves_nothing(self):
        # One single-axis study whose online stage runs long enough to be stopped: 3 restarts at
        # 5 kHz, about 1.6 s (its CMA-ES converges before its 1,000,000 generations; at 1 kHz and
        # one restart the whole run took 0.24 s, and the run could end before the terminal was
        # read). The progress line (stderr on a terminal) says when the online stage runs;
        # SIGTERM then: exit 143, nothing written.
        with open(JOB) as f:
            text = f.read()
        first, one = text.index("[[study]]"), text.index('[[study]]\nname = "(P)RRR+2RRR"')
        last = text.index('[[study]]\nname = "impossible"')
        job_text = (text[:first] + text[one:last]).replace("generations = 10", "generations = 1000000\nrestarts = 3")
        job_text = job_text.replace("rate = 100", "rate = 5000")
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "long.toml")
            with open(job, "w") as f:
                f.write(job_text)
            sigterm_when_seen(self, job, b"(P)RRR+2RRR (online): restart 1")

    def test_the_local_stage_shows_its_progress_and_stops_on_sigterm(self):
        # 3(P)RRR alone, local stage only (method = "nlp"), 25 values per axis at 1 kHz: seconds
        # of SLSQP. Its progress line names the level and the start; SIGTERM during it: exit
        # 143, nothing written.
        job_text = three_axis_job_text().replace("rate = 100", "rate = 1000")
        job_text = job_text.replace("[study.online]\nknots = 4\n", '[study.online]\nknots = 25\nmethod = "nlp"\n', 1)
        with tempfile.TemporaryDirectory() as tmp:
            job = os.path.join(tmp, "local.toml")
            with open(job, "w") as f:
                f.write(job_text)
            seen = sigterm_when_seen(self, job, b"3(P)RRR (online): SLSQP at 25 values per axis, start ")
            line = seen.split(b"SLSQP at 25 values per axis, start ")[1].split(b"\x1b[K")[0]
            self.assertRegex(line.decode(), r"^\d+ of restart 1  best \d[\d.]*  \d+ evaluations  [\d.e+]+/s$")


if __name__ == "__main__":
    PKMX, SOURCE = sys.argv[1], sys.argv[2]
    JOB = os.path.join(SOURCE, "tests", "cli", "online.toml")
    unittest.main(argv=sys.argv[:1], verbosity=2)
