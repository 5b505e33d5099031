#!/usr/bin/python3
"""Round-trip tests of `pkmx export` for an online design (the linear axes move during the motion).

Usage: test_export_online.py PKMX WORKDIR [unittest arguments]

`pkmx optimise tests/export/online_job.toml` writes the study's /studies/online/online group
(docs/hdf5-layout.md); its online optimum is exported and read back with Python's csv,
python3-yaml and python3-jsonschema.
The axis paths are rebuilt from machine.json with a Cox-de Boor basis written here, forward
kinematics is a Newton solve at the moved bases, and the motor torques and linear-motor forces
come from a Newton-Euler force balance over every body including the carriages (a formulation
pkmx does not use). Each refusal (stroke, axis speed, acceleration, force; a file whose online
group does not reproduce) must exit 3 and leave nothing behind; offline exports are covered by
test_export.py.
"""
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import unittest

import h5py
import jsonschema
import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import test_export as base  # noqa: E402  (line_path, rot, perp, cross, the schema path)

JOB = os.path.join(HERE, "online_job.toml")
PKMX = WORK = None
RESULTS = None  # pkmx optimise of JOB

ONLINE_HEADER = (base.JOINT_HEADER + "s1,s2,s3,sdot1,sdot2,sdot3,sddot1,sddot2,sddot3,force1,force2,force3".split(","))


def run(*args):
    return subprocess.run([*map(str, args)], capture_output=True, text=True, timeout=60)


def optimise(name, text):
    job = os.path.join(WORK, name + ".toml")
    with open(job, "w") as f:
        f.write(text)
    out = os.path.join(WORK, name + ".h5")
    r = run(PKMX, "optimise", job, "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    return out


def job_text():
    with open(JOB) as f:
        return f.read()


def export(results, name, *args):
    out = os.path.join(WORK, name)
    shutil.rmtree(out, ignore_errors=True)
    return out, run(PKMX, "export", results, "--best", "online", *args, "-o", out)


def leftovers():
    return [n for n in os.listdir(WORK) if ".partial-" in n]


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


def bspline(knots, control, degree, t, derivative):
    """Cox-de Boor basis functions (and their derivatives) times the control polygon."""
    u = list(knots)
    n = len(control)

    def N(i, p, x, d):
        if d > 0:
            left = right = 0.0
            if u[i + p] > u[i]:
                left = p / (u[i + p] - u[i]) * N(i, p - 1, x, d - 1)
            if u[i + p + 1] > u[i + 1]:
                right = p / (u[i + p + 1] - u[i + 1]) * N(i + 1, p - 1, x, d - 1)
            return left - right
        if p == 0:
            last = x >= u[-1] and u[i] < u[i + 1] and u[i + 1] == u[-1]
            return 1.0 if (u[i] <= x < u[i + 1]) or last else 0.0
        a = b = 0.0
        if u[i + p] > u[i]:
            a = (x - u[i]) / (u[i + p] - u[i]) * N(i, p - 1, x, 0)
        if u[i + p + 1] > u[i + 1]:
            b = (u[i + p + 1] - x) / (u[i + p + 1] - u[i + 1]) * N(i + 1, p - 1, x, 0)
        return a + b

    return sum(control[i] * N(i, degree, t, derivative) for i in range(n))


class Machine(base.Machine):
    """The exported design, with each base moved to A0 + s u and the carriages."""

    def at(self, s):
        for leg, si in zip(self.legs, s):
            leg["A"] = np.array(leg["base0"]) + si * np.array(leg["rail"])
        return self

    def newton_euler_moving(self, p, pd, pdd, theta, thetad, thetadd, s, sd, sdd):
        """Unknowns per leg i (8 i .. 8 i + 7): F_A (carriage on crank), F_M (crank on coupler),
        F_B (coupler on platform), tau_i, F_i (linear motor on carriage, along u_i)."""
        A = np.zeros((24, 24))
        b = np.zeros(24)
        g = self.gravity
        row = 0
        for i, leg in enumerate(self.legs):
            l1, l2 = leg["crank_length"], leg["coupler_length"]
            c1, c2 = leg["crank"]["com"], leg["coupler"]["com"]
            m1, m2, mc = leg["crank"]["mass"], leg["coupler"]["mass"], leg["carriage_mass"]
            rail = np.array(leg["rail"])
            a_A, v_A = sdd[i] * rail, sd[i] * rail
            u = np.array([math.cos(theta[i]), math.sin(theta[i])])
            e = base.perp(u)
            M = leg["A"] + l1 * u
            v_M = v_A + l1 * thetad[i] * e
            a_M = a_A + l1 * (thetadd[i] * e - thetad[i] ** 2 * u)
            a_G1 = a_A + c1 * l1 * (thetadd[i] * e - thetad[i] ** 2 * u)
            r = base.rot(p[2], leg["platform_joint"])
            B = p[:2] + r
            v_B = pd[:2] + pd[2] * base.perp(r)
            a_B = pdd[:2] + pdd[2] * base.perp(r) - pd[2] ** 2 * r
            w = B - M
            assert abs(np.linalg.norm(w) - l2) < 1e-9, "coupler length not kept at the moved base"
            ua = w / l2
            ea = base.perp(ua)
            assert abs((v_B - v_M) @ ua) < 1e-8 * max(1.0, np.linalg.norm(v_B)), "rates inconsistent"
            alphad = (v_B - v_M) @ ea / l2
            alphadd = (a_B - a_M + l2 * alphad**2 * ua) @ ea / l2
            G2 = M + c2 * l2 * ua
            a_G2 = a_M + c2 * l2 * (alphadd * ea - alphad**2 * ua)
            I_A = leg["crank"]["inertia"] + m1 * (c1 * l1) ** 2 + leg["rotor_inertia"]
            k = 8 * i
            fa, fm, fb, tau, force = k, k + 2, k + 4, k + 6, k + 7
            # Crank: m1 a_G1 = F_A - F_M + m1 g.
            for c in range(2):
                A[row, fa + c], A[row, fm + c] = 1.0, -1.0
                b[row] = m1 * (a_G1[c] - g[c])
                row += 1
            # Crank (with rotor) about its accelerating pivot A:
            # tau + z((M - A) x -F_M) + z(r1 x m1 g) = I_A thetadd + m1 z(r1 x a_A), r1 = G1 - A.
            r1 = c1 * l1 * u
            A[row, tau] = 1.0
            A[row, fm], A[row, fm + 1] = (l1 * u)[1], -(l1 * u)[0]
            b[row] = I_A * thetadd[i] + m1 * base.cross(r1, a_A) - m1 * base.cross(r1, g)
            row += 1
            # Coupler: m2 a_G2 = F_M - F_B + m2 g; about G2: I2 alphadd = z((M-G2) x F_M) - z((B-G2) x F_B).
            for c in range(2):
                A[row, fm + c], A[row, fb + c] = 1.0, -1.0
                b[row] = m2 * (a_G2[c] - g[c])
                row += 1
            mg, bg = M - G2, B - G2
            A[row, fm], A[row, fm + 1] = -mg[1], mg[0]
            A[row, fb], A[row, fb + 1] = bg[1], -bg[0]
            b[row] = leg["coupler"]["inertia"] * alphadd
            row += 1
            # Carriage along its rail: mc sdd = F_i - F_A . u + mc g . u.
            A[row, force] = 1.0
            A[row, fa], A[row, fa + 1] = -rail[0], -rail[1]
            b[row] = mc * (sdd[i] - g @ rail)
            row += 1
            # Platform: sum F_B = m (a_C - g); sum z(r x F_B) = I phidd.
            A[21, fb], A[22, fb + 1] = 1.0, 1.0
            A[23, fb], A[23, fb + 1] = -r[1], r[0]
        b[21:23] = self.platform["mass"] * (pdd[:2] - g)
        b[23] = self.platform["inertia"] * pdd[2]
        x = np.linalg.solve(A, b)
        return x[[6, 14, 22]], x[[7, 15, 23]]


def setUpModule():
    global RESULTS
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    RESULTS = optimise("online", job_text())


class Online(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.results = RESULTS
        cls.out, r = export(cls.results, "best", "--max-torque", "10")
        assert r.returncode == 0, r.stderr
        cls.stdout = r.stdout
        with open(os.path.join(cls.out, "machine.json")) as f:
            cls.config = json.load(f)
        cls.header, cls.j = read_csv(os.path.join(cls.out, "trajectory.csv"))

    def test_files_and_schema(self):
        self.assertEqual(sorted(os.listdir(self.out)),
                         ["machine.json", "mujoco", "platform_path.csv", "ros2", "trajectory.csv"])
        self.assertEqual(leftovers(), [])
        with open(base.SCHEMA) as f:
            schema = json.load(f)
        jsonschema.Draft202012Validator(schema).validate(self.config)
        self.assertEqual(self.config["format_version"], 2)
        self.assertEqual(self.config["strategy"], "online")
        self.assertIn("online optimum", self.stdout)

    def test_csv_columns(self):
        self.assertEqual(self.header, ONLINE_HEADER)
        self.assertEqual(self.j.shape, (201, 25))

    def test_s_matches_the_path_definition(self):
        a = self.config["axis_paths"]
        self.assertEqual(a["degree"], 5)
        self.assertEqual(a["active"], [1, 2, 3])
        self.assertEqual(a["carriage_mass"], [0.4, 0.4, 0.4])
        t = self.j[:, 0]
        moved = 0.0
        for i in range(3):
            v = a["control"][i]
            polygon = [v[0], v[0], *v, v[-1], v[-1]]
            for d, col in ((0, 13), (1, 16), (2, 19)):
                ref = np.array([bspline(a["knot_vector"], polygon, 5, x, d) for x in t])
                np.testing.assert_allclose(self.j[:, col + i], ref, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(ref))))
            moved = max(moved, np.ptp(self.j[:, 13 + i]))
            # At rest at both ends; start and end where the control values say.
            for col in (16, 19):
                self.assertEqual(self.j[0, col + i], 0.0)
                self.assertLess(abs(self.j[-1, col + i]), 1e-12)
            self.assertAlmostEqual(self.j[0, 13 + i], v[0], delta=1e-15)
            self.assertAlmostEqual(self.j[-1, 13 + i], v[-1], delta=1e-12)
        self.assertGreater(moved, 0.03)  # the axes really move
        with h5py.File(self.results) as f:
            g = f["studies/online/online"]
            np.testing.assert_array_equal(np.array(a["control"]), g["optimum/control"][:])
            np.testing.assert_array_equal(np.array(a["knot_vector"]), g["knot_vector"][:])
            # The export's columns are the optimiser's series.
            np.testing.assert_allclose(self.j[:, 13:16], g["optimum/s"][:], rtol=0, atol=1e-15)
            np.testing.assert_allclose(self.j[:, 10:13], g["optimum/tau"][:], rtol=0, atol=1e-12)
            np.testing.assert_allclose(self.j[:, 22:25], g["optimum/force"][:], rtol=0, atol=1e-12)
        self.assertEqual([leg["offset"] for leg in self.config["design"]["legs"]], list(self.j[0, 13:16]))

    def test_fk_and_newton_euler_with_moving_bases(self):
        machine = Machine(self.config)
        j = self.j
        p, pd, pdd = base.line_path(j[:, 0])
        guess = p[0]
        pos = tau_err = force_err = 0.0
        peak_tau = max(1.0, np.max(np.abs(j[:, 10:13])))
        peak_force = max(1.0, np.max(np.abs(j[:, 22:25])))
        for k in range(len(j)):
            machine.at(j[k, 13:16])
            fk = machine.fk(j[k, 1:4], guess)
            guess = fk
            pos = max(pos, np.linalg.norm(fk[:2] - p[k, :2]), abs(fk[2] - p[k, 2]))
            tau, force = machine.newton_euler_moving(p[k], pd[k], pdd[k], j[k, 1:4], j[k, 4:7], j[k, 7:10],
                                                     j[k, 13:16], j[k, 16:19], j[k, 19:22])
            tau_err = max(tau_err, np.max(np.abs(tau - j[k, 10:13])) / peak_tau)
            force_err = max(force_err, np.max(np.abs(force - j[k, 22:25])) / peak_force)
        self.assertLess(pos, 1e-9)
        self.assertLess(tau_err, 1e-9)
        self.assertLess(force_err, 1e-9)
        self.assertGreater(np.max(np.abs(j[:, 22:25])), 0.1)  # the carriages are pushed
        print(f"\n  moving-base FK max error {pos:.3g}; Newton-Euler torque {tau_err:.3g}, force {force_err:.3g} (relative)",
              file=sys.stderr)

    def test_force_matches_pkmx_inspect(self):
        """The core's inverse dynamics (pkmx inspect with the axis state) at a few samples."""
        with open(os.path.join(self.out, "platform_path.csv"), newline="") as f:
            path = np.array([[float(v) for v in r] for r in list(csv.reader(f))[1:]])
        mode = self.config["working_mode"]["name"]
        job = JOB
        for k in (0, 37, 100, 163, 200):
            fmt = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731
            r = run(PKMX, "inspect", job, "--pose", fmt(path[k, 1:4]), "--vel", fmt(path[k, 4:7]),
                    "--acc", fmt(path[k, 7:10]), "--offsets", fmt(self.j[k, 13:16]), "--axis-vel",
                    fmt(self.j[k, 16:19]), "--axis-acc", fmt(self.j[k, 19:22]), "--mode", mode, "--json")
            self.assertEqual(r.returncode, 0, r.stderr)
            got = json.loads(r.stdout)
            np.testing.assert_allclose(got["force"], self.j[k, 22:25], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(got["tau"], self.j[k, 10:13], rtol=1e-12, atol=1e-12)

    def test_ros2_goal_has_six_joints(self):
        with open(os.path.join(self.out, "ros2", "motion_goal.yaml")) as f:
            traj = yaml.safe_load(f)["trajectory"]
        self.assertEqual(traj["joint_names"], ["axis_1", "axis_2", "axis_3", "motor_1", "motor_2", "motor_3"])
        self.assertEqual(len(traj["points"]), len(self.j))
        for k, point in enumerate(traj["points"]):
            for key, axis_cols, motor_cols in (("positions", slice(13, 16), slice(1, 4)),
                                               ("velocities", slice(16, 19), slice(4, 7)),
                                               ("accelerations", slice(19, 22), slice(7, 10)),
                                               ("effort", slice(22, 25), slice(10, 13))):
                self.assertEqual(point[key], list(self.j[k, axis_cols]) + list(self.j[k, motor_cols]), (k, key))
        with open(os.path.join(self.out, "ros2", "axes_goal.yaml")) as f:
            axes = yaml.safe_load(f)["trajectory"]
        self.assertEqual(axes["points"][0]["positions"], list(self.j[0, 13:16]))

    def test_machine_json_records_paths_and_limits(self):
        c = self.config
        lim = c["limits"]
        self.assertEqual(lim["axis_max_speed"], [2.0] * 3)
        self.assertEqual(lim["sources"]["axis_max_force"], "study online")
        self.assertEqual([leg["carriage_mass"] for leg in c["design"]["legs"]], [0.4] * 3)
        e = c["expected"]
        self.assertEqual(e["peak_force"], list(np.max(np.abs(self.j[:, 22:25]), axis=0)))
        self.assertEqual(e["peak_axis_speed"], list(np.max(np.abs(self.j[:, 16:19]), axis=0)))
        self.assertAlmostEqual(c["results_online"]["max_torque"], e["peak_torque"], delta=1e-9)
        self.assertLess(c["results_online"]["max_torque"], c["results_online"]["offline_max_torque"])
        self.assertEqual(c["ros2"]["motion_joints"], ["axis_1", "axis_2", "axis_3", "motor_1", "motor_2", "motor_3"])

    def elbow_ranges(self):
        """Each leg's elbow angle (coupler relative to crank, degrees, continuous) along the
        exported motion, from the CSV's theta and s with the bases moved: M = A(s) + l1 u(theta),
        the coupler towards B of the line path."""
        machine = Machine(self.config)
        j = self.j
        p, _, _ = base.line_path(j[:, 0])
        angles = np.zeros((len(j), 3))
        for k in range(len(j)):
            machine.at(j[k, 13:16])
            for i, leg in enumerate(machine.legs):
                u = np.array([math.cos(j[k, 1 + i]), math.sin(j[k, 1 + i])])
                M = leg["A"] + leg["crank_length"] * u
                w = p[k, :2] + base.rot(p[k, 2], leg["platform_joint"]) - M
                angles[k, i] = math.atan2(base.cross(u, w), u @ w)
        angles = np.degrees(np.unwrap(angles, axis=0))
        return angles.min(axis=0), angles.max(axis=0)

    def test_joint_ranges_along_the_moving_bases(self):
        """--elbow-range (or [machine] elbow_range) is checked with the bases moving: a range that
        leaves out one leg's extreme by 0.01 deg is refused, naming the range pkmx measured,
        which is the one recomputed here from the exported files; one that holds them passes."""
        lo, hi = self.elbow_ranges()
        leg = int(np.argmax(hi))
        narrow = f"{np.min(lo) - 1:.6f},{hi[leg] - 0.01:.6f}"
        out, r = export(self.results, "elbow-narrow", "--max-torque", "10", "--elbow-range=" + narrow)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertFalse(os.path.exists(out))
        msg = r.stderr
        self.assertIn(f"pkmx: refused: machine.elbow_range: leg {leg + 1} turns over [", msg)
        reported = [float(v) for v in msg.split("turns over [")[1].split("]")[0].split(",")]
        self.assertAlmostEqual(reported[0], lo[leg], delta=1e-3)
        self.assertAlmostEqual(reported[1], hi[leg], delta=1e-3)
        wide = f"{np.min(lo) - 0.01:.6f},{np.max(hi) + 0.01:.6f}"
        out, r = export(self.results, "elbow-wide", "--max-torque", "10", "--elbow-range=" + wide)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(out, "machine.json")) as f:
            lim = json.load(f)["limits"]
        self.assertEqual(lim["sources"]["elbow_range"], "command line")
        self.assertAlmostEqual(lim["elbow_range"][1], np.max(hi) + 0.01, delta=1e-6)
        # --check re-checks the recorded ranges along the exported motion: a file narrowed
        # afterwards is refused.
        self.assertEqual(run(PKMX, "export", "--check", out).returncode, 0)
        with open(os.path.join(out, "machine.json")) as f:
            config = json.load(f)
        config["limits"]["elbow_range"][1] = hi[leg] - 0.01
        with open(os.path.join(out, "machine.json"), "w") as f:
            json.dump(config, f)
        r = run(PKMX, "export", "--check", out)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("machine.elbow_range: leg ", r.stderr)

    def test_check_and_tampering(self):
        r = run(PKMX, "export", "--check", self.out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("verification (axes)", r.stdout)
        bad = os.path.join(WORK, "tampered")
        shutil.rmtree(bad, ignore_errors=True)
        shutil.copytree(self.out, bad)
        path = os.path.join(bad, "machine.json")
        with open(path) as f:
            c = json.load(f)
        c["axis_paths"]["control"][0][2] += 0.01  # a different path than the CSV's s
        with open(path, "w") as f:
            json.dump(c, f)
        r = run(PKMX, "export", "--check", bad)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("path definition", r.stderr)

    def test_rate_and_ros2_only(self):
        out, r = export(self.results, "rate", "--rate", "400", "--format", "ros2")
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(out, "machine.json")) as f:
            c = json.load(f)
        self.assertEqual(c["axis_paths"]["control"], self.config["axis_paths"]["control"])
        self.assertEqual(c["trajectory"]["samples"], 401)
        r = run(PKMX, "export", "--check", out)
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_index_exports_the_offline_row(self):
        out = os.path.join(WORK, "offline_row")
        shutil.rmtree(out, ignore_errors=True)
        row = self.config["source"]["index"]
        r = run(PKMX, "export", self.results, "--index", f"online:{row}", "-o", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        header, j = read_csv(os.path.join(out, "trajectory.csv"))
        self.assertEqual(header, base.JOINT_HEADER)
        with open(os.path.join(out, "machine.json")) as f:
            self.assertEqual(json.load(f)["format_version"], 1)


class Refusals(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.results = RESULTS
        with h5py.File(RESULTS) as f:
            g = f["studies/online/online"]
            cls.peak_s = float(np.max(np.abs(g["optimum/s"][:])))

    def refused(self, name, args, *needles, results=None):
        out, r = export(results or self.results, name, *args)
        self.assertEqual(r.returncode, 3, r.stdout + r.stderr)
        self.assertTrue(r.stderr.startswith("pkmx: refused: "), r.stderr)
        for needle in needles:
            self.assertIn(needle, r.stderr)
        self.assertFalse(os.path.exists(out), "refused export left its folder")
        self.assertEqual(leftovers(), [])
        return r.stderr

    def test_axis_speed(self):
        msg = self.refused("speed", ["--axis-max-speed", "0.1"], "axis_max_speed: axis ", "speed", "m/s at t = ",
                           "exceeds the limit 0.1 m/s", "peak ")
        self.assertRegex(msg, r"speed -?[0-9.e-]+ m/s at t = [0-9.]+ s \(sample [0-9]+\)")

    def test_axis_acceleration(self):
        self.refused("accel", ["--axis-max-accel", "0.5"], "axis_max_acceleration: axis ", "m/s^2 at t = ",
                     "exceeds the limit 0.5 m/s^2")

    def test_axis_force(self):
        self.refused("force", ["--axis-max-force", "0.5"], "axis_max_force: axis ", " N at t = ", "exceeds the limit 0.5 N")

    def test_stroke(self):
        stroke = round(2 * self.peak_s - 0.01, 4)
        self.refused("stroke", ["--stroke", stroke], "stroke: axis ", "position", "is outside its stroke",
                     f"for a stroke of {stroke:g} m", "t = ")

    def test_axis_limits_from_the_machine_section(self):
        """[machine] axis_max_* of the stored job, as for the rotary motors' limits."""
        results = optimise("machine", job_text() + "\n[machine]\naxis_max_speed = [2.0, 0.1, 2.0]\n")
        self.refused("machine", [], "axis_max_speed: axis 2", results=results)

    def tampered(self, name, change):
        results = os.path.join(WORK, name + ".h5")
        shutil.copyfile(RESULTS, results)
        with h5py.File(results, "r+") as f:
            change(f)
        return results

    def test_stored_optimum_beyond_its_study_limits(self):
        """A file whose job now forbids the optimum's axis speed: not reproduced as feasible."""
        def slower(f):
            f.attrs["job_text"] = job_text().replace("max_axis_speed = 2.0", "max_axis_speed = 0.1")
        self.refused("slow", [], "unknown design", "axis_speed", results=self.tampered("slow", slower))

    def test_stored_peak_not_reproduced(self):
        def lower(f):
            f["studies/online/online"].attrs["peak_force"] *= 0.9
        self.refused("peak", [], "unknown design", "peak force", results=self.tampered("peak", lower))

    def test_inconsistent_paths(self):
        def moved(f):
            c = f["studies/online/online/optimum/control"]
            c[0, 0] += 0.01  # s(0) no longer the design row's offsets
        self.refused("moved", [], "unknown design", results=self.tampered("moved", moved))

    def test_no_online_optimum(self):
        def none(f):
            f["studies/online/online"].attrs["has_optimum"] = 0
        self.refused("none", [], "infeasible design", "no online optimum", results=self.tampered("none", none))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    PKMX, WORK = (os.path.abspath(a) for a in sys.argv[1:3])
    unittest.main(argv=[sys.argv[0], *sys.argv[3:]], verbosity=2)
