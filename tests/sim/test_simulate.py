#!/usr/bin/python3
"""End-to-end tests of `pkmx simulate` (docs/simulation.md).

Usage: test_simulate.py PKMX WORKDIR [unittest arguments]

tests/export/online_job.toml, in a vertical plane (gravity -9.81 m/s^2 along y, so that the
carriages, links and platform are held against it), is optimised (`pkmx optimise`); its online
optimum (the axes moving, 0.4 kg carriages) and its offline optimum (`--index online:ROW`, the
axes parked) are exported with --format all and simulated in MuJoCo with the exported commands.
The tracking errors are read from the JSON and recomputed here from simulation.csv against
platform_path.csv. The check must be able to fail: the online design driven with the offline
design's torques (its axes parked), or with tau scaled by 0.9, exits 4 far outside the
tolerance. Damaged and foreign models exit 2 naming the file; two runs give the same bytes.
"""
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
JOB = os.path.join(HERE, "..", "export", "online_job.toml")
PKMX = WORK = None
RESULTS = None
OFFLINE = ONLINE = None  # export folders

TOLERANCE = 1e-4  # m and rad: pkmx simulate's default

SIM_HEADER = ("t,x_planned,y_planned,phi_planned,x,y,phi,position_error,orientation_error,theta1,theta2,theta3,"
              "s1,s2,s3,tau1,tau2,tau3,force1,force2,force3,closure_residual,energy_error").split(",")


def run(*args, timeout=60):
    return subprocess.run([PKMX, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def simulate(folder, *args):
    r = run("simulate", folder, "--json", *args)
    result = json.loads(r.stdout) if r.stdout.strip() else None
    return r, result


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in row] for row in rows[1:]]


def copy_export(src, name):
    dst = os.path.join(WORK, name)
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    return dst


def setUpModule():
    global RESULTS, OFFLINE, ONLINE
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    with open(JOB) as f:
        text = f.read()
    assert "gravity" not in text
    text = text.replace("mode = \"all\"\n", "mode = \"all\"\ngravity = [0.0, -9.81]\n", 1)
    job = os.path.join(WORK, "job.toml")
    with open(job, "w") as f:
        f.write(text)
    RESULTS = os.path.join(WORK, "out.h5")
    r = run("optimise", job, "-o", RESULTS, "-q", timeout=120)
    assert r.returncode == 0, r.stderr
    ONLINE = os.path.join(WORK, "online")
    r = run("export", RESULTS, "--best", "online", "-o", ONLINE)
    assert r.returncode == 0, r.stderr
    with open(os.path.join(ONLINE, "machine.json")) as f:
        row = json.load(f)["source"]["index"]  # the offline optimum the online search started from
    OFFLINE = os.path.join(WORK, "offline")
    r = run("export", RESULTS, "--index", f"online:{row}", "-o", OFFLINE)
    assert r.returncode == 0, r.stderr


class Tracking(unittest.TestCase):
    def check_tracks(self, folder, result, online):
        self.assertTrue(result["within_tolerance"], result)
        self.assertEqual(result["online"], online)
        self.assertFalse(result["diverged"])
        self.assertLessEqual(result["max_position_error"], TOLERANCE)
        self.assertLessEqual(result["max_orientation_error"], TOLERANCE)
        self.assertLessEqual(result["max_closure_residual"], 1e-6)
        # The errors recomputed from simulation.csv against the planned path.
        header, sim = read_csv(os.path.join(folder, "simulation.csv"))
        self.assertEqual(header, SIM_HEADER)
        _, path = read_csv(os.path.join(folder, "platform_path.csv"))
        self.assertEqual(len(sim), len(path))
        self.assertEqual(result["samples"], len(path))
        pos = max(math.hypot(s[4] - p[1], s[5] - p[2]) for s, p in zip(sim, path))
        ori = max(abs(s[6] - p[3]) for s, p in zip(sim, path))
        self.assertAlmostEqual(pos, result["max_position_error"], delta=1e-15)
        self.assertAlmostEqual(ori, result["max_orientation_error"], delta=1e-15)
        for s, p in zip(sim, path):
            self.assertEqual(s[0], p[0])
            self.assertEqual(s[1:4], p[1:4])
        # 1e-4 s steps over the motion (sample intervals of 5 ms: 50 each).
        self.assertEqual(result["steps"], round((path[-1][0] - path[0][0]) / 1e-4))
        return sim

    def test_offline_design_feedforward(self):
        r, result = simulate(OFFLINE)
        self.assertEqual(r.returncode, 0, r.stderr)
        sim = self.check_tracks(OFFLINE, result, online=False)
        # The axes stay where the export parked them.
        with open(os.path.join(OFFLINE, "machine.json")) as f:
            offsets = [a["offset"] for a in json.load(f)["axes"]]
        for row in sim:
            for i in range(3):
                self.assertAlmostEqual(row[12 + i], offsets[i], delta=1e-8)
        print(f"\n  offline feedforward: {result['max_position_error']:.3g} m, {result['max_orientation_error']:.3g} rad")

    def test_online_design_feedforward(self):
        r, result = simulate(ONLINE)
        self.assertEqual(r.returncode, 0, r.stderr)
        sim = self.check_tracks(ONLINE, result, online=True)
        # The axes really move, and their carriages have the job's mass.
        travel = max(max(abs(row[12 + i] - sim[0][12 + i]) for row in sim) for i in range(3))
        self.assertGreater(travel, 0.02)
        with open(os.path.join(ONLINE, "mujoco", "machine.xml")) as f:
            xml = f.read()
        self.assertEqual(xml.count('mass="0.4"'), 3 + 3 + 3 + 1)  # carriages, cranks, couplers, platform
        self.assertLessEqual(result["max_axis_error"], 1e-5)
        print(f"\n  online feedforward: {result['max_position_error']:.3g} m, {result['max_orientation_error']:.3g} rad")

    def test_pd(self):
        for folder in (OFFLINE, ONLINE):
            r, result = simulate(folder, "--pd", "--no-csv")
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertLessEqual(result["max_position_error"], 1e-5)
            self.assertLessEqual(result["max_joint_error"], 1e-5)
            self.assertEqual(result["kp"], [2000.0] * 3)

    def test_text_output(self):
        r = run("simulate", ONLINE, "--no-csv")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("within tolerance", r.stdout)


class CheckCanFail(unittest.TestCase):
    def test_scaled_torque(self):
        r, result = simulate(ONLINE, "--scale-torque", "0.9", "--no-csv")
        self.assertEqual(r.returncode, 4, r.stderr)
        self.assertFalse(result["within_tolerance"])
        self.assertGreater(result["max_position_error"], 100 * TOLERANCE)
        self.assertIn("outside tolerance", r.stderr)
        r, result = simulate(OFFLINE, "--scale-torque", "0.9", "--no-csv")
        self.assertEqual(r.returncode, 4, r.stderr)
        self.assertGreater(result["max_position_error"], 100 * TOLERANCE)

    def test_online_design_with_offline_torques(self):
        """The online machine driven by the offline optimum's commands (13 columns: the axes parked)."""
        wrong = copy_export(ONLINE, "online_offline_torques")
        shutil.copyfile(os.path.join(OFFLINE, "trajectory.csv"), os.path.join(wrong, "trajectory.csv"))
        r, result = simulate(wrong)
        self.assertEqual(r.returncode, 4, r.stderr)
        self.assertFalse(result["online"])
        self.assertGreater(result["max_position_error"], 100 * TOLERANCE)

    def test_a_tight_tolerance_fails(self):
        r, result = simulate(ONLINE, "--tolerance", "1e-12", "--no-csv")
        self.assertEqual(r.returncode, 4, r.stderr)
        r, result = simulate(ONLINE, "--tolerance", "1e-12,1", "--no-csv")
        self.assertEqual(r.returncode, 4, r.stderr)


class BadInput(unittest.TestCase):
    def expect_bad(self, folder, *needles, args=()):
        r = run("simulate", folder, *args)
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        self.assertEqual(r.stdout, "")
        for n in needles:
            self.assertIn(n, r.stderr)
        self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)
        self.assertFalse(os.path.exists(os.path.join(folder, "simulation.csv")))

    def test_damaged_model(self):
        bad = copy_export(OFFLINE, "damaged")
        os.remove(os.path.join(bad, "simulation.csv")) if os.path.exists(os.path.join(bad, "simulation.csv")) else None
        xml = os.path.join(bad, "mujoco", "machine.xml")
        with open(xml) as f:
            text = f.read()
        with open(xml, "w") as f:
            f.write(text[: len(text) // 2])
        self.expect_bad(bad, "machine.xml", "MuJoCo cannot load it")

    def test_foreign_model(self):
        bad = copy_export(OFFLINE, "foreign")
        if os.path.exists(os.path.join(bad, "simulation.csv")):
            os.remove(os.path.join(bad, "simulation.csv"))
        with open(os.path.join(bad, "mujoco", "machine.xml"), "w") as f:
            f.write('<mujoco model="pendulum"><worldbody><body><joint name="axis_1" type="hinge"/>'
                    '<geom type="sphere" size="0.1"/></body></worldbody></mujoco>\n')
        self.expect_bad(bad, "machine.xml", "not a model written by pkmx export")

    def test_model_without_a_joint(self):
        bad = copy_export(OFFLINE, "no_elbow")
        if os.path.exists(os.path.join(bad, "simulation.csv")):
            os.remove(os.path.join(bad, "simulation.csv"))
        xml = os.path.join(bad, "mujoco", "machine.xml")
        with open(xml) as f:
            text = f.read()
        with open(xml, "w") as f:
            f.write(text.replace('name="elbow_2"', 'name="knee_2"'))
        self.expect_bad(bad, "machine.xml", "elbow_2")

    def test_missing_files(self):
        neutral = os.path.join(WORK, "neutral")
        shutil.rmtree(neutral, ignore_errors=True)
        r = run("export", RESULTS, "--best", "online", "--format", "neutral", "-o", neutral)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.expect_bad(neutral, "machine.xml", "missing")
        self.expect_bad(os.path.join(WORK, "nothing-here"), "nothing-here")
        no_csv = copy_export(OFFLINE, "no_csv")
        if os.path.exists(os.path.join(no_csv, "simulation.csv")):
            os.remove(os.path.join(no_csv, "simulation.csv"))
        os.remove(os.path.join(no_csv, "trajectory.csv"))
        self.expect_bad(no_csv, "trajectory.csv")

    def test_bad_options(self):
        fresh = copy_export(OFFLINE, "options")
        if os.path.exists(os.path.join(fresh, "simulation.csv")):
            os.remove(os.path.join(fresh, "simulation.csv"))
        for args in (["--scale-torque", "nan"], ["--dt", "0"], ["--dt", "1"], ["--kp", "-1"], ["--kd", "1,2"],
                     ["--tolerance", "0"], ["--tolerance", "x"]):
            with self.subTest(args=args):
                self.expect_bad(fresh, args[0], args=args)


class Report(unittest.TestCase):
    """scripts/report: an export folder's planned vs simulated motion; an optimise report with the
    job's name as title, the summary table first (tracking error included) and figures that fit."""
    REPORT = os.path.join(HERE, "..", "..", "scripts", "report")

    def report(self, *args):
        r = subprocess.run(["/usr/bin/python3", self.REPORT, *args, "-q"], capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stderr)
        return r.stdout.strip()

    def png_size(self, path):
        with open(path, "rb") as f:
            head = f.read(24)
        self.assertEqual(head[:8], b"\x89PNG\r\n\x1a\n")
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")

    def test_export_folder(self):
        r, result = simulate(ONLINE)
        self.assertEqual(r.returncode, 0, r.stderr)
        index = self.report(ONLINE, "-o", os.path.join(WORK, "report-online"))
        with open(index) as f:
            page = f.read()
        self.assertIn("<title>pkmx simulation: online (job.toml)</title>", page)
        self.assertIn(f"{result['max_position_error']:.3g}", page)
        pngs = sorted(n for n in os.listdir(os.path.dirname(index)) if n.endswith(".png"))
        self.assertEqual(len(pngs), 2)
        for n in pngs:
            w, h = self.png_size(os.path.join(os.path.dirname(index), n))
            self.assertGreater(w, 500)
            self.assertGreater(h, 300)

    def test_optimise_report_with_the_simulation(self):
        r, result = simulate(ONLINE)
        self.assertEqual(r.returncode, 0, r.stderr)
        index = self.report(RESULTS, "-o", os.path.join(WORK, "report-results"), "--export", ONLINE,
                            "--gif-frames", "0")
        with open(index) as f:
            page = f.read()
        self.assertIn("<title>pkmx optimise report: job.toml</title>", page)
        self.assertNotIn(WORK, page.split("</title>")[0])
        self.assertIn("max-width: 100%", page)
        summary, first_image = page.index("<table>"), page.index("<img")
        self.assertLess(summary, first_image)
        table = page[summary:page.index("</table>")]
        self.assertIn("online gain", table)
        self.assertIn(f"{result['max_position_error']:.3g} m", table)
        self.assertIn("sim_error.png", page)

    def test_report_of_an_unsimulated_export(self):
        bare = copy_export(OFFLINE, "unsimulated")
        if os.path.exists(os.path.join(bare, "simulation.csv")):
            os.remove(os.path.join(bare, "simulation.csv"))
        r = subprocess.run(["/usr/bin/python3", self.REPORT, bare, "-o", os.path.join(WORK, "report-bare")],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 1)
        self.assertIn("simulation.csv: missing", r.stderr)


class Determinism(unittest.TestCase):
    def test_same_output_twice(self):
        outputs = []
        for _ in range(2):
            r, result = simulate(ONLINE, "--pd")
            self.assertEqual(r.returncode, 0, r.stderr)
            del result["wall_time"]
            with open(os.path.join(ONLINE, "simulation.csv"), "rb") as f:
                outputs.append((result, f.read()))
        self.assertEqual(outputs[0], outputs[1])
        self.assertEqual([n for n in os.listdir(ONLINE) if "partial" in n], [])

    def test_help_names_exit_code_4(self):
        r = run("simulate", "--help")
        self.assertEqual(r.returncode, 0)
        self.assertIn("4 simulate", r.stdout)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    PKMX, WORK = (os.path.abspath(a) for a in sys.argv[1:3])
    unittest.main(argv=[sys.argv[0], *sys.argv[3:]], verbosity=2)
