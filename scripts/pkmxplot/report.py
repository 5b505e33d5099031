"""scripts/report: every figure of a `pkmx explore` output in one static HTML page.

`scripts/report OUT.h5 -o DIR` writes DIR/index.html with the images beside it. The report is
built in a temporary folder next to DIR and renamed into place only when complete, so a failed
run leaves no half-written DIR (and an older report at DIR untouched). See docs/plots.md.
"""

import argparse
import html
import json
import math
import multiprocessing
import os
import re
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from . import figures, simulation, style
from .layout import LayoutError, Results

MARKER = ".pkmx-report"


class ReportError(Exception):
    pass


def _e(text):
    return html.escape(str(text), quote=True)


def _plain(caption):
    """A caption without its markup, for an img alt text."""
    return html.unescape(re.sub(r"<[^>]+>", "", caption))


def _num(v, fmt="{:.3f}"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "&ndash;"
    return fmt.format(v)


def _lengths(values):
    v = np.asarray(values, float)
    return ", ".join(f"{x:g}" for x in v)


def summary_rows(ctx):
    """One dict per study: the best design's numbers (what the summary table shows)."""
    rows = []
    first_peak = None
    for s in ctx.results.studies:
        status = s.data("status")
        counts = np.bincount(status.astype(int), minlength=len(ctx.results.status_names))
        reasons = ", ".join(f"{ctx.results.status_names[c]} {n}" for c, n in enumerate(counts)
                            if c > 0 and n > 0)
        row = {"study": s.name, "active": s.active, "count": s.count,
               "feasible": s.feasible_count, "infeasible": reasons or "none",
               "reference": s.reference_max_torque, "best_row": s.best_index}
        b = s.best_index
        if b >= 0:
            peak = float(s.data("peak_torque")[b])
            row.update(offsets=[float(v) for v in s.data("offsets")[b]],
                       mode=ctx.results.mode_names[int(s.data("mode")[b])],
                       peak=peak, motor=int(s.data("peak_motor")[b]) + 1,
                       m1=float(s.data("min_type1_margin")[b]),
                       m2=float(s.data("min_type2_margin")[b]),
                       l1=_lengths(s.data("crank_length")[b]),
                       l2=_lengths(s.data("coupler_length")[b]))
            if first_peak is None:
                first_peak = peak
                row["change"] = None
            else:
                row["change"] = 100.0 * (peak / first_peak - 1.0)
        rows.append(row)
    return rows


def _table(ctx):
    head = ("<tr><th>study</th><th>active axes</th><th>s<sub>1</sub> [m]</th>"
            "<th>s<sub>2</sub> [m]</th><th>s<sub>3</sub> [m]</th><th>mode</th>"
            "<th>peak torque [N&nbsp;m]</th><th>reference [N&nbsp;m]</th>"
            "<th>change vs first [%]</th><th>min Type&nbsp;I margin</th>"
            "<th>min Type&nbsp;II margin</th><th>feasible / designs</th>"
            "<th>infeasible by status</th><th>l<sub>1</sub> / l<sub>2</sub> [m]</th></tr>")
    body = []
    for r in summary_rows(ctx):
        active = ", ".join(str(a) for a in r["active"]) or "none"
        ref = _num(r["reference"], "{:g}")
        feas = f"{r['feasible']} / {r['count']}"
        if "peak" not in r:
            body.append(f"<tr><td>{_e(r['study'])}</td><td>{active}</td>"
                        f"<td colspan='7' class='none'>no feasible design</td>"
                        f"<td>{ref}</td><td>{feas}</td><td>{_e(r['infeasible'])}</td>"
                        f"<td>&ndash;</td></tr>")
            continue
        s1, s2, s3 = (f"{v:+.3f}" for v in r["offsets"])
        change = _num(r["change"], "{:+.1f}")
        body.append(
            f"<tr><td>{_e(r['study'])}</td><td>{active}</td><td>{s1}</td><td>{s2}</td>"
            f"<td>{s3}</td><td><code>{_e(r['mode'])}</code></td>"
            f"<td><b>{r['peak']:.3f}</b> (motor {r['motor']})</td><td>{ref}</td>"
            f"<td>{change}</td><td>{r['m1']:.4f}</td><td>{r['m2']:.4f}</td><td>{feas}</td>"
            f"<td>{_e(r['infeasible'])}</td><td>{_e(r['l1'])} / {_e(r['l2'])}</td></tr>")
    return f"<table>\n{head}\n" + "\n".join(body) + "\n</table>"


CSS = """
body { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; margin: 0 auto;
       max-width: 1480px; padding: 1em 2em 3em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
h3 { margin-top: 1.5em; }
table { border-collapse: collapse; font-size: 0.92em; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.55em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
td.none { text-align: center; color: #a00; }
figure { margin: 1.2em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #444; max-width: 75em; margin-top: 0.4em; }
.meta { color: #555; font-size: 0.92em; } .note { background: #fff8e0; padding: 0.6em 1em;
        border-left: 4px solid #e0b000; max-width: 75em; }
pre { background: #f6f6f6; padding: 1em; overflow-x: auto; font-size: 0.85em; }
nav a { margin-right: 1em; }
"""


def _make(ctx, kind, study, k):
    """Builds one report figure; `kind` names a function of figures.py."""
    s = ctx.results.study(study) if study is not None else None
    if kind == "peaks":
        return figures.peaks_bar(ctx)
    if kind == "torque_compare":
        return figures.torque_compare(ctx)
    if kind == "torque_envelope":
        return figures.torque_envelope(ctx)
    if kind == "torque":
        return figures.torque_curves(ctx, s, k)
    if kind == "designs":
        return figures.best_designs(ctx)
    if kind == "workspace":
        return figures.workspace_map(ctx, s, k)
    if kind == "heatmap":
        return figures.heatmap(ctx, s)
    if kind == "clearance_map":
        return figures.heatmap(ctx, s, quantity="min_clearance")
    if kind == "accuracy_map":
        return figures.heatmap(ctx, s, quantity="max_position_error")
    if kind == "tradeoff":
        return figures.tradeoff(ctx)
    raise AssertionError(kind)


_worker = {}


def _worker_init(h5_path, folder, dpi, svg):
    results = Results(h5_path)
    _worker.update(ctx=figures.Context(results), folder=Path(folder), dpi=dpi, svg=svg)


def _render(entry):
    """Draws and saves one planned figure (in this process or a pool worker); returns the
    entry with the file names and the PNG's pixel size added."""
    w = _worker
    fig = _make(w["ctx"], entry["kind"], entry["study"], entry["k"])
    entry = dict(entry, file=f"{entry['name']}.png")
    style.save(fig, w["folder"] / entry["file"], w["dpi"])
    entry["width"], entry["height"] = style.pixel_size(fig, w["dpi"])
    if w["svg"]:
        entry["svg"] = f"{entry['name']}.svg"
        style.save(fig, w["folder"] / entry["svg"], w["dpi"])
    return entry


def figure_html(entry):
    link = entry.get("svg", entry["file"])
    extra = f" (<a href='{_e(entry['svg'])}'>SVG</a>)" if "svg" in entry else ""
    return (f"<figure><a href='{_e(link)}'><img src='{_e(entry['file'])}' "
            f"width='{entry['width']}' height='{entry['height']}' "
            f"alt='{_e(_plain(entry['caption']))}'></a>"
            f"<figcaption>{entry['caption']}{extra}</figcaption></figure>")


def plan(ctx):
    """The report's figures, in page order: dicts with name (file stem), kind, study, k,
    section and caption (HTML)."""
    studies = ctx.results.studies
    slugs = {s.name: f"s{s.order}_{style.slug(s.name)}" for s in studies}
    out = []

    def add(section, name, kind, caption, study=None, k=0):
        out.append({"name": name, "kind": kind, "study": study, "k": k, "section": section,
                    "caption": caption})

    add("overview", "peaks", "peaks",
        "Peak motor torque of each study's best feasible design; hatched: the study's "
        "<code>reference_max_torque</code> where the job gives one (for jobs/cobem2013.toml, "
        "the paper's Table 2). Percentages: change against the first study.")
    with_series = [s for s in studies if s.has_series]
    if with_series:
        add("torque", "torque_compare", "torque_compare",
            "Motor torques &tau;<sub>i</sub>(t) of each study's best design along the "
            "trajectory, on shared axes (paper Fig. 8); the star marks the peak |&tau;| "
            "(<code>peak_motor</code>, <code>peak_sample</code>).")
        add("torque", "torque_envelope", "torque_envelope",
            "max<sub>i</sub> |&tau;<sub>i</sub>(t)| of each study's best design on one axes.")
        for s in with_series:
            add("torque", f"torque_{slugs[s.name]}", "torque",
                f"{_e(s.name)}: motor torques of the best design, peak marked.", s.name)
    if any(s.best_rows for s in studies):
        add("designs", "best_designs", "designs",
            "Best design of each study drawn to scale (paper Fig. 9): linear axes over their "
            "whole stroke (the tick marks offset 0), rotary motors at the chosen offsets, legs "
            "at the trajectory start and, faded, at its end.")
    for s in studies:
        rows = s.best_rows
        if not rows:
            continue
        thr1, thr2 = figures.margin_thresholds(s)
        regions = (f"Type I (red) and Type II (purple) regions: stored margins below "
                   f"{thr1:g} and {thr2:g}; dashed purple: det J<sub>p</sub> = 0 in the "
                   f"stored field; the workspace boundary itself is a Type I singularity."
                   if s.has_fields else "No singularity fields stored in this file.")
        for k in range(len(rows)) if s.has_fields else range(1):
            outline_note = figures.outline_note(*figures.map_outlines(ctx, s, k))
            add("workspace", f"workspace_{slugs[s.name]}_{k + 1}", "workspace",
                f"{_e(s.name)}, stored best design {k + 1}: constant-orientation workspace "
                f"(grey; {_e(outline_note)}) and singularity regions (paper Figs. 6&ndash;7). "
                f"{regions} Motors as circles, linear axes as lines, legs at the trajectory "
                f"start, trajectory in black.", s.name, k)
    for s in studies:
        if not s.active:
            continue
        add("heatmaps", f"heatmap_{slugs[s.name]}", "heatmap",
            f"{_e(s.name)}: peak motor torque over the offset grid"
            + (" (one panel per value of the third axis)" if len(s.active) == 3 else "")
            + ". Grey cells are infeasible, labelled by status (U unreachable, I Type I, "
              "II Type II, X Type II crossed, T torque limit); the colour scale covers "
              "feasible designs only. Axes other than the offsets are held at the best "
              "design's values.", s.name)
    for s in studies:
        # Buildable studies (issue 20): the clearance and the accuracy over the same grid.
        if len(s.active) < 2 or not s.has_data("min_clearance"):
            continue
        add("buildable", f"clearance_{slugs[s.name]}", "clearance_map",
            f"{_e(s.name)}: smallest clearance between bodies (links as capsules of their "
            f"widths, the platform grown by its own) along the motion, in the kept mode; "
            f"negative: overlap. Grey cells are infeasible, labelled by status (C interference, "
            f"E elbow range, J platform-joint range, S/A motor speed/acceleration, P/O position/"
            f"orientation error, D dexterity, F footprint, and the letters above).", s.name)
        add("buildable", f"accuracy_{slugs[s.name]}", "accuracy_map",
            f"{_e(s.name)}: worst platform position error the motors' (and moving axes') "
            f"resolution allows along the motion (over the resolution box's vertices).", s.name)
    metrics = figures.tradeoff_metrics(ctx)
    free = any(f is not None for _, f in metrics.values())
    add("tradeoffs", "tradeoff", "tradeoff",
        "Every design of every study: peak torque against constant-orientation workspace "
        "area" + (", " if free else " and ") + "against the smallest Type II margin along "
        "the trajectory" + (" and against the singularity-free area around the trajectory "
                            "start (the part of the start-orientation workspace connected to "
                            "the trajectory's start where both margins are at or above the "
                            "study's limits, in the kept mode)" if free else "")
        + ". Ringed and joined: each study's non-dominated feasible designs; star: the best "
        f"design. {_e(figures.tradeoff_note(ctx, None, metrics))}")
    return out


def workspace_note(ctx):
    """The page's note on where the workspace boundaries and areas come from."""
    exact = [s.name for s in ctx.results.studies if s.has_arcs]
    areas = [s.name for s in ctx.results.studies if s.has_data("workspace_area")]
    if not exact and not areas:
        return ("The workspace boundaries and areas in this report are the intersection of the "
                "legs' reachable rings at constant orientation, computed by the plotting "
                "script; this results file holds no exact CGAL workspace (job <code>workspace "
                "= true</code>). The singularity regions come from the stored fields.")
    return ("Workspace boundaries are the exact CGAL boundary stored by pkmx "
            "(<code>best/arcs</code>) for the best designs of "
            f"{_e(', '.join(exact) or 'no study')} at the trajectory's start orientation, and "
            "elsewhere the intersection of the legs' reachable rings computed by the plotting "
            "script; workspace areas are the exact stored <code>workspace_area</code> for "
            f"{_e(', '.join(areas) or 'no study')} and the ring intersection otherwise. Each "
            "caption says which. The singularity regions come from the stored fields.")


def render_all(h5_path, folder, entries, dpi, svg, jobs, log):
    """Renders the planned figures into `folder`, `jobs` processes at a time (results do not
    depend on it); returns the entries in plan order."""
    args = (str(h5_path), str(folder), dpi, svg)
    # A worker costs about a second to start (imports): give each at least 6 figures.
    jobs = min(jobs, math.ceil(len(entries) / 6))
    if jobs <= 1:
        _worker_init(*args)
        try:
            done = []
            for e in entries:
                done.append(_render(e))
                log(f"report: {done[-1]['file']}")
            return done
        finally:
            _worker.pop("ctx").results.close()
    # spawn: a forked child must not share the parent's open HDF5 handle.
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=args)
    with pool:
        done = []
        for e in pool.map(_render, entries):
            done.append(e)
            log(f"report: {e['file']}")
    return done


SECTION_TITLES = {
    "overview": "Peak torque per study",
    "torque": "Torque curves",
    "designs": "Best designs",
    "workspace": "Workspace and singularity maps",
    "heatmaps": "Peak torque over the offset grid",
    "buildable": "Clearance and accuracy over the offset grid",
    "tradeoffs": "Trade-offs",
}


def _html(ctx, images, h5_path, sims=(), sim_images=()):
    r = ctx.results
    sections = {}
    for entry in images:
        sections.setdefault(entry["section"], []).append(entry)
    nav = " ".join(f"<a href='#{k}'>{_e(SECTION_TITLES[k])}</a>" for k in SECTION_TITLES
                   if k in sections)
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>pkmx report: {_e(Path(r.attr('job_file')).name)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>pkmx explore report: {_e(Path(r.attr('job_file')).name)}</h1>",
        f"<p class='meta'>Results file <code>{_e(Path(h5_path).name)}</code> of the job "
        f"<code>{_e(r.attr('job_file'))}</code>, written by pkmx "
        f"{_e(r.attr('pkmx_version'))}; units: {_e(r.attr('units'))}. "
        f"Trajectories: {_e(', '.join(r.trajectory_names))}.</p>",
        f"<nav><a href='#summary'>Summary</a> {nav} <a href='#job'>Job</a></nav>",
        "<h2 id='summary'>Summary: best design per study</h2>",
        _table(ctx),
    ]
    if sims:
        parts += ["<p>Tracking error of the simulated exports (<code>pkmx simulate</code>, "
                  "<a href='#simulation'>figures</a>):</p>", simulation.table_html(sims)]
    parts.append(f"<p class='note'>{workspace_note(ctx)}</p>")
    for key, title in SECTION_TITLES.items():
        if key not in sections:
            continue
        parts.append(f"<h2 id='{key}'>{_e(title)}</h2>")
        last_study = None
        for entry in sections[key]:
            if key in ("workspace", "heatmaps", "buildable") and entry["study"] != last_study:
                parts.append(f"<h3>{_e(entry['study'])}</h3>")
                last_study = entry["study"]
            parts.append(figure_html(entry))
    if sims:
        parts += ["<h2 id='simulation'>Simulation: planned vs simulated motion</h2>",
                  simulation.figures_html(sim_images)]
    missing = [s.name for s in r.studies if not s.has_series]
    if missing:
        parts.append(f"<p class='meta'>No torque series stored for: {_e(', '.join(missing))} "
                     "(job <code>[output] torque_series</code>).</p>")
    missing = [s.name for s in r.studies if not s.has_fields]
    if missing:
        parts.append(f"<p class='meta'>No singularity fields stored for: "
                     f"{_e(', '.join(missing))} (job <code>[output] singularity_fields</code>)."
                     "</p>")
    parts += ["<h2 id='job'>Job</h2>",
              "<p class='meta'>The job text embedded in the results file "
              "(root attribute <code>job_text</code>):</p>",
              f"<pre>{_e(r.attr('job_text'))}</pre>", "</body></html>"]
    return "\n".join(parts) + "\n"


def _check_target(out_dir):
    """A report may replace only an earlier report (or an empty folder)."""
    if out_dir.exists():
        if not out_dir.is_dir():
            raise ReportError(f"{out_dir} exists and is not a folder")
        if any(out_dir.iterdir()) and not (out_dir / MARKER).exists():
            raise ReportError(f"{out_dir} exists and is not a pkmx report (no {MARKER}); "
                              "refusing to replace it")


def _swap_into_place(tmp, out_dir):
    """Rename the finished report `tmp` to `out_dir`; an earlier report there is replaced."""
    _check_target(out_dir)
    if out_dir.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
        os.rename(out_dir, old / "report")
        try:
            os.rename(tmp, out_dir)
        except OSError:
            os.rename(old / "report", out_dir)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out_dir)


def build(h5_path, out_dir, dpi=style.DPI, svg=False, jobs=1, log=None, exports=()):
    """Writes the report for `h5_path` to `out_dir` (with the simulations of the export folders
    `exports`); returns the path of index.html."""
    log = log or (lambda message: None)
    sims = [simulation.Simulation(e) for e in exports]
    out_dir = Path(out_dir).absolute()
    _check_target(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        with Results(h5_path) as results:
            ctx = figures.Context(results)
            entries = plan(ctx)
            images = render_all(h5_path, tmp, entries, dpi, svg, jobs, log)
            sim_images = simulation.images(sims, tmp, dpi, log)
            (tmp / "index.html").write_text(_html(ctx, images, h5_path, sims, sim_images), encoding="utf-8")
        manifest = {"source": str(h5_path), "dpi": dpi,
                    "images": [{k: e[k] for k in ("file", "svg", "width", "height", "kind",
                                                  "study", "k", "section") if k in e}
                               for e in images]}
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n",
                                           encoding="utf-8")
        (tmp / MARKER).write_text("written by scripts/report\n", encoding="utf-8")
        os.chmod(tmp, 0o755)
        _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir / "index.html"


def main(argv=None):
    p = argparse.ArgumentParser(
        prog=os.path.basename(sys.argv[0]) or "report", description="Build a static HTML report (DIR/index.html with PNG images "
        "beside it) of every figure of a pkmx explore output file.")
    p.add_argument("h5", help="pkmx explore or pkmx optimise output file, or an export folder simulated by "
                   "pkmx simulate (its planned vs simulated motion)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder; "
                   "written atomically, an earlier report there is replaced")
    p.add_argument("--dpi", type=int, default=style.DPI, help="PNG resolution (default 150)")
    p.add_argument("--svg", action="store_true", help="also write every figure as SVG")
    p.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1,
                   help="figures drawn in parallel (default: all cores)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the report's path")
    p.add_argument("--gif-frames", type=int, default=48, metavar="N",
                   help="optimise outputs: frames of each online study's motion GIF (default 48; 0: no GIF)")
    p.add_argument("--export", action="append", default=[], metavar="EXPORT_DIR",
                   help="an export folder simulated by pkmx simulate: its tracking error in the summary and its "
                   "planned vs simulated figures (repeatable)")
    args = p.parse_args(argv)
    start = time.monotonic()
    log = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        from . import optimise
        if simulation.is_export_folder(args.h5):
            if args.export:
                raise ReportError("--export: expected a results file, got the export folder " + args.h5)
            index = simulation.build(args.h5, args.output, args.dpi, log)
        elif optimise.is_optimise_file(args.h5):
            index = optimise.build(args.h5, args.output, args.dpi, log, max(0, args.gif_frames), args.export)
        else:
            index = build(args.h5, args.output, args.dpi, args.svg, max(1, args.jobs), log, args.export)
    except (LayoutError, ReportError, simulation.SimulationError, ValueError, OSError) as error:
        print(f"report: error: {error}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"report: done in {time.monotonic() - start:.1f} s", file=sys.stderr)
    print(index)
    return 0
