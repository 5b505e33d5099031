"""Pictures of `pkmx simulate` (docs/simulation.md): an export folder's planned platform path
(platform_path.csv) against the one MuJoCo simulated (simulation.csv), and the tracking error
over time. `scripts/report EXPORT_DIR -o DIR` makes a page of them; `scripts/report OUT.h5
--export EXPORT_DIR ...` adds them (and the tracking error in the summary table) to a results
report."""

import csv
import html
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import style

CONFIG_FORMAT = "pkmx-machine-config"
MARKER = ".pkmx-report"  # as report.py
HEADER = ("t,x_planned,y_planned,phi_planned,x,y,phi,position_error,orientation_error,theta1,theta2,theta3,"
          "s1,s2,s3,tau1,tau2,tau3,force1,force2,force3,closure_residual,energy_error").split(",")

CSS = """
body { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1480px;
       padding: 1em 2em 3em; color: #222; line-height: 1.45; }
h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.92em; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.55em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
figure { margin: 1.2em 0 2em; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #444; max-width: 75em; margin-top: 0.4em; }
.meta { color: #555; font-size: 0.92em; }
"""


class SimulationError(Exception):
    pass


def is_export_folder(path):
    p = Path(path)
    try:
        with open(p / "machine.json") as f:
            return json.load(f).get("format") == CONFIG_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


class Simulation:
    """An export folder with its simulation.csv."""

    def __init__(self, folder):
        self.folder = Path(folder)
        if not is_export_folder(self.folder):
            raise SimulationError(f"{self.folder}: not an export folder of pkmx export (no machine.json)")
        with open(self.folder / "machine.json") as f:
            self.config = json.load(f)
        self.study = self.config["source"]["study"]
        self.online = self.config.get("strategy") == "online"
        file = self.folder / "simulation.csv"
        if not file.is_file():
            raise SimulationError(f"{file}: missing; run pkmx simulate {self.folder} first")
        with open(file, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or rows[0] != HEADER:
            raise SimulationError(f"{file}: line 1: expected the header of pkmx simulate")
        try:
            self.data = np.array([[float(v) for v in r] for r in rows[1:]], float)
        except ValueError as e:
            raise SimulationError(f"{file}: {e}") from None
        if self.data.ndim != 2 or self.data.shape[0] < 2 or self.data.shape[1] != len(HEADER):
            raise SimulationError(f"{file}: expected at least two rows of {len(HEADER)} numbers")
        self.col = {name: self.data[:, i] for i, name in enumerate(HEADER)}

    @property
    def label(self):
        kind = "online (axes moving)" if self.online else "offline (axes parked)"
        return f"{self.study}, {kind}"

    def max_position_error(self):
        return float(np.max(self.col["position_error"]))

    def max_orientation_error(self):
        return float(np.max(self.col["orientation_error"]))

    def max_closure_residual(self):
        return float(np.max(self.col["closure_residual"]))


def path_figure(sim):
    """Planned (line) and simulated (dots) platform path in the plane, and phi against time."""
    c = sim.col
    fig = style.figure(10.0, 4.2)
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(c["x_planned"], c["y_planned"], color=style.TRAJECTORY_COLOUR, lw=2.0, label="planned (platform_path.csv)")
    step = max(1, len(c["t"]) // 40)
    ax.plot(c["x"][::step], c["y"][::step], "o", ms=3.5, mfc="none", color="#c0392b", label="simulated (MuJoCo)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{sim.label}: platform centre")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(c["t"], c["phi_planned"], color=style.TRAJECTORY_COLOUR, lw=2.0, label="planned")
    ax.plot(c["t"][::step], c["phi"][::step], "o", ms=3.5, mfc="none", color="#c0392b", label="simulated")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("phi (rad)")
    ax.set_title("platform orientation")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def error_figure(sim):
    """Position and orientation error and the loop-closure residual against time (log scale)."""
    c = sim.col
    fig = style.figure(10.0, 3.8)
    ax = fig.add_subplot(1, 1, 1)
    floor = 1e-16
    ax.semilogy(c["t"], np.maximum(c["position_error"], floor), lw=1.6, label="position error |(x, y) - planned| (m)")
    ax.semilogy(c["t"], np.maximum(c["orientation_error"], floor), lw=1.6, label="orientation error |phi - planned| (rad)")
    ax.semilogy(c["t"], np.maximum(c["closure_residual"], floor), lw=1.0, ls="--", color="#777777",
                label="loop-closure residual (m)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error")
    ax.set_title(f"{sim.label}: tracking error, max {sim.max_position_error():.3g} m, "
                 f"{sim.max_orientation_error():.3g} rad")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


CAPTIONS = {
    "sim_path": "Planned platform path (line, from platform_path.csv) and the path MuJoCo simulated from the "
                "exported commands (circles, from simulation.csv; every n-th sample).",
    "sim_error": "Tracking error of the simulated platform against the planned path, and the largest loop-closure "
                 "residual of the model's connect constraints, against time.",
}


def images(sims, folder, dpi=style.DPI, log=None):
    """Draws both figures for each simulation into `folder`; returns the image entries."""
    log = log or (lambda m: None)
    out = []
    for n, sim in enumerate(sims):
        safe = style.slug(sim.study) + ("-online" if sim.online else "-offline") + f"-{n}"
        for kind, fig in (("sim_path", path_figure(sim)), ("sim_error", error_figure(sim))):
            file = f"{safe}-{kind}.png"
            style.save(fig, Path(folder) / file, dpi)
            out.append({"file": file, "kind": kind, "study": sim.study, "label": sim.label})
            log(f"report: {file}")
    return out


def figures_html(entries):
    return "\n".join(f"<figure><img src=\"{html.escape(e['file'])}\" alt=\"{html.escape(e['label'])} {e['kind']}\">"
                     f"<figcaption>{html.escape(e['label'])}: {html.escape(CAPTIONS[e['kind']])}</figcaption></figure>"
                     for e in entries)


def table_html(sims):
    head = ("<tr><th>export</th><th>study</th><th>axes</th><th>max position error (m)</th>"
            "<th>max orientation error (rad)</th><th>max loop residual (m)</th></tr>")
    body = [f"<tr><td><code>{html.escape(sim.folder.name)}</code></td><td>{html.escape(sim.study)}</td>"
            f"<td>{'moving' if sim.online else 'parked'}</td><td>{sim.max_position_error():.3g}</td>"
            f"<td>{sim.max_orientation_error():.3g}</td><td>{sim.max_closure_residual():.3g}</td></tr>"
            for sim in sims]
    return "<table>\n" + head + "\n" + "\n".join(body) + "\n</table>"


def build(export_dir, out_dir, dpi=style.DPI, log=None):
    """The report of one export folder's simulation; returns the path of index.html."""
    sim = Simulation(export_dir)
    out_dir = Path(out_dir).absolute()
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / MARKER).exists())):
        raise SimulationError(f"{out_dir} exists and is not a pkmx report (no {MARKER}); refusing to replace it")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        entries = images([sim], tmp, dpi, log)
        job = Path(sim.config["source"]["job_file"]).name
        title = f"pkmx simulation: {sim.study} ({job})"
        page = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
                f"<title>{html.escape(title)}</title>", f"<style>{CSS}</style></head><body>",
                f"<h1>{html.escape(title)}</h1>",
                f"<p class='meta'>Export folder <code>{html.escape(sim.folder.name)}</code> of design "
                f"{html.escape(str(sim.config['source']['index']))}, simulated by <code>pkmx simulate</code> "
                "(docs/simulation.md).</p>",
                "<h2>Summary</h2>", table_html([sim]), "<h2>Planned and simulated motion</h2>",
                figures_html(entries), "</body></html>"]
        (tmp / "index.html").write_text("\n".join(page) + "\n", encoding="utf-8")
        (tmp / MARKER).write_text("written by scripts/report\n", encoding="utf-8")
        os.chmod(tmp, 0o755)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir / "index.html"
