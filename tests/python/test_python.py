#!/usr/bin/python3
"""Tests of the pkmx Python module against the pkmx command line (the same model, two routes).

usage: PYTHONPATH=BUILD/python test_python.py PKMX SOURCE_DIR [unittest args]"""
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy as np

import pkmx

# Two routes to the same numbers: bit for bit in the portable build; under PKMX_NATIVE, where
# Eigen fuses multiply-adds that the other route rounds twice, to 1e-11 (tests/support/route_bits.hpp).
NATIVE_BUILD = os.environ.get("PKMX_NATIVE_BUILD") == "1"


def same_route(a, b):
    if NATIVE_BUILD:
        return np.allclose(a, b, rtol=1e-11, atol=1e-11, equal_nan=True)
    return np.array_equal(a, b, equal_nan=True)

PKMX = sys.argv[1]
SOURCE = sys.argv[2]
SMALL = os.path.join(SOURCE, "tests", "cli", "small.toml")
MODES = ["---", "+--", "-+-", "++-", "--+", "+-+", "-++", "+++"]
FLOAT_KEYS = ["theta", "alpha", "J", "det_Jp", "type1_margin", "type2_margin", "tau", "force"]


def cli(*args):
    return subprocess.run([PKMX, *args], capture_output=True, text=True)


def triple(v):
    return ",".join(repr(float(x)) for x in v)


def random_samples(rng, n):
    p = np.column_stack([rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.6, 0.6, n)])
    return p, rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-3.0, 3.0, (n, 3))


def inspect_all(p, v, a, offsets=None, job=SMALL, axis_vel=None, axis_acc=None):
    args = ["inspect", job, "--pose=" + triple(p), "--vel=" + triple(v), "--acc=" + triple(a), "--mode", "all",
            "--json"]
    if offsets is not None:
        args.append("--offsets=" + triple(offsets))
    if axis_vel is not None:
        args.append("--axis-vel=" + triple(axis_vel))
    if axis_acc is not None:
        args.append("--axis-acc=" + triple(axis_acc))
    r = cli(*args)
    if r.returncode != 0:
        raise AssertionError(r.stderr)
    return {j["mode"]: j for j in json.loads(r.stdout)}


def nan_or(value, shape):
    return np.full(shape, np.nan) if value is None else np.asarray(value, dtype=float)


class Base(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="pkmx-python-")
        self.job = pkmx.load_job(SMALL)

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def path(self, name):
        return os.path.join(self.dir, name)

    def write(self, text, name="job.toml"):
        with open(self.path(name), "w") as f:
            f.write(text)
        return self.path(name)

    def assert_close(self, got, want, what):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13, equal_nan=True, err_msg=what)


class EvaluateEqualsInspect(Base):
    def check(self, design, offsets, rng, n, job=SMALL, moving=False):
        p, v, a = random_samples(rng, n)
        p[-1] = (3.0, 0.0, 0.0)  # out of reach in every mode
        sv = rng.uniform(-0.3, 0.3, (n, 3)) if moving else None
        sa = rng.uniform(-2.0, 2.0, (n, 3)) if moving else None
        results = {m: pkmx.evaluate(design, p, v, a, mode=m, axis_vel=sv, axis_acc=sa) for m in MODES}
        seen = {"reachable": 0, "unreachable": 0, "force": 0}
        for i in range(n):
            ref = inspect_all(p[i], v[i], a[i], offsets, job, None if sv is None else sv[i], None if sa is None else sa[i])
            self.assertEqual(sorted(ref), sorted(MODES))
            for m in MODES:
                ev, j = results[m], ref[m]
                what = f"pose {i} {p[i]} mode {m}"
                self.assertEqual(bool(ev["reachable"][i]), j["reachable"], what)
                seen["reachable" if j["reachable"] else "unreachable"] += 1
                self.assert_close(ev["theta"][i], nan_or(j["theta"], 3), what + " theta")
                self.assert_close(ev["alpha"][i], nan_or(j["alpha"], 3), what + " alpha")
                self.assert_close(ev["J"][i], nan_or(j["J"], (3, 3)), what + " J")
                self.assert_close(ev["tau"][i], nan_or(j["tau"], 3), what + " tau")
                self.assert_close(ev["force"][i], nan_or(j["force"], 3), what + " force")
                for key in ("det_Jp", "type1_margin", "type2_margin"):
                    self.assert_close(ev[key][i], np.nan if j[key] is None else j[key], what + " " + key)
                if not j["reachable"]:
                    self.assertTrue(np.isnan(ev["theta"][i]).all() and np.isnan(ev["tau"][i]).all(), what)
                if j["force"] is not None and np.any(np.asarray(j["force"]) != 0.0):
                    seen["force"] += 1
        self.assertGreater(seen["reachable"], n)  # most poses reach in several modes
        self.assertGreaterEqual(seen["unreachable"], 8)
        return seen

    def test_job_design_all_modes(self):
        self.check(self.job.design(), None, np.random.default_rng(1), 8)

    def test_offsets_all_modes(self):
        offsets = (0.4, -0.5, 0.25)
        d = self.job.design(offsets=offsets)
        self.assertEqual(d.offsets, offsets)
        self.check(d, offsets, np.random.default_rng(2), 5)

    def test_moving_axes_all_modes(self):
        with open(SMALL) as f:
            text = f.read().replace("[[trajectory]]", "[design.carriage]\nmass = [1.5, 2.0, 0.7]\n\n[[trajectory]]", 1)
        job = self.write(text, "carriage.toml")
        offsets = (-0.2, 0.3, 0.1)
        seen = self.check(pkmx.load_job(job).design(offsets=offsets), offsets, np.random.default_rng(9), 5, job, True)
        self.assertGreater(seen["force"], 0)

    def test_inverse_kinematics_agrees_with_evaluate(self):
        p, _, _ = random_samples(np.random.default_rng(3), 200)
        p[::7, 0] = 2.5
        d = self.job.design(offsets=(0.1, 0.2, -0.3))
        for m in MODES:
            ik = pkmx.inverse_kinematics(d, p, mode=m)
            ev = pkmx.evaluate(d, p, mode=m)
            self.assertTrue(np.array_equal(ik["reachable"], ev["reachable"]))
            self.assertFalse(ik["reachable"][::7].any())
            self.assertTrue(np.isnan(ik["theta"][~ik["reachable"]]).all())
            self.assertTrue(np.isnan(ik["alpha"][~ik["reachable"]]).all())
            self.assertFalse(np.isnan(ik["theta"][ik["reachable"]]).any())
            self.assertTrue(same_route(ik["theta"], ev["theta"]))
            self.assertTrue(same_route(ik["alpha"], ev["alpha"]))


class ShapesAndInputs(Base):
    def test_shapes_and_dtypes(self):
        n = 7
        p, v, a = random_samples(np.random.default_rng(4), n)
        ev = pkmx.evaluate(self.job.design(), p, v, a)
        shapes = {"theta": (n, 3), "alpha": (n, 3), "J": (n, 3, 3), "det_Jp": (n,), "type1_margin": (n,),
                  "type2_margin": (n,), "tau": (n, 3), "force": (n, 3), "reachable": (n,), "status": (n,)}
        self.assertEqual(set(ev), set(shapes))
        for k, shape in shapes.items():
            self.assertEqual(ev[k].shape, shape, k)
        for k in FLOAT_KEYS:
            self.assertEqual(ev[k].dtype, np.float64, k)
        self.assertEqual(ev["reachable"].dtype, np.bool_)
        self.assertEqual(ev["status"].dtype, np.uint8)
        self.assertTrue(np.array_equal(ev["reachable"], ev["status"] != 1))
        ik = pkmx.inverse_kinematics(self.job.design(), p)
        self.assertEqual({k: x.shape for k, x in ik.items()}, {"theta": (n, 3), "alpha": (n, 3), "reachable": (n,)})

    def test_one_sample_and_broadcast(self):
        d = self.job.design()
        p, v, a = random_samples(np.random.default_rng(5), 6)
        one = pkmx.evaluate(d, p[2], v[2], a[2])
        self.assertEqual(one["theta"].shape, (1, 3))
        full = pkmx.evaluate(d, p, v, a)
        for k in FLOAT_KEYS:
            self.assertTrue(np.array_equal(one[k][0], full[k][2], equal_nan=True), k)
        # A (3,) velocity is every row's; lists are accepted too.
        b = pkmx.evaluate(d, p.tolist(), list(v[0]), a)
        c = pkmx.evaluate(d, p, np.tile(v[0], (6, 1)), a)
        for k in FLOAT_KEYS:
            self.assertTrue(np.array_equal(b[k], c[k], equal_nan=True), k)
        # pdot and pddot default to rest.
        rest = pkmx.evaluate(d, p)
        zero = pkmx.evaluate(d, p, np.zeros((6, 3)), np.zeros(3))
        self.assertTrue(np.array_equal(rest["tau"], zero["tau"], equal_nan=True))

    def test_non_contiguous_and_other_dtypes(self):
        d = self.job.design()
        p, v, a = random_samples(np.random.default_rng(6), 50)
        want = pkmx.evaluate(d, p, v, a)
        wide = np.zeros((50, 6))
        wide[:, ::2] = p
        strided = wide[:, ::2]
        self.assertFalse(strided.flags.c_contiguous)
        for name, arg in (("strided", strided), ("fortran", np.asfortranarray(p)), ("reversed", p[::-1][::-1]),
                          ("float32 exact", p.astype(np.float32).astype(np.float64))):
            got = pkmx.evaluate(d, arg, v, a)
            if name == "float32 exact":
                got32 = pkmx.evaluate(d, p.astype(np.float32), v, a)
                self.assertTrue(np.array_equal(got["tau"], got32["tau"], equal_nan=True), name)
                continue
            for k in FLOAT_KEYS:
                self.assertTrue(np.array_equal(got[k], want[k], equal_nan=True), f"{name} {k}")
        self.assertTrue(np.array_equal(p, strided))  # inputs are not modified

    def test_bad_inputs_raise_value_error(self):
        d = self.job.design()
        p = np.zeros((4, 3))
        with self.assertRaisesRegex(ValueError, r"p: expected shape \(N, 3\) or \(3,\), got \(4, 2\)"):
            pkmx.evaluate(d, np.zeros((4, 2)))
        with self.assertRaisesRegex(ValueError, "pdot: expected 4 rows"):
            pkmx.evaluate(d, p, np.zeros((5, 3)))
        with self.assertRaisesRegex(ValueError, "mode: expected three of"):
            pkmx.evaluate(d, p, mode="++")
        with self.assertRaisesRegex(ValueError, "poses"):
            pkmx.inverse_kinematics(d, "not numbers")
        with self.assertRaisesRegex(ValueError, "threads"):
            pkmx.evaluate(d, p, threads=0)
        with self.assertRaisesRegex(ValueError, r"offsets: expected \|s2\| <= stroke/2"):
            self.job.design(offsets=(0.0, 0.6, 0.0))

    def test_axes_at_rest_equal_no_axes(self):
        d = self.job.design(offsets=(0.1, 0.0, -0.1))
        p, v, a = random_samples(np.random.default_rng(7), 4)
        rest = pkmx.evaluate(d, p, v, a)
        zeros = pkmx.evaluate(d, p, v, a, axis_vel=np.zeros((4, 3)), axis_acc=np.zeros(3))
        for k in FLOAT_KEYS:
            self.assertTrue(same_route(rest[k], zeros[k]), k)
        moving = pkmx.evaluate(d, p, v, a, axis_vel=(0.0, 0.1, 0.0))
        self.assertFalse(np.array_equal(rest["tau"], moving["tau"], equal_nan=True))
        with self.assertRaisesRegex(ValueError, "axis_acc: expected 4 rows"):
            pkmx.evaluate(d, p, v, a, axis_acc=np.zeros((5, 3)))


class Jobs(Base):
    def test_malformed_job_raises_value_error_with_the_cli_message(self):
        with open(SMALL) as f:
            good = f.read()
        cases = {
            "design.crank_length": good.replace("crank_length = 1.0\ncoupler", "crank_length = -1.0\ncoupler"),
            "design.colour": good.replace("[design]\n", "[design]\ncolour = 3\n"),
            "study[1].limits.max_torque": good.replace("max_torque = 20.0", "max_torque = \"big\""),
        }
        for key, text in cases.items():
            with self.subTest(key=key):
                job = self.write(text)
                with self.assertRaises(ValueError) as caught:
                    pkmx.load_job(job)
                message = str(caught.exception)
                self.assertIn(job, message)
                self.assertIn(f"'{key}'", message)
                self.assertIn("expected", message)
                r = cli("inspect", job, "--pose", "0,0,0")
                self.assertEqual(r.returncode, 2)
                self.assertEqual(r.stderr.strip(), "pkmx: error: " + message)
        with self.assertRaises(ValueError):
            pkmx.explore(self.path("job.toml"), self.path("x.h5"))
        self.assertFalse(os.path.exists(self.path("x.h5")))

    def test_job_attributes(self):
        self.assertEqual(self.job.studies, ["3RRR", "3(P)RRR"])
        self.assertEqual(sorted(self.job.modes), sorted(MODES))
        self.assertEqual(self.job.file, SMALL)
        d = self.job.design()
        self.assertEqual(d.offsets, (0.0, 0.0, 0.0))
        self.assertEqual(d.strokes, (1.0, 1.0, 1.0))
        self.assertTrue(np.allclose(d.bases, [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]))
        moved = self.job.design(offsets=(0.5, 0.0, 0.0))
        self.assertTrue(np.allclose(moved.bases[0], [-0.5, 1.33]))
        self.assertTrue(np.allclose(np.linalg.norm(d.platform_joints, axis=1), 0.2))


class ExploreAndSummary(Base):
    def test_explore_and_summary_equal_the_cli(self):
        ref = self.path("cli.h5")
        r = cli("explore", SMALL, "-o", ref, "--quiet", "--threads", "1")
        self.assertEqual(r.returncode, 0, r.stderr)
        out = self.path("py.h5")
        self.assertEqual(pkmx.explore(SMALL, out, threads=2), out)
        self.assertFalse(os.path.exists(out + ".ckpt"))
        if shutil.which("h5diff") is None:
            self.skipTest("h5diff not installed")
        diff = subprocess.run(["h5diff", "-r", ref, out], capture_output=True, text=True)
        self.assertEqual(diff.returncode, 0, diff.stdout[-2000:])
        r = cli("summary", ref, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(pkmx.summary(out), json.loads(r.stdout))
        self.assertEqual([s["study"] for s in pkmx.summary(out)], ["3RRR", "3(P)RRR"])

    def test_optimise_and_summary_equal_the_cli(self):
        job = os.path.join(SOURCE, "tests", "cli", "optimise.toml")
        ref = self.path("cli.h5")
        r = cli("optimise", job, "-o", ref, "--quiet", "--threads", "1", "--seed", "5")
        self.assertEqual(r.returncode, 0, r.stderr)
        out = self.path("py.h5")
        self.assertEqual(pkmx.optimise(job, out, threads=2, seed=5), out)
        if shutil.which("h5diff") is None:
            self.skipTest("h5diff not installed")
        diff = subprocess.run(["h5diff", "-r", ref, out], capture_output=True, text=True)
        self.assertEqual(diff.returncode, 0, diff.stdout[-2000:])
        r = cli("summary", ref, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(pkmx.summary(out), json.loads(r.stdout))
        with self.assertRaises(ValueError):
            pkmx.optimise(self.write("[design]\n"), self.path("x.h5"))

    def test_online_optimise_and_summary_equal_the_cli(self):
        # Online studies (strategy = "online") run through the same library call; the summary
        # (strategy, offline vs online) is the CLI's.
        job = os.path.join(SOURCE, "tests", "cli", "online.toml")
        ref = self.path("online-cli.h5")
        r = cli("optimise", job, "-o", ref, "--quiet", "--threads", "1")
        self.assertEqual(r.returncode, 0, r.stderr)
        out = self.path("online-py.h5")
        self.assertEqual(pkmx.optimise(job, out, threads=2), out)
        r = cli("summary", ref, "--json")
        self.assertEqual(r.returncode, 0, r.stderr)
        summary = pkmx.summary(out)
        cli_summary = json.loads(r.stdout)
        if NATIVE_BUILD:
            # Under PKMX_NATIVE the module's and the CLI's routes differ by roundings (fused
            # multiply-adds), and the online search's SLSQP steps (a sequence of QPs) can carry such
            # a difference to another local optimum: the same studies and strategies, each result
            # never worse than its offline optimum.
            self.assertEqual([s["study"] for s in summary], [s["study"] for s in cli_summary])
            for a in summary:
                if a["max_torque"] is not None:
                    self.assertLessEqual(a["max_torque"], a["offline_max_torque"])
        else:
            self.assertEqual(summary, cli_summary)
        self.assertEqual([s["strategy"] for s in summary], ["online"] * 3)
        self.assertLessEqual(summary[0]["max_torque"], summary[0]["offline_max_torque"])

    def test_sigint_is_python_s_again_after_explore(self):
        pkmx.explore(SMALL, self.path("a.h5"))
        with self.assertRaises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)

    def test_summary_errors(self):
        with self.assertRaises(FileNotFoundError):
            pkmx.summary(self.path("nope.h5"))
        with self.assertRaises(OSError):
            pkmx.summary(self.write("not hdf5", "x.h5"))


class Parallel(Base):
    N = 100_000

    def samples(self):
        p, v, a = random_samples(np.random.default_rng(8), self.N)
        return self.job.design(offsets=(0.2, -0.3, 0.1)), p, v, a

    def test_results_do_not_depend_on_the_thread_count(self):
        d, p, v, a = self.samples()
        one = pkmx.evaluate(d, p, v, a, mode="+-+", threads=1)
        two = pkmx.evaluate(d, p, v, a, mode="+-+", threads=2)
        for k in one:
            self.assertTrue(np.array_equal(one[k], two[k], equal_nan=True), k)

    def test_uses_more_than_one_thread(self):
        cpus = os.cpu_count() or 1
        if cpus < 2:
            self.skipTest(f"needs 2 CPUs, os.cpu_count() = {cpus}")
        d, p, v, a = self.samples()
        pkmx.evaluate(d, p, v, a)  # starts the workers
        ratios, start = [], time.perf_counter()
        while time.perf_counter() - start < 3.0:  # the best of a few: other processes share the machine
            c0, w0 = time.process_time(), time.perf_counter()
            pkmx.evaluate(d, p, v, a)
            ratios.append((time.process_time() - c0) / (time.perf_counter() - w0))
            if ratios[-1] > 1.05:
                break
        load = os.getloadavg()[0]
        if max(ratios) <= 1.05 and load > cpus:
            self.skipTest(f"machine busy (load {load:.1f} on {cpus} CPUs): CPU/wall {max(ratios):.2f} says nothing")
        self.assertGreater(max(ratios), 1.05, f"CPU time / wall time per call: {ratios}")

    def test_gil_is_released(self):
        d, p, v, a = self.samples()
        ticks, stop = [], threading.Event()

        def ticker():
            while not stop.is_set():
                ticks.append(time.perf_counter())

        t = threading.Thread(target=ticker)
        t.start()
        try:
            time.sleep(0.01)
            t0 = time.perf_counter()
            pkmx.evaluate(d, p, v, a, threads=1)
            t1 = time.perf_counter()
        finally:
            stop.set()
            t.join()
        lo, hi = t0 + 0.25 * (t1 - t0), t1 - 0.25 * (t1 - t0)
        inside = sum(lo < x < hi for x in ticks)
        self.assertGreater(inside, 0, f"no Python progress during the middle half of a {t1 - t0:.3f} s call")


class Buildable(Base):
    """pkmx.buildable: the buildable measures of a design along samples, the values the explore
    output of a buildable study stores for that design (its kept mode, the study's trajectory)."""

    def test_equals_the_explore_columns(self):
        import h5py
        with open(SMALL) as f:
            text = f.read()
        text = text.replace("[design.crank]\nmass = 0.4\n", "[design.crank]\nmass = 0.4\nwidth = 0.015\nresolution = 4e-4\n")
        text = text.replace("[design.coupler]\nmass = 0.4\n", "[design.coupler]\nmass = 0.4\nwidth = 0.01\nlayer = 1\n")
        text = text.replace("crank_length = [1.0, { min = 0.9, max = 1.0, step = 0.1 }, 1.0]\n", "")
        text = text.replace("details = [499, 0, 7]\n", "")
        job = self.write(text)
        out = pkmx.explore(job, self.path("b.h5"), threads=2)
        loaded = pkmx.load_job(job)
        checked = 0
        with h5py.File(out) as f:
            t = f["trajectories"]["line"]
            p, v, a = t["p"][()], t["pdot"][()], t["pddot"][()]
            g = f["studies"]["3(P)RRR"]
            names = [c.decode() for c in g.attrs["extra_columns"]]
            self.assertIn("min_clearance", names)
            traj = g["trajectory"][()]
            for row in range(0, g["status"].shape[0], 7):
                if not g["feasible"][row] or traj[row] != 0:
                    continue
                d = loaded.design(offsets=tuple(g["offsets"][row]))
                mode = MODES[int(g["mode"][row])]  # the working-mode code, as MODES lists them
                b = pkmx.buildable(d, p, v, a, mode=mode, moving=(True, True, True))
                self.assertTrue(b["evaluated"])
                for name in (n for n in names if not n.startswith(("workspace_", "singularity_"))):
                    if NATIVE_BUILD and name.endswith(("_sample", "_pair", "_body")):
                        continue  # where an extremum is reached can move on a near-tie under native
                    if NATIVE_BUILD:
                        self.assertTrue(same_route(np.float64(b[name]), np.float64(g[name][row])), f"row {row} {name}")
                    else:
                        self.assertEqual(np.float64(b[name]).tobytes(), np.float64(g[name][row]).tobytes(),
                                         f"row {row} {name}")
                checked += 1
        self.assertGreater(checked, 3)
        # Unreachable samples: not evaluated, NaN values.
        b = pkmx.buildable(loaded.design(), [[3.0, 0.0, 0.0]])
        self.assertFalse(b["evaluated"])
        self.assertTrue(np.isnan(b["min_clearance"]))


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], *sys.argv[3:]])
