#!/usr/bin/python3
"""Faults from outside, through the pkmx binary: a full disk (RLIMIT_FSIZE, with SIGXFSZ ignored,
so writes fail with EFBIG as they would with ENOSPC) during explore, merge and export; damaged
input files given to summary, export, merge and explore --resume; two runs on one output.

The contract (README, --help): exit 1 for run-time/environment failures, 2 for bad input, one
line `pkmx: error: FILE: what`, nothing under a final name unless complete, and --resume after a
failed run gives the file an uninterrupted run gives.

usage: test_faults.py PKMX SOURCE_DIR [unittest args]"""
import glob
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import h5py

PKMX = sys.argv[1]
SOURCE = sys.argv[2]
SMALL = os.path.join(SOURCE, "tests", "cli", "small.toml")
EXPORT_JOB = os.path.join(SOURCE, "tests", "export", "small_job.toml")


def file_size_limit(n):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of death by signal
        resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))
    return apply


def run(*args, limit=None, **kw):
    return subprocess.run([PKMX, *args], capture_output=True, text=True,
                          preexec_fn=file_size_limit(limit) if limit else None, **kw)


def cpu_of(*args, **kw):
    """The run and the CPU time (user + system) it cost."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = run(*args, **kw)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


_start_cpu = []


def start_cpu():
    """The CPU time of a run that does no work (pkmx --version, least of 3): the process's own
    start and exit, 10-20 ms in a release build, 0.3-0.5 s under the sanitizers (the shared
    HDF5's 47 libraries, instrumented). Refusals are checked against it."""
    if not _start_cpu:
        _start_cpu.append(min(cpu_of("--version", timeout=60)[1] for _ in range(3)))
    return _start_cpu[0]


def h5diff(a, b):
    return subprocess.run(["h5diff", "-r", a, b], capture_output=True, text=True)


class Base(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="pkmx-faults-")

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def path(self, name):
        return os.path.join(self.dir, name)

    def explore(self, out, *extra, job=SMALL):
        r = run("explore", job, "-o", self.path(out), "--quiet", *extra)
        self.assertEqual(r.returncode, 0, r.stderr)
        return self.path(out)

    def assert_one_line_error(self, r, code, *needles):
        self.assertEqual(r.returncode, code, r.stderr)
        lines = r.stderr.strip().splitlines()
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertTrue(lines[0].startswith("pkmx: error: "), lines[0])
        for n in needles:
            self.assertIn(n, lines[0])
        self.assertNotIn("HDF5-DIAG", r.stderr)
        return lines[0]

    def leftovers(self, folder=None):
        folder = folder or self.dir
        return sorted(f for f in os.listdir(folder) if "partial" in f)


class DiskFull(Base):
    def test_explore_fails_cleanly_then_resume_is_identical(self):
        reference = self.explore("ref.h5", "--block", "32")
        size = os.path.getsize(reference)
        out = self.path("out.h5")
        # Limits that stop the checkpoint (small) or the HDF5 file (larger) first.
        for limit in (30000, size // 3, (2 * size) // 3):
            with self.subTest(limit=limit):
                for f in (out, out + ".ckpt"):
                    if os.path.exists(f):
                        os.remove(f)
                r = run("explore", SMALL, "-o", out, "--quiet", "--block", "32", limit=limit)
                line = self.assert_one_line_error(r, 1, "out.h5", "File too large", "--resume")
                self.assertNotIn("errno", line)
                self.assertFalse(os.path.exists(out))
                self.assertEqual(self.leftovers(), [])
                self.assertTrue(os.path.exists(out + ".ckpt"))
                r = run("explore", SMALL, "-o", out, "--quiet", "--resume")
                self.assertEqual(r.returncode, 0, r.stderr)
                self.assertFalse(os.path.exists(out + ".ckpt"))
                d = h5diff(reference, out)
                self.assertEqual(d.returncode, 0, d.stdout[-2000:])

    def test_merge_fails_cleanly_then_succeeds(self):
        single = self.explore("single.h5", "--block", "16")
        d = self.path("shards")
        for k in (1, 2):
            r = run("explore", SMALL, "--shard", f"{k}/2", "-o", d, "--quiet", "--block", "16")
            self.assertEqual(r.returncode, 0, r.stderr)
        shards = [os.path.join(d, f"shard-{k}-of-2.h5") for k in (1, 2)]
        merged = self.path("merged.h5")
        r = run("merge", *shards, "-o", merged, limit=os.path.getsize(single) // 2)
        self.assert_one_line_error(r, 1, "merged.h5", "File too large")
        self.assertFalse(os.path.exists(merged))
        self.assertEqual(self.leftovers(), [])
        r = run("merge", *shards, "-o", merged)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(h5diff(single, merged).returncode, 0)

    def test_export_fails_cleanly_then_succeeds(self):
        results = self.explore("e.h5", job=EXPORT_JOB)
        with h5py.File(results) as f:
            study = f["studies"].attrs["names"][0].decode()
        out = self.path("export")
        r = run("export", results, "--best", study, "-o", out, limit=2000)
        self.assert_one_line_error(r, 1, "File too large")
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(self.dir) if f.startswith(".")], [], "no staging folder left")
        r = run("export", results, "--best", study, "-o", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(os.path.exists(os.path.join(out, "machine.json")))


class InputFaults(Base):
    """Every damaged input: exit 2, one line naming the file, from every reader."""

    @classmethod
    def setUpClass(cls):
        cls.root = tempfile.mkdtemp(prefix="pkmx-inputs-")
        p = lambda n: os.path.join(cls.root, n)
        r = run("explore", SMALL, "-o", p("good.h5"), "--quiet")
        assert r.returncode == 0, r.stderr
        for k in (1, 2):
            r = run("explore", SMALL, "--shard", f"{k}/2", "-o", p("shards"), "--quiet")
            assert r.returncode == 0, r.stderr
        other = p("other.toml")
        with open(SMALL) as f, open(other, "w") as o:
            o.write(f.read().replace("rate = 200", "rate = 100", 1))
        r = run("explore", other, "--shard", "2/2", "-o", p("other"), "--quiet")
        assert r.returncode == 0, r.stderr
        with open(p("good.h5"), "rb") as f:
            good = f.read()
        cls.faults = {}
        cls.faults["missing"] = p("missing.h5")
        with open(p("text.h5"), "w") as f:
            f.write("not an HDF5 file\n" * 100)
        cls.faults["not HDF5"] = p("text.h5")
        with open(p("empty.h5"), "wb"):
            pass
        cls.faults["empty"] = p("empty.h5")
        with open(p("truncated.h5"), "wb") as f:
            f.write(good[: len(good) // 2])
        cls.faults["truncated"] = p("truncated.h5")
        # A flipped byte inside the first fractal-heap header (checksummed metadata: the root
        # group's attributes are stored densely).
        bad = bytearray(good)
        at = good.find(b"FRHP")
        while at >= 0:
            bad[at + 12] ^= 0xFF
            at = good.find(b"FRHP", at + 1)
        with open(p("checksum.h5"), "wb") as f:
            f.write(bad)
        cls.faults["bad checksum"] = p("checksum.h5")
        with h5py.File(p("foreign.h5"), "w") as f:
            f["x"] = [1.0, 2.0]
        cls.faults["not a pkmx file"] = p("foreign.h5")
        with h5py.File(p("noformat.h5"), "w") as f:
            f.attrs["format"] = "pkmx-explore"
        cls.faults["pkmx attribute only"] = p("noformat.h5")
        cls.shard1 = os.path.join(cls.root, "shards", "shard-1-of-2.h5")
        cls.foreign_shard = os.path.join(cls.root, "other", "shard-2-of-2.h5")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.root, ignore_errors=True)

    def check(self, args, bad):
        r = run(*args)
        self.assert_one_line_error(r, 2, bad)

    def test_summary(self):
        for what, bad in self.faults.items():
            with self.subTest(what):
                self.check(["summary", bad], bad)

    def test_export(self):
        for what, bad in self.faults.items():
            with self.subTest(what):
                out = self.path("x")
                self.check(["export", bad, "--best", "3RRR", "-o", out], bad)
                self.assertFalse(os.path.exists(out))

    def test_merge(self):
        for what, bad in list(self.faults.items()) + [("another job's shard", self.foreign_shard)]:
            with self.subTest(what):
                out = self.path("m.h5")
                self.check(["merge", self.shard1, bad, "-o", out], bad)
                self.assertFalse(os.path.exists(out))
                self.assertEqual(self.leftovers(), [])

    def test_explore_resume_with_damaged_checkpoint(self):
        out = self.path("r.h5")
        ckpt = out + ".ckpt"
        for what, content in {"not a checkpoint": b"hello\n" * 20, "truncated header": b"PKMXCKP1\x40\x00",
                              "bad header checksum": b"PKMXCKP1" + b"\x04\x00\x00\x00abcd" + b"\x00" * 28}.items():
            with self.subTest(what):
                with open(ckpt, "wb") as f:
                    f.write(content)
                self.check(["explore", SMALL, "-o", out, "--quiet", "--resume"], ckpt)
                self.assertFalse(os.path.exists(out))


class AbsurdValues(Base):
    """Values that make the work absurd are refused when the job is read: exit 2 within a second
    (for explore --dry-run too, which must never do the work it estimates), naming file and key."""

    CASES = [
        ("rate = 200", "rate = 1e308", "trajectory[0].rate"),
        ("rate = 200", "rate = 5e6", "trajectory[0].rate"),
        ("duration = 0.6", "duration = 9000", "trajectory[1].rate"),  # 9000 s x 200 Hz: too many samples
        ("peak_linear_acceleration = 4.0", "peak_linear_acceleration = 1e-320", "trajectory[0].peak_linear_acceleration"),
        ("peak_linear_acceleration = 4.0", "peak_linear_acceleration = 1e300", "trajectory[0].peak_linear_acceleration"),
        ("peak_linear_acceleration = 4.0", "peak_linear_acceleration = 1e-8", "trajectory[0]"),
        ("peak_angular_acceleration = 5.2", "peak_angular_acceleration = 4e-310", "trajectory[0].peak_angular_acceleration"),
        ("duration = 0.6", "duration = 1e300", "trajectory[1].duration"),
        ("duration = 0.6", "duration = 3e6", "trajectory[1].duration"),
        ("duration = 0.6", "duration = 1e-9", "trajectory[1].duration"),
        ("max = 0.5, step = 0.25", "max = 0.5, step = 1e-320", "study[1].offsets.step"),
        ("max = 0.5, step = 0.25", "max = 0.5, step = 1e-9", "study[1].offsets"),
        ("crank_length = [1.0, { min = 0.9, max = 1.0, step = 0.1 }, 1.0]",
         "crank_length = [{ min = 0.1, max = 1.0, step = 1e-4 }, { min = 0.1, max = 1.0, step = 1e-4 }, "
         "{ min = 0.1, max = 1.0, step = 1e-4 }]",
         "study[1]"),
        ("crank_length = 1.0\ncoupler", "crank_length = 1e300\ncoupler", "design.crank_length"),
        ("stroke = 1.0", "stroke = 1e-310", "design.stroke"),
        ("radius = 0.2", "radius = 5e-324", "design.platform.radius"),
        ("mass = 0.4\ninertia", "mass = 1e200\ninertia", "design.platform.mass"),
        ("best_k = 2", "best_k = 2000000000", "output.best_k"),
        ("field_resolution = 31", "field_resolution = 100000", "output.field_resolution"),
        (("field_resolution = 31", "best_k = 2"), ("field_resolution = 4000", "best_k = 10"), "output"),
    ]

    def test_refused_at_parse_time_naming_file_and_key(self):
        with open(SMALL) as f:
            good = f.read()
        for i, (old, new, key) in enumerate(self.CASES):
            with self.subTest(new=new):
                text = good
                for o, n in zip(*((old, new) if isinstance(old, tuple) else ((old,), (new,)))):
                    self.assertIn(o, text)
                    text = text.replace(o, n, 1)
                job = self.path(f"absurd{i}.toml")
                with open(job, "w") as f:
                    f.write(text)
                for args in (["explore", job, "--dry-run"], ["explore", job, "-o", self.path("o.h5")],
                             ["inspect", job, "--pose", "0,0,0"]):
                    # CPU time of the child, not wall time: a refusal does no work, however
                    # loaded the machine is (the 30 s timeout catches a hang); beyond the
                    # process's own start, at most 0.5 s (the work these values ask for would
                    # take hours).
                    r, cpu = cpu_of(*args, timeout=30)
                    line = self.assert_one_line_error(r, 2, job, f"key '{key}", "expected")
                    self.assertLess(cpu - start_cpu(), 0.5,
                                    f"{args[0]} used {cpu:.2f} s of CPU (a run doing nothing {start_cpu():.2f} s): {line}")
                self.assertFalse(os.path.exists(self.path("o.h5")))


class CsvLimits(Base):
    """A csv trajectory is bad input like the job file: missing, malformed or beyond the job's
    limits (jobs/README.md, "Limits"), it ends in exit 2 naming the CSV file and line, before any
    work and with no output, from explore, its dry run and inspect. Also pkmx export --rate
    beyond the job's limits."""

    def job_with(self, csv_text):
        with open(EXPORT_JOB) as f:
            text = f.read()
        self.assertIn('csv = "small_path.csv"', text)
        job = self.path("job.toml")
        with open(job, "w") as f:
            f.write(text.replace('csv = "small_path.csv"', 'csv = "path.csv"'))
        if csv_text is not None:
            with open(self.path("path.csv"), "w") as f:
                f.write(csv_text)
        return job

    def test_bad_csv_is_bad_input(self):
        rows = "".join(f"{k / 100},{k / 1000},0,0\n" for k in range(10))
        cases = [(None, "path.csv:0: expected a readable file"),
                 ("t,x,y,phi\n0,0,0,0\n1e-300,0,0,0\n" + rows, "path.csv:3: expected t >= 0 + 1e-6"),
                 ("t,x,y,phi\n" + rows + "0.5,2e9,0,0\n", "path.csv:12: expected a number of magnitude at most 1e9"),
                 ("t,x,y,phi\n" + rows + "2e6,0,0,0\n", "path.csv:12: expected a trajectory of at most 1e6 s")]
        for csv_text, needle in cases:
            with self.subTest(needle=needle):
                if os.path.exists(self.path("path.csv")):
                    os.remove(self.path("path.csv"))
                job = self.job_with(csv_text)
                for args in (["explore", job, "--dry-run"], ["explore", job, "-o", self.path("o.h5")]):
                    r = run(*args, timeout=60)
                    self.assert_one_line_error(r, 2, self.path(needle))
                self.assertFalse(os.path.exists(self.path("o.h5")))

    def test_export_rate_beyond_the_limits(self):
        results = self.explore("e.h5", job=EXPORT_JOB)
        with h5py.File(results) as f:
            study = f["studies"].attrs["names"][0].decode()
        for rate in ("1e7", "2000000"):
            with self.subTest(rate=rate):
                r, cpu = cpu_of("export", results, "--best", study, "-o", self.path("x"), "--rate", rate, timeout=60)
                self.assert_one_line_error(r, 2, "--rate: expected at most 1e6 Hz and 1e6 samples")
                self.assertLess(cpu - start_cpu(), 2.0, "refused before the work")
                self.assertFalse(os.path.exists(self.path("x")))


class TextFaults(Base):
    """Job text Debian's toml++ 3.3 would mishandle (docs/hardening.md) never reaches it as
    written: the fuzzer's findings are ordinary syntax errors, bytes that are not UTF-8 and the
    code points pkmx's reader reserves are refused before parsing; exit 2, one line naming the
    file and the position, for every subcommand reading a job."""

    FINDINGS = os.path.join(SOURCE, "tests", "fuzz", "regressions", "job")

    def check(self, job, *needles, expected="expected valid TOML"):
        for args in (["explore", job, "--dry-run"], ["explore", job, "-o", self.path("o.h5")],
                     ["inspect", job, "--pose", "0,0,0"], ["optimise", job, "-o", self.path("p.h5")]):
            with self.subTest(args=args[0], job=os.path.basename(job)):
                r = run(*args, timeout=30)
                self.assert_one_line_error(r, 2, job, expected, *needles)
        self.assertFalse(os.path.exists(self.path("o.h5")))
        self.assertFalse(os.path.exists(self.path("p.h5")))

    def test_fuzz_findings_are_syntax_errors(self):
        self.check(os.path.join(self.FINDINGS, "tomlplusplus-unreachable-whitespace"),
                   "a syntax error at line 31, column 11")
        self.check(os.path.join(self.FINDINGS, "tomlplusplus-unreachable-bare-value"), "a syntax error at line 31")

    def test_bad_utf8_and_reserved_code_points_are_refused(self):
        with open(SMALL, "rb") as f:
            good = f.read()
        cases = [(b"x = 1 # \xc3\n", "bytes that are not UTF-8 (0xC3) at line 1, column 9"),
                 ("# \U000f00e9\n".encode(), "a private-use character U+F00E9")]
        for i, (extra, needle) in enumerate(cases):
            job = self.path(f"text{i}.toml")
            with open(job, "wb") as f:
                f.write(extra + good)
            self.check(job, needle)

    def test_upstream_example_reaches_the_job_reader(self):
        # marzer/tomlplusplus#190's text: valid TOML, so the job reader judges it (an unknown key).
        with open(SMALL, "rb") as f:
            good = f.read()
        job = self.path("upstream.toml")
        with open(job, "wb") as f:
            f.write(b's = """\\\n\xc2\xa7"""\n' + good)
        self.check(job, "'s'", expected="")

    def test_non_ascii_in_comments_and_strings_is_fine(self):
        with open(SMALL, encoding="utf-8") as f:
            text = f.read().replace('name = "line"', 'name = "line \u00e9\u00b0" # 30\u00b0, caf\u00e9', 1)
        job = self.path("accents.toml")
        with open(job, "w", encoding="utf-8") as f:
            f.write("# \u00a7 \u3001 \ufb01\n" + text)
        r = run("explore", job, "--dry-run", timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)


class Signals(Base):
    """SIGINT/SIGTERM while merge or export writes: exit 130/143 with one line, and neither the
    output nor its OUT.partial (merge) or staging folder (export) left behind. The signal is sent
    as soon as the partial output exists, so it lands while the command writes; should the
    command finish first on a loaded machine (exit 0, a complete output: also correct), the
    attempt is repeated with a fresh output, up to 5 times."""

    def interrupt(self, args, partial_glob, out, sig):
        for attempt in range(5):
            p = subprocess.Popen([PKMX, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            deadline = time.monotonic() + 120
            while not glob.glob(partial_glob) and p.poll() is None and time.monotonic() < deadline:
                time.sleep(0.0005)
            if p.poll() is None:
                p.send_signal(sig)
            _, err = p.communicate(timeout=300)
            if p.returncode == 0:
                self.assertTrue(os.path.exists(out), err)
                shutil.rmtree(out) if os.path.isdir(out) else os.remove(out)
                continue
            self.assertEqual(p.returncode, 128 + sig, err)
            lines = err.strip().splitlines()
            self.assertEqual(lines[-1], f"pkmx: interrupted by signal {int(sig)}; nothing written", err)
            self.assertNotIn("HDF5-DIAG", err)
            self.assertFalse(os.path.exists(out), "no output under its final name")
            self.assertEqual(glob.glob(partial_glob), [], "no partial output left")
            return
        self.fail(f"{args[0]} finished before the signal 5 times")

    def test_merge(self):
        with open(SMALL) as f:
            text = f.read()
        # About 70,000 design points at 9 samples each: a merge of about a second.
        for old, new in (("step = 0.25", "step = 0.04"), ("rate = 200", "rate = 10"),
                         ("workspace = true\n", ""), ("workspace_resolution = 32\n", ""),
                         ("details = [499, 0, 7]\n", ""), ("singularity_fields = true", "singularity_fields = false")):
            self.assertIn(old, text)
            text = text.replace(old, new)
        job = self.path("merge.toml")
        with open(job, "w") as f:
            f.write(text)
        shards = self.path("shards")
        for k in (1, 2):
            r = run("explore", job, "--shard", f"{k}/2", "-o", shards, "--quiet")
            self.assertEqual(r.returncode, 0, r.stderr)
        inputs = [os.path.join(shards, f"shard-{k}-of-2.h5") for k in (1, 2)]
        out = self.path("merged.h5")
        for sig in (signal.SIGINT, signal.SIGTERM):
            with self.subTest(signal=sig.name):
                self.interrupt(["merge", *inputs, "-o", out], out + ".partial", out, sig)
        r = run("merge", *inputs, "-o", out)  # nothing stale in the way
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(run("summary", out).returncode, 0)

    def test_export(self):
        results = self.explore("e.h5", job=EXPORT_JOB)
        with h5py.File(results) as f:
            study = f["studies"].attrs["names"][0].decode()
        out = self.path("export")
        # 20 kHz: about 16 MB of files, written over about a second.
        args = ["export", results, "--best", study, "-o", out, "--rate", "20000"]
        for sig in (signal.SIGINT, signal.SIGTERM):
            with self.subTest(signal=sig.name):
                self.interrupt(args, os.path.join(self.dir, ".export.partial-*"), out, sig)
        self.assertEqual([f for f in os.listdir(self.dir) if f.startswith(".")], [], "no staging folder left")
        r = run(*args)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(os.path.exists(os.path.join(out, "machine.json")))


class Concurrent(Base):
    def test_second_run_on_one_output_is_refused(self):
        with open(SMALL) as f:
            text = f.read().replace("step = 0.25", "step = 0.1")
        job = self.path("medium.toml")
        with open(job, "w") as f:
            f.write(text)
        out = self.path("out.h5")
        first = subprocess.Popen([PKMX, "explore", job, "-o", out, "--quiet"], stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        while not os.path.exists(out + ".partial") and first.poll() is None and time.time() < deadline:
            time.sleep(0.002)
        self.assertIsNone(first.poll(), "the first run ended before the second started")
        for extra in ([], ["--resume"]):
            with self.subTest(extra=extra):
                r = run("explore", job, "-o", out, "--quiet", *extra)
                line = self.assert_one_line_error(r, 1, "another run holds", out, "HDF5_USE_FILE_LOCKING")
                self.assertIn(out + ".partial", line)
        _, err = first.communicate(timeout=300)
        self.assertEqual(first.returncode, 0, err)
        r = run("summary", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertFalse(os.path.exists(out + ".ckpt"))


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[3:], verbosity=2)
