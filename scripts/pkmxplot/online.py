"""Figures of an online study in a `pkmx optimise` output: the linear axes move during the motion
along the online optimum's axis paths (group `/studies/<name>/online/`, docs/hdf5-layout.md;
only the names listed there are read).

- axis_paths: s_i(t), sdot_i(t), sddot_i(t) and the linear-motor forces F_i(t) with the stroke
  and the study's axis limits marked;
- torque_offline_online: the rotary torques of the offline optimum (constant axes) and of the
  online optimum on one axes;
- snapshots: the manipulator at several instants, with its moving bases (rails over their
  stroke, carriages, legs, platform);
- motion_gif: the same drawing animated over the motion (matplotlib.animation + PillowWriter).

The drawings use the stored crank angles theta and axis positions s: A_i = A0_i + s_i u_i,
M_i = A_i + l1_i u(theta_i); the platform pose comes from forward kinematics (Newton on
|C + R(phi) cb_i - M_i| = l2_i from the trajectory's start, then from the previous sample), so
the platform drawn is the one the motors and axes put there.
"""

import math

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from . import style
from .model import rot


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


class OnlineResult:
    """The online optimum of one study (has_optimum must be 1) and the offline one it started from."""

    def __init__(self, study_group, job, geometry):
        g = study_group["online"]
        a = g.attrs
        self.name = _text(study_group.attrs["name"])
        self.order = int(study_group.attrs["order"])
        self.job = job
        self.geometry = geometry
        self.active = [int(i) for i in np.atleast_1d(a["active"])]  # 1-based
        self.knots = int(a["knots"])
        self.duration = float(a["duration"])
        self.max_axis_speed = float(a["max_axis_speed"])
        self.max_axis_acceleration = float(a["max_axis_acceleration"])
        self.max_axis_force = float(a["max_axis_force"])
        self.carriage_mass = np.asarray(a["carriage_mass"], float)
        self.offline_max_torque = float(a["offline_max_torque"])
        self.max_torque = float(a["max_torque"])
        self.peak_force = float(a["peak_force"])
        self.evaluations = int(a["evaluations"])
        self.has_optimum = int(a["has_optimum"]) == 1
        self.start_reason = _text(a["start_reason"])
        if not self.has_optimum:
            return
        o = g["optimum"]
        self.t = o["time"][()]
        self.s, self.s_dot, self.s_ddot = o["s"][()], o["s_dot"][()], o["s_ddot"][()]
        self.tau, self.force, self.theta = o["tau"][()], o["force"][()], o["theta"][()]
        self.control = o["control"][()]
        d = o["design"]
        self.crank = np.asarray(d["crank_length"][0], float)
        self.coupler = np.asarray(d["coupler_length"][0], float)
        self.cb = geometry.joints(float(d["platform_radius"][0]))
        self.offline_tau = g["offline/tau"][()] if "offline" in g else None
        self.offline_offsets = np.asarray(g["offline/design/offsets"][0], float) if "offline" in g else None
        self._poses = None

    @property
    def change(self):
        return 100.0 * (self.max_torque / self.offline_max_torque - 1.0)

    def bases(self, k):
        return self.geometry.base0_A + self.s[k][:, None] * self.geometry.rail_u

    def elbows(self, k):
        u = np.c_[np.cos(self.theta[k]), np.sin(self.theta[k])]
        return self.bases(k) + self.crank[:, None] * u

    def start_guess(self):
        spec = self.job["study"][self.order]
        names = spec.get("trajectories") or [t["name"] for t in self.job["trajectory"]]
        traj = next(t for t in self.job["trajectory"] if t["name"] == names[0])
        if "start" in traj:
            return np.array(traj["start"], float)
        if "waypoints" in traj:
            return np.array(traj["waypoints"][0], float)
        return np.r_[np.mean(self.elbows(0), axis=0), 0.0]

    def poses(self):
        """Platform poses (x, y, phi) at every sample by forward kinematics (see the module)."""
        if self._poses is None:
            p = self.start_guess()
            out = np.empty((len(self.t), 3))
            for k in range(len(self.t)):
                p = self._fk(k, p)
                out[k] = p
            self._poses = out
        return self._poses

    def _fk(self, k, guess):
        M = self.elbows(k)
        p = np.array(guess, float)
        for _ in range(60):
            r = self.cb @ rot(p[2]).T
            n = p[:2] + r - M
            f = np.sum(n * n, axis=1) - self.coupler ** 2
            if np.max(np.abs(f)) < 1e-14:
                return p
            J = np.c_[2 * n, 2 * np.sum(n * np.c_[-r[:, 1], r[:, 0]], axis=1)]
            p = p - np.linalg.solve(J, f)
        raise ValueError(f"study {self.name!r}: forward kinematics does not converge at t = {self.t[k]:g} s")


def load(h5_path, study):
    """The OnlineResult of `study` in a pkmx optimise output (everything is read at once)."""
    import tomllib

    import h5py

    from .model import BaseGeometry
    with h5py.File(h5_path, "r") as f:
        if _text(f.attrs.get("format", b"")) != "pkmx-optimise":
            raise ValueError(f"{h5_path}: not a pkmx optimise output")
        names = [_text(n) for n in f["studies"].attrs["names"]]
        if study not in names:
            raise ValueError(f"{h5_path}: no study {study!r} (studies: {', '.join(names)})")
        g = f["studies"][study]
        if "online" not in g:
            raise ValueError(f"{h5_path}: study {study!r} is not an online study (no online/ group)")
        job = tomllib.loads(_text(f.attrs["job_text"]))
        r = OnlineResult(g, job, BaseGeometry.from_job(job))
    if not r.has_optimum:
        raise ValueError(f"{h5_path}: study {study!r} has no online optimum ({r.start_reason or 'none feasible'})")
    return r


def _limit_lines(ax, value, label, colour="#c0392b"):
    if np.isfinite(value):
        for v in (value, -value):
            ax.axhline(v, color=colour, ls="--", lw=1.1)
        ax.plot([], [], color=colour, ls="--", lw=1.1, label=label)


def axis_paths(r):
    """s_i, sdot_i, sddot_i and F_i against t, with the stroke and the axis limits marked."""
    fig = style.figure(8.0, 9.6)
    axes = fig.subplots(4, 1, sharex=True)
    half = 0.5 * r.geometry.stroke
    rows = ((r.s, "s [m]", None), (r.s_dot, r"$\dot s$ [m/s]", (r.max_axis_speed, "speed limit")),
            (r.s_ddot, r"$\ddot s$ [m/s$^2$]", (r.max_axis_acceleration, "acceleration limit")),
            (r.force, "F [N]", (r.max_axis_force, "force limit")))
    for ax, (values, label, limit) in zip(axes, rows):
        for i in range(3):
            moving = (i + 1) in r.active
            ax.plot(r.t, values[:, i], color=style.LEG_COLOURS[i], lw=1.8 if moving else 1.0,
                    ls="-" if moving else ":", label=f"axis {i + 1}" + ("" if moving else " (fixed)"))
        if limit is not None:
            _limit_lines(ax, *limit)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    same = bool(np.all(half == half[0]))
    for i in range(1 if same else 3):
        for v in (half[i], -half[i]):
            axes[0].axhline(v, color="#555555" if same else style.LEG_COLOURS[i], ls="--", lw=1.0, alpha=0.8)
    axes[0].plot([], [], color="#555555", ls="--", lw=1.0, label=r"stroke $\pm$stroke/2")
    axes[0].legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 1.32))
    for ax in axes[1:]:
        limits = [(h, lab) for h, lab in zip(*ax.get_legend_handles_labels()) if "limit" in lab]
        if limits:
            ax.legend(*zip(*limits), fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{r.name}: online axis paths ({r.knots} control values, degree 5)", fontsize=12)
    return fig


def torque_offline_online(r):
    """tau_i(t) of the offline optimum (dashed) and the online optimum (solid), peaks starred."""
    fig = style.figure(9.0, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    for i in range(3):
        c = style.LEG_COLOURS[i]
        if r.offline_tau is not None:
            ax.plot(r.t, r.offline_tau[:, i], color=c, ls="--", lw=1.2, alpha=0.8)
        ax.plot(r.t, r.tau[:, i], color=c, lw=1.9)
    for tau, name in ((r.offline_tau, "offline"), (r.tau, "online")):
        if tau is None:
            continue
        k, i = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
        ax.plot(r.t[k], tau[k, i], "*", ms=14, mfc="white" if name == "offline" else style.LEG_COLOURS[i],
                mec="black", zorder=9)
    handles = [Line2D([], [], color=style.LEG_COLOURS[i], lw=1.9, label=f"motor {i + 1}") for i in range(3)]
    handles += [Line2D([], [], color="black", lw=1.9, label="online (axes move)"),
                Line2D([], [], color="black", lw=1.2, ls="--", label="offline (axes parked)"),
                Line2D([], [], ls="", marker="*", ms=11, mfc="#888888", mec="black", label="online peak"),
                Line2D([], [], ls="", marker="*", ms=11, mfc="white", mec="black", label="offline peak")]
    ax.legend(handles=handles, fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    ax.axhline(0.0, color="#999999", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tau_i$ [N m]")
    ax.grid(alpha=0.3)
    ax.set_title(f"{r.name}: peak torque {r.offline_max_torque:.4g} N m offline, {r.max_torque:.4g} N m online "
                 f"({r.change:+.1f} %)")
    return fig


def _carriage(ax, geometry, A, i, colour, alpha=1.0):
    u = geometry.rail_u[i]
    n = np.array([-u[1], u[0]])
    length, width = 0.22, 0.11
    corners = [A + sx * 0.5 * length * u + sy * 0.5 * width * n for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    ax.add_patch(Polygon(corners, closed=True, fc="#eeeeee", ec=colour, lw=1.4, alpha=alpha, zorder=3))


def _rails(ax, geometry):
    ends = geometry.rail_ends()
    for i in range(3):
        ax.plot(ends[i, :, 0], ends[i, :, 1], color=style.RAIL_COLOUR, lw=6, solid_capstyle="butt", zorder=2)
        n = np.array([-geometry.rail_u[i, 1], geometry.rail_u[i, 0]]) * 0.045
        a0 = geometry.base0_A[i]
        ax.plot([a0[0] - n[0], a0[0] + n[0]], [a0[1] - n[1], a0[1] + n[1]], color="black", lw=1.0, zorder=2.5)


def draw_instant(ax, r, k, path=True, ghost=False):
    """The machine at sample k: rails, carriages at A_i(t), legs, platform, the platform path."""
    poses = r.poses()
    A, M = r.bases(k), r.elbows(k)
    pose = poses[k]
    B = pose[:2] + r.cb @ rot(pose[2]).T
    alpha = 0.3 if ghost else 1.0
    z = 4 if ghost else 6
    for i in range(3):
        _carriage(ax, r.geometry, A[i], i, style.LEG_COLOURS[i], alpha)
    tri = np.vstack([B, B[:1]])
    ax.fill(tri[:, 0], tri[:, 1], color=style.PLATFORM_FILL, alpha=alpha, zorder=z, ec="#8a6d00", lw=1.2)
    for i in range(3):
        c = style.LEG_COLOURS[i]
        ax.plot([A[i, 0], M[i, 0]], [A[i, 1], M[i, 1]], color=c, lw=3.2, alpha=alpha, solid_capstyle="round", zorder=z)
        ax.plot([M[i, 0], B[i, 0]], [M[i, 1], B[i, 1]], color=c, lw=2.0, alpha=alpha, solid_capstyle="round", zorder=z)
        ax.plot(*M[i], "o", ms=4.5, mfc="white", mec=c, mew=1.3, alpha=alpha, zorder=z + 1)
        ax.plot(*B[i], "o", ms=4, mfc="white", mec="#8a6d00", mew=1.1, alpha=alpha, zorder=z + 1)
        ax.plot(*A[i], "o", ms=10, mfc=c, mec="black", mew=1.2, alpha=alpha, zorder=z + 2)
    if path:
        ax.plot(poses[:, 0], poses[:, 1], color="#bbbbbb", lw=1.0, zorder=5)
        ax.plot(poses[: k + 1, 0], poses[: k + 1, 1], color=style.TRAJECTORY_COLOUR, lw=1.6, zorder=7)


def _extent(r):
    ends = r.geometry.rail_ends().reshape(-1, 2)
    pts = [ends, r.poses()[:, :2]] + [r.elbows(k) for k in range(0, len(r.t), max(1, len(r.t) // 50))]
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.12 * float(np.max(hi - lo))
    return lo - pad, hi + pad


def _frame_axes(ax, r, lims):
    lo, hi = lims
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    _rails(ax, r.geometry)


def snapshot_samples(r, count):
    return sorted(set(np.linspace(0, len(r.t) - 1, count).round().astype(int)))


def snapshots(r, count=6):
    """The machine at `count` instants evenly spread over the motion, with the moving bases."""
    ks = snapshot_samples(r, count)
    cols = 3
    rows = math.ceil(len(ks) / cols)
    fig = style.figure(12.0, 4.0 * rows + 1.2)
    gs = fig.add_gridspec(rows + 1, cols, height_ratios=[1.0] * rows + [0.16])
    lims = _extent(r)
    for j, k in enumerate(ks):
        ax = fig.add_subplot(gs[j // cols, j % cols])
        _frame_axes(ax, r, lims)
        draw_instant(ax, r, k)
        ax.set_title(f"t = {r.t[k]:.3f} s, s = (" + ", ".join(f"{v:+.3f}" for v in r.s[k]) + ") m", fontsize=9)
    handles = [Line2D([], [], color=style.RAIL_COLOUR, lw=6, label="linear axis over its stroke (tick: s = 0)"),
               Patch(fc="#eeeeee", ec="black", label="carriage with its rotary motor"),
               *[Line2D([], [], color=style.LEG_COLOURS[i], lw=3, label=f"leg {i + 1}") for i in range(3)],
               Patch(fc=style.PLATFORM_FILL, ec="#8a6d00", label="platform"),
               Line2D([], [], color="black", lw=1.6, label="platform path so far")]
    legend = fig.add_subplot(gs[rows, :])
    legend.axis("off")
    legend.legend(handles=handles, loc="center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"{r.name}: the online motion with moving bases (forward kinematics of the stored theta, s)")
    return fig


def motion_gif(r, path, frames=48, dpi=80, size=(5.0, 5.0)):
    """Writes an animated GIF of the online motion (`frames` frames over the whole duration)."""
    fig = style.figure(*size)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    lims = _extent(r)
    ks = snapshot_samples(r, frames)
    fps = max(2, min(25, round(len(ks) / max(r.duration, 1e-9))))

    def update(j):
        ax.clear()
        _frame_axes(ax, r, lims)
        k = ks[j]
        draw_instant(ax, r, k)
        ax.set_title(f"{r.name}: t = {r.t[k]:.3f} s", fontsize=10)
        return []

    anim = FuncAnimation(fig, update, frames=len(ks), blit=False, repeat=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    return path
