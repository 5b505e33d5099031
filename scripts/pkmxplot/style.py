"""One place for colours, fonts, figure sizes and saving, so every figure looks alike."""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402  (after choosing the backend)

DPI = 150

# Leg / motor i: the same colour in every figure (torque curves, drawn legs).
LEG_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c")
# Studies, in job order (torque envelopes, peaks, trade-offs).
STUDY_COLOURS = ("#222222", "#a6761d", "#e6ab02", "#e7298a", "#17becf", "#66a61e", "#7f7f7f",
                 "#1b9e77")
WORKSPACE_FILL = "#d9d9d9"
WORKSPACE_EDGE = "#4d4d4d"
TYPE1_COLOUR = "#d62728"
TYPE2_COLOUR = "#6a3d9a"
RAIL_COLOUR = "#9e9e9e"
PLATFORM_FILL = "#fdf1c7"
TRAJECTORY_COLOUR = "#000000"
TORQUE_CMAP = "viridis"
# Infeasible cells of heat maps, by status code: grey shades and a short label, outside the
# torque colour map so that they never read as high torque.
STATUS_STYLE = {
    1: ("#4d4d4d", "U", "white"),
    2: ("#7a7a7a", "I", "white"),
    3: ("#a8a8a8", "II", "black"),
    4: ("#c8c8c8", "X", "black"),
    5: ("#ececec", "T", "black"),
    # The buildable limits (issue 20; docs/hdf5-layout.md codes 6-14).
    6: ("#8c6d62", "C", "white"),
    7: ("#a1887f", "E", "white"),
    8: ("#b49c93", "J", "black"),
    9: ("#bcaaa4", "S", "black"),
    10: ("#c8b8b2", "A", "black"),
    11: ("#d7ccc8", "P", "black"),
    12: ("#e0d6d2", "O", "black"),
    13: ("#e8e0dd", "D", "black"),
    14: ("#f2ecea", "F", "black"),
}

RC = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "legend.fontsize": 10,
    "figure.titlesize": 13,
    "axes.grid": False,
    "grid.color": "#d0d0d0",
    "grid.linewidth": 0.6,
    "savefig.facecolor": "white",
    "figure.facecolor": "white",
    "svg.fonttype": "none",
    "svg.hashsalt": "pkmx",
    "path.simplify": True,
}
matplotlib.rcParams.update(RC)


def study_colour(order):
    return STUDY_COLOURS[order % len(STUDY_COLOURS)]


def figure(width_in, height_in):
    """A figure of exactly width_in x height_in inches (multiples of 0.2 in give whole pixels at
    150 dpi); saved without bbox trimming, so the PNG size is width_in * dpi x height_in * dpi."""
    return Figure(figsize=(round(width_in, 2), round(height_in, 2)), layout="constrained")


def save(fig, path, dpi=DPI):
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("png", "svg"):
        raise ValueError(f"{path}: expected a .png or .svg file name")
    metadata = {"Software": None} if fmt == "png" else {"Date": None}
    fig.savefig(path, dpi=dpi, format=fmt, metadata=metadata)
    return path


def pixel_size(fig, dpi=DPI):
    w, h = fig.get_size_inches()
    return int(round(w * dpi)), int(round(h * dpi))


def slug(name):
    s = re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").lower()
    return s or "study"


def fmt_offsets(s):
    return "(" + ", ".join(f"{v:+.2f}" for v in s) + ") m"
