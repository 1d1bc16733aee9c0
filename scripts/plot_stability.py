#!/usr/bin/env python3
"""Plot the stability map of `ssdem stability -o data/accuracy/stability.csv`.

    python scripts/plot_stability.py data/accuracy/stability.csv docs/figures/stability.png

Left: the largest stable dt against the sphere mass (log-log), per scheme and damping, with the
analytic estimate. Right: measured / estimated against the damping α.
"""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker


def main():
    src, out = sys.argv[1], sys.argv[2]
    rows = list(csv.DictReader(open(src)))
    by = defaultdict(list)
    for r in rows:
        by[(r["scheme"], float(r["alpha"]))].append(r)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = plt.cm.viridis
    alphas = sorted({float(r["alpha"]) for r in rows})
    for (scheme, alpha), rs in sorted(by.items()):
        m = [float(r["mass"]) for r in rs]
        dt = [float(r["measured_dt"]) for r in rs]
        c = colors(alphas.index(alpha) / max(1, len(alphas) - 1))
        style = "o-" if scheme == "verlet" else "x--"
        a.loglog(m, dt, style, color=c, label=f"{scheme} α={alpha}")
        if scheme == "verlet":
            a.loglog(m, [float(r["estimate_dt"]) for r in rs], ":", color=c, lw=1)
    a.axhline(0.1, color="red", lw=0.8)
    a.text(0.13, 0.102, "paper's dt = 0.1", color="red", fontsize=8)
    a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    a.set_xlabel("sphere mass M (= R³)")
    a.set_ylabel("largest stable dt / T")
    a.set_title("bonded FCC cluster: measured (markers), estimate (dotted)")
    a.legend(fontsize=6, ncol=2)
    for scheme, style in (("verlet", "o-"), ("euler", "x--")):
        pts = sorted((float(r["alpha"]), float(r["measured_over_estimate"])) for r in rows
                     if r["scheme"] == scheme and float(r["radius"]) == 1.0)
        b.plot([p[0] for p in pts], [p[1] for p in pts], style, label=scheme)
    b.axhline(1.0, color="k", lw=0.8)
    b.set_xlabel("contact damping α")
    b.set_ylabel("measured / estimated stable dt")
    b.set_title("the estimate is conservative; joints are undamped")
    b.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"{out}: {len(rows)} points")


if __name__ == "__main__":
    main()
