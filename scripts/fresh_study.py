#!/usr/bin/env python3
"""The fresh single-look thickness study (issue 5, item 1d; docs/accuracy.md §6i).

The earlier thickness samples were looked at four times as they came in (§6h), so their
verdict had to widen its intervals for the looks, and only the broken joints per area passed.
This study is fixed before it runs, on samples no look has seen:

  - pipelines/fresh48t30.json and fresh48t70.json, seeds 101-160 each: 60 bodies 48 x 48 x 30
    and 60 bodies 48 x 48 x 70, bonded at one pressure, the scene of domain48t30u1 and
    domain48t70u1 to the key, each abraded until it has itself detached 168 spheres;
  - the four metrics of §6h's verdict at N_d - N_d0 = 168: broken joints per R², cracks per R²,
    the ML decay length and the crack depth p90 below h_s;
  - one look, once all 120 samples are in: the relative difference of 30 thick against 70,
    its two-sided 90 % interval (Welch, delta method: abraded_study.difference), and for
    each metric "within 10 %" when the whole interval lies inside ±10 %.

So that the look stays single, this script prints no metric before every sample is archived:
`status` counts the samples, and `verdict` refuses until the count is complete.

Commands:
  run [--jobs N] [--ssdem BIN] [--max K]
      runs the samples not yet archived, in the fixed order (seed 101 at 70 then at 30,
      seed 102, ...), N at a time on one thread each (`ssdem run PIPELINE --seed S`, which
      resumes a killed sample from its checkpoint), and archives each sample's summary as
      ARCHIVE/NAME/seedS.json once its analysis is written;
  status
      archives the summaries already in the work directories, and prints the counts only;
  verdict
      the one look (refused before all 120 samples are archived).

Options: --work DIR (default work/), --archive DIR (default data/accuracy/fresh_summaries).
Run: .venv/bin/python scripts/fresh_study.py status
"""

import argparse
import concurrent.futures
import glob
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import abraded_study as ab  # noqa: E402
import domain_study as ds  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the study as fixed before it ran (docs/accuracy.md §6i): pipelines by thickness, the seeds,
# the box side, the state compared (N_d - N_d0) and the reference thickness
PIPELINES = {30: "fresh48t30", 70: "fresh48t70"}
SEEDS = list(range(101, 161))
SIDE = 48
ABRADED = 168
REFERENCE = 70
LEVEL = 0.90


def order():
    """Every sample of the study, (thickness, seed), in the order `run` takes them: both
    thicknesses grow together, so that an interrupted study stays balanced."""
    return [(t, s) for s in SEEDS for t in (REFERENCE, 30)]


def summary_path(work, t, seed):
    """Where `ssdem run` writes a sample's analysis."""
    return os.path.join(work, PIPELINES[t], f"seed{seed}", f"at_abraded_{ABRADED}.json")


def archived_path(archive, t, seed):
    """Where the study keeps a sample's analysis."""
    return os.path.join(archive, PIPELINES[t], f"seed{seed}.json")


def checked(path):
    """A sample's summary, refused with the file and the field named when it is not the
    state the study compares."""
    s = json.load(open(path))
    if s.get("n_abraded") != ABRADED:
        raise SystemExit(f"{path}: n_abraded is {s.get('n_abraded')!r}, expected {ABRADED} (the state §6i compares)")
    return s


def collect(work, archive):
    """Archives every finished sample found in `work` (atomically, only when changed), and
    returns {thickness: {seed: summary}} of the archive, checked."""
    for t in PIPELINES:
        for seed in SEEDS:
            f = summary_path(work, t, seed)
            if os.path.exists(f):
                ds.keep_json(archived_path(archive, t, seed), checked(f))
    got = {t: {} for t in PIPELINES}
    for t, name in PIPELINES.items():
        for f in glob.glob(os.path.join(archive, name, "seed*.json")):
            seed = int(os.path.basename(f)[4:-5])
            if seed not in SEEDS:
                raise SystemExit(f"{f}: seed {seed} is not one of the study's ({SEEDS[0]}-{SEEDS[-1]})")
            got[t][seed] = checked(f)
    return got


def status(got):
    """The counts, and no metric."""
    lines = [f"{t} thick ({PIPELINES[t]}): {len(got[t])} of {len(SEEDS)} samples archived" for t in sorted(got)]
    missing = [f"{t}:{s}" for t, s in order() if s not in got[t]]
    lines.append("complete: the verdict may be looked at" if not missing else f"next: {missing[0]} ({len(missing)} to run)")
    return "\n".join(lines)


def verdict(got):
    """The single look: each metric of 30 thick against 70 at N_d - N_d0 = 168."""
    short = [t for t in got if len(got[t]) < len(SEEDS)]
    if short:
        raise SystemExit("verdict refused: the study is fixed as one look at all its samples\n" + status(got))
    a = [got[30][s] for s in SEEDS]
    b = [got[REFERENCE][s] for s in SEEDS]
    out = [f"30 thick against {REFERENCE} thick at N_d - N_d0 = {ABRADED}, {len(a)} against {len(b)} samples "
           f"(({30} − {REFERENCE}) / {REFERENCE}, {LEVEL:.0%} intervals, one look):", "",
           "| metric | difference | 90 % interval | within 10 % |", "|---|---|---|---|"]
    passed = 0
    for key, label, per_area in ds.METRICS:
        if key not in ab.FIGURE_METRICS:
            continue
        rel, lo, hi = ab.difference(ab.values(a, key, per_area, SIDE), ab.values(b, key, per_area, SIDE), LEVEL)
        ok = ab.within_10(lo, hi)
        passed += ok == "yes"
        out.append(f"| {label} | {rel:+.1%} | {lo:+.1%} … {hi:+.1%} | {ok} |")
    out += ["", f"{passed} of {len(ab.FIGURE_METRICS)} metrics within 10 %"]
    return "\n".join(out)


def run_one(ssdem, work, t, seed):
    """One sample through its pipeline on one thread; its log beside its outputs."""
    pipeline = os.path.join(ROOT, "pipelines", f"{PIPELINES[t]}.json")
    cmd = [ssdem, "run", pipeline, "--seed", str(seed), "--threads", "1", "--quiet",
           "--workdir", os.path.join(work, PIPELINES[t])]
    return t, seed, subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)


def run(work, archive, ssdem, jobs, limit):
    """Runs the samples not yet archived, `jobs` at a time, archiving each as it ends."""
    got = collect(work, archive)
    todo = [(t, s) for t, s in order() if s not in got[t]][:limit]
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        for fut in concurrent.futures.as_completed([pool.submit(run_one, ssdem, work, t, s) for t, s in todo]):
            t, seed, p = fut.result()
            if p.returncode != 0:
                print(f"{t}:{seed} failed ({p.returncode}):\n{p.stdout[-2000:]}{p.stderr[-2000:]}", flush=True)
                continue
            ds.keep_json(archived_path(archive, t, seed), checked(summary_path(work, t, seed)))
            print(f"{t}:{seed} archived", flush=True)
    print(status(collect(work, archive)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["run", "status", "verdict"])
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--archive", default=os.path.join(ROOT, "data", "accuracy", "fresh_summaries"))
    ap.add_argument("--ssdem", default=os.path.join(ROOT, "target", "release", "ssdem"))
    ap.add_argument("--jobs", type=int, default=1, help="samples run at once, one thread each")
    ap.add_argument("--max", type=int, default=len(SEEDS) * len(PIPELINES), help="run at most this many samples")
    a = ap.parse_args()
    if a.jobs < 1 or a.max < 0:
        ap.error(f"--jobs: expected at least 1, got {a.jobs}; --max: expected at least 0, got {a.max}")
    if a.command == "run":
        run(a.work, a.archive, a.ssdem, a.jobs, a.max)
    elif a.command == "status":
        print(status(collect(a.work, a.archive)))
    else:
        print(verdict(collect(a.work, a.archive)))


if __name__ == "__main__":
    main()
