#!/usr/bin/env python3
"""Domain-size convergence (issue 5, item 1d): is 32 x 32 within 10 % of 48 x 48 (48 of 64, 64 of 80)?

The SSD depth p90 (the depth above which 90 % of the sub-surface cracks lie), the crack
depth p90 below the mean surface and the maximum-likelihood decay length are in the
summaries analysed since they were added
(scripts/reanalyze.sh brings older samples up to date); samples without them are left out
of their rows.

Reads the LayerOfLittle analyses at the same damage state per area (N_d = 150 per
1024 R², the paper's Fig. 10 point) from
  - data/paper/LayerOfLittle/seed*.json        (the paper study, 32 x 32 x 30, seeds 1-5)
  - work/domain32/seed*/at_detached_150.json  (pipelines/domain32.json, seeds 6-15)
  - work/domain48/seed*/at_detached_338.json  (pipelines/domain48.json, seeds 1-7)
  - work/domain64/seed*/at_detached_600.json  (pipelines/domain64.json, if run)
and, when run, work/domain48t20/, domain48t40/ and domain48t50/seed*/at_detached_338.json
(pipelines/domain48t20.json, domain48t40.json, domain48t50.json: 48 x 48 with a first body
20, 40 or 50 thick, compared with thickness 30 and with each other),
work/domain48t50m30/seed*/at_detached_338.json (pipelines/domain48t50m30.json: the 50-thick
samples under the 30-thick body's upper-wall mass, which separates the thickness from the
wall's mass), and work/domain48t30u1/, domain48t50u1/ (pipelines/domain48t30u1.json,
domain48t50u1.json: 30 and 50 thick, bonded at one pressure; domain48t70u1/ and
domain48t110u1/, 70 and 110 thick, if run), work/domain64u1/
(pipelines/domain64u1.json: 64 x 64 bonded at one pressure, against 48 x 48 bonded alike),
work/domain80u1/ (pipelines/domain80u1.json: 80 x 80 bonded alike, against 64 x 64, if run),
work/domain64t70u1/ (pipelines/domain64t70u1.json: 64 x 64, 70 thick, bonded alike, against
64 x 64 x 30, and pooled with 48 x 48's 30 against 70, if run),
Every summary read is copied into data/accuracy/domain_summaries/NAME/seedK.json (--archive),
and a sample whose work directory is gone is read from there: work/ is scratch, the archive is
the study's record. The samples run before the archive existed were restored there from
domain_thick30.csv, with its columns only (no profiles, no surface references, no compact.h5
for the coordination), so the tables that need more skip them.
The script writes
data/accuracy/domain_thick30.csv, docs/figures/accuracy_domain30.png and Markdown tables on
stdout.

The criterion is an equivalence test: for each metric, the relative difference
(m32 - m48) / m48 and its 90 % confidence interval (Welch, delta method). 32 x 32 is
"within 10 %" of 48 x 48 for a metric when the whole interval lies inside (-10 %, +10 %).
Run: .venv/bin/python scripts/domain_study.py [--paper DIR] [--work DIR] [--archive DIR] [--csv F]
     [--figure F] [--thickness-figure F]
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
    ("decay_length_ml", "decay length, max. likelihood (R)", False),
    ("ssd_depth_p90", "SSD depth p90 (R)", False),
    ("crack_depth_p90", "crack depth p90 below h_s (R)", False),
]


# the thickness variants at 48 x 48: pipelines/domain48t20.json, domain48t40.json and
# domain48t50.json (work directory, box side, N_d, first-body thickness), each compared with
# thickness 30, and each thicker one with the one before it
THICKNESSES = [("domain48t20", 48, 338, 20), ("domain48t40", 48, 338, 40), ("domain48t50", 48, 338, 50)]


# the wall-mass variant (issue 5, 1d): work directory, box side, N_d, first-body thickness,
# upper-wall mass, and the thickness whose own wall has that mass (MODEL.md's choice: the
# first body's mass, 10,727 at thickness 30 and 17,876 at 50)
WALL_MASSES = [("domain48t50m30", 48, 338, 50, 10727.0, 30)]


# bodies bonded at one pressure (sinter.unload_check_every = 1; docs/accuracy.md §6c): work
# directory, box side, N_d, thickness, and the run of the same loose samples sintered with
# the pressure checked every 50 steps
BONDED = [
    ("domain48t30u1", 48, 338, 30, "domain48"),
    ("domain48t50u1", 48, 338, 50, "domain48t50"),
    ("domain48t70u1", 48, 338, 70, None),
    ("domain48t110u1", 48, 338, 110, None),
]

# the box study again with bodies bonded at one pressure (the default since §6c): work
# directory, box side, N_d, thickness, and the run of the same loose samples unloaded with
# checks every 50 steps (None: not run); compared with domain48t30u1 (48 x 48, bonded alike)
# and each with the next smaller box
BONDED_BOXES = [("domain64u1", 64, 600, 30, "domain64"), ("domain80u1", 80, 938, 30, None)]

# the thickness at the default box (docs/accuracy.md §6h): work directory, box side, N_d,
# thickness, and the 30-thick bodies of that box bonded alike (BONDED_BOXES)
BONDED_THICK64 = [("domain64t70u1", 64, 600, 70, "domain64u1")]


# where the summaries are kept once read (--archive): work directories are scratch, and a
# sample whose directory is gone is read from here, so that the study never loses a sample
ARCHIVE = None


# what the study adds to an archived summary: the joints per sphere 2-12 R above the first
# body's bottom, measured on the sample's compact.h5 (bottom_coordination), which the work
# directory holds and the archive does not
COORDINATION = "study_coordination_2_12"
KEPT = [COORDINATION]


def keep_json(path, summary):
    """Writes `summary` to `path` as sorted JSON, atomically, and only when it changed."""
    keep_text(path, json.dumps(summary, indent=1, sort_keys=True) + "\n")


def keep_text(path, text):
    """Writes `text` to `path` atomically, and only when it changed."""
    if not os.path.exists(path) or open(path).read() != text:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path + ".tmp", "w") as fh:
            fh.write(text)
        os.replace(path + ".tmp", path)


def archive(name, seed, summary):
    """Writes `summary` as ARCHIVE/name/seedK.json (see keep_json)."""
    if ARCHIVE:
        keep_json(os.path.join(ARCHIVE, name, f"seed{seed}.json"), summary)


def load_set(work, name, nd):
    """Seed → summary of the pipeline `name` analysed at N_d = `nd`: each sample's
    work/name/seedK/at_detached_nd.json, copied into the archive (ARCHIVE/name/seedK.json)
    as it is read, and the archive's samples whose work directory is gone."""
    got = {}
    for f in glob.glob(os.path.join(work, name, "seed*", f"at_detached_{nd}.json")):
        seed = int(os.path.basename(os.path.dirname(f))[4:])
        got[seed] = json.load(open(f))
        kept = os.path.join(ARCHIVE, name, f"seed{seed}.json") if ARCHIVE else None
        if kept and os.path.exists(kept):
            # what the study measured on the sample beyond its summary stays
            old = json.load(open(kept))
            got[seed].update({k: old[k] for k in KEPT if k in old and k not in got[seed]})
        archive(name, seed, got[seed])
    if ARCHIVE:
        for f in glob.glob(os.path.join(ARCHIVE, name, "seed*.json")):
            seed = int(os.path.basename(f)[4:-5])
            got.setdefault(seed, json.load(open(f)))
    return dict(sorted(got.items()))


def thickness_rows(work, variant):
    """The samples of one thickness variant, as rows."""
    name, size, nd = variant[:3]
    return [(size, seed, f"pipelines/{name}.json", s) for seed, s in load_set(work, name, nd).items()]


def table(label_a, label_b, ra, rb, size_a, size_b):
    """Prints the Markdown comparison of the summaries `ra` (box side `size_a`) against `rb`
    (`size_b`): relative difference of the means and its 90 % interval, per metric."""
    print(f"\n| metric | {label_a} (n) | {label_b} (n) | relative difference | 90 % interval | within 10 % | samples per side for a verdict |")
    print("|---|---|---|---|---|---|---|")
    for key, label, per_area in METRICS:
        va = [value(s, key, per_area, size_a) for s in ra]
        vb = [value(s, key, per_area, size_b) for s in rb]
        if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) < 2:
            print(f"| {label} | (not in these summaries) | | | | | |")
            continue
        rel, lo, hi, na, nb = compare(va, vb)
        ok = lo > -0.10 and hi < 0.10
        fmt = lambda v: f"{np.nanmean(v):.3g} ± {np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum()):.2g}"
        print(f"| {label} | {fmt(va)} ({na}) | {fmt(vb)} ({nb}) | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {'yes' if ok else 'no'} | {samples_for_verdict(va, vb)} |")


def samples_for_verdict(a, b, margin=0.10):
    """How many samples on each side would put the whole 90 % interval of (m_a − m_b)/m_b
    inside ±margin, if the means and the spreads stayed as measured (a planning figure, not a
    promise): "–" when the centre itself lies outside."""
    a, b = np.asarray(a), np.asarray(b)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    ma, mb = a.mean(), b.mean()
    rel = ma / mb - 1.0
    if abs(rel) >= margin:
        return "–"
    va, vb = a.var(ddof=1), (ma / mb) ** 2 * b.var(ddof=1)
    spread = math.sqrt(va + vb) / mb
    n = 2
    while n < 10_000:
        # Welch's degrees of freedom with n samples a side, as compare() would use
        df = (va + vb) ** 2 * (n - 1) / (va**2 + vb**2)
        if abs(rel) + stats.t.ppf(0.95, df) * spread / math.sqrt(n) < margin:
            return str(n)
        n += 1
    return "> 10,000"


def paired_table(label_a, label_b, ra, rb, size):
    """Prints the Markdown comparison of two runs of the same samples (`ra`, `rb`: seed →
    summary, box side `size`): relative difference of the means, with a 90 % interval from
    the per-sample differences (delta method, t with n − 1 degrees of freedom)."""
    seeds = sorted(set(ra) & set(rb))
    print(f"\n| metric | {label_a} | {label_b} | relative difference (n = {len(seeds)} pairs) | 90 % interval | within 10 % |")
    print("|---|---|---|---|---|---|")
    for key, label, per_area in METRICS + [("abrasion_time", "abrasion time to the state", False)]:
        a = np.array([value(ra[k], key, per_area, size) for k in seeds])
        b = np.array([value(rb[k], key, per_area, size) for k in seeds])
        ok = np.isfinite(a) & np.isfinite(b)
        a, b = a[ok], b[ok]
        if len(a) < 2:
            print(f"| {label} | (not in these summaries) | | | | |")
            continue
        r = a.mean() / b.mean()
        se = (a - r * b).std(ddof=1) / math.sqrt(len(a)) / b.mean()
        t = stats.t.ppf(0.95, len(a) - 1)
        lo, hi = r - 1 - t * se, r - 1 + t * se
        fmt = lambda v: f"{v.mean():.3g} ± {v.std(ddof=1) / math.sqrt(len(v)):.2g}"
        print(f"| {label} | {fmt(a)} | {fmt(b)} | {r - 1:+.1%} | {lo:+.1%} … {hi:+.1%} | {'yes' if lo > -0.10 and hi < 0.10 else 'no'} |")


def line_fit(x, y):
    """Least-squares line y = c0 + c1 x: the coefficients and their covariance."""
    X = np.c_[np.ones(len(y)), x]
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    return coef, r @ r / (len(y) - 2) * np.linalg.inv(X.T @ X)


def thickness_trend(bonded):
    """Prints the least-squares line of each damage metric against the first body's
    thickness over the bodies bonded at one pressure (`bonded`: thickness → seed →
    summary, 48 x 48): its value at the middle thickness and its slope per 10 R, with
    standard errors, absolute and relative."""
    t = np.array([th for th, got in bonded.items() for _ in got], dtype=float)
    mid = float(np.median(sorted(bonded)))
    print(f"\n| metric (48 × 48, bonded at one pressure, n = {len(t)}) | at thickness {mid:.0f} | per +10 R of thickness |")
    print("|---|---|---|")
    for key, label, per_area in REGRESSED:
        y = np.array([value(s, key, per_area, 48) for got in bonded.values() for s in got.values()])
        b, cov = line_fit(t - mid, y)
        se = np.sqrt(np.diag(cov))
        print(f"| {label} | {b[0]:.4g} ± {se[0]:.2g} | {10 * b[1]:+.3g} ± {10 * se[1]:.2g} ({10 * b[1] / b[0]:+.1%} ± {10 * se[1] / b[0]:.1%}) |")


# the metrics extrapolated to an infinitely thick body (thickness_limit)
LIMITED = [
    ("n_broken", "broken joints per R²", True),
    ("n_cracks", "cracks per R²", True),
    ("decay_length_ml", "decay length, max. likelihood (R)", False),
    ("crack_depth_p90", "crack depth p90 below h_s (R)", False),
]


def thickness_limit(bonded, size=48, shown=(30, 50, 70)):
    """Prints each metric's least-squares line against 1/thickness over the bodies bonded at
    one pressure (`bonded`: thickness → seed → summary, box side `size`), y = a + b/h: a is
    the value of an infinitely thick body, and b/(a h) the bias of a body h thick against it
    (a layer on a rigid base is a spring of stiffness ∝ 1/h, so what depends on its
    compliance goes as 1/h). The bias is given at the thicknesses `shown` with 90 %
    intervals (delta method), and the lack of fit of the thicknesses' means to the line as
    an F test's p value (small: the 1/h law does not describe them)."""
    print(f"\n| metric ({size} × {size}, bonded at one pressure; y = a + b / thickness) | a (infinitely thick) | "
          + " | ".join(f"bias at {h}, 90 % interval" for h in shown) + " | lack of fit, p |")
    print("|---|---|" + "---|" * len(shown) + "---|")
    for key, label, per_area in LIMITED:
        pts = [(th, value(x, key, per_area, size)) for th, got in bonded.items() for x in got.values()]
        pts = [(th, y) for th, y in pts if np.isfinite(y)]
        groups = sorted({th for th, _ in pts})
        if len(groups) < 3:
            continue
        h = np.array([th for th, _ in pts], dtype=float)
        y = np.array([v for _, v in pts])
        coef, cov = line_fit(1.0 / h, y)
        n, g = len(y), len(groups)
        # pure error (within thicknesses) and lack of fit (the means off the line)
        means = {th: y[h == th].mean() for th in groups}
        pure = sum(((y[h == th] - means[th]) ** 2).sum() for th in groups)
        lack = sum((h == th).sum() * (means[th] - (coef[0] + coef[1] / th)) ** 2 for th in groups)
        p = 1.0 - stats.f.cdf((lack / (g - 2)) / (pure / (n - g)), g - 2, n - g)
        a, b = coef
        t = stats.t.ppf(0.95, n - 2)
        cells = []
        for th in shown:
            bias = b / (a * th)
            grad = np.array([-b / (a * a * th), 1.0 / (a * th)])
            half = t * math.sqrt(grad @ cov @ grad)
            cells.append(f"{bias:+.1%} ({bias - half:+.1%} … {bias + half:+.1%})")
        print(f"| {label} | {a:.4g} ± {math.sqrt(cov[0, 0]):.2g} | " + " | ".join(cells) + f" | {p:.2f} |")


def own_run(work, rs, name, size=48, nd=338):
    """Seed → summary of the run `name` at box side `size`, analysed at N_d = `nd` (the
    domain study's own runs, domain48 and domain64, from its rows `rs`)."""
    if name == f"domain{size}":
        return {seed: s for sz, seed, src, s in rs if src == f"pipelines/{name}.json"}
    return {seed: s for _, seed, _, s in thickness_rows(work, (name, size, nd))}


def bottom_coordination(snapshot, lo=2.0, hi=12.0):
    """Mean intact silica joints per silica sphere whose centre lies between `lo` and `hi`
    above the first body's lowest sphere: the coordination of the material that the
    abrasion reaches, read from a snapshot made before it (compact.h5)."""
    import h5py

    with h5py.File(snapshot, "r") as f:
        z = f["ssdem/state/position"][:, 2]
        silica = f["particles/all/species"][:] == 0
        pairs = f["ssdem/joints/pairs"][:]
        intact = f["ssdem/joints/broken"][:] == 0
    intact &= silica[pairs[:, 0]] & silica[pairs[:, 1]]
    c = np.zeros(len(z))
    np.add.at(c, pairs[intact, 0], 1)
    np.add.at(c, pairs[intact, 1], 1)
    z0 = z[silica].min()
    sel = silica & (z > z0 + lo) & (z < z0 + hi)
    return float(c[sel].mean())


# the metrics regressed on the coordination and the thickness
REGRESSED = [("n_broken", "broken joints per R²", True), ("n_cracks", "cracks per R²", True), ("abrasion_time", "abrasion time to the state", False)]


def same_run(a, b):
    """Whether two samples (thickness, coordination, summary, …, seed, …) are one run
    analysed twice: the same thickness and seed, and the same broken joints, cracks and
    abrasion time. Two pipelines can share a run (seeds 1 and 6 of domain48t50 and
    domain48t50u1 stopped their unloading at the same step)."""
    keys = ("n_broken", "n_cracks", "abrasion_time")

    def equal(u, v):  # a value both lack (None, or NaN) is the same in both
        nan = lambda w: w is None or (isinstance(w, float) and math.isnan(w))
        return u == v or (nan(u) and nan(v))

    return a[0] == b[0] and a[4] == b[4] and all(equal(a[2].get(k), b[2].get(k)) for k in keys)


def distinct_runs(samples):
    """`samples` with every repeat of a run (`same_run`) left out, and how many were."""
    kept = []
    for x in samples:
        if not any(same_run(x, y) for y in kept):
            kept.append(x)
    return kept, len(samples) - len(kept)


def least_squares(X, y, clusters):
    """Coefficients of y on X and their standard errors. Where some clusters (the loose
    sample each run was bonded from: thickness and seed) hold more than one run, those runs
    share their packing, so the errors are cluster-robust (the sandwich estimator with the
    CR1 factor G/(G − 1) · (n − 1)/(n − k)); otherwise (every run its own cluster, or too
    few clusters, G ≤ k, for the sandwich) the classical ones. Returns (b, se, G, robust),
    `robust` saying which errors these are."""
    b, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ b
    n, k = X.shape
    inv = np.linalg.inv(X.T @ X)
    groups = {}
    for i, c in enumerate(clusters):
        groups.setdefault(c, []).append(i)
    if len(groups) == n or len(groups) <= k:
        return b, np.sqrt(np.diag(r @ r / (n - k) * inv)), len(groups), False
    meat = np.zeros((k, k))
    for idx in groups.values():
        g = X[idx].T @ r[idx]
        meat += np.outer(g, g)
    factor = len(groups) / (len(groups) - 1) * (n - 1) / (n - k)
    return b, np.sqrt(np.diag(factor * inv @ meat @ inv)), len(groups), True


def coordination_regression(samples):
    """Least squares of each damage metric on the coordination under the surface and the
    first body's thickness, over samples (thickness, coordination, summary, label, seed,
    name) of 48 x 48: separates what the sintered material does from what the thickness
    does. A run that two pipelines share enters once (`distinct_runs`); runs bonded from
    one loose sample are one cluster of the errors (`least_squares`). Prints the
    coefficients with their standard errors; returns them, metric key → (b0, b_coord,
    b_thick)."""
    samples, repeats = distinct_runs(samples)
    t = np.array([x[0] for x in samples], dtype=float)
    c = np.array([x[1] for x in samples])
    clusters = [(x[0], x[4]) for x in samples]
    fits = {}
    rows = []
    g, robust = len(samples), False
    for key, label, per_area in REGRESSED:
        y = np.array([value(x[2], key, per_area, 48) for x in samples])
        X = np.c_[np.ones(len(y)), c - 5.6, t - 35.0]
        b, se, g, robust = least_squares(X, y, clusters)
        rel = lambda v, e: f"{v:+.3g} ± {e:.2g} ({v / b[0]:+.1%})"
        rows.append(f"| {label} | {b[0]:.4g} ± {se[0]:.2g} | {rel(0.1 * b[1], 0.1 * se[1])} | {rel(10 * b[2], 10 * se[2])} |")
        fits[key] = b
    notes = [f"n = {len(samples)}"]
    if repeats:
        notes.append(f"{repeats} repeated run{'s' if repeats > 1 else ''} left out")
    if g < len(samples):
        notes.append(f"{g} loose samples, " + ("cluster-robust errors" if robust else "too few for cluster-robust errors: classical ones"))
    print(f"\n| metric (48 × 48, {', '.join(notes)}) | at coordination 5.6, thickness 35 | per +0.1 coordination | per +10 R of thickness |")
    print("|---|---|---|---|")
    print("\n".join(rows))
    return fits


def predicted(fits, samples, seen, title):
    """Prints `title`, then, per metric, the mean that `fits` predicts for `samples` (their
    own coordination and thickness) against the mean measured: a test of the fit on samples
    it did not see. A sample bonded from a loose sample (thickness and seed) that one of
    `seen` (the fit's own samples) was bonded from is left out: the two share their packing,
    as a run the fit saw would (`same_run`)."""
    used = {(y[0], y[4]) for y in seen}
    fresh = [x for x in samples if (x[0], x[4]) not in used]
    left = len(samples) - len(fresh)
    print(f"\n{title}")
    if len(fresh) < 2:
        print(f"(none to test: {left} of its {len(samples)} samples were bonded from loose samples the fit saw, {len(fresh)} left)")
        return
    note = f"; {left} bonded from loose samples the fit saw left out" if left else ""
    print(f"\n| metric | predicted mean | measured mean (n = {len(fresh)}{note}) | measured − predicted |")
    print("|---|---|---|---|")
    for key, label, per_area in REGRESSED:
        b = fits[key]
        pred = np.mean([b[0] + b[1] * (x[1] - 5.6) + b[2] * (x[0] - 35.0) for x in fresh])
        y = np.array([value(x[2], key, per_area, 48) for x in fresh])
        se = y.std(ddof=1) / math.sqrt(len(y))
        print(f"| {label} | {pred:.4g} | {y.mean():.4g} ± {se:.2g} | {y.mean() / pred - 1:+.1%} |")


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
        summaries = [s for s in summaries if s.get("profiles")]
        if len(summaries) < 2:
            print(f"| {label} | (fewer than two summaries with profiles: restored from the CSV) | | | |")
            continue
        cells = []
        for above in (0.0, 1.0, 2.0):
            v = np.array([mean_excess(s, above) for s in summaries])
            v = v[np.isfinite(v)]
            cells.append(f"{v.mean():.2f} ± {v.std(ddof=1) / math.sqrt(len(v)):.2f}")
            if above == 0.0:
                cv = v.std(ddof=1) / v.mean()
        print(f"| {label} ({len(summaries)}) | " + " | ".join(cells) + f" | {cv:.0%} |")


def depth_scatter_table(groups):
    """Prints, per group (label, summaries), the between-sample standard deviation of the two
    surface references and of the crack depths measured from each: h_r and the SSD depth p90
    below it, the mean surface h_s and the crack depth p90 below it (docs/accuracy.md §6f)."""
    keys = ["roughness_thickness", "ssd_depth_p90", "mean_surface", "crack_depth_p90"]
    print("\n| samples | h_r | SSD depth p90 below h_r | h_s | crack depth p90 below h_s |")
    print("|---|---|---|---|---|")
    for label, summaries in groups:
        got = [s for s in summaries if all(k in s for k in keys)]
        if len(got) < 2:
            continue
        cells = []
        for k in keys:
            v = np.array([s[k] for s in got], dtype=float)
            cells.append(f"{v.mean():.2f} (s.d. {v.std(ddof=1):.2f})")
        print(f"| {label} ({len(got)}) | " + " | ".join(cells) + " |")


def rows(paper, work):
    """One row per analysed sample: size, seed, source and the summary."""
    out = []
    for f in sorted(glob.glob(os.path.join(paper, "LayerOfLittle", "seed*.json"))):
        d = json.load(open(f))
        out.append((32, d["seed"], "paper study", d["at_detached"]))
    for size, nd in SIZES:
        out += thickness_rows(work, (f"domain{size}", size, nd))
    return out


def value(summary, key, per_area, size):
    v = summary.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return float("nan")
    return v / (size * size) if per_area else v


def relative(a, b):
    """(mean a - mean b) / mean b, its standard error (delta method) and Welch's degrees of
    freedom, over the finite values of `a` and `b`."""
    a, b = np.asarray(a), np.asarray(b)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    ma, mb = a.mean(), b.mean()
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    # the ratio's variance has the components va and r²·vb (r = ma/mb); Satterthwaite's
    # degrees of freedom take the same components
    vb_r = (ma / mb) ** 2 * vb
    se = math.sqrt(va + vb_r) / mb
    df = (va + vb_r) ** 2 / (va**2 / (len(a) - 1) + vb_r**2 / (len(b) - 1))
    return ma / mb - 1.0, se, df


def relative_of(ra, rb, key, per_area, size_a, size_b):
    """`relative` of one metric between the summaries `ra` (box side `size_a`) and `rb`
    (`size_b`), or None when either side has fewer than two values."""
    va = [value(s, key, per_area, size_a) for s in ra]
    vb = [value(s, key, per_area, size_b) for s in rb]
    if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) < 2:
        return None
    return relative(va, vb)


def compare(a, b, level=0.90):
    """Relative difference (mean a - mean b) / mean b and its two-sided `level` interval
    (90 % unless told; Welch, delta method)."""
    rel, se, df = relative(a, b)
    t = stats.t.ppf(0.5 + level / 2, df)
    return rel, rel - t * se, rel + t * se, int(np.isfinite(a).sum()), int(np.isfinite(b).sum())


def pooled_table(label, pairs):
    """Prints one relative difference per metric pooled over several boxes: `pairs` is a list
    of (box side, summaries a, summaries b), and each box gives (m_a − m_b) / m_b with its
    standard error. The pooled value weights the boxes by the inverse of their variances,
    which assumes the relative effect is the same in every box; its 90 % interval uses
    Satterthwaite's degrees of freedom. The last column tests that assumption: the largest
    box's value minus the smallest's, with its 90 % interval. Returns metric key → (pooled
    value, its standard error, degrees of freedom)."""
    sides = " and ".join(f"{size} × {size}" for size, _, _ in pairs)
    print(f"\n| metric ({label}; {sides}) | per box | pooled | 90 % interval | within 10 % | largest box − smallest, 90 % interval |")
    print("|---|---|---|---|---|---|")
    out = {}
    for key, name, per_area in METRICS:
        got = [(size, *r) for size, ra, rb in pairs if (r := relative_of(ra, rb, key, per_area, size, size))]
        if len(got) < 2:
            continue
        w = np.array([1.0 / se**2 for _, _, se, _ in got])
        c = w / w.sum()
        rel = float(sum(ci * r for ci, (_, r, _, _) in zip(c, got)))
        var = 1.0 / w.sum()
        df = var**2 / sum((ci**2 * se**2) ** 2 / d for ci, (_, _, se, d) in zip(c, got))
        half = stats.t.ppf(0.95, df) * math.sqrt(var)
        (_, r0, s0, d0), (_, r1, s1, d1) = got[0], got[-1]
        sd = math.sqrt(s0**2 + s1**2)
        dfd = sd**4 / (s0**4 / d0 + s1**4 / d1)
        hd = stats.t.ppf(0.95, dfd) * sd
        per_box = ", ".join(f"{r:+.1%}" for _, r, _, _ in got)
        ok = rel - half > -0.10 and rel + half < 0.10
        print(f"| {name} | {per_box} | {rel:+.1%} | {rel - half:+.1%} … {rel + half:+.1%} | {'yes' if ok else 'no'} | {r1 - r0:+.1%} ({r1 - r0 - hd:+.1%} … {r1 - r0 + hd:+.1%}) |")
        out[key] = (rel, math.sqrt(var), df, {size: float(ci) for ci, (size, *_) in zip(c, got)})
    return out


def shared_covariance(shared, ref_box, ref_thick, key, per_area, size, larger, weight):
    """The covariance of a box effect (m_s / m_box − 1) and a pooled thickness effect whose
    box `size` term (m_s / m_thick − 1, weight `weight`) has the same numerator: both are
    measured on the one set of summaries `shared`, so they err together. Delta method:
    weight · Var(m̄_s) / (m̄_box · m̄_thick)."""
    s = np.array([value(x, key, per_area, size) for x in shared])
    b = np.array([value(x, key, per_area, larger) for x in ref_box])
    t = np.array([value(x, key, per_area, size) for x in ref_thick])
    s, b, t = s[np.isfinite(s)], b[np.isfinite(b)], t[np.isfinite(t)]
    return weight * (s.var(ddof=1) / len(s)) / (b.mean() * t.mean())


def combined_table(label, box, thickness, cov):
    """Prints the error of a scene against one larger in both box and thickness, if the two
    relative effects multiply: (1 + e_box)(1 + e_thickness) − 1, with the delta method's
    standard error and Satterthwaite's degrees of freedom. `box` and `thickness` map a
    metric key to (relative difference, standard error, degrees of freedom, …); `cov` maps it
    to the two effects' covariance (`shared_covariance`: both are measured on the same
    samples of the smaller scene, so the effects are positively correlated). Returns metric
    key → (combined value, its standard error, degrees of freedom)."""
    print(f"\n| metric ({label}, box and thickness effects multiplied) | box | thickness | combined | 90 % interval | within 10 % |")
    print("|---|---|---|---|---|---|")
    out = {}
    for key, name, _ in METRICS:
        if key not in box or key not in thickness:
            continue
        (rb, sb, db, *_), (rt, st, dt, *_) = box[key], thickness[key]
        rel = (1 + rb) * (1 + rt) - 1
        cb, ct = (1 + rt) * sb, (1 + rb) * st
        se = math.sqrt(cb**2 + ct**2 + 2 * (1 + rt) * (1 + rb) * cov[key])
        # Satterthwaite over the two independent components (the covariance has no degrees
        # of freedom of its own; it only widens the interval)
        df = (cb**2 + ct**2) ** 2 / (cb**4 / db + ct**4 / dt)
        half = stats.t.ppf(0.95, df) * se
        ok = rel - half > -0.10 and rel + half < 0.10
        print(f"| {name} | {rb:+.1%} | {rt:+.1%} | {rel:+.1%} | {rel - half:+.1%} … {rel + half:+.1%} | {'yes' if ok else 'no'} |")
        out[key] = (rel, se, df)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper", default=os.path.join(ROOT, "data", "paper"), help="the paper study's collected summaries")
    ap.add_argument("--work", default=os.path.join(ROOT, "work"), help="holds domain32/ and domain48/")
    ap.add_argument("--csv", default=os.path.join(ROOT, "data", "accuracy", "domain_thick30.csv"))
    ap.add_argument("--figure", default=os.path.join(ROOT, "docs", "figures", "accuracy_domain30.png"))
    ap.add_argument("--thickness-figure", default=os.path.join(ROOT, "docs", "figures", "accuracy_thickness48.png"))
    ap.add_argument("--coordination-figure", default=os.path.join(ROOT, "docs", "figures", "accuracy_coordination48.png"))
    ap.add_argument(
        "--archive",
        default=os.path.join(ROOT, "data", "accuracy", "domain_summaries"),
        help="keeps every summary read (NAME/seedK.json) and supplies those whose work directory is gone; '' for none",
    )
    a = ap.parse_args()
    global ARCHIVE
    ARCHIVE = a.archive or None
    rs = rows(a.paper, a.work)
    for size in (32, 48):  # 64 is optional
        if sum(1 for s, *_ in rs if s == size) < 2:
            sys.exit(f"fewer than two {size} x {size} analyses: run `ssdem run pipelines/domain{size}.json --jobs 2` first")
    OUT_CSV, OUT_FIG = a.csv, a.figure
    for f in (OUT_CSV, OUT_FIG):
        os.makedirs(os.path.dirname(os.path.abspath(f)), exist_ok=True)
    with open(OUT_CSV, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["size", "thickness", "seed", "source", "n_silica", "n_detached", "abrasion_time"] + [k for k, _, _ in METRICS] + ["decay_fit_r2", "upper_mass"])
        # upper_mass empty: the first body's own mass (MODEL.md's choice)
        groups = [(30, None, rs)] + [(v[3], None, thickness_rows(a.work, v)) for v in THICKNESSES]
        groups += [(v[3], v[4], thickness_rows(a.work, v)) for v in WALL_MASSES]
        groups += [(v[3], None, thickness_rows(a.work, v)) for v in BONDED + BONDED_BOXES + BONDED_THICK64]
        for t, mass, group in groups:
            for size, seed, src, s in group:
                w.writerow([size, t, seed, src, s["n_silica"], s["n_detached"], s["abrasion_time"]] + [s.get(k) for k, _, _ in METRICS] + [s.get("decay_fit_r2"), mass if mass else ""])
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
    # the sintered material against the thickness: every 48 x 48 sample with its
    # coordination under the surface (from its compact.h5)
    # (thickness, coordination, summary, group label, seed)
    # (the coordination is kept in the archived summary, COORDINATION, once measured)
    samples = []
    for name, t, label in [("domain48", 30, "checked every 50 steps")] + [(v[0], v[3], "checked every 50 steps") for v in THICKNESSES] + [(v[0], v[3], "bonded at one pressure") for v in BONDED]:
        got = []
        for seed, s in load_set(a.work, name, 338).items():
            snap = os.path.join(a.work, name, f"seed{seed}", "compact.h5")
            if os.path.exists(snap):
                s[COORDINATION] = bottom_coordination(snap)
                archive(name, seed, s)
            if COORDINATION in s:
                got.append((t, s[COORDINATION], s, label, seed, name))
        # a thickness enters with two samples or more, as everywhere in the study (a lone
        # sample of a new thickness would steer the thickness slope alone)
        if len(got) >= 2:
            samples += got
    if len(samples) >= 4:
        print("\nCoordination 2–12 R above the first body's bottom (mean ± s.e.):")
        for name in dict.fromkeys(x[5] for x in samples):
            v = np.array([x[1] for x in samples if x[5] == name])
            print(f"  {name}: {v.mean():.3f} ± {v.std(ddof=1) / math.sqrt(len(v)):.3f} ({len(v)} samples, {v.min():.3f} … {v.max():.3f})")
        # the regression separates coordination and thickness only over two thicknesses or more
        fittable = lambda group: len(group) > 3 and len({x[0] for x in group}) > 1
        old = [x for x in samples if x[3] == "checked every 50 steps"]
        if fittable(old):
            print("\nDamage against the coordination and the thickness, bodies unloaded with checks every 50 steps:")
            fits = coordination_regression(old)
            for name in dict.fromkeys(x[5] for x in samples if x[3] == "bonded at one pressure"):
                group = [x for x in samples if x[5] == name]
                if len(group) >= 2:
                    title = f"That fit, on the samples of {name} (bonded at one pressure), which it did not see:"
                    predicted(fits, group, old, title)
        if any(x[3] == "bonded at one pressure" for x in samples) and fittable(samples):
            print("\nThe same regression, all samples:")
            coordination_regression(samples)
    # bodies bonded at one pressure: the thicknesses against each other, and each against
    # the same loose samples unloaded with checks every 50 steps (paired)
    bonded = {}
    for v in BONDED:
        got = {seed: s for _, seed, _, s in thickness_rows(a.work, v)}
        if len(got) >= 2:
            bonded[v[3]] = got
            if v[4] is None:  # no run of these loose samples with checks every 50 steps
                continue
            before = own_run(a.work, rs, v[4])
            print(f"\n48 × 48, {v[3]} thick: bonded at one pressure against the same loose samples unloaded with checks every 50 steps (paired)")
            paired_table("one pressure", "every 50 steps", got, before, 48)
    # each thicker body against 30, and against the next thinner one
    thick = sorted(bonded)
    pairs = [(t, thick[0]) for t in thick[1:]] + [(b, a_) for a_, b in zip(thick[1:], thick[2:])]
    for t, ref in pairs:
        print(f"\n48 × 48, bonded at one pressure: first body {t} thick against {ref} (({t} − {ref}) / {ref})")
        table(f"{t} thick", f"{ref} thick", list(bonded[t].values()), list(bonded[ref].values()), 48, 48)
    if len(thick) > 2:
        thickness_trend(bonded)
        thickness_limit(bonded)
    # the box sizes again, bodies bonded at one pressure: each larger box against its own
    # loose samples unloaded with checks every 50 steps (paired), and 48 x 48 against it
    bonded_boxes = {48: bonded[30]} if 30 in bonded else {}
    for v in BONDED_BOXES:
        name, size, nd = v[:3]
        got = {seed: s for _, seed, _, s in thickness_rows(a.work, v)}
        if len(got) < 2:
            continue
        smaller = max(bonded_boxes, default=None)
        bonded_boxes[size] = got
        if v[4] is not None:
            before = own_run(a.work, rs, v[4], size, nd)
            print(f"\n{size} × {size}, 30 thick: bonded at one pressure against the same loose samples unloaded with checks every 50 steps (paired)")
            paired_table("one pressure", "every 50 steps", got, before, size)
        for ref in dict.fromkeys(x for x in (48, smaller) if x is not None and x in bonded_boxes and x != size):
            print(f"\nBonded at one pressure: {ref} × {ref} against {size} × {size} (({ref} − {size}) / {size})")
            table(f"{ref} × {ref}", f"{size} × {size}", list(bonded_boxes[ref].values()), list(got.values()), ref, size)
    # the thickness at the default box, 64 x 64: 30 against 70 there, and pooled with 48 x 48
    # (the default against the thickest body, so that the reference is the larger scene)
    thick64 = {}
    for v in BONDED_THICK64:
        size, t = v[1], v[3]
        got = {seed: s for _, seed, _, s in thickness_rows(a.work, v)}
        # the thinner bodies of that box are BONDED_BOXES' (v[4] names them)
        if len(got) < 2 or size not in bonded_boxes:
            continue
        thick64[t] = got
        print(f"\n{size} × {size}, bonded at one pressure: first body 30 thick against {t} ((30 − {t}) / {t})")
        table("30 thick", f"{t} thick", list(bonded_boxes[size].values()), list(got.values()), size, size)
        if t in bonded and 30 in bonded:
            pooled = pooled_table(f"(30 − {t}) / {t}", [(48, list(bonded[30].values()), list(bonded[t].values())), (size, list(bonded_boxes[size].values()), list(got.values()))])
            larger = max(bonded_boxes)
            if larger > size:
                ra, rb = list(bonded_boxes[size].values()), list(bonded_boxes[larger].values())
                box = {key: r for key, _, per_area in METRICS if (r := relative_of(ra, rb, key, per_area, size, larger))}
                thick_ref = list(got.values())
                cov = {
                    key: shared_covariance(ra, rb, thick_ref, key, per_area, size, larger, pooled[key][3][size])
                    for key, _, per_area in METRICS
                    if key in pooled and key in box
                }
                combined_table(f"{size} × {size} × 30 against {larger} × {larger} × {t}", box, pooled, cov)
    if len(bonded_boxes) > 1:
        print("\nMean depth of the broken joints below a threshold (R), bodies bonded at one pressure:")
        excess_table([(f"{size} × {size}", list(got.values())) for size, got in sorted(bonded_boxes.items())])
    # the surface references and the crack depths below them, set by set
    print("\nBetween-sample scatter of the surface references and of the crack depths (R), mean (s.d.):")
    sets = [(f"{size} × {size} × 30", [s for sz, _, _, s in rs if sz == size]) for size in sizes]
    sets += [(f"48 × 48 × {t}", by_thickness[t]) for t in done if t != 30]
    sets += [(f"48 × 48 × {t}, bonded at one pressure", list(got.values())) for t, got in sorted(bonded.items())]
    sets += [(f"{size} × {size} × 30, bonded at one pressure", list(got.values())) for size, got in sorted(bonded_boxes.items()) if size != 48]
    sets += [(f"64 × 64 × {t}, bonded at one pressure", list(got.values())) for t, got in sorted(thick64.items())]
    depth_scatter_table(sets)
    # the wall's mass against the body's thickness: each variant against the same samples
    # under their own wall (paired)
    own = {30: own_run(a.work, rs, "domain48"), 50: own_run(a.work, rs, "domain48t50")}
    by_mass = {}
    for v in WALL_MASSES:
        got = {seed: s for _, seed, _, s in thickness_rows(a.work, v)}
        if len(got) >= 2:
            by_mass[v[3]] = (v[4], v[5], got)
            print(f"\n48 × 48, {v[3]} thick: upper-wall mass {v[4]:,.0f} against the same samples under their own wall (paired)")
            paired_table(f"wall {v[4]:,.0f}", "own wall", got, own[v[3]], 48)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(18, 3.4))
    for ax, (key, label, per_area) in zip(axes, METRICS):
        for size, colour in zip(sizes, ["tab:blue", "tab:orange", "tab:green"]):
            v = np.array([value(s, key, per_area, size) for sz, _, _, s in rs if sz == size])
            if np.isfinite(v).sum() < 2:
                continue
            x = np.full(len(v), float(size)) + np.linspace(-1.5, 1.5, len(v))
            ax.plot(x, v, "o", color=colour, alpha=0.6, ms=4)
            ax.errorbar([size + 3], [np.nanmean(v)], yerr=[np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum())], fmt="s", color="k", capsize=3)
        for size, got in bonded_boxes.items():
            v = np.array([value(s, key, per_area, size) for s in got.values()])
            if np.isfinite(v).sum() < 2:
                continue
            x = np.full(len(v), float(size)) + np.linspace(-1.5, 1.5, len(v))
            ax.plot(x, v, "D", color="tab:red", mfc="none", alpha=0.7, ms=4)
            lab = "bonded at one pressure (§6c, §6e)" if key == "n_cracks" and size == min(bonded_boxes) else None
            ax.errorbar([size - 3], [np.nanmean(v)], yerr=[np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum())], fmt="D", color="tab:red", capsize=3, label=lab)
        if bonded_boxes and key == "n_cracks":
            ax.legend(fontsize=7)
        ax.set_xticks(sorted(set(sizes) | set(bonded_boxes)))
        ax.set_xlabel("lx = ly (R)")
        ax.set_title(label, fontsize=9)
    fig.suptitle("LayerOfLittle at N_d = 150 per 1024 R², thickness 30: samples, and mean ± s.e. (black: the pressure checked every 50 steps)", fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT_FIG, dpi=120)
    written = [OUT_CSV, OUT_FIG]
    if len(by_thickness) > 1:
        # damage per area and the time to reach the state against the first body's thickness
        panels = [
            ("n_broken", "broken joints per R²", True),
            ("n_cracks", "cracks per R²", True),
            ("decay_length_ml", "decay length, max. likelihood (R)", False),
            ("abrasion_time", "abrasion time to the state", False),
        ]
        fig, axes = plt.subplots(1, len(panels), figsize=(14.5, 3.4))
        for ax, (key, label, per_area) in zip(axes, panels):
            for t in done:
                v = np.array([value(s, key, per_area, 48) for s in by_thickness[t]])
                ax.plot(np.full(len(v), float(t)) + np.linspace(-0.8, 0.8, len(v)), v, "o", color="tab:blue", alpha=0.5, ms=4)
                ax.errorbar([t + 2], [v.mean()], yerr=[v.std(ddof=1) / math.sqrt(len(v))], fmt="s", color="k", capsize=3)
            for t, (mass, other, got) in by_mass.items():
                v = np.array([value(s, key, per_area, 48) for s in got.values()])
                ax.plot(np.full(len(v), float(t)) + np.linspace(-0.8, 0.8, len(v)), v, "^", color="tab:red", alpha=0.5, ms=4)
                ax.errorbar([t + 3.5], [v.mean()], yerr=[v.std(ddof=1) / math.sqrt(len(v))], fmt="^", color="tab:red", capsize=3, label=f"{t} thick under the {other}-thick body's wall" if key == "n_cracks" else None)
            for t, got in bonded.items():
                v = np.array([value(s, key, per_area, 48) for s in got.values()])
                ax.plot(np.full(len(v), float(t)) + np.linspace(-0.8, 0.8, len(v)), v, "D", color="tab:green", mfc="none", alpha=0.7, ms=4)
                ax.errorbar([t - 3.5], [v.mean()], yerr=[v.std(ddof=1) / math.sqrt(len(v))], fmt="D", color="tab:green", capsize=3, label="bonded at one pressure (§6c)" if key == "n_cracks" and t == min(bonded) else None)
            # the default box, 64 x 64, bonded alike: 30 thick (BONDED_BOXES) and thicker
            at64 = ({30: bonded_boxes[64]} if 64 in bonded_boxes else {}) | thick64
            for t, got in at64.items() if len(at64) > 1 else ():
                v = np.array([value(s, key, per_area, 64) for s in got.values()])
                ax.plot(np.full(len(v), float(t)) + np.linspace(-0.8, 0.8, len(v)), v, "s", color="tab:purple", mfc="none", alpha=0.7, ms=4)
                ax.errorbar([t + 3.5], [np.nanmean(v)], yerr=[np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum())], fmt="s", color="tab:purple", capsize=3, label="64 × 64, bonded at one pressure (§6h)" if key == "n_cracks" and t == 30 else None)
            if (by_mass or bonded) and key == "n_cracks":
                ax.legend(fontsize=7)
            ax.set_xticks(sorted(set(done) | set(bonded)))
            ax.set_xlabel("first-body thickness (R)")
            ax.set_title(label, fontsize=9)
        fig.suptitle("48 × 48 (64 × 64: purple), LayerOfLittle at N_d = 150 per 1024 R²: samples, and mean ± s.e. (black: the pressure checked every 50 steps)", fontsize=9)
        fig.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(a.thickness_figure)), exist_ok=True)
        fig.savefig(a.thickness_figure, dpi=120)
        written.append(a.thickness_figure)
    if len(samples) >= 4 and len({x[0] for x in samples}) > 1:
        # damage against the coordination under the surface, by thickness and protocol
        # (not redrawn from a single thickness: the samples restored from the CSV have no
        # coordination, and the committed figure keeps them)
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        colours = {20: "tab:purple", 30: "tab:blue", 40: "tab:orange", 50: "tab:green", 70: "tab:brown"}
        for ax, (key, label) in zip(axes, [("n_broken", "broken joints per R²"), ("n_cracks", "cracks per R²")]):
            for t in sorted(colours):
                for proto, marker in [("checked every 50 steps", "o"), ("bonded at one pressure", "D")]:
                    pts = [(x[1], value(x[2], key, True, 48)) for x in samples if x[0] == t and x[3] == proto]
                    if pts:
                        c, y = zip(*pts)
                        filled = marker == "o"
                        ax.plot(c, y, marker, ls="", color=colours[t], mfc=colours[t] if filled else "none", ms=5, label=f"{t} thick, {proto}")
            ax.set_xlabel("joints per sphere 2–12 R above the first body's bottom")
            ax.set_title(label, fontsize=9)
        axes[1].legend(fontsize=6.5)
        fig.suptitle("48 × 48, LayerOfLittle at N_d = 338: damage against the sintered body's coordination", fontsize=10)
        fig.tight_layout()
        fig.savefig(a.coordination_figure, dpi=120)
        written.append(a.coordination_figure)
    print(f"\nwrote {', '.join(written)}")


if __name__ == "__main__":
    main()
