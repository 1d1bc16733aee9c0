#!/usr/bin/env python3
"""Domain-size convergence (issue 5, item 1d): is 32 x 32 within 10 % of 48 x 48 (and 48 of 64)?

The SSD depth p90 (the depth above which 90 % of the sub-surface cracks lie) is in the
summaries analysed since it was added; samples without it are left out of its row.

Reads the LayerOfLittle analyses at the same damage state per area (N_d = 150 per
1024 R², the paper's Fig. 10 point) from
  - data/paper/LayerOfLittle/seed*.json        (the paper study, 32 x 32 x 30, seeds 1-5)
  - work/domain32/seed*/at_detached_150.json  (pipelines/domain32.json, seeds 6-15)
  - work/domain48/seed*/at_detached_338.json  (pipelines/domain48.json, seeds 1-7)
  - work/domain64/seed*/at_detached_600.json  (pipelines/domain64.json, if run)
and, when run, work/domain48t20/, domain48t40/ and domain48t50/seed*/at_detached_338.json
(pipelines/domain48t20.json, domain48t40.json, domain48t50.json: 48 x 48 with a first body
20, 40 or 50 thick, compared with thickness 30 and with each other), and writes
data/accuracy/domain_thick30.csv, docs/figures/accuracy_domain30.png and Markdown tables on
stdout.

The criterion is an equivalence test: for each metric, the relative difference
(m32 - m48) / m48 and its 90 % confidence interval (Welch, delta method). 32 x 32 is
"within 10 %" of 48 x 48 for a metric when the whole interval lies inside (-10 %, +10 %).
Run: .venv/bin/python scripts/domain_study.py [--paper DIR] [--work DIR] [--csv F] [--figure F]
     [--thickness-figure F]
"""

import argparse
import csv
import glob
import json
import math
import os
import sys

import numpy as np
from scipy import stats

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# box side and N_d at the same damage state per area (150 per 1024 R²)
SIZES = [(32, 150), (48, 338), (64, 600)]

# metric key, label, per area
METRICS = [
    ("n_broken", "broken joints per R²", True),
    ("n_cracks", "cracks per R²", True),
    ("ssd_thickness", "SSD thickness (R)", False),
    ("decay_length", "decay length (R)", False),
    ("ssd_depth_p90", "SSD depth p90 (R)", False),
]


# the thickness variants at 48 x 48: pipelines/domain48t20.json, domain48t40.json and
# domain48t50.json (work directory, box side, N_d, first-body thickness), each compared with
# thickness 30, and each thicker one with the one before it
THICKNESSES = [("domain48t20", 48, 338, 20), ("domain48t40", 48, 338, 40), ("domain48t50", 48, 338, 50)]


def thickness_rows(work, variant):
    """The samples of one thickness variant, as rows."""
    name, size, nd, _ = variant
    out = []
    for f in sorted(glob.glob(os.path.join(work, name, "seed*", f"at_detached_{nd}.json"))):
        seed = int(os.path.basename(os.path.dirname(f))[4:])
        out.append((size, seed, f"pipelines/{name}.json", json.load(open(f))))
    return out


def table(label_a, label_b, ra, rb, size_a, size_b):
    """Prints the Markdown comparison of the summaries `ra` (box side `size_a`) against `rb`
    (`size_b`): relative difference of the means and its 90 % interval, per metric."""
    print(f"\n| metric | {label_a} (n) | {label_b} (n) | relative difference | 90 % interval | within 10 % |")
    print("|---|---|---|---|---|---|")
    for key, label, per_area in METRICS:
        va = [value(s, key, per_area, size_a) for s in ra]
        vb = [value(s, key, per_area, size_b) for s in rb]
        if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) < 2:
            print(f"| {label} | (not in these summaries) | | | | |")
            continue
        rel, lo, hi, na, nb = compare(va, vb)
        ok = lo > -0.10 and hi < 0.10
        fmt = lambda v: f"{np.nanmean(v):.3g} ± {np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum()):.2g}"
        print(f"| {label} | {fmt(va)} ({na}) | {fmt(vb)} ({nb}) | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {'yes' if ok else 'no'} |")


def mean_excess(summary, above):
    """Mean depth of the broken joints below the depth `above` under h_r, from the summary's
    broken-joint profile (bins of 1 R, at their centres). For depths exponentially
    distributed with length λ it is λ whatever `above` (no memory): a test of the
    exponential shape that the decay length assumes."""
    p = summary.get("profiles")
    if not p:
        return float("nan")
    h, rho = np.asarray(p["h"]), np.asarray(p["broken_density"])
    start = summary["roughness_thickness"] + above
    keep = h >= start
    w = rho[keep]
    return float(((h[keep] - start) * w).sum() / w.sum()) if w.sum() > 0 else float("nan")


def excess_table(groups):
    """Prints the mean depth excess of the broken joints at 0, 1 and 2 R below h_r, per group
    (label, summaries): constant for an exponential profile, falling for a thinner tail."""
    print("\n| samples | below h_r | below h_r + 1 | below h_r + 2 | between-sample CV at h_r |")
    print("|---|---|---|---|---|")
    for label, summaries in groups:
        cells = []
        for above in (0.0, 1.0, 2.0):
            v = np.array([mean_excess(s, above) for s in summaries])
            v = v[np.isfinite(v)]
            cells.append(f"{v.mean():.2f} ± {v.std(ddof=1) / math.sqrt(len(v)):.2f}")
            if above == 0.0:
                cv = v.std(ddof=1) / v.mean()
        print(f"| {label} ({len(summaries)}) | " + " | ".join(cells) + f" | {cv:.0%} |")


def rows(paper, work):
    """One row per analysed sample: size, seed, source and the summary."""
    out = []
    for f in sorted(glob.glob(os.path.join(paper, "LayerOfLittle", "seed*.json"))):
        d = json.load(open(f))
        out.append((32, d["seed"], "paper study", d["at_detached"]))
    for size, nd in SIZES:
        for f in sorted(glob.glob(os.path.join(work, f"domain{size}", "seed*", f"at_detached_{nd}.json"))):
            seed = int(os.path.basename(os.path.dirname(f))[4:])
            out.append((size, seed, f"pipelines/domain{size}.json", json.load(open(f))))
    return out


def value(summary, key, per_area, size):
    v = summary.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return float("nan")
    return v / (size * size) if per_area else v


def compare(a, b):
    """Relative difference (mean a - mean b) / mean b and its 90 % CI (Welch, delta method)."""
    a, b = np.asarray(a), np.asarray(b)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    ma, mb = a.mean(), b.mean()
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    rel = ma / mb - 1.0
    se = math.sqrt(va + (ma / mb) ** 2 * vb) / mb
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    t = stats.t.ppf(0.95, df)
    return rel, rel - t * se, rel + t * se, len(a), len(b)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper", default=os.path.join(ROOT, "data", "paper"), help="the paper study's collected summaries")
    ap.add_argument("--work", default=os.path.join(ROOT, "work"), help="holds domain32/ and domain48/")
    ap.add_argument("--csv", default=os.path.join(ROOT, "data", "accuracy", "domain_thick30.csv"))
    ap.add_argument("--figure", default=os.path.join(ROOT, "docs", "figures", "accuracy_domain30.png"))
    ap.add_argument("--thickness-figure", default=os.path.join(ROOT, "docs", "figures", "accuracy_thickness48.png"))
    a = ap.parse_args()
    rs = rows(a.paper, a.work)
    for size in (32, 48):  # 64 is optional
        if sum(1 for s, *_ in rs if s == size) < 2:
            sys.exit(f"fewer than two {size} x {size} analyses: run `ssdem run pipelines/domain{size}.json --jobs 2` first")
    OUT_CSV, OUT_FIG = a.csv, a.figure
    for f in (OUT_CSV, OUT_FIG):
        os.makedirs(os.path.dirname(os.path.abspath(f)), exist_ok=True)
    with open(OUT_CSV, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["size", "thickness", "seed", "source", "n_silica", "n_detached", "abrasion_time"] + [k for k, _, _ in METRICS] + ["decay_fit_r2"])
        for t, group in [(30, rs)] + [(v[3], thickness_rows(a.work, v)) for v in THICKNESSES]:
            for size, seed, src, s in group:
                w.writerow([size, t, seed, src, s["n_silica"], s["n_detached"], s["abrasion_time"]] + [s.get(k) for k, _, _ in METRICS] + [s.get("decay_fit_r2")])
    sizes = [size for size, _ in SIZES if sum(1 for s, *_ in rs if s == size) >= 2]
    for small, large in zip(sizes, sizes[1:]):
        ra = [s for size, _, _, s in rs if size == small]
        rb = [s for size, _, _, s in rs if size == large]
        print(f"\n({small} − {large}) / {large}:")
        table(f"{small} × {small}", f"{large} × {large}", ra, rb, small, large)
    # is the depth profile exponential? (the decay length assumes it)
    print("\nMean depth of the broken joints below a threshold (R), thickness 30:")
    excess_table([(f"{size} × {size}", [s for sz, _, _, s in rs if sz == size]) for size in sizes])
    # thickness 30 is the domain study itself; the variants against it, then each thicker
    # body against the next thinner one
    by_thickness = {30: [s for sz, _, _, s in rs if sz == 48]}
    for variant in THICKNESSES:
        other = [s for *_, s in thickness_rows(a.work, variant)]
        if len(other) >= 2:
            by_thickness[variant[3]] = other
    done = sorted(by_thickness)
    pairs = [(t, 30) for t in done if t != 30] + [(b, a_) for a_, b in zip(done, done[1:]) if 30 not in (a_, b)]
    for t, ref in pairs:
        print(f"\n48 × 48: first body {t} thick against {ref} (({t} − {ref}) / {ref})")
        table(f"thickness {t}", f"thickness {ref}", by_thickness[t], by_thickness[ref], 48, 48)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(16, 3.4))
    for ax, (key, label, per_area) in zip(axes, METRICS):
        for size, colour in zip(sizes, ["tab:blue", "tab:orange", "tab:green"]):
            v = np.array([value(s, key, per_area, size) for sz, _, _, s in rs if sz == size])
            if np.isfinite(v).sum() < 2:
                continue
            x = np.full(len(v), float(size)) + np.linspace(-1.5, 1.5, len(v))
            ax.plot(x, v, "o", color=colour, alpha=0.6, ms=4)
            ax.errorbar([size + 3], [np.nanmean(v)], yerr=[np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum())], fmt="s", color="k", capsize=3)
        ax.set_xticks(sizes)
        ax.set_xlabel("lx = ly (R)")
        ax.set_title(label, fontsize=9)
    fig.suptitle("LayerOfLittle at N_d = 150 per 1024 R², thickness 30: samples, and mean ± s.e.", fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT_FIG, dpi=120)
    written = [OUT_CSV, OUT_FIG]
    if len(by_thickness) > 1:
        # damage per area and the time to reach the state against the first body's thickness
        panels = [("n_broken", "broken joints per R²", True), ("n_cracks", "cracks per R²", True), ("abrasion_time", "abrasion time to the state", False)]
        fig, axes = plt.subplots(1, len(panels), figsize=(11, 3.2))
        for ax, (key, label, per_area) in zip(axes, panels):
            for t in done:
                v = np.array([value(s, key, per_area, 48) for s in by_thickness[t]])
                ax.plot(np.full(len(v), float(t)) + np.linspace(-0.8, 0.8, len(v)), v, "o", color="tab:blue", alpha=0.5, ms=4)
                ax.errorbar([t + 2], [v.mean()], yerr=[v.std(ddof=1) / math.sqrt(len(v))], fmt="s", color="k", capsize=3)
            ax.set_xticks(done)
            ax.set_xlabel("first-body thickness (R)")
            ax.set_title(label, fontsize=9)
        fig.suptitle("48 × 48, LayerOfLittle at N_d = 338 (150 per 1024 R²): samples, and mean ± s.e.", fontsize=10)
        fig.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(a.thickness_figure)), exist_ok=True)
        fig.savefig(a.thickness_figure, dpi=120)
        written.append(a.thickness_figure)
    print(f"\nwrote {', '.join(written)}")


if __name__ == "__main__":
    main()
