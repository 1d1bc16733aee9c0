#!/usr/bin/env python3
"""Collect the paper study's results into small JSON files that are committed.

Usage::

    python3 scripts/paper_collect.py [WORKDIR] [--out DIR]

WORKDIR (default ``work/paper``) holds the outputs of ``ssdem run
pipelines/paper.json``: ``seed<k>/<case>/abrade.h5`` and the analyze summaries
``seed<k>/<case>/at_detached_150.json`` and ``at_time_30000.json``. For each
case and seed, ``DIR/<case>/seed<k>.json`` (default ``data/paper``) gets:

- ``at_detached``, ``at_time``: the two ``ssdem analyze --json`` summaries
  (the FORMAT.md keys, the depth profiles and ``at``), at ``detached_point``
  (``--at-detached``, default 150) and ``time_point`` (``--at-time``, 3e4);
- ``series``: abrasion time, N_d and N_bj from ``/ssdem/series`` of abrade.h5
  (rows from the start of abrasion on), thinned to at most 600 rows;
- ``rates``: the detachment and broken-joint rates of the two regimes that
  scripts/paper_verdicts.py judges (first regime: abrasion time 0 to
  ``FIRST_END``; second: ``SECOND_START`` to ``SECOND_END``), by least squares
  on the series rows in each window, and the abrasion time at which N_d first
  reached ``detached_point`` and, in ``time_to``, each of ``THRESHOLDS``;
- ``run``: steps, final abrasion time, final N_d and N_bj, the spheres, and the
  snapshot's provenance command; ``blew_up`` (step, abrasion time) when the
  abrasion stopped on a numerical blow-up. Such a run has no ``abrade.h5`` but
  an ``abrade.blowup.h5`` whose milestones are exact states from before the
  blow-up: they are analysed with ``ssdem analyze --at-*`` into
  ``at_*.from_blowup.{h5,json}``, and ``at_time`` is null when the blow-up came
  first.

The windows are fixed here, before any result is seen, and are the same for
every case: the paper gives no numbers for its two regimes.
Only h5py, numpy and the standard library are used.
"""

import argparse
import json
import os
import subprocess
import sys

import h5py
import numpy as np

CASES = ["DiscreteBig", "LayerOfLittle", "DiscreteLittle", "LayerOfBig"]
FIRST_END = 2000.0
SECOND_START = 10000.0
SECOND_END = 30000.0
MAX_ROWS = 600
THRESHOLDS = [25, 50, 100, 150, 200, 300, 1000]


def first_time(t, nd, q):
    """Abrasion time of the first series row with N_d >= q (None if never)."""
    i = np.nonzero(nd >= q)[0]
    return float(t[i[0]]) if len(i) else None


def slope(t, y, lo, hi):
    """Least-squares slope of y against t over lo <= t <= hi (None with < 3 rows)."""
    m = (t >= lo) & (t <= hi)
    if m.sum() < 3:
        return None
    return float(np.polyfit(t[m], y[m], 1)[0])


def series_of(path):
    with h5py.File(path, "r") as f:
        st = f["/ssdem/state"].attrs
        start_step = int(st["abrade_start_step"])
        start_time = float(st["abrade_start_time"])
        s = f["/ssdem/series"]
        step = s["step"][...]
        keep = step >= start_step
        t = s["time"][...][keep] - start_time
        d = s["detached"][...][keep]
        b = s["broken"][...][keep]
        n = int(f["/particles/all/species"].shape[0])
        species = f["/particles/all/species"][...]
        cmd = f["/ssdem/provenance"].attrs["command"]
        cmd = cmd.decode() if isinstance(cmd, bytes) else str(cmd)
        final = {
            "step": int(st["step"]),
            "abrasion_time": float(st["time"]) - start_time,
            "n_spheres": n,
            "n_silica": int((species == 0).sum()),
            "n_abrasive": int((species == 1).sum()),
            "n_tool": int((species == 2).sum()),
            "abrade_start_step": start_step,
            "command": cmd,
        }
    return t, d, b, final


def collect(work, out, at_d, at_t, ssdem):
    written = 0
    seeds = sorted(
        int(e[4:]) for e in os.listdir(work) if e.startswith("seed") and e[4:].isdigit()
    )
    if not seeds:
        sys.exit(f"paper_collect: {work}: no seed<k> directories (run ssdem run pipelines/paper.json first)")
    for case in CASES:
        for k in seeds:
            d = os.path.join(work, f"seed{k}", case)
            need = [os.path.join(d, x) for x in ("abrade.h5", f"at_detached_{at_d}.json", f"at_time_{at_t:g}.json")]
            blown = os.path.join(d, "abrade.blowup.h5")
            blew_up = None
            if not os.path.exists(need[0]) and os.path.exists(blown):
                # the abrasion blew up: keep what it reached before (its milestones are exact)
                need[0] = blown
                with h5py.File(blown, "r") as f:
                    st = f["/ssdem/state"].attrs
                    blew_up = {"step": int(st["step"]),
                               "abrasion_time": float(st["time"]) - float(st["abrade_start_time"])}
                for name, flag, value in ((f"at_detached_{at_d}", "--at-detached", str(at_d)),
                                          (f"at_time_{at_t:g}", "--at-time", f"{at_t:g}")):
                    js = os.path.join(d, name + ".from_blowup.json")
                    h5 = os.path.join(d, name + ".from_blowup.h5")
                    if flag == "--at-time" and blew_up["abrasion_time"] < at_t:
                        continue  # the blow-up came first
                    if not os.path.exists(js):
                        r = subprocess.run([ssdem, "analyze", blown, "-o", h5, "--json", js, flag, value, "--force"],
                                           capture_output=True, text=True)
                        if r.returncode != 0:
                            print(f"paper_collect: seed {k} {case}: {r.stderr.strip()}", file=sys.stderr)
                    need[1 if flag == "--at-detached" else 2] = js
                print(f"paper_collect: seed {k} {case}: the abrasion blew up at abrasion time "
                      f"{blew_up['abrasion_time']:.0f}; kept what it reached before", file=sys.stderr)
            if not os.path.exists(need[0]) or not os.path.exists(need[1]):
                print(f"paper_collect: seed {k} {case}: missing {need[0]} or {need[1]}; skipped", file=sys.stderr)
                continue
            t, nd, nb, final = series_of(need[0])
            final["blew_up"] = blew_up
            final["n_detached"] = int(nd[-1])
            final["n_broken"] = int(nb[-1])
            reached = np.nonzero(nd >= at_d)[0]
            rates = {
                "first_window": [0.0, FIRST_END],
                "second_window": [SECOND_START, SECOND_END],
                "detach_first": slope(t, nd, 0.0, FIRST_END),
                "detach_second": slope(t, nd, SECOND_START, SECOND_END),
                "broken_first": slope(t, nb, 0.0, FIRST_END),
                "broken_second": slope(t, nb, SECOND_START, SECOND_END),
                "time_to_detached": float(t[reached[0]]) if len(reached) else None,
                "time_to": {str(q): first_time(t, nd, q) for q in THRESHOLDS},
            }
            stride = max(1, int(np.ceil(len(t) / MAX_ROWS)))
            idx = np.unique(np.r_[np.arange(0, len(t), stride), len(t) - 1])
            doc = {
                "case": case,
                "seed": k,
                "detached_point": at_d,
                "time_point": at_t,
                "at_detached": json.load(open(need[1])),
                "at_time": json.load(open(need[2])) if os.path.exists(need[2]) else None,
                "series": {
                    "abrasion_time": [round(float(x), 3) for x in t[idx]],
                    "detached": [int(x) for x in nd[idx]],
                    "broken": [int(x) for x in nb[idx]],
                },
                "rates": rates,
                "run": final,
            }
            os.makedirs(os.path.join(out, case), exist_ok=True)
            path = os.path.join(out, case, f"seed{k}.json")
            tmp = path + ".tmp"
            with open(tmp, "w") as f:
                json.dump(doc, f, indent=1)
                f.write("\n")
            os.replace(tmp, path)
            written += 1
            print(path)
    if written == 0:
        sys.exit("paper_collect: nothing collected")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("work", nargs="?", default=os.path.join(root, "work", "paper"))
    ap.add_argument("--out", default=os.path.join(root, "data", "paper"))
    ap.add_argument("--at-detached", type=int, default=150, help="the N_d of the analysis (at_detached_N.json)")
    ap.add_argument("--at-time", type=float, default=30000.0, help="the abrasion time of the analysis (at_time_T.json)")
    ap.add_argument("--ssdem", default=os.path.join(root, "target", "release", "ssdem"), help="the binary that analyses a blown-up run's milestones")
    a = ap.parse_args()
    collect(a.work, a.out, a.at_detached, a.at_time, a.ssdem)


if __name__ == "__main__":
    main()
