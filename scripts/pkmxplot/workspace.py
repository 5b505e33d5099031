"""Constant-orientation workspace of a design: its boundary for drawing and its area.

The HDF5 file does not hold the exact (CGAL) workspace boundary yet, so both are computed here
from the ring (annulus) intersection of paper Eqs. (36)-(39). Each result carries a `source`
sentence that the figures print in their captions. When the layout documents a stored boundary
(an `arcs` dataset), add a function that reads it to `OUTLINE_SOURCES`, ahead of
`ring_intersection_outline`: the figures take the first source that returns an outline.
"""

from dataclasses import dataclass

import numpy as np

CIRCLE_SAMPLES = 2880          # points per circle: 0.125 degree, < 2.2 mm on a 1 m circle
AREA_SCANLINES = 1000
_TOL = 1e-9


@dataclass(frozen=True)
class Outline:
    polylines: list            # list of K x 2 arrays [m], the boundary pieces
    source: str                # how the boundary was obtained, for captions


def _inside_annulus(P, centre, inner, outer, tol=_TOL):
    d = np.hypot(P[:, 0] - centre[0], P[:, 1] - centre[1])
    return (d >= inner - tol) & (d <= outer + tol)


def _runs(flags):
    """Index runs where flags (a closed loop) is True: list of index arrays, wrap-around merged."""
    n = len(flags)
    if flags.all():
        return [np.r_[np.arange(n), 0]]
    if not flags.any():
        return []
    start = int(np.argmin(flags))          # a False position: rotate the loop to start there
    order = np.roll(np.arange(n), -start)
    f = flags[order]
    edges = np.flatnonzero(np.diff(np.r_[0, f.astype(int), 0]))
    return [order[a:b] for a, b in zip(edges[::2], edges[1::2])]


def ring_intersection_outline(design, phi):
    """Boundary of the intersection of the legs' annuli: the parts of each bounding circle that
    lie inside every other annulus, sampled at CIRCLE_SAMPLES points per circle."""
    centres, inner, outer = design.annuli(phi)
    t = np.linspace(0.0, 2.0 * np.pi, CIRCLE_SAMPLES, endpoint=False)
    pieces = []
    for i in range(3):
        for radius in (outer[i], inner[i]):
            if radius <= 0.0:
                continue
            P = centres[i] + radius * np.c_[np.cos(t), np.sin(t)]
            keep = np.ones(len(P), bool)
            for j in range(3):
                if j != i:
                    keep &= _inside_annulus(P, centres[j], inner[j], outer[j])
            pieces += [P[run] for run in _runs(keep) if len(run) > 1]
    return Outline(pieces, "intersection of the legs' reachable rings (paper Eqs. 36-39), "
                           "computed by the plotting script, not the exact CGAL boundary")


OUTLINE_SOURCES = (ring_intersection_outline,)


def outline(design, phi):
    for source in OUTLINE_SOURCES:
        result = source(design, phi)
        if result is not None:
            return result
    raise RuntimeError("no workspace outline source")


def annuli_area(centres, inner, outer, scanlines=AREA_SCANLINES):
    """Area [m^2] of the intersection of three annuli per design, by horizontal scanlines with
    exact x-intervals (midpoint rule in y). centres: D x 3 x 2, inner and outer: D x 3."""
    centres = np.asarray(centres, float)
    inner, outer = np.asarray(inner, float), np.asarray(outer, float)
    lo = np.max(centres[:, :, 1] - outer, axis=1)
    hi = np.min(centres[:, :, 1] + outer, axis=1)
    height = np.maximum(hi - lo, 0.0)
    frac = (np.arange(scanlines) + 0.5) / scanlines
    y = lo[:, None] + height[:, None] * frac[None, :]                 # D x S
    # Per leg, the annulus meets the line y in [cx - wo, cx - wi] and [cx + wi, cx + wo].
    intervals = []
    for i in range(3):
        dy = y - centres[:, i, 1][:, None]
        wo = np.sqrt(np.maximum(outer[:, i, None] ** 2 - dy * dy, 0.0))
        wi = np.sqrt(np.maximum(inner[:, i, None] ** 2 - dy * dy, 0.0))
        cx = centres[:, i, 0][:, None]
        empty = np.abs(dy) > outer[:, i, None]
        left = (np.where(empty, np.inf, cx - wo), np.where(empty, -np.inf, cx - wi))
        right = (np.where(empty, np.inf, cx + wi), np.where(empty, -np.inf, cx + wo))
        intervals.append((left, right))
    length = np.zeros_like(y)
    # The two intervals of one leg do not overlap, so the 8 combinations are disjoint.
    for a in intervals[0]:
        for b in intervals[1]:
            for c in intervals[2]:
                length += np.maximum(np.minimum(np.minimum(a[1], b[1]), c[1])
                                     - np.maximum(np.maximum(a[0], b[0]), c[0]), 0.0)
    return length.sum(axis=1) * height / scanlines


def ring_intersection_area(geometry, study, phi):
    """Constant-orientation workspace area [m^2] of every row of a study at orientation phi."""
    from .model import rot
    offsets = np.asarray(study.data("offsets"), float)
    crank = np.asarray(study.data("crank_length"), float)
    coupler = np.asarray(study.data("coupler_length"), float)
    radius = np.asarray(study.data("platform_radius"), float)
    base = geometry.base0_A[None] + offsets[:, :, None] * geometry.rail_u[None]
    centres = np.empty_like(base)
    for r in np.unique(np.where(np.isfinite(radius), radius, -1.0)):
        rows = (np.where(np.isfinite(radius), radius, -1.0) == r)
        cb = geometry.joints(r if r >= 0 else np.nan) @ rot(phi).T
        centres[rows] = base[rows] - cb[None]
    return annuli_area(centres, np.abs(crank - coupler), crank + coupler)


AREA_SOURCE = ("the constant-orientation ring intersection, integrated by the plotting script "
               "(exact intervals on 1000 scanlines), not the CGAL area")
