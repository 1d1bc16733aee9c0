#!/usr/bin/env python3
"""Compare the depth profiles of several analyze outputs on one figure.

Usage::

    python3 scripts/compare_profiles.py A.h5 B.h5 ... --label "A" --label "B" ... -o OUT.png

Each input is an ``ssdem analyze`` output (``/ssdem/analysis``). Left: attached
silica particles per unit volume against height h; right: broken joints per
unit volume, semi-log, with each run's SSD thickness, decay length and N_bj in
the legend. Labels default to the file names. Only h5py, numpy and matplotlib
(Agg) are used; the inputs are opened read-only.
"""

import argparse
import json
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--label", action="append", default=[])
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    labels = a.label + a.inputs[len(a.label):]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.3))
    for path, label in zip(a.inputs, labels):
        try:
            with h5py.File(path, "r") as f:
                g = f["/ssdem/analysis"]
                h, rho, b = g["h"][...], g["particle_density"][...], g["broken_density"][...]
                s = json.loads(g["summary"][()])
        except (OSError, KeyError) as e:
            sys.exit(f"compare_profiles: {path}: not an analyze output ({e})")
        lam = s.get("decay_length")
        extra = f"N_bj {s['n_broken']}, SSD {s['ssd_thickness']:.1f}" + (f", decay {lam:.2f}" if lam else "")
        ax1.plot(h, rho, label=label)
        ax2.plot(h, np.where(b > 0, b, np.nan), marker="o", markersize=3, label=f"{label}: {extra}")
    ax1.set(xlabel="height h (R)", ylabel="attached particles per R³", title=a.title or "attached silica")
    ax2.set(xlabel="depth h (R)", ylabel="broken joints per R³", yscale="log", xlim=(0, 25), title="broken joints")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=130)
    print(a.out)


if __name__ == "__main__":
    main()
