"""scripts/plot: one figure from a `pkmx explore` output file. See docs/plots.md."""

import argparse
import math
import sys

from . import figures, style
from .layout import LayoutError, Results


def _study(ctx, name):
    if name is None:
        if len(ctx.results.studies) == 1:
            return ctx.results.studies[0]
        raise LayoutError("--study is required (studies: "
                          + ", ".join(repr(s.name) for s in ctx.results.studies) + ")")
    return ctx.results.study(name)


def _axes(text):
    try:
        axes = [int(a) for a in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two axis numbers such as 1,2, got {text!r}")
    if len(axes) != 2:
        raise argparse.ArgumentTypeError(f"expected two axis numbers such as 1,2, got {text!r}")
    return axes


def info(ctx):
    r = ctx.results
    print(f"{r.path}: pkmx {r.attr('pkmx_version')}, job {r.attr('job_file')}")
    print(f"trajectories: {', '.join(r.trajectory_names)}")
    for s in r.studies:
        rows = s.best_rows
        line = (f"study {s.name!r}: {s.count} designs, {s.feasible_count} feasible, "
                f"active axes {s.active or 'none'}, best rows {rows}")
        if s.has_fields:
            line += ", field_phi " + ", ".join(f"{p:g}" for p in s.field_phi())
        line += ", torque series" if s.has_series else ", no torque series"
        if s.extra_columns:
            line += ", workspace metrics (" + ", ".join(s.extra_columns) + ")"
        if s.has_arcs:
            line += ", exact boundary arcs at phi " + ", ".join(
                f"{s.arcs(k)[1]:g}" for k in range(len(rows)))
        print(line)
    print("geometry: " + ("/design" if r.has_design else "the embedded job text (no /design)"))


def build_parser():
    p = argparse.ArgumentParser(
        prog="plot", description="Draw one figure from a pkmx explore output (HDF5). The file "
        "format follows the -o name: .png (default 150 dpi) or .svg.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, help_text, needs_out=True):
        q = sub.add_parser(name, help=help_text, description=help_text)
        q.add_argument("h5", help="pkmx explore output file")
        if needs_out:
            q.add_argument("-o", "--output", required=True, help="figure file, .png or .svg")
            q.add_argument("--dpi", type=int, default=style.DPI, help="PNG resolution (150)")
        return q

    add("info", "list the studies, stored best designs and field orientations", needs_out=False)
    q = add("workspace", "workspace and singularity map of a stored best design "
            "(paper Figs. 6-7), one panel per orientation")
    q.add_argument("--study", help="study name (required when there are several)")
    q.add_argument("--rank", type=int, default=1, help="1 = the best design (default), 2, ...")
    q.add_argument("--phi", type=float, nargs="+", help="orientations [rad]; default: every "
                   "stored field_phi (regions are drawn only at stored values)")
    q = add("torque", "torque curves tau_i(t) with the peak marked (paper Fig. 8): of one "
            "study's stored best design with --study, else every study's best on one figure")
    q.add_argument("--study")
    q.add_argument("--rank", type=int, default=1)
    add("envelope", "max_i |tau_i(t)| of every study's best design on one axes")
    add("peaks", "peak torque of each study's best design beside the reference torque")
    q = add("designs", "the best design of each study drawn with its rails and offsets "
            "(paper Fig. 9)")
    q.add_argument("--study", action="append", help="only these studies (repeatable)")
    q = add("heatmap", "peak torque over two offset axes, slices for the third")
    q.add_argument("--study")
    q.add_argument("--axes", type=_axes, help="two active axes for x and y, e.g. 1,3 "
                   "(default: the first two active axes)")
    q.add_argument("--quantity", default="peak_torque",
                   help="peak_torque (default), or in buildable studies min_clearance or "
                   "max_position_error")
    q = add("tradeoff", "peak torque against workspace area and Type II margin, "
            "non-dominated designs highlighted")
    q.add_argument("--phi", type=float, default=None,
                   help="orientation of the workspace area [rad] (default: each design's "
                   "trajectory start orientation, where the exact stored areas of studies with "
                   "workspace = true apply)")
    q = sub.add_parser("online", help="an online study of a pkmx optimise output: axis paths, offline vs "
                       "online torques, snapshots of the motion, or the motion as a GIF",
                       description="Figures of an online study's optimum (docs/plots.md): paths "
                       "(s, sdot, sddot, F against t), torque (offline vs online), snapshots, or "
                       "motion (an animated GIF; -o must end in .gif).")
    q.add_argument("h5", help="pkmx optimise output file")
    q.add_argument("--study", required=True)
    q.add_argument("--figure", required=True, choices=("paths", "torque", "snapshots", "motion"))
    q.add_argument("-o", "--output", required=True, help="figure file, .png or .svg (motion: .gif)")
    q.add_argument("--dpi", type=int, default=style.DPI, help="PNG resolution (150; motion: 80)")
    q.add_argument("--frames", type=int, default=48, help="motion: frames of the GIF (default 48)")
    return p


def online_figure(args):
    from . import online
    r = online.load(args.h5, args.study)
    if args.figure == "motion":
        if not args.output.lower().endswith(".gif") or args.frames < 2:
            raise ValueError(f"{args.output}: motion needs a .gif file name and --frames >= 2")
        return online.motion_gif(r, args.output, frames=args.frames,
                                 dpi=80 if args.dpi == style.DPI else args.dpi)
    if not args.output.lower().endswith((".png", ".svg")):
        raise ValueError(f"{args.output}: expected a .png or .svg file name")
    make = {"paths": online.axis_paths, "torque": online.torque_offline_online, "snapshots": online.snapshots}
    return style.save(make[args.figure](r), args.output, args.dpi)


def make_figure(ctx, args):
    if args.command == "workspace":
        return figures.workspace_map(ctx, _study(ctx, args.study), args.rank - 1, args.phi)
    if args.command == "torque":
        if args.study is None:
            return figures.torque_compare(ctx)
        return figures.torque_curves(ctx, _study(ctx, args.study), args.rank - 1)
    if args.command == "envelope":
        return figures.torque_envelope(ctx)
    if args.command == "peaks":
        return figures.peaks_bar(ctx)
    if args.command == "designs":
        studies = [ctx.results.study(n) for n in args.study] if args.study else None
        return figures.best_designs(ctx, studies)
    if args.command == "heatmap":
        study = _study(ctx, args.study)
        if len(study.active) < 1:
            raise LayoutError(f"study '{study.name}' moves no linear axis: no heat map")
        return figures.heatmap(ctx, study, args.axes, args.quantity)
    if args.command == "tradeoff":
        if args.phi is not None and not math.isfinite(args.phi):
            raise LayoutError("--phi must be finite")
        return figures.tradeoff(ctx, args.phi)
    raise AssertionError(args.command)


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.command == "online":
        try:
            print(online_figure(args))
        except (ValueError, OSError) as error:
            print(f"plot: error: {error}", file=sys.stderr)
            return 2
        return 0
    output = getattr(args, "output", None)
    if output is not None and not output.lower().endswith((".png", ".svg")):
        print(f"plot: error: {output}: expected a .png or .svg file name", file=sys.stderr)
        return 2
    try:
        with Results(args.h5) as results:
            ctx = figures.Context(results)
            if args.command == "info":
                info(ctx)
                return 0
            if getattr(args, "rank", 1) < 1:
                raise LayoutError("--rank counts from 1")
            fig = make_figure(ctx, args)
            path = style.save(fig, args.output, args.dpi)
    except (LayoutError, ValueError) as error:
        print(f"plot: error: {error}", file=sys.stderr)
        return 2
    print(path)
    return 0
