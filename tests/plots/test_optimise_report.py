#!/usr/bin/python3
"""scripts/report on a pkmx optimise output: one convergence figure per study, a front figure for
fronts (with designs drawn), and the convergence curve ends at the stored optimum.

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


if __name__ == "__main__":
    PKMX, SOURCE = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    unittest.main(argv=sys.argv[:1], verbosity=2)
