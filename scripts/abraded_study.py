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
  - for the samples also analysed at N_d = 338 (at_detached_338.json, or domain_study.py's
    archive), the same difference at one N_d, so that the effect of the offset shows.

Run: .venv/bin/python scripts/abraded_study.py [--work DIR] [--archive DIR] [-k 168,229]
     [--reference 70]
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
        for f in (os.path.join(work, name, f"seed{seed}", f"at_detached_{nd}.json"),
                  os.path.join(archive or "", name, f"seed{seed}.json")):
            if os.path.exists(f):
                got[seed] = json.load(open(f))
                break
    return got


def mean_se(v):
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.3g}"
    return f"{v.mean():.3g} ± {v.std(ddof=1) / math.sqrt(len(v)):.2g}"


def difference(va, vb):
    """'rel (lo … hi)' and the verdict of a against b, or None with fewer than two a side."""
    if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) < 2:
        return None
    rel, lo, hi, _, _ = ds.compare(va, vb)
    return rel, lo, hi


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--archive", default=os.path.join(ROOT, "data", "accuracy", "domain_summaries"),
                    help="keeps every summary read (NAME/abraded_K/seedS.json); '' for none")
    ap.add_argument("-k", default="168,229", help="the counts N_d - N_d0 to compare at")
    ap.add_argument("--reference", type=float, default=70.0, help="the thickness the others are compared with")
    ap.add_argument("--pipelines", default=",".join(v[0] for v in ds.BONDED),
                    help="the thickness pipelines (names in domain_study.py's BONDED, or NAME:SIDE:THICKNESS)")
    a = ap.parse_args()
    archive = a.archive or None
    known = {v[0]: (v[1], v[2], v[3]) for v in ds.BONDED}
    sets = []
    for spec in a.pipelines.split(","):
        name, *rest = spec.split(":")
        side, nd, t = (int(rest[0]), None, float(rest[1])) if rest else known[name]
        sets.append((name, side, nd, t))
    for k in [int(x) for x in a.k.split(",")]:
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
                va = [ds.value(x, key, per_area, side) for x in got.values()]
                vb = [ds.value(x, key, per_area, rside) for x in rgot.values()]
                d = difference(va, vb)
                if d is None:
                    print(f"| {label} | (fewer than two samples a side) | | | | |")
                    continue
                rel, lo, hi = d
                ok = "yes" if lo > -0.10 and hi < 0.10 else "no"
                oa = [ds.value(x, key, per_area, side) for x in one_a.values()]
                ob = [ds.value(x, key, per_area, rside) for x in one_b.values()]
                o = difference(oa, ob)
                ocells = f"{o[0]:+.1%} | {o[1]:+.1%} … {o[2]:+.1%}" if o else "– | –"
                print(f"| {label} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {ok} | {ocells} |")


if __name__ == "__main__":
    main()
