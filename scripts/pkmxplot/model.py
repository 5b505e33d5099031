"""The manipulator's geometry as the plots need it: the job's design (from the file's `/design`
group, or from the embedded job text, jobs/README.md, in files without it) combined with one
design row of a study, leg inverse kinematics for drawing, and the constant-orientation
workspace as an intersection of annuli.

Symbols follow the paper (Santos, Rocha & da Silva, COBEM 2013) and docs/hdf5-layout.md:
A0_i base joint at offset 0, u_i rail direction, s_i offset, A_i = A0_i + s_i u_i,
cb_i platform joint in the platform frame, B_i = C + R(phi) cb_i, M_i elbow,
l1_i crank and l2_i coupler lengths. All lengths in m, angles in rad.
"""

from dataclasses import dataclass

import numpy as np

DEFAULT_ANGLES_DEG = (90.0, 210.0, 330.0)


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def _per_leg(value, default):
    if value is None:
        value = default
    if isinstance(value, (int, float)):
        return np.full(3, float(value))
    return np.array([float(v) for v in value])


@dataclass(frozen=True)
class BaseGeometry:
    """What every row of a job shares: base points, rails, strokes, platform joint layout."""
    base0_A: np.ndarray        # 3 x 2, A0_i [m]
    rail_u: np.ndarray         # 3 x 2, unit u_i
    stroke: np.ndarray         # 3, [m]
    platform_angles: np.ndarray | None   # 3, a_i [rad] for a row's platform_radius
    platform_radius: float | None        # [m], the job's `radius` (job text only)
    platform_joints: np.ndarray | None   # 3 x 2, the base design's cb_i [m] (`/design`, or
    #                                      the job's `joints`)

    @staticmethod
    def from_results(results):
        """From the file's `/design` group where it has one, else from the embedded job text."""
        d = results.design()
        return BaseGeometry.from_job(results.job) if d is None else BaseGeometry.from_design(d)

    @staticmethod
    def from_design(d):
        """From the `/design` group (Results.design()): base points, unit rails, strokes, the
        base design's platform joints (rows with platform_radius NaN) and the angles a study's
        platform_radius uses."""
        return BaseGeometry(np.array(d["base"], float).reshape(3, 2),
                            np.array(d["rail"], float).reshape(3, 2),
                            np.array(d["stroke"], float).reshape(3),
                            np.radians(np.array(d["platform_angles_deg"], float).reshape(3)),
                            None, np.array(d["platform_joints"], float).reshape(3, 2))

    @staticmethod
    def from_job(job):
        d = job["design"]
        base = np.array(d["base"], dtype=float)
        rail = np.array(d["rail"], dtype=float)
        rail /= np.linalg.norm(rail, axis=1)[:, None]
        stroke = _per_leg(d.get("stroke"), 1.0)
        p = d["platform"]
        if "joints" in p:
            return BaseGeometry(base, rail, stroke, None, None, np.array(p["joints"], float))
        angles = np.radians(np.array(p.get("angles_deg", DEFAULT_ANGLES_DEG), float))
        return BaseGeometry(base, rail, stroke, angles, float(p["radius"]), None)

    def joints(self, radius):
        """cb_i for a row's `platform_radius` (NaN: the job's explicit joints)."""
        if radius is None or not np.isfinite(radius):
            if self.platform_joints is not None:
                return self.platform_joints
            radius = self.platform_radius
        return radius * np.c_[np.cos(self.platform_angles), np.sin(self.platform_angles)]

    def rail_ends(self):
        """3 x 2 x 2: the two ends of each linear axis, A0_i -/+ stroke_i / 2 u_i."""
        half = 0.5 * self.stroke[:, None] * self.rail_u
        return np.stack([self.base0_A - half, self.base0_A + half], axis=1)


@dataclass(frozen=True)
class Design:
    """One design row: the geometry with its offsets, lengths and working mode."""
    geometry: BaseGeometry
    offsets: np.ndarray        # 3, s_i [m]
    crank: np.ndarray          # 3, l1_i [m]
    coupler: np.ndarray        # 3, l2_i [m]
    platform_cb: np.ndarray    # 3 x 2, cb_i [m]
    mode: str                  # e.g. "-++"
    trajectory: int

    @staticmethod
    def from_row(geometry, study, row, mode_names):
        return Design(geometry,
                      np.asarray(study.data("offsets")[row], float),
                      np.asarray(study.data("crank_length")[row], float),
                      np.asarray(study.data("coupler_length")[row], float),
                      geometry.joints(float(study.data("platform_radius")[row])),
                      mode_names[int(study.data("mode")[row])],
                      int(study.data("trajectory")[row]))

    @property
    def base_A(self):
        return self.geometry.base0_A + self.offsets[:, None] * self.geometry.rail_u

    def platform_B(self, pose):
        x, y, phi = pose
        return np.array([x, y]) + self.platform_cb @ rot(phi).T

    def legs(self, pose):
        """Leg inverse kinematics at one pose, for drawing: (A, M, B, reachable), 3 x 2 each and
        a bool[3]; M is NaN for a leg out of reach. Crank angle
        theta_i = atan2(B_i - A_i) - sign_i acos((l1^2 + d^2 - l2^2) / (2 l1 d)), sign_i = +1
        for '+' (the z-component of (M_i - A_i) x (B_i - M_i) is positive, jobs/README.md)."""
        A, B = self.base_A, self.platform_B(pose)
        M = np.full((3, 2), np.nan)
        reach = np.zeros(3, bool)
        for i in range(3):
            v = B[i] - A[i]
            d = float(np.hypot(*v))
            l1, l2 = self.crank[i], self.coupler[i]
            if d <= 0.0 or not abs(l1 - l2) <= d <= l1 + l2:
                continue
            sign = 1.0 if self.mode[i] == "+" else -1.0
            c = np.clip((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d), -1.0, 1.0)
            theta = np.arctan2(v[1], v[0]) - sign * np.arccos(c)
            M[i] = A[i] + l1 * np.array([np.cos(theta), np.sin(theta)])
            reach[i] = True
        return A, M, B, reach

    def annuli(self, phi):
        """The constant-orientation workspace is the intersection over legs of annuli in the
        (x, y) plane of C (paper Eqs. 36-39): centres A_i - R(phi) cb_i, radii |l1 - l2| and
        l1 + l2. Returns (centres 3 x 2, inner 3, outer 3)."""
        centres = self.base_A - self.platform_cb @ rot(phi).T
        return centres, np.abs(self.crank - self.coupler), self.crank + self.coupler

    def reachable(self, phi, X, Y):
        """bool array like X: C = (X, Y) reachable by all legs at orientation phi."""
        centres, inner, outer = self.annuli(phi)
        ok = np.ones(np.shape(X), bool)
        for i in range(3):
            d = np.hypot(X - centres[i, 0], Y - centres[i, 1])
            ok &= (d >= inner[i]) & (d <= outer[i])
        return ok
