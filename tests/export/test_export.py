#!/usr/bin/python3
"""Round-trip tests of `pkmx export`, with parsers and models independent of pkmx.

Usage: test_export.py PKMX WORKDIR [unittest arguments, e.g. RoundTrip Refusals]

Explores tests/export/small_job.toml into WORKDIR, exports designs from it and reads the export
back with Python's csv module, Debian's python3-yaml and python3-jsonschema. The platform path
is rebuilt from the job file (quintic line), forward kinematics is a Newton solve written here,
and inverse dynamics is a Newton-Euler force balance over the seven bodies (a formulation pkmx
does not use), so the checks do not share code or equations with the exporter.
"""
import csv
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tomllib
import unittest

import h5py
import jsonschema
import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
JOB = os.path.join(HERE, "small_job.toml")
SCHEMA = os.path.join(ROOT, "schemas", "machine-config.schema.json")
PKMX = WORK = RESULTS = None

JOINT_HEADER = ("t,theta1,theta2,theta3,thetadot1,thetadot2,thetadot3,"
                "thetaddot1,thetaddot2,thetaddot3,tau1,tau2,tau3").split(",")
# Limits the best design of study axis1 meets (peak 2.62 N m, 1.26 rad/s, 4.26 rad/s^2).
SAFE = ["--max-torque", "5", "--max-speed", "10", "--max-accel", "50"]


def pkmx(*args):
    return subprocess.run([PKMX, *map(str, args)], capture_output=True, text=True, timeout=60)


def export(name, *args):
    out = os.path.join(WORK, name)
    shutil.rmtree(out, ignore_errors=True)
    return out, pkmx("export", RESULTS, *args, "-o", out)


def leftovers():
    """Hidden temporary folders an export may have left in WORK."""
    return [n for n in os.listdir(WORK) if ".partial-" in n]


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def read_joint_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == JOINT_HEADER, rows[0]
    return np.array([[float(v) for v in r] for r in rows[1:]])


def line_path(t):
    """The job's quintic line, independently of pkmx: pose, velocity, acceleration at times t."""
    with open(JOB, "rb") as f:
        traj = next(tr for tr in tomllib.load(f)["trajectory"] if tr["name"] == "line")
    start, end, T = np.array(traj["start"]), np.array(traj["end"]), traj["duration"]
    tau = np.clip(np.asarray(t) / T, 0.0, 1.0)[:, None]
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    d = end - start
    return start + s * d, ds * d, dds * d


def rot(phi, v):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def perp(v):
    return np.array([-v[1], v[0]])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


class Machine:
    """The exported design, from machine.json."""

    def __init__(self, config):
        d = config["design"]
        self.legs = d["legs"]
        self.platform = d["platform"]
        self.gravity = np.array(d["gravity"])
        for leg in self.legs:
            leg["A"] = np.array(leg["base0"]) + leg["offset"] * np.array(leg["rail"])

    def elbows(self, theta):
        return [leg["A"] + leg["crank_length"] * np.array([math.cos(q), math.sin(q)])
                for leg, q in zip(self.legs, theta)]

    def fk(self, theta, guess):
        """Newton on |C + R(phi) cb_i - M_i|^2 = l2_i^2 from a nearby pose."""
        M = self.elbows(theta)
        p = np.array(guess, dtype=float)
        for _ in range(50):
            f, J = np.zeros(3), np.zeros((3, 3))
            for i, leg in enumerate(self.legs):
                r = rot(p[2], leg["platform_joint"])
                n = p[:2] + r - M[i]
                f[i] = n @ n - leg["coupler_length"] ** 2
                J[i] = [2 * n[0], 2 * n[1], 2 * n @ perp(r)]
            if np.max(np.abs(f)) < 1e-15:
                return p
            p = p - np.linalg.solve(J, f)
        raise AssertionError("FK did not converge")

    def newton_euler(self, p, pd, pdd, theta, thetad, thetadd):
        """Motor torques by a force balance on every body. Unknowns per leg i (5 i .. 5 i + 4):
        F_M (coupler from crank, at the elbow), F_B (platform from coupler), tau_i."""
        A = np.zeros((15, 15))
        b = np.zeros(15)
        g = self.gravity
        row = 0
        platform_rows = (12, 13, 14)
        for i, leg in enumerate(self.legs):
            l1, l2 = leg["crank_length"], leg["coupler_length"]
            c1, c2 = leg["crank"]["com"], leg["coupler"]["com"]
            m1, m2 = leg["crank"]["mass"], leg["coupler"]["mass"]
            u = np.array([math.cos(theta[i]), math.sin(theta[i])])
            e = perp(u)
            a_M = l1 * (thetadd[i] * e - thetad[i] ** 2 * u)
            v_M = l1 * thetad[i] * e
            M = leg["A"] + l1 * u
            r = rot(p[2], leg["platform_joint"])
            B = p[:2] + r
            v_B = pd[:2] + pd[2] * perp(r)
            a_B = pdd[:2] + pdd[2] * perp(r) - pd[2] ** 2 * r
            w = B - M
            assert abs(np.linalg.norm(w) - l2) < 1e-9, "coupler length not kept"
            ua = w / l2
            ea = perp(ua)
            # Loop closure of the velocities: the emitted thetadot must move M so that B - M
            # only turns.
            assert abs((v_B - v_M) @ ua) < 1e-8 * max(1.0, np.linalg.norm(v_B)), "thetadot inconsistent"
            alphad = (v_B - v_M) @ ea / l2
            alphadd = (a_B - a_M + l2 * alphad**2 * ua) @ ea / l2
            G = M + c2 * l2 * ua
            a_G = a_M + c2 * l2 * (alphadd * ea - alphad**2 * ua)
            I_A = leg["crank"]["inertia"] + m1 * (c1 * l1) ** 2 + leg["rotor_inertia"]
            k = 5 * i
            # Crank about its fixed pivot A: I_A thetadd = tau + z((M - A) x (-F_M)) + z(r1 x m1 g).
            A[row, k + 4] = 1.0
            A[row, k + 0] = (l1 * u)[1]
            A[row, k + 1] = -(l1 * u)[0]
            b[row] = I_A * thetadd[i] - m1 * cross(c1 * l1 * u, g)
            row += 1
            # Coupler: m2 a_G = F_M - F_B + m2 g.
            for c in range(2):
                A[row, k + c] = 1.0
                A[row, k + 2 + c] = -1.0
                b[row] = m2 * (a_G[c] - g[c])
                row += 1
            # Coupler about G: I2 alphadd = z((M - G) x F_M) - z((B - G) x F_B).
            mg, bg = M - G, B - G
            A[row, k + 0], A[row, k + 1] = -mg[1], mg[0]
            A[row, k + 2], A[row, k + 3] = bg[1], -bg[0]
            b[row] = leg["coupler"]["inertia"] * alphadd
            row += 1
            # Platform: sum F_B = m (a_C - g); sum z(r x F_B) = I phidd.
            A[platform_rows[0], k + 2] = 1.0
            A[platform_rows[1], k + 3] = 1.0
            A[platform_rows[2], k + 2], A[platform_rows[2], k + 3] = -r[1], r[0]
        b[12:14] = self.platform["mass"] * (pdd[:2] - g)
        b[14] = self.platform["inertia"] * pdd[2]
        x = np.linalg.solve(A, b)
        return x[[4, 9, 14]]


def setUpModule():
    global RESULTS
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    RESULTS = os.path.join(WORK, "out.h5")
    r = pkmx("explore", JOB, "-o", RESULTS, "-q")
    assert r.returncode == 0, r.stderr


class Export(unittest.TestCase):
    """Helpers shared by the test classes."""

    def config(self, out):
        with open(os.path.join(out, "machine.json")) as f:
            return json.load(f)

    def validate(self, out):
        with open(SCHEMA) as f:
            schema = json.load(f)
        jsonschema.Draft202012Validator.check_schema(schema)
        jsonschema.Draft202012Validator(schema).validate(self.config(out))

    def check_fk_and_id(self, out):
        """FK of the exported angles reproduces the job's path; Newton-Euler of the exported motion
        reproduces the exported torques. Returns the maximum errors."""
        config = self.config(out)
        machine = Machine(config)
        j = read_joint_csv(os.path.join(out, "trajectory.csv"))
        t = j[:, 0]
        p, pd, pdd = line_path(t)
        guess = p[0]
        pos_err = ori_err = tau_err = 0.0
        peak = max(1.0, np.max(np.abs(j[:, 10:13])))
        for k in range(len(t)):
            fk = machine.fk(j[k, 1:4], guess)
            guess = fk
            pos_err = max(pos_err, np.linalg.norm(fk[:2] - p[k, :2]))
            ori_err = max(ori_err, abs(fk[2] - p[k, 2]))
            tau = machine.newton_euler(p[k], pd[k], pdd[k], j[k, 1:4], j[k, 4:7], j[k, 7:10])
            tau_err = max(tau_err, np.max(np.abs(tau - j[k, 10:13])) / peak)
        self.assertLess(pos_err, 1e-9)
        self.assertLess(ori_err, 1e-9)
        self.assertLess(tau_err, 1e-9)
        return pos_err, ori_err, tau_err

    def assert_check_ok(self, out):
        r = pkmx("export", "--check", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn(": ok,", r.stdout)


class RoundTrip(Export):
    @classmethod
    def setUpClass(cls):
        cls.out, r = export("best", "--best", "axis1", *SAFE)
        assert r.returncode == 0, r.stderr

    def test_files(self):
        self.assertEqual(sorted(os.listdir(self.out)),
                         ["machine.json", "mujoco", "platform_path.csv", "ros2", "trajectory.csv"])
        self.assertEqual(sorted(os.listdir(os.path.join(self.out, "ros2"))), ["axes_goal.yaml", "motion_goal.yaml"])
        self.assertEqual(os.listdir(os.path.join(self.out, "mujoco")), ["machine.xml"])
        roles = {f["path"]: f["role"] for f in self.config(self.out)["files"]}
        self.assertEqual(roles["mujoco/machine.xml"], "mujoco_model")
        self.assertEqual(leftovers(), [])

    def test_schema(self):
        self.validate(self.out)

    def test_best_row_and_hashes(self):
        c = self.config(self.out)
        with h5py.File(RESULTS) as f:
            g = f["studies/axis1"]
            status, peak = g["status"][:], g["peak_torque"][:]
            best = min((i for i in range(len(status)) if status[i] == 0), key=lambda i: (peak[i], i))
            self.assertEqual(c["source"]["index"], best)
            self.assertEqual(c["working_mode"]["code"], int(g["mode"][best]))
            self.assertEqual([a["offset"] for a in c["axes"]], list(g["offsets"][best]))
            self.assertAlmostEqual(c["expected"]["peak_torque"], peak[best], delta=1e-9 * peak[best])
        for entry in c["files"]:
            self.assertEqual(sha256(os.path.join(self.out, entry["path"])), entry["sha256"])
        self.assertEqual(c["trajectory"]["sha256"], sha256(os.path.join(self.out, "trajectory.csv")))

    def test_csv(self):
        j = read_joint_csv(os.path.join(self.out, "trajectory.csv"))
        c = self.config(self.out)
        self.assertEqual(len(j), c["trajectory"]["samples"])
        self.assertEqual(len(j), 201)
        np.testing.assert_allclose(j[:, 0], np.arange(201) / 200.0, rtol=0, atol=1e-15)
        # Continuous angles: no step near 2 pi; steps agree with the speeds.
        steps = np.diff(j[:, 1:4], axis=0)
        self.assertLess(np.max(np.abs(steps)), 0.05)
        mid = 0.5 * (j[1:, 4:7] + j[:-1, 4:7]) * np.diff(j[:, 0])[:, None]
        self.assertLess(np.max(np.abs(steps - mid)), 1e-4)
        # Expected metrics are those of the CSV.
        self.assertEqual(c["expected"]["peak_torque"], np.max(np.abs(j[:, 10:13])))
        self.assertEqual(c["expected"]["peak_speed"], list(np.max(np.abs(j[:, 4:7]), axis=0)))
        self.assertEqual(c["assembly_mode"]["start_theta"], list(j[0, 1:4]))

    def test_platform_path_matches_job(self):
        with open(os.path.join(self.out, "platform_path.csv"), newline="") as f:
            rows = list(csv.reader(f))
        self.assertEqual(rows[0], "t,x,y,phi,xdot,ydot,phidot,xddot,yddot,phiddot".split(","))
        a = np.array([[float(v) for v in r] for r in rows[1:]])
        p, pd, pdd = line_path(a[:, 0])
        np.testing.assert_allclose(a[:, 1:4], p, atol=1e-12)
        np.testing.assert_allclose(a[:, 4:7], pd, atol=1e-12)
        np.testing.assert_allclose(a[:, 7:10], pdd, atol=1e-11)

    def test_fk_and_id(self):
        pos, ori, tau = self.check_fk_and_id(self.out)
        print(f"\n  independent FK max error {pos:.3g} m, {ori:.3g} rad; Newton-Euler torque max rel. error {tau:.3g}",
              file=sys.stderr)

    def test_ros2_yaml(self):
        c = self.config(self.out)
        j = read_joint_csv(os.path.join(self.out, "trajectory.csv"))
        with open(os.path.join(self.out, "ros2", "motion_goal.yaml")) as f:
            goal = yaml.safe_load(f)
        traj = goal["trajectory"]
        self.assertEqual(traj["joint_names"], ["motor_1", "motor_2", "motor_3"])
        self.assertEqual(len(traj["points"]), len(j))
        for k, point in enumerate(traj["points"]):
            self.assertEqual(set(point), {"positions", "velocities", "accelerations", "effort", "time_from_start"})
            for key, cols in (("positions", slice(1, 4)), ("velocities", slice(4, 7)),
                              ("accelerations", slice(7, 10)), ("effort", slice(10, 13))):
                self.assertTrue(all(type(v) is float for v in point[key]), (k, key, point[key]))
                self.assertEqual(point[key], list(j[k, cols]))
            d = point["time_from_start"]
            self.assertTrue(isinstance(d["sec"], int) and 0 <= d["nanosec"] < 10**9)
            self.assertLess(abs(d["sec"] + 1e-9 * d["nanosec"] - j[k, 0]), 1e-9)
        with open(os.path.join(self.out, "ros2", "axes_goal.yaml")) as f:
            axes = yaml.safe_load(f)["trajectory"]
        self.assertEqual(axes["joint_names"], ["axis_1", "axis_2", "axis_3"])
        self.assertEqual(len(axes["points"]), 1)
        self.assertEqual(axes["points"][0]["positions"], [a["offset"] for a in c["axes"]])
        self.assertEqual(axes["points"][0]["velocities"], [0.0, 0.0, 0.0])
        d = axes["points"][0]["time_from_start"]
        self.assertEqual(d["sec"] + 1e-9 * d["nanosec"], c["ros2"]["axes_goal"]["duration"])
        # Worst-case travel (far end to the offset) at axis_speed fits in the goal's time.
        for a in c["axes"]:
            self.assertLessEqual((abs(a["offset"]) + a["stroke"] / 2) / c["limits"]["axis_speed"],
                                 c["ros2"]["axes_goal"]["duration"] + 1e-12)

    def test_limits_recorded(self):
        lim = self.config(self.out)["limits"]
        self.assertEqual(lim["max_torque"], [5.0, 5.0, 5.0])
        self.assertEqual(lim["sources"]["max_torque"], "command line")
        self.assertEqual(lim["min_type1_margin"], 0.05)  # the study's limits
        self.assertEqual(lim["sources"]["min_type1_margin"], "study limits")

    def test_check(self):
        self.assert_check_ok(self.out)


class Rate(Export):
    def test_resampled(self):
        out, r = export("rate", "--best", "axis1", "--rate", "500", *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        c = self.config(out)
        self.assertEqual(c["trajectory"]["samples"], 501)
        self.assertTrue(c["trajectory"]["resampled"])
        self.assertEqual(c["trajectory"]["rate"], 500.0)
        self.validate(out)
        self.check_fk_and_id(out)
        self.assert_check_ok(out)

    def test_csv_path_cannot_be_resampled(self):
        out, r = export("csvrate", "--best", "recorded", "--rate", "100")
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("cannot be resampled", r.stderr)
        self.assertFalse(os.path.exists(out))

    def test_csv_path_at_its_own_times(self):
        out, r = export("csvown", "--best", "recorded")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("max_torque not given", r.stderr)
        c = self.config(out)
        self.assertIsNone(c["trajectory"]["rate"])
        self.assertIsNone(c["limits"]["max_torque"])
        self.validate(out)
        self.assert_check_ok(out)


class Formats(Export):
    def test_neutral(self):
        out, r = export("neutral", "--best", "axis1", "--format", "neutral", *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(out)), ["machine.json", "platform_path.csv", "trajectory.csv"])
        self.assertIsNone(self.config(out)["ros2"])
        self.validate(out)
        self.assert_check_ok(out)

    def test_ros2(self):
        out, r = export("ros2", "--best", "axis1", "--format", "ros2", *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(out)), ["machine.json", "platform_path.csv", "ros2"])
        c = self.config(out)
        self.assertIsNone(c["trajectory"]["file"])
        self.validate(out)
        self.assert_check_ok(out)  # verified from the YAML alone

    def test_mujoco(self):
        """The MuJoCo model with the commands pkmx simulate applies (trajectory.csv), no ROS 2 goals."""
        out, r = export("mujoco", "--best", "axis1", "--format", "mujoco", *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(out)), ["machine.json", "mujoco", "platform_path.csv", "trajectory.csv"])
        self.assertIsNone(self.config(out)["ros2"])
        self.validate(out)
        self.assert_check_ok(out)
        # A changed model fails the export's check like any listed file.
        with open(os.path.join(out, "mujoco", "machine.xml"), "a") as f:
            f.write("<!-- edited -->\n")
        r = pkmx("export", "--check", out)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("machine.xml", r.stderr)


    def test_into_an_empty_folder(self):
        out = os.path.join(WORK, "empty")
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(out)
        r = pkmx("export", RESULTS, "--best", "axis1", "-o", out, *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assert_check_ok(out)
        self.assertEqual(leftovers(), [])


class Shard(Export):
    """A shard file holds a contiguous range of design points: row r is point index_begin + r."""

    def test_export_from_a_shard(self):
        shards = os.path.join(WORK, "shards")
        shutil.rmtree(shards, ignore_errors=True)
        r = pkmx("explore", JOB, "--shard", "2/2", "-o", shards + "/", "-q")
        self.assertEqual(r.returncode, 0, r.stderr)
        shard = os.path.join(shards, "shard-2-of-2.h5")
        with h5py.File(shard) as f:
            begin = int(f["studies/axis1"].attrs["index_begin"])
        self.assertGreater(begin, 0)
        out = os.path.join(WORK, "from_shard")
        shutil.rmtree(out, ignore_errors=True)
        r = pkmx("export", shard, "--index", "axis1:4", "-o", out, *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.config(out)["source"]["index"], 4)
        with open(os.path.join(self.out_of_whole_run(), "trajectory.csv")) as a, \
                open(os.path.join(out, "trajectory.csv")) as b:
            self.assertEqual(a.read(), b.read())  # the same design as row 4 of the whole run
        r = pkmx("export", shard, "--index", f"axis1:{begin - 1}", "-o", out + "x", *SAFE)
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("unknown design", r.stderr)

    def out_of_whole_run(self):
        out, r = export("whole4", "--index", "axis1:4", *SAFE)
        self.assertEqual(r.returncode, 0, r.stderr)
        return out


class Refusals(Export):
    def refused(self, name, args, *needles):
        out, r = export(name, *args)
        self.assertEqual(r.returncode, 3, r.stdout + r.stderr)
        self.assertTrue(r.stderr.startswith("pkmx: refused: "), r.stderr)
        for needle in needles:
            self.assertIn(needle, r.stderr)
        self.assertFalse(os.path.exists(out), "refused export left its folder")
        self.assertEqual(leftovers(), [])
        return r.stderr

    def test_torque(self):
        msg = self.refused("torque", ["--best", "axis1", "--max-torque", "2"], "max_torque", "motor ", "t = ",
                           "exceeds the limit 2 N m", "peak 2.624")
        self.assertRegex(msg, r"torque -?[0-9.]+ N m at t = [0-9.]+ s")

    def test_per_motor_torque(self):
        self.refused("torque3", ["--best", "axis1", "--max-torque", "5,2.5,5"], "max_torque: motor 2")

    def test_speed(self):
        self.refused("speed", ["--best", "axis1", "--max-speed", "1"], "max_speed: motor 3 speed", "t = ", "rad/s")

    def test_acceleration(self):
        self.refused("accel", ["--best", "axis1", "--max-accel", "3"], "max_acceleration", "t = ", "rad/s^2")

    def test_margin(self):
        self.refused("margin", ["--best", "axis1", "--min-margin", "0.6"], "min_type2_margin", "Type II margin",
                     "t = ", "below the minimum 0.6")

    def test_stroke(self):
        self.refused("stroke", ["--best", "axis1", "--stroke", "0.5"], "stroke: axis 1 offset 0.5 m",
                     "|s| <= 0.25 m", "t = 0 s")

    def test_infeasible(self):
        self.refused("infeasible", ["--index", "axis1:0"], "infeasible design", "torque_limit", "t = ")

    def test_unknown_study(self):
        self.refused("nostudy", ["--best", "nope"], "unknown design", "no study 'nope'")

    def test_unknown_row(self):
        self.refused("norow", ["--index", "axis1:5"], "unknown design", "got index 5")

    def test_cli_beats_nothing_and_usage_errors(self):
        for args, needle in ((["--best", "axis1", "--index", "axis1:2"], "exactly one"),
                             (["--index", "axis1"], "--index"),
                             (["--best", "axis1", "--format", "xml"], "--format"),
                             (["--best", "axis1", "--max-torque", "-1"], "--max-torque"),
                             (["--best", "axis1", "--min-margin", "2"], "--min-margin")):
            out, r = export("usage", *args)
            self.assertEqual(r.returncode, 2, (args, r.stderr))
            self.assertIn(needle, r.stderr)
            self.assertFalse(os.path.exists(out))

    def test_existing_folder_is_never_overwritten(self):
        out = os.path.join(WORK, "taken")
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, "keep.txt"), "w") as f:
            f.write("mine\n")
        r = pkmx("export", RESULTS, "--best", "axis1", "-o", out, *SAFE)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertEqual(os.listdir(out), ["keep.txt"])
        self.assertEqual(leftovers(), [])


class Check(Export):
    @classmethod
    def setUpClass(cls):
        cls.good, r = export("good", "--best", "axis1", *SAFE)
        assert r.returncode == 0, r.stderr

    def copy(self, name):
        out = os.path.join(WORK, name)
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(self.good, out)
        return out

    def check_refused(self, out, *needles):
        r = pkmx("export", "--check", out)
        self.assertEqual(r.returncode, 3, r.stdout + r.stderr)
        for needle in needles:
            self.assertIn(needle, r.stderr)

    def test_good(self):
        self.assert_check_ok(self.good)

    def test_changed_value(self):
        out = self.copy("changed")
        path = os.path.join(out, "trajectory.csv")
        with open(path) as f:
            lines = f.readlines()
        fields = lines[100].split(",")
        fields[1] = repr(float(fields[1]) + 1e-6)
        lines[100] = ",".join(fields)
        with open(path, "w") as f:
            f.writelines(lines)
        self.check_refused(out, "trajectory.csv", "SHA-256 mismatch")

    def test_truncated(self):
        out = self.copy("truncated")
        path = os.path.join(out, "trajectory.csv")
        with open(path) as f:
            lines = f.readlines()
        with open(path, "w") as f:
            f.writelines(lines[:-1])
        self.check_refused(out, "SHA-256 mismatch")
        with open(path, "w") as f:
            f.write("".join(lines)[:-40])
        self.check_refused(out, "SHA-256 mismatch")

    def test_changed_ros2_goal(self):
        out = self.copy("yaml")
        path = os.path.join(out, "ros2", "axes_goal.yaml")
        with open(path) as f:
            text = f.read()
        with open(path, "w") as f:
            f.write(text.replace("positions: [0.5,", "positions: [0.4,"))
        self.check_refused(out, "axes_goal.yaml", "SHA-256 mismatch")

    def test_tampered_limits(self):
        out = self.copy("limits")
        path = os.path.join(out, "machine.json")
        with open(path) as f:
            c = json.load(f)
        c["limits"]["max_torque"] = [1.0, 1.0, 1.0]
        with open(path, "w") as f:
            json.dump(c, f)
        self.check_refused(out, "max_torque", "t = ")

    def test_tampered_expectation(self):
        out = self.copy("expected")
        path = os.path.join(out, "machine.json")
        with open(path) as f:
            c = json.load(f)
        c["expected"]["peak_torque"] *= 0.9
        with open(path, "w") as f:
            json.dump(c, f)
        self.check_refused(out, "expected.peak_torque")

    def test_not_an_export(self):
        out = self.copy("noconfig")
        os.remove(os.path.join(out, "machine.json"))
        r = pkmx("export", "--check", out)
        self.assertEqual(r.returncode, 2, r.stderr)

    def test_check_takes_nothing_else(self):
        r = pkmx("export", "--check", self.good, "--max-torque", "3")
        self.assertEqual(r.returncode, 2, r.stderr)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    PKMX, WORK = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], *sys.argv[3:]], verbosity=2)
