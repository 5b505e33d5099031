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


class Version(unittest.TestCase):
    """pkmx --version names the SIMD target its kernels dispatch to. The executable carries its
    own copy of Highway's CPU detection (src/cli/hwy_runtime.cpp): checked here against the
    CPU flags the kernel reports, independently of Highway."""

    def test_version_names_the_dispatch_target(self):
        r = run("--version")
        self.assertEqual(r.returncode, 0, r.stderr)
        m = re.fullmatch(r"pkmx \d+\.\d+\.\d+ \(SIMD: (\w+)\)\n", r.stdout)
        self.assertIsNotNone(m, r.stdout)
        target = m.group(1)
        self.assertIn(target, ["SCALAR", "SSSE3", "SSE4", "AVX2", "AVX3"])
        try:
            flags = set(re.search(r"^flags\s*:(.*)$", read("/proc/cpuinfo"), re.M).group(1).split())
        except (OSError, AttributeError):
            self.skipTest("no /proc/cpuinfo flags")
        # The extensions Highway 1.0 compiles each target with (HWY_TARGET_STR in
        # hwy/ops/set_macros-inl.h), by the kernel's names. (Highway's own check also asks for
        # LZCNT with AVX2; some virtual machines' kernels do not list it, "abm", though CPUID has it.)
        groups = [("SSSE3", {"sse2", "ssse3"}), ("SSE4", {"sse4_1", "sse4_2", "pclmulqdq", "aes"}),
                  ("AVX2", {"avx", "avx2", "bmi1", "bmi2", "fma", "f16c"}),
                  ("AVX3", {"avx512f", "avx512vl", "avx512dq", "avx512bw"})]
        expected = "SCALAR"
        for name, needs in groups:
            if not needs <= flags:
                break
            expected = name
        self.assertEqual(target, expected)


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

    def test_threads_give_the_same_file_layout(self):
        """Not only the same values: the same file, every object and every stored chunk at the
        same byte offset (only the objects' modification times may differ). Small chunks (7
        rows) and two studies make the writer store chunks while a study's end is written."""
        def layout(path):
            out = {"size": os.path.getsize(path)}
            with h5py.File(path, "r") as f:
                def visit(name, obj):
                    out[name] = h5py.h5o.get_info(obj.id).addr
                    if isinstance(obj, h5py.Dataset) and obj.chunks is not None:
                        n = obj.id.get_num_chunks()
                        out[name] = (out[name], [obj.id.get_chunk_info(i).byte_offset for i in range(n)])
                f.visititems(visit)
            return out
        one = layout(self.explore(SMALL, "one.h5", "--threads", "1", "--block", "7"))
        for k in range(4):
            two = layout(self.explore(SMALL, f"two{k}.h5", "--threads", "2", "--block", "7"))
            self.assertEqual(one, two, f"run {k} at 2 threads")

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


def h5diff(a, b):
    return subprocess.run(["h5diff", "-r", a, b], capture_output=True, text=True)


class Shards(Base):
    def test_merge_of_shards_equals_single_run(self):
        single = self.explore(SMALL, "single.h5", "--block", "16")
        for n in (1, 3, 7):
            d = self.path(f"shards{n}")
            for k in range(1, n + 1):
                r = run("explore", SMALL, "--shard", f"{k}/{n}", "-o", d, "--quiet", "--block", "16")
                self.assertEqual(r.returncode, 0, r.stderr)
            files = sorted(os.path.join(d, f) for f in os.listdir(d))
            self.assertEqual(len(files), n)
            merged = self.path(f"merged{n}.h5")
            r = run("merge", *files, "-o", merged)
            self.assertEqual(r.returncode, 0, r.stderr)
            diff = h5diff(single, merged)
            self.assertEqual(diff.returncode, 0, f"{n} shards: " + diff.stdout[-3000:])

    def test_merge_refuses_missing_duplicate_and_foreign_shards(self):
        d = self.path("s")
        for k in (1, 2, 3):
            self.assertEqual(run("explore", SMALL, "--shard", f"{k}/3", "-o", d, "--quiet").returncode, 0)
        f = [os.path.join(d, f"shard-{k}-of-3.h5") for k in (1, 2, 3)]
        r = run("merge", f[0], f[2], "-o", self.path("m.h5"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("missing", r.stderr)
        self.assertFalse(os.path.exists(self.path("m.h5")))
        r = run("merge", f[0], f[1], f[1], f[2], "-o", self.path("m.h5"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("more than one shard", r.stderr)
        other = self.path("other.toml")
        with open(other, "w") as out:
            out.write(read(SMALL).replace("rate = 200", "rate = 100", 1))
        self.assertEqual(run("explore", other, "--shard", "2/3", "-o", self.path("o"), "--quiet").returncode, 0)
        r = run("merge", f[0], os.path.join(self.path("o"), "shard-2-of-3.h5"), f[2], "-o", self.path("m.h5"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("another job", r.stderr)
        self.assertFalse(os.path.exists(self.path("m.h5")))

    def test_more_shards_than_points(self):
        job = self.path("one.toml")
        with open(job, "w") as out:
            out.write(read(SMALL).split("[[study]]\nname = \"3(P)RRR\"")[0].replace('"back"', '"back"'))
        single = self.explore(job, "single.h5")
        d = self.path("many")
        for k in range(1, 6):
            self.assertEqual(run("explore", job, "--shard", f"{k}/5", "-o", d, "--quiet").returncode, 0)
        merged = self.path("m.h5")
        r = run("merge", *sorted(os.path.join(d, x) for x in os.listdir(d)), "-o", merged)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(h5diff(single, merged).returncode, 0)

    def test_slurm_shard_needs_the_environment(self):
        env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
        r = run("explore", SMALL, "--shard", "slurm", "-o", self.path("d"), env=env)
        self.assertEqual(r.returncode, 2)
        self.assertIn("SLURM_ARRAY_TASK_ID", r.stderr)
        env.update(SLURM_ARRAY_TASK_ID="5", SLURM_ARRAY_TASK_MIN="4", SLURM_ARRAY_TASK_COUNT="3")
        r = run("explore", SMALL, "--shard", "slurm", "-o", self.path("d"), "--quiet", env=env)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(os.path.exists(os.path.join(self.path("d"), "shard-2-of-3.h5")))


class Resume(Base):
    def medium_job(self):
        text = read(SMALL).replace("step = 0.25", "step = 0.1")
        job = self.path("medium.toml")
        with open(job, "w") as f:
            f.write(text)
        return job

    def kill_at_progress(self, args, ckpt, fraction, rows):
        """Starts pkmx, SIGKILLs it once its checkpoint holds `fraction` of the rows (84 bytes
        each), whatever the machine's speed. Returns False if it finished first."""
        p = subprocess.Popen([PKMX, *args])
        target = 64 + fraction * rows * 84
        while p.poll() is None:
            if os.path.exists(ckpt) and os.path.getsize(ckpt) >= target:
                p.kill()
                p.wait()
                return True
            time.sleep(0.002)
        return False

    def test_sigkill_at_many_moments_then_resume_is_identical(self):
        job = self.medium_job()
        reference = self.explore(job, "ref.h5", "--block", "32")
        with h5py.File(reference) as f:
            rows = sum(int(f["studies"][n].attrs["count"]) for n in f["studies"])
        out = self.path("out.h5")
        ckpt = out + ".ckpt"
        fresh = ["explore", job, "-o", out, "--quiet", "--block", "32"]
        for i, frac in enumerate([0.02, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9]):
            with self.subTest(kill_at=frac):
                for f in (out, ckpt, out + ".partial"):
                    if os.path.exists(f):
                        os.remove(f)
                self.assertTrue(self.kill_at_progress(fresh, ckpt, frac, rows), "finished before the kill")
                self.assertFalse(os.path.exists(out))
                if i % 2:  # a resumed run killed again: the next resume continues the last
                    self.kill_at_progress(fresh[:-2] + ["--resume"], ckpt, min(0.95, frac + 0.05), rows)
                r = run("explore", job, "-o", out, "--quiet", "--resume")
                self.assertEqual(r.returncode, 0, r.stderr)
                self.assertFalse(os.path.exists(ckpt))
                diff = h5diff(reference, out)
                self.assertEqual(diff.returncode, 0, diff.stdout[-2000:])
        r = run("explore", job, "-o", out, "--resume")
        self.assertEqual(r.returncode, 0)
        self.assertIn("already complete", r.stderr)

    def test_torn_checkpoint_tail_is_ignored(self):
        job = self.medium_job()
        reference = self.explore(job, "ref.h5", "--block", "64")
        out = self.path("out.h5")
        p = subprocess.Popen([PKMX, "explore", job, "-o", out, "--quiet", "--block", "64"])
        while not (os.path.exists(out + ".ckpt") and os.path.getsize(out + ".ckpt") > 10000) and p.poll() is None:
            time.sleep(0.002)
        p.send_signal(signal.SIGINT)
        self.assertEqual(p.wait(), 130)
        ckpt = out + ".ckpt"
        size = os.path.getsize(ckpt)
        self.assertGreater(size, 100)
        with open(ckpt, "ab") as f:
            f.write(b"BLK1" + b"\x00" * 37)  # a torn record
        r = run("explore", job, "-o", out, "--quiet", "--resume")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(h5diff(reference, out).returncode, 0)

    def test_resume_refuses_another_jobs_checkpoint(self):
        job = self.medium_job()
        out = self.path("out.h5")
        p = subprocess.Popen([PKMX, "explore", job, "-o", out, "--quiet", "--block", "64"])
        while not (os.path.exists(out + ".ckpt") and os.path.getsize(out + ".ckpt") > 1000) and p.poll() is None:
            time.sleep(0.002)
        p.send_signal(signal.SIGTERM)
        self.assertEqual(p.wait(), 143)
        r = run("explore", SMALL, "-o", out, "--resume")
        self.assertEqual(r.returncode, 2)
        self.assertIn("another job", r.stderr)


class Interrupted(Base):
    def big_job(self):
        text = read(SMALL).replace("step = 0.25", "step = 0.005").replace("rate = 200", "rate = 1000")
        job = self.path("big.toml")
        with open(job, "w") as f:
            f.write(text)
        return job

    def wait_until_working(self, p, out):
        """Waits until the run has written its first checkpoint (so it is past start-up and
        parsing, whatever the machine's load), then checks it is still going."""
        deadline = time.monotonic() + 60.0
        while not os.path.exists(out + ".ckpt") and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        self.assertTrue(os.path.exists(out + ".ckpt"), "the run should have written its checkpoint")
        self.assertIsNone(p.poll(), "the run should still be going")

    def test_sigkill_leaves_no_output(self):
        out = self.path("big.h5")
        p = subprocess.Popen([PKMX, "explore", self.big_job(), "-o", out, "--quiet"])
        self.wait_until_working(p, out)
        p.kill()
        p.wait()
        self.assertFalse(os.path.exists(out))

    def test_sigterm_stops_cleanly(self):
        out = self.path("big.h5")
        p = subprocess.Popen([PKMX, "explore", self.big_job(), "-o", out, "--quiet"], stderr=subprocess.PIPE,
                             text=True)
        self.wait_until_working(p, out)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
        self.assertEqual(p.returncode, 128 + signal.SIGTERM, err)
        self.assertFalse(os.path.exists(out))
        self.assertFalse(os.path.exists(out + ".partial"))
        self.assertTrue(os.path.exists(out + ".ckpt"), "the checkpoint is kept for --resume")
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
            "study[1].details": good.replace("details = [499, 0, 7]", "details = [500]"),
            "study[1].details[2]": good.replace("details = [499, 0, 7]", "details = [1, 2, 1]"),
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
            "type2_margin", "tau", "force"}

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
        self.assertIsNone(j["force"])

    def test_moving_axes_match_the_external_reference(self):
        """tau and force of moving axes through the CLI, against tests/data/moving-axes-dynamics.json."""
        with open(os.path.join(SOURCE, "tests", "data", "moving-axes-dynamics.json")) as f:
            doc = json.load(f)
        triple = lambda v: ",".join(repr(float(x)) for x in v)
        for case in doc["cases"][:3]:
            d = case["design"]
            job = self.path(f"ref_{case['id']}.toml")
            text = (
                "[design]\n"
                f"base = {d['base']}\nrail = {d['rail']}\nstroke = 4.0\n"
                f"crank_length = {d['crank_length']}\ncoupler_length = {d['coupler_length']}\n"
                f"gravity = {d['gravity']}\n"
                f"[design.platform]\njoints = {d['platform_joints']}\n"
                f"mass = {d['platform_mass']}\ninertia = {d['platform_inertia']}\n"
                f"[design.crank]\nmass = {d['crank_mass']}\ninertia = {d['crank_inertia']}\n"
                f"[design.coupler]\nmass = {d['coupler_mass']}\ninertia = {d['coupler_inertia']}\n"
                f"[design.carriage]\nmass = {d['carriage_mass']}\n"
                "[[trajectory]]\nname = \"line\"\nstart = [0.0, 0.0, 0.0]\nend = [0.1, 0.0, 0.0]\nduration = 1.0\n")
            with open(job, "w") as f:
                f.write(text)
            args = ["inspect", job, "--pose=" + triple(case["pose"]), "--vel=" + triple(case["pose_vel"]),
                    "--acc=" + triple(case["pose_acc"]), "--offsets=" + triple(case["axis"]), "--mode", case["mode"],
                    "--json"]
            r = run(*args, "--axis-vel=" + triple(case["axis_vel"]), "--axis-acc=" + triple(case["axis_acc"]))
            self.assertEqual(r.returncode, 0, r.stderr)
            j = json.loads(r.stdout)
            for got, want in zip(j["tau"] + j["force"], case["tau"] + case["force"]):
                self.assertAlmostEqual(got, want, delta=1e-7 * (1 + abs(want)))
            # Without the axis options the axes are at rest: the offline torques.
            r = run(*args)
            self.assertEqual(r.returncode, 0, r.stderr)
            for got, want in zip(json.loads(r.stdout)["tau"], case["tau_with_axes_at_rest"]):
                self.assertAlmostEqual(got, want, delta=1e-7 * (1 + abs(want)))
        r = run("inspect", SMALL, "--pose", "0,0,0", "--axis-vel", "1,2")
        self.assertEqual(r.returncode, 2)
        self.assertIn("--axis-vel", r.stderr)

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
                # Nothing undocumented in the group beyond the documented subgroups and the
                # workspace datasets the study lists.
                extra = [e.decode() for e in g.attrs["extra_columns"]]
                self.assertEqual(bool(extra), study == "3(P)RRR")
                workspace_doc = read(os.path.join(SOURCE, "docs", "hdf5-layout.md")).split("### Workspace datasets")[1]
                for name in extra:
                    self.assertIn(f"`{name}`", workspace_doc)
                    self.assertEqual(g[name].shape, (n,))
                for key in g.keys():
                    self.assertTrue(key in documented or key in extra or key in ("axes", "best", "selected"), key)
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
                if study == "3(P)RRR":
                    self.assertEqual(list(g["selected"]["index"][:]), [0, 7, 499])
                    self.assertEqual(g["selected"]["tau"].shape[0], 3)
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
