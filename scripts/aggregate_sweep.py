#!/usr/bin/env python3
"""Aggregate a sweep's leaves into an ensemble table and plots.

Reads every ``WORKDIR/seed<k>/<case>/P<pressure>_V<velocity>/summary.json`` written by
``ssdem analyze --json``, groups them by (case, pressure, velocity) and writes, for each
metric, the mean, the sample standard deviation and the half-width of the 95 % confidence
interval of the mean over seeds (Student's t). The plot shows SSD thickness and decay length
against abrasive sphere size, pressure and velocity (mean ± 95 % CI).

Usage: aggregate_sweep.py WORKDIR [--csv OUT.csv] [--png OUT.png]
"""

import argparse
import csv
import json
import math
import re
import sys
from pathlib import Path

METRICS = ["n_detached", "n_broken", "n_cracks", "roughness_thickness", "ssd_thickness", "decay_length", "decay_fit_r2", "decay_length_ml", "mean_surface", "crack_depth_p90", "bulk_density"]
LEAF = re.compile(r"seed(?P<seed>\d+)/(?P<case>[A-Za-z0-9_]+)/P(?P<p>[^_/]+)_V(?P<v>[^/]+)/summary\.json$")
# two-sided 95 % Student t quantiles for 1..30 degrees of freedom
T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
       2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def stats(values):
    """Mean, sample std and 95 % CI half-width of the finite values (NaN when undefined)."""
    xs = [x for x in values if x is not None and math.isfinite(x)]
    n = len(xs)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = sum(xs) / n
    if n == 1:
        return mean, math.nan, math.nan, 1
    std = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    t = T95[n - 2] if n - 1 <= len(T95) else 1.96
    return mean, std, t * std / math.sqrt(n), n


def collect(workdir):
    """Groups the leaves' summaries by (case, pressure, velocity)."""
    groups = {}
    for path in sorted(Path(workdir).glob("seed*/*/P*_V*/summary.json")):
        m = LEAF.search(path.as_posix())
        if not m:
            continue
        with open(path) as f:
            s = json.load(f)
        key = (m["case"], float(m["p"]), float(m["v"]))
        g = groups.setdefault(key, {"diameter": s["abrasive"]["sphere_diameter"], "grains": s["abrasive"]["grains"], "rows": []})
        g["rows"].append(s)
    return groups


def write_csv(groups, out):
    cols = ["case", "sphere_diameter", "grains", "pressure", "velocity", "n_seeds"]
    for m in METRICS:
        cols += [f"{m}_mean", f"{m}_std", f"{m}_ci95"]
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for (case, p, v), g in sorted(groups.items()):
            row = [case, g["diameter"], g["grains"], p, v, len(g["rows"])]
            for m in METRICS:
                mean, std, ci, _ = stats([r.get(m) for r in g["rows"]])
                row += [f"{mean:.6g}", f"{std:.6g}", f"{ci:.6g}"]
            w.writerow(row)


def plot(groups, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7), constrained_layout=True)
    for r, metric in enumerate(["ssd_thickness", "decay_length"]):
        for c, (xname, xkey) in enumerate([("abrasive sphere diameter", "d"), ("pressure P̄", "p"), ("velocity V̄", "v")]):
            ax = axes[r][c]
            series = {}
            for (case, p, v), g in groups.items():
                x = {"d": g["diameter"], "p": p, "v": v}[xkey]
                label = {"d": f"P̄={p:g}, V̄={v:g}", "p": f"{case}, V̄={v:g}", "v": f"{case}, P̄={p:g}"}[xkey]
                mean, _, ci, n = stats([s.get(metric) for s in g["rows"]])
                series.setdefault(label, []).append((x, mean, 0.0 if math.isnan(ci) else ci))
            for label, pts in sorted(series.items()):
                pts.sort()
                ax.errorbar([q[0] for q in pts], [q[1] for q in pts], yerr=[q[2] for q in pts], marker="o", capsize=3, label=label)
            if xkey in "pv":
                ax.set_xscale("log")
            ax.set_xlabel(xname)
            ax.set_ylabel(metric.replace("_", " ") + " (R)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle("ensemble means ± 95 % CI over seeds")
    fig.savefig(out, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--png", default=None)
    a = ap.parse_args()
    groups = collect(a.workdir)
    if not groups:
        print(f"aggregate_sweep: error: no summaries under {a.workdir}", file=sys.stderr)
        return 1
    csv_out = a.csv or str(Path(a.workdir) / "ensemble.csv")
    png_out = a.png or str(Path(a.workdir) / "ensemble.png")
    write_csv(groups, csv_out)
    plot(groups, png_out)
    print(f"{csv_out}: {len(groups)} groups, {sum(len(g['rows']) for g in groups.values())} runs")
    print(png_out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
