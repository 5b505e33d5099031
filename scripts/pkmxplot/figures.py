"""The figures: workspace and singularity maps (paper Figs. 6-7), torque curves (Fig. 8), the
best designs drawn (Fig. 9), offset heat maps and trade-off scatters.

Every function takes a `Context` and returns a matplotlib Figure of a fixed size (see
style.figure); nothing here writes files.
"""

import math

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, PathPatch, Polygon, Rectangle
from matplotlib.path import Path

from . import style, workspace
from .layout import LayoutError
from .model import BaseGeometry, Design

DEFAULT_MARGIN_THRESHOLD = 0.05


class Context:
    """An open Results file with the job's geometry, shared by all figures."""

    def __init__(self, results):
        self.results = results
        self.geometry = BaseGeometry.from_results(results)

    def design(self, study, row):
        return Design.from_row(self.geometry, study, row, self.results.mode_names)

    def start_pose(self, design):
        return self.results.trajectory(design.trajectory)[1][0]

    def path(self, design):
        return self.results.trajectory(design.trajectory)[1]

    def start_phis(self):
        """The start orientation [rad] of every trajectory, by trajectory index."""
        return [float(self.results.trajectory(i)[1][0, 2])
                for i in range(len(self.results.trajectory_names))]


def margin_thresholds(study):
    """The margins below which a map shades a Type I / Type II region: the study's limits,
    or DEFAULT_MARGIN_THRESHOLD where a limit is 0 (unset)."""
    out = []
    for key in ("min_type1_margin", "min_type2_margin"):
        v = study.limit(key)
        out.append(v if v > 0 else DEFAULT_MARGIN_THRESHOLD)
    return tuple(out)


def design_label(design, peak=None):
    text = f"s = {style.fmt_offsets(design.offsets)}, mode {design.mode}"
    if peak is not None and np.isfinite(peak):
        text += f", peak torque {peak:.2f} N m"
    return text


# -- drawing primitives ---------------------------------------------------------------------

def _draw_rails(ax, geometry, design=None):
    ends = geometry.rail_ends()
    for i in range(3):
        ax.plot(ends[i, :, 0], ends[i, :, 1], color=style.RAIL_COLOUR, lw=6,
                solid_capstyle="butt", zorder=2)
        n = np.array([-geometry.rail_u[i, 1], geometry.rail_u[i, 0]]) * 0.045
        a0 = geometry.base0_A[i]
        ax.plot([a0[0] - n[0], a0[0] + n[0]], [a0[1] - n[1], a0[1] + n[1]], color="black",
                lw=1.2, zorder=2.5)
        for end in ends[i]:
            ax.plot([end[0] - n[0], end[0] + n[0]], [end[1] - n[1], end[1] + n[1]],
                    color=style.RAIL_COLOUR, lw=1.5, zorder=2)
    if design is not None:
        A = design.base_A
        for i in range(3):
            ax.annotate(f"A{i + 1}", A[i], xytext=(8, 8), textcoords="offset points",
                        fontsize=10, color=style.LEG_COLOURS[i], fontweight="bold", zorder=9)


def _draw_machine(ax, design, pose, ghost=False):
    """Legs (crank thick, coupler thinner), motors as circles, platform triangle at `pose`.
    A leg out of reach is drawn as a dotted line from A_i to B_i."""
    A, M, B, reach = design.legs(pose)
    alpha = 0.35 if ghost else 1.0
    z = 4 if ghost else 6
    tri = np.vstack([B, B[:1]])
    ax.fill(tri[:, 0], tri[:, 1], color=style.PLATFORM_FILL, alpha=alpha, zorder=z,
            ec="#8a6d00", lw=1.2)
    for i in range(3):
        c = style.LEG_COLOURS[i]
        if reach[i]:
            ax.plot([A[i, 0], M[i, 0]], [A[i, 1], M[i, 1]], color=c, lw=3.2, alpha=alpha,
                    solid_capstyle="round", zorder=z)
            ax.plot([M[i, 0], B[i, 0]], [M[i, 1], B[i, 1]], color=c, lw=2.0, alpha=alpha,
                    solid_capstyle="round", zorder=z)
            ax.plot(*M[i], "o", ms=4.5, mfc="white", mec=c, mew=1.3, alpha=alpha, zorder=z + 1)
        else:
            ax.plot([A[i, 0], B[i, 0]], [A[i, 1], B[i, 1]], color=c, lw=1.5, ls=":",
                    alpha=alpha, zorder=z)
        ax.plot(*B[i], "o", ms=4, mfc="white", mec="#8a6d00", mew=1.1, alpha=alpha, zorder=z + 1)
        ax.plot(*A[i], "o", ms=11, mfc=c, mec="black", mew=1.2, alpha=alpha, zorder=z + 2)
    ax.plot(pose[0], pose[1], "+", color="#8a6d00", ms=7, alpha=alpha, zorder=z + 1)
    return reach


def _per_leg(value):
    v = np.atleast_1d(np.asarray(value, float))
    return np.repeat(v, 3) if v.size == 1 else v


def link_widths(job):
    """The job's half-widths (m) of the cranks and couplers (per leg) and of the platform
    ([design.crank|coupler|platform] width, docs/model.md "Buildable designs"); None when the
    job gives none."""
    design = job.get("design", {})
    crank = design.get("crank", {}).get("width")
    coupler = design.get("coupler", {}).get("width")
    platform = design.get("platform", {}).get("width")
    if crank is None and coupler is None and platform is None:
        return None
    return (_per_leg(crank or 0.0), _per_leg(coupler or 0.0), float(platform or 0.0))


def _capsule(ax, P, Q, w, colour, z):
    """The capsule of half-width w around segment PQ, filled (the body an interference check
    sees)."""
    d = np.asarray(Q, float) - np.asarray(P, float)
    n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-300) * w
    ax.add_patch(Polygon([P + n, Q + n, Q - n, P - n], closed=True, fc=colour, ec="none", alpha=0.28,
                         zorder=z))
    for c in (P, Q):
        ax.add_patch(Circle(c, w, fc=colour, ec="none", alpha=0.28, zorder=z))


def _draw_widths(ax, design, pose, widths):
    """The links and the platform as the solids of the interference check at `pose`."""
    crank, coupler, platform = widths
    A, M, B, reach = design.legs(pose)
    for i in range(3):
        if not reach[i]:
            continue
        c = style.LEG_COLOURS[i]
        if crank[i] > 0:
            _capsule(ax, A[i], M[i], crank[i], c, 5)
        if coupler[i] > 0:
            _capsule(ax, M[i], B[i], coupler[i], c, 5)
    if platform > 0:
        for i in range(3):
            _capsule(ax, B[i], B[(i + 1) % 3], platform, "#8a6d00", 5)


def _draw_path(ax, p):
    ax.plot(p[:, 0], p[:, 1], color=style.TRAJECTORY_COLOUR, lw=1.8, zorder=7)
    ax.plot(p[0, 0], p[0, 1], "o", ms=5.5, mfc="white", mec="black", zorder=8)
    ax.plot(p[-1, 0], p[-1, 1], "s", ms=5.5, mfc="black", mec="black", zorder=8)


def _machine_handles():
    return [
        Line2D([], [], color=style.RAIL_COLOUR, lw=6, label="linear axis (stroke); tick: offset 0"),
        Line2D([], [], ls="", marker="o", ms=10, mfc="white", mec="black",
               label="rotary motor $A_i$ (in leg colour)"),
        *[Line2D([], [], color=style.LEG_COLOURS[i], lw=3,
                 label=f"leg {i + 1}" + (": crank thick, coupler thin" if i == 0 else ""))
          for i in range(3)],
        Patch(fc=style.PLATFORM_FILL, ec="#8a6d00", label="platform"),
        Line2D([], [], color="black", lw=1.8, marker="o", mfc="white", ms=5,
               label="trajectory: o start, \u25a0 end"),
    ]


def _extent(points, pad=0.15):
    pts = np.vstack(points)
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    centre, half = 0.5 * (lo + hi), 0.5 * np.max(hi - lo)
    return centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half


def _legend_row(fig, gs_cell, handles, ncol, note=None, title=None):
    """A row of the figure's grid kept for a legend (and a note under it). Neither takes part
    in the constrained layout: the row's height, chosen by the caller, is what they get."""
    ax = fig.add_subplot(gs_cell)
    ax.axis("off")
    legend = ax.legend(handles=handles, loc="upper center", ncol=ncol, frameon=False,
                       handlelength=2.2, columnspacing=1.4, borderaxespad=0.0, title=title)
    legend.set_in_layout(False)
    if note:
        text = ax.text(0.5, 0.0, note, transform=ax.transAxes, ha="center", va="bottom",
                       fontsize=9.5, color="#333333", wrap=True)
        text.set_in_layout(False)
    return ax


# -- workspace and singularity maps (Figs. 6-7) ---------------------------------------------

def workspace_phis(study):
    return list(study.field_phi()) if study.has_fields else None


def _best_design(ctx, study, k):
    """(row, Design) of stored best design k of a study."""
    rows = study.best_rows
    if not rows:
        raise LayoutError(f"study '{study.name}' has no feasible design to draw")
    if not 0 <= k < len(rows):
        raise LayoutError(f"study '{study.name}' stores {len(rows)} best designs, not {k + 1}")
    return rows[k], ctx.design(study, rows[k])


def map_outlines(ctx, study, k=0, phis=None):
    """(phis, outlines) of the workspace map of stored best design k: the panels' orientations
    (default: every stored field_phi, else the trajectory's start orientation) and the
    workspace boundary at each (the stored exact one where workspace.outline has it)."""
    _, design = _best_design(ctx, study, k)
    if phis is None:
        phis = (list(study.field_phi()) if study.has_fields
                else [float(ctx.start_pose(design)[2])])
    phis = [float(phi) for phi in phis]
    return phis, [workspace.outline(design, phi, study, k) for phi in phis]


def outline_note(phis, outlines):
    """Where the boundaries of a map's panels come from, one clause per source."""
    by_source = {}
    for phi, o in zip(phis, outlines):
        by_source.setdefault(o.source, []).append(phi)
    if len(by_source) == 1:
        return next(iter(by_source))
    return "; ".join("at \u03c6 = " + ", ".join(f"{phi:.4g}" for phi in values)
                     + f" rad, {source}" for source, values in by_source.items())


def workspace_map(ctx, study, k=0, phis=None):
    """Workspace and singularity map of stored best design k of a study, one panel per
    orientation in `phis` (default: every stored field_phi; without stored fields, the
    trajectory's start orientation and no singularity regions)."""
    row, design = _best_design(ctx, study, k)
    rows = study.best_rows
    pose0, path = ctx.start_pose(design), ctx.path(design)
    fields = study.has_fields
    stored = list(study.field_phi()) if fields else []
    phis, outlines = map_outlines(ctx, study, k, phis)
    indices = []
    for phi in phis:
        j = int(np.argmin(np.abs(np.array(stored) - phi))) if stored else None
        if j is not None and abs(stored[j] - phi) > 1e-6:
            j = None
        indices.append(j)
    thr1, thr2 = margin_thresholds(study)
    pts = [ctx.geometry.rail_ends().reshape(-1, 2), path[:, :2]]
    pts += [pl for o in outlines for pl in o.polylines]
    x0, x1, y0, y1 = _extent(pts, pad=0.25)

    n = len(phis)
    shown = any(j is not None for j in indices)      # some panel has a stored field
    beyond = False
    if shown:
        fx, fy = study.best("field_x"), study.best("field_y")
        pts_all = [pl for o in outlines for pl in o.polylines]
        if pts_all:
            p = np.vstack(pts_all)
            beyond = bool(p[:, 0].min() < fx.min() or p[:, 0].max() > fx.max()
                          or p[:, 1].min() < fy.min() or p[:, 1].max() > fy.max())
    handles = [Patch(fc=style.WORKSPACE_FILL, ec=style.WORKSPACE_EDGE,
                     label="workspace at constant \u03c6 (boundary: Type I)")]
    if shown:
        handles += [
            Patch(fc=style.TYPE1_COLOUR, alpha=0.45, label=f"Type I: margin < {thr1:g}"),
            Patch(fc=style.TYPE2_COLOUR, alpha=0.45, label=f"Type II: margin < {thr2:g}"),
            Line2D([], [], color=style.TYPE2_COLOUR, lw=2, ls="--",
                   label=r"det $J_p$ = 0 (Type II locus)"),
        ]
        if beyond:
            handles.append(Line2D([], [], color="#666666", ls="--",
                                  label="extent of stored fields"))
    handles += _machine_handles()
    note = (f"Workspace boundary: {outline_note(phis, outlines)}. "
            + ("Singularity regions from the stored fields (kept mode). " if shown
               else "No singularity fields stored at these orientations. ")
            + f"Legs at the trajectory start (\u03c6 = {pose0[2]:.3f} rad).")
    # Size: square panels side by side, then a legend row tall enough for its entries.
    width = 0.2 + 4.6 * n if n > 1 else 7.2
    ncol = {1: 2, 2: 3}.get(n, 4)
    legend_h = (0.27 * math.ceil(len(handles) / ncol) + 0.25
                + 0.2 * math.ceil(len(note) * 0.068 / (width - 0.4)))
    panel = (width - 0.6) / n if n > 1 else width - 0.8
    height = math.ceil((1.3 + panel + legend_h) * 5.0) / 5.0
    fig = style.figure(width, height)
    gs = fig.add_gridspec(2, n, height_ratios=[height - legend_h, legend_h])
    resolution = 500
    X, Y = np.meshgrid(np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution))
    for c, (phi, j, out) in enumerate(zip(phis, indices, outlines)):
        ax = fig.add_subplot(gs[0, c])
        if out.closed:
            # The exact boundary's loops (holes run clockwise) are the region's outline.
            if out.polylines:
                region = Path.make_compound_path(*[Path(pl, closed=True)
                                                   for pl in out.polylines])
                ax.add_patch(PathPatch(region, fc=style.WORKSPACE_FILL, ec="none", zorder=0))
        else:
            mask = design.reachable(phi, X, Y)
            ax.imshow(np.where(mask, 1.0, np.nan), extent=(x0, x1, y0, y1), origin="lower",
                      cmap=ListedColormap([style.WORKSPACE_FILL]), interpolation="nearest",
                      zorder=0)
        for pl in out.polylines:
            ax.plot(pl[:, 0], pl[:, 1], color=style.WORKSPACE_EDGE, lw=1.3, zorder=1)
        if j is not None:
            f = study.fields(k, j)
            fx, fy = f["x"], f["y"]
            for key, thr, colour in (("type1_margin", thr1, style.TYPE1_COLOUR),
                                     ("type2_margin", thr2, style.TYPE2_COLOUR)):
                m = np.ma.masked_invalid(f[key])
                if m.count() and m.min() < thr:
                    ax.contourf(fx, fy, m, levels=[-1e-12, thr], colors=[colour], alpha=0.45,
                                zorder=1.5)
                    ax.contour(fx, fy, m, levels=[thr], colors=[colour], linewidths=0.9,
                               zorder=1.6)
            det = np.ma.masked_invalid(f["det_Jp"])
            if det.count() and det.min() < 0.0 < det.max():
                ax.contour(fx, fy, det, levels=[0.0], colors=[style.TYPE2_COLOUR],
                           linewidths=2.0, linestyles="--", zorder=1.7)
            if beyond:
                bx0, bx1, by0, by1 = fx.min(), fx.max(), fy.min(), fy.max()
                ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, fill=False, ls="--",
                                       ec="#666666", lw=1.0, zorder=1.8))
        _draw_rails(ax, ctx.geometry, design)
        _draw_machine(ax, design, pose0)
        _draw_path(ax, path)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        if c == 0:
            ax.set_ylabel("y [m]")
        title = f"\u03c6 = {phi:.4g} rad ({math.degrees(phi):.1f}\u00b0)"
        if j is None and fields:
            title += " \u2014 no stored field"
        ax.set_title(title)
        ax.grid(True, zorder=-1)
    peak = float(study.data("peak_torque")[row])
    fig.suptitle(f"{study.name}: best design {k + 1} of {len(rows)} (row {row})\n"
                 f"{design_label(design, peak)}")
    _legend_row(fig, gs[1, :], handles, ncol=ncol, note=note)
    return fig


# -- torque curves (Fig. 8) -----------------------------------------------------------------

def _torque_axes(ax, ctx, study, k, show_legend=True):
    row = study.best_rows[k]
    t, tau = study.torque_series(k)
    for i in range(3):
        ax.plot(t, tau[:, i], color=style.LEG_COLOURS[i], lw=1.8, label=f"motor {i + 1}")
    ax.axhline(0.0, color="#888888", lw=0.8, zorder=0)
    motor, sample = int(study.data("peak_motor")[row]), int(study.data("peak_sample")[row])
    peak = float(study.data("peak_torque")[row])
    if 0 <= motor < 3 and 0 <= sample < len(t):
        value = tau[sample, motor]
        ax.plot(t[sample], value, marker="*", ms=16, mfc=style.LEG_COLOURS[motor], mec="black",
                mew=1.0, ls="", zorder=5, label=r"peak $|\tau|$")
        right = t[sample] < t[0] + 0.6 * (t[-1] - t[0])
        ax.annotate(f"{peak:.2f} N m\n(motor {motor + 1}, t = {t[sample]:.3f} s)",
                    (t[sample], value), xytext=(14 if right else -14, -14 if value > 0 else 14),
                    textcoords="offset points", fontsize=10, ha="left" if right else "right",
                    va="top" if value > 0 else "bottom",
                    bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="#999999", alpha=0.9))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"motor torque $\tau_i$ [N m]")
    ax.grid(True)
    if show_legend:
        ax.legend(loc="upper right", ncol=4, fontsize=9.5)
    return peak


def torque_curves(ctx, study, k=0):
    """tau_i(t) of stored best design k of one study, with the peak marked."""
    if not study.has_series:
        raise LayoutError(f"study '{study.name}' has no stored torque series")
    if not 0 <= k < len(study.best_rows):
        raise LayoutError(f"study '{study.name}' stores {len(study.best_rows)} best designs, "
                          f"not {k + 1}")
    fig = style.figure(8.0, 4.8)
    ax = fig.add_subplot()
    peak = _torque_axes(ax, ctx, study, k)
    design = ctx.design(study, study.best_rows[k])
    ref = study.reference_max_torque
    ax.set_title(f"{study.name}: best design {k + 1}, {design_label(design)}"
                 + (f"\npeak {peak:.2f} N m; reference {ref:g} N m" if ref else ""))
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo - 0.08 * (hi - lo), hi + 0.18 * (hi - lo))
    return fig


def _with_series(ctx):
    return [s for s in ctx.results.studies if s.has_series]


def torque_compare(ctx):
    """The best design of every study, one panel each, on shared axes (paper Fig. 8a-d)."""
    studies = _with_series(ctx)
    if not studies:
        raise LayoutError("no study has stored torque series")
    ncol = 1 if len(studies) == 1 else 2
    nrow = math.ceil(len(studies) / ncol)
    fig = style.figure(6.4 * ncol, 3.6 * nrow + 1.2)
    gs = fig.add_gridspec(nrow + 1, ncol, height_ratios=[3.6] * nrow + [0.5])
    axes = []
    for n, study in enumerate(studies):
        share = axes[0] if axes else None
        ax = fig.add_subplot(gs[n // ncol, n % ncol], sharex=share, sharey=share)
        axes.append(ax)
        peak = _torque_axes(ax, ctx, study, 0, show_legend=False)
        ref = study.reference_max_torque
        d = ctx.design(study, study.best_rows[0])
        ax.set_title(f"{study.name}: s = {style.fmt_offsets(d.offsets)}, {d.mode}\n"
                     f"peak {peak:.2f} N m" + (f" (reference {ref:g} N m)" if ref else ""),
                     fontsize=11)
    for n, ax in enumerate(axes):
        if n < len(studies) - ncol:
            ax.set_xlabel("")
            ax.tick_params(labelbottom=False)
        if n % ncol:
            ax.set_ylabel("")
            ax.tick_params(labelleft=False)
    lo, hi = axes[0].get_ylim()
    axes[0].set_ylim(lo, hi + 0.25 * (hi - lo))
    handles = [Line2D([], [], color=style.LEG_COLOURS[i], lw=1.8, label=f"motor {i + 1}")
               for i in range(3)]
    handles.append(Line2D([], [], marker="*", ms=14, mfc="#bbbbbb", mec="black", ls="",
                          label=r"peak $|\tau|$ of the design"))
    _legend_row(fig, gs[nrow, :], handles, ncol=4)
    fig.suptitle("Motor torques of each study's best design along the trajectory")
    return fig


def torque_envelope(ctx):
    """max_i |tau_i(t)| of each study's best design on one axes."""
    studies = _with_series(ctx)
    if not studies:
        raise LayoutError("no study has stored torque series")
    fig = style.figure(8.0, 4.8)
    ax = fig.add_subplot()
    for study in studies:
        t, tau = study.torque_series(0)
        env = np.max(np.abs(tau), axis=1)
        colour = style.study_colour(study.order)
        peak = float(study.data("peak_torque")[study.best_rows[0]])
        ax.plot(t, env, color=colour, lw=1.9, label=f"{study.name} (peak {peak:.2f} N m)")
        s = int(np.nanargmax(env))
        ax.plot(t[s], env[s], "*", ms=13, mfc=colour, mec="black", mew=0.8)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"$\max_i\,|\tau_i|$ [N m]")
    ax.set_ylim(0.0, 1.35 * ax.get_ylim()[1])
    ax.grid(True)
    ax.legend(loc="upper center", ncol=2, fontsize=9.5)
    ax.set_title("Largest motor torque over time, best design of each study")
    return fig


def peaks_bar(ctx):
    """Peak torque of each study's best design, beside the reference where one is given; the
    change relative to the first study is printed over each bar."""
    studies = ctx.results.studies
    fig = style.figure(8.0, 4.8)
    ax = fig.add_subplot()
    x = np.arange(len(studies))
    has_ref = any(s.reference_max_torque for s in studies)
    w = 0.38 if has_ref else 0.6
    peaks = [float(s.data("peak_torque")[s.best_index]) if s.best_index >= 0 else None
             for s in studies]
    refs = [s.reference_max_torque for s in studies]

    def label(values, i):
        v, first = values[i], values[0]
        text = f"{v:.2f}" if v < 100 else f"{v:.0f}"
        if i > 0 and first:
            text += f"\n{100.0 * (v / first - 1.0):+.0f}%"
        return text

    for i, s in enumerate(studies):
        colour = style.study_colour(s.order)
        xc = x[i] - (w / 2 if has_ref else 0.0)
        if peaks[i] is not None:
            ax.bar(xc, peaks[i], w, color=colour, ec="black", lw=0.8)
            ax.annotate(label(peaks, i), (xc, peaks[i]), xytext=(0, 3),
                        textcoords="offset points", ha="center", va="bottom", fontsize=9.5)
        else:
            ax.annotate("none\nfeasible", (xc, 0), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=9.5)
        if refs[i]:
            ax.bar(x[i] + w / 2, refs[i], w, color="white", ec=colour, hatch="///", lw=1.2)
            ax.annotate(label(refs, i), (x[i] + w / 2, refs[i]), xytext=(0, 3),
                        textcoords="offset points", ha="center", va="bottom", fontsize=9.5,
                        color="#444444")
    ax.set_xticks(x, [s.name for s in studies])
    ax.set_ylabel("peak motor torque [N m]")
    ax.margins(y=0.18)
    ax.set_ylim(bottom=0.0)
    ax.grid(True, axis="y")
    ax.set_axisbelow(True)
    handles = [Patch(fc="#888888", ec="black", label="this run: best feasible design")]
    if has_ref:
        handles.append(Patch(fc="white", ec="#444444", hatch="///",
                             label="reference_max_torque (e.g. the paper)"))
    ax.legend(handles=handles, loc="upper right", fontsize=9.5)
    ax.set_title("Peak motor torque of each study's best design (% against the first study)")
    return fig


# -- the best designs drawn (Fig. 9) --------------------------------------------------------

def best_designs(ctx, studies=None):
    """The best design of each study drawn with its rails and chosen offsets, legs at the
    trajectory's start (solid) and end (faded)."""
    studies = [s for s in (studies or ctx.results.studies) if s.best_rows]
    if not studies:
        raise LayoutError("no study has a feasible design")
    designs = [ctx.design(s, s.best_rows[0]) for s in studies]
    widths = link_widths(ctx.results.job)
    pts = [ctx.geometry.rail_ends().reshape(-1, 2)]
    for d in designs:
        p = ctx.path(d)
        for pose in (p[0], p[-1]):
            A, M, B, _ = d.legs(pose)
            pts += [A, B, M[np.isfinite(M[:, 0])]]
    x0, x1, y0, y1 = _extent(pts, pad=0.25)
    ncol = 1 if len(studies) == 1 else 2
    nrow = math.ceil(len(studies) / ncol)
    fig = style.figure(5.6 * ncol, 5.2 * nrow + 1.2)
    gs = fig.add_gridspec(nrow + 1, ncol, height_ratios=[5.2] * nrow + [1.0])
    for n, (study, d) in enumerate(zip(studies, designs)):
        ax = fig.add_subplot(gs[n // ncol, n % ncol])
        p = ctx.path(d)
        _draw_rails(ax, ctx.geometry, d)
        _draw_machine(ax, d, p[-1], ghost=True)
        if widths is not None:
            _draw_widths(ax, d, p[0], widths)
        _draw_machine(ax, d, p[0])
        _draw_path(ax, p)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, zorder=-1)
        peak = float(study.data("peak_torque")[study.best_rows[0]])
        ax.set_title(f"{study.name}\ns = {style.fmt_offsets(d.offsets)}, {d.mode}, "
                     f"{peak:.2f} N m", fontsize=11)
    handles = _machine_handles() + [Line2D([], [], color=style.LEG_COLOURS[0], lw=3, alpha=0.35,
                                           label="faded: pose at the trajectory end")]
    if widths is not None:
        handles.append(Patch(fc=style.LEG_COLOURS[0], alpha=0.28,
                             label="shaded: body widths"))
    _legend_row(fig, gs[nrow, :], handles, ncol=3 if ncol > 1 else 2)
    fig.suptitle("Best design of each study (legs at the trajectory start)")
    return fig


# -- offset heat maps -----------------------------------------------------------------------

def _edges(values):
    v = np.asarray(values, float)
    if len(v) == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def _ticks(values, wide):
    """Tick positions on grid values: all of them when few, else every other or fewer."""
    limit = 12 if wide else 6
    step = max(1, math.ceil(len(values) / limit))
    return values[::step]


def _grid_view(study):
    """Per-design arrays reshaped to the study's axes, the best row's multi-index and the
    axes that vary besides the offsets."""
    shape, names = study.shape, study.axis_names
    rows = study.best_rows
    anchor = study.best_index
    if anchor < 0:
        peak = study.data("peak_torque")
        anchor = int(np.nanargmin(peak)) if np.isfinite(peak).any() else 0
    at = np.unravel_index(anchor, shape)
    others = [(n, study.axis(n)[at[i]]) for i, n in enumerate(names)
              if shape[i] > 1 and not n.startswith("offset_")]
    return shape, names, at, others, rows


def _fixed_note(others, study):
    if not others:
        return ""
    parts = []
    for name, value in others:
        unit = "" if name == "trajectory" else " m"
        parts.append(f"{name} = {value:g}{unit}")
    which = "the best design's" if study.best_index >= 0 else "the lowest-torque design's"
    return f"other axes at {which} values: " + ", ".join(parts)


def _status_handles(status_names, present):
    return [Patch(fc=style.STATUS_STYLE[c][0], ec="#555555",
                  label=f"{style.STATUS_STYLE[c][1]}: {status_names[c]}")
            for c in sorted(present) if c in style.STATUS_STYLE]


# Quantities a heat map can show: dataset, label, colour map, scale to the label's unit.
HEATMAP_QUANTITIES = {
    "peak_torque": ("peak motor torque [N m]", style.TORQUE_CMAP, 1.0),
    "min_clearance": ("smallest body clearance along the motion [mm]", "cividis", 1e3),
    "max_position_error": ("worst platform position error from the motors' resolution [mm]", "magma_r", 1e3),
}


def heatmap(ctx, study, axes=None, quantity="peak_torque"):
    """Peak torque (or another per-design quantity of HEATMAP_QUANTITIES: a buildable study's
    clearance or accuracy) over two offset axes (x, y), one panel per value of the third active
    offset axis; infeasible cells in grey with their status letter. A study with one active
    axis gets a line plot of the peak torque instead."""
    active = study.active
    if quantity not in HEATMAP_QUANTITIES:
        raise LayoutError(f"no heat map of '{quantity}': one of {', '.join(HEATMAP_QUANTITIES)}")
    if quantity != "peak_torque" and not study.has_data(quantity):
        raise LayoutError(f"study '{study.name}' has no '{quantity}' (not a buildable study)")
    label, cmap, scale = HEATMAP_QUANTITIES[quantity]
    if axes is None:
        axes = active[:2]
    if len(active) == 1 and quantity == "peak_torque":
        return offset_profile(ctx, study)
    if len(active) == 1:
        raise LayoutError(f"study '{study.name}': a map of '{quantity}' needs two active axes")
    if len(axes) != 2 or any(a not in active for a in axes) or axes[0] == axes[1]:
        raise LayoutError(f"study '{study.name}': expected two distinct active axes among "
                          f"{active}, got {axes}")
    shape, names, at, others, rows = _grid_view(study)
    slice_axes = [a for a in active if a not in axes]
    sa = slice_axes[0] if slice_axes else None
    ix, iy = names.index(f"offset_{axes[0]}"), names.index(f"offset_{axes[1]}")
    isl = names.index(f"offset_{sa}") if sa else None
    vx, vy = study.axis(f"offset_{axes[0]}"), study.axis(f"offset_{axes[1]}")
    ox, oy = np.argsort(vx), np.argsort(vy)
    vs = study.axis(f"offset_{sa}") if sa else np.array([np.nan])
    os_ = np.argsort(vs) if sa else np.array([0])

    peak = (scale * study.data(quantity)).reshape(shape)
    status = study.data("status").reshape(shape)
    feasible_all = study.data("status") == 0
    vals = scale * study.data(quantity)[feasible_all]
    vals = vals[np.isfinite(vals)]
    vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
    if vmax - vmin < 1e-9:
        vmin, vmax = vmin - 0.5, vmax + 0.5

    def take(arr, s_index):
        idx = list(at)
        idx[ix], idx[iy] = slice(None), slice(None)
        if isl is not None:
            idx[isl] = s_index
        sub = arr[tuple(idx)]
        if ix > iy:
            sub = sub.T
        return sub[np.ix_(ox, oy)].T                   # [y][x], both ascending

    best_at = {}
    for n, r in enumerate(rows):
        m = np.unravel_index(r, shape)
        if all(m[i] == at[i] for i in range(len(shape)) if i not in (ix, iy, isl)):
            best_at[n] = m

    nslice = len(vs)
    ncol = min(nslice, 4)
    nrow = math.ceil(nslice / ncol)
    panel = 3.4 if nslice > 1 else 5.6
    fig = style.figure(panel * ncol + 1.6, panel * nrow + 1.8)
    gs = fig.add_gridspec(nrow + 1, ncol, height_ratios=[panel] * nrow + [0.9])
    xe, ye = _edges(vx[ox]), _edges(vy[oy])
    codes = max(style.STATUS_STYLE)
    status_cmap = ListedColormap([style.STATUS_STYLE[c][0] for c in range(1, codes + 1)])
    status_norm = BoundaryNorm(np.arange(0.5, codes + 1.5), codes)
    present = set()
    mappable = None
    panel_axes = []
    label_cells = len(vx) <= 16 and len(vy) <= 16
    for n, s_index in enumerate(os_):
        ax = fig.add_subplot(gs[n // ncol, n % ncol])
        panel_axes.append(ax)
        P, S = take(peak, s_index), take(status, s_index)
        feas = S == 0
        mappable = ax.pcolormesh(xe, ye, np.ma.masked_where(~feas, P), cmap=cmap,
                                 vmin=vmin, vmax=vmax, shading="flat")
        bad = np.ma.masked_where(feas, S.astype(float))
        ax.pcolormesh(xe, ye, bad, cmap=status_cmap, norm=status_norm, shading="flat",
                      edgecolors="white", linewidth=0.4)
        present |= set(int(c) for c in np.unique(S[~feas]))
        if label_cells:
            for yi in range(S.shape[0]):
                for xi in range(S.shape[1]):
                    c = int(S[yi, xi])
                    if c in style.STATUS_STYLE:
                        ax.text(vx[ox][xi], vy[oy][yi], style.STATUS_STYLE[c][1], ha="center",
                                va="center", fontsize=8 if len(vx) > 8 else 10,
                                color=style.STATUS_STYLE[c][2])
        for b, m in best_at.items():
            if isl is not None and m[isl] != s_index:
                continue
            px, py = study.axis(f"offset_{axes[0]}")[m[ix]], study.axis(f"offset_{axes[1]}")[m[iy]]
            if b == 0:
                ax.plot(px, py, "*", ms=17, mfc="#ff3030", mec="white", mew=1.2, zorder=5)
            else:
                ax.plot(px, py, "o", ms=11, mfc="white", mec="black", mew=0.8, zorder=5)
                ax.text(px, py, str(b + 1), ha="center", va="center", fontsize=8, zorder=6)
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xticks(_ticks(vx[ox], nslice == 1))
        ax.set_yticks(_ticks(vy[oy], nslice == 1))
        if n + ncol >= nslice:
            ax.set_xlabel(f"offset $s_{axes[0]}$ [m]")
        else:
            ax.tick_params(labelbottom=False)
        if n % ncol == 0:
            ax.set_ylabel(f"offset $s_{axes[1]}$ [m]")
        else:
            ax.tick_params(labelleft=False)
        if sa:
            ax.set_title(f"$s_{sa}$ = {vs[s_index]:+.2f} m")
    for n in range(nslice, nrow * ncol):
        fig.add_subplot(gs[n // ncol, n % ncol]).axis("off")
    cb = fig.colorbar(mappable, ax=panel_axes, shrink=0.9 if nrow > 1 else 1.0, aspect=30)
    cb.set_label(f"{label} (feasible designs)" if vals.size else f"{label} (no feasible design)")
    handles = [Line2D([], [], marker="*", ms=15, mfc="#ff3030", mec="white", ls="",
                      label="best design")] if rows else []
    if len(rows) > 1:
        handles.append(Line2D([], [], marker="o", ms=10, mfc="white", mec="black", ls="",
                              label="stored best 2" + (f"..{len(rows)}" if len(rows) > 2
                                                         else "")))
    handles += _status_handles(ctx.results.status_names, present)
    _legend_row(fig, gs[nrow, :], handles, ncol=min(len(handles), 4),
                title="grey cells: infeasible, by status (outside the colour scale)")
    sub = _fixed_note(others, study)
    title = label.split(" [")[0]
    fig.suptitle(f"{study.name}: {title} over offsets $s_{axes[0]}$, $s_{axes[1]}$"
                 + (f", one panel per $s_{sa}$" if sa else "") + (f"\n{sub}" if sub else ""))
    return fig


def offset_profile(ctx, study):
    """Peak torque against the one active offset (the heat map of a one-axis study)."""
    (a,) = study.active
    shape, names, at, others, rows = _grid_view(study)
    i = names.index(f"offset_{a}")
    v = study.axis(f"offset_{a}")
    order = np.argsort(v)
    idx = list(at)
    idx[i] = slice(None)
    peak = study.data("peak_torque").reshape(shape)[tuple(idx)][order]
    motor = study.data("peak_torque_motor").reshape(shape + (3,))[tuple(idx)][order]
    status = study.data("status").reshape(shape)[tuple(idx)][order]
    v = v[order]
    fig = style.figure(8.0, 5.0)
    ax = fig.add_subplot()
    colour = style.study_colour(study.order)
    for m in range(3):
        ax.plot(v, motor[:, m], color=style.LEG_COLOURS[m], lw=1.2, marker=".", alpha=0.8,
                label=f"max $|\\tau_{m + 1}|$")
    feas = status == 0
    ax.plot(v, np.where(feas, peak, np.nan), color=colour, lw=2.4, marker="o", ms=6,
            label="peak torque (feasible)")
    present = set(int(c) for c in status[~feas])
    lo = np.nanmin(np.r_[peak[np.isfinite(peak)], motor[np.isfinite(motor)], 0.0])
    for x, c, p in zip(v, status, peak):
        if c != 0:
            y = p if np.isfinite(p) else lo
            ax.plot(x, y, "s", ms=11, mfc=style.STATUS_STYLE[int(c)][0], mec="#555555")
            ax.text(x, y, style.STATUS_STYLE[int(c)][1], ha="center", va="center", fontsize=7,
                    color=style.STATUS_STYLE[int(c)][2])
    if study.best_index >= 0:
        b = study.best_index
        ax.plot(study.data("offsets")[b][a - 1], study.data("peak_torque")[b], "*", ms=18,
                mfc="#ff3030", mec="white", mew=1.2, zorder=5, ls="", label="best design")
    handles, _ = ax.get_legend_handles_labels()
    handles += _status_handles(ctx.results.status_names, present)
    ax.legend(handles=handles, fontsize=9.5, loc="best")
    ax.set_xlabel(f"offset $s_{a}$ [m]")
    ax.set_ylabel("peak motor torque [N m]")
    ax.grid(True)
    sub = _fixed_note(others, study)
    ax.set_title(f"{study.name}: peak torque against offset $s_{a}$" + (f"\n{sub}" if sub else ""))
    return fig


# -- trade-offs -----------------------------------------------------------------------------

def non_dominated(cost, benefit):
    """Mask of the points no other point beats: lower-or-equal cost and higher-or-equal
    benefit, one of them strictly."""
    cost, benefit = np.asarray(cost, float), np.asarray(benefit, float)
    keep = np.zeros(len(cost), bool)
    ok = np.isfinite(cost) & np.isfinite(benefit)
    idx = np.flatnonzero(ok)
    order = idx[np.lexsort((-benefit[idx], cost[idx]))]
    best = -np.inf
    for i in order:
        if benefit[i] > best:
            keep[i] = True
            best = benefit[i]
    return keep


def _names(names):
    return ", ".join(names)


def tradeoff_metrics(ctx, phi=None):
    """{study name: (workspace.Areas, (singularity-free area, error bound) or None)} for the
    trade-off figure: workspace areas at orientation `phi`, or with phi None at each design's
    trajectory start orientation (where pkmx's exact areas are taken)."""
    start = ctx.start_phis()
    return {s.name: (workspace.workspace_areas(ctx.geometry, s, start, phi),
                     workspace.singularity_free_areas(s))
            for s in ctx.results.studies}


def area_orientation(ctx, phi=None):
    """The orientation of the trade-off's workspace areas, in words."""
    if phi is not None:
        return f"\u03c6 = {phi:g} rad"
    starts = sorted(set(ctx.start_phis()))
    if len(starts) == 1:
        return f"the trajectory start, \u03c6 = {starts[0]:g} rad"
    return "each design's trajectory start orientation"


def tradeoff_note(ctx, phi=None, metrics=None):
    """Where the trade-off's areas come from, by study (plain text, for the figure and the
    report's caption)."""
    metrics = metrics or tradeoff_metrics(ctx, phi)
    by_source = {}
    for name, (areas, _) in metrics.items():
        by_source.setdefault(areas.source, []).append(name)
    parts = [f"for {_names(names)}, {source}" if len(by_source) > 1 else source
             for source, names in by_source.items()]
    note = f"Workspace area at {area_orientation(ctx, phi)}: " + "; ".join(parts) + "."
    free = [name for name, (_, f) in metrics.items() if f is not None]
    if free:
        note += (f" Singularity-free area: {workspace.FREE_AREA_SOURCE}, stored for "
                 f"{_names(free)}"
                 + (" only" if len(free) < len(metrics) else "")
                 + "; bars: the error bound on the non-dominated designs.")
    return note


def tradeoff(ctx, phi=None):
    """Peak torque against workspace area and against the smallest Type II margin along the
    trajectory, and, where some study stores it, against the singularity-free area; every
    design of every study; non-dominated feasible designs of each study ringed and joined.
    Areas at orientation `phi`, or with phi None at each design's trajectory start orientation:
    there the stored exact areas of studies with `workspace = true` are used."""
    metrics = tradeoff_metrics(ctx, phi)
    with_free = any(f is not None for _, f in metrics.values())
    npanel = 3 if with_free else 2
    # A third panel, and a longer note under the legend, when some study stores the
    # singularity-free area.
    fig = style.figure(18.4, 6.0) if with_free else style.figure(13.0, 5.8)
    gs = fig.add_gridspec(2, npanel, height_ratios=[5.0, 1.0 if with_free else 0.8])
    axes = [fig.add_subplot(gs[0, c]) for c in range(npanel)]
    # The torque axis spans the feasible designs (and infeasible ones near them); infeasible
    # designs far above, typically near a singularity, are drawn on the top edge.
    feasible_peaks = np.concatenate([s.data("peak_torque")[s.data("status") == 0]
                                     for s in ctx.results.studies])
    every_peak = np.concatenate([s.data("peak_torque") for s in ctx.results.studies])
    every_peak = every_peak[np.isfinite(every_peak)]
    basis = feasible_peaks if feasible_peaks.size else every_peak
    if basis.size:
        lo, hi = float(basis.min()), float(basis.max())
        span = max(hi - lo, 0.05 * max(abs(hi), 1e-3))
        near = every_peak[every_peak <= hi + 0.5 * span]
        ylo, yhi = min(lo, near.min()) - 0.06 * span, max(hi, near.max()) + 0.08 * span
    else:
        ylo, yhi = 0.0, 1.0
    clipped = False
    # Studies with many designs first, so that the small ones stay visible on top.
    for layer, study in enumerate(sorted(ctx.results.studies, key=lambda s: -s.count)):
        colour = style.study_colour(study.order)
        peak = study.data("peak_torque")
        feas = study.data("status") == 0
        areas, free = metrics[study.name]
        columns = [(axes[0], areas.values, None),
                   (axes[1], study.data("min_type2_margin"), None)]
        if free is not None:
            columns.append((axes[2], free[0], free[1]))
        z = 2 + 4 * layer
        for ax, metric, error in columns:
            bad = ~feas & np.isfinite(peak) & (peak <= yhi)
            ax.scatter(metric[bad], peak[bad], s=14, marker="x", color="#aaaaaa", lw=0.8,
                       zorder=1)
            high = ~feas & np.isfinite(peak) & (peak > yhi)
            if high.any():
                clipped = True
                ax.scatter(metric[high], np.full(high.sum(), yhi), s=30, marker="^",
                           color="#aaaaaa", clip_on=False, zorder=1)
            ax.scatter(metric[feas], peak[feas], s=16, color=colour, alpha=0.45, lw=0, zorder=z)
            f_idx = np.flatnonzero(non_dominated(np.where(feas, peak, np.nan), metric))
            f_idx = f_idx[np.argsort(metric[f_idx])]
            ax.plot(metric[f_idx], peak[f_idx], color=colour, lw=1.3, zorder=z + 1)
            if error is not None:
                ax.errorbar(metric[f_idx], peak[f_idx], xerr=error[f_idx], fmt="none",
                            ecolor=colour, elinewidth=0.9, capsize=2.5, zorder=z + 1)
            ax.scatter(metric[f_idx], peak[f_idx], s=55, color=colour, ec="black", lw=0.9,
                       zorder=z + 2)
            if study.best_index >= 0:
                b = study.best_index
                ax.plot(metric[b], peak[b], "*", ms=15, mfc=colour, mec="black", mew=0.9,
                        zorder=z + 3)
    kind = "exact " if all(a.exact for a, _ in metrics.values()) else ""
    axes[0].set_xlabel(f"{kind}workspace area at {area_orientation(ctx, phi)} [m\u00b2]")
    axes[1].set_xlabel("smallest Type II margin along the trajectory [\u2013]")
    for ax in axes:
        ax.set_ylabel("peak motor torque [N m]")
        ax.set_ylim(ylo, yhi)
        ax.grid(True)
    axes[0].set_title("Torque against workspace size")
    axes[1].set_title("Torque against distance to Type II singularity")
    if with_free:
        axes[2].set_xlabel("singularity-free area around the trajectory start [m\u00b2]")
        axes[2].set_title("Torque against singularity-free workspace")
    handles = [Line2D([], [], ls="", marker="o", ms=7, mfc=style.study_colour(s.order),
                      mec="none", label=s.name) for s in ctx.results.studies]
    handles += [
        Line2D([], [], ls="-", marker="o", ms=8, color="#666666", mec="black",
               label="non-dominated (feasible)"),
        Line2D([], [], ls="", marker="*", ms=13, mfc="#666666", mec="black", label="best"),
        Line2D([], [], ls="", marker="x", color="#aaaaaa", label="infeasible"),
    ]
    if clipped:
        handles.append(Line2D([], [], ls="", marker="^", color="#aaaaaa",
                              label=f"infeasible, above {yhi:.3g} N m"))
    _legend_row(fig, gs[1, :], handles, ncol=min(len(handles), 8),
                note=tradeoff_note(ctx, phi, metrics))
    fig.suptitle("Trade-offs: lower torque is better, larger area and margin are better")
    return fig
