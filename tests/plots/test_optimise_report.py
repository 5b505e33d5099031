#!/usr/bin/python3
"""scripts/report on a pkmx optimise output: one convergence figure per study, a front figure for
fronts (with designs drawn), and the convergence curve ends at the stored optimum. For an online
study (tests/export/online_job.toml): the axis paths, offline vs online torques and snapshots
are valid, non-blank PNGs showing the stored series, the motion GIF is a valid GIF with the
asked number of distinct frames, and the drawn platform (forward kinematics of the stored
theta and s) lies on the job's trajectory.

Usage: test_optimise_report.py PKMX SOURCE_DIR
"""
import json
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import h5py
import numpy as np

PY = "/usr/bin/python3"
PKMX = SOURCE = None


def run(args):
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"{args} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


class OptimiseReport(unittest.TestCase):
    def setUp(self):
        self.tmp = Path(tempfile.mkdtemp(prefix="pkmx-optimise-report-"))

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_convergence_and_front(self):
        h5 = self.tmp / "optimise.h5"
        run([PKMX, "optimise", SOURCE / "tests" / "cli" / "optimise.toml", "-o", h5, "-q", "--threads", "2"])
        out = self.tmp / "report"
        r = run([PY, SOURCE / "scripts" / "report", h5, "-o", out, "-q"])
        self.assertEqual(r.stdout.strip(), str(out.absolute() / "index.html"))
        manifest = json.loads((out / "manifest.json").read_text())
        kinds = sorted((i["study"], i["kind"]) for i in manifest["images"])
        self.assertEqual(kinds, [("3(P)RRR", "convergence"), ("front", "convergence"), ("front", "front"),
                                 ("impossible", "convergence")])
        html = (out / "index.html").read_text()
        for i in manifest["images"]:
            self.assertGreater((out / i["file"]).stat().st_size, 1000, i["file"])
            self.assertIn(i["file"], html)
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import optimise as optimise_plots
        with h5py.File(h5, "r") as f:
            study = optimise_plots.OptimiseStudy(f["studies/3(P)RRR"], {}, [])
            fig = optimise_plots.convergence(study)
            ends = [line.get_ydata()[-1] for line in fig.axes[0].lines if line.get_label().startswith("restart")]
            self.assertEqual(min(ends), f["studies/3(P)RRR/optimum/design/objectives"][0])
            grid = [line for line in fig.axes[0].lines if line.get_label().startswith("grid best")]
            self.assertEqual(grid[0].get_ydata()[0], f["studies/3(P)RRR/grid/best/objectives"][0])


class OnlineReport(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = Path(tempfile.mkdtemp(prefix="pkmx-online-report-"))
        cls.h5 = cls.tmp / "online.h5"
        run([PKMX, "optimise", SOURCE / "tests" / "export" / "online_job.toml", "-o", cls.h5, "-q"])
        cls.out = cls.tmp / "report"
        run([PY, SOURCE / "scripts" / "report", cls.h5, "-o", cls.out, "-q", "--dpi", "60", "--gif-frames", "12"])
        cls.manifest = json.loads((cls.out / "manifest.json").read_text())
        sys.path.insert(0, str(SOURCE / "scripts"))
        sys.path.insert(0, str(SOURCE / "tests" / "plots"))

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_pngs_valid_and_not_blank(self):
        import test_report
        kinds = {i["kind"]: i["file"] for i in self.manifest["images"]}
        self.assertEqual(sorted(kinds), ["axis_paths", "convergence", "motion", "online_convergence", "online_gains",
                                         "snapshots", "torque_online"])
        html = (self.out / "index.html").read_text()
        self.assertIn("online peak torque", html)
        for kind in ("online_gains", "online_convergence", "axis_paths", "torque_online", "snapshots"):
            path = self.out / kinds[kind]
            width, height, _ = test_report.png_info(path)
            self.assertGreater(width * height, 100_000, kind)
            std, nonwhite, colours = test_report.pixel_stats(path)
            self.assertGreater(nonwhite, 0.03, kind)
            self.assertGreater(colours, 20, kind)
            self.assertIn(f'src="{kinds[kind]}"', html)
            self.assertIn("<figcaption>", html)

    def test_online_gains_are_the_stored_peaks(self):
        # The bars: each online study's offline_max_torque and max_torque, in the file's order;
        # none for an offline-only file.
        from pkmxplot import optimise as optimise_plots
        with h5py.File(self.h5, "r") as f:
            names = [n.decode() if isinstance(n, bytes) else n for n in f["studies"].attrs["names"]]
            studies = [optimise_plots.OptimiseStudy(f["studies"][n], {}, []) for n in names]
            fig = optimise_plots.online_gains(studies)
            bars = fig.axes[0].patches
            online = [s for s in studies if int(s.g["online"].attrs["has_optimum"]) == 1]
            self.assertEqual(len(bars), 2 * len(online))
            off = [b.get_height() for b in bars[:len(online)]]
            on = [b.get_height() for b in bars[len(online):]]
            self.assertEqual(off, [float(s.g["online"].attrs["offline_max_torque"]) for s in online])
            self.assertEqual(on, [float(s.g["online"].attrs["max_torque"]) for s in online])
            self.assertTrue(all(b < a for a, b in zip(off, on)))
            self.assertIsNone(optimise_plots.online_gains([]))

    def test_gif_has_the_frames(self):
        from PIL import Image, ImageChops
        file = next(i["file"] for i in self.manifest["images"] if i["kind"] == "motion")
        self.assertIn(f'src="{file}"', (self.out / "index.html").read_text())
        with Image.open(self.out / file) as im:
            self.assertEqual(im.format, "GIF")
            self.assertEqual(im.n_frames, 12)
            self.assertGreater(im.size[0] * im.size[1], 100_000)
            frames = []
            for j in range(im.n_frames):
                im.seek(j)
                frames.append(im.convert("RGB"))
        for a, b in zip(frames, frames[1:]):
            self.assertIsNotNone(ImageChops.difference(a, b).getbbox(), "two equal consecutive frames")
        extrema = frames[0].convert("L").getextrema()
        self.assertLess(extrema[0], 60)  # dark strokes on a white page: not blank
        self.assertGreater(extrema[1], 240)  # (the GIF palette may round white)

    def test_plot_online_one_figure(self):
        import test_report
        plot = SOURCE / "scripts" / "plot"
        png = self.tmp / "paths.png"
        r = run([PY, plot, "online", self.h5, "--study", "online", "--figure", "paths", "-o", png, "--dpi", "50"])
        self.assertEqual(r.stdout.strip(), str(png))
        self.assertEqual(test_report.png_info(png)[:2], (400, 480))  # 8.0 x 9.6 in at 50 dpi
        gif = self.tmp / "m.gif"
        run([PY, plot, "online", self.h5, "--study", "online", "--figure", "motion", "--frames", "3", "-o", gif])
        from PIL import Image
        with Image.open(gif) as im:
            self.assertEqual((im.format, im.n_frames), ("GIF", 3))
        bad = subprocess.run([PY, str(plot), "online", str(self.h5), "--study", "nope", "--figure", "paths",
                              "-o", str(self.tmp / "x.png")], capture_output=True, text=True)
        self.assertEqual(bad.returncode, 2)
        self.assertIn("no study 'nope'", bad.stderr)

    def test_figures_show_the_stored_series(self):
        from pkmxplot import online
        from pkmxplot.model import BaseGeometry
        import tomllib
        with h5py.File(self.h5, "r") as f:
            job = tomllib.loads(f.attrs["job_text"].decode() if isinstance(f.attrs["job_text"], bytes) else f.attrs["job_text"])
            r = online.OnlineResult(f["studies/online"], job, BaseGeometry.from_job(job))
            s = f["studies/online/online/optimum/s"][()]
            offline_tau = f["studies/online/online/offline/tau"][()]
        self.assertTrue(r.has_optimum)
        self.assertGreater(np.ptp(s), 0.05)  # the axes move
        fig = online.axis_paths(r)
        lines = [line for line in fig.axes[0].lines if line.get_label().startswith("axis ")]
        for i, line in enumerate(lines):
            np.testing.assert_array_equal(line.get_ydata(), s[:, i])
        fig = online.torque_offline_online(r)
        dashed = [line for line in fig.axes[0].lines if line.get_linestyle() == "--" and len(line.get_ydata()) > 2]
        for i, line in enumerate(dashed):
            np.testing.assert_array_equal(line.get_ydata(), offline_tau[:, i])
        # The online search's curves end at its optimum, never above the offline start.
        from pkmxplot import optimise as optimise_plots
        with h5py.File(self.h5, "r") as f:
            study = optimise_plots.OptimiseStudy(f["studies/online"], job, [])
            fig = optimise_plots.online_convergence(study)
            ends = [line.get_ydata()[-1] for line in fig.axes[0].lines if line.get_label().startswith("restart")]
            self.assertEqual(min(ends), f["studies/online/online/optimum/design/objectives"][0])
            self.assertLessEqual(max(ends), f["studies/online/online"].attrs["offline_max_torque"])
                # The drawn platform is the job's quintic line: FK of the stored theta at the moved bases.
        traj = job["trajectory"][0]
        start, end, T = np.array(traj["start"]), np.array(traj["end"]), traj["duration"]
        x = np.clip(r.t / T, 0.0, 1.0)[:, None]
        line_pose = start + (10 * x**3 - 15 * x**4 + 6 * x**5) * (end - start)
        np.testing.assert_allclose(r.poses(), line_pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose(r.bases(100), np.array(job["design"]["base"]) + s[100][:, None] *
                                   np.array(job["design"]["rail"]) / np.linalg.norm(job["design"]["rail"], axis=1)[:, None],
                                   atol=1e-15)



class OnlineFrontReport(unittest.TestCase):
    """Two online objectives (peak torque, peak axis acceleration): the report draws the online
    front, its red line through the stored front rows' objectives."""

    def test_online_front_figure(self):
        tmp = Path(tempfile.mkdtemp(prefix="pkmx-online-front-report-"))
        try:
            text = (SOURCE / "tests" / "export" / "online_job.toml").read_text()
            old = "[study.optimise]\n"
            assert old in text
            job = tmp / "front.toml"
            job.write_text(text.replace(old, old + 'objectives = ["peak_torque", "peak_axis_acceleration"]\n', 1))
            h5 = tmp / "front.h5"
            run([PKMX, "optimise", job, "-o", h5, "-q"])
            out = tmp / "report"
            run([PY, SOURCE / "scripts" / "report", h5, "-o", out, "-q", "--dpi", "60", "--gif-frames", "0"])
            manifest = json.loads((out / "manifest.json").read_text())
            kinds = {i["kind"]: i["file"] for i in manifest["images"]}
            self.assertIn("online_front", kinds)
            sys.path.insert(0, str(SOURCE / "tests" / "plots"))
            import test_report
            std, nonwhite, colours = test_report.pixel_stats(out / kinds["online_front"])
            self.assertGreater(nonwhite, 0.03)
            self.assertIn(f'src="{kinds["online_front"]}"', (out / "index.html").read_text())
            sys.path.insert(0, str(SOURCE / "scripts"))
            from pkmxplot import optimise as optimise_plots
            with h5py.File(h5, "r") as f:
                g = f["studies/online/online"]
                rows = g["front"][()]
                self.assertGreater(len(rows), 2)
                study = optimise_plots.OptimiseStudy(f["studies/online"], {}, [])
                fig = optimise_plots.online_front(study)
                line = [ln for ln in fig.axes[0].lines if ln.get_label().startswith("online front")][0]
                drawn = np.column_stack([line.get_xdata(), line.get_ydata()])
                stored = g["trace/objectives"][()][rows]
                np.testing.assert_array_equal(drawn, stored[np.argsort(stored[:, 0])])
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    PKMX, SOURCE = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    unittest.main(argv=sys.argv[:1], verbosity=2)
