#!/usr/bin/env python3
"""Verdicts on the paper's seven findings, computed from the ensemble of runs.

Usage::

    python3 scripts/paper_verdicts.py [DATA] [--markdown docs/paper.md] [--figures docs/figures]

DATA (default ``data/paper``) holds ``<case>/seed<k>.json`` written by
scripts/paper_collect.py. For each of MODEL.md's seven findings the script
prints the measured numbers, the criterion, and ``agree`` or ``disagree``.
With ``--markdown`` it also writes the report (figures, verdict table, the
numbers per case) to that file; docs/paper.md is generated this way, never
typed.

The criteria are fixed here, in code, before the results are read, and are not
tuned to agree. The paper gives no numbers for most findings, so each is given
a measurable form:

1. Two regimes. The detachment rate over abrasion time 0-2e3 (first regime)
   exceeds twice the rate over 1e4-3e4 (second) for every case in >= 4 of the
   5 seeds; and the spread between cases (coefficient of variation of the four
   case means) is smaller in the first regime than in the second ("the same
   behaviour whatever the abrasive", then "rates set by the abrasive").
2. DiscreteBig's second-regime detachment rate is the highest of the four in
   >= 4 of 5 seeds, and the Discrete case of each size detaches faster than
   the LayerOf case of that size in >= 4 of 5 seeds ("more abrasive density,
   slower detachment").
3. N_bj grows with N_d: Spearman's rank correlation of N_bj with N_d over
   each run's series is >= 0.9 in every run.
4. LayerOfLittle at abrasion time 3e4: ensemble means of bulk density within
   10 % of 0.15, roughness thickness within 25 % of 4 and SSD thickness within
   25 % of 14.
5. Exponential decay at N_d = 150: the fit of ln(broken-joint density) against
   depth over the sub-surface has a positive finite decay length and R² >= 0.8
   in >= 4 of 5 seeds of every case.
6. Big abrasive, 2-10x more damage at depths 5-15 (N_d = 150): the ratio of the
   ensemble-mean broken joints per unit volume over 5 <= h < 15, big to little
   at the same abrasive density (DiscreteBig/DiscreteLittle,
   LayerOfBig/LayerOfLittle), lies in [2, 10] for both pairs.
7. Density drives the detachment rate, size drives SSD: with main effects as
   mean log ratios over the 2 x 2 design, |density effect| > |size effect| on
   the second-regime detachment rate, and |size effect| > |density effect| on
   the damage at depths 5-15 (N_d = 150).

Supplementary verdicts 1b, 2b and 7b, defined after the first runs showed that
every sample is consumed (N_d in the thousands) long before abrasion time 1e4,
so that the fixed time windows of 1, 2 and 7 measure an emptied gap: the same
criteria with the regimes measured in detachment progress instead of time,
first regime N_d0 -> 50 (rate (50 - N_d0) / t_50, N_d0 the spheres that never bonded and
count as detached from the start), second N_d 50 -> 150 (rate
100 / (t_150 - t_50)), the stretch over which the paper compares the cases.
They are printed beside the fixed verdicts, never instead of them.

Supplementary verdict 5b, defined on 2026-12-22 after a review found that the
decay fits of 5 run from h = 0, through the roughness part and the first bin's
loose debris (LayerOfBig seed 3: decay length 73.6, R² 0.001): the same
criterion on the summaries' sub-surface fits, `ssd_decay_length` and
`ssd_decay_fit_r2`, over the broken joints at h >= h_r. Printed beside 5,
never instead of it.

Only numpy and the standard library are used.
"""

import argparse
import json
import math
import os
import sys

import numpy as np

CASES = ["DiscreteBig", "LayerOfLittle", "DiscreteLittle", "LayerOfBig"]
SIZE = {"DiscreteBig": "big", "LayerOfBig": "big", "DiscreteLittle": "little", "LayerOfLittle": "little"}
DENSITY = {"DiscreteBig": "discrete", "DiscreteLittle": "discrete", "LayerOfBig": "layer", "LayerOfLittle": "layer"}
MAJORITY = 4  # of 5 seeds


def load(data):
    runs = {c: [] for c in CASES}
    for c in CASES:
        d = os.path.join(data, c)
        if not os.path.isdir(d):
            continue
        for name in sorted(os.listdir(d)):
            if name.startswith("seed") and name.endswith(".json"):
                with open(os.path.join(d, name)) as f:
                    runs[c].append(json.load(f))
    for c in CASES:
        runs[c].sort(key=lambda r: r["seed"])
    if not any(runs.values()):
        sys.exit(f"paper_verdicts: {data}: no <case>/seed<k>.json (run scripts/paper_collect.py)")
    return runs


def mean_se(x):
    x = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return float("nan"), float("nan"), 0
    se = x.std(ddof=1) / math.sqrt(len(x)) if len(x) > 1 else float("nan")
    return float(x.mean()), float(se), len(x)


def fmt(m, se, digits=3):
    if not math.isfinite(m):
        return "n/a"
    if math.isfinite(se):
        return f"{m:.{digits}g} ± {se:.{digits - 1}g}"
    return f"{m:.{digits}g}"


def spearman(x, y):
    rx = np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(float)
    ry = np.argsort(np.argsort(y, kind="stable"), kind="stable").astype(float)
    # average ranks for ties
    def avg(v, r):
        out = r.copy()
        for val in np.unique(v):
            m = v == val
            out[m] = r[m].mean()
        return out

    rx, ry = avg(np.asarray(x), rx), avg(np.asarray(y), ry)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def damage_5_15(summary):
    p = summary["profiles"]
    h = np.asarray(p["h"], dtype=float)
    b = np.asarray(p["broken_density"], dtype=float)
    m = (h >= 5) & (h < 15)
    return float(b[m].mean()) if m.any() else float("nan")


def by_seed(runs, case, f):
    return {r["seed"]: f(r) for r in runs[case]}


def detached_at_start(r):
    """N_d0: the spheres already detached when the abrasion started (never bonded)."""
    n0 = (r.get("at_detached") or {}).get("n_detached_at_abrade_start")
    return n0 if n0 is not None else r["series"]["detached"][0]


def progress_rate(r, lo, hi):
    """Detachment rate from N_d = lo to N_d = hi (lo = 0: from the start, where N_d0 spheres
    that never bonded are detached already, so that the abrasion detached hi - N_d0)."""
    tt = r["rates"].get("time_to", {})
    t_hi = tt.get(str(hi))
    t_lo = 0.0 if lo == 0 else tt.get(str(lo))
    n_lo = detached_at_start(r) if lo == 0 else lo
    if t_hi is None or t_lo is None or t_hi <= t_lo or hi <= n_lo:
        return None
    return (hi - n_lo) / (t_hi - t_lo)


def window_rate(r, key):
    """The collected least-squares rate `key` over its window, or None when the run's series
    ends before the window does (a run cut short by a blow-up): a slope over part of the
    window is another quantity."""
    lo, hi = r["rates"]["second_window" if key.endswith("_second") else "first_window"]
    end = r["series"]["abrasion_time"][-1]
    if end < hi - 0.01 * (hi - lo):
        return None
    return r["rates"][key]


def verdicts(runs, progress=False):
    out = []
    if progress:
        rate1 = {c: by_seed(runs, c, lambda r: progress_rate(r, 0, 50)) for c in CASES}
        rate2 = {c: by_seed(runs, c, lambda r: progress_rate(r, 50, 150)) for c in CASES}
    else:
        rate2 = {c: by_seed(runs, c, lambda r: window_rate(r, "detach_second")) for c in CASES}
        rate1 = {c: by_seed(runs, c, lambda r: window_rate(r, "detach_first")) for c in CASES}
    seeds = sorted({r["seed"] for c in CASES for r in runs[c]})

    # 1. two regimes
    lines, ok_cases = [], True
    for c in CASES:
        hits = [k for k in rate1[c] if rate1[c][k] is not None and rate2[c].get(k) is not None and rate1[c][k] > 2 * rate2[c][k]]
        ratios = [rate1[c][k] / rate2[c][k] for k in rate1[c] if rate1[c][k] is not None and rate2[c].get(k) not in (None, 0)]
        m, se, _ = mean_se(ratios)
        lines.append(f"{c}: first {fmt(*mean_se(rate1[c].values())[:2])} /T, second {fmt(*mean_se(rate2[c].values())[:2])} /T, ratio {fmt(m, se)}, > 2 in {len(hits)} of {len(rate1[c])}")
        ok_cases &= len(hits) >= min(MAJORITY, len(rate1[c])) and len(rate1[c]) > 0

    def cv(rates):
        means = [mean_se(rates[c].values())[0] for c in CASES if rates[c]]
        means = [x for x in means if math.isfinite(x)]
        return float(np.std(means) / np.mean(means)) if len(means) > 1 and np.mean(means) != 0 else float("nan")

    cv1, cv2 = cv(rate1), cv(rate2)
    lines.append(f"spread between cases (CV of the case means): first regime {cv1:.2f}, second {cv2:.2f}")
    out.append((1, "Two regimes: a fast start whatever the abrasive, then rates set by the abrasive",
                "first-regime rate > 2 × second in ≥ 4/5 seeds of every case, and CV between cases smaller in the first regime",
                lines, ok_cases and cv1 < cv2))

    # 2. DiscreteBig fastest; density slows detachment
    top = 0
    for k in seeds:
        vals = {c: rate2[c].get(k) for c in CASES}
        if all(v is not None for v in vals.values()) and max(vals, key=vals.get) == "DiscreteBig":
            top += 1
    pairs = []
    for disc, lay in (("DiscreteBig", "LayerOfBig"), ("DiscreteLittle", "LayerOfLittle")):
        n = sum(1 for k in seeds if rate2[disc].get(k) is not None and rate2[lay].get(k) is not None and rate2[disc][k] > rate2[lay][k])
        pairs.append((disc, lay, n))
    lines = [f"second-regime rates (N_d per T): " + ", ".join(f"{c} {fmt(*mean_se(rate2[c].values())[:2])}" for c in CASES),
             f"DiscreteBig highest in {top} of {len(seeds)} seeds"]
    lines += [f"{d} > {l} in {n} of {len(seeds)} seeds" for d, l, n in pairs]
    t150 = ", ".join(f"{c} {fmt(*mean_se([r['rates']['time_to_detached'] for r in runs[c]])[:2])}" for c in CASES)
    lines.append(f"abrasion time to N_d = 150: {t150}")
    need = min(MAJORITY, len(seeds))
    out.append((2, "DiscreteBig detaches fastest; more abrasive density, slower detachment",
                "DiscreteBig's second-regime rate highest in ≥ 4/5 seeds, and Discrete > LayerOf at each size in ≥ 4/5 seeds",
                lines, top >= need and all(n >= need for _, _, n in pairs)))

    # 3. N_bj grows with N_d
    rhos = []
    for c in CASES:
        for r in runs[c]:
            s = r["series"]
            rhos.append((c, r["seed"], spearman(np.array(s["detached"]), np.array(s["broken"]))))
    worst = min(rhos, key=lambda x: x[2] if math.isfinite(x[2]) else -2)
    ratio150 = ", ".join(
        f"{c} {fmt(*mean_se([r['at_detached']['n_broken'] / max(1, r['at_detached']['n_detached']) for r in runs[c]])[:2])}"
        for c in CASES)
    jpp = mean_se([r["at_detached"]["joints_per_particle"] for c in CASES for r in runs[c]])
    lines = [f"Spearman ρ(N_bj, N_d): min {worst[2]:.3f} ({worst[0]} seed {worst[1]}), median {np.median([x[2] for x in rhos]):.3f} over {len(rhos)} runs",
             f"N_bj / N_d at N_d = 150: {ratio150} (ideal: joints per particle {fmt(*jpp[:2])}; paper 5)"]
    out.append((3, "N_bj grows with N_d", "Spearman ρ ≥ 0.9 in every run", lines,
                all(math.isfinite(x[2]) and x[2] >= 0.9 for x in rhos)))

    # 4. LayerOfLittle numbers at t = 3e4
    ll = [r["at_time"] for r in runs["LayerOfLittle"] if r["at_time"] is not None]
    bulk = mean_se([s["bulk_density"] for s in ll])
    rough = mean_se([s["roughness_thickness"] for s in ll])
    ssd = mean_se([s["ssd_thickness"] for s in ll])
    lines = [f"LayerOfLittle, t = 3e4, {bulk[2]} seeds: bulk density {fmt(*bulk[:2])} (paper 0.15), roughness {fmt(*rough[:2])} (paper 4), SSD thickness {fmt(*ssd[:2])} (paper 14)"]
    ok4 = abs(bulk[0] - 0.15) <= 0.015 and abs(rough[0] - 4) <= 1.0 and abs(ssd[0] - 14) <= 3.5
    out.append((4, "Bulk density ≈ 0.15; roughness ≈ 4; SSD ≈ 14 (LayerOfLittle)",
                "means within 10 % (bulk) and 25 % (roughness, SSD) of the paper's values", lines, ok4))

    # 5. exponential decay (5b: fitted over the sub-surface alone)
    out.append(decay_verdict(runs, "ssd_" if progress else ""))

    # 6. big abrasive: 2-10x more damage at depths 5-15
    dmg = {c: mean_se([damage_5_15(r["at_detached"]) for r in runs[c]]) for c in CASES}
    lines = ["broken joints per R³ over 5 ≤ h < 15 at N_d = 150: " + ", ".join(f"{c} {fmt(*dmg[c][:2])}" for c in CASES)]
    ok6 = True
    for big, little in (("DiscreteBig", "DiscreteLittle"), ("LayerOfBig", "LayerOfLittle")):
        ratio = dmg[big][0] / dmg[little][0] if dmg[little][0] > 0 else float("inf")
        lines.append(f"{big} / {little}: {ratio:.2f}")
        ok6 &= 2.0 <= ratio <= 10.0
    out.append((6, "Big abrasive: 2–10× more damage at depths 5–15", "both big/little ratios of the ensemble means in [2, 10]",
                lines, ok6))

    # 7. density drives detachment, size drives SSD
    def effects(values):
        v = {c: values[c] for c in CASES}
        if any(not (math.isfinite(x) and x > 0) for x in v.values()):
            return float("nan"), float("nan")
        lg = {c: math.log(x) for c, x in v.items()}
        density = 0.5 * ((lg["DiscreteBig"] - lg["LayerOfBig"]) + (lg["DiscreteLittle"] - lg["LayerOfLittle"]))
        size = 0.5 * ((lg["DiscreteBig"] - lg["DiscreteLittle"]) + (lg["LayerOfBig"] - lg["LayerOfLittle"]))
        return density, size

    rd, rs = effects({c: mean_se(rate2[c].values())[0] for c in CASES})
    dd, ds = effects({c: dmg[c][0] for c in CASES})
    lines = [f"detachment rate (second regime): density effect {rd:+.2f}, size effect {rs:+.2f} (mean log ratios)",
             f"damage at depths 5-15: density effect {dd:+.2f}, size effect {ds:+.2f}"]
    out.append((7, "Abrasive density drives detachment rate; abrasive size drives SSD",
                "|density| > |size| effect on the detachment rate, and |size| > |density| effect on the damage at 5–15",
                lines, abs(rd) > abs(rs) and abs(ds) > abs(dd)))
    if progress:
        note = {5: " (fitted over the sub-surface alone, h ≥ h_r: `ssd_decay_length`, `ssd_decay_fit_r2`)"}
        note.update(dict.fromkeys((1, 2, 7), " (regimes by detachment progress: N_d0→50 and 50→150)"))
        out = [(f"{v[0]}b", v[1], v[2] + note[v[0]], v[3], v[4]) for v in sorted(out, key=lambda v: v[0]) if v[0] in note]
    return out


def decay_verdict(runs, prefix):
    """Finding 5 on the decay fits of the summaries' keys `{prefix}decay_length` and
    `{prefix}decay_fit_r2` at N_d = 150 (a summary without them counts as no fit)."""
    lines, ok = [], True
    for c in CASES:
        ss = [r["at_detached"] for r in runs[c]]
        lam_of = [s.get(prefix + "decay_length") for s in ss]
        r2_of = [s.get(prefix + "decay_fit_r2") for s in ss]
        good = [1 for lam, r2 in zip(lam_of, r2_of)
                if lam is not None and math.isfinite(lam) and lam > 0 and r2 is not None and r2 >= 0.8]
        lam = mean_se([x for x in lam_of if x is not None])
        r2 = mean_se([x for x in r2_of if x is not None])
        lines.append(f"{c}: decay length {fmt(*lam[:2])}, R² {fmt(*r2[:2])}, fit good in {len(good)} of {len(ss)}")
        ok &= len(ss) > 0 and len(good) >= min(MAJORITY, len(ss))
    return (5, "Broken-joint density decays exponentially with depth",
            "decay length > 0 and R² ≥ 0.8 in ≥ 4/5 seeds of every case (N_d = 150)", lines, ok)


def case_table(runs):
    rows = ["| case | seeds | spheres | t to N_d = 150 | N_bj at N_d = 150 | SSD thickness (N_d = 150) | decay length (R²) | N_d at t = 3e4 | N_bj at t = 3e4 | roughness (t = 3e4) | SSD thickness (t = 3e4) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in CASES:
        rs = runs[c]
        if not rs:
            continue
        a = [r["at_detached"] for r in rs]
        b = [r["at_time"] for r in rs if r["at_time"] is not None]
        rows.append("| " + " | ".join([
            c, str(len(rs)), f"{int(np.mean([r['run']['n_spheres'] for r in rs]))}",
            fmt(*mean_se([r["rates"]["time_to_detached"] for r in rs])[:2]),
            fmt(*mean_se([s["n_broken"] for s in a])[:2]),
            fmt(*mean_se([s["ssd_thickness"] for s in a])[:2]),
            f"{fmt(*mean_se([s['decay_length'] for s in a if s['decay_length'] is not None])[:2])} ({fmt(*mean_se([s['decay_fit_r2'] for s in a if s['decay_fit_r2'] is not None])[:2], 2)})",
            fmt(*mean_se([s["n_detached"] for s in b])[:2]),
            fmt(*mean_se([s["n_broken"] for s in b])[:2]),
            fmt(*mean_se([s["roughness_thickness"] for s in b])[:2]),
            fmt(*mean_se([s["ssd_thickness"] for s in b])[:2]),
        ]) + " |")
    return rows


def cell(text):
    """Text for a Markdown table cell (a literal | would end the cell)."""
    return text.replace("|", "\\|")


def verdict_table(vs):
    rows = ["| # | the paper's finding | criterion | measured | verdict |", "|---|---|---|---|---|"]
    for num, finding, crit, ls, ok in vs:
        rows.append(f"| {num} | {cell(finding)} | {cell(crit)} | {cell('<br>'.join(ls))} | **{'agree' if ok else 'disagree'}** |")
    return rows


def markdown(runs, vs, extra, figures, path, discussion):
    rel = os.path.relpath(figures, os.path.dirname(os.path.abspath(path)) or ".")
    n_agree = sum(1 for v in vs if v[4])
    lines = ["# Reproducing Iordanoff et al. (2008): the four abrasive cases", "",
             "*Generated by `scripts/paper_verdicts.py --markdown docs/paper.md` from `data/paper/`; do not edit by hand.*", ""]
    lines += [f"## Verdicts: {n_agree} of {len(vs)} findings agree", "",
              "The criteria were fixed in `scripts/paper_verdicts.py` before the runs.", ""]
    lines += verdict_table(vs)
    lines += ["", f"## Supplementary verdicts: {sum(1 for v in extra if v[4])} of {len(extra)} agree", "",
              "Defined after the first runs showed every sample consumed before abrasion time 1e4 (see the discussion): "
              "findings 1, 2 and 7 with the two regimes measured in detachment progress (N_d0 → 50, 50 → 150) "
              "instead of the fixed time windows; and, defined on 2026-12-22 after a review found that the decay fits of 5 "
              "run from h = 0 through the roughness part and the first bin's loose debris, finding 5 on the fits over "
              "the sub-surface alone (h ≥ h_r). They do not replace the verdicts above.", ""]
    lines += verdict_table(extra)
    lines += ["", "## Numbers per case (mean ± standard error over the seeds)", ""] + case_table(runs)
    lines += ["", "## Figures (mean line, min–max band over the seeds)", ""]
    for name, cap in (("paper_fig7.png", "Fig. 7: N_d and N_bj against abrasion time"),
                      ("paper_fig8.png", "Fig. 8: N_bj against N_d, with the ideal slope"),
                      ("paper_fig9.png", "Fig. 9: LayerOfLittle depth profiles at t = 3e4"),
                      ("paper_fig10.png", "Fig. 10: broken-joint density against depth at N_d = 150")):
        lines += [f"![{cap}]({rel}/{name})", "", f"*{cap}.*", ""]
    if discussion and os.path.exists(discussion):
        lines += [open(discussion).read().rstrip(), ""]
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines).rstrip() + "\n")
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("data", nargs="?", default=os.path.join(root, "data", "paper"))
    ap.add_argument("--markdown")
    ap.add_argument("--figures", default=os.path.join(root, "docs", "figures"))
    ap.add_argument("--discussion", help="a Markdown file (set-up, cost, reasons for disagreements) placed after the figures")
    a = ap.parse_args()
    runs = load(a.data)
    vs = verdicts(runs)
    extra = verdicts(runs, progress=True)
    for num, finding, crit, ls, ok in vs + extra:
        print(f"{num}. {finding}")
        for l in ls:
            print(f"   measured: {l}")
        print(f"   criterion: {crit}")
        print(f"   verdict: {'agree' if ok else 'disagree'}")
    if a.markdown:
        markdown(runs, vs, extra, a.figures, a.markdown, a.discussion)
        print(a.markdown)


if __name__ == "__main__":
    main()
