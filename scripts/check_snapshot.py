#!/usr/bin/env python3
"""Independent checker for ssdem snapshot files (HDF5, H5MD 1.1 where it fits).

Usage::

    python3 scripts/check_snapshot.py [--timeout SECONDS] FILE.h5 [FILE2.h5 ...]

For each file it prints ``OK FILE (stage=..., N=..., joints=..., broken=...,
events=...)`` or ``FAIL FILE`` followed by one indented line per problem.
Exit status: 0 if every file passes, 1 if any fails, 2 on a usage error.
A file that is not HDF5, is truncated or lacks groups is reported as a
problem, never as a traceback. Each file is checked in a child process, so
a crash or hang of the HDF5 library on a corrupt file (``--timeout``,
default 600 s) is reported as a problem too. Only h5py, numpy and the
standard library are used; nothing is written.

What is checked (see /work/shared/FORMAT.md for the layout):

Layout
  * Every dataset in ``DATASETS`` exists with the given dtype and shape.
    Shapes use symbolic sizes that must agree across datasets: N particles,
    T trajectory frames, B box frames, Nb joints, E break events, S series
    rows (and H analysis bins).
  * Attributes in ``ATTRS`` exist with the given type: /h5md version == [1,1];
    /h5md/creator name == "ssdem", version; /ssdem format_version == 1 and
    stage in STAGES; box dimension == 3 and boundary == periodic, periodic,
    none; /ssdem/state step (int64 >= 0) and time (float64, finite, >= 0);
    /ssdem/walls floats (finite); /ssdem/provenance strings.
  * A ``unit`` attribute with the expected value on every dataset in ``UNITS``
    (those of /ssdem/analysis and /ssdem/milestones where the group exists).
  * /ssdem/config is a scalar string holding a JSON object with the sections
    in CONFIG_SECTIONS, an integer seed, the keys FORMAT.md requires
    (CONFIG_KEYS), and domain.lx/ly equal to the last box edges row.

Invariants
  * All floating-point data finite. species, status, kind and broken take
    only their allowed values; radius, mass and rest_length > 0.
  * Orientation rows have unit norm (to 1e-9); state x, y lie in [0, lx)
    and [0, ly) of the last box frame.
  * grain is -1 except on abrasive spheres (species 1), where it is >= 0;
    tool spheres (species 2) have status 0; status 1 only on silica.
  * Trajectory: T >= 1, steps strictly increasing, the last frame equals
    /ssdem/state/position exactly, and step/time of that frame equal the
    state's step/time. In every frame, statuses in {0,1,2} and x, y wrapped
    into that frame's box. Times (frames, series, events) >= 0 and
    non-decreasing; the status and box frames at the positions' times.
  * Masses M_i = R_i^3 (to 1e-12).
  * Joints: indices < N and i != j; kind 0 joins two silica spheres, kind 1
    two abrasive spheres of one grain and is never broken; broken_step is
    -1 iff intact, else in [0, state step]; anchors lie within the radius
    of their sphere (+1e-9).
  * Break events: as many as broken joints; each names a broken joint with
    the same (i, j) and broken_step; joint ids unique; steps non-decreasing;
    normal_force >= 0.
  * Series: step strictly increasing (and <= state step); detached and
    broken non-decreasing, the last broken <= broken joints and the last
    detached <= N; kinetic >= 0.
  * Provenance: stage equals /ssdem stage; parent_sha256 is "" when parent
    is "", otherwise 64 hex digits.
  * Optional /ssdem/milestones (abrade): kind 0 (N_d), 1 (time) or 2 (N_d
    minus the N_d0 of the abrade start), count milestones at or above their
    count, steps after the start of abrasion,
    at or before the state's step and non-decreasing, statuses in {0,1,2}.
  * /ssdem/analysis (required in an analyze output): h, particle_density and
    broken_density are 1-D of one length, finite and >= 0.
"""

import argparse
import json
import multiprocessing
import re
import sys
from dataclasses import dataclass, field

try:
    import h5py
    import numpy as np
except ImportError as exc:  # pragma: no cover - environment problem
    print(f"check_snapshot.py needs h5py and numpy ({exc})", file=sys.stderr)
    sys.exit(2)

STAGES = ("generate", "sinter", "compact", "abrade", "analyze")
FORMAT_VERSION = 1
UNIT_NORM_TOL = 1e-9
ANCHOR_TOL = 1e-9
FRAME_BYTES = 1 << 26  # read trajectory frames in blocks of about this size

BOX = "/particles/all/box"
POS = "/particles/all/position"
STATE = "/ssdem/state"
JOINTS = "/ssdem/joints"
EVENTS = "/ssdem/events/joint_breaks"
SERIES = "/ssdem/series"
WALLS = "/ssdem/walls"
PROV = "/ssdem/provenance"
CONFIG = "/ssdem/config"
ANALYSIS = "/ssdem/analysis"


def _many(prefix, names, dtype, shape):
    """Table rows for several datasets in one group sharing dtype and shape."""
    return [(f"{prefix}/{name}", dtype, shape) for name in names.split()]


# path -> dtype spec, shape pattern. dtype specs: "i4", "i8", "u1", "u8", "f8"
# (exact kind and size), "int" (any integer), "float" (any float), "num"
# (integer or float). Shape entries: an int, or a size symbol bound on first
# use (so the order of this table decides which dataset defines N).
DATASETS = [
    *_many("/particles/all", "species", "i4", ("N",)),
    *_many("/particles/all", "radius mass", "f8", ("N",)),
    *_many(BOX + "/edges", "step", "i8", ("B",)),
    *_many(BOX + "/edges", "time", "f8", ("B",)),
    *_many(BOX + "/edges", "value", "f8", ("B", 3)),
    *_many(POS, "step", "i8", ("T",)),
    *_many(POS, "time", "f8", ("T",)),
    *_many(POS, "value", "f8", ("T", "N", 3)),
    *_many("/particles/all/status", "step", "i8", ("T",)),
    *_many("/particles/all/status", "time", "f8", ("T",)),
    *_many("/particles/all/status", "value", "u1", ("T", "N")),
    *_many(STATE, "position velocity angular_velocity force torque", "f8", ("N", 3)),
    *_many(STATE, "orientation", "f8", ("N", 4)),
    *_many(STATE, "status", "u1", ("N",)),
    *_many(STATE, "grain", "i8", ("N",)),
    *_many(JOINTS, "pairs", "u8", ("Nb", 2)),
    *_many(JOINTS, "kind broken", "u1", ("Nb",)),
    *_many(JOINTS, "broken_step", "i8", ("Nb",)),
    *_many(JOINTS, "anchor_i anchor_j", "f8", ("Nb", 3)),
    *_many(JOINTS, "rest_length", "f8", ("Nb",)),
    *_many(EVENTS, "step", "i8", ("E",)),
    *_many(EVENTS, "time", "f8", ("E",)),
    *_many(EVENTS, "joint i j", "u8", ("E",)),
    *_many(EVENTS, "x y z normal_force shear_force", "f8", ("E",)),
    *_many(SERIES, "step detached broken", "int", ("S",)),
    *_many(SERIES, "time upper_z force_x force_z kinetic", "float", ("S",)),
]

ANALYSIS_DATASETS = _many(ANALYSIS, "h particle_density broken_density", "num", ("H",))

MILESTONES = "/ssdem/milestones"
MILESTONE_DATASETS = [
    *_many(MILESTONES, "kind", "u1", ("K",)),
    *_many(MILESTONES, "value time upper_z tool_x", "f8", ("K",)),
    *_many(MILESTONES, "step n_detached n_broken", "i8", ("K",)),
    *_many(MILESTONES, "position", "f8", ("K", "N", 3)),
    *_many(MILESTONES, "status", "u1", ("K", "N")),
]

# Datasets too large to load whole: checked block by block.
LAZY = {POS + "/value"}

# (object path, attribute name, kind). All kinds but the lists are scalars
# (a one-element array is accepted too); strings may be str or bytes.
ATTR_KINDS = {
    "str": "a string", "strlist": "a 1-D array of strings", "intlist": "a 1-D integer array",
    "int": "an integer", "i8": "an int64", "f8": "a float64", "float": "a float",
}
ATTRS = [
    ("/h5md", "version", "intlist"),
    ("/h5md/creator", "name", "str"),
    ("/h5md/creator", "version", "str"),
    ("/ssdem", "format_version", "int"),
    ("/ssdem", "stage", "str"),
    (BOX, "dimension", "int"),
    (BOX, "boundary", "strlist"),
    (STATE, "step", "i8"),
    (STATE, "time", "f8"),
    (STATE, "abrade_start_step", "i8"),
    *[(WALLS, name, "float") for name in "upper_z upper_vz upper_mass tool_x tool_vx".split()],
    *[(PROV, name, "str") for name in "stage parent parent_sha256 command version".split()],
]

# dataset -> the unit it carries (FORMAT.md: every dimensional dataset has one); those of the
# optional groups (analysis, milestones) are checked where the group exists
UNITS = {
    **{f"{STATE}/{n}": u for n, u in (("position", "R"), ("velocity", "R/T"), ("angular_velocity", "1/T"),
                                       ("force", "M*R/T^2"), ("torque", "M*R^2/T^2"))},
    "/particles/all/radius": "R", "/particles/all/mass": "M",
    POS + "/value": "R", POS + "/time": "T", BOX + "/edges/value": "R", BOX + "/edges/time": "T",
    "/particles/all/status/time": "T",
    **{f"{JOINTS}/{n}": "R" for n in ("anchor_i", "anchor_j", "rest_length")},
    **{f"{EVENTS}/{n}": u for n, u in (("time", "T"), ("x", "R"), ("y", "R"), ("z", "R"),
                                        ("normal_force", "M*R/T^2"), ("shear_force", "M*R/T^2"))},
    **{f"{SERIES}/{n}": u for n, u in (("time", "T"), ("upper_z", "R"), ("force_x", "M*R/T^2"),
                                        ("force_z", "M*R/T^2"), ("kinetic", "M*R^2/T^2"))},
    **{f"{ANALYSIS}/{n}": u for n, u in (("h", "R"), ("particle_density", "1/R^3"),
                                          ("broken_density", "1/R^3"), ("crack_density", "1/R^3"))},
    **{f"/ssdem/milestones/{n}": u for n, u in (("time", "T"), ("upper_z", "R"), ("tool_x", "R"),
                                                 ("position", "R"))},
}
OPTIONAL_GROUPS = (ANALYSIS, "/ssdem/milestones")
# the unit of a milestone's value for each kind (index): a count, a time, a count
MILESTONE_UNITS = ["1", "T", "1"]
MASS_TOL = 1e-12  # M_i = R_i^3 (MODEL.md); a LAMMPS round trip moves a mass by an ulp or two

CONFIG_SECTIONS = ("domain", "silica", "contact", "joint", "integration", "abrasive", "abrade")
CONFIG_KEYS = (
    "domain.lx", "domain.ly", "silica.thickness", "silica.radius_std", "silica.packing",
    "contact.damping", "contact.adhesion", "joint.yield_force", "integration.dt",
    "abrasive.grains", "abrasive.sphere_diameter", "abrasive.spheres_per_grain",
    "abrade.pressure", "abrade.velocity", "abrade.recirculate",
)

HEX64 = re.compile(r"[0-9a-fA-F]{64}")


# --------------------------------------------------------------------------
# Value conversion helpers
# --------------------------------------------------------------------------

def to_str(value):
    """Return value as str if it is a (byte) string or a 1-element array of one, else None."""
    if isinstance(value, (bytes, np.bytes_)):
        try:
            return bytes(value).decode("utf-8")
        except UnicodeDecodeError:
            return None
    if isinstance(value, str):
        return str(value)
    if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "SUO":
        return to_str(value.reshape(-1)[0])
    return None


def convert_attr(raw, kind):
    """Convert a raw attribute value to a Python value of the given kind, or None."""
    if kind == "str":
        return to_str(raw)
    arr = np.asarray(raw)
    if kind == "strlist":
        if arr.ndim != 1:
            return None
        items = [to_str(x) for x in arr]
        return None if any(x is None for x in items) else items
    if kind == "intlist":
        return arr.tolist() if arr.ndim == 1 and arr.dtype.kind in "iu" else None
    if arr.size != 1 or arr.ndim > 1:
        return None
    dt = arr.dtype
    ok = {
        "int": dt.kind in "iu",
        "i8": dt.kind == "i" and dt.itemsize == 8,
        "f8": dt.kind == "f" and dt.itemsize == 8,
        "float": dt.kind == "f",
    }[kind]
    return arr.reshape(-1)[0].item() if ok else None


def dtype_ok(dt, spec):
    """Whether numpy dtype dt satisfies a DATASETS dtype spec (byte order ignored)."""
    if spec == "int":
        return dt.kind in "iu"
    if spec == "float":
        return dt.kind == "f"
    if spec == "num":
        return dt.kind in "iuf"
    return dt.kind == spec[0] and dt.itemsize == int(spec[1:])


def describe_dtype(spec):
    """Human-readable name of a dtype spec."""
    return {"int": "integer", "float": "float", "num": "numeric"}.get(spec) or np.dtype(spec).name


def short(value, limit=60):
    """repr() of a value (numpy values as Python ones), cut to limit characters."""
    text = repr(value.tolist() if isinstance(value, (np.generic, np.ndarray)) else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def is_number(value):
    """A JSON number (bool excluded)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# --------------------------------------------------------------------------
# Checking context
# --------------------------------------------------------------------------

@dataclass
class Ctx:
    """State shared by the checks of one file: the open file, loaded data, problems."""

    f: object
    problems: list = field(default_factory=list)
    data: dict = field(default_factory=dict)      # dataset path -> ndarray (or h5py.Dataset if LAZY)
    dims: dict = field(default_factory=dict)      # size symbol -> bound size
    attrs: dict = field(default_factory=dict)     # (path, name) -> converted value
    reported: set = field(default_factory=set)    # missing paths already reported
    lx: float = None
    ly: float = None
    n_broken: int = None

    def add(self, msg):
        self.problems.append(msg)

    def get(self, path):
        return self.data.get(path)

    def has(self, *paths):
        return all(p in self.data for p in paths)

    def attr(self, path, name):
        return self.attrs.get((path, name))

    def node(self, path, quiet=False):
        """The HDF5 object at path, or None (reporting the first missing ancestor once)."""
        obj, cur = self.f, ""
        for part in path.strip("/").split("/"):
            if not isinstance(obj, h5py.Group):
                self.once(cur, f"{cur}: is not a group", quiet)
                return None
            cur += "/" + part
            try:
                nxt = obj.get(part)
            except Exception as exc:  # broken link, corrupt header, ...
                self.once(cur, f"{cur}: cannot be read ({exc})", quiet)
                return None
            if nxt is None:
                self.once(cur, f"{cur}: missing", quiet)
                return None
            obj = nxt
        return obj

    def once(self, key, msg, quiet):
        if not quiet and key not in self.reported:
            self.reported.add(key)
            self.add(msg)

    def dataset(self, path, quiet=False):
        obj = self.node(path, quiet)
        if obj is not None and not isinstance(obj, h5py.Dataset):
            self.once(path, f"{path}: is not a dataset", quiet)
            return None
        return obj


def report(ctx, label, mask, what, values=None, index=None, value_name="value"):
    """Add one problem if any entry of a 1-D mask is set: count and first offender.

    values[first] is shown as value_name; index maps mask positions to the
    indices shown (when mask covers a subset).
    """
    hits = np.nonzero(np.asarray(mask).reshape(-1))[0]
    if len(hits) == 0:
        return
    pos = hits[0]
    first = int(index[pos]) if index is not None else int(pos)
    shown = f", {value_name} {short(values[pos])}" if values is not None else ""
    ctx.add(f"{label}: {len(hits)} {what} (first at index {first}{shown})")


# --------------------------------------------------------------------------
# Layout: datasets and attributes
# --------------------------------------------------------------------------

def shape_ok(ctx, path, shape, pattern):
    """Check a shape against a pattern, binding size symbols on first use."""
    expected = "(" + ", ".join(
        f"{p}={ctx.dims[p]}" if isinstance(p, str) and p in ctx.dims else str(p) for p in pattern
    ) + ")"
    if shape is None or len(shape) != len(pattern):
        ctx.add(f"{path}: shape {shape}, expected {expected}")
        return False
    new = {}
    for size, p in zip(shape, pattern):
        want = p if isinstance(p, int) else ctx.dims.get(p, new.get(p))
        if want is None:
            new[p] = size
        elif size != want:
            ctx.add(f"{path}: shape {shape}, expected {expected}")
            return False
    ctx.dims.update(new)
    return True


def load_datasets(ctx, table):
    """Check dtype and shape of each table entry and load the data that passes."""
    for path, spec, pattern in table:
        ds = ctx.dataset(path)
        if ds is None:
            continue
        if not dtype_ok(ds.dtype, spec):
            ctx.add(f"{path}: dtype {ds.dtype}, expected {describe_dtype(spec)}")
            continue
        if not shape_ok(ctx, path, ds.shape, pattern):
            continue
        if path in LAZY:
            if check_finite_blocks(ctx, path, ds):
                ctx.data[path] = ds
            continue
        try:
            arr = np.asarray(ds[()])
        except Exception as exc:
            ctx.add(f"{path}: cannot be read ({exc})")
            continue
        if arr.dtype.kind == "f":
            rows_ok = np.isfinite(arr).all(axis=tuple(range(1, arr.ndim)))
            report(ctx, path, ~rows_ok, "rows with non-finite values")
        ctx.data[path] = arr


def check_finite_blocks(ctx, path, ds):
    """Finiteness of a large dataset, read along its first axis in blocks."""
    n = ds.shape[0]
    row_bytes = max(1, int(np.prod(ds.shape[1:], dtype=np.int64)) * ds.dtype.itemsize)
    block = max(1, FRAME_BYTES // row_bytes)
    bad = 0
    try:
        for start in range(0, n, block):
            bad += int((~np.isfinite(ds[start:start + block])).sum())
    except Exception as exc:
        ctx.add(f"{path}: cannot be read ({exc})")
        return False
    if bad:
        ctx.add(f"{path}: {bad} non-finite values")
    return True


def read_attrs(ctx):
    """Read and type-check every attribute in ATTRS; finite floats are required."""
    for path, name, kind in ATTRS:
        obj = ctx.node(path)
        if obj is None:
            continue
        try:
            if name not in obj.attrs:
                ctx.add(f"{path}: attribute {name} missing")
                continue
            raw = obj.attrs[name]
        except Exception as exc:
            ctx.add(f"{path}: attribute {name} cannot be read ({exc})")
            continue
        value = convert_attr(raw, kind)
        if value is None:
            dtype = getattr(raw, "dtype", type(raw).__name__)
            ctx.add(f"{path}: attribute {name} = {short(raw)} ({dtype}), expected {ATTR_KINDS[kind]}")
            continue
        if kind in ("f8", "float") and not np.isfinite(value):
            ctx.add(f"{path}: attribute {name} = {value} is not finite")
        ctx.attrs[(path, name)] = value


def expect_attr(ctx, path, name, ok, want):
    """Problem if attribute (path, name) was read but fails predicate ok."""
    value = ctx.attr(path, name)
    if value is not None and not ok(value):
        ctx.add(f"{path}: attribute {name} = {short(value)}, expected {want}")


def check_header_attrs(ctx):
    """Fixed values of the H5MD, /ssdem, box and state attributes."""
    expect_attr(ctx, "/h5md", "version", lambda v: v == [1, 1], "[1, 1]")
    expect_attr(ctx, "/h5md/creator", "name", lambda v: v == "ssdem", '"ssdem"')
    expect_attr(ctx, "/ssdem", "format_version", lambda v: v == FORMAT_VERSION, str(FORMAT_VERSION))
    expect_attr(ctx, "/ssdem", "stage", lambda v: v in STAGES, "one of " + ", ".join(STAGES))
    expect_attr(ctx, BOX, "dimension", lambda v: v == 3, "3")
    expect_attr(ctx, BOX, "boundary", lambda v: v == ["periodic", "periodic", "none"],
                '["periodic", "periodic", "none"]')
    expect_attr(ctx, STATE, "step", lambda v: v >= 0, ">= 0")
    expect_attr(ctx, STATE, "time", lambda v: v >= 0, ">= 0")


def check_units(ctx):
    """Each dataset of UNITS carries a string `unit` attribute with its value."""
    for path, want in UNITS.items():
        group = next((g for g in OPTIONAL_GROUPS if path.startswith(g + "/")), None)
        if group is not None and ctx.node(group, quiet=True) is None:
            continue
        ds = ctx.dataset(path, quiet=True)
        if ds is None:
            if group is not None:
                ctx.add(f"{path}: missing")
            continue  # a required dataset: already reported
        try:
            raw = ds.attrs["unit"] if "unit" in ds.attrs else None
        except Exception as exc:
            ctx.add(f"{path}: attribute unit cannot be read ({exc})")
            continue
        if raw is None:
            ctx.add(f"{path}: attribute unit missing, expected {want!r}")
        elif to_str(raw) != want:
            ctx.add(f"{path}: attribute unit = {short(raw)}, expected {want!r}")


# --------------------------------------------------------------------------
# Invariants
# --------------------------------------------------------------------------

def check_increasing(ctx, path, strict):
    """Values of a loaded 1-D dataset (strictly) increasing."""
    arr = ctx.get(path)
    if arr is None or len(arr) < 2:
        return
    diff = np.diff(arr.astype(np.float64) if arr.dtype.kind == "f" else arr.astype(np.int64))
    bad = diff <= 0 if strict else diff < 0
    report(ctx, path, bad, "values not strictly increasing" if strict else "values decreasing",
           index=np.arange(1, len(arr)))


def check_box(ctx):
    """Box frames present and increasing; lx, ly from the last edges row."""
    if ctx.dims.get("B") == 0:
        ctx.add(f"{BOX}/edges: no frames")
    check_increasing(ctx, BOX + "/edges/step", strict=True)
    edges = ctx.get(BOX + "/edges/value")
    if edges is None or len(edges) == 0:
        return
    bad = ~(np.isfinite(edges) & (edges > 0)).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        ctx.add(f"{BOX}/edges/value: frame {k} is {list(map(float, edges[k]))}, expected lx, ly and the z extent finite and > 0 (FORMAT.md)")
    lx, ly = float(edges[-1][0]), float(edges[-1][1])
    if lx > 0 and ly > 0:
        ctx.lx, ctx.ly = lx, ly
    else:
        ctx.add(f"{BOX}/edges/value: last lx, ly = {lx}, {ly}, expected > 0")


def check_particles(ctx):
    """species in {0,1,2}; radius and mass > 0."""
    species = ctx.get("/particles/all/species")
    if species is not None:
        report(ctx, "/particles/all/species", ~np.isin(species, (0, 1, 2)),
               "values not in {0,1,2}", species)
    for name in ("radius", "mass"):
        path = f"/particles/all/{name}"
        arr = ctx.get(path)
        if arr is not None:
            report(ctx, path, ~(arr > 0), "values not > 0", arr)


def check_state(ctx):
    """Orientation norms, status and grain values, species consistency, wrapping."""
    q = ctx.get(STATE + "/orientation")
    if q is not None:
        norm = np.linalg.norm(q, axis=1)
        report(ctx, STATE + "/orientation", ~(np.abs(norm - 1) <= UNIT_NORM_TOL),
               "rows not of unit norm", norm)
    status = ctx.get(STATE + "/status")
    if status is not None:
        report(ctx, STATE + "/status", ~np.isin(status, (0, 1, 2)), "values not in {0,1,2}", status)
    species, grain = ctx.get("/particles/all/species"), ctx.get(STATE + "/grain")
    if species is not None and grain is not None:
        abrasive = species == 1
        report(ctx, STATE + "/grain", abrasive & (grain < 0), "abrasive spheres with grain < 0", grain)
        report(ctx, STATE + "/grain", ~abrasive & (grain != -1),
               "non-abrasive spheres with grain != -1", grain)
    if species is not None and status is not None:
        report(ctx, STATE + "/status", (species == 2) & (status != 0),
               "tool spheres with status != 0", status)
        report(ctx, STATE + "/status", (status == 1) & (species != 0),
               "non-silica spheres with status 1", species, value_name="species")
    pos = ctx.get(STATE + "/position")
    if pos is not None and ctx.lx is not None:
        x, y = pos[:, 0], pos[:, 1]
        report(ctx, STATE + "/position", ~((x >= 0) & (x < ctx.lx)), f"x outside [0, {ctx.lx})", x)
        report(ctx, STATE + "/position", ~((y >= 0) & (y < ctx.ly)), f"y outside [0, {ctx.ly})", y)


def check_trajectory(ctx):
    """Frames present; last frame is the state (position, step, time)."""
    if ctx.dims.get("T") == 0:
        ctx.add(f"{POS}: no frames (T == 0)")
        return
    check_increasing(ctx, POS + "/step", strict=True)
    for name, want in (("step", ctx.attr(STATE, "step")), ("time", ctx.attr(STATE, "time"))):
        arr = ctx.get(f"{POS}/{name}")
        if arr is not None and len(arr) and want is not None and arr[-1] != want:
            ctx.add(f"{POS}/{name}: last = {short(arr[-1])}, state {name} = {want}")
    value, state = ctx.get(POS + "/value"), ctx.get(STATE + "/position")
    if value is None or state is None or value.shape[0] == 0:
        return
    try:
        last = np.asarray(value[value.shape[0] - 1])
    except Exception as exc:
        ctx.add(f"{POS}/value: last frame cannot be read ({exc})")
        return
    report(ctx, f"{POS}/value", ~(last == state).all(axis=1),
           "rows of the last frame differ from /ssdem/state/position")
    steps = ctx.get(POS + "/step")
    # per-frame status and box edges: one row per position frame, at the same steps
    for group in ("/particles/all/status", "/particles/all/box/edges"):
        if not ctx.has(group + "/step"):
            continue
        other = ctx.get(group + "/step")
        if steps is not None and other is not None and (len(other) != len(steps) or (other != steps).any()):
            ctx.add(f"{group}/step: differs from {POS}/step")
    status = ctx.get("/particles/all/status/value") if ctx.has("/particles/all/status/value") else None
    if status is not None and status.shape[0] == value.shape[0] and ctx.has(STATE + "/status"):
        report(ctx, "/particles/all/status/value", status[-1] != ctx.get(STATE + "/status"),
               "the last frame's status differs from /ssdem/state/status")


def check_times(ctx):
    """Times finite, >= 0 and non-decreasing (frames, series, events); the status and box
    frames at the positions' times."""
    for path in (POS + "/time", "/particles/all/status/time", BOX + "/edges/time", SERIES + "/time",
                 EVENTS + "/time"):
        arr = ctx.get(path)
        if arr is None or len(arr) == 0:
            continue
        report(ctx, path, ~(arr >= 0), "times not >= 0", arr)
        check_increasing(ctx, path, strict=False)
    times = ctx.get(POS + "/time")
    for group in ("/particles/all/status", BOX + "/edges"):
        other = ctx.get(group + "/time")
        if times is not None and other is not None and len(other) == len(times) and (other != times).any():
            ctx.add(f"{group}/time: differs from {POS}/time")


def check_frames(ctx):
    """Every frame, not the last only: statuses in {0,1,2}, x and y wrapped into that
    frame's box."""
    status = ctx.get("/particles/all/status/value")
    if status is not None and status.size:
        bad = ~np.isin(status, (0, 1, 2)).all(axis=1)
        report(ctx, "/particles/all/status/value", bad, "frames with statuses not in {0,1,2}",
               index=np.arange(len(status)))
    value, edges = ctx.get(POS + "/value"), ctx.get(BOX + "/edges/value")
    if value is None or edges is None or value.shape[0] != len(edges):
        return
    row_bytes = max(1, int(np.prod(value.shape[1:], dtype=np.int64)) * value.dtype.itemsize)
    block = max(1, FRAME_BYTES // row_bytes)
    bad = []
    try:
        for start in range(0, value.shape[0], block):
            part = np.asarray(value[start:start + block])
            box = edges[start:start + len(part)]
            lx, ly = box[:, 0][:, None], box[:, 1][:, None]
            x, y = part[:, :, 0], part[:, :, 1]
            out = ~((x >= 0) & (x < lx) & (y >= 0) & (y < ly))
            bad.extend(start + k for k in np.nonzero(out.any(axis=1))[0])
    except Exception as exc:
        ctx.add(f"{POS}/value: cannot be read ({exc})")
        return
    if bad:
        ctx.add(f"{POS}/value: {len(bad)} frames with x or y outside their box (first: frame {bad[0]})")


def check_masses(ctx):
    """M_i = R_i^3 (MODEL.md, units)."""
    m, r = ctx.get("/particles/all/mass"), ctx.get("/particles/all/radius")
    if m is not None and r is not None and len(m) == len(r):
        report(ctx, "/particles/all/mass", ~(np.abs(m / r**3 - 1) <= MASS_TOL), "masses not R^3", m)


def check_joints(ctx):
    """Joint indices, kinds, broken flags and steps, anchors, rest lengths."""
    names = "pairs kind broken broken_step anchor_i anchor_j rest_length".split()
    if not ctx.has(*[f"{JOINTS}/{n}" for n in names]):
        return
    pairs, kind, broken, bstep, anc_i, anc_j, rest = (ctx.get(f"{JOINTS}/{n}") for n in names)
    ctx.n_broken = int((broken == 1).sum())
    report(ctx, JOINTS + "/kind", ~np.isin(kind, (0, 1)), "values not in {0,1}", kind)
    report(ctx, JOINTS + "/broken", ~np.isin(broken, (0, 1)), "values not in {0,1}", broken)
    report(ctx, JOINTS + "/kind", (kind == 1) & (broken != 0), "abrasive joints broken")
    report(ctx, JOINTS + "/rest_length", ~(rest > 0), "values not > 0", rest)
    report(ctx, JOINTS + "/broken_step", (broken == 0) & (bstep != -1),
           "intact joints with broken_step != -1", bstep)
    step = ctx.attr(STATE, "step")
    if step is not None:
        report(ctx, JOINTS + "/broken_step", (broken != 0) & ((bstep < 0) | (bstep > step)),
               f"broken joints with broken_step outside [0, {step}]", bstep)
    i, j = pairs[:, 0], pairs[:, 1]
    report(ctx, JOINTS + "/pairs", i == j, "joints with i == j", i)
    n = ctx.dims.get("N")
    if n is None:
        return
    valid = (i < n) & (j < n)
    report(ctx, JOINTS + "/pairs", ~valid, f"joints with an index >= N={n}", pairs)
    idx = np.nonzero(valid)[0]
    vi, vj = i[idx].astype(np.int64), j[idx].astype(np.int64)
    check_joint_kinds(ctx, kind[idx], vi, vj, idx)
    radius = ctx.get("/particles/all/radius")
    if radius is not None:
        for name, anc, sphere in (("anchor_i", anc_i, vi), ("anchor_j", anc_j, vj)):
            norm = np.linalg.norm(anc[idx], axis=1)
            report(ctx, f"{JOINTS}/{name}", ~(norm <= radius[sphere] + ANCHOR_TOL),
                   "anchors farther from the centre than the radius", norm, idx)


def check_joint_kinds(ctx, kind, vi, vj, idx):
    """kind 0 joins two silica spheres; kind 1 two abrasive spheres of one grain."""
    species, grain = ctx.get("/particles/all/species"), ctx.get(STATE + "/grain")
    if species is None:
        return
    si, sj = species[vi], species[vj]
    report(ctx, JOINTS + "/kind", (kind == 0) & ~((si == 0) & (sj == 0)),
           "silica joints (kind 0) not between two silica spheres", index=idx)
    same = (si == 1) & (sj == 1)
    if grain is not None:
        same &= grain[vi] == grain[vj]
    report(ctx, JOINTS + "/kind", (kind == 1) & ~same,
           "abrasive joints (kind 1) not within one abrasive grain", index=idx)


def check_events(ctx):
    """Break events agree with the broken joints."""
    n_events = ctx.dims.get("E")
    if n_events is not None and ctx.n_broken is not None and n_events != ctx.n_broken:
        ctx.add(f"{EVENTS}: {n_events} events but {ctx.n_broken} broken joints")
    check_increasing(ctx, EVENTS + "/step", strict=False)
    force = ctx.get(EVENTS + "/normal_force")
    if force is not None:
        report(ctx, EVENTS + "/normal_force", ~(force >= 0), "values not >= 0", force)
    names = ("joint", "i", "j", "step")
    if not ctx.has(*[f"{EVENTS}/{n}" for n in names]):
        return
    joint, i, j, step = (ctx.get(f"{EVENTS}/{n}") for n in names)
    if len(np.unique(joint)) != len(joint):
        ctx.add(f"{EVENTS}/joint: {len(joint) - len(np.unique(joint))} repeated joint ids")
    if not ctx.has(JOINTS + "/pairs", JOINTS + "/broken", JOINTS + "/broken_step"):
        return
    pairs, broken, bstep = (ctx.get(f"{JOINTS}/{n}") for n in ("pairs", "broken", "broken_step"))
    valid = joint < len(pairs)
    report(ctx, EVENTS + "/joint", ~valid, f"joint ids >= Nb={len(pairs)}", joint)
    idx = np.nonzero(valid)[0]
    jid = joint[idx].astype(np.int64)
    report(ctx, EVENTS, (pairs[jid, 0] != i[idx]) | (pairs[jid, 1] != j[idx]),
           "events whose (i, j) differ from the joint's pair", index=idx)
    report(ctx, EVENTS, broken[jid] != 1, "events on joints not marked broken", index=idx)
    report(ctx, EVENTS, bstep[jid] != step[idx], "events whose step differs from broken_step",
           index=idx)


def check_series(ctx):
    """Series monotonicity and bounds."""
    check_increasing(ctx, SERIES + "/step", strict=True)
    check_increasing(ctx, SERIES + "/detached", strict=False)
    check_increasing(ctx, SERIES + "/broken", strict=False)
    kinetic = ctx.get(SERIES + "/kinetic")
    if kinetic is not None:
        report(ctx, SERIES + "/kinetic", ~(kinetic >= 0), "values not >= 0", kinetic)
    limits = (("step", ctx.attr(STATE, "step"), "state step"),
              ("broken", ctx.n_broken, "broken joints"),
              ("detached", ctx.dims.get("N"), "N"))
    for name, limit, what in limits:
        arr = ctx.get(f"{SERIES}/{name}")
        if arr is not None and len(arr) and limit is not None and arr[-1] > limit:
            ctx.add(f"{SERIES}/{name}: last = {arr[-1]} > {what} = {limit}")


def read_config(ctx):
    """The scene document stored in /ssdem/config, or None."""
    ds = ctx.dataset(CONFIG)
    if ds is None:
        return None
    if ds.shape != () or h5py.check_string_dtype(ds.dtype) is None:
        ctx.add(f"{CONFIG}: shape {ds.shape} dtype {ds.dtype}, expected a scalar string")
        return None
    try:
        text = to_str(ds[()])
        doc = json.loads(text) if text is not None else None
    except Exception as exc:
        ctx.add(f"{CONFIG}: cannot be read or parsed as JSON ({exc})")
        return None
    if not isinstance(doc, dict):
        ctx.add(f"{CONFIG}: not a JSON object")
        return None
    return doc


def check_config(ctx):
    """Config sections, required keys and domain size against the box."""
    doc = read_config(ctx)
    if doc is None:
        return
    seed = doc.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool):
        ctx.add(f"{CONFIG}: seed = {short(seed)}, expected an integer")
    for section in CONFIG_SECTIONS:
        if not isinstance(doc.get(section), dict):
            ctx.add(f"{CONFIG}: section {section} missing or not an object")
    for key in CONFIG_KEYS:
        section, name = key.split(".")
        if isinstance(doc.get(section), dict) and name not in doc[section]:
            ctx.add(f"{CONFIG}: key {key} missing")
    domain = doc.get("domain") if isinstance(doc.get("domain"), dict) else {}
    for name, box in (("lx", ctx.lx), ("ly", ctx.ly)):
        value = domain.get(name)
        if name in domain and not is_number(value):
            ctx.add(f"{CONFIG}: domain.{name} = {short(value)} is not a number")
        elif box is not None and name in domain and float(value) != box:
            ctx.add(f"{CONFIG}: domain.{name} = {value} but box edges give {box}")


STATE_STAGES = ("generate", "sinter", "compact", "abrade")


def check_provenance(ctx):
    """Provenance stage matches; state_stage (the stage whose state the file holds) is the
    file's own stage, or for an analyze output one of the stages that make a state;
    parent_sha256 consistent with parent."""
    stage, prov_stage = ctx.attr("/ssdem", "stage"), ctx.attr(PROV, "stage")
    if stage is not None and prov_stage is not None and stage != prov_stage:
        ctx.add(f"{PROV}: attribute stage = {prov_stage!r} but /ssdem stage = {stage!r}")
    node = ctx.node(PROV, quiet=True)
    if prov_stage is not None and node is not None and "state_stage" in node.attrs:
        # optional: files written before it have none (their state is their own stage's)
        state = convert_attr(node.attrs["state_stage"], "str")
        if prov_stage == "analyze":
            if state not in STATE_STAGES + ("",):
                ctx.add(f"{PROV}: state_stage = {state!r}, expected one of {', '.join(STATE_STAGES)} for an analyze output")
        elif state not in (prov_stage, ""):
            ctx.add(f"{PROV}: state_stage = {state!r}, expected {prov_stage!r} (the file's own stage)")
    parent, sha = ctx.attr(PROV, "parent"), ctx.attr(PROV, "parent_sha256")
    if parent is None or sha is None:
        return
    if parent == "" and sha != "":
        ctx.add(f"{PROV}: parent is empty but parent_sha256 = {sha!r}")
    elif parent != "" and not HEX64.fullmatch(sha):
        ctx.add(f"{PROV}: parent_sha256 = {short(sha)}, expected 64 hex digits")


def check_analysis(ctx):
    """Analysis profiles, required in an analyze output: 1-D, one length, finite (checked on
    load), >= 0."""
    if ctx.node(ANALYSIS, quiet=True) is None:
        if ctx.attr("/ssdem", "stage") == "analyze":
            ctx.add(f"{ANALYSIS}: missing (an analyze output holds its analysis)")
        return
    load_datasets(ctx, ANALYSIS_DATASETS)
    for path, _, _ in ANALYSIS_DATASETS:
        arr = ctx.get(path)
        if arr is not None:
            report(ctx, path, ~(arr >= 0), "values not >= 0", arr)


def check_milestones(ctx):
    """Optional milestones (states kept where the abrasion first reached an N_d, an N_d - N_d0
    or a time): kinds 0, 1 or 2, counts reached, steps within the abrasion, statuses valid."""
    if ctx.node(MILESTONES, quiet=True) is None:
        return
    load_datasets(ctx, MILESTONE_DATASETS)
    kind, value = ctx.get(MILESTONES + "/kind"), ctx.get(MILESTONES + "/value")
    step, nd = ctx.get(MILESTONES + "/step"), ctx.get(MILESTONES + "/n_detached")
    status = ctx.get(MILESTONES + "/status")
    if kind is not None:
        report(ctx, MILESTONES + "/kind", ~np.isin(kind, (0, 1, 2)), "values not in {0,1,2}", kind)
    if kind is not None and value is not None and nd is not None:
        report(ctx, MILESTONES + "/n_detached", (kind == 0) & (nd < value),
               "detached-count milestones below their count", nd)
        state = ctx.node(STATE, quiet=True)
        nd0 = state.attrs.get("abrade_start_detached") if state is not None else None
        if nd0 is not None:
            report(ctx, MILESTONES + "/n_detached", (kind == 2) & (nd - nd0 < value),
                   "abraded-count milestones below their count (N_d - abrade_start_detached)", nd)
        report(ctx, MILESTONES + "/value", ~(value > 0), "values not > 0", value)
    if value is not None:
        # `value` is a count or a time by kind: its unit_by_kind attribute names each kind's unit
        ds = ctx.node(MILESTONES + "/value", quiet=True)
        raw = ds.attrs.get("unit_by_kind") if ds is not None else None
        got = None if raw is None else [u.decode() if isinstance(u, bytes) else str(u) for u in np.ravel(raw)]
        if got != MILESTONE_UNITS:
            ctx.add(f"{MILESTONES}/value: attribute unit_by_kind = {got}, expected {MILESTONE_UNITS}")
    if step is not None:
        last = ctx.attr(STATE, "step")
        start = ctx.attr(STATE, "abrade_start_step")
        if last is not None:
            report(ctx, MILESTONES + "/step", step > last, "steps after the state's step", step)
        if start is not None:
            report(ctx, MILESTONES + "/step", step <= start, "steps not after the start of abrasion", step)
        if len(step) > 1:
            report(ctx, MILESTONES + "/step", np.diff(step) < 0, "steps decreasing", step[1:])
    if status is not None:
        report(ctx, MILESTONES + "/status", ~np.isin(status, (0, 1, 2)).all(axis=1),
               "rows with statuses not in {0,1,2}")


def load_snapshot_datasets(ctx):
    """Layout of every dataset in DATASETS (loads what passes)."""
    load_datasets(ctx, DATASETS)


CHECKS = (
    read_attrs, check_header_attrs, load_snapshot_datasets, check_box,
    check_particles, check_masses, check_state, check_trajectory, check_times, check_frames,
    check_joints, check_events, check_series,
    check_config, check_provenance, check_units, check_analysis, check_milestones,
)


# --------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------

def check_file(path):
    """Run all checks on one file. Returns (problems, summary string)."""
    try:
        f = h5py.File(path, "r")
    except Exception as exc:
        return [f"cannot open as HDF5 ({type(exc).__name__}: {exc})"], ""
    ctx = Ctx(f)
    try:
        with f, np.errstate(all="ignore"):  # overflow in garbage data is reported, not warned
            for check in CHECKS:
                check(ctx)
    except Exception as exc:  # a corrupt file must not produce a traceback
        ctx.add(f"checking stopped: {type(exc).__name__}: {exc}")
    summary = (f"stage={ctx.attr('/ssdem', 'stage')}, N={ctx.dims.get('N')}, "
               f"joints={ctx.dims.get('Nb')}, broken={ctx.n_broken}, events={ctx.dims.get('E')}")
    return ctx.problems, summary


def _check_in_child(path, conn):
    """Child-process body: check one file and send the result back."""
    try:
        try:
            result = check_file(path)
        except Exception as exc:  # check_file catches nearly everything itself
            result = ([f"checker error: {type(exc).__name__}: {exc}"], "")
        conn.send(result)
    finally:
        conn.close()


def check_file_isolated(path, timeout):
    """check_file in a child process, so that a crash or hang of the HDF5
    library on a corrupt file becomes a reported problem. timeout <= 0: none."""
    ctx = multiprocessing.get_context()
    parent_conn, child_conn = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_check_in_child, args=(path, child_conn), daemon=True)
    proc.start()
    child_conn.close()
    result = None
    if parent_conn.poll(timeout if timeout > 0 else None):
        try:
            result = parent_conn.recv()
        except EOFError:  # child died before sending
            pass
    proc.join(1 if result is None else None)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return [f"checking did not finish within {timeout:g} s (HDF5 library hung on this file?)"], ""
    if result is None:
        return [f"checker process died (exit code {proc.exitcode}) reading this file"], ""
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Check the layout and invariants of ssdem snapshot files.")
    parser.add_argument("files", nargs="+", metavar="FILE.h5")
    parser.add_argument("--timeout", type=float, default=600, metavar="SECONDS",
                        help="give up on a file after this long (default 600; 0: no limit)")
    args = parser.parse_args(argv)  # exits 2 on a usage error
    all_ok = True
    for path in args.files:
        problems, summary = check_file_isolated(path, args.timeout)
        if problems:
            all_ok = False
            print(f"FAIL {path}")
            for problem in problems:
                print(f"    {problem}")
        else:
            print(f"OK {path} ({summary})")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
