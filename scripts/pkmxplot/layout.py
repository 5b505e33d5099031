"""Read-only access to a `pkmx explore` HDF5 file, restricted to the names docs/hdf5-layout.md
documents.

Every read goes through `Results`, which refuses names that the layout document does not list:
the plotting code cannot come to depend on an undocumented dataset by accident. The name lists
below are the tables of docs/hdf5-layout.md (format version 1) and the names its `/design` and
"Workspace datasets" paragraphs give; tests/plots/test_report.py runs the report against a file
holding only those names. Names added to the layout after its first version (`/design`, the
workspace datasets, `best/arcs`) are read only when present.
"""

import math
import tomllib

import h5py
import numpy as np

FORMAT = "pkmx-explore"
FORMAT_VERSION = 1

# docs/hdf5-layout.md, "Root /".
ROOT_ATTRS = frozenset({
    "format", "format_version", "pkmx_version", "job_file", "job_text", "job_hash", "shard",
    "units", "status_names", "mode_names", "characteristic_length",
})
# "/design": the job's base design (absent from files written before it was added; the
# geometry then comes from the embedded job text).
DESIGN_GROUP_DATASETS = frozenset({
    "base", "rail", "offset", "stroke", "crank_length", "coupler_length", "platform_joints",
})
DESIGN_GROUP_ATTRS = frozenset({
    "platform_mass", "platform_inertia", "platform_angles_deg", "gravity",
})
# "/trajectories": attribute `names`, one group per trajectory with these datasets.
TRAJECTORY_DATASETS = frozenset({"t", "p", "pdot", "pddot"})
# "/studies": attribute `names`, one group per study with these attributes ...
STUDY_ATTRS = frozenset({
    "name", "order", "count", "index_begin", "index_end", "active", "modes", "trajectories",
    "min_type1_margin", "min_type2_margin", "max_torque", "reference_max_torque", "axes",
    "feasible_count", "best_index", "extra_columns",
})
# `extra_columns` ("Workspace datasets") is missing from files older than those datasets.
OPTIONAL_STUDY_ATTRS = frozenset({"reference_max_torque", "extra_columns"})
# ... these per-design datasets (one row per design point) ...
DESIGN_DATASETS = frozenset({
    "trajectory", "platform_radius", "crank_length", "coupler_length", "offsets", "status",
    "feasible", "fail_sample", "mode", "feasible_modes", "peak_torque", "peak_motor",
    "peak_sample", "peak_torque_motor", "rms_torque", "min_type1_margin", "min_type2_margin",
})
# ... the workspace datasets of studies with `workspace = true` (also one row per design point,
# listed in the study attribute `extra_columns`) ...
WORKSPACE_DATASETS = frozenset({
    "workspace_area", "workspace_area_end", "workspace_components", "workspace_holes",
    "singularity_free_area", "singularity_free_error",
})
# ... the buildable datasets of buildable studies ("Buildable datasets"; also listed in
# `extra_columns`) ...
BUILDABLE_DATASETS = frozenset(
    ["min_clearance", "min_clearance_sample", "min_clearance_body_a", "min_clearance_body_b",
     "min_link_clearance", "min_link_clearance_sample", "min_link_clearance_body_a",
     "min_link_clearance_body_b"]
    + [f"{q}_{i}" for q in ("elbow_min", "elbow_max", "platform_joint_min", "platform_joint_max")
       for i in (1, 2, 3)]
    + ["max_position_error", "max_orientation_error", "min_dexterity", "max_motor_speed",
       "max_motor_acceleration", "footprint_width", "footprint_height", "footprint_area"])
# ... the enumeration axes in subgroup `axes/` (names from the `axes` attribute) ...
AXIS_NAMES = frozenset({
    "trajectory", "platform_radius", "crank_length", "coupler_length",
    "crank_length_1", "crank_length_2", "crank_length_3",
    "coupler_length_1", "coupler_length_2", "coupler_length_3",
    "offset_1", "offset_2", "offset_3",
})
# ... and subgroup `best/`.
BEST_DATASETS = frozenset({
    "index", "tau", "t", "samples", "field_x", "field_y", "field_phi", "det_Jp",
    "type1_margin", "type2_margin", "arcs", "arc_count", "arcs_phi",
})
SERIES_DATASETS = ("tau", "t", "samples")
FIELD_DATASETS = ("field_x", "field_y", "field_phi", "det_Jp", "type1_margin", "type2_margin")
ARC_DATASETS = ("arcs", "arc_count", "arcs_phi")


class LayoutError(Exception):
    """The file is not a pkmx explore output this code can read, or lacks a required name."""


def _text(value):
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray) and value.dtype.kind in "SO":
        return [_text(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_text(v) for v in value]
    return value


class Study:
    """One `/studies/<name>` group: its attributes, per-design datasets (loaded on first use,
    whole) and the `best/` subgroup (fields read slice by slice)."""

    def __init__(self, results, name):
        self._results = results
        self._group = results._file["studies"][name]
        self.name = name
        self._cache = {}

    # -- attributes ------------------------------------------------------------------------
    def attr(self, key, default=None):
        if key not in STUDY_ATTRS:
            raise LayoutError(f"study attribute '{key}' is not in docs/hdf5-layout.md")
        if key not in self._group.attrs:
            if key in OPTIONAL_STUDY_ATTRS:
                return default
            raise LayoutError(f"study '{self.name}' lacks attribute '{key}'")
        return _text(self._group.attrs[key])

    @property
    def order(self):
        return int(self.attr("order"))

    @property
    def count(self):
        return int(self.attr("count"))

    @property
    def active(self):
        """1-based linear axes that move in this study."""
        return [int(a) for a in np.atleast_1d(self.attr("active"))]

    @property
    def best_index(self):
        return int(self.attr("best_index"))

    @property
    def feasible_count(self):
        return int(self.attr("feasible_count"))

    @property
    def reference_max_torque(self):
        value = self.attr("reference_max_torque")
        return None if value is None else float(value)

    def limit(self, key):
        """A feasibility limit: min_type1_margin, min_type2_margin or max_torque (N m)."""
        if key not in ("min_type1_margin", "min_type2_margin", "max_torque"):
            raise KeyError(key)
        return float(self.attr(key))

    # -- per-design datasets and axes ------------------------------------------------------
    @property
    def extra_columns(self):
        """The workspace datasets this study holds (attribute `extra_columns`; empty for
        studies without `workspace = true` and for files older than those datasets)."""
        return [str(c) for c in np.atleast_1d(self.attr("extra_columns", []))]

    def has_data(self, key):
        """Whether the per-design dataset `key` is present: always for the per-design datasets
        of every study, for a workspace dataset when `extra_columns` lists it."""
        if key in WORKSPACE_DATASETS or key in BUILDABLE_DATASETS:
            return key in self.extra_columns and key in self._group
        if key in DESIGN_DATASETS:
            return key in self._group
        raise LayoutError(f"study dataset '{key}' is not in docs/hdf5-layout.md")

    def data(self, key):
        """A per-design dataset, whole (N or N x 3)."""
        if key not in DESIGN_DATASETS and key not in WORKSPACE_DATASETS and key not in BUILDABLE_DATASETS:
            raise LayoutError(f"study dataset '{key}' is not in docs/hdf5-layout.md")
        if key not in self._cache:
            if key not in self._group:
                raise LayoutError(f"study '{self.name}' lacks dataset '{key}'")
            self._cache[key] = self._group[key][()]
        return self._cache[key]

    @property
    def axis_names(self):
        names = [str(a) for a in self.attr("axes")]
        for a in names:
            if a not in AXIS_NAMES:
                raise LayoutError(f"study '{self.name}': axis '{a}' is not in docs/hdf5-layout.md")
        return names

    def axis(self, key):
        if key not in AXIS_NAMES or key not in self.axis_names:
            raise LayoutError(f"study '{self.name}' has no enumeration axis '{key}'")
        return np.atleast_1d(self._group["axes"][key][()])

    @property
    def shape(self):
        """Sizes of the enumeration axes, slowest first; row i is the mixed-radix number over
        them (docs/hdf5-layout.md, "Row order")."""
        shape = tuple(len(self.axis(a)) for a in self.axis_names)
        if math.prod(shape) != self.count:
            raise LayoutError(f"study '{self.name}': axes sizes {shape} do not multiply to "
                              f"count {self.count}")
        return shape

    # -- best/ ------------------------------------------------------------------------------
    def _best(self):
        if "best" not in self._group:
            raise LayoutError(f"study '{self.name}' lacks group 'best'")
        return self._group["best"]

    def has_best(self, key):
        if key not in BEST_DATASETS:
            raise LayoutError(f"best dataset '{key}' is not in docs/hdf5-layout.md")
        return "best" in self._group and key in self._group["best"]

    def best(self, key, selection=()):
        """A `best/` dataset, or the part `selection` (an index tuple) of it."""
        if not self.has_best(key):
            raise LayoutError(f"study '{self.name}' lacks dataset 'best/{key}'")
        return self._best()[key][selection]

    @property
    def best_rows(self):
        """Rows of the stored best designs, best first (may be empty)."""
        return [int(i) for i in np.atleast_1d(self.best("index"))]

    @property
    def has_series(self):
        return all(self.has_best(k) for k in SERIES_DATASETS) and len(self.best_rows) > 0

    @property
    def has_fields(self):
        return all(self.has_best(k) for k in FIELD_DATASETS) and len(self.best_rows) > 0

    def torque_series(self, k):
        """(t [s], tau [N m], S x 3) of stored best design k, without the NaN padding."""
        samples = int(self.best("samples", (k,)))
        return (np.asarray(self.best("t", (k, slice(0, samples)))),
                np.asarray(self.best("tau", (k, slice(0, samples), slice(None)))))

    @property
    def has_arcs(self):
        """Whether the exact workspace boundary of the stored best designs is stored."""
        return all(self.has_best(k) for k in ARC_DATASETS) and len(self.best_rows) > 0

    def arcs(self, k):
        """(arcs, phi) of stored best design k: its exact workspace boundary at orientation phi
        [rad] as an A x 5 array of (cx, cy, r, start, end) [m, m, m, rad, rad], without the NaN
        padding; the sweep end - start is signed (> 0 counter-clockwise)."""
        count = int(self.best("arc_count", (k,)))
        arcs = np.asarray(self.best("arcs", (k, slice(0, count), slice(None))), float)
        return arcs.reshape(count, 5), float(self.best("arcs_phi", (k,)))

    def field_phi(self):
        return np.atleast_1d(self.best("field_phi"))

    def fields(self, k, j):
        """Singularity fields of stored best design k at field_phi[j]: dict of x, y (R), and
        det_Jp, type1_margin, type2_margin (R x R, [y][x], NaN where unreachable)."""
        out = {"x": np.asarray(self.best("field_x")), "y": np.asarray(self.best("field_y"))}
        for key in ("det_Jp", "type1_margin", "type2_margin"):
            out[key] = np.asarray(self.best(key, (k, j)))
        return out


class Results:
    """An open `pkmx explore` output file (context manager)."""

    def __init__(self, path):
        self.path = str(path)
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as error:
            raise LayoutError(f"{self.path}: cannot open as HDF5 ({error})") from error
        try:
            fmt = self.attr("format")
            version = int(self.attr("format_version"))
        except LayoutError:
            self._file.close()
            raise
        if fmt != FORMAT or version != FORMAT_VERSION:
            self._file.close()
            raise LayoutError(f"{self.path}: expected format '{FORMAT}' version {FORMAT_VERSION},"
                              f" got '{fmt}' version {version}")
        self.job = tomllib.loads(self.attr("job_text"))
        self.mode_names = [str(m) for m in self.attr("mode_names")]
        self.status_names = [str(s) for s in self.attr("status_names")]
        self.studies = [Study(self, n) for n in self._names("studies")]
        self.trajectory_names = self._names("trajectories")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._file.close()

    def attr(self, key):
        if key not in ROOT_ATTRS:
            raise LayoutError(f"root attribute '{key}' is not in docs/hdf5-layout.md")
        if key not in self._file.attrs:
            raise LayoutError(f"{self.path}: lacks root attribute '{key}' (not a pkmx explore "
                              "output?)")
        return _text(self._file.attrs[key])

    @property
    def has_design(self):
        return "design" in self._file and isinstance(self._file["design"], h5py.Group)

    def design(self):
        """The group `/design` (the job's base geometry) as a dict of its datasets and
        attributes, or None for a file written before it was added."""
        if not self.has_design:
            return None
        group = self._file["design"]
        out = {}
        for key in DESIGN_GROUP_DATASETS:
            if key not in group:
                raise LayoutError(f"{self.path}: /design lacks dataset '{key}'")
            out[key] = np.asarray(group[key][()], float)
        for key in DESIGN_GROUP_ATTRS:
            if key not in group.attrs:
                raise LayoutError(f"{self.path}: /design lacks attribute '{key}'")
            out[key] = np.asarray(group.attrs[key], float)
        return out

    def _names(self, group):
        if group not in self._file or "names" not in self._file[group].attrs:
            raise LayoutError(f"{self.path}: lacks /{group} or its 'names' attribute")
        return [str(n) for n in _text(np.atleast_1d(self._file[group].attrs["names"]))]

    def study(self, name):
        for s in self.studies:
            if s.name == name:
                return s
        raise LayoutError(f"no study '{name}' (studies: {', '.join(s.name for s in self.studies)})")

    def trajectory(self, index):
        """(t [s], p [S x 3: m, m, rad]) of trajectory `index` (the `trajectory` value)."""
        group = self._file["trajectories"][self.trajectory_names[int(index)]]
        return group["t"][()], group["p"][()]
