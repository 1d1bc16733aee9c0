#!/usr/bin/env python3
"""The fresh single-look thickness study (issue 5, item 1d; docs/accuracy.md §6i).

The earlier thickness samples were looked at four times as they came in (§6h), so their
verdict had to widen its intervals for the looks, and only the broken joints per area passed.
This study is fixed before it runs, on samples no look has seen:

  - pipelines/fresh48t30.json and fresh48t70.json: 70 bodies 48 x 48 x 30 and 70 bodies
    48 x 48 x 70, bonded at one pressure, the scenes of domain48t30u1 and domain48t70u1 to
    the key, each abraded until it has itself detached 168 spheres;
  - the seeds of each thickness: the first 70 of 101, 102, ... that have not failed. A
    sample fails when `ssdem run` exits with an error twice, the second time resuming from
    its checkpoint, without having been interrupted; it is recorded as failed
    (ARCHIVE/NAME/failed/seedS.json) and the next seed takes its place;
  - the four metrics of §6h's verdict at N_d - N_d0 = 168: broken joints per R², cracks per R²,
    the ML decay length and the crack depth p90 below h_s;
  - one look, once all 140 samples are in: the relative difference of 30 thick against 70,
    its two-sided 90 % interval (Welch, delta method: abraded_study.difference), and for
    each metric "within 10 %" when the whole interval lies inside ±10 %.

So that the look stays single, this script prints no metric before every sample is archived:
`status` counts the samples, `run` reports each sample's end by its exit status and log
file (`ssdem run` itself prints the metrics, so its output goes to that log only), and
`verdict` refuses until the count is complete. An archived summary is written once: a
later run of the same sample must give the same summary, or the script stops (a
reproducibility check). Each summary records the SHA-256 of the binary that ran it.

Commands:
  run [--jobs N] [--ssdem BIN] [--max K]
      runs the samples not yet archived, in the fixed order (the first seed at 70 then at
      30, the second seed, ...), N at a time on one thread each (`ssdem run PIPELINE --seed
      S`, which resumes a sample from its checkpoint), and archives each as it ends. One
      `run` at a time (a lock in the work directory). SIGINT or SIGTERM stop it: the samples
      running are interrupted (they write their checkpoints) and none is counted as failed;
  status
      archives the summaries already in the work directories, and prints the counts only;
  timings
      each archived sample's stages: steps and particle-steps/s, read from its run.log
      (the closing lines hold metrics too; only those two numbers are printed);
  verdict
      the one look (refused before all 140 samples are archived).

Options: --work DIR (default work/), --archive DIR (default data/accuracy/fresh_summaries).
Run: .venv/bin/python scripts/fresh_study.py status
"""

import argparse
import collections
import fcntl
import glob
import hashlib
import itertools
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import abraded_study as ab  # noqa: E402
import domain_study as ds  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the study as fixed before it ran (docs/accuracy.md §6i): pipelines by thickness, the first
# seed and the samples per thickness, the box side, the state compared (N_d - N_d0), the
# reference thickness and the interval level
PIPELINES = {30: "fresh48t30", 70: "fresh48t70"}
FIRST_SEED = 101
N = 70
SIDE = 48
ABRADED = 168
REFERENCE = 70
LEVEL = 0.90
# what every summary must say of its state and scene
STATE = {"point": f"abraded_{ABRADED}", "exact": True}
SCENE = {"velocity": 0.01, "pressure": 7e-06}
# what the study adds to a summary (left out when a rerun is compared with the archive)
BINARY = "study_binary_sha256"
# what `ssdem run` says when a signal stopped it (a checkpoint was written; not a failure)
INTERRUPTED = "interrupted at step"


def summary_path(work, t, seed):
    """Where `ssdem run` writes a sample's analysis."""
    return os.path.join(work, PIPELINES[t], f"seed{seed}", f"at_abraded_{ABRADED}.json")


def archived_path(archive, t, seed):
    """Where the study keeps a sample's analysis."""
    return os.path.join(archive, PIPELINES[t], f"seed{seed}.json")


def failed_path(archive, t, seed):
    """Where the study records a sample that failed."""
    return os.path.join(archive, PIPELINES[t], "failed", f"seed{seed}.json")


def log_path(work, t, seed):
    """Where `run` keeps a sample's output (it holds the sample's metrics)."""
    return os.path.join(work, PIPELINES[t], f"seed{seed}", "run.log")


def write_json(path, value):
    """Writes `value` to `path` as sorted JSON through a temporary file of its own."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=os.path.basename(path) + ".", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(json.dumps(value, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def checked(path):
    """A sample's summary, refused with the file and the field named when it is not the
    state and scene the study compares."""
    try:
        s = json.load(open(path))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: cannot be read as a summary ({e})")
    at = s.get("at") or {}
    for k, want in STATE.items():
        if at.get(k) != want:
            raise ValueError(f"{path}: at.{k} is {at.get(k)!r}, expected {want!r} (the state §6i compares)")
    if not isinstance(s.get("n_abraded"), int) or s["n_abraded"] < ABRADED:
        raise ValueError(f"{path}: n_abraded is {s.get('n_abraded')!r}, expected at least {ABRADED}")
    for k, want in SCENE.items():
        if s.get(k) != want:
            raise ValueError(f"{path}: {k} is {s.get(k)!r}, expected {want!r} (the study's scene)")
    return s


def keep_once(path, summary):
    """Archives `summary` at `path` unless it is there; a different summary already there is
    refused (the same sample must give the same summary)."""
    if os.path.exists(path):
        old = {k: v for k, v in checked(path).items() if k != BINARY}
        new = {k: v for k, v in summary.items() if k != BINARY}
        if old != new:
            raise ValueError(f"{path}: the archived summary differs from a new run's; the study expects the same bits")
        return
    write_json(path, summary)


def failed(archive, t):
    """The seeds of thickness t recorded as failed."""
    return {int(os.path.basename(f)[4:-5]) for f in glob.glob(os.path.join(archive, PIPELINES[t], "failed", "seed*.json"))}


def seeds(archive, t):
    """The study's seeds of thickness t: the first N of FIRST_SEED, FIRST_SEED + 1, ... that
    have not failed."""
    bad = failed(archive, t)
    return list(itertools.islice((s for s in itertools.count(FIRST_SEED) if s not in bad), N))


def order(archive):
    """Every sample of the study, (thickness, seed), in the order `run` takes them: both
    thicknesses grow together, so that an interrupted study stays balanced."""
    by_t = {t: seeds(archive, t) for t in PIPELINES}
    return [(t, by_t[t][i]) for i in range(N) for t in (REFERENCE, 30)]


def archive_from(work, archive, t, seed):
    """Archives a finished sample of the work directory, with the binary that ran it."""
    s = checked(summary_path(work, t, seed))
    binary = os.path.join(os.path.dirname(summary_path(work, t, seed)), "study_binary.txt")
    if os.path.exists(binary):
        s[BINARY] = sorted(set(open(binary).read().split()))
    keep_once(archived_path(archive, t, seed), s)


def collect(work, archive):
    """Archives every finished sample of the study found in `work`, and returns
    {thickness: {seed: summary}} of the archive, checked."""
    for t in PIPELINES:
        for seed in seeds(archive, t):
            if os.path.exists(summary_path(work, t, seed)):
                archive_from(work, archive, t, seed)
    got = {t: {} for t in PIPELINES}
    for t, name in PIPELINES.items():
        study = set(seeds(archive, t))
        for f in glob.glob(os.path.join(archive, name, "seed*.json")):
            seed = int(os.path.basename(f)[4:-5])
            if seed in failed(archive, t):
                raise ValueError(f"{f}: seed {seed} is archived but also recorded as failed")
            if seed in study:
                got[t][seed] = checked(f)
    return got


def status(archive, got):
    """The counts, and no metric."""
    lines = [f"{t} thick ({PIPELINES[t]}): {len(got[t])} of {N} samples archived, {len(failed(archive, t))} failed"
             for t in sorted(got)]
    missing = [f"{t}:{s}" for t, s in order(archive) if s not in got[t]]
    lines.append("complete: the verdict may be looked at" if not missing else f"next: {missing[0]} ({len(missing)} to run)")
    return "\n".join(lines)


def verdict(archive, got):
    """The single look: each metric of 30 thick against 70 at N_d - N_d0 = 168."""
    if any(len(got[t]) < N for t in got):
        raise SystemExit("verdict refused: the study is fixed as one look at all its samples\n" + status(archive, got))
    a = [got[30][s] for s in seeds(archive, 30)]
    b = [got[REFERENCE][s] for s in seeds(archive, REFERENCE)]
    out = [f"30 thick against {REFERENCE} thick at N_d - N_d0 = {ABRADED}, {len(a)} against {len(b)} samples "
           f"((30 − {REFERENCE}) / {REFERENCE}, {LEVEL:.0%} intervals, one look):", "",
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


# a stage's closing line: "NAME: STEPS steps ..." and, for a stepping stage, "RATE particle-steps/s"
STAGE_LINE = re.compile(r"^(sinter|compact|abrade): (\d+) steps\b")
RATE = re.compile(r"(\d[\d.]*(?:e[+-]?\d+)?) particle-steps/s")


def timings(work, got):
    """Each archived sample's stage step counts and rates from its run.log, and nothing else
    of those lines (they hold metrics)."""
    out = ["| sample | " + " | ".join(f"{k} steps | {k} particle-steps/s" for k in ("sinter", "compact", "abrade")) + " |",
           "|---|" + "---|---|" * 3]
    for t in sorted(got):
        for seed in sorted(got[t]):
            log = log_path(work, t, seed)
            cells = {}
            if os.path.exists(log):
                for line in open(log):
                    m = STAGE_LINE.match(line)
                    if m:
                        r = RATE.search(line)
                        cells[m.group(1)] = f"{m.group(2)} | {r.group(1) if r else '–'}"
            out.append(f"| {t}:{seed} | " + " | ".join(cells.get(k, "– | –") for k in ("sinter", "compact", "abrade")) + " |")
    return "\n".join(out)


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def start(ssdem, digest, work, t, seed):
    """Starts one sample through its pipeline on one thread, its output into its log."""
    log = log_path(work, t, seed)
    os.makedirs(os.path.dirname(log), exist_ok=True)
    with open(os.path.join(os.path.dirname(log), "study_binary.txt"), "a") as fh:
        fh.write(digest + "\n")
    pipeline = os.path.join(ROOT, "pipelines", f"{PIPELINES[t]}.json")
    cmd = [ssdem, "run", pipeline, "--seed", str(seed), "--threads", "1", "--quiet",
           "--workdir", os.path.join(work, PIPELINES[t])]
    out = open(log, "a")
    # its own process group: a Ctrl-C reaches the children through this script only
    return subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True), out


def run(work, archive, ssdem, jobs, limit):
    """Runs the samples not yet archived, `jobs` at a time, archiving each as it ends."""
    os.makedirs(work, exist_ok=True)
    lock = open(os.path.join(work, "fresh_study.lock"), "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise SystemExit(f"{lock.name}: another fresh_study.py run holds the study")
    stop = []

    def on_signal(sig, _frame):
        stop.append(sig)
        for proc, _, _ in running.values():
            proc.send_signal(signal.SIGINT)

    running = {}  # (t, seed) -> (process, log, try)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    digest = sha256(ssdem)
    got = collect(work, archive)
    queue = collections.deque((t, s, 1) for t, s in order(archive) if s not in got[t])
    started = 0
    ended = set()  # the samples this run has seen end, archived or not
    while running or (queue and not stop and started < limit):
        while queue and not stop and started < limit and len(running) < jobs:
            t, s, n = queue.popleft()
            running[(t, s)] = (*start(ssdem, digest, work, t, s), n)
            started += n == 1
        time.sleep(0.2)
        for (t, s), (proc, out, n) in list(running.items()):
            rc = proc.poll()
            if rc is None:
                continue
            out.close()
            del running[(t, s)]
            ended.add((t, s))
            log = log_path(work, t, s)
            if rc == 0:
                try:
                    archive_from(work, archive, t, s)
                    print(f"{t}:{s} archived", flush=True)
                except ValueError as e:
                    print(f"{t}:{s} not archived: {e}", flush=True)
            elif stop or INTERRUPTED in open(log).read():
                print(f"{t}:{s} interrupted (exit status {rc}; its checkpoint continues it; {log})", flush=True)
            elif n == 1:
                print(f"{t}:{s} failed (exit status {rc}; {log}); trying once more from its checkpoint", flush=True)
                queue.appendleft((t, s, 2))
            else:
                write_json(failed_path(archive, t, s), {"exit_status": rc, "log": log, BINARY: digest})
                print(f"{t}:{s} failed twice (exit status {rc}; {log}): recorded as failed, replaced by the next seed",
                      flush=True)
                # the seed that takes its place: the one of its thickness nothing has run
                queue.extend((t2, s2, 1) for t2, s2 in order(archive) if t2 == t and s2 not in got[t]
                             and (t2, s2) not in ended and (t2, s2) not in running
                             and all(q[:2] != (t2, s2) for q in queue))
    print(status(archive, collect(work, archive)))
    if stop:
        sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["run", "status", "timings", "verdict"])
    ap.add_argument("--work", default=os.path.join(ROOT, "work"))
    ap.add_argument("--archive", default=os.path.join(ROOT, "data", "accuracy", "fresh_summaries"))
    ap.add_argument("--ssdem", default=os.path.join(ROOT, "target", "release", "ssdem"))
    ap.add_argument("--jobs", type=int, default=1, help="samples run at once, one thread each")
    ap.add_argument("--max", type=int, default=2 * N, help="start at most this many samples")
    a = ap.parse_args()
    if a.jobs < 1:
        ap.error(f"--jobs: expected at least 1, got {a.jobs}")
    if a.max < 0:
        ap.error(f"--max: expected at least 0, got {a.max}")
    work, archive, ssdem = (os.path.abspath(p) for p in (a.work, a.archive, a.ssdem))
    try:
        if a.command == "run":
            if not os.access(ssdem, os.X_OK):
                ap.error(f"--ssdem: {ssdem} is not an executable")
            run(work, archive, ssdem, a.jobs, a.max)
        elif a.command == "status":
            print(status(archive, collect(work, archive)))
        elif a.command == "timings":
            print(timings(work, collect(work, archive)))
        else:
            print(verdict(archive, collect(work, archive)))
    except ValueError as e:
        raise SystemExit(f"fresh_study.py: {e}")


if __name__ == "__main__":
    main()
