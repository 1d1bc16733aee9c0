#!/usr/bin/env python3
"""How old are the deepest cracks? (docs/accuracy.md §6f)

For every analysed sample given (an analysis snapshot such as
work/domain64u1/seed1/at_detached_600.h5), finds the attached silica (the spheres joined to
the upper wall's layer by intact silica joints, as `ssdem analyze` does), the cracks (broken silica
joints between two attached spheres) at the midpoint of their spheres, and splits them by
age: broken in the last `--recent` of the abrasion's steps to the state, or before. Prints,
per sample, the crack depth p90 below the mean surface (from the summary beside the file),
the share of young cracks, the 90 % depth of the young and of the old ones, and how the young
cracks deeper than that of the old ones spread (circular standard deviation across the
periodic box, standard deviation in depth: one crack system is wide and shallow); then the
correlation, over the samples, between the p90 and the young cracks' share.

Run: .venv/bin/python scripts/crack_age.py [--recent 0.1] SNAPSHOT.h5...
"""

import argparse
import json
import os

import h5py
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

SILICA, LAYER, REMOVED = 0, 1, 2


def cracks(path):
    """(height above the lowest attached centre, break step) of every crack, the abrasion's
    first step, and the state's step."""
    with h5py.File(path, "r") as f:
        summary = json.loads(f["ssdem/analysis/summary"][()])
        dt = json.loads(f["ssdem/config"][()])["integration"]["dt"]
        at = summary["at"]
        # an analysis snapshot is its input with the analysis added: the analysed state is
        # the final one, or a milestone kept in it (`ssdem analyze --at-detached/--at-time`)
        if at.get("source") == "milestone":
            steps = f["ssdem/milestones/step"][:]
            k = int(np.flatnonzero(steps == at["step"])[0])
            pos = f["ssdem/milestones/position"][k]
            status = f["ssdem/milestones/status"][k]
        elif at["point"] == "final" or at.get("source") == "final_state":
            # the final state itself, in full precision (the trajectory's frames are samples
            # of the run, and its first frame may be long before the end); also the state
            # `--at-*` falls back to when no milestone was kept and no frame follows the mark
            pos = f["ssdem/state/position"][:]
            status = f["ssdem/state/status"][:]
        elif at.get("source") == "frame":
            # the nearest frame at or after the mark (no milestone was kept for it)
            steps = f["particles/all/position/step"][:]
            k = int(np.flatnonzero(steps == at["step"])[0])
            pos = f["particles/all/position/value"][k]
            status = f["particles/all/status/value"][k]
        else:
            raise SystemExit(f"{path}: the analysed state ({at}) is neither the final state, a milestone nor a frame")
        species = f["particles/all/species"][:]
        lx = f["particles/all/box/edges/value"][0][0]
        ly = f["particles/all/box/edges/value"][0][1]
        j = f["ssdem/joints"]
        pairs, broken, kind, step = j["pairs"][:], j["broken"][:], j["kind"][:], j["broken_step"][:]
    # the joints broken by then
    broken = np.where(step <= summary["step"], broken, 0)
    n = len(pos)
    # paths of intact silica joints that avoid the removed spheres, as ssdem's detach.rs
    intact = (broken == 0) & (kind == SILICA) & (status[pairs[:, 0]] != REMOVED) & (status[pairs[:, 1]] != REMOVED)
    g = coo_matrix((np.ones(intact.sum()), (pairs[intact, 0], pairs[intact, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    anchored = np.unique(label[status == LAYER])
    attached = np.isin(label, anchored) & (status != REMOVED)
    silica = attached & (species == SILICA)
    h0 = pos[silica, 2].min()
    sel = (broken != 0) & (kind == SILICA)
    i, m = pairs[sel, 0], pairs[sel, 1]
    crack = attached[i] & attached[m]
    i, m, st = i[crack], m[crack], step[sel][crack]
    d = pos[m] - pos[i]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    h = pos[i, 2] + 0.5 * d[:, 2] - h0
    xy = (pos[i, :2] + 0.5 * d[:, :2]) % [lx, ly]
    return h, xy, (lx, ly), st, summary, dt


def lateral_spread(x, length):
    """Circular standard deviation of the periodic coordinates `x` (period `length`)."""
    a = 2.0 * np.pi * np.asarray(x) / length
    r = np.hypot(np.cos(a).mean(), np.sin(a).mean())
    return length / (2.0 * np.pi) * np.sqrt(-2.0 * np.log(max(r, 1e-300)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--recent", type=float, default=0.1, help="the young cracks' share of the abrasion's steps")
    ap.add_argument("snapshots", nargs="+")
    a = ap.parse_args()
    print(
        f"| sample | cracks | crack depth p90 below h_s | young (last {a.recent:.0%} of the steps) | 90 % depth, young"
        " | 90 % depth, old | young cracks below the old ones' 90 % depth | their spread in x, y (s.d.) and in depth"
        " | crack depth p90 of these cracks (the summary's, recomputed) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    p90s, shares, young_depths = [], [], []
    for path in a.snapshots:
        h, xy, box, st, s, dt = cracks(path)
        start, end = s["step"] - round(s["abrasion_time"] / dt), s["step"]
        young = st > end - a.recent * (end - start)
        hs = s.get("mean_surface")
        if hs is None or len(h) == 0:
            continue
        q = lambda x: np.percentile(x - hs, 90) if len(x) else float("nan")
        young_depth, old_depth = q(h[young]), q(h[~young])
        p90s.append(s["crack_depth_p90"])
        shares.append(young.mean())
        young_depths.append(young_depth)
        name = os.path.relpath(path)
        # the young cracks deeper than nearly all the old ones: one crack system, or many?
        deep = young & (h - hs > old_depth) if (~young).any() else np.zeros_like(young)
        spread = "–"
        if deep.sum() >= 3:
            sx, sy = lateral_spread(xy[deep, 0], box[0]), lateral_spread(xy[deep, 1], box[1])
            spread = f"{sx:.1f}, {sy:.1f}; {h[deep].std(ddof=1):.1f}"
        print(
            f"| {name} | {len(h)} | {s['crack_depth_p90']:.2f} | {young.mean():.0%} | {young_depth:.2f} | {old_depth:.2f}"
            f" | {deep.sum()} | {spread} | {np.percentile(h - hs, 90):.6f} |"
        )
    p90s, shares, young_depths = map(np.asarray, (p90s, shares, young_depths))
    ok = np.isfinite(young_depths)
    if ok.sum() > 2:
        print(
            f"\ncorrelation of the crack depth p90, over {ok.sum()} samples with young cracks, with the young"
            f" cracks' share: {np.corrcoef(p90s[ok], shares[ok])[0, 1]:+.2f}; with their 90 % depth:"
            f" {np.corrcoef(p90s[ok], young_depths[ok])[0, 1]:+.2f}"
        )


if __name__ == "__main__":
    main()
