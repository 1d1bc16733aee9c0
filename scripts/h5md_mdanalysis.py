#!/usr/bin/env python3
"""Open an ssdem snapshot with MDAnalysis's H5MD reader and iterate its frames.

ssdem stores the paper's reduced units (length R, time T; FORMAT.md), which MDAnalysis's
reader does not know: it accepts only physical unit names and refuses any other `unit`
attribute, even with ``convert_units=False``. This script registers the reduced names with
the reader as labels (``R`` for length, ``T`` for time, ``R/T`` for velocity, ``M*R/T^2`` for
force) and reads without unit conversion, which is the only meaningful reading of reduced
units. Everything else is MDAnalysis's own H5MD reading: ``/particles/all/position``,
the box from ``/particles/all/box`` (edges per frame, periodic x and y).

    python scripts/h5md_mdanalysis.py SNAPSHOT.h5 [--expect-frames N]

Prints one line per frame (index, step, time, box, mean z) and exits non-zero when the
frames disagree with the file read directly by h5py.
"""
import argparse
import sys

import h5py
import numpy as np
import MDAnalysis as mda
from MDAnalysis.coordinates.H5MD import H5MDReader

# the reduced unit names of FORMAT.md (R, T, M and combinations); "K*R" is how files
# written before 2026-12-19 named the force unit (K = M/T^2, MODEL.md)
REDUCED = {"time": ["T"], "length": ["R"], "velocity": ["R/T"], "force": ["M*R/T^2", "K*R"]}


def register_reduced_units():
    for kind, names in REDUCED.items():
        for name in names:
            H5MDReader._unit_translation[kind].setdefault(name, name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("snapshot")
    ap.add_argument("--expect-frames", type=int)
    a = ap.parse_args()
    register_reduced_units()
    with h5py.File(a.snapshot, "r") as f:
        n = f["particles/all/radius"].shape[0]
        want = f["particles/all/position/value"][...]
        steps = f["particles/all/position/step"][...]
        times = f["particles/all/position/time"][...]
        edges = f["particles/all/box/edges/value"][...]
    u = mda.Universe.empty(n, trajectory=True)
    u.load_new(a.snapshot, format="H5MD", convert_units=False)
    t = u.trajectory
    bad = []
    if len(t) != len(want):
        bad.append(f"MDAnalysis sees {len(t)} frames, the file holds {len(want)}")
    for ts in t:
        k = ts.frame
        pos = u.atoms.positions
        if not np.allclose(pos, want[k], rtol=1e-6, atol=1e-4):  # MDAnalysis holds float32
            bad.append(f"frame {k}: positions differ")
        if abs(ts.time - times[k]) > 1e-6 * max(1.0, abs(times[k])) or ts.data.get("step", steps[k]) != steps[k]:
            bad.append(f"frame {k}: time {ts.time} step {ts.data.get('step')} against {times[k]} {steps[k]}")
        if not np.allclose(ts.dimensions[:3], edges[k], rtol=1e-6):
            bad.append(f"frame {k}: box {ts.dimensions} against {edges[k]}")
        print(f"frame {k:4d}  step {steps[k]:9d}  time {ts.time:12.3f}  box {ts.dimensions[0]:.3f} {ts.dimensions[1]:.3f} {ts.dimensions[2]:.3f}  mean z {pos[:, 2].mean():.4f}")
    if a.expect_frames is not None and len(t) != a.expect_frames:
        bad.append(f"expected {a.expect_frames} frames, MDAnalysis sees {len(t)}")
    for b in bad:
        print("MISMATCH:", b, file=sys.stderr)
    print(f"{a.snapshot}: MDAnalysis {mda.__version__} read {len(t)} frames of {n} particles" + (" with mismatches" if bad else ", all equal to the file"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
