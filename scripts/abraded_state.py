#!/usr/bin/env python3
"""Spheres detached before the abrasion, and the damage at equal detachment by the abrasion
(issue 5, item 1d; docs/accuracy.md §6h).

A silica sphere counts as detached when no path of intact joints links it to the upper-wall
layer (MODEL.md). Some spheres of a sintered body never bond, so they count from the start.
Their number grows with the body's volume. The samples of a thickness study are analysed at
one N_d, so a thicker body reaches that N_d with fewer spheres detached by the abrasion
itself.

For each run named on the command line (a directory under the work directory, or a path),
this script reads every abrade.h5 below it that has a compact.h5 beside it: N_d0, the
detached count when the abrasion starts, from the compact.h5, and the time series from the
abrade.h5. It
prints N_d0, the upper wall's speed when the compaction ended (compact.max_steps can end it
before the wall is at rest: MODEL.md's |v_wall| < 1e-5), and the broken joints per R² at the
first series row where the abrasion has detached k spheres (N_d − N_d0 ≥ k), for each k
given. Work directories are scratch, so
only the samples still there are read.

Run: .venv/bin/python scripts/abraded_state.py [--work DIR] [--side L] [-k K,K,...] RUN [RUN ...]
e.g. scripts/abraded_state.py -k 168,229 domain48t30u1 domain48t70u1 domain48t110u1
"""

import argparse
import glob
import math
import os

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sample(compact, abrade):
    """(N_d0, step, detached, broken, v_wall) of one sample: the detached count at the end of
    its compaction, its abrasion's series rows, and the upper wall's speed when the
    compaction ended."""
    with h5py.File(compact, "r") as h:
        s = h["ssdem/series"]
        s0, d0 = int(s["step"][-1]), int(s["detached"][-1])
        vz = float(h["ssdem/walls"].attrs["upper_vz"])
    with h5py.File(abrade, "r") as h:
        s = h["ssdem/series"]
        step, det, br = s["step"][:], s["detached"][:], s["broken"][:]
    keep = step > s0
    return d0, step[keep], det[keep], br[keep], vz


def mean_se(v):
    """'mean ± s.e.' of `v` (the s.e. only from two values on)."""
    if len(v) < 2:
        return f"{v[0]:.4g}" if len(v) else "–"
    return f"{v.mean():.4g} ± {v.std(ddof=1) / math.sqrt(len(v)):.2g}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run directories, under the work directory or as paths (e.g. domain48t70u1)")
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--side", type=float, default=48.0, help="box side lx = ly (R)")
    ap.add_argument("-k", default="", help="spheres detached by the abrasion, comma-separated (e.g. 168,229)")
    a = ap.parse_args()
    area = a.side * a.side
    ks = [int(x) for x in a.k.split(",") if x]
    print("| run | samples | N_d0 (detached before the abrasion) | detached by the abrasion at the end | "
          + " | ".join(f"broken joints per R² at N_d − N_d0 = {k} (n)" for k in ks) + " | upper wall speed at the compaction's end |")
    print("|---|---|---|---|" + "---|" * len(ks) + "---|")
    for run in a.runs:
        got = []
        top = run if os.path.isdir(run) else os.path.join(a.work, run)
        for ab in sorted(glob.glob(os.path.join(top, "**", "abrade.h5"), recursive=True)):
            compact = os.path.join(os.path.dirname(ab), "compact.h5")
            if os.path.exists(compact):
                got.append(sample(compact, ab))
        if not got:
            print(f"| {run} | 0 | – | – |" + " – |" * len(ks) + " – |")
            continue
        d0 = np.array([g[0] for g in got], dtype=float)
        end = np.array([g[2][-1] - g[0] for g in got], dtype=float)
        cells = []
        for k in ks:
            v = []
            for d, _, det, br, _ in got:
                reached = det - d >= k
                if reached.any():
                    v.append(br[np.argmax(reached)] / area)
            v = np.array(v)
            cells.append(f"{mean_se(v)} ({len(v)})")
        vz = np.array([g[4] for g in got])
        print(f"| {run} | {len(got)} | {mean_se(d0)} ({d0.min():.0f}–{d0.max():.0f}) | {mean_se(end)} | " + " | ".join(cells)
              + f" | {mean_se(vz)} ({vz.min():.2g} … {vz.max():.2g}) |")


if __name__ == "__main__":
    main()
