#!/usr/bin/python3
"""The plotting scripts end to end: scripts/report for a small job (tests/plots/tiny.toml).

    /usr/bin/python3 tests/plots/test_report.py PKMX_BINARY SOURCE_DIR

1. `pkmx explore` writes the small job's results.
2. A second file is written with h5py holding only the names that docs/hdf5-layout.md documents
   (the names are read from the document's tables, not from the plotting code), their values
   copied from step 1. The report is built from that file: the plotting code can only have
   read documented names.
3. Every expected image exists, is a valid PNG (signature, chunk CRCs, IHDR, IEND) of the
   expected size, and is not blank (pixel statistics); index.html refers to every image and to
   nothing outside its folder.
4. A file without the optional torque series and fields, and without the names added to the
   layout later (`/design`, the workspace datasets, `best/arcs`), still gives a report (fewer
   images, the workspace computed by the plotting script).
5. A failing report leaves no folder behind and leaves an earlier report untouched.
6. The leg drawing agrees with `pkmx inspect`, the drawn workspace with the stored fields'
   NaN pattern, and the workspace area with a grid count.
7. For the study with `workspace = true`, the maps of its best designs draw the stored exact
   boundary (`best/arcs`) at its orientation, every sampled point of it lies on the ring
   intersection's boundary, and the trade-off uses the stored exact areas.
"""

import html.parser
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import unittest
import zlib
from pathlib import Path

import h5py
import numpy as np

PY = "/usr/bin/python3"
PKMX = SOURCE = None      # set from the command line
DPI = 150

# The small job's report, image name -> (width, height) in inches (x DPI for pixels): the
# figure sizes fixed in scripts/pkmxplot/figures.py for its 3 studies (3RRR, (P)RRR+2RRR,
# 3(P)RRR), 2 stored best designs (1 for 3RRR, which has one design), 2 field orientations.
EXPECTED = {
    "peaks.png": (8.0, 4.8),
    "torque_compare.png": (12.8, 8.4),
    "torque_envelope.png": (8.0, 4.8),
    "torque_s0_3rrr.png": (8.0, 4.8),
    "torque_s1_p_rrr_2rrr.png": (8.0, 4.8),
    "torque_s2_3_p_rrr.png": (8.0, 4.8),
    "best_designs.png": (11.2, 11.6),
    "workspace_s0_3rrr_1.png": (9.4, 7.6),
    "workspace_s1_p_rrr_2rrr_1.png": (9.4, 7.6),
    "workspace_s1_p_rrr_2rrr_2.png": (9.4, 7.6),
    "workspace_s2_3_p_rrr_1.png": (9.4, 7.8),      # a longer note: two boundary sources
    "workspace_s2_3_p_rrr_2.png": (9.4, 7.8),
    "heatmap_s1_p_rrr_2rrr.png": (8.0, 5.0),
    "heatmap_s2_3_p_rrr.png": (11.8, 5.2),
    "tradeoff.png": (18.4, 6.0),        # a third panel: the singularity-free area
}
# Without torque series, fields and workspace datasets: no torque figures, one single-panel map
# per study, two trade-off panels.
REDUCED_DPI = 60
EXPECTED_REDUCED = {
    "peaks.png": (8.0, 4.8),
    "best_designs.png": (11.2, 11.6),
    "workspace_s0_3rrr_1.png": (7.2, 9.8),
    "workspace_s1_p_rrr_2rrr_1.png": (7.2, 9.8),
    "workspace_s2_3_p_rrr_1.png": (7.2, 9.8),
    "heatmap_s1_p_rrr_2rrr.png": (8.0, 5.0),
    "heatmap_s2_3_p_rrr.png": (11.8, 5.2),
    "tradeoff.png": (13.0, 5.8),
}


# -- the documented names, read from docs/hdf5-layout.md -----------------------------------

def documented_names(doc_text):
    """{'root', 'trajectory', 'study_attr', 'design', 'workspace', 'best', 'axes',
    'design_group', 'design_group_attr'} -> set of names: the backticked names in the first
    column of each table of the layout document, by section, the axis names listed under
    "Row order", the study attribute named in the prose ("the study attribute `...`"), and the
    datasets and attributes the `/design` paragraph lists."""
    out = {k: set() for k in ("root", "trajectory", "study_attr", "design", "workspace", "best",
                              "axes", "design_group", "design_group_attr")}
    section = None
    for line in doc_text.splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip()
            section = ("root" if title.startswith("Root") else
                       "trajectory" if title == "`/trajectories`" else
                       "study_attr" if title == "`/studies`" else
                       "design" if title.startswith("Per-design datasets") else
                       "workspace" if title.startswith("Workspace datasets") else
                       "best" if title.startswith("`/studies/<name>/best`") else None)
            continue
        if section and line.startswith("| `"):
            first = line.split("|")[1]
            out[section] |= set(re.findall(r"`([A-Za-z0-9_]+)`", first))
    out["study_attr"] |= set(re.findall(r"study attribute `([A-Za-z0-9_]+)`", doc_text))
    # "Datasets, one row per leg: `base` (3 x 2, m: A0_i), ... Attributes: `platform_mass`
    # (kg), ... . A design point's own values ...": names outside the parentheses.
    design = doc_text.split("## `/design`", 1)[1].split("\n## ", 1)[0]
    design = re.sub(r"\([^()]*\)", "", design)
    datasets, attributes = design.split("Datasets", 1)[1].split("Attributes:", 1)
    out["design_group"] = set(re.findall(r"`([A-Za-z0-9_]+)`", datasets))
    out["design_group_attr"] = set(re.findall(r"`([A-Za-z0-9_]+)`",
                                              attributes.split(". ", 1)[0]))
    # "`trajectory`, `platform_radius`, `crank_length` (or `crank_length_1..3` when per leg),
    # `coupler_length` (or `_1..3`), `offset_1`, ...": plain names and per-leg forms.
    row_order = doc_text.split("### Row order", 1)[1].split("###", 1)[0]
    previous = None
    for word in re.findall(r"`([A-Za-z0-9_.]+)`", row_order):
        if word.endswith("_1..3"):
            stem = word[:-len("_1..3")] or previous
            out["axes"] |= {f"{stem}_{i}" for i in (1, 2, 3)}
        elif re.fullmatch(r"[a-z_0-9]+", word):
            out["axes"].add(word)
            previous = word
    out["axes"] &= {"trajectory", "platform_radius"} | {
        a for a in out["axes"] if a.startswith(("crank_length", "coupler_length", "offset_"))}
    return out


# The names the layout document gained after the plots were first written: a file without them
# (as older pkmx versions wrote) must still give a report.
LATER_BEST = ("arcs", "arc_count", "arcs_phi")


def copy_documented(src_path, dst_path, names, drop_best=(), drop_study_datasets=(),
                    drop_later=False):
    """Writes dst with h5py: only documented names, values copied from src. drop_later: leave
    out /design, the workspace datasets (and `extra_columns`) and best/arcs*."""
    with h5py.File(src_path, "r") as src, h5py.File(dst_path, "w") as dst:
        for k in names["root"]:
            if k in src.attrs:
                dst.attrs[k] = src.attrs[k]
        if not drop_later:
            design = dst.create_group("design")
            for k in names["design_group"]:
                ds = design.create_dataset(k, data=src["design"][k][()])
                if "units" in src["design"][k].attrs:
                    ds.attrs["units"] = src["design"][k].attrs["units"]
            for k in names["design_group_attr"]:
                design.attrs[k] = src["design"].attrs[k]
        tr = dst.create_group("trajectories")
        tr.attrs["names"] = src["trajectories"].attrs["names"]
        for n in src["trajectories"].attrs["names"]:
            n = n.decode()
            g = tr.create_group(n)
            for k in names["trajectory"]:
                g.create_dataset(k, data=src["trajectories"][n][k][()])
        st = dst.create_group("studies")
        st.attrs["names"] = src["studies"].attrs["names"]
        for n in src["studies"].attrs["names"]:
            n = n.decode()
            s, d = src["studies"][n], st.create_group(n)
            for k in names["study_attr"] - ({"extra_columns"} if drop_later else set()):
                if k in s.attrs:
                    d.attrs[k] = s.attrs[k]
            extra = names["workspace"] & {c.decode() for c in s.attrs["extra_columns"]}
            for k in (names["design"] | (set() if drop_later else extra)) - set(
                    drop_study_datasets):
                ds = d.create_dataset(k, data=s[k][()])
                for a in ("units", "description"):
                    if a in s[k].attrs:
                        ds.attrs[a] = s[k].attrs[a]
            ax = d.create_group("axes")
            for a in s.attrs["axes"]:
                a = a.decode()
                assert a in names["axes"], f"axis {a} not documented"
                ax.create_dataset(a, data=s["axes"][a][()])
            b = d.create_group("best")
            for k in names["best"] - set(drop_best) - set(LATER_BEST if drop_later else ()):
                if k in s["best"]:
                    b.create_dataset(k, data=s["best"][k][()])


# -- PNG checks --------------------------------------------------------------------------------

def png_info(path):
    """(width, height, colour type) from a PNG's IHDR, after checking the signature, every
    chunk's CRC and the final IEND; raises AssertionError otherwise."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG signature"
    pos, chunks, ihdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert zlib.crc32(kind + body) & 0xFFFFFFFF == crc, f"{path}: bad CRC in {kind}"
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        chunks.append(kind)
        pos += 12 + length
    assert chunks[0] == b"IHDR" and chunks[-1] == b"IEND", f"{path}: chunks {chunks[:3]}..."
    assert b"IDAT" in chunks, f"{path}: no image data"
    width, height, depth, colour = ihdr[:4]
    assert depth == 8, f"{path}: bit depth {depth}"
    return width, height, colour


def pixel_stats(path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    img = mpimg.imread(path)[..., :3]
    nonwhite = np.mean(np.any(img < 0.97, axis=2))
    colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3)[::7], axis=0))
    return float(img.std()), float(nonwhite), colours


def figure_captions(text):
    """{image file: its figcaption's HTML} of a report page."""
    return dict(re.findall(r"<img src='([^']+)'.*?<figcaption>(.*?)</figcaption>", text))


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href") and v:
                self.refs.append(v)


def run(args, check=True, **kw):
    r = subprocess.run(args, capture_output=True, text=True, **kw)
    if check and r.returncode != 0:
        raise AssertionError(f"{args} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


class ReportTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.t0 = time.monotonic()
        cls.tmp = Path(tempfile.mkdtemp(prefix="pkmx-plots-"))
        cls.job = SOURCE / "tests" / "plots" / "tiny.toml"
        cls.h5 = cls.tmp / "tiny.h5"
        run([PKMX, "explore", str(cls.job), "-o", str(cls.h5), "-q", "--threads", "2"])
        cls.names = documented_names((SOURCE / "docs" / "hdf5-layout.md").read_text())
        cls.doc_h5 = cls.tmp / "documented.h5"
        copy_documented(cls.h5, cls.doc_h5, cls.names)
        cls.report = cls.tmp / "out" / "report"
        cls.result = run([PY, str(SOURCE / "scripts" / "report"), str(cls.doc_h5), "-o",
                          str(cls.report), "-j", "2", "-q"], check=False)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)
        print(f"\nplots test: {time.monotonic() - cls.t0:.1f} s", file=sys.stderr)

    def report_script(self, *args, check=True):
        return run([PY, str(SOURCE / "scripts" / "report"), *map(str, args)], check=check)

    # -- the layout document and the code agree on the names ------------------------------
    def test_documented_names_parsed(self):
        n = self.names
        self.assertIn("job_text", n["root"])
        self.assertIn("peak_torque", n["design"])
        self.assertIn("det_Jp", n["best"])
        self.assertIn("best_index", n["study_attr"])
        self.assertIn("offset_3", n["axes"])
        self.assertEqual(n["trajectory"], {"t", "p", "pdot", "pddot"})
        self.assertIn("extra_columns", n["study_attr"])
        self.assertEqual(n["workspace"], {
            "workspace_area", "workspace_area_end", "workspace_components", "workspace_holes",
            "singularity_free_area", "singularity_free_error"})
        self.assertLessEqual({"arcs", "arc_count", "arcs_phi"}, n["best"])
        self.assertEqual(n["design_group"], {"base", "rail", "offset", "stroke", "crank_length",
                                             "coupler_length", "platform_joints"})
        self.assertEqual(n["design_group_attr"], {"platform_mass", "platform_inertia",
                                                  "platform_angles_deg", "gravity"})
        # The small job's file holds them (3(P)RRR has `workspace = true`).
        with h5py.File(self.h5, "r") as f:
            g = f["studies"]["3(P)RRR"]
            self.assertEqual({c.decode() for c in g.attrs["extra_columns"]}, n["workspace"])
            self.assertLessEqual(n["workspace"] | {"arcs", "arc_count", "arcs_phi"},
                                 set(g) | set(g["best"]))
            self.assertEqual(len(f["studies"]["3RRR"].attrs["extra_columns"]), 0)

    def test_code_whitelists_only_documented(self):
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import layout
        n = self.names
        self.assertLessEqual(layout.ROOT_ATTRS, n["root"])
        self.assertLessEqual(layout.TRAJECTORY_DATASETS, n["trajectory"])
        self.assertLessEqual(layout.STUDY_ATTRS, n["study_attr"])
        self.assertLessEqual(layout.DESIGN_DATASETS, n["design"])
        self.assertLessEqual(layout.WORKSPACE_DATASETS, n["workspace"])
        self.assertLessEqual(layout.BEST_DATASETS, n["best"])
        self.assertLessEqual(layout.AXIS_NAMES, n["axes"])
        self.assertLessEqual(layout.DESIGN_GROUP_DATASETS, n["design_group"])
        self.assertLessEqual(layout.DESIGN_GROUP_ATTRS, n["design_group_attr"])

    # -- the report from the documented-names file ------------------------------------------
    def check_images(self, folder, expected, dpi):
        manifest = json.loads((folder / "manifest.json").read_text())
        listed = [e["file"] for e in manifest["images"]]
        self.assertEqual(sorted(listed), sorted(expected), "report images")
        pngs = sorted(p.name for p in folder.glob("*.png"))
        self.assertEqual(pngs, sorted(expected), "PNG files in the report folder")
        for name, (w_in, h_in) in expected.items():
            with self.subTest(image=name):
                w, h, colour = png_info(folder / name)
                self.assertEqual((w, h), (round(w_in * dpi), round(h_in * dpi)))
                self.assertIn(colour, (2, 6))           # RGB or RGBA
                std, nonwhite, colours = pixel_stats(folder / name)
                self.assertGreater(std, 0.05, "looks blank")
                self.assertGreater(nonwhite, 0.02, "almost all white")
                self.assertGreater(colours, 8, "too few colours")
        return manifest

    def check_html(self, folder, expected):
        text = (folder / "index.html").read_text(encoding="utf-8")
        parser = _Links()
        parser.feed(text)
        self.assertNotIn("script", parser.tags)
        for ref in parser.refs:
            if ref.startswith("#"):
                continue
            self.assertNotRegex(ref, r"^[a-z]+:|^/|\.\.", f"non-local reference {ref}")
            self.assertTrue((folder / ref).is_file(), f"index.html refers to missing {ref}")
        for name in expected:
            self.assertIn(f"src='{name}'", text)
        return text

    def test_report_from_documented_names(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)
        self.assertEqual(self.result.stdout.strip(), str(self.report / "index.html"))
        self.check_images(self.report, EXPECTED, DPI)
        text = self.check_html(self.report, EXPECTED)
        with h5py.File(self.h5, "r") as f:
            for name in ("3RRR", "(P)RRR+2RRR", "3(P)RRR"):
                g = f["studies"][name]
                best = int(g.attrs["best_index"])
                self.assertIn(f"<td>{name}</td>", text)
                self.assertIn(f"<b>{g['peak_torque'][best]:.3f}</b>", text)
                for s in g["offsets"][best]:
                    self.assertIn(f"<td>{s:+.3f}</td>", text)
                self.assertIn(f"{int(g.attrs['feasible_count'])} / {int(g.attrs['count'])}",
                              text)
        self.assertIn("<td>10.55</td>", text)       # reference_max_torque of 3RRR
        # Workspace sources in the captions: 3(P)RRR (workspace = true) draws its stored exact
        # boundary at phi = 0 (the trajectory start) and the ring intersection at 0.735; the
        # other studies the ring intersection only. The trade-off uses its exact areas.
        captions = figure_captions(text)
        for k in (1, 2):
            caption = captions[f"workspace_s2_3_p_rrr_{k}.png"]
            self.assertIn("at \u03c6 = 0 rad, the exact CGAL boundary stored by pkmx "
                          "(best/arcs)", caption)
            self.assertIn("at \u03c6 = 0.735 rad, the intersection of the legs", caption)
        for name in ("workspace_s0_3rrr_1.png", "workspace_s1_p_rrr_2rrr_1.png"):
            self.assertNotIn("stored by pkmx", captions[name])
            self.assertIn("computed by the plotting script", captions[name])
        self.assertIn("for 3(P)RRR, the exact CGAL area stored by pkmx (workspace_area)",
                      captions["tradeoff.png"])
        self.assertIn("for 3RRR, (P)RRR+2RRR, the constant-orientation ring intersection",
                      captions["tradeoff.png"])
        self.assertIn("singularity_free_area", captions["tradeoff.png"])
        self.assertIn("not the exact CGAL boundary", text)
        self.assertTrue((self.report / ".pkmx-report").is_file())
        leftovers = [p.name for p in self.report.parent.iterdir() if p.name != "report"]
        self.assertEqual(leftovers, [])

    # -- without the optional datasets ----------------------------------------------------
    def test_report_without_optional_data(self):
        h5 = self.tmp / "reduced.h5"
        copy_documented(self.h5, h5, self.names,
                        drop_best=("tau", "t", "samples", "field_x", "field_y", "field_phi",
                                   "det_Jp", "type1_margin", "type2_margin"),
                        drop_later=True)
        with h5py.File(h5, "a") as f:
            for n in f["studies"]:
                f["studies"][n].attrs.pop("reference_max_torque", None)
        out = self.tmp / "reduced-report"
        self.report_script(h5, "-o", out, "--dpi", REDUCED_DPI, "-j", "1", "-q")
        self.check_images(out, EXPECTED_REDUCED, REDUCED_DPI)
        text = self.check_html(out, EXPECTED_REDUCED)
        self.assertIn("No torque series stored", text)
        self.assertIn("No singularity fields stored", text)
        # Without /design, workspace datasets and arcs: the geometry from the job text, every
        # boundary and area computed by the plotting script, and the captions say so.
        self.assertNotIn("stored by pkmx", text)
        captions = figure_captions(text)
        for name in ("workspace_s0_3rrr_1.png", "workspace_s1_p_rrr_2rrr_1.png",
                     "workspace_s2_3_p_rrr_1.png"):
            self.assertIn("computed by the plotting script, not the exact CGAL boundary",
                          captions[name])
        self.assertIn("not the CGAL area", captions["tradeoff.png"])
        r = run([PY, str(SOURCE / "scripts" / "plot"), "info", str(h5)])
        self.assertIn("geometry: the embedded job text", r.stdout)
        self.assertNotIn("workspace metrics", r.stdout)

    # -- atomic output ------------------------------------------------------------------------
    def assert_no_leftovers(self, parent, allowed):
        self.assertEqual(sorted(p.name for p in parent.iterdir()), sorted(allowed))

    def test_failed_report_leaves_nothing(self):
        parent = self.tmp / "fail"
        parent.mkdir()
        bogus = parent / "bogus.h5"
        with h5py.File(bogus, "w") as f:
            f.attrs["format"] = "something-else"
        r = self.report_script(bogus, "-o", parent / "r", check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("report: error:", r.stderr)
        self.assert_no_leftovers(parent, ["bogus.h5"])
        # A file that opens but lacks a dataset fails half-way through the figures.
        broken = parent / "broken.h5"
        copy_documented(self.h5, broken, self.names, drop_study_datasets=("peak_torque",))
        r = self.report_script(broken, "-o", parent / "r", "-j", "1", check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("peak_torque", r.stderr)
        self.assert_no_leftovers(parent, ["bogus.h5", "broken.h5"])

    def test_failed_report_keeps_earlier_report(self):
        parent = self.tmp / "keep"
        shutil.copytree(self.report, parent / "r")
        before = (parent / "r" / "index.html").read_bytes()
        r = self.report_script(self.tmp / "missing.h5", "-o", parent / "r", check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertEqual((parent / "r" / "index.html").read_bytes(), before)
        self.assert_no_leftovers(parent, ["r"])
        # Not a report folder: refused, untouched.
        other = parent / "notes"
        other.mkdir()
        (other / "keep.txt").write_text("mine")
        r = self.report_script(self.doc_h5, "-o", other, "-j", "1", check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("not a pkmx report", r.stderr)
        self.assertEqual(sorted(p.name for p in other.iterdir()), ["keep.txt"])
        self.assert_no_leftovers(parent, ["r", "notes"])

    # -- scripts/plot ---------------------------------------------------------------------------
    def test_plot_svg_and_info(self):
        svg = self.tmp / "heat.svg"
        run([PY, str(SOURCE / "scripts" / "plot"), "heatmap", str(self.doc_h5), "--study",
             "3(P)RRR", "--axes", "1,3", "-o", str(svg)])
        head = svg.read_text()[:400]
        self.assertIn("<svg", head)
        r = run([PY, str(SOURCE / "scripts" / "plot"), "info", str(self.doc_h5)])
        self.assertIn("3(P)RRR", r.stdout)
        self.assertIn("geometry: /design", r.stdout)
        self.assertIn("workspace metrics (workspace_area, ", r.stdout)
        self.assertIn("exact boundary arcs at phi 0, 0", r.stdout)
        r = run([PY, str(SOURCE / "scripts" / "plot"), "workspace", str(self.doc_h5),
                 "--study", "nope", "-o", str(self.tmp / "x.png")], check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("no study 'nope'", r.stderr)

    # -- geometry used for drawing -------------------------------------------------------------
    def test_legs_match_pkmx_inspect(self):
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import figures, layout
        with layout.Results(self.doc_h5) as res:
            ctx = figures.Context(res)
            for study in res.studies:
                row = study.best_rows[0]
                d = ctx.design(study, row)
                self.assertTrue(np.allclose(d.crank, 1.0) and np.allclose(d.coupler, 1.0))
                pose = ctx.start_pose(d)
                A, M, B, reach = d.legs(pose)
                self.assertTrue(reach.all())
                csv = lambda v: ",".join(f"{float(x):.17g}" for x in v)  # noqa: E731
                r = run([PKMX, "inspect", str(self.job), "--pose=" + csv(pose),
                         "--offsets=" + csv(d.offsets), "--mode=" + d.mode, "--json"])
                theta = np.array(json.loads(r.stdout)["theta"])
                M_pkmx = A + d.crank[:, None] * np.c_[np.cos(theta), np.sin(theta)]
                np.testing.assert_allclose(M, M_pkmx, atol=1e-9, err_msg=study.name)

    def test_workspace_matches_stored_fields_and_area(self):
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import figures, layout, workspace
        with layout.Results(self.doc_h5) as res:
            ctx = figures.Context(res)
            study = res.study("3(P)RRR")
            for k, row in enumerate(study.best_rows):
                d = ctx.design(study, row)
                for j, phi in enumerate(study.field_phi()):
                    f = study.fields(k, j)
                    X, Y = np.meshgrid(f["x"], f["y"])
                    stored = np.isfinite(f["det_Jp"])
                    ours = d.reachable(phi, X, Y)
                    self.assertLessEqual(np.count_nonzero(stored != ours), 2)
            d = ctx.design(study, study.best_rows[0])
            g = np.linspace(-3, 3, 1501)
            X, Y = np.meshgrid(g, g)
            grid_area = d.reachable(0.0, X, Y).sum() * (g[1] - g[0]) ** 2
            area = workspace.ring_intersection_area(ctx.geometry, study, 0.0)[study.best_rows[0]]
            self.assertAlmostEqual(area, grid_area, delta=0.005 * grid_area)
            outline = workspace.outline(d, 0.0)      # no study given: the ring computation
            self.assertFalse(outline.exact)
            pts = np.vstack(outline.polylines)
            centres, inner, outer = d.annuli(0.0)
            dist = np.hypot(pts[:, None, 0] - centres[None, :, 0],
                            pts[:, None, 1] - centres[None, :, 1])
            on_circle = np.min(np.minimum(np.abs(dist - outer), np.abs(dist - inner)), axis=1)
            self.assertLess(on_circle.max(), 1e-9)
            self.assertTrue(np.all((dist >= inner - 1e-9) & (dist <= outer + 1e-9)))

    def test_geometry_from_design_group(self):
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import layout, model
        with layout.Results(self.doc_h5) as res:
            a = model.BaseGeometry.from_results(res)
            b = model.BaseGeometry.from_job(res.job)
            self.assertIsNone(a.platform_radius)          # from /design, not the job text
        for key in ("base0_A", "rail_u", "stroke", "platform_angles"):
            np.testing.assert_allclose(getattr(a, key), getattr(b, key), atol=1e-15)
        for radius in (np.nan, 0.3):
            np.testing.assert_allclose(a.joints(radius), b.joints(radius), atol=1e-15)

    # -- the stored exact workspace (3(P)RRR has `workspace = true`) --------------------------
    def test_exact_arcs_outline_agrees_with_rings(self):
        sys.path.insert(0, str(SOURCE / "scripts"))
        from pkmxplot import figures, layout, workspace
        with layout.Results(self.doc_h5) as res:
            ctx = figures.Context(res)
            study = res.study("3(P)RRR")
            self.assertTrue(study.has_arcs)
            for other in ("3RRR", "(P)RRR+2RRR"):
                self.assertFalse(res.study(other).has_arcs)
            self.assertFalse(res.study("3RRR").has_data("workspace_area"))
            area = study.data("workspace_area")
            for k, row in enumerate(study.best_rows):
                d = ctx.design(study, row)
                arcs, phi = study.arcs(k)
                self.assertEqual(phi, float(ctx.start_pose(d)[2]))
                self.assertGreater(len(arcs), 0)
                # The map's panels: the exact outline at arcs_phi, the ring one elsewhere;
                # only for the study's stored best design k.
                phis, outlines = figures.map_outlines(ctx, study, k)
                self.assertEqual(phis, [0.0, 0.735])
                self.assertEqual([o.exact for o in outlines], [True, False])
                exact = outlines[0]
                self.assertIn("exact CGAL boundary", exact.source)
                self.assertTrue(exact.closed)
                self.assertFalse(workspace.outline(d, phi + 1e-9, study, k).exact)
                self.assertFalse(workspace.outline(d, phi).exact)
                self.assertTrue(workspace.outline(d, phi + 1e-13, study, k).exact)
                # Every sampled point lies on the ring intersection's boundary: inside every
                # annulus and on one of the bounding circles, within 1e-6 m.
                pts = np.vstack(exact.polylines)
                self.assertGreater(len(pts), 100)
                centres, inner, outer = d.annuli(phi)
                dist = np.hypot(pts[:, None, 0] - centres[None, :, 0],
                                pts[:, None, 1] - centres[None, :, 1])
                self.assertTrue(np.all((dist >= inner - 1e-6) & (dist <= outer + 1e-6)))
                on_circle = np.min(np.minimum(np.abs(dist - outer), np.abs(dist - inner)), axis=1)
                self.assertLess(on_circle.max(), 1e-6)
                # ... and, conversely, every point of the ring computation's boundary lies on
                # one of the stored arcs (on its circle, within its signed sweep).
                ring = np.vstack(workspace.ring_intersection_outline(
                    workspace.OutlineRequest(d, phi)).polylines)
                covered = np.zeros(len(ring), bool)
                for cx, cy, r, a0, a1 in arcs:
                    on = np.abs(np.hypot(ring[:, 0] - cx, ring[:, 1] - cy) - r) < 1e-6
                    ang = np.arctan2(ring[:, 1] - cy, ring[:, 0] - cx)
                    lo, hi = min(a0, a1), max(a0, a1)
                    rel = np.mod(ang - lo + 1e-9, 2 * np.pi) - 1e-9
                    covered |= on & (rel <= hi - lo + 1e-9)
                self.assertTrue(covered.all(), f"{np.count_nonzero(~covered)} ring points off "
                                               "the stored arcs")
                # Green's theorem over the arcs with their signed sweeps gives the stored
                # exact area (docs/workspace.md, "Area formula").
                green = 0.0
                for cx, cy, r, a0, a1 in arcs:
                    x0, y0 = cx + r * np.cos(a0), cy + r * np.sin(a0)
                    x1, y1 = cx + r * np.cos(a1), cy + r * np.sin(a1)
                    s = a1 - a0
                    green += 0.5 * (x0 * y1 - x1 * y0) + 0.5 * r * r * (s - np.sin(s))
                self.assertAlmostEqual(green, area[row], delta=1e-9)
            # The trade-off: exact areas for 3(P)RRR, within the scanline estimate's accuracy
            # of the ring computation; ring areas for the others.
            metrics = figures.tradeoff_metrics(ctx)
            areas, free = metrics["3(P)RRR"]
            self.assertTrue(areas.exact)
            np.testing.assert_array_equal(areas.values, area)
            ring = workspace.ring_intersection_area(ctx.geometry, study, 0.0)
            np.testing.assert_allclose(ring, area, rtol=1e-3)
            np.testing.assert_array_equal(free[0], study.data("singularity_free_area"))
            for other in ("3RRR", "(P)RRR+2RRR"):
                self.assertFalse(metrics[other][0].exact)
                self.assertIsNone(metrics[other][1])
            # At another orientation the stored areas do not apply.
            self.assertFalse(figures.tradeoff_metrics(ctx, 0.3)["3(P)RRR"][0].exact)


def main():
    global PKMX, SOURCE
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    PKMX, SOURCE = os.path.abspath(sys.argv[1]), Path(sys.argv[2]).resolve()
    os.environ.setdefault("MPLBACKEND", "Agg")
    prog = unittest.main(argv=[sys.argv[0], "-v", *sys.argv[3:]], exit=False)
    return 0 if prog.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
