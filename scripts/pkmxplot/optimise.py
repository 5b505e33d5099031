"""The report of a `pkmx optimise` output (docs/hdf5-layout.md, optimise outputs): per study
the convergence (best feasible objective against evaluations, the grid start's best as a line)
and, for fronts, the non-dominated set in objective space with chosen designs drawn as
manipulators (the drawing code of figures.py). For online studies also the axis paths, the
offline vs online torques, the machine at several instants and an animated GIF of the motion
(online.py)."""

import html
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

import h5py
import numpy as np

from . import figures, online, simulation, style
from .model import BaseGeometry, Design

FORMAT = "pkmx-optimise"


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def is_optimise_file(path):
    try:
        with h5py.File(path, "r") as f:
            return _text(f.attrs.get("format", b"")) == FORMAT
    except OSError:
        return False


class OptimiseStudy:
    def __init__(self, group, job, mode_names):
        self.g = group
        self.name = _text(group.attrs["name"])
        self.objectives = [_text(o) for o in group.attrs["objectives"]]
        self.maximise = [bool(m) for m in group.attrs["maximise"]]
        self.mode_names = mode_names
        self.job = job
        self.order = int(group.attrs["order"])

    def trace(self, key):
        return self.g["trace"][key][()]

    def designs(self, key):
        if key not in self.g:
            return None
        d = self.g[key]
        return {k: d[k][()] for k in d}

    def start_pose(self):
        spec = self.job["study"][self.order]
        names = spec.get("trajectories") or [t["name"] for t in self.job["trajectory"]]
        traj = next(t for t in self.job["trajectory"] if t["name"] == names[0])
        if "start" in traj:
            return np.array(traj["start"], float), np.array([traj["start"], traj["end"]], float)
        w = np.array(traj.get("waypoints", [[0.0, 0.0, 0.0]]), float)
        return w[0], w


def _drawn(geometry, d, k, mode_names):
    return Design(geometry, np.asarray(d["offsets"][k], float), np.asarray(d["crank_length"][k], float),
                  np.asarray(d["coupler_length"][k], float),
                  geometry.joints(float(d["platform_radius"][k])), mode_names[int(d["mode"][k])], 0)


def convergence(study):
    """Best feasible objective 0 so far against the evaluation count, one line per restart."""
    fig = style.figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    f = np.atleast_2d(study.trace("objectives").T).T[:, 0]
    ok = study.trace("violation") == 0
    restart = study.trace("restart")
    sign = -1.0 if study.maximise[0] else 1.0
    for r in np.unique(restart):
        rows = np.flatnonzero(restart == r)
        v = np.where(ok[rows], sign * f[rows], np.inf)
        best = sign * np.minimum.accumulate(v)
        shown = np.isfinite(best)
        ax.plot(np.arange(1, len(rows) + 1)[shown], best[shown], lw=1.6, label=f"restart {r + 1}")
    grid = study.designs("grid/best")
    if grid is not None and len(grid["objectives"]):
        g0 = np.atleast_2d(grid["objectives"].T).T[:, 0]
        ax.axhline(g0[0], color="black", ls="--", lw=1.2, label=f"grid best {g0[0]:.4g}")
    ax.set_xlabel("evaluations (per restart)")
    ax.set_ylabel(f"best feasible {study.objectives[0]}")
    ax.set_title(f"{study.name}: convergence")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def online_convergence(study):
    """The online search (group online/): best feasible objective so far per restart, with the
    offline optimum it started from as a dashed line."""
    g = study.g["online"]
    fig = style.figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    f = np.atleast_2d(g["trace/objectives"][()].T).T[:, 0]
    ok = g["trace/violation"][()] == 0
    restart = g["trace/restart"][()]
    for r in np.unique(restart):
        rows = np.flatnonzero(restart == r)
        best = np.minimum.accumulate(np.where(ok[rows], f[rows], np.inf))
        shown = np.isfinite(best)
        ax.plot(np.arange(1, len(rows) + 1)[shown], best[shown], lw=1.6, label=f"restart {r + 1}")
    start = float(g.attrs["offline_max_torque"])
    ax.axhline(start, color="black", ls="--", lw=1.2, label=f"offline optimum (the start) {start:.4g}")
    objective = _text(np.atleast_1d(g.attrs["objectives"])[0])
    weight = float(g.attrs["force_weight"])
    ax.set_xlabel("evaluations (per restart)")
    ax.set_ylabel(f"best feasible {objective}" + (f" + {weight:g} x peak force" if weight > 0 else ""))
    ax.set_title(f"{study.name}: online search (axis paths)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def front(study, geometry, chosen=3):
    """The non-dominated set (objectives 0 and 1), every feasible evaluation behind it, and
    `chosen` front members (extremes and middle) drawn as manipulators at the start pose."""
    fig = style.figure(12.0, 4.8)
    gs = fig.add_gridspec(1, 1 + chosen, width_ratios=[2.2] + [1.0] * chosen)
    ax = fig.add_subplot(gs[0, 0])
    f = study.trace("objectives")
    ok = study.trace("violation") == 0
    ax.plot(f[ok, 0], f[ok, 1], ".", color="#bbbbbb", ms=3, label="feasible evaluations")
    fr = study.designs("front")
    order = np.argsort(fr["objectives"][:, 0])
    pts = fr["objectives"][order]
    ax.plot(pts[:, 0], pts[:, 1], "o-", color="#c0392b", ms=4, lw=1, label="non-dominated")
    picks = sorted(set(np.linspace(0, len(order) - 1, chosen).round().astype(int))) if len(order) else []
    pose, path = study.start_pose()
    for j, p in enumerate(picks):
        k = order[p]
        ax.annotate(f"{j + 1}", fr["objectives"][k, :2], xytext=(6, 6), textcoords="offset points",
                    fontweight="bold")
        axm = fig.add_subplot(gs[0, 1 + j])
        d = _drawn(geometry, fr, k, study.mode_names)
        figures._draw_rails(axm, geometry, d)
        figures._draw_machine(axm, d, pose)
        axm.plot(path[:, 0], path[:, 1], color=style.TRAJECTORY_COLOUR, lw=1.5)
        axm.set_aspect("equal")
        axm.set_title(f"{j + 1}: " + "\n".join(f"{n} {v:.3g}" for n, v in zip(study.objectives, fr["objectives"][k])),
                      fontsize=8)
        axm.set_xticks([])
        axm.set_yticks([])
    ax.set_xlabel(study.objectives[0] + (" (maximised)" if study.maximise[0] else " (minimised)"))
    ax.set_ylabel(study.objectives[1] + (" (maximised)" if study.maximise[1] else " (minimised)"))
    ax.set_title(f"{study.name}: Pareto front ({len(order)} designs)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def online_front(study):
    """An online study's trade-off (dataset online/front: rows of online/trace): every feasible
    online evaluation in grey, the non-dominated ones joined in red, the offline start (its
    constant axis paths, the first trace row) and the online optimum marked."""
    g = study.g["online"]
    f = np.atleast_2d(g["trace/objectives"][()])
    names = [_text(n) for n in np.atleast_1d(g.attrs["objectives"])]
    ok = g["trace/violation"][()] == 0
    rows = np.asarray(g["front"][()], dtype=int)
    fig = style.figure(7.0, 4.8)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(f[ok, 0], f[ok, 1], ".", color="#bbbbbb", ms=3, label="feasible online evaluations")
    pts = f[rows][np.argsort(f[rows, 0])]
    ax.plot(pts[:, 0], pts[:, 1], "o-", color="#c0392b", ms=4, lw=1, label=f"online front ({len(rows)} designs)")
    first = int(g["restarts/first_row"][()][0]) if "restarts" in g else 0
    if ok[first]:
        ax.plot(f[first, 0], f[first, 1], "s", color="black", ms=7, label="offline optimum (axes at rest)")
    if int(g.attrs.get("has_optimum", 0)) == 1:
        best = int(g["optimum/design/row"][0])
        ax.plot(f[best, 0], f[best, 1], "*", color="#2c7fb8", ms=14, label="online optimum (reported)")
    ax.set_xlabel(names[0] + " (minimised)")
    ax.set_ylabel(names[1] + " (minimised)")
    ax.set_title(f"{study.name}: online trade-off (axis paths)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def online_gains(studies):
    """Per online study with an online optimum: its parked (offline) optimum's peak torque beside
    the online optimum's, the change in % above each pair; None when there is none. The bars are
    the stored attributes `offline_max_torque` and `max_torque` of /studies/<name>/online."""
    rows = []
    for study in studies:
        g = study.g.get("online")
        if g is not None and int(g.attrs.get("has_optimum", 0)) == 1:
            rows.append((study.name, float(g.attrs["offline_max_torque"]), float(g.attrs["max_torque"])))
    if not rows:
        return None
    fig = style.figure(max(7.0, 1.3 * len(rows) + 2.0), 4.2)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(rows))
    off = [r[1] for r in rows]
    on = [r[2] for r in rows]
    ax.bar(x - 0.2, off, 0.4, color="0.7", label="offline optimum (axes parked)")
    ax.bar(x + 0.2, on, 0.4, color="C3", label="online optimum (axes moving)")
    for xi, a, b in zip(x, off, on):
        ax.annotate(f"{100.0 * (b - a) / a:+.1f} %", (xi + 0.2, b), textcoords="offset points", xytext=(0, 3),
                    ha="center", fontsize=8)
    ax.set_xticks(x, [r[0] for r in rows], rotation=20 if len(rows) > 4 else 0)
    ax.set_ylabel("peak motor torque (N m)")
    ax.set_ylim(0.0, 1.25 * max(off + on))
    ax.set_title("Offline vs online optimum per study")
    ax.legend(loc="upper center", ncol=2, fontsize=8)
    return fig


ONLINE_CAPTIONS = {
    "online_gains": "Peak motor torque of each online study: its offline optimum with the axes parked (grey) "
                    "beside its online optimum with the axes moving (red), the change above.",
    "online_convergence": "The online search: best feasible objective against the evaluations of each restart, "
                          "from the offline optimum's constant axis paths (dashed).",
    "online_front": "The online trade-off: every feasible online evaluation (grey), the non-dominated axis paths "
                    "(red, the epsilon-constraint sweep of the NLP), the offline optimum with its axes at rest "
                    "(square) and the online optimum reported (star).",
    "axis_paths": "Axis paths of the online optimum: position s, speed, acceleration and linear-motor force "
                  "of each axis against time; dashed: the stroke (per axis colour) and the study's axis limits.",
    "torque_online": "Rotary torques of the offline optimum (axes parked, dashed) and of the online optimum "
                     "(axes moving, solid); the peaks are starred.",
    "snapshots": "The machine at evenly spaced instants of the online motion: carriages on their rails, legs "
                 "and platform drawn from the stored crank angles and axis positions.",
    "motion": "The online motion, animated.",
}


def _online_images(study, job, geometry, tmp, safe, dpi, gif_frames, log):
    """Figures of an online study (none without an online group); returns (images, note)."""
    if _text(study.g.attrs.get("strategy", b"offline")) != "online" or "online" not in study.g:
        return [], None
    r = online.OnlineResult(study.g, job, geometry)
    if not r.has_optimum:
        reason = r.start_reason or f"no feasible online design in {r.evaluations} evaluations"
        return [], f"{study.name}: no online optimum ({reason})."
    images = []
    figs = [("online_convergence", online_convergence(study))]
    if "front" in study.g["online"] and len(study.g["online/front"]) and study.g["online/trace/objectives"].ndim == 2:
        figs.append(("online_front", online_front(study)))
    figs += [("axis_paths", online.axis_paths(r)), ("torque_online", online.torque_offline_online(r)),
             ("snapshots", online.snapshots(r))]
    for kind, fig in figs:
        file = f"{safe}-{kind}.png"
        style.save(fig, tmp / file, dpi)
        images.append({"file": file, "kind": kind, "study": study.name})
        log(f"report: {file}")
    if gif_frames > 0:
        file = f"{safe}-motion.gif"
        online.motion_gif(r, tmp / file, frames=gif_frames)
        images.append({"file": file, "kind": "motion", "study": study.name})
        log(f"report: {file}")
    note = (f"{study.name}: online peak torque {r.max_torque:.4g} N m against {r.offline_max_torque:.4g} N m "
            f"offline ({r.change:+.1f} %), peak linear-motor force {r.peak_force:.3g} N, "
            f"{r.evaluations} evaluations.")
    return images, note


CSS = simulation.CSS


def _summary_row(study, sims):
    """The summary table's row of one study: optimum, peak torque, online gain, tracking error."""
    d = study.designs("optimum/design")
    cells = [html.escape(study.name)]
    if d is None or not len(d["offsets"]):
        cells += ["no feasible design"] + ["&ndash;"] * 5
    else:
        offsets = ", ".join(f"{v:+.3f}" for v in np.asarray(d["offsets"][0], float))
        cells += [f"{offsets} <code>{html.escape(study.mode_names[int(d['mode'][0])])}</code>",
                  f"{float(d['peak_torque'][0]):.4g}"]
        g = study.g.get("online")
        if g is not None and int(g.attrs.get("has_optimum", 0)) == 1:
            on, off = float(g.attrs["max_torque"]), float(g.attrs["offline_max_torque"])
            cells += [f"{on:.4g}", f"{100.0 * (on - off) / off:+.1f} %"]
        else:
            cells += ["&ndash;", "&ndash;"]
        mine = [x for x in sims if x.study == study.name]
        cells += ["<br>".join(f"{x.max_position_error():.3g} m, {x.max_orientation_error():.3g} rad "
                              f"({'online' if x.online else 'offline'})" for x in mine) or "not simulated"]
    return "<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def build(h5_path, out_dir, dpi=style.DPI, log=None, gif_frames=48, exports=()):
    """Writes out_dir/index.html: the summary table (per study the optimum, its peak torque, the
    online optimum's and its gain, and the tracking error of the simulated exports in `exports`),
    the online studies' offline vs online bars (online_gains.png), then convergence.png /
    front.png per study (and, for online studies, the online figures and
    motion.gif with gif_frames frames; 0: no GIF) and the simulations' figures; returns its path."""
    log = log or (lambda m: None)
    sims = [simulation.Simulation(e) for e in exports]
    out_dir = Path(out_dir).absolute()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        images, notes, rows = [], [], []
        with h5py.File(h5_path, "r") as f:
            job = tomllib.loads(_text(f.attrs["job_text"]))
            job_name = Path(_text(f.attrs["job_file"])).name
            geometry = BaseGeometry.from_job(job)
            modes = [_text(m) for m in f.attrs["mode_names"]]
            studies = [OptimiseStudy(f["studies"][_text(name)], job, modes) for name in f["studies"].attrs["names"]]
            gains = online_gains(studies)
            if gains is not None:
                style.save(gains, tmp / "online_gains.png", dpi)
                images.append({"file": "online_gains.png", "kind": "online_gains", "study": "all online studies"})
                log("report: online_gains.png")
            for study in studies:
                rows.append(_summary_row(study, sims))
                safe = "".join(c if c.isalnum() else "_" for c in study.name)
                figs = [("convergence", convergence(study))]
                if len(study.objectives) > 1 and "front" in study.g and len(study.g["front/row"]):
                    figs.append(("front", front(study, geometry)))
                for kind, fig in figs:
                    file = f"{safe}-{kind}.png"
                    style.save(fig, tmp / file, dpi)
                    images.append({"file": file, "kind": kind, "study": study.name})
                    log(f"report: {file}")
                extra, note = _online_images(study, job, geometry, tmp, safe, dpi, gif_frames, log)
                images += extra
                if note:
                    notes.append(note)
        sim_images = simulation.images(sims, tmp, dpi, log)

        def section(i):
            caption = ONLINE_CAPTIONS.get(i["kind"])
            fig = f"<img src=\"{i['file']}\" alt=\"{html.escape(i['study'])} {i['kind']}\">"
            if caption:
                fig = f"<figure>{fig}<figcaption>{html.escape(caption)}</figcaption></figure>"
            return f"<h2>{html.escape(i['study'])}: {i['kind']}</h2>{fig}"
        title = f"pkmx optimise report: {job_name}"
        table = ("<table>\n<tr><th>study</th><th>optimum: offsets s1, s2, s3 (m), mode</th><th>peak torque (N m)</th>"
                 "<th>online peak torque (N m)</th><th>online gain</th><th>tracking error (pkmx simulate)</th></tr>\n"
                 + "\n".join(rows) + "\n</table>")
        body = [f"<h1>{html.escape(title)}</h1>",
                f"<p class='meta'>Results file <code>{html.escape(Path(h5_path).name)}</code>.</p>",
                "<h2>Summary</h2>", table]
        body += [f"<p>{html.escape(n)}</p>" for n in notes]
        body += [section(i) for i in images]
        if sims:
            body += ["<h2>Simulation: planned vs simulated motion</h2>", simulation.table_html(sims),
                     simulation.figures_html(sim_images)]
        (tmp / "index.html").write_text(
            "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n", encoding="utf-8")
        (tmp / "manifest.json").write_text(json.dumps({"source": str(h5_path), "images": images + sim_images},
                                                      indent=1) + "\n")
        os.chmod(tmp, 0o755)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir / "index.html"
