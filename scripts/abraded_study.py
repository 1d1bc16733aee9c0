#!/usr/bin/env python3
"""Thicknesses compared at equal abrasion (issue 5, item 1d; docs/accuracy.md §6h).

N_d counts every detached sphere, including the N_d0 that never bonded in sintering and were
loose before the tool moved: about 0.5 % of a body, so more in a thicker one. At one N_d a
thicker body has therefore been abraded less. The thickness pipelines of 48 x 48 bodies
bonded at one pressure (domain_study.py's BONDED: domain48t30u1, domain48t50u1,
domain48t70u1, domain48t110u1) keep milestones where the abrasion itself had detached
N_d - N_d0 = K spheres (output.milestones_abraded) and analyse them
(work/NAME/seedS/at_abraded_K.json). This script reads those summaries, keeps each in
ARCHIVE/NAME/abraded_K/seedS.json (work/ is scratch; a sample whose directory is gone is
read from there) and prints, for each K:
  - per thickness: samples, N_d0, and each metric's mean ± standard error;
  - each thickness against the reference (70 thick by default): the relative difference of
    the means, its 90 % interval (Welch, delta method, as domain_study.py) and whether the
    whole interval lies inside ±10 %;
  - with --looks N (the same comparison looked at N times as samples were added), the
    --pool tables' intervals are widened for the N looks (Bonferroni: each one-sided test at 5 %/N, a
    two-sided level of 1 - 0.10/N), so that a verdict reached at the N-th look keeps its
    5 % error rate however the earlier looks came out;
  - for the samples also analysed at N_d = 338 (at_detached_338.json, or domain_study.py's
    archive), the same difference at one N_d, so that the effect of the offset shows.

With --figure PNG it also draws the broken joints per R² of each thickness against N_d and
against N_d - N_d0 (mean over the samples, ± one standard error), and the differences from
the reference at the first K and at one N_d. The curves come from each sample's abrade.h5
series (the broken-joint count at the first row where N_d reaches each value), kept as
ARCHIVE/NAME/curves/seedS.csv so that they outlive the work directory.

With --power N,... it prints the chance that a fresh single-look study of N samples a side
shows each thickness within 10 % of the --pool group, or without one of the --reference
thickness alone (a seeded bootstrap from the measured samples; --widen undoes its (m-1)/m
bias of the spread).

With --pool 70,110 it also compares each other thickness with the samples of those
thicknesses taken together, a larger reference group, where they agree with each other.

Run: .venv/bin/python scripts/abraded_study.py [--work DIR] [--archive DIR] [-k 168,229]
     [--reference 70] [--pool 70,110] [--looks N] [--power N,... [--widen]] [--figure PNG]
"""

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import domain_study as ds  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# the metrics the figure's right panel shows
FIGURE_METRICS = ("n_broken", "n_cracks", "decay_length_ml", "crack_depth_p90")


def keep(archive, name, k, seed, summary):
    """Writes `summary` as archive/name/abraded_k/seedS.json (atomically, only when changed)."""
    if archive:
        ds.keep_json(os.path.join(archive, name, f"abraded_{k}", f"seed{seed}.json"), summary)


def load(work, archive, name, k):
    """Seed -> summary at N_d - N_d0 = k of pipeline `name`: from the work directory
    (archived as read), then from the archive for the seeds whose directory is gone."""
    got = {}
    for f in glob.glob(os.path.join(work, name, "seed*", f"at_abraded_{k}.json")):
        seed = int(os.path.basename(os.path.dirname(f))[4:])
        got[seed] = json.load(open(f))
        keep(archive, name, k, seed, got[seed])
    if archive:
        for f in glob.glob(os.path.join(archive, name, f"abraded_{k}", "seed*.json")):
            got.setdefault(int(os.path.basename(f)[4:-5]), json.load(open(f)))
    return dict(sorted(got.items()))


def at_one_nd(work, archive, name, nd, seeds):
    """The same seeds' summaries at N_d = nd (work directory, else domain_study.py's archive)."""
    got = {}
    for seed in seeds:
        places = [os.path.join(work, name, f"seed{seed}", f"at_detached_{nd}.json")]
        if archive:  # without one ('' or None), never a path relative to the current directory
            places.append(os.path.join(archive, name, f"seed{seed}.json"))
        for f in places:
            if os.path.exists(f):
                got[seed] = json.load(open(f))
                break
    return got


def curve_from_run(run):
    """(N_d0, detached, broken) of the sample in directory `run`, or None without its
    compact.h5 and abrade.h5: N_d0 from the abrade.h5's `abrade_start_detached` (else the
    last row of the compaction's series), and for each N_d from N_d0 to the last reached,
    the broken joints at the first series row of the abrasion where the detached count
    reached it."""
    import h5py

    compact, abrade = os.path.join(run, "compact.h5"), os.path.join(run, "abrade.h5")
    if not (os.path.exists(compact) and os.path.exists(abrade)):
        return None
    with h5py.File(compact, "r") as h:
        s = h["ssdem/series"]
        s0, d0 = int(s["step"][-1]), int(s["detached"][-1])
    with h5py.File(abrade, "r") as h:
        d0 = int(h["ssdem/state"].attrs.get("abrade_start_detached", d0))
        s = h["ssdem/series"]
        step, det, br = s["step"][:], s["detached"][:], s["broken"][:]
    keep = step >= s0
    det, br = det[keep], br[keep]
    nd = np.arange(d0, int(det.max()) + 1)
    first = np.searchsorted(np.maximum.accumulate(det), nd)
    return d0, nd, br[first]


def curves(work, archive, name):
    """Seed -> (N_d0, detached, broken) of pipeline `name`: from the work directory (kept as
    ARCHIVE/name/curves/seedS.csv), then from the archive for the seeds whose directory is
    gone."""
    got = {}
    for run in glob.glob(os.path.join(work, name, "seed*")):
        c = curve_from_run(run)
        if c is None:
            continue
        seed = int(os.path.basename(run)[4:])
        got[seed] = c
        if archive:
            text = f"# N_d0 = {c[0]}\ndetached,broken\n" + "".join(f"{a},{b}\n" for a, b in zip(c[1], c[2]))
            ds.keep_text(os.path.join(archive, name, "curves", f"seed{seed}.csv"), text)
    if archive:
        for f in glob.glob(os.path.join(archive, name, "curves", "seed*.csv")):
            seed = int(os.path.basename(f)[4:-4])
            if seed not in got:
                d0 = int(open(f).readline().split("=")[1])
                t = np.loadtxt(f, delimiter=",", skiprows=2, dtype=np.int64, ndmin=2)
                got[seed] = (d0, t[:, 0], t[:, 1])
    return dict(sorted(got.items()))


def mean_band(samples, shift, area):
    """x, mean and standard error of the broken joints per area over `samples` (lists of
    (N_d0, detached, broken)), at x = detached − N_d0 if `shift` else detached, where every
    sample has a value (so that the mean is of the same samples all along)."""
    xs = [(nd - d0 if shift else nd, br / area) for d0, nd, br in samples]
    lo, hi = max(x[0] for x, _ in xs), min(x[-1] for x, _ in xs)
    grid = np.arange(lo, hi + 1)
    v = np.full((len(xs), len(grid)), np.nan)
    for r, (x, y) in enumerate(xs):
        inside = (grid >= x[0]) & (grid <= x[-1])
        v[r, inside] = y[grid[inside] - x[0]]
    n = np.isfinite(v).sum(axis=0)
    m = np.nanmean(v, axis=0)
    se = np.nanstd(v, axis=0, ddof=1) / np.sqrt(np.maximum(n, 1))
    ok = n >= 2
    return grid[ok], m[ok], se[ok]


def figure(path, sets, curve_sets, diffs, k, nd, reference):
    """The figure of --figure: curves against N_d and N_d − N_d0, and the differences."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(16, 5.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, (name, side, _, t) in zip(colors, sets):
        samples = list(curve_sets.get(name, {}).values())
        if len(samples) < 2:
            continue
        for a, shift in zip(ax[:2], (False, True)):
            x, m, se = mean_band(samples, shift, side * side)
            a.plot(x, m, color=c, label=f"{t:g} thick ({len(samples)})")
            a.fill_between(x, m - se, m + se, color=c, alpha=0.25, lw=0)
    ax[0].axvline(nd, color="k", ls=":", lw=1)
    ax[0].set_xlabel("$N_d$, every detached sphere")
    ax[1].set_xlabel("$N_d - N_{d0}$, spheres detached by the abrasion")
    for kk in k:
        ax[1].axvline(kk, color="k", ls=":", lw=1)
    for a in ax[:2]:
        a.set_ylabel("broken joints per $R^2$")
        a.legend(loc="lower right", fontsize=8)
        a.grid(alpha=0.3)
    ax[0].set_title(f"at one $N_d$ (dotted: {nd})")
    ax[1].set_title("at equal abrasion (dotted: " + ", ".join(map(str, k)) + ")")
    labels = [label for _, label, _ in ds.METRICS if any(label == d[1] for d in diffs)]
    width = 0.8 / max(1, len({(d[0], d[2]) for d in diffs}))
    keys = sorted({(d[0], d[2]) for d in diffs})
    for o, (t, where) in enumerate(keys):
        for d in diffs:
            if (d[0], d[2]) != (t, where):
                continue
            y = labels.index(d[1]) + (o - (len(keys) - 1) / 2) * width
            col = colors[[s[3] for s in sets].index(t) % len(colors)]
            open_ = where == "one"
            ax[2].errorbar(100 * d[3], y, xerr=[[100 * (d[3] - d[4])], [100 * (d[5] - d[3])]],
                           fmt="s" if where == "pooled" else "o", color=col, mfc="white" if open_ else col, capsize=3)
    for t in sorted({d[0] for d in diffs}):
        col = colors[[s[3] for s in sets].index(t) % len(colors)]
        ax[2].plot([], [], "o", color=col, label=f"{t:g} thick")
    ax[2].plot([], [], "o", color="gray", label=f"at {k[0]} abraded")
    ax[2].plot([], [], "o", color="gray", mfc="white", label=f"at $N_d$ = {nd}")
    pooled = sorted({d[6] for d in diffs if d[2] == "pooled"})
    for label in pooled:
        ax[2].plot([], [], "s", color="gray", label=f"at {k[0]} abraded, from {label} together")
    ax[2].axvspan(-10, 10, color="green", alpha=0.08)
    ax[2].axvline(0, color="k", lw=0.8)
    ax[2].set_yticks(range(len(labels)))
    ax[2].set_yticklabels(labels, fontsize=8)
    ax[2].set_xlabel(f"difference from {reference:g} thick (%), 90 % interval" + (" (squares: from the pool)" if pooled else ""))
    ax[2].legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3)
    ax[2].grid(alpha=0.3, axis="x")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path + ".tmp.png", dpi=110)
    os.replace(path + ".tmp.png", path)


def mean_se(v):
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.3g}"
    return f"{v.mean():.3g} ± {v.std(ddof=1) / math.sqrt(len(v)):.2g}"


def level_of(looks):
    """The two-sided interval level for a verdict at the `looks`-th look (Bonferroni):
    0.90 at the first look, 1 - 0.10/looks after."""
    if looks < 1:
        raise ValueError(f"--looks: expected a count of at least 1, got {looks}")
    return 1.0 - 0.10 / looks


def level_label(level):
    """'90 %' or '96.7 %': an interval level as the tables print it."""
    return f"{level * 100:.3g} %"


def difference(va, vb, level=0.90):
    """(rel, lo, hi): the relative difference of a against b and its two-sided `level`
    interval, or None with fewer than two a side."""
    if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) < 2:
        return None
    rel, lo, hi, _, _ = ds.compare(va, vb, level)
    return rel, lo, hi


def values(summaries, key, per_area, side):
    """One metric of each summary (per area of a box of `side` where `per_area`)."""
    return [ds.value(x, key, per_area, side) for x in summaries]


def within_10(lo, hi):
    """The verdict of an interval: "yes" when it lies inside ±10 %."""
    return "yes" if lo > -0.10 and hi < 0.10 else "no"


def pooled_table(k, data, pool_t, diffs=None, level=0.90):
    """Prints, at K = k, each thickness not in `pool_t` against the samples of the
    thicknesses in `pool_t` taken together as one group (per-area metrics are compared per
    area, so the group's boxes must have the same side for the depths to be comparable):
    the relative difference of the means, its `level` interval (as `difference`) and whether it
    lies inside ±10 %. A group is only a fair reference where its thicknesses agree, which
    the tables against the reference show. With `diffs`, the figure's metrics are appended
    to it as (thickness, metric label, "pooled", rel, lo, hi, group label)."""
    group = [d for d in data if d[3] in pool_t]
    if len(group) < 2:
        return
    sides = {d[1] for d in group}
    label = " and ".join(f"{d[3]:g}" for d in group)
    for name, side, nd, t, got in data:
        if t in pool_t:
            continue
        n_ref = sum(len(d[4]) for d in group)
        print(f"\n{t:g} thick against {label} thick together ({n_ref} samples"
              f"{'' if len(sides) == 1 else ', boxes of different sides'}):\n")
        print(f"| metric | at {k} abraded | {level_label(level)} interval | within 10 % |")
        print("|---|---|---|---|")
        for key, mlabel, per_area in ds.METRICS:
            vb = [v for _, gside, _, _, g in group for v in values(g.values(), key, per_area, gside)]
            d = difference(values(got.values(), key, per_area, side), vb, level)
            if d is None:
                print(f"| {mlabel} | (fewer than two samples a side) | | |")
                continue
            rel, lo, hi = d
            print(f"| {mlabel} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {within_10(lo, hi)} |")
            if diffs is not None and key in FIGURE_METRICS:
                diffs.append((t, mlabel, "pooled", rel, lo, hi, label))


def widened(rows):
    """`rows` (samples × metrics) with each column's deviations from its mean scaled by
    sqrt(m / (m − 1)), m its finite values: a bootstrap from m samples otherwise draws a
    spread (m − 1)/m of the measured variance, so its power comes out a little optimistic.
    Missing values stay missing."""
    out = rows.copy()
    for c in range(rows.shape[1]):
        ok = np.isfinite(rows[:, c])
        m = ok.sum()
        if m >= 2:
            mu = rows[ok, c].mean()
            out[ok, c] = mu + (rows[ok, c] - mu) * math.sqrt(m / (m - 1))
    return out


def power_table(k, data, ref_t, ns, draws=2000, seed=1, widen=False):
    """Prints the planning figure of a fresh study at one look: for each n in `ns`, the
    chance that n new samples of each thickness not in `ref_t`, against n of the reference
    group (the samples of the thicknesses in `ref_t` together: the --pool group, or the
    --reference thickness alone), put the 90 % interval of each of the verdict's four
    metrics (FIGURE_METRICS), and of all four at once, inside ±10 %. It draws whole samples
    with replacement from those measured (a bootstrap, so the metrics keep their correlation
    within a sample), which assumes the measured means and spreads are the true ones; with
    `widen`, each side's spreads are first widened for the bootstrap's (m − 1)/m bias
    (`widened`)."""
    group = [d for d in data if d[3] in ref_t]
    if not group or sum(len(d[4]) for d in group) < 2:
        have = sum(len(d[4]) for d in group)
        print(f"\n(no power table: the reference group ({' and '.join(f'{t:g}' for t in ref_t)} thick) "
              f"has {have} sample{'' if have == 1 else 's'} at {k} abraded; it needs 2 or more)")
        return
    metrics = [m for m in ds.METRICS if m[0] in FIGURE_METRICS]
    label = " and ".join(f"{d[3]:g}" for d in group)
    what = "the pool" if len(group) > 1 else f"{label} thick"

    def rows_of(got, side):
        return np.array([[ds.value(x, key, per_area, side) for key, _, per_area in metrics] for x in got.values()])

    ref = np.vstack([rows_of(g, gside) for _, gside, _, _, g in group])
    if widen:
        ref = widened(ref)
    for name, side, nd, t, got in data:
        if t in ref_t:
            continue
        own = rows_of(got, side)
        if widen:
            own = widened(own)
        print(f"\nChance that a fresh study of n samples a side shows {t:g} thick within 10 % of {what} "
              f"at {k} abraded (90 % intervals, one look; {draws} bootstrap draws from {len(own)} and "
              f"{len(ref)} samples{', spreads widened by sqrt(m/(m-1))' if widen else ''}):\n")
        print("| n a side | " + " | ".join(label for _, label, _ in metrics) + " | all four |")
        print("|---|" + "---|" * (len(metrics) + 1))
        # a metric the summaries lack (fewer than two values a side) has no verdict: "–"
        known = [np.isfinite(own[:, m]).sum() >= 2 and np.isfinite(ref[:, m]).sum() >= 2 for m in range(len(metrics))]
        for n in ns:
            # a generator of its own per thickness and n: each figure is the same whichever
            # others the command asks for
            rng = np.random.default_rng([seed, int(round(t * 1000)), n])
            passed = np.zeros((draws, len(metrics)), dtype=bool)
            for r in range(draws):
                a = own[rng.integers(0, len(own), n)]
                b = ref[rng.integers(0, len(ref), n)]
                for m in range(len(metrics)):
                    d = difference(a[:, m], b[:, m]) if known[m] else None
                    passed[r, m] = d is not None and within_10(d[1], d[2]) == "yes"
            cells = [f"{p:.0%}" if ok else "–" for p, ok in zip(passed.mean(axis=0), known)]
            cells.append(f"{passed.all(axis=1).mean():.0%}" if all(known) else "–")
            print(f"| {n} | " + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--archive", default=os.path.join(ROOT, "data", "accuracy", "domain_summaries"),
                    help="keeps every summary read (NAME/abraded_K/seedS.json); '' for none")
    ap.add_argument("-k", default="168,229", help="the counts N_d - N_d0 to compare at")
    ap.add_argument("--reference", type=float, default=70.0, help="the thickness the others are compared with")
    ap.add_argument("--pool", default="",
                    help="thicknesses whose samples also serve together as one reference group "
                         "(e.g. 70,110, once they agree at equal abrasion): each other thickness "
                         "is compared with the group too")
    ap.add_argument("--looks", type=int, default=1,
                    help="how many times this comparison has been looked at, this look included: "
                         "the --pool tables' intervals become 1 - 0.10/N (Bonferroni); the tables against the "
                         "reference thickness and the figure keep 90 %%")
    ap.add_argument("--power", default="",
                    help="sample sizes n (e.g. 23,40,60): the chance that a fresh study of n a side, "
                         "against the --pool group (or, without one, the --reference thickness "
                         "alone), shows each metric within 10 %% (a bootstrap from the samples "
                         "measured, at the first -k)")
    ap.add_argument("--widen", action="store_true",
                    help="with --power: widen each side's spreads by sqrt(m/(m-1)) before drawing, "
                         "to undo the bootstrap's (m-1)/m bias")
    ap.add_argument("--figure", default=None, help="draws the curves and the differences into this PNG")
    ap.add_argument("--pipelines", default=",".join(v[0] for v in ds.BONDED),
                    help="the thickness pipelines (names in domain_study.py's BONDED, or NAME:SIDE:THICKNESS)")
    a = ap.parse_args()
    try:
        level = level_of(a.looks)
    except ValueError as e:
        ap.error(str(e))
    archive = a.archive or None
    known = {v[0]: (v[1], v[2], v[3]) for v in ds.BONDED}
    sets = []
    for spec in a.pipelines.split(","):
        name, *rest = spec.split(":")
        side, nd, t = (int(rest[0]), None, float(rest[1])) if rest else known[name]
        sets.append((name, side, nd, t))
    ks = [int(x) for x in a.k.split(",")]
    pool_t = [float(x) for x in a.pool.split(",") if x]
    if len(pool_t) == 1:
        raise SystemExit(f"--pool {a.pool}: a pool needs two thicknesses or more (for one thickness, use --reference {pool_t[0]:g})")
    diffs = []  # (thickness, metric label, "abraded" or "one", rel, lo, hi), at the first K
    for k in ks:
        data = [(name, side, nd, t, load(a.work, archive, name, k)) for name, side, nd, t in sets]
        data = [d for d in data if d[4]]
        print(f"\n## At N_d - N_d0 = {k} (spheres detached by the abrasion)\n")
        if not data:
            print("(no summaries at this state)")
            continue
        print("| thickness (n) | N_d0 | " + " | ".join(label for _, label, _ in ds.METRICS) + " |")
        print("|---|---|" + "---|" * len(ds.METRICS))
        for name, side, nd, t, got in data:
            s = list(got.values())
            nd0 = [x.get("n_detached_at_abrade_start", float("nan")) for x in s]
            cells = [mean_se([ds.value(x, key, per_area, side) for x in s]) for key, _, per_area in ds.METRICS]
            print(f"| {t:g} ({len(s)}) | {mean_se(nd0)} | " + " | ".join(cells) + " |")
        if len(pool_t) > 1:
            pooled_table(k, data, pool_t, diffs if k == ks[0] else None)
            if level != 0.90:
                pooled_table(k, data, pool_t, None, level)
            if a.power and k == ks[0]:
                power_table(k, data, pool_t, [int(x) for x in a.power.split(",")], widen=a.widen)
        elif a.power and k == ks[0]:
            power_table(k, data, [a.reference], [int(x) for x in a.power.split(",")], widen=a.widen)
        ref = [d for d in data if d[3] == a.reference]
        if not ref:
            continue
        rname, rside, rnd, rt, rgot = ref[0]
        for name, side, nd, t, got in data:
            if t == rt:
                continue
            print(f"\n{t:g} thick against {rt:g} thick (({t:g} − {rt:g}) / {rt:g}):\n")
            print(f"| metric | at {k} abraded | 90 % interval | within 10 % | the same samples at N_d = {nd} | 90 % interval |")
            print("|---|---|---|---|---|---|")
            one_a = at_one_nd(a.work, archive, name, nd, got) if nd else {}
            one_b = at_one_nd(a.work, archive, rname, rnd, rgot) if rnd else {}
            for key, label, per_area in ds.METRICS:
                d = difference(values(got.values(), key, per_area, side), values(rgot.values(), key, per_area, rside))
                if d is None:
                    print(f"| {label} | (fewer than two samples a side) | | | | |")
                    continue
                rel, lo, hi = d
                ok = within_10(lo, hi)
                o = difference(values(one_a.values(), key, per_area, side), values(one_b.values(), key, per_area, rside))
                if k == ks[0] and key in FIGURE_METRICS:
                    diffs.append((t, label, "abraded", rel, lo, hi))
                    if o:
                        diffs.append((t, label, "one", *o))
                ocells = f"{o[0]:+.1%} | {o[1]:+.1%} … {o[2]:+.1%}" if o else "– | –"
                print(f"| {label} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {ok} | {ocells} |")

    if a.figure:
        figure(a.figure, sets, {name: curves(a.work, archive, name) for name, _, _, _ in sets}, diffs, ks,
               next((nd for _, _, nd, _ in sets if nd), 338), a.reference)
        print(f"\nfigure: {a.figure}")


if __name__ == "__main__":
    main()
