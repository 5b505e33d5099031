"""Constant-orientation workspace of a design: its boundary for drawing and its area.

Outlines come from the first of `OUTLINE_SOURCES` that has one for the figure's request:
`stored_arcs_outline` draws the exact CGAL boundary that pkmx stores for a study's best
designs (`best/arcs`, at the trajectory's start orientation `arcs_phi`); otherwise
`ring_intersection_outline` computes the boundary here from the ring (annulus) intersection of
paper Eqs. (36)-(39). Areas likewise: the stored exact `workspace_area` where the study has it
and the orientation is the stored one, else the ring intersection integrated here. Each result
carries a `source` sentence that the figures print in their captions.
"""

import math
from dataclasses import dataclass

import numpy as np

CIRCLE_SAMPLES = 2880          # points per circle: 0.125 degree, < 2.2 mm on a 1 m circle
ARC_STEP = 2.0 * math.pi / CIRCLE_SAMPLES   # the same angular step along a stored arc [rad]
AREA_SCANLINES = 1000
ARCS_PHI_TOL = 1e-12           # [rad]: a request's phi is the stored arcs' orientation
LOOP_TOL = 1e-9                # [m]: consecutive stored arcs share an end point
_TOL = 1e-9

EXACT_OUTLINE_SOURCE = "the exact CGAL boundary stored by pkmx (best/arcs)"
RING_OUTLINE_SOURCE = ("the intersection of the legs' reachable rings (paper Eqs. 36-39), computed "
                       "by the plotting script, not the exact CGAL boundary")


@dataclass(frozen=True)
class Outline:
    polylines: list            # list of K x 2 arrays [m], the boundary pieces
    source: str                # how the boundary was obtained, for captions
    exact: bool = False        # the stored exact (CGAL) boundary
    closed: bool = False       # every polyline is a closed loop with the region on its left
    #                            (outer loops counter-clockwise, holes clockwise): fillable


@dataclass(frozen=True)
class OutlineRequest:
    """What a figure asks the outline sources for: `design` (model.Design) at orientation `phi`
    [rad] and, when the figure is for a stored best design, its `study` (layout.Study) and its
    rank `k` in the study's `best/` group (0 = best)."""
    design: object
    phi: float
    study: object = None
    k: int | None = None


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


def arc_points(arc, step=ARC_STEP):
    """One stored arc (cx, cy, r, start, end) sampled from `start` to `end` along its signed
    sweep (counter-clockwise when end > start), at most `step` rad apart, both ends included."""
    cx, cy, r, a0, a1 = (float(v) for v in arc)
    n = max(2, math.ceil(abs(a1 - a0) / step) + 1)
    t = np.linspace(a0, a1, n)
    return np.c_[cx + r * np.cos(t), cy + r * np.sin(t)]


def arc_loops(arcs, step=ARC_STEP):
    """The stored arcs (A x 5, in loop order) sampled and chained into boundary pieces: an arc
    that starts where the previous one ended continues its piece. Returns (pieces, closed):
    closed when every piece ends where it starts."""
    pieces, current = [], None
    for arc in np.asarray(arcs, float).reshape(-1, 5):
        P = arc_points(arc, step)
        if current is not None and np.hypot(*(current[-1][-1] - P[0])) <= LOOP_TOL:
            current.append(P[1:])
        else:
            current = [P]
            pieces.append(current)
    pieces = [np.vstack(p) for p in pieces]
    closed = all(np.hypot(*(p[-1] - p[0])) <= LOOP_TOL for p in pieces)
    return pieces, closed


def stored_arcs_outline(request):
    """The exact workspace boundary pkmx stored for a best design (`best/arcs`), when the request
    is for a stored best design at the stored orientation `arcs_phi` (within ARCS_PHI_TOL)."""
    study, k = request.study, request.k
    if study is None or k is None or not study.has_arcs or not 0 <= k < len(study.best_rows):
        return None
    arcs, phi = study.arcs(k)
    if not abs(float(request.phi) - phi) <= ARCS_PHI_TOL:
        return None
    pieces, closed = arc_loops(arcs)
    return Outline(pieces, EXACT_OUTLINE_SOURCE, exact=True, closed=closed)


def ring_intersection_outline(request):
    """Boundary of the intersection of the legs' annuli: the parts of each bounding circle that
    lie inside every other annulus, sampled at CIRCLE_SAMPLES points per circle."""
    centres, inner, outer = request.design.annuli(request.phi)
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
    return Outline(pieces, RING_OUTLINE_SOURCE)


# The figures take the first source that returns an outline.
OUTLINE_SOURCES = (stored_arcs_outline, ring_intersection_outline)


def outline(design, phi, study=None, k=None):
    """The workspace boundary of `design` at orientation `phi`; pass the `study` and rank `k`
    when the design is the study's stored best design k, so that its stored boundary is used."""
    request = OutlineRequest(design, float(phi), study, k)
    for source in OUTLINE_SOURCES:
        result = source(request)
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
    """Constant-orientation workspace area [m^2] of every row of a study at orientation phi: a
    number, or one value per row."""
    from .model import rot
    offsets = np.asarray(study.data("offsets"), float)
    crank = np.asarray(study.data("crank_length"), float)
    coupler = np.asarray(study.data("coupler_length"), float)
    radius = np.asarray(study.data("platform_radius"), float)
    phis = np.broadcast_to(np.asarray(phi, float), radius.shape)
    base = geometry.base0_A[None] + offsets[:, :, None] * geometry.rail_u[None]
    centres = np.empty_like(base)
    key = np.where(np.isfinite(radius), radius, -1.0)
    for r in np.unique(key):
        for p in np.unique(phis[key == r]):
            rows = (key == r) & (phis == p)
            cb = geometry.joints(r if r >= 0 else np.nan) @ rot(p).T
            centres[rows] = base[rows] - cb[None]
    return annuli_area(centres, np.abs(crank - coupler), crank + coupler)


AREA_SOURCE = ("the constant-orientation ring intersection, integrated by the plotting script "
               "(exact intervals on 1000 scanlines), not the CGAL area")
EXACT_AREA_SOURCE = "the exact CGAL area stored by pkmx (workspace_area)"
FREE_AREA_SOURCE = ("pkmx's grid estimate (singularity_free_area, error bound "
                    "singularity_free_error)")


@dataclass(frozen=True)
class Areas:
    values: np.ndarray         # N, [m^2], one per row of the study
    source: str                # how they were obtained, for captions
    exact: bool                # the stored exact (CGAL) areas


def workspace_areas(geometry, study, start_phis, phi=None):
    """Constant-orientation workspace area [m^2] of every row of a study: at orientation `phi`,
    or with phi None at each row's trajectory start orientation (`start_phis`: per trajectory
    index). The stored exact `workspace_area` (taken at the trajectory start) where the study
    has it and every row's orientation is its start orientation (within ARCS_PHI_TOL), else the
    ring intersection computed here."""
    start = np.asarray(start_phis, float)[np.asarray(study.data("trajectory"), int)]
    target = start if phi is None else np.full(start.shape, float(phi))
    if study.has_data("workspace_area") and np.all(np.abs(target - start) <= ARCS_PHI_TOL):
        return Areas(np.asarray(study.data("workspace_area"), float), EXACT_AREA_SOURCE, True)
    return Areas(ring_intersection_area(geometry, study, target), AREA_SOURCE, False)


def singularity_free_areas(study):
    """(area, error bound) [m^2] per row: the part of the start-orientation workspace connected
    to the trajectory start and free of singularities (pkmx's grid estimate), or None when the
    study does not store it."""
    if not (study.has_data("singularity_free_area") and study.has_data("singularity_free_error")):
        return None
    return (np.asarray(study.data("singularity_free_area"), float),
            np.asarray(study.data("singularity_free_error"), float))
