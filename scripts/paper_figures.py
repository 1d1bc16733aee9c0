#!/usr/bin/env python3
"""Figures 7-10 of Iordanoff et al. (2008) from the paper study's HDF5 files.

Usage::

    python3 scripts/paper_figures.py [WORKDIR] [--out DIR]

WORKDIR (default ``work/paper``) holds ``seed<k>/<case>/abrade.h5`` (the
``/ssdem/series``) and the analyze outputs ``at_detached_150.h5`` and
``at_time_30000.h5`` (``/ssdem/analysis``), written by ``ssdem run
pipelines/paper.json``. Every figure shows the ensemble over the seeds found:
the mean as a line and the range (min to max) as a band. PNG files go to DIR
(default ``docs/figures``):

``paper_fig7.png``   N_d and N_bj against abrasion time, four cases: the whole
                     run, and (below) up to the time every run reached N_d = 300.
                     In the whole-run panels (here and in Fig. 8) the band ends
                     with the shortest run, and each longer run goes on as a thin
                     line.
``paper_fig8.png``   N_bj against N_d, four cases (whole run, and N_d <= 300),
                     with the ideal line of slope 5 (the paper's mean joints
                     per particle), the sample's own joints per particle, and
                     half of it (every joint of the sample broken).
``paper_fig9.png``   LayerOfLittle at abrasion time 3e4 (left) and at N_d = 150
                     (right): attached-particle density (curve 1) and
                     broken-joint density (curve 2) against height h, roughness
                     part and SSD extent marked.
``paper_fig10.png``  Broken-joint density against depth h, semi-log, four cases
                     at N_d = 150.

Only h5py, numpy, matplotlib (Agg) and the standard library are used.
"""

import argparse
import json
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from paper_collect import CASES, series_of  # noqa: E402  (scripts/, beside this file)

COLORS = {"DiscreteBig": "C3", "LayerOfLittle": "C0", "DiscreteLittle": "C2", "LayerOfBig": "C1"}
DPI = 130
AT_DETACHED = 150
AT_TIME = 30000.0


def seeds(work):
    out = sorted(int(e[4:]) for e in os.listdir(work) if e.startswith("seed") and e[4:].isdigit())
    if not out:
        sys.exit(f"paper_figures: {work}: no seed<k> directories")
    return out


def series(path):
    """Abrasion time, N_d and N_bj of a run (the rows from the start of abrasion on)."""
    t, d, b, _ = series_of(path)
    return t, d.astype(float), b.astype(float)


def analysis(path):
    with h5py.File(path, "r") as f:
        a = f["/ssdem/analysis"]
        summary = json.loads(a["summary"][()])
        return {
            "h": a["h"][...],
            "particle": a["particle_density"][...],
            "broken": a["broken_density"][...],
            "crack": a["crack_density"][...],
            "summary": summary,
        }


def save(fig, out, name):
    """Lays out, writes and closes fig as out/name; returns the path."""
    fig.tight_layout()
    path = os.path.join(out, name)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def band(ax, x, ys, color, label, log=False):
    """Mean line and min-max band of curves ys (rows) sampled on x."""
    ys = np.asarray(ys, dtype=float)
    mean = np.nanmean(ys, axis=0)
    lo, hi = np.nanmin(ys, axis=0), np.nanmax(ys, axis=0)
    if log:
        mean = np.where(mean > 0, mean, np.nan)
        lo = np.where(lo > 0, lo, np.nan)
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, linewidth=0)
    ax.plot(x, mean, color=color, label=label, linewidth=1.6)


def ensemble(ax, curves, color, label, cap=None, n=400):
    """The runs' curves (x, y), x rising, as `band` over the range every run covers (up to
    `cap` where given): from the latest start, since before a run's first point there is
    nothing to draw (N_d starts at N_d0, the spheres that were never bonded). Without a cap, the part of each run past the shortest run's
    end is drawn too, as a thin line, so that no run is cut: the mean and the band stop
    where a run stops, since beyond it they would be over the runs still going. Returns the
    x where the band ends."""
    common = min(x[-1] for x, _ in curves)
    top = common if cap is None else min(common, cap)
    grid = np.linspace(max(x[0] for x, _ in curves), top, n)
    band(ax, grid, [np.interp(grid, x, y) for x, y in curves], color, label)
    if cap is None:
        for x, y in curves:
            if x[-1] > common:
                g = np.linspace(common, x[-1], n)
                ax.plot(g, np.interp(g, x, y), color=color, linewidth=0.7, alpha=0.7)
                if not getattr(ax, "_ssdem_tail", False):  # one legend entry, in no case's colour
                    ax.plot([], [], color="0.4", linewidth=0.7, label="thin: one run, past the shortest")
                    ax._ssdem_tail = True
    return top


def legend(ax, **kw):
    """The axes' legend, with the entry for the thin lines of `ensemble` (if any) last."""
    h, l = ax.get_legend_handles_labels()
    order = sorted(range(len(l)), key=lambda i: l[i].startswith("thin:"))
    ax.legend([h[i] for i in order], [l[i] for i in order], **kw)


def runs(work, ks, case, name):
    """The existing files `name` of `case` over the seeds ks; for a run that blew up,
    abrade.blowup.h5 and the analyses of its milestones (NAME.from_blowup.h5)."""
    out = []
    for k in ks:
        p = os.path.join(work, f"seed{k}", case, name)
        stem, ext = os.path.splitext(p)
        alt = os.path.join(os.path.dirname(p), "abrade.blowup.h5") if name == "abrade.h5" else stem + ".from_blowup" + ext
        if os.path.exists(p):
            out.append(p)
        elif os.path.exists(alt):
            out.append(alt)
    return out


def fig7(work, ks, out, zoom_nd=300):
    """Top: the whole run. Bottom: up to the time the slowest run reached N_d = zoom_nd."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    data = {c: [series(p) for p in runs(work, ks, case=c, name="abrade.h5")] for c in CASES}
    reach = [t[np.argmax(d >= zoom_nd)] for ser in data.values() for t, d, _ in ser if (d >= zoom_nd).any()]
    # with no run at N_d = zoom_nd, the lower row shows the common part of the runs
    t_zoom = max(reach) if reach else np.inf
    for row, tmax_cap in ((0, None), (1, t_zoom)):
        a1, a2 = axes[row]
        for case in CASES:
            ser = data[case]
            if not ser:
                continue
            lab = f"{case} ({len(ser)} seeds)"
            ensemble(a1, [(t, d) for t, d, _ in ser], COLORS[case], lab, tmax_cap)
            ensemble(a2, [(t, b) for t, _, b in ser], COLORS[case], lab, tmax_cap)
        total = sum(len(ser) for ser in data.values())
        part = ("whole run" if tmax_cap is None
                else f"until every run has N_d ≥ {zoom_nd}" if len(reach) == total
                else f"until N_d ≥ {zoom_nd} in the {len(reach)} of {total} runs that reach it" if reach
                else f"none at N_d = {zoom_nd}: common part")
        a1.set(xlabel="abrasion time t (T)", ylabel="detached particles N_d", title=f"Fig. 7: detachment ({part})")
        a2.set(xlabel="abrasion time t (T)", ylabel="broken joints N_bj", title=f"Fig. 7: broken joints ({part})")
        if tmax_cap is not None and reach:
            a1.axhline(150, color="k", linestyle=":", linewidth=1, label="N_d = 150 (Fig. 10)")
            a1.set_ylim(0, zoom_nd * 1.6)
        for a in (a1, a2):
            a.grid(alpha=0.3)
            legend(a, fontsize=8)
    return save(fig, out, "paper_fig7.png")


def fig8(work, ks, out, zoom_nd=300):
    """Left: the whole run; right: up to N_d = zoom_nd, where the paper compares the cases."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    data = {c: [series(p) for p in runs(work, ks, c, "abrade.h5")] for c in CASES}
    jpp = [analysis(p)["summary"]["joints_per_particle"] for c in CASES
           for p in runs(work, ks, c, f"at_detached_{AT_DETACHED}.h5")]
    for ax, cap in ((axes[0], None), (axes[1], zoom_nd)):
        nmax = 0.0
        for case in CASES:
            ser = data[case]
            if not ser:
                continue
            curves = []
            for _, d, b in ser:
                # N_d is non-decreasing; take the largest N_bj seen at each N_d
                dd, first = np.unique(d, return_index=True)
                last = np.r_[first[1:] - 1, len(d) - 1]
                curves.append((dd, b[last]))
            ensemble(ax, curves, COLORS[case], f"{case} ({len(ser)} seeds)", cap, n=200)
            nmax = max(nmax, max(d[-1] for _, d, _ in ser) if cap is None else min(cap, min(d[-1] for _, d, _ in ser)))
        x = np.linspace(0, nmax, 2)
        ax.plot(x, 5 * x, "k--", linewidth=1, label="ideal, slope 5 (paper)")
        if jpp:
            j = float(np.mean(jpp))
            ax.plot(x, j * x, "k:", linewidth=1, label=f"slope {j:.2f} (these samples' joints per particle)")
            ax.plot(x, 0.5 * j * x, "k-.", linewidth=1, label=f"slope {0.5 * j:.2f} (every joint of the sample broken)")
        part = "whole run" if cap is None else f"N_d ≤ {cap}"
        ax.set(xlabel="detached particles N_d", ylabel="broken joints N_bj", title=f"Fig. 8: broken joints against detachment ({part})")
        ax.grid(alpha=0.3)
        legend(ax, fontsize=7)
    return save(fig, out, "paper_fig8.png")


def common_grid(profiles):
    n = max(len(p["h"]) for p in profiles)
    ref = max(profiles, key=lambda p: len(p["h"]))["h"]

    def pad(v):
        return np.r_[v, np.full(n - len(v), np.nan)]

    return ref, pad


def profile_panel(ax, prof, title):
    """Curves 1 and 2 of Fig. 9 with the roughness part and the SSD extent, on ax."""
    h, pad = common_grid(prof)
    band(ax, h, [pad(p["particle"]) for p in prof], "C0", "curve 1: attached silica particles per unit volume")
    ax2 = ax.twinx()
    band(ax2, h, [pad(p["broken"]) for p in prof], "C3", "curve 2: broken joints per unit volume")
    rough = np.array([p["summary"]["roughness_thickness"] for p in prof])
    ssd = np.array([p["summary"]["ssd_thickness"] for p in prof])
    bulk = np.mean([p["summary"]["bulk_density"] for p in prof])
    sd = (lambda x: x.std(ddof=1)) if len(prof) > 1 else (lambda x: 0.0)
    ax.axhline(bulk, color="C0", linestyle=":", linewidth=1)
    ax.axvspan(0, rough.mean(), color="0.85", zorder=0, label=f"roughness part, {rough.mean():.1f} ± {sd(rough):.1f}")
    top = rough.mean() + ssd.mean()
    ax.axvspan(rough.mean(), top, color="C3", alpha=0.07, zorder=0, label=f"SSD thickness, {ssd.mean():.1f} ± {sd(ssd):.1f}")
    ax.set(xlabel="height h above the lowest attached silica centre (R)", ylabel="attached particles per R³", title=title)
    ax2.set_ylabel("broken joints per R³", color="C3")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center right")
    ax.set_xlim(0, max(h[-1], 1.0))
    ax.title.set_fontsize(9)


def fig9(work, ks, out, case="LayerOfLittle"):
    """Left: the paper's point, t = AT_TIME. Right: the same profiles at N_d = AT_DETACHED."""
    at_t = [analysis(p) for p in runs(work, ks, case, f"at_time_{AT_TIME:g}.h5")]
    at_d = [analysis(p) for p in runs(work, ks, case, f"at_detached_{AT_DETACHED}.h5")]
    if not at_t and not at_d:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
    if at_t:
        profile_panel(axes[0], at_t, f"Fig. 9: {case} at t = {AT_TIME:g} ({len(at_t)} seeds; paper: bulk 0.15, roughness 4, SSD 14)")
    if at_d:
        profile_panel(axes[1], at_d, f"{case} at N_d = {AT_DETACHED} ({len(at_d)} seeds)")
    return save(fig, out, "paper_fig9.png")


def fig10(work, ks, out):
    fig, ax = plt.subplots(figsize=(6.6, 4.6))
    for case in CASES:
        prof = [analysis(p) for p in runs(work, ks, case, f"at_detached_{AT_DETACHED}.h5")]
        if not prof:
            continue
        h, pad = common_grid(prof)
        # the sub-surface fit (h >= h_r), and the fit from h = 0 through the roughness part
        sub = [p["summary"].get("ssd_decay_length") for p in prof]
        sub = [x for x in sub if x is not None]
        lam = [p["summary"]["decay_length"] for p in prof if p["summary"]["decay_length"] is not None]
        lab = case
        if sub:
            lab += f": decay length {np.mean(sub):.1f} from h_r"
            lab += f" ({np.mean(lam):.1f} from 0)" if lam else ""
        elif lam:
            lab += f": decay length {np.mean(lam):.1f}"
        band(ax, h, [pad(p["broken"]) for p in prof], COLORS[case], lab, log=True)
    ax.set_yscale("log")
    ax.axvspan(5, 15, color="0.9", zorder=0, label="depths 5-15")
    ax.set(xlabel="depth h (R)", ylabel="broken joints per R³", title=f"Fig. 10: damage against depth at N_d = {AT_DETACHED}")
    ax.set_xlim(0, 20)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save(fig, out, "paper_fig10.png")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("work", nargs="?", default=os.path.join(root, "work", "paper"))
    ap.add_argument("--out", default=os.path.join(root, "docs", "figures"))
    ap.add_argument("--at-detached", type=int, default=150)
    ap.add_argument("--at-time", type=float, default=30000.0)
    a = ap.parse_args()
    global AT_DETACHED, AT_TIME
    AT_DETACHED, AT_TIME = a.at_detached, a.at_time
    os.makedirs(a.out, exist_ok=True)
    ks = seeds(a.work)
    for f in (fig7, fig8, fig9, fig10):
        p = f(a.work, ks, a.out)
        if p:
            print(p)


if __name__ == "__main__":
    main()
